"""Normal-load models of the GM force balance (``arcnav.gm.loads``), checked against independent solvers.

* ``equal`` reproduces the library of the code before the load models (commit 288e702) to 1e-9;
* ``static`` loads sum to the weight, balance the moments, are non-negative, do not depend on the
  world pose and agree with one small ``scipy`` optimisation (SLSQP / linprog) per instant;
* ``table`` reads loads from a file.
"""
from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linprog, minimize

from arcnav import se2
from arcnav.errors import InputError
from arcnav.gm import default_gait, gait_from_dict, gait_to_dict, get_robot, robot_from_dict, robot_to_dict
from arcnav.gm.chain import kinematics
from arcnav.gm.integrate import body_velocity, foot_problem, simulate_three_wave
from arcnav.gm.loads import GRAVITY_M_S2, LoadTable, centre_of_mass, load_shares, mass_points, static_loads
from arcnav.gm.shape import shape_bases, three_wave_path
from arcnav.primitives.build import build_library

ROBOT = get_robot("robophysical")
GAIT = default_gait(ROBOT)
WEIGHT = ROBOT.mass_kg * GRAVITY_M_S2
REF = Path(__file__).parent / "data" / "gm_equal_reference.json"


def _instants(n: int, seed: int, a3_max_deg: float = 20.0, k1: float = 0.0):
    """Body shapes of the shipped gait at random phases and amplitudes: kinematics and centre of mass."""
    rng = np.random.default_rng(seed)
    w = []
    for _ in range(n):
        a3 = math.radians(rng.uniform(-a3_max_deg, a3_max_deg))
        w.append(three_wave_path(GAIT, a3, "forward", np.array([rng.uniform(0, 2 * np.pi)]))[0][0])
    w = np.array(w)
    kin = kinematics(ROBOT, GAIT, shape_bases(ROBOT.n_segments, GAIT.k0, k1), w)
    K = len(w)
    return (kin.feet.reshape(K, -1, 2), kin.stance.reshape(K, -1), centre_of_mass(ROBOT, kin),
            kin.foot_height.reshape(K, -1), kin)


def _moments(loads, feet, com):
    d = feet - com[:, None]
    return np.stack([(loads * d[..., 0]).sum(1), (loads * d[..., 1]).sum(1)], axis=1)


# -- equal: the regression ---------------------------------------------------------------------

def test_equal_loads_reproduce_the_library_before_the_load_models():
    ref = json.loads(REF.read_text())
    gait = gait_from_dict(ref["gait"])
    assert gait.normal_load == "equal"
    lib = build_library(ROBOT, gait, steps_per_cycle=360, poses_per_cycle=33)
    assert [p.id for p in lib.primitives] == [p["id"] for p in ref["primitives"]]
    worst = 0.0
    for p, q in zip(lib.primitives, ref["primitives"], strict=True):
        got = np.array([p.dx_m, p.dy_m, p.dtheta_rad, *(p.extra["marker"][k] for k in ("dx_m", "dy_m", "dtheta_rad"))])
        want = np.array([q["dx_m"], q["dy_m"], q["dtheta_rad"], *q["marker"]])
        worst = max(worst, float(np.abs(got - want).max()),
                    float(np.abs(np.asarray(p.poses)[::8] - np.asarray(q["poses_every_8"])).max()))
    assert worst <= 1e-9, worst


def test_equal_shares_are_one_over_the_stance_count():
    feet, st, com, h, kin = _instants(50, 0)
    w = load_shares(ROBOT, GAIT.with_(normal_load="equal"), kin)
    np.testing.assert_array_equal(w, st / st.sum(1, keepdims=True))


# -- static: statics, signs, invariance ---------------------------------------------------------

def test_mass_points_hold_the_robot_mass_at_the_segments_and_legs():
    *_, kin = _instants(5, 1)
    pts, m = mass_points(ROBOT, kin)
    assert pts.shape == (5, 3 * ROBOT.n_segments, 2)
    assert m.sum() == pytest.approx(ROBOT.mass_kg)
    assert m[ROBOT.n_segments:].sum() == pytest.approx(ROBOT.leg_mass_fraction * ROBOT.mass_kg)


@pytest.mark.parametrize("stiffness", [None, 1930.0])
def test_static_loads_sum_to_the_weight_and_balance_the_moments(stiffness):
    feet, st, com, h, _ = _instants(400, 2)
    sl = static_loads(feet, st, com, WEIGHT, heights=h, foot_stiffness_n_per_m=stiffness)
    assert not sl.resting.any()
    np.testing.assert_allclose(sl.loads_n.sum(1), WEIGHT, rtol=1e-12)
    assert np.all(sl.loads_n >= 0)
    # moments about the centre of mass (the weight's line of action): zero to the solver tolerance
    assert np.abs(_moments(sl.loads_n, feet, com)).max() <= 1e-8 * WEIGHT * ROBOT.body_length_m
    # every loaded foot touches: stance feet, or (tipping / compliant feet) swing feet; lifted ones carry nothing
    assert np.all(sl.loads_n[sl.lifted] == 0) and np.all(st[sl.lifted])
    assert np.all(~st[sl.caught])
    if stiffness is None:  # rigid limit: swing feet only catch a body whose stance feet cannot hold it
        assert not sl.caught[~sl.tipping].any()
        assert sl.caught[sl.tipping].any(axis=1).all()


