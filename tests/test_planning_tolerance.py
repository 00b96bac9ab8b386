"""The goal tolerance's one home: defaults (Nav2's goal checker), the text and mapping forms, "any heading"."""
from __future__ import annotations

import math
import subprocess
import sys

import pytest

from arcnav.errors import InputError
from arcnav.goal_tolerance import (
    ANY_HEADING_RAD,
    DEFAULT_TOL_THETA_RAD,
    DEFAULT_TOL_XY_M,
    default_tolerance_text,
    tolerance_from_degrees,
    tolerance_from_mapping,
    tolerance_from_text,
    tolerance_text,
    tolerance_to_mapping,
)
from arcnav.planning.goal import GoalRegion
from arcnav.planning.problem import Query


def test_the_defaults_are_nav2s_goal_checker_and_a_pose():
    # nav2_controller SimpleGoalChecker: xy_goal_tolerance 0.25, yaw_goal_tolerance 0.25
    assert (DEFAULT_TOL_XY_M, DEFAULT_TOL_THETA_RAD) == (0.25, 0.25)
    q = Query((0.0, 0.0, 0.0), (1.0, 0.0, 0.0))
    assert (q.tol_xy_m, q.tol_theta_rad) == (0.25, 0.25) and not q.region.any_heading
    assert not q.region.contains((1.0, 0.0, 0.3)) and q.region.contains((1.0, 0.0, 0.2))
    assert default_tolerance_text() == "default 0.25 m, 14.3 deg; 'any' for any heading"


@pytest.mark.parametrize("text, expect", [
    ("0.3,any", (0.3, math.pi)), ("0.3,ANY", (0.3, math.pi)), (" 0.3 , any ", (0.3, math.pi)),
    ("0.3,180", (0.3, math.pi)), ("0.3,720", (0.3, math.pi)),
    ("0.3,20", (0.3, math.radians(20))), ("0.25,179.9", (0.25, math.radians(179.9))),
])
def test_text_form(text, expect):
    got = tolerance_from_text(text, "--goal-tol")
    assert got == pytest.approx(expect)
    assert GoalRegion((0.0, 0.0, 0.0), *got).any_heading == (expect[1] == math.pi)


@pytest.mark.parametrize("text", ["0.3", "0.3,", ",20", "a,b", "0.3,anyway", "0.3,20,1", "", "0.3,-5", "0,20",
                                  "-0.3,any", "0.3,0", "nan,20", "0.3,inf"])
def test_malformed_text_names_the_flag(text):
    with pytest.raises(InputError) as ei:
        tolerance_from_text(text, "--goal-tol")
    assert ei.value.source == "--goal-tol" and "\n" not in ei.value.one_line()


def test_degrees_form_of_lists():
    assert tolerance_from_degrees(0.3, 30, "spec") == pytest.approx((0.3, math.radians(30)))
    assert tolerance_from_degrees(0.3, "any", "spec") == (0.3, math.pi)
    assert tolerance_from_degrees(0.3, 180, "spec") == (0.3, math.pi)
    for bad in ((0.3, True), (0.3, "x"), (-1, 30), (0.3, None), ("0.3", 30)):
        with pytest.raises(InputError, match="spec: goal_tol"):
            tolerance_from_degrees(*bad, "spec", "goal_tol")


@pytest.mark.parametrize("doc, expect", [
    (None, (0.25, 0.25)), ({}, (0.25, 0.25)),
    ({"xy_m": 0.4}, (0.4, 0.25)),
    ({"xy_m": 0.4, "theta_rad": 3.1416}, (0.4, math.pi)),      # an old document's "any heading"
    ({"xy_m": 0.4, "theta_rad": math.pi}, (0.4, math.pi)),
    ({"xy_m": 0.4, "theta_rad": 0.1}, (0.4, 0.1)),
    ({"any_heading": True}, (0.25, math.pi)),
    ({"xy_m": 0.3, "any_heading": True, "theta_rad": 4.0}, (0.3, math.pi)),
    ({"any_heading": False}, (0.25, 0.25)),
    ({"any_heading": False, "theta_rad": 0.5}, (0.25, 0.5)),
    ({"xy_m": 1, "theta_rad": 1}, (1.0, 1.0)),
])
def test_mapping_form(doc, expect):
    assert tolerance_from_mapping(doc, "goal_tolerance") == pytest.approx(expect)


@pytest.mark.parametrize("doc, needle", [
    ([0.3, 0.2], "must be an object"), ({"xy": 0.3}, "unknown key"), ({"xy_m": -0.3}, "xy_m"),
    ({"xy_m": True}, "xy_m"), ({"theta_rad": "pi"}, "theta_rad"), ({"theta_rad": float("nan")}, "theta_rad"),
    ({"any_heading": 1}, "any_heading"), ({"any_heading": True, "theta_rad": 0.3}, "contradicts"),
    ({"any_heading": False, "theta_rad": 3.2}, "contradicts"),
])
def test_bad_mappings_name_the_source(doc, needle):
    with pytest.raises(InputError, match=needle) as ei:
        tolerance_from_mapping(doc, "goal_tolerance")
    assert ei.value.source == "goal_tolerance"


def test_mapping_round_trip_and_text():
    for tol in ((0.25, 0.25), (0.4, math.pi), (0.1, 1.2)):
        d = tolerance_to_mapping(*tol)
        assert d["any_heading"] == (tol[1] == math.pi)
        assert tolerance_from_mapping(d, "x") == pytest.approx(tol)
    assert tolerance_text(0.25, 0.25) == "0.25 m, 14.3 deg"
    assert tolerance_text(0.4, ANY_HEADING_RAD) == "0.4 m, any heading"
    assert GoalRegion((0.0, 0.0, 0.0), 0.4, math.pi).tolerance_text() == "0.4 m, any heading"


def test_goal_region_error_is_position_and_heading():
    r = GoalRegion((1.0, 2.0, 3.0), 0.25, 0.25)
    d, th = r.error((1.3, 2.4, -3.0))
    assert d == pytest.approx(0.5) and th == pytest.approx(2 * math.pi - 6.0)


def test_the_module_imports_no_numpy():
    """The CLI's --help imports it: it stays numpy-free (the --help time budget)."""
    code = "import sys, arcnav.goal_tolerance; print('numpy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


@pytest.mark.parametrize("start, goal", [((2.0, 6.5, 0.0), (12.0, 6.5, math.pi / 2)),   # through the wall's gap
                                         ((2.0, 2.0, 0.0), (10.0, 3.0, -2.5))])
def test_the_default_heading_is_honoured_by_the_planner(start, goal):
    """Oracle: the final pose of the plan, re-chained without the planner (independent_check), is within
    0.25 rad of the goal heading, though the query never mentions a heading tolerance."""
    from planning_fixtures import independent_check, small_library, wall_map

    from arcnav import se2
    from arcnav.planning.planner import plan_query
    from arcnav.planning.problem import PlannerOptions, PlanningContext

    lib = small_library()
    m = wall_map()
    plan = plan_query(PlanningContext(m, lib, PlannerOptions(time_limit_s=20.0)), Query(start, goal))
    assert plan.goal_tol_theta_rad == 0.25
    independent_check(plan, lib, m)
    end = plan.steps[-1].end_pose
    assert abs(se2.angle_diff(end[2], goal[2])) <= 0.25 + 1e-9
    assert math.hypot(end[0] - goal[0], end[1] - goal[1]) <= 0.25 + 1e-9
