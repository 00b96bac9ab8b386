"""The compiled search core against its Python reference, and the motion table against independent oracles."""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from planning_fixtures import grid_map, open_map, small_library, wall_map

from arcnav import se2
from arcnav.errors import NoSolutionError
from arcnav.planning import core as core_mod
from arcnav.planning.core import CoreBuildError, load_core
from arcnav.planning.lattice import (
    ExpansionBudget,
    GoalFlood,
    Lattice,
    SearchLimits,
    build_heuristic,
    lattice_search,
)
from arcnav.planning.ompl_adapter import CurvePath
from arcnav.planning.problem import PlannerOptions, PlanningContext, Query


@pytest.fixture(scope="module")
def lib():
    return small_library()


def _ctx(m, lib, **kw):
    return PlanningContext(m, lib, PlannerOptions(**kw), "small")


def _search(ctx, q, core, budget=None, flood=False, record_tree=False, lattice=None):
    """One lattice search (the fine lattice) with ``core``: (controls, expansions, tree) or the error's text."""
    c = ctx.with_options(replace(ctx.opts, search_core=core))
    heur = build_heuristic(c, q, None)
    lat = lattice or Lattice(c.cell_m, c.opts.heading_bins)
    lim = SearchLimits(deadline=math.inf, time_limit_s=1e9, max_expansions=200_000, expansion_budget=budget)
    path = CurvePath(c.successors.r_min_m, True)
    fl = GoalFlood(c, q, lat) if flood else None
    try:
        r = lattice_search(c, q, heur, lat, lim, curve_path=path, record_tree=record_tree, goal_flood=fl)
    except ExpansionBudget as exc:
        return ("budget", exc.expansions)
    except NoSolutionError as exc:
        return ("error", exc.reason)
    return (tuple(r.controls), r.expansions, None if r.tree is None else np.asarray(r.tree))


QUERIES = {
    "open-any": ("open", Query((1.5, 4.0, 0.0), (10.0, 5.0, 0.0), 0.25, math.pi)),
    "open-heading": ("open", Query((1.5, 4.0, 0.0), (9.0, 2.0, math.radians(-120)), 0.25, 0.25)),
    "behind": ("open", Query((6.0, 4.0, 0.0), (4.5, 4.0, math.pi), 0.25, 0.25)),
    "wall": ("wall", Query((2.0, 2.0, 0.0), (12.0, 2.0, 0.0), 0.25, math.radians(30))),
    "wall-any": ("wall", Query((2.0, 6.5, math.pi), (12.0, 1.5, 0.0), 0.3, math.pi)),
}


@pytest.mark.parametrize("name", sorted(QUERIES))
@pytest.mark.parametrize("opts", [{}, {"clearance_cost": 0.0}, {"motion_heuristic": False, "clearance_cost": 2.0}],
                         ids=["default", "no-clearance", "no-motion"])
def test_compiled_plans_are_the_python_plans(lib, name, opts):
    which, q = QUERIES[name]
    if opts.get("motion_heuristic") is False and q.tol_theta_rad < math.pi:
        opts = {**opts, "motion_heuristic": True}  # (without the table a goal heading runs the reference anyway)
    m = open_map() if which == "open" else wall_map()
    ctx = _ctx(m, lib, **opts)
    a = _search(ctx, q, "python", record_tree=True)
    b = _search(ctx, q, "compiled", record_tree=True)
    assert a[0] == b[0] and a[1] == b[1]
    if a[0] not in ("budget", "error"):
        assert len(a[0]) > 0
        np.testing.assert_array_equal(a[2], b[2])  # the same nodes in the same order


def test_budget_and_pocket_stop_alike(lib):
    # a 0.4 m gap the body centre passes and the swept body does not: the budget fires at the same expansion,
    # and the goal flood says the same
    ctx = _ctx(wall_map(gap_lo_m=4.0, gap_hi_m=4.4), lib)
    q = Query((2.0, 4.2, 0.0), (12.0, 4.2, 0.0), 0.25, math.pi)
    assert _search(ctx, q, "python", budget=128) == _search(ctx, q, "compiled", budget=128) == ("budget", 128)
    lat = Lattice(0.3, 36)
    a, b = _search(ctx, q, "python", flood=True, lattice=lat), _search(ctx, q, "compiled", flood=True, lattice=lat)
    assert a == b and a[0] == "error" and ("pocket" in a[1] or "exhausted" in a[1])  # whichever ends first, both


