"""Plan values: exact chaining, continuous-A3 interpolation, path sampling, the formats.md plan dict, RLE."""
from __future__ import annotations

import dataclasses
import itertools
import json
import math

import numpy as np
import pytest
from planning_fixtures import small_library

from arcnav import se2
from arcnav.planning.plan import (
    Plan,
    PlanStep,
    cycle_track,
    make_steps,
    plan_figures,
    plan_path,
    plan_summary,
    plan_to_dict,
    rle_sequence,
)
from arcnav.primitives.interpolation import displacement

FORMAT_KEYS = {"format", "version", "status", "map", "library", "planner", "start", "goal", "goal_tolerance",
               "steps", "path", "cycles", "length_m", "planning_time_s", "expansions"}
STEP_KEYS = {"primitive", "a3_deg", "k1", "direction", "start_pose", "end_pose"}


@pytest.fixture(scope="module")
def lib():
    return small_library()


def test_steps_chain_by_composition(lib):
    ctrls = [(4.0, 0.0, "forward"), (4.0, 0.0, "forward"), (-12.0, 0.0, "forward"), (0.0, 0.0, "backward")]
    steps = make_steps(lib, (1.0, 2.0, 0.5), ctrls)
    pose = np.array([1.0, 2.0, 0.5])
    for st, (a3, k1, d) in zip(steps, ctrls, strict=True):
        assert st.k1 == k1
        prim = lib.by_id(st.primitive)
        assert prim.a3_deg == a3 and prim.direction == d and not st.interpolated
        assert np.allclose(st.start_pose, pose)
        pose = se2.compose(pose, prim.displacement)
        assert np.allclose(st.end_pose, pose, atol=1e-12)


def test_interpolated_a3_is_linear_between_neighbours(lib):
    d, nearest = displacement(lib, 7.3, 0.0, "forward")
    lo, hi = lib.by_id("f+7.0_k0.0"), lib.by_id("f+8.0_k0.0")
    assert np.allclose(d, 0.7 * lo.displacement + 0.3 * hi.displacement)
    assert nearest.id == lo.id
    st = make_steps(lib, (0.0, 0.0, 0.0), [(7.3, 0.0, "forward")])[0]
    assert st.interpolated and st.primitive == lo.id and st.a3_deg == 7.3
    track, _ = cycle_track(lib, 7.3, 0.0, "forward")
    assert np.allclose(track[0], 0.0) and np.allclose(track[-1], d)
    with pytest.raises(ValueError):
        displacement(lib, 25.0, 0.0, "forward")


def test_path_samples_every_cycle_and_joins_steps(lib):
    steps = make_steps(lib, (0.0, 0.0, 0.0), [(a, 0.0, "forward") for a in (0.0, 5.0, 5.5, -20.0)])
    path = plan_path(lib, steps, (0.0, 0.0, 0.0))
    assert path.shape[0] >= 8 * len(steps) + 1
    assert np.allclose(path[0], (0.0, 0.0, 0.0))
    assert np.allclose(path[-1], steps[-1].end_pose)
    # every step end appears in the path (steps joined without duplicates)
    for st in steps:
        assert np.min(np.abs(path - np.array(st.end_pose)).sum(axis=1)) < 1e-12
    # exact arcs: every path point lies on the step's circle (radius 0.3 / radians(a3))
    st = steps[1]
    r = 0.3 / math.radians(5.0)
    T = np.array(st.start_pose)
    centre = se2.apply(T, np.array([0.0, r]))
    seg = path[(path[:, 0] >= st.start_pose[0] - 1e-12) & (path[:, 0] <= st.end_pose[0] + 1e-12)]
    assert np.allclose(np.hypot(seg[:, 0] - centre[0], seg[:, 1] - centre[1]), r, atol=1e-9)


def _plan(lib, steps):
    return Plan(map="m.yaml", library="lib.json", planner="lattice", start=(0.0, 0.0, 0.0), goal=steps[-1].end_pose,
                goal_tol_xy_m=0.25, goal_tol_theta_rad=math.pi, steps=steps,
                path=plan_path(lib, steps, (0.0, 0.0, 0.0)), planning_time_s=0.01, expansions=5)


