"""The planning service (planning/service.py): contexts prepared once, plans equal to a fresh planner's,
the ``arcnav.serve`` request protocol, and doorways on generated building floors."""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from planning_fixtures import independent_check, small_library, wall_map

from arcnav.maps import load_map
from arcnav.maps.floorplan import door_queries, generate_floor, write_ros_map
from arcnav.planning.planner import plan_query
from arcnav.planning.problem import PlannerOptions, PlanningContext, Query
from arcnav.planning.service import SERVE_FORMAT, SERVE_VERSION, Planner, PlanRequest, handle_request
from arcnav.primitives.library import default_library_path, load_library

START, GOAL = (1.5, 2.0, 0.0), (10.0, 6.0, 0.0)


@pytest.fixture(scope="module")
def lib():
    return small_library()


@pytest.fixture(scope="module")
def wall():
    return wall_map()


def _steps(plan):
    return [(s.primitive, s.a3_deg, s.direction, tuple(np.round(s.end_pose, 9))) for s in plan.steps]


def test_a_plan_costs_one_preparation_per_map_and_equals_a_fresh_planners(lib, wall):
    svc = Planner(lib, PlannerOptions(time_limit_s=5.0))
    p1 = svc.plan(wall, PlanRequest.of(START, GOAL, tol_xy_m=0.3))
    p2 = svc.plan(wall, PlanRequest.of(START, GOAL, tol_xy_m=0.3))
    p3 = svc.plan(wall, PlanRequest.of(START, GOAL, tol_xy_m=0.3,   # a search-only change: same context
                                       options=replace(svc.options, weight=2.0)))
    assert svc.contexts_built == 1
    fresh = PlanningContext(wall, lib, PlannerOptions(time_limit_s=5.0))
    fresh.prepare()
    ref = plan_query(fresh, Query(START, GOAL, 0.3), "lattice")  # the default heading tolerance, as svc.plan's
    assert _steps(p1) == _steps(p2) == _steps(ref)
    for p in (p1, p3):
        independent_check(p, lib, wall)
    svc.plan(wall, PlanRequest.of(START, GOAL, tol_xy_m=0.3,        # the footprints differ: a new context
                                  options=replace(svc.options, backward=False)))
    assert svc.contexts_built == 2


def test_least_recently_used_contexts_are_dropped(lib):
    svc = Planner(lib, max_contexts=2)
    maps = [wall_map(gap_lo_m=g, gap_hi_m=g + 3.0) for g in (4.0, 4.5, 5.0)]
    for m in maps:
        svc.context(m)
    assert svc.contexts_built == 3
    svc.context(maps[2])
    assert svc.contexts_built == 3
    svc.context(maps[0])                      # dropped when the third came in
    assert svc.contexts_built == 4
    assert svc.lookup(("id", id(maps[1]))) is None


def _req(**kw):
    return {"id": 7, "start": list(START), "goal": list(GOAL), "goal_tolerance": {"xy_m": 0.3, "theta_rad": math.pi},
            **kw}