def test_start_blocked_said_alike(lib):
    occ = np.zeros((40, 40), bool)
    occ[:, 22:] = True
    ctx = _ctx(grid_map(occ), lib, motion_heuristic=False)
    q = Query((1.6, 2.0, 0.0), (0.6, 2.0, math.pi), 0.25, math.pi)
    a, b = _search(ctx, q, "python"), _search(ctx, q, "compiled")
    assert a == b


def test_compiled_flood_check_is_the_python_check(lib):
    ctx = _ctx(wall_map(), lib)
    rng = np.random.default_rng(3)
    n = len(ctx.successors)
    P = np.stack([rng.uniform(-0.5, 15.5, (50, n)), rng.uniform(-0.5, 8.5, (50, n)), rng.uniform(-4, 4, (50, n))], -1)
    want = ctx.cycles.batch.check_each(P)
    cs = np.stack([np.cos(P[..., 2]), np.sin(P[..., 2])], -1)
    got = load_core().check_each(ctx.core_discs, P, cs)
    np.testing.assert_array_equal(want, got)
    assert 0 < want.sum() < want.size


def test_clearance_is_zero_or_more_exactly_where_free(lib):
    ctx = _ctx(wall_map(), lib)
    ck = ctx.cycles.batch
    rng = np.random.default_rng(5)
    for _ in range(200):
        p = (rng.uniform(0, 15), rng.uniform(0, 8), rng.uniform(-math.pi, math.pi))
        np.testing.assert_array_equal(ck.clearance_all(p) >= 0, ck.check_all(p))


def test_compiled_heuristic_is_the_reference(lib):
    ctx = _ctx(wall_map(), lib)
    rng = np.random.default_rng(11)
    for q in (Query((2.0, 2.0, 0.0), (12.0, 2.0, 0.3), 0.25, 0.25), Query((2.0, 2.0, 0.0), (9.0, 6.0, 0.0), 0.3, math.pi)):
        h, _ = build_heuristic(ctx, q, None)
        spec = {"discs": ctx.core_discs, "corridor": core_mod.corridor_spec(h), "motion": h.motion_spec()}
        lc = _bare_core(ctx, q, spec)
        for _ in range(300):
            x, y, t = rng.uniform(0, 15), rng.uniform(0, 8), rng.uniform(-math.pi, math.pi)
            b = int(rng.integers(-1, 2))
            want = max(float(h.of_xyt(np.array([x]), np.array([y]), np.array([t]))[0]),
                       h.motion_cycles(x, y, t, math.cos(t), math.sin(t), b))
            assert lc.heuristic_of(x, y, t, b) == want


def _bare_core(ctx, q, spec):
    succ = ctx.successors
    D = succ.displacements
    full = dict(spec, dx=D[:, 0].copy(), dy=D[:, 1].copy(), dth=D[:, 2].copy(), cost=ctx.costs.successor_costs.copy(),
                a3=np.array([p.a3_deg for p in succ.primitives]), bwd=succ.is_backward.astype(np.int8), weight=1.5,
                steer_per_deg=0.0, dir_change=3.0, clearance_cost=0.0, clearance_m=1.0, key_ox=0.0, key_oy=0.0,
                key_inv_cell=10.0, key_inv_bin=10.0, key_bins=72, key_width=1000, gx=q.goal[0], gy=q.goal[1],
                gth=q.goal[2], tol2=0.01, theta_free=True, tol_theta=math.pi, reach2=0.0, curve_on=False,
                curve_window=0.0, record_tree=False, sx=q.start[0], sy=q.start[1], sth=q.start[2])
    return load_core().LatticeCore(full)


# -- the motion table ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def table(lib):
    return _ctx(open_map(), lib).motion_table


def test_table_is_zero_at_the_goal_and_finite_about_it(table):
    assert table.cost_to_go((0.0, 0.0, 0.0)) == 0.0
    assert np.isfinite(table.table).mean() > 0.97


def test_table_straight_ahead_is_the_cycle_count(lib, table):
    # exact arcs of 0.3 m: d metres straight behind the goal is d / 0.3 straight cycles (cost 1 each), give or
    # take the table's optimism of about a cell (the min filter)
    for d in (0.9, 1.8, 3.0):
        v = table.cost_to_go((-d, 0.0, 0.0), direction=0)
        assert d / 0.3 - 1.0 <= v <= d / 0.3 + 0.01, (d, v)
        # and in front of the goal, facing it the other way: backward cycles (1.5 each)
        assert table.cost_to_go((d, 0.0, 0.0), direction=1) == pytest.approx(1.5 * d / 0.3, abs=1.6)