def test_static_loads_are_invariant_to_the_world_pose_and_mirror_with_the_body():
    feet, st, com, h, _ = _instants(200, 3)
    base = static_loads(feet, st, com, WEIGHT, heights=h)
    rng = np.random.default_rng(4)
    for _ in range(3):
        g = np.array([rng.uniform(-50, 50), rng.uniform(-50, 50), rng.uniform(-np.pi, np.pi)])
        moved = static_loads(se2.apply(g, feet), st, se2.apply(g, com), WEIGHT, heights=h)
        np.testing.assert_allclose(moved.loads_n, base.loads_n, atol=1e-9 * WEIGHT)
    flip = np.array([1.0, -1.0])
    mirrored = static_loads(feet * flip, st, com * flip, WEIGHT, heights=h)
    np.testing.assert_allclose(mirrored.loads_n, base.loads_n, atol=1e-9 * WEIGHT)


def _qp_oracle(feet, st, com, h, stiffness):
    """Independent solution per instant: min sum N^2 / (2k) + h N s.t. statics, N >= 0 (SLSQP), or for the
    rigid limit the LP min sum h N (linprog) followed by min |N|^2 on its optimal face (SLSQP)."""
    out = []
    for k in range(len(feet)):
        d = feet[k] - com[k]
        A = np.stack([np.ones(len(d)), d[:, 0], d[:, 1]])
        b = np.array([WEIGHT, 0.0, 0.0])
        hk = np.where(st[k], 0.0, h[k])
        cons = [{"type": "eq", "fun": lambda N, A=A, b=b: A @ N - b, "jac": lambda N, A=A: A}]
        if stiffness is None:
            lp = linprog(hk, A_eq=A, b_eq=b, bounds=(0, None), method="highs")
            assert lp.status == 0
            # the LP's optimal face: feet with zero reduced cost; the other feet carry nothing
            off = lp.lower.marginals > 1e-9 * max(1.0, float(np.abs(hk).max()))
            cons.append({"type": "eq", "fun": lambda N, off=off: N[off], "jac": lambda N, off=off: np.eye(len(off))[off]})
            f = lambda N: 0.5 * N @ N  # noqa: E731
            jac = lambda N: N  # noqa: E731
        else:
            f = lambda N, hk=hk: 0.5 * N @ N / stiffness + hk @ N  # noqa: E731
            jac = lambda N, hk=hk: N / stiffness + hk  # noqa: E731
        x0 = lp.x if stiffness is None else np.where(st[k], WEIGHT / st[k].sum(), 0.0)
        res = minimize(f, x0, jac=jac, constraints=cons, bounds=[(0, None)] * len(d), method="SLSQP",
                       options={"ftol": 1e-14, "maxiter": 500})
        assert res.success, res.message
        out.append(res.x)
    return np.array(out)


@pytest.mark.parametrize("stiffness", [None, 1930.0])
def test_static_loads_agree_with_an_independent_qp_per_instant(stiffness):
    feet, st, com, h, _ = _instants(120, 5)
    sl = static_loads(feet, st, com, WEIGHT, heights=h, foot_stiffness_n_per_m=stiffness)
    ref = _qp_oracle(feet, st, com, h, stiffness)
    assert sl.tipping.any()  # the sample includes bodies that tip onto a swing foot
    np.testing.assert_allclose(sl.loads_n, ref, atol=2e-5 * WEIGHT)


