"""The independent re-check rejects broken plans: chaining, goal, collision."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import shapely
from planning_fixtures import small_library, wall_map
from shapely import affinity

from arcnav.planning.plan import make_steps, plan_path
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