def test_table_is_mirror_symmetric(lib, table):
    # the library is symmetric in A3: (x, y, theta) and (x, -y, -theta) cost the same, up to the cells' rounding
    # (a hybrid table is not exactly symmetric: a cell keeps the pose it was first reached with)
    rng = np.random.default_rng(2)
    diffs = []
    for _ in range(300):
        x, y, t = rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-3, 3)
        a, b = table.cost_to_go((x, y, t)), table.cost_to_go((x, -y, -t))
        if np.isfinite(a) and np.isfinite(b):
            diffs.append(abs(a - b))
    assert np.median(diffs) < 0.1 and np.percentile(diffs, 95) < 1.0


def test_table_is_a_near_lower_bound_of_the_optimal_plan(lib, table):
    # an optimal search (weight 1, no steering or clearance terms) on an empty map: its cost is at least the table's
    # value less the table's optimism (a cell and a bin) and the goal tolerance
    ctx = _ctx(open_map(14, 14), lib, weight=1.0, steer_change_cost=0.0, clearance_cost=0.0, smooth=False,
               fine_expansion_budget=None)
    costs = ctx.costs
    rng = np.random.default_rng(7)
    for _ in range(4):
        g = (7.0, 7.0, float(rng.uniform(-math.pi, math.pi)))
        rel = (float(rng.uniform(-2.5, 2.5)), float(rng.uniform(-2.5, 2.5)), float(rng.uniform(-math.pi, math.pi)))
        s = se2.compose_one(g, rel)
        q = Query(tuple(float(v) for v in s), g, 0.25, 0.25)
        res = _search(ctx, q, "compiled")
        assert res[0] not in ("budget", "error"), res
        steps = res[0]
        bwd = [c.direction != steps[0].direction for c in steps]
        cost = sum(float(costs.cycle(c.a3_deg, c.direction)) for c in steps) + costs.direction_change_cost * sum(
            1 for a, b in zip(steps, steps[1:], strict=False) if a.direction != b.direction)
        v = table.cost_to_go(rel)
        assert cost >= v - (0.25 / 0.3 + 2.0), (rel, cost, v, bwd)


def test_core_refuses_a_stale_build(tmp_path, monkeypatch):
    src = tmp_path / "core.cpp"
    src.write_text("// not the source this module was built from\n")
    monkeypatch.setattr(core_mod, "_SOURCE", src)
    with pytest.raises(CoreBuildError, match="pip install -e"):
        load_core()


def test_core_is_built_from_this_source():
    # the editable install's module carries the hash of the csrc/core.cpp beside it
    if not core_mod._SOURCE.is_file():
        pytest.skip("not an editable install")
    assert load_core().SOURCE_HASH != "unknown"


def test_the_corridor_heuristic_counts_cost_per_metre_not_cycles():
    # a library whose turning cycles travel 40 % farther than straight ones (and cost more, the arc excess):
    # the heuristic's metres per cycle of cost is the straight cycle's, and it still bounds an optimal plan
    from arcnav.primitives.analytic import analytic_library

    lib = analytic_library(body_length_m=1.0, body_width_m=0.3, a3_deg=tuple(np.arange(-20.0, 20.5, 1.0)),
                           step_m=lambda a: 0.3 * (1.0 + 0.4 * abs(a) / 20.0), n_poses=17)
    ctx = _ctx(open_map(14, 8), lib, weight=1.0, steer_change_cost=0.0, clearance_cost=0.0, smooth=False,
               fine_expansion_budget=None, motion_heuristic=False)
    q = Query((1.5, 4.0, 0.0), (11.5, 4.0, 0.0), 0.25, math.pi)
    h, _ = build_heuristic(ctx, q, None)
    assert h.inv_step == pytest.approx(1.0 / 0.3, rel=1e-6)  # the straight cycle: 0.3 m for a cost of 1
    res = _search(ctx, q, "compiled")
    cost = sum(float(ctx.costs.cycle(c.a3_deg, c.direction)) for c in res[0])
    assert cost >= float(h(np.array([q.start]))[0])
