"""The default planner end to end on maps with known structure, re-checked independently."""
from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from planning_fixtures import grid_map, independent_check, open_map, small_library, wall_map

from arcnav.errors import InputError, NoSolutionError
from arcnav.planning.heuristics import CorridorGrid
from arcnav.planning.planner import plan_query
from arcnav.planning.problem import PlannerOptions, PlanningContext, Query, risk_margin_m, select_successors
from arcnav.planning.verify import verify_plan
from arcnav.primitives.library import Sigma


@pytest.fixture(scope="module")
def lib():
    return small_library()


@pytest.fixture(scope="module")
def wall_ctx(lib):
    return PlanningContext(wall_map(), lib, PlannerOptions(), "small")


def test_open_map_reaches_goal_and_rechecks(lib):
    ctx = PlanningContext(open_map(), lib, PlannerOptions(), "small")
    q = Query((1.5, 4.0, 0.0), (10.0, 4.0, 0.0), 0.25, math.pi)
    plan = plan_query(ctx, q)
    independent_check(plan, lib, ctx.map)
    # a straight shot: 8.5 m at 0.3 m per cycle needs at least 28 cycles, and a good plan not many more
    assert 28 <= plan.cycles <= 32
    assert plan.direction_changes == 0


def test_wall_gap_detour(lib, wall_ctx):
    q = Query((2.0, 2.0, 0.0), (12.0, 2.0, 0.0), 0.25, math.radians(30))
    plan = plan_query(wall_ctx, q)
    independent_check(plan, lib, wall_ctx.map)
    # it must pass the wall through the gap (5 m < y < 8 m)
    crossing = [p for p, n in itertools.pairwise(plan.path) if p[0] < 7.15 <= n[0]]
    assert crossing and all(5.0 < p[1] < 8.0 for p in crossing)
    rep = verify_plan(plan, wall_ctx, body_poses=True)
    assert rep.ok, rep.problems
    assert rep.min_clearance_m is not None and rep.min_clearance_m > 0


def test_weight_one_is_no_worse_than_greedy(lib, wall_ctx):
    q = Query((2.0, 2.0, 0.0), (12.0, 2.0, 0.0), 0.25, math.pi)
    greedy = plan_query(PlanningContext(wall_ctx.map, lib, PlannerOptions(weight=3.0)), q)
    exact = plan_query(PlanningContext(wall_ctx.map, lib, PlannerOptions(weight=1.0, time_limit_s=30)), q)
    assert exact.cycles <= greedy.cycles + 1  # +1: the continuous-A3 final approach is not part of the cost
    assert exact.expansions >= greedy.expansions


def test_no_backward_plans_forward_only(lib, wall_ctx):
    ctx = PlanningContext(wall_ctx.map, lib, PlannerOptions(backward=False))
    assert all(p.direction == "forward" for p in ctx.successors.primitives)
    plan = plan_query(ctx, Query((2.0, 2.0, math.pi), (12.0, 2.0, 0.0), 0.25, math.pi))
    assert all(s.direction == "forward" for s in plan.steps)
    independent_check(plan, lib, ctx.map)


def test_unreachable_goal_exits_with_reason(lib):
    m = wall_map(gap_lo_m=9.0, gap_hi_m=9.5)  # no gap at all inside the 8 m map
    ctx = PlanningContext(m, lib, PlannerOptions())
    with pytest.raises(NoSolutionError, match="unreachable"):
        plan_query(ctx, Query((2.0, 2.0, 0.0), (12.0, 2.0, 0.0), 0.25, math.pi))
    grid = ctx.corridor
    assert isinstance(grid, CorridorGrid)


def test_gap_narrower_than_the_body_is_unreachable(lib):
    # a 0.35 m gap: wider than the body (0.3 m), narrower than body plus clearance margins
    m = wall_map(gap_lo_m=4.0, gap_hi_m=4.35)
    ctx = PlanningContext(m, lib, PlannerOptions(time_limit_s=1.0))
    with pytest.raises(NoSolutionError):
        plan_query(ctx, Query((2.0, 4.2, 0.0), (12.0, 4.2, 0.0), 0.25, math.pi))


def test_start_within_goal_is_an_empty_plan(lib):
    ctx = PlanningContext(open_map(), lib, PlannerOptions())
    plan = plan_query(ctx, Query((3.0, 3.0, 0.0), (3.1, 3.0, 0.0), 0.25, math.pi))
    assert plan.cycles == 0 and plan.path.shape == (1, 3)