def test_stance_only_loads_are_the_minimum_norm_solution_and_tipping_is_lp_infeasibility():
    feet, st, com, h, _ = _instants(150, 6)
    sl = static_loads(feet, st, com, WEIGHT)          # no heights: only stance feet can carry load
    for k in range(len(feet)):
        d = (feet[k] - com[k])[st[k]]
        A = np.stack([np.ones(len(d)), d[:, 0], d[:, 1]])
        lp = linprog(np.zeros(len(d)), A_eq=A, b_eq=[WEIGHT, 0, 0], bounds=(0, None), method="highs")
        # the support-polygon test agrees with LP feasibility (boundary cases aside)
        assert (lp.status == 2) == bool(sl.tipping[k]), k
        if sl.tipping[k]:
            assert sl.resting[k] and sl.loads_n[k].sum() == pytest.approx(WEIGHT)
            assert np.count_nonzero(sl.loads_n[k]) <= 2      # rests on an edge (or a corner)
            continue
        cons = [{"type": "eq", "fun": lambda N, A=A: A @ N - np.array([WEIGHT, 0, 0]), "jac": lambda N, A=A: A}]
        res = minimize(lambda N: 0.5 * N @ N, np.full(len(d), WEIGHT / len(d)), jac=lambda N: N, constraints=cons,
                       bounds=[(0, None)] * len(d), method="SLSQP", options={"ftol": 1e-14, "maxiter": 500})
        np.testing.assert_allclose(sl.loads_n[k][st[k]], res.x, atol=1e-5 * WEIGHT)
        # the compliant-foundation form: loads are an affine function of position, clipped at zero
        on = sl.loads_n[k][st[k]] > 1e-9 * WEIGHT
        if on.sum() >= 3:
            coef, *_ = np.linalg.lstsq(A.T[on], sl.loads_n[k][st[k]][on], rcond=None)
            np.testing.assert_allclose(A.T[on] @ coef, sl.loads_n[k][st[k]][on], atol=1e-8 * WEIGHT)
            assert np.all(A.T[~on] @ coef <= 1e-8 * WEIGHT)


def test_static_loads_lift_pulling_feet_and_handle_degenerate_supports():
    # four feet on a line and one far off: the body over the line stands on the line, the far foot would pull
    feet = np.array([[[-1.0, 0.0], [-0.3, 0.0], [0.3, 0.0], [1.0, 0.0], [0.0, 5.0]]])
    st = np.ones((1, 5), bool)
    sl = static_loads(feet, st, np.array([[0.0, 0.0]]), 10.0)
    assert sl.loads_n[0, 4] == pytest.approx(0.0, abs=1e-9) and sl.lifted[0, 4]
    assert sl.loads_n.sum() == pytest.approx(10.0)
    # three feet: statically determinate, the loads are the barycentric coordinates of the centre of mass
    tri = np.array([[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]])
    sl = static_loads(tri, np.ones((1, 3), bool), np.array([[0.2, 0.3]]), 1.0)
    np.testing.assert_allclose(sl.loads_n[0], [0.5, 0.2, 0.3], atol=1e-12)
    with pytest.raises(ValueError, match="no foot in stance"):
        static_loads(tri, np.zeros((1, 3), bool), np.array([[0.2, 0.3]]))


# -- static loads in the simulation ----------------------------------------------------------------

STATIC = GAIT.with_(normal_load="static")


@pytest.mark.parametrize("stiffness", [None, 1929.0])
def test_static_loads_give_exact_mirrors(stiffness):
    rob = dataclasses.replace(ROBOT, foot_stiffness_n_per_m=stiffness, rigid_feet=stiffness is None)
    cases = [(s * math.radians(a), k1, d) for a in (12.0, 20.0) for s in (1, -1) for k1 in (0.2, 0.4)
             for d in ("forward", "backward")]
    res = simulate_three_wave(rob, STATIC, cases, steps_per_cycle=192, poses_per_cycle=2)
    D = res.displacement.reshape(2, 2, -1, 3)
    np.testing.assert_allclose(D[:, 1], D[:, 0] * [1, -1, -1], atol=1e-9)


def test_static_loads_keep_the_symmetries_and_rate_independence():
    from arcnav.gm.robot import TurningProfile  # noqa: PLC0415

    sin = STATIC.with_(turning_profile=TurningProfile.sin())
    r = simulate_three_wave(ROBOT, sin, [(math.radians(20.0), 0.0, "forward")], steps_per_cycle=128, poses_per_cycle=2)
    assert abs(r.displacement[0, 2]) < 1e-9
    rng = np.random.default_rng(7)
    phi = rng.uniform(0, 2 * np.pi, 40)
    w, dw = three_wave_path(STATIC, math.radians(15.0), "forward", phi)
    B = shape_bases(ROBOT.n_segments, GAIT.k0, 0.0)
    xi = body_velocity(ROBOT, STATIC, B, w, dw)
    np.testing.assert_allclose(body_velocity(ROBOT, STATIC, B, w, 3.0 * dw), 3.0 * xi, rtol=1e-7, atol=1e-12)
    # the loads depend on the shape only
    _, _, w1 = foot_problem(ROBOT, STATIC, B, w, dw)
    _, _, w2 = foot_problem(ROBOT, STATIC, B, w, -5.0 * dw)
    np.testing.assert_array_equal(w1, w2)