def test_plan_dict_has_the_formats_md_fields(lib):
    steps = make_steps(lib, (0.0, 0.0, 0.0), [(12.0, 0.0, "forward")] * 3 + [(0.0, 0.0, "forward")] * 2)
    d = plan_to_dict(_plan(lib, steps))
    assert set(d) >= FORMAT_KEYS
    assert d["format"] == "arcnav.plan" and d["version"] == 1 and d["status"] == "solved"
    assert d["cycles"] == len(d["steps"]) == 5
    assert set(d["goal_tolerance"]) == {"xy_m", "theta_rad", "any_heading"}  # formats.md's two, and the flag
    assert d["goal_tolerance"]["any_heading"] is True and d["goal_tolerance"]["theta_rad"] == math.pi
    for s in d["steps"]:
        assert set(s) >= STEP_KEYS
        assert len(s["start_pose"]) == 3 and len(s["end_pose"]) == 3
    for a, b in itertools.pairwise(d["steps"]):
        assert a["end_pose"] == b["start_pose"]
    assert len(d["path"]) >= 8 * d["cycles"]
    length = float(np.hypot(*np.diff(np.array(d["path"])[:, :2], axis=0).T).sum())
    assert d["length_m"] == pytest.approx(length)
    json.dumps(d, allow_nan=False)  # JSON-ready


def test_rle_summary(lib):
    ctrls = [(12.0, 0.0, "forward")] * 3 + [(0.0, 0.0, "forward")] * 5 + [(-20.0, 0.0, "forward")] * 2 + \
        [(0.0, 0.0, "backward")]
    steps = make_steps(lib, (0.0, 0.0, 0.0), ctrls)
    assert rle_sequence(steps) == "CCW A3=12deg x3, FWD x5, CW A3=20deg x2, BWD x1"
    text = plan_summary(_plan(lib, steps))
    assert "11 cycles" in text and "CCW A3=12deg x3" in text


def test_plan_is_frozen(lib):
    steps = make_steps(lib, (0.0, 0.0, 0.0), [(0.0, 0.0, "forward")])
    p = _plan(lib, steps)
    with pytest.raises(ValueError):
        p.path[0, 0] = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.planner = "x"  # type: ignore[misc]
    assert isinstance(steps[0], PlanStep)


def test_travelled_length_is_the_sum_of_the_arc_lengths_and_the_duration_cycles_x_period(lib):
    """Oracle: r |dtheta| of each entry's own displacement (arc_parameters' rule, computed here with the
    chord formula), and the library's gait period; an A3 between entries is linear in A3."""
    def arc(p):
        chord = math.hypot(p.dx_m, p.dy_m)
        if abs(p.dtheta_rad) < 1e-9:
            return chord
        return chord / (2 * abs(math.sin(p.dtheta_rad / 2))) * abs(p.dtheta_rad)

    ctrls = [(12.0, 0.0, "forward")] * 3 + [(0.0, 0.0, "backward")] * 2
    steps = make_steps(lib, (0.0, 0.0, 0.0), ctrls)
    f = plan_figures(lib, steps)
    expect = sum(arc(lib.by_id(st.primitive)) for st in steps)
    assert f["travelled_m"] == pytest.approx(expect, rel=1e-9)
    assert f["duration_s"] == 5 * lib.period_s and f["gait_period_s"] == lib.period_s
    # between two entries: linear in A3
    (lo, hi) = sorted((p for p in lib.select(0.0, "forward")), key=lambda p: p.a3_deg)[:2]
    mid = make_steps(lib, (0.0, 0.0, 0.0), [(0.5 * (lo.a3_deg + hi.a3_deg), 0.0, "forward")])
    assert plan_figures(lib, mid)["travelled_m"] == pytest.approx(0.5 * (arc(lo) + arc(hi)), rel=1e-9)
    assert plan_figures(lib, ())["travelled_m"] == 0.0


def test_backward_cycles_goal_error_and_the_summary_note(lib):
    steps = make_steps(lib, (0.0, 0.0, 0.0), [(0.0, 0.0, "forward")] * 2 + [(0.0, 0.0, "backward")] * 3)
    plan = dataclasses.replace(_plan(lib, steps), goal=(0.5, 0.2, 0.3), goal_tol_theta_rad=0.25)
    assert plan.backward_cycles == 3
    end = steps[-1].end_pose
    assert plan.goal_error == pytest.approx((math.hypot(end[0] - 0.5, end[1] - 0.2), abs(end[2] - 0.3)))
    text = plan_summary(plan)
    assert "note: 3 of 5 cycles backward (the antennae face forward: the robot is blind walking backward)" in text
    assert "backward cycles 3" in text and "(tolerance 0.25 m, 14.3 deg)" in text
    d = plan_to_dict(plan)
    assert d["backward_cycles"] == 3 and d["goal_error"]["xy_m"] == pytest.approx(plan.goal_error[0])
    fwd = _plan(lib, steps[:2])
    assert fwd.backward_cycles == 0 and "blind" not in plan_summary(fwd)
