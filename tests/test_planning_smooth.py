"""Steady steering: the lattice cost (arc excess, steering change) and the smoothing pass.

Oracles: an empty map (the straight line is the plan), analytic arcs with known
chords (the cost by hand), the search's own raw plan (smoothing must not raise
its cost), and the independent re-check of ``planning_fixtures``.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from planning_fixtures import independent_check, open_map

from arcnav import se2
from arcnav.maps import load_map
from arcnav.planning import smooth
from arcnav.planning.planner import plan_query
from arcnav.planning.problem import PlannerOptions, PlanningContext, Query
from arcnav.planning.smooth import smooth_controls, turn_flips
from arcnav.primitives.analytic import analytic_library
from arcnav.primitives.library import default_library_path, load_library

ROOT = Path(__file__).resolve().parents[1]
WALL_CORNER_MAX_FLIPS = 6  # measured 3 (raw search 8-11; 21 before the steering costs)
ROOMY = 400  # smoothing budget (evaluations) for bounds on a well-smoothed plan


def _ctl(plan):
    return [s.control for s in plan.steps]


def plan_cost(ctx, controls):
    return ctx.costs.plan_cost(controls)


def _smooth(ctx, q, controls, **kw):
    return smooth_controls(q.start, q.region, controls, costs=ctx.costs, cycles=ctx.cycles, tables=ctx.fine_tables,
                           grids=ctx.run_grids, **kw)


def far_arc_library():
    """Exact arcs whose turning cycles travel up to 4 % farther than straight ones (like the robophysical one)."""
    return analytic_library(body_length_m=1.0, body_width_m=0.3, a3_deg=tuple(np.arange(-20.0, 20.5, 1.0)),
                            step_m=lambda a: 0.3 * (1.0 + 0.04 * min(abs(a), 12.0) / 12.0), n_poses=17)


@pytest.fixture(scope="module")
def default_lib():
    return load_library(default_library_path())


@pytest.fixture(scope="module")
def empty_map():
    return open_map(30.0, 10.0)


@pytest.mark.parametrize("which", ["default", "far-arcs"])
def test_empty_map_plan_is_straight(which, default_lib, empty_map):
    lib = default_lib if which == "default" else far_arc_library()
    ctx = PlanningContext(empty_map, lib, PlannerOptions(), which)
    plan = plan_query(ctx, Query((2.0, 5.0, 0.0), (25.0, 5.0, 0.0), 0.25, math.pi))
    independent_check(plan, lib, empty_map)
    turning = [k for k, s in enumerate(plan.steps) if abs(s.a3_deg) >= 0.05]
    # straight cycles only, except at most 2 final-approach cycles
    assert all(k >= plan.cycles - 2 for k in turning), [s.a3_deg for s in plan.steps]
    straight = np.hypot(*lib.select(0.0, "forward")[len(lib.select(0.0, "forward")) // 2].displacement[:2])
    assert plan.cycles <= math.ceil((23.0 - 0.25) / straight) + 2


def test_cycle_count_cost_alone_zigzags(default_lib, empty_map):
    # the old cost (cycles only, no smoothing) weaves on the robophysical library: the oracle above can fail
    ctx = PlanningContext(empty_map, default_lib, PlannerOptions(arc_excess_cost=0.0, steer_change_cost=0.0,
                                                                 smooth=False))
    plan = plan_query(ctx, Query((2.0, 5.0, 0.0), (25.0, 5.0, 0.0), 0.25, math.pi))
    assert turn_flips(_ctl(plan)) > 10


def test_plan_cost_by_hand():
    lib = far_arc_library()
    opts = PlannerOptions(turn_cost=0.05, steer_change_cost=0.2, arc_excess_cost=1.5)
    ctx = PlanningContext(open_map(), lib, opts)
    ctrls = [(0.0, 0.0, "forward"), (10.0, 0.0, "forward"), (10.0, 0.0, "forward"), (-10.0, 0.0, "forward")]

    def chord(a):  # exact arc: length s, heading change a deg
        s, th = 0.3 * (1 + 0.04 * min(abs(a), 12) / 12), math.radians(abs(a))
        return s if th == 0 else 2 * (s / th) * math.sin(th / 2)

    excess = 3 * 1.5 * (chord(10.0) / chord(0.0) - 1)
    expect = 4 + 0.05 * 30 / 20 + 0.2 * (10 + 0 + 20) / 20 + excess
    assert plan_cost(ctx, ctrls) == pytest.approx(expect, rel=1e-3)
    assert turn_flips(ctrls) == 1 and turn_flips([(5.0, 0.0, "forward"), (0.0, 0.0, "forward"),
                                                  (-5.0, 0.0, "forward")]) == 1


def test_wall_corner_few_turn_flips(default_lib):
    m = load_map(str(ROOT / "maps" / "wall_corner.yaml"))
    s = m.scenarios[0]
    ctx = PlanningContext(m, default_lib, PlannerOptions(smooth_evaluations=ROOMY), "robophysical")
    q = Query(s.start, s.goal, s.goal_tol_xy_m, min(s.goal_tol_theta_rad, math.pi))
    plan = plan_query(ctx, q)
    assert turn_flips(_ctl(plan)) <= WALL_CORNER_MAX_FLIPS
    # the final approach does not chatter: no flip among the last 6 cycles
    assert turn_flips(_ctl(plan)[-6:]) == 0
    assert plan.stats["turn_flips"] == turn_flips(_ctl(plan))
    independent_check(plan, default_lib, m)


@pytest.mark.parametrize("name", ["baffles", "narrow_corridor"])
def test_smoothing_lowers_cost_and_rechecks(name, default_lib):
    m = load_map(str(ROOT / "maps" / f"{name}.yaml"))
    s = m.scenarios[0]
    q = Query(s.start, s.goal, s.goal_tol_xy_m, min(s.goal_tol_theta_rad, math.pi))
    raw_ctx = PlanningContext(m, default_lib, PlannerOptions(smooth=False))
    ctx = PlanningContext(m, default_lib, PlannerOptions())
    raw = plan_query(raw_ctx, q)
    sm = plan_query(ctx, q)
    assert sm.stats["raw_cycles"] == raw.cycles  # the same search ran underneath
    assert plan_cost(ctx, _ctl(sm)) <= plan_cost(ctx, _ctl(raw)) + 1e-9
    assert turn_flips(_ctl(sm)) <= turn_flips(_ctl(raw))
    independent_check(sm, default_lib, m)


@pytest.fixture(scope="module")
def wall_corner_raw(default_lib):
    """The wall-corner context and query, and the search's raw (unsmoothed) controls."""
    m = load_map(str(ROOT / "maps" / "wall_corner.yaml"))
    s = m.scenarios[0]
    q = Query(s.start, s.goal, s.goal_tol_xy_m, min(s.goal_tol_theta_rad, math.pi))
    ctx = PlanningContext(m, default_lib, PlannerOptions(smooth=False), "robophysical")
    ctx.prepare()
    _ = ctx.run_grids
    return ctx, q, _ctl(plan_query(ctx, q))