def test_successor_subset_and_bad_options(lib):
    succ = select_successors(lib, PlannerOptions(a3_step_deg=5.0))
    fwd = sorted(p.a3_deg for p in succ if p.direction == "forward")
    assert fwd == [-20.0, -15.0, -10.0, -5.0, 0.0, 5.0, 10.0, 15.0, 20.0]
    with pytest.raises(InputError):
        select_successors(lib, PlannerOptions(k1=0.7))
    with pytest.raises(InputError):
        PlannerOptions(weight=0.5)


def test_risk_margin_keeps_k_sigma_clearance():
    sig = Sigma(dx_m=0.01, dy_m=0.02, dtheta_rad=math.radians(1.0))
    lib = small_library(sigma=sig)
    m = wall_map(gap_lo_m=4.0, gap_hi_m=5.6)
    q = Query((2.0, 2.0, 0.0), (12.0, 2.0, 0.0), 0.3, math.pi)
    base = PlanningContext(m, lib, PlannerOptions(risk_k=0.0))
    risky = PlanningContext(m, lib, PlannerOptions(risk_k=3.0, time_limit_s=10.0))
    expected = 3.0 * (math.hypot(0.01, 0.02) + math.radians(1.0) * 0.5)
    assert risky.margin_m == pytest.approx(expected)
    assert risk_margin_m(lib, risky.successors.primitives, 0.0) == 0.0
    p0 = plan_query(base, q)
    p3 = plan_query(risky, q)
    independent_check(p3, lib, m)
    # every cycle of the risk-aware plan keeps the margin: its K=0 footprints stay `margin` away
    clear = min(base.exact.min_distance_m(base.cycles.footprint(s.control), s.start_pose)
                for s in p3.steps)
    assert clear >= risky.margin_m - 1e-6
    assert p3.stats["min_clearance_m"] is not None
    # with a huge K the gap closes: no plan
    wide = PlanningContext(m, lib, PlannerOptions(risk_k=25.0, time_limit_s=2.0))
    with pytest.raises(NoSolutionError):
        plan_query(wide, q)
    assert p0.cycles > 0


def test_heading_constrained_goal(lib, wall_ctx):
    q = Query((2.0, 6.5, 0.0), (12.0, 6.5, math.pi / 2), 0.3, math.radians(15))
    plan = plan_query(wall_ctx, q)
    independent_check(plan, lib, wall_ctx.map)


def test_search_tree_is_recorded(lib):
    ctx = PlanningContext(open_map(), lib, PlannerOptions())
    plan = plan_query(ctx, Query((1.5, 4.0, 0.0), (6.0, 4.0, 0.0), 0.25, math.pi), record_tree=True)
    tree = plan.tree
    assert tree.ndim == 3 and tree.shape[1:] == (2, 2) and len(tree) >= plan.cycles


def test_random_cluttered_queries_are_verified(lib):
    rng = np.random.default_rng(7)
    occ = np.zeros((80, 120), bool)
    for _ in range(14):
        r, c = rng.integers(0, 80), rng.integers(20, 100)
        occ[max(0, r - 3):r + 3, max(0, c - 3):c + 3] = True
    m = grid_map(occ, 0.1)
    ctx = PlanningContext(m, lib, PlannerOptions(time_limit_s=5.0))
    solved = 0
    for _ in range(4):
        q = Query((1.0, float(rng.uniform(1.5, 6.5)), 0.0), (11.0, float(rng.uniform(1.5, 6.5)), 0.0), 0.25, math.pi)
        try:
            plan = plan_query(ctx, q)
        except NoSolutionError:
            continue
        solved += 1
        independent_check(plan, lib, m)
    assert solved >= 3


def test_coarse_lattice_fallback_after_budget(lib, wall_ctx):
    ctx = PlanningContext(wall_ctx.map, lib, PlannerOptions(fine_expansion_budget=5))
    q = Query((2.0, 2.0, 0.0), (12.0, 2.0, 0.0), 0.25, math.pi)
    plan = plan_query(ctx, q)
    assert plan.expansions > 5  # the budget ran out, a later phase found the plan
    independent_check(plan, lib, ctx.map)
