"""The backward search from the goal (GoalFlood): it closes on pockets the body cannot enter, reaches the
start whenever a plan exists, and turns a map-wide flood into a quick 'goal unreachable'."""
from __future__ import annotations

import math
from pathlib import Path

import pytest
from planning_fixtures import independent_check, small_library, wall_map

from arcnav.errors import NoSolutionError
from arcnav.planning.lattice import GoalFlood, GoalPocket, Lattice
from arcnav.planning.planner import plan_query
from arcnav.planning.problem import PlannerOptions, PlanningContext, Query

REAL = Path(__file__).resolve().parents[2] / "shared" / "maps-real"


@pytest.fixture(scope="module")
def lib():
    return small_library()


def test_narrow_gap_pocket_closes_without_the_start(lib):
    # a 0.35 m gap: the corridor grid lets the body centre through, the swept body does not fit
    ctx = PlanningContext(wall_map(gap_lo_m=4.0, gap_hi_m=4.35), lib, PlannerOptions(time_limit_s=1.0))
    ctx.prepare()
    q = Query((2.0, 4.2, 0.0), (12.0, 4.2, 0.0), 0.25, math.pi)
    f = GoalFlood(ctx, q, Lattice(0.3, 36))  # coarser than the planner's, to keep the test short
    f.step(200_000)
    assert f.closed and not f.near(q.start)
    assert f.reached > 1000  # it did explore the goal's side of the wall
    with pytest.raises(NoSolutionError):
        plan_query(ctx, q)


@pytest.mark.parametrize("goal", [(12.0, 2.0, 0.0), (12.0, 6.5, math.pi / 2)])
def test_flood_reaches_the_start_of_every_solvable_query(lib, goal):
    ctx = PlanningContext(wall_map(), lib, PlannerOptions())
    ctx.prepare()
    q = Query((2.0, 2.0, 0.0), goal, 0.25, math.radians(30))
    plan = plan_query(ctx, q)  # solvable
    independent_check(plan, lib, ctx.map)
    f = GoalFlood(ctx, q, Lattice(ctx.cell_m, ctx.opts.heading_bins))
    while not f.near(q.start) and not f.closed and f.expansions < 300_000:
        f.step(2000)
    assert f.near(q.start)  # backward from the goal, the flood finds the start (it never closes first)


def test_berlin_pocket_is_reported_within_the_time_limit():
    path = REAL / "Berlin_0_256.map"
    if not path.exists():
        pytest.skip("../shared/maps-real is not beside the checkout")
    from arcnav.maps import load_map
    from arcnav.primitives.library import default_library_path, load_library

    ctx = PlanningContext(load_map(str(path), resolution_m=0.5), load_library(default_library_path()),
                          PlannerOptions(time_limit_s=20.0), "default")
    # the street at (120, 64) is cut off for the swept body; the corridor grid connects it
    with pytest.raises(GoalPocket, match="goal unreachable: searched backward") as exc:
        plan_query(ctx, Query((5.0, 64.0, 0.0), (120.0, 64.0, 0.0), 0.25, math.pi))
    assert "time limit" not in exc.value.reason
    # from inside the pocket the forward search exhausts on its own
    with pytest.raises(NoSolutionError, match="exhausted"):
        plan_query(ctx, Query((120.0, 64.0, math.pi), (5.0, 64.0, math.pi), 0.25, math.pi))


@pytest.mark.parametrize("case", ["pocket", "open"])
def test_compiled_flood_is_the_python_flood(lib, case):
    # Oracle: the Python flood (numpy batches, a set of keys). The compiled one must take the same batches in
    # the same order: the same poses reached after every step, the same closing step, the same "near".
    pytest.importorskip("arcnav.planning._core")
    gap = (4.0, 4.35) if case == "pocket" else (3.0, 5.0)
    runs = {}
    for core in ("python", "compiled"):
        ctx = PlanningContext(wall_map(gap_lo_m=gap[0], gap_hi_m=gap[1]), lib, PlannerOptions(search_core=core))
        ctx.prepare()
        q = Query((2.0, 4.2, 0.0), (12.0, 4.2, 0.0), 0.25, math.radians(30) if case == "open" else math.pi)
        f = GoalFlood(ctx, q, Lattice(0.3, 36))
        assert (f._flood is not None) == (core == "compiled")
        trace = []
        for _ in range(40):
            closed = f.step(500)
            trace.append((f.reached, f.expansions, closed, f.near(q.start), f.near((11.0, 4.0, 3.0))))
            if closed:
                break
        runs[core] = trace
    assert runs["compiled"] == runs["python"]
    assert runs["python"][-1][2] == (case == "pocket")
