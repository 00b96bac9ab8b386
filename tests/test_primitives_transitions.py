"""The transition-cycle model (arcnav.primitives.transitions) and its use by the executor's prediction."""
from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest
from planning_fixtures import small_library

from arcnav import se2
from arcnav.errors import InputError
from arcnav.primitives.control import BACKWARD, FORWARD, Control
from arcnav.primitives.interpolation import displacement_table, pose_after
from arcnav.primitives.library import load_library, save_library
from arcnav.primitives.transitions import (
    TransitionModel,
    TransitionTable,
    transition_displacement,
    transition_ends,
    transition_model,
    with_transitions,
)

A = np.array([-20.0, -10.0, 0.0, 10.0, 20.0])


def _table(seed: int = 0) -> TransitionTable:
    rng = np.random.default_rng(seed)
    d = rng.normal(0.0, 0.02, (A.size, A.size, 3))
    s = np.abs(rng.normal(0.0, 0.005, d.shape))
    return TransitionTable(0.0, FORWARD, FORWARD, A, A, d, s, np.full((A.size, A.size), 3))


def test_same_direction_excess_is_zero_when_nothing_changes_on_and_off_the_grid():
    t = _table()
    assert np.all(t.delta[np.arange(A.size), np.arange(A.size)] == 0.0)
    for a in (-20.0, -13.7, 0.0, 4.2, 17.5, 20.0, 25.0):   # 25: clamped to the grid
        d, s = t.at(a, [a])
        np.testing.assert_allclose(d, 0.0, atol=1e-15)
        np.testing.assert_allclose(s, 0.0, atol=1e-15)


def test_interpolation_hits_the_nodes_and_is_linear_along_an_edge():
    t = _table(1)
    for i, a in enumerate(A):
        d, _ = t.at(a, A)
        np.testing.assert_allclose(d, t.delta[i], atol=1e-12)
    # along to_a3 between two nodes, at a node of from_a3 (an edge of both triangles): linear
    d, _ = t.at(-20.0, [12.5])
    np.testing.assert_allclose(d[0], 0.75 * t.delta[0, 3] + 0.25 * t.delta[0, 4], atol=1e-12)


def test_interpolation_is_continuous_across_the_diagonal():
    t = _table(2)
    a = 3.3
    eps = 1e-7
    lo, _ = t.at(a, [a - eps])
    hi, _ = t.at(a, [a + eps])
    np.testing.assert_allclose(lo, hi, atol=1e-6)


def test_a_same_direction_table_needs_equal_axes():
    with pytest.raises(ValueError, match="equal from/to axes"):
        TransitionTable(0.0, FORWARD, FORWARD, A, A[:-1], np.zeros((5, 4, 3)), np.zeros((5, 4, 3)), np.zeros((5, 4)))


def test_model_excess_none_without_a_table_or_after_a_cut_cycle_or_another_k1():
    m = TransitionModel(tables=(_table(),))
    assert m.excess(None, [5.0], 0.0, FORWARD) is None
    assert m.excess(Control(5.0, 0.2, FORWARD), [5.0], 0.2, FORWARD) is None
    assert m.excess(Control(5.0, 0.0, FORWARD), [5.0], 0.0, BACKWARD) is None
    assert m.excess(Control(5.0, 0.0, FORWARD), [15.0], 0.0, FORWARD) is not None


def test_prediction_is_the_steady_cycle_composed_with_the_excess():
    lib = small_library()
    t = _table(3)
    m = TransitionModel(tables=(t,))
    prev = Control(-20.0, 0.0, FORWARD)
    d, sig = transition_displacement(lib, m, prev, Control(10.0, 0.0, FORWARD))
    steady = pose_after(lib, 10.0, 0.0, FORWARD, 1.0)
    expect = se2.compose(steady, t.delta[0, 3])
    np.testing.assert_allclose(d, expect, atol=1e-12)
    np.testing.assert_allclose(sig, t.sigma[0, 3], atol=1e-12)
    # batched whole cycles agree with the single one
    ends = transition_ends(lib, m, prev, [10.0, 20.0], 0.0, FORWARD)
    np.testing.assert_allclose(ends[0], expect, atol=1e-9)
    # no model, or the same command again: the library's steady cycle
    d0, s0 = transition_displacement(lib, None, prev, Control(10.0, 0.0, FORWARD))
    np.testing.assert_allclose(d0, steady, atol=1e-12)
    assert s0 is None
    np.testing.assert_allclose(transition_ends(lib, m, Control(10.0, 0.0, FORWARD), [10.0], 0.0, FORWARD)[0],
                               displacement_table(lib, 0.0, FORWARD).at(np.array([10.0]))[0], atol=1e-12)