def test_static_and_robot_fields_round_trip_through_the_library_sections():
    rob = dataclasses.replace(ROBOT, leg_mass_fraction=0.3, foot_stiffness_n_per_m=2500.0)
    assert robot_from_dict(json.loads(json.dumps(robot_to_dict(rob)))) == rob
    rigid = dataclasses.replace(ROBOT, rigid_feet=True)
    assert robot_from_dict(json.loads(json.dumps(robot_to_dict(rigid)))) == rigid and rigid.foot_stiffness is None
    # a robot that states no stiffness gets the shipped robots' relative sink
    bare = robot_from_dict({k: v for k, v in robot_to_dict(ROBOT).items() if k != "foot_stiffness_n_per_m"})
    assert bare.foot_stiffness_n_per_m is None and bare.foot_stiffness == pytest.approx(1929.0)
    big = dataclasses.replace(bare, mass_kg=10.0, segment_length_m=0.36, leg_length_m=0.216, hip_width_m=0.18)
    assert big.foot_stiffness == pytest.approx(get_robot("major_tom").foot_stiffness, rel=1e-3)
    g = STATIC.with_(step_lift_rad=0.3)
    assert gait_from_dict(json.loads(json.dumps(gait_to_dict(g)))) == g
    with pytest.raises(InputError, match="normal_load"):
        gait_from_dict({"normal_load": "magnetic"}, source="g.yaml")
    with pytest.raises(InputError, match="leg_mass_fraction"):
        robot_from_dict({**robot_to_dict(ROBOT), "leg_mass_fraction": 1.5}, source="r.yaml")


def test_library_provenance_records_the_load_model():
    lib = build_library(ROBOT, STATIC, a3_deg=[0.0, 10.0], k1_values=(0.0,), directions=("forward",),
                        steps_per_cycle=64, poses_per_cycle=5)
    assert lib.gait["normal_load"] == "static"
    assert lib.provenance["normal_load"]["model"] == "static"
    assert "compliant foundation" in lib.provenance["normal_load"]["rule"]
    eq = build_library(ROBOT, GAIT.with_(normal_load="equal"), a3_deg=[0.0], k1_values=(0.0,), directions=("forward",),
                       steps_per_cycle=64, poses_per_cycle=5)
    assert eq.provenance["normal_load"]["model"] == "equal"


# -- table ---------------------------------------------------------------------------------------------

def test_a_constant_table_is_the_equal_model_and_tables_read_from_csv_and_json(tmp_path):
    F = ROBOT.n_feet
    csv = tmp_path / "loads.csv"
    csv.write_text("phase_rad," + ",".join(f"{s}{j}" for j in range(ROBOT.n_segments) for s in "LR") + "\n"
                   + "0.0," + ",".join(["2.0"] * F) + "\n" + "3.0," + ",".join(["2.0"] * F) + "\n")
    table = LoadTable.read(csv)
    gt = GAIT.with_(normal_load="table", load_table=table)
    cases = [(math.radians(a), 0.0, "forward") for a in (0.0, 15.0, -15.0)]
    a = simulate_three_wave(ROBOT, gt, cases, steps_per_cycle=96, poses_per_cycle=2).displacement
    b = simulate_three_wave(ROBOT, GAIT.with_(normal_load="equal"), cases, steps_per_cycle=96, poses_per_cycle=2).displacement
    np.testing.assert_array_equal(a, b)
    js = tmp_path / "loads.json"
    js.write_text(json.dumps(table.to_dict()))
    assert np.array_equal(LoadTable.read(js).loads, table.loads)
    back = gait_from_dict(json.loads(json.dumps(gait_to_dict(gt))))
    assert back.load_table == gt.load_table
    # a gait file may name the table by a path relative to itself
    gfile = tmp_path / "gait.json"
    gfile.write_text(json.dumps({"normal_load": "table", "normal_load_table": "loads.csv"}))
    from arcnav.gm import load_gait_file  # noqa: PLC0415

    assert np.array_equal(load_gait_file(gfile).load_table.loads, table.loads)


def test_a_table_interpolates_periodically_in_phase():
    t = LoadTable(np.array([0.0, np.pi]), np.array([[1.0, 0.0], [3.0, 2.0]]))
    np.testing.assert_allclose(t.at(np.array([0.0, np.pi / 2, np.pi, 1.5 * np.pi, 2 * np.pi - 1e-12])),
                               [[1, 0], [2, 1], [3, 2], [2, 1], [1, 0]], atol=1e-9)


@pytest.mark.parametrize("text,msg", [("phase_rad,L0\n", "at least one data row"), ("phase_rad,L0\n0,x\n", "number"),
                                      ("phase_rad,L0\n0,-1\n", "non-negative"), ("phase_rad,L0\n1,1\n0,1\n", "increase")])
def test_bad_tables_are_one_line_input_errors(tmp_path, text, msg):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    with pytest.raises(InputError, match=msg) as exc:
        LoadTable.read(p)
    assert "\n" not in str(exc.value) and str(p) in str(exc.value)
