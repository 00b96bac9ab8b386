"""The independent re-check rejects broken plans: chaining, goal, collision."""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
import shapely
from planning_fixtures import small_library, wall_map
from shapely import affinity

from arcnav.planning.plan import Plan, make_steps, plan_path
from arcnav.planning.planner import plan_query
from arcnav.planning.problem import PlannerOptions, PlanningContext, Query
from arcnav.planning.verify import verify_plan


@pytest.fixture(scope="module")
def solved():
    lib = small_library()
    ctx = PlanningContext(wall_map(), lib, PlannerOptions(), "small")
    plan = plan_query(ctx, Query((2.0, 6.5, 0.0), (11.0, 6.5, 0.0), 0.25, math.pi))
    return ctx, plan


def test_valid_plan_passes(solved):
    ctx, plan = solved
    rep = verify_plan(plan, ctx)
    assert rep.ok and rep.checked_cycles == plan.cycles


def test_broken_chain_is_reported(solved):
    ctx, plan = solved
    steps = list(plan.steps)
    k = len(steps) // 2
    s = steps[k]
    steps[k] = dataclasses.replace(s, end_pose=(s.end_pose[0] + 0.01, s.end_pose[1], s.end_pose[2]))
    rep = verify_plan(plan.replace(steps=tuple(steps)), ctx)
    assert not rep.ok and any(f"step {k} end" in p for p in rep.problems)


def test_goal_missed_is_reported(solved):
    ctx, plan = solved
    rep = verify_plan(plan.replace(steps=plan.steps[:-3]), ctx)
    assert not rep.ok and any("goal tolerance" in p for p in rep.problems)


def test_collision_is_reported(solved):
    ctx, plan = solved
    # drive straight at the wall from 1 m before it
    steps = make_steps(ctx.index, (6.0, 2.0, 0.0), [(0.0, 0.0, "forward")] * 6)
    bad = plan.replace(start=(6.0, 2.0, 0.0), goal=steps[-1].end_pose, steps=steps,
                       path=plan_path(ctx.index, steps, (6.0, 2.0, 0.0)))
    rep = verify_plan(bad, ctx, body_poses=True)
    assert not rep.ok and any("collides" in p for p in rep.problems)


def _placed(fp, pose):
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return affinity.affine_transform(fp, [c, -s, s, c, pose[0], pose[1]])


def test_clearance_and_first_collision_against_shapely(solved):
    # oracle: shapely distances of every step's footprint placed at its start pose (the wall and the map edge)
    ctx, plan = solved
    m = ctx.map
    x0, y0, x1, y1 = m.bounds
    blocked = shapely.union(m.obstacles, shapely.box(x0 - 5, y0 - 5, x1 + 5, y1 + 5).difference(shapely.box(x0, y0, x1, y1)))
    placed = [_placed(ctx.cycles.footprint(st.control), st.start_pose) for st in plan.steps]
    rep = verify_plan(plan, ctx)
    assert rep.min_clearance_m == pytest.approx(float(np.min(shapely.distance(placed, blocked))), abs=1e-6)
    steps = make_steps(ctx.index, (5.0, 2.0, 0.0), [(0.0, 0.0, "forward")] * 8)
    bad = plan.replace(start=(5.0, 2.0, 0.0), goal=steps[-1].end_pose, steps=steps,
                       path=plan_path(ctx.index, steps, (5.0, 2.0, 0.0)))
    rep = verify_plan(bad, ctx)
    first = min(int(p.split()[1]) for p in rep.problems if "collides" in p)
    hits = shapely.intersects([_placed(ctx.cycles.footprint(st.control), st.start_pose) for st in steps], blocked)
    assert not rep.ok and hits[first] and not hits[:first].any()


REAL = Path(__file__).resolve().parents[1].parent / "shared" / "maps-real"


@pytest.mark.skipif(not REAL.is_dir(), reason="needs ../shared/maps-real beside the repository")
@pytest.mark.parametrize("name,res", [("warehouse.yaml", None), ("Berlin_0_256.map", 0.5)])
def test_pruned_clearance_is_every_cycles_least(name, res):
    # the verification takes cycles by their conservative clearance and stops early: its result must be the
    # least FCL distance over every cycle, and each cycle's bound must be below its own FCL distance
    from arcnav.maps import load_map
    from arcnav.primitives.library import default_library_path, load_library

    m = load_map(REAL / name, resolution_m=res)
    ctx = PlanningContext(m, load_library(default_library_path()), PlannerOptions(), "default")
    ctx.prepare()
    rng = np.random.default_rng(3)
    free = np.argwhere(~m.occupied)
    cells = free[rng.integers(0, len(free), 400)]
    xy = m.cell_center(cells[:, 0], cells[:, 1])
    poses = np.c_[xy, rng.uniform(-math.pi, math.pi, len(xy))]
    succ = ctx.successors
    ctrls = [succ.control(int(i)) for i in rng.integers(0, len(succ.displacements), len(xy))]
    lb = ctx.cycles.cycle_clearances(poses, ctrls)
    n_checked = 0
    for p, c, b in zip(poses, ctrls, lb, strict=True):
        fp = ctx.cycles.footprint(c)
        if not ctx.exact.collides(fp, p):
            assert b <= ctx.exact.min_distance_m(fp, p) + 1e-9
            n_checked += 1
    assert n_checked > 50
    # a plan's least clearance, pruned, against the distance of every one of its cycles: chains of 12 random
    # cycles from random poses, kept when the search's checker passes them
    plan = None
    for k in np.argsort(-lb):
        seq = [succ.control(int(i)) for i in rng.integers(0, len(succ.displacements), 12)]
        steps = make_steps(ctx.index, tuple(poses[k]), seq)
        if ctx.cycles.check_chain(np.array([st.start_pose for st in steps]), seq):
            plan = Plan(map=name, library="default", planner="test", start=tuple(poses[k]), goal=steps[-1].end_pose,
                        goal_tol_xy_m=0.25, goal_tol_theta_rad=0.25, steps=steps,
                        path=plan_path(ctx.index, steps, tuple(poses[k])), planning_time_s=0.0, expansions=0)
            break
    assert plan is not None
    every = [ctx.exact.min_distance_m(ctx.cycles.footprint(st.control), st.start_pose) for st in plan.steps]
    rep = verify_plan(plan, ctx)
    assert rep.ok and rep.min_clearance_m == pytest.approx(min(every), abs=1e-12)