def test_smoothing_counts_work_not_seconds(wall_corner_raw, monkeypatch):
    # the same budget on a machine 1000 x slower (every clock read 5 ms later) gives the same controls
    ctx, q, raw = wall_corner_raw
    fast = _smooth(ctx, q, raw, evaluations=60, time_limit_s=1e6)
    assert fast.stopped == "budget" and fast.evaluations == 60
    clock = iter(np.arange(0.0, 1e6, 0.005))
    monkeypatch.setattr(smooth.time, "thread_time", lambda: float(next(clock)))
    slow = _smooth(ctx, q, raw, evaluations=60, time_limit_s=1e6)
    assert slow.controls == fast.controls and slow.evaluations == 60 and slow.stopped == "budget"
    assert plan_cost(ctx, fast.controls) < plan_cost(ctx, raw)


def test_smoothing_runs_to_convergence_within_a_large_budget(wall_corner_raw):
    ctx, q, raw = wall_corner_raw
    res = _smooth(ctx, q, raw, evaluations=10**6, time_limit_s=1e6)
    assert res.stopped is None and 0 < res.evaluations < 10**6
    again = _smooth(ctx, q, raw, evaluations=res.evaluations, time_limit_s=1e6)
    assert again.controls == res.controls and again.stopped is None


def test_smoothing_safety_stop_is_reported(wall_corner_raw, monkeypatch):
    ctx, q, raw = wall_corner_raw
    clock = iter(np.arange(0.0, 1e6, 1.0))  # 1 s per clock read: the 2.5 s stop fires after two evaluations
    monkeypatch.setattr(smooth.time, "thread_time", lambda: float(next(clock)))
    res = _smooth(ctx, q, raw, evaluations=10**6, time_limit_s=2.5)
    assert res.stopped == "time limit" and res.evaluations <= 2
    assert plan_cost(ctx, res.controls) <= plan_cost(ctx, raw) + 1e-9


def test_planner_reports_the_smoothing_work(default_lib, caplog):
    m = load_map(str(ROOT / "maps" / "wall_corner.yaml"))
    s = m.scenarios[0]
    q = Query(s.start, s.goal, s.goal_tol_xy_m, min(s.goal_tol_theta_rad, math.pi))
    ctx = PlanningContext(m, default_lib, PlannerOptions(), "robophysical")
    a, b = plan_query(ctx, q), plan_query(ctx, q)
    assert [st.as_dict() for st in a.steps] == [st.as_dict() for st in b.steps]
    budget = max(48, math.ceil(0.12 * a.expansions))
    assert a.stats["smooth_evaluations"] == budget and a.stats["smooth_stopped"] == "budget"
    tiny = PlanningContext(m, default_lib, PlannerOptions(smooth_time_limit_s=1e-9), "robophysical")
    with caplog.at_level("WARNING", logger="arcnav.planning.planner"):
        p = plan_query(tiny, q)
    assert p.stats["smooth_stopped"] == "time limit"
    assert any("safety limit" in r.getMessage() for r in caplog.records)


