"""The independent re-check rejects broken plans: chaining, goal, collision."""
from __future__ import annotations

import dataclasses
import math

import pytest
from planning_fixtures import small_library, wall_map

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