def test_a_cut_cycle_gets_the_fraction_of_the_excess():
    lib = small_library()
    t = _table(4)
    m = TransitionModel(tables=(t,))
    d, _ = transition_displacement(lib, m, Control(0.0, 0.0, FORWARD), Control(20.0, 0.0, FORWARD), 0.5)
    expect = se2.compose(pose_after(lib, 20.0, 0.0, FORWARD, 0.5), 0.5 * t.delta[2, 4])
    np.testing.assert_allclose(d, expect, atol=1e-12)


def test_library_file_roundtrip_and_bad_block_named(tmp_path):
    lib = small_library()
    back = TransitionTable(0.0, FORWARD, BACKWARD, A, np.array([0.0]), np.full((5, 1, 3), 0.01),
                           np.zeros((5, 1, 3)), np.ones((5, 1)))
    m = TransitionModel(tables=(_table(), back), blend_fraction=0.5, provenance={"tool": "test"})
    p = tmp_path / "lib.json"
    save_library(with_transitions(lib, m), p)
    got = transition_model(load_library(p))
    assert got is not None and len(got.tables) == 2 and got.blend_fraction == 0.5
    np.testing.assert_allclose(got.tables[0].delta, m.tables[0].delta, atol=1e-7)
    np.testing.assert_allclose(got.tables[1].delta, m.tables[1].delta, atol=1e-7)
    assert transition_model(with_transitions(lib, None)) is None
    data = json.loads(p.read_text())
    data["transitions"]["tables"][0]["delta"] = [[1.0]]
    p.write_text(json.dumps(data))
    with pytest.raises(InputError, match="lib.json") as exc:
        load_library(p)
    assert "transitions" in str(exc.value) and "\n" not in str(exc.value)


def test_executor_predicts_a_changed_cycle_with_the_model(tmp_path):
    """Dead reckoning after a change of A3: the estimate moves by steady (+) excess; without the model, by steady."""
    from test_execution_cli import MAP  # noqa: PLC0415

    from arcnav.execution.robot_interface import CycleCommand, Observation  # noqa: PLC0415
    from arcnav.execution.step import ExecEnv, ExecutorOptions, start, step  # noqa: PLC0415
    from arcnav.maps import load_map  # noqa: PLC0415
    from arcnav.planning.planner import plan_query  # noqa: PLC0415
    from arcnav.planning.problem import PlannerOptions, Query  # noqa: PLC0415

    base = small_library()
    t = TransitionTable(0.0, FORWARD, FORWARD, A, A, np.full((5, 5, 3), [0.0, 0.0, math.radians(-3.0)]),
                        np.zeros((5, 5, 3)), np.ones((5, 5)))
    lib = with_transitions(base, TransitionModel(tables=(t,)))
    (tmp_path / "open.yaml").write_text(MAP.format(obstacles=""))
    m = load_map(tmp_path / "open.yaml")
    sc = m.scenario
    env = ExecEnv(m, lib, PlannerOptions(time_limit_s=5.0))
    plan = plan_query(env.context(()), Query(sc.start, sc.goal, sc.goal_tol_xy_m, sc.goal_tol_theta_rad))
    for use in (True, False):
        opts = ExecutorOptions(use_transitions=use, correction=False)
        state, cmd = step(start(plan, opts), None, env, opts)
        assert cmd is not None
        obs = Observation(cycle=cmd.cycle, completed=True, fraction=1.0, pose=None, pose_sigma=None, contacts=())
        s1, cmd1 = step(state, obs, env, opts)   # after the first cycle (from rest: no excess)
        assert s1.from_control == cmd.control
        np.testing.assert_allclose(s1.estimate.pose, se2.compose(np.asarray(sc.start, float), pose_after(
            lib, cmd.a3_deg, cmd.k1, cmd.direction, 1.0)), atol=1e-9)
        # the next cycle changes A3 (set here, whatever the plan's next step is)
        new_a3 = cmd.a3_deg + 7.0 if cmd.a3_deg < 10.0 else cmd.a3_deg - 7.0
        c2 = CycleCommand(cycle=s1.cycle, a3_deg=new_a3, k1=cmd.k1, direction=cmd.direction)
        s1c = replace(s1, last_command=c2)
        obs1 = Observation(cycle=c2.cycle, completed=True, fraction=1.0, pose=None, pose_sigma=None, contacts=())
        s2, _ = step(s1c, obs1, env, opts)
        steady = pose_after(lib, new_a3, cmd.k1, cmd.direction, 1.0)
        if use:
            excess = t.at(cmd.a3_deg, [new_a3])[0][0]
            assert abs(excess[2]) > math.radians(1.0)
            want = se2.compose(s1.estimate.pose, se2.compose(steady, excess))
            assert s2.counters.get("transitions", 0) == 1
        else:
            want = se2.compose(s1.estimate.pose, steady)
            assert s2.counters.get("transitions", 0) == 0
        np.testing.assert_allclose(s2.estimate.pose[:2], want[:2], atol=1e-6)
        assert abs(se2.angle_diff(s2.estimate.pose[2], want[2])) < 1e-6   # the excess is 5e-2
        assert s2.from_control == c2.control