def _raw_plan(name, lib):
    """A shipped scenario's query, an unsmoothing context, the search's controls and their chained poses."""
    from arcnav.planning.smooth import _chain

    m = load_map(str(ROOT / "maps" / f"{name}.yaml"))
    s = m.scenarios[0]
    q = Query(s.start, s.goal, s.goal_tol_xy_m, min(s.goal_tol_theta_rad, math.pi))
    ctx = PlanningContext(m, lib, PlannerOptions(smooth=False))
    ctrl = _ctl(plan_query(ctx, q))
    return q, ctx, ctrl, _chain(ctx.fine_tables, np.asarray(q.start, dtype=float), ctrl)


@pytest.mark.parametrize("name", ["baffles", "cluttered_room"])
def test_moved_cycle_bounds_agree_with_the_full_check(name, default_lib):
    # Oracle: CycleChecker.check_chain on every moved cycle. The kept bounds may only skip look-ups: on random
    # rigid moves of the rest of a real plan (0-0.3 m, 0-3 deg about a random cycle) free_moved says "free"
    # exactly when the full check does, and whatever it re-looks-up carries the full check's clearance.
    from arcnav.planning.smooth import _Clearances

    q, ctx, ctrl, poses = _raw_plan(name, default_lib)
    rng = np.random.default_rng(7)
    verdicts = set()
    skipped = 0
    for floor in (0.0, 0.05):
        cycles = ctx.cycles.with_floor(floor)
        clear = _Clearances(cycles, poses, ctrl)
        np.testing.assert_allclose(clear.clr, cycles.cycle_clearances(poses[:-1], ctrl))
        for _ in range(60):
            lo = int(rng.integers(1, len(ctrl)))
            shift = rng.uniform(-1, 1, 2) * rng.uniform(0.0, 0.3)
            turn = math.radians(rng.uniform(-3.0, 3.0)) * rng.integers(0, 2)
            moved = se2.compose(se2.compose(poses[lo], np.array([shift[0], shift[1], turn])),
                                se2.relative(poses[lo], poses[lo:-1]))
            got = clear.free_moved(lo, moved, ctrl[lo:])
            want = cycles.check_chain(moved, ctrl[lo:])
            assert (got is not None) == want
            verdicts.add(want)
            if got is not None and got[0].size:
                np.testing.assert_allclose(got[2], cycles.cycle_clearances(got[1], [ctrl[k] for k in got[0]]))
            if got is not None:
                skipped += len(ctrl) - lo - len(got[0])
    assert verdicts == {True, False}   # both outcomes were exercised
    assert skipped > 0                 # and the bounds did spare look-ups


@pytest.mark.parametrize("name", ["baffles", "cluttered_room"])
def test_compiled_look_ups_are_the_numpy_ones(name, default_lib):
    # Oracle: the numpy code of _best_tail and _two_runs (core=None). The compiled look-ups must give the same
    # answers on the same inputs, to the bit: the raw plan's tails, random targets near each window's end.
    pytest.importorskip("arcnav.planning._core")
    from arcnav.planning.core import load_core
    from arcnav.planning.smooth import _best_tail, _two_runs, _Work

    core = load_core()
    q, ctx, ctrl, poses = _raw_plan(name, default_lib)
    aim = q.region.aimed()
    cost = ctx.costs.plan_cost(ctrl)
    rng = np.random.default_rng(3)
    hits = 0
    for k_min in (len(ctrl) - 16, len(ctrl) - 4, len(ctrl) - 2):
        for cost0 in (cost, cost + 5.0):
            a = _best_tail(ctx.costs, ctx.cycles, ctx.fine_tables, aim, ctrl, poses, k_min, cost0, 1, _Work(10, 1e6))
            b = _best_tail(ctx.costs, ctx.cycles, ctx.fine_tables, aim, ctrl, poses, k_min, cost0, 1, _Work(10, 1e6),
                           core=core)
            assert a == b
            hits += a is not None
    for _ in range(150):
        L = int(rng.choice([2, 4, 8, 16]))
        i = int(rng.integers(0, len(ctrl) - L))
        d = ctrl[i][2]
        tgt = poses[i + L] + np.array([*rng.normal(0.0, 0.02, 2), rng.normal(0.0, 0.01)])
        prev = None if rng.random() < 0.3 else float(rng.uniform(-20, 20))
        nxt = None if rng.random() < 0.3 else float(rng.uniform(-20, 20))
        lever = float(rng.uniform(1.0, 3.0))
        a = _two_runs(ctx.costs, ctx.run_grids[d], poses[i], tgt, L, prev, nxt, lever)
        b = _two_runs(ctx.costs, ctx.run_grids[d], poses[i], tgt, L, prev, nxt, lever, core=core)
        assert a == b, (L, i)
        hits += a is not None
    assert hits > 20   # both kinds of answer were compared