def test_the_serve_protocol_answers_plans_and_names_bad_requests(lib, wall):
    svc = Planner(lib, PlannerOptions(time_limit_s=5.0))
    maps = {"wall": (wall, "wall.yaml")}
    r = handle_request(svc, _req(), maps, "wall")
    assert (r["format"], r["version"], r["id"], r["status"]) == (SERVE_FORMAT, SERVE_VERSION, 7, "solved")
    doc = r["plan"]
    assert doc["format"] == "arcnav.plan" and doc["map"] == "wall.yaml" and doc["status"] == "solved"
    assert len(doc["steps"]) > 0 and doc["steps"][-1]["end_pose"][0] > 8.0
    assert handle_request(svc, {"op": "ping"}, maps, "wall")["status"] == "ok"
    bad = [
        ({"start": [0, 0], "goal": [1, 1, 0]}, "start"),
        ({"start": [1.5, 2.0, "x"], "goal": [1, 1, 0]}, "start"),
        ({"start": [1.5, 2.0, float("nan")], "goal": [1, 1, 0]}, "start"),
        (_req(map="nowhere"), "unknown map"),
        (_req(speed=3), "unknown key"),
        (_req(op="fly"), "op"),
        (_req(goal_tolerance={"xy_m": -1, "theta_rad": 1}), "goal_tolerance"),
        (_req(goal_tolerance={"xy_m": 0.3, "any_heading": "yes"}), "goal_tolerance: any_heading"),
        (_req(goal_tolerance={"xy_m": 0.3, "theta_deg": 20}), "goal_tolerance: unknown key"),
        (_req(goal_tolerance={"any_heading": True, "theta_rad": 0.2}), "contradicts"),
        (_req(goal_tolerance=[0.3, 0.2]), "goal_tolerance"),
        (_req(backward="yes"), "backward"),
        (_req(planner="dijkstra9"), "dijkstra9"),
        (_req(start=[-5.0, 2.0, 0.0]), "outside the map"),
        (_req(planner="ompl-rrtconnect", seed=-1), "seed"),
        (_req(goal=[10.0, 2.0, 90.0]), "headings are radians"),    # degrees typed into a radian field
        (_req(start=[1.5, 2.0, -400.0]), "would be -6.9813 rad"),
        ([1, 2, 3], "JSON object"),
    ]
    for req, word in bad:
        r = handle_request(svc, req, maps, "wall")
        assert r["status"] == "error", (req, r)
        assert word in r["error"] and "\n" not in r["error"], (req, r)
    r = handle_request(svc, _req(goal=[7.15, 2.0, 0.0]), maps, "wall")   # inside the wall
    assert r["status"] == "error" and "goal" in r["error"]
    r = handle_request(svc, _req(time_limit_s=0.001, goal=[10.0, 1.0, 0.0]), maps, "wall")
    assert r["status"] in ("no_plan", "solved")
    assert svc.contexts_built == 1


@pytest.fixture(scope="module")
def shipped():
    return load_library(default_library_path())


@pytest.mark.parametrize("seed", [3, 11])
def test_the_default_planner_goes_through_doors_of_generated_floors(shipped, seed, tmp_path):
    """Rooms 5-9 m, walls 0.1-0.3 m, doors 0.8-1.4 m, furniture; start and goal in different rooms."""
    floor = generate_floor(seed, cols=3, rows=2)
    m = load_map(write_ros_map(floor, tmp_path / f"floor{seed}.yaml"))
    svc = Planner(shipped, PlannerOptions(time_limit_s=5.0))
    ctx = svc.context(m)
    queries = door_queries(floor, np.random.default_rng(seed), 3, fits=ctx.fits_at)
    assert len(queries) == 3
    for s, g in queries:
        p = svc.plan(m, PlanRequest.of(s, g, tol_xy_m=0.4, tol_theta_rad=math.pi))  # door queries: any heading, asked for
        independent_check(p, shipped, m)
        # (the clearance cost, arcnav.clearance, makes door crossings dearer to search: 2 812 expansions median, 20 124
        # at most on these floors, against 1 525 and 14 012 without it)
        assert p.expansions < 25000


@pytest.mark.parametrize("tol, expect", [
    (None, {"xy_m": 0.25, "theta_rad": 0.25, "any_heading": False}),               # no key: a pose means a pose
    ({"xy_m": 0.4}, {"xy_m": 0.4, "theta_rad": 0.25, "any_heading": False}),
    ({"xy_m": 0.4, "any_heading": True}, {"xy_m": 0.4, "theta_rad": math.pi, "any_heading": True}),
    ({"xy_m": 0.4, "theta_rad": 3.2}, {"xy_m": 0.4, "theta_rad": math.pi, "any_heading": True}),  # older clients
])
def test_a_serve_request_honours_the_goal_heading_by_default(lib, wall, tol, expect):
    svc = Planner(lib, PlannerOptions(time_limit_s=10.0))
    req = {"id": 1, "start": list(START), "goal": [12.0, 6.5, math.pi / 2]}
    if tol is not None:
        req["goal_tolerance"] = tol
    r = handle_request(svc, req, {"wall": (wall, "wall.yaml")}, "wall")
    assert r["status"] == "solved", r
    doc = r["plan"]
    assert doc["goal_tolerance"] == expect
    if not expect["any_heading"]:
        end = doc["steps"][-1]["end_pose"]
        assert abs(math.remainder(end[2] - math.pi / 2, 2 * math.pi)) <= expect["theta_rad"] + 1e-9
