"""The Rerun recording of a closed-loop run, read back with ``RrdReader``: what the run view relies on.

One real run (the simulated robot on a map with a box the planning map lacks),
recorded once; the checks compare the recording with the run's own records
and with the true world's geometry (shapely), not with the viz code.
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import shapely
from planning_fixtures import small_library
from rrd_reading import Recording
from test_execution_cli import MAP  # the 14 x 8 m open map with the scenario (1.5, 4) -> (12, 4)
from test_viz_rerun import check_goal_tolerance, check_plots

from arcnav import se2
from arcnav.execution.runner import run
from arcnav.execution.step import ExecEnv, ExecutorOptions
from arcnav.execution.step import start as exec_start
from arcnav.maps import load_map
from arcnav.planning.planner import plan_query
from arcnav.planning.problem import PlannerOptions, Query
from arcnav.robot.simulated import SimulatedRobot
from arcnav.viz import palette as pal
from arcnav.viz.run_rerun import hidden_obstacles, log_run_recording, touched_points

HIDDEN_BOX = (6.2, 4.0, 0.4, 2.0)  # centre x, y, size x, y: on the straight route, not in the planning map


@pytest.fixture(scope="module")
def run_case(tmp_path_factory):
    d = tmp_path_factory.mktemp("runviz")
    cx, cy, sx, sy = HIDDEN_BOX
    (d / "plan.yaml").write_text(MAP.format(obstacles=""))
    (d / "world.yaml").write_text(MAP.format(
        obstacles=f"obstacles:\n  boxes:\n    - {{centre: [{cx}, {cy}], size: [{sx}, {sy}]}}"))
    m, world = load_map(d / "plan.yaml"), load_map(d / "world.yaml")
    lib = small_library()
    env = ExecEnv(m, lib, PlannerOptions(time_limit_s=5.0), "lattice", map_name="plan.yaml", library_name="lib")
    s, g = (1.5, 4.0, 0.0), (12.0, 4.0, 0.0)
    plan = plan_query(env.context(()), Query(s, g, 0.3, math.radians(30)), "lattice", map_name="plan.yaml")
    opts = ExecutorOptions()
    bot = SimulatedRobot(world, lib, np.random.default_rng(0), s)
    result = run(bot, exec_start(plan, opts), env, opts)
    path = d / "run.rrd"
    log_run_recording(path, m, lib, result, true_map=world, contact_radius_m=opts.contact_radius_m)
    return m, world, lib, result, opts, Recording(path)


def test_the_case_has_contacts_and_replans(run_case):
    """The run the other checks read really touched the hidden box and replanned."""
    _, _, _, result, _, _ = run_case
    assert result.final["status"] == "reached"
    assert result.final["contacts"] >= 1 and result.final["replans"] >= 1


def test_run_application_id_and_default_timeline(run_case):
    rec = run_case[-1]
    assert rec.application_id == "arcnav_run" and rec.blueprint.application_ids == ["arcnav_run"]
    bp = rec.blueprint
    assert bp.component("/time_panel", "TimePanelBlueprint:timeline") == "cycle"
    assert bp.component("/time_panel", "TimePanelBlueprint:play_state") == 1  # paused
    assert 0 < bp.component("/time_panel", "TimePanelBlueprint:fps") <= 5


def test_run_series_are_named_one_unit_per_plot(run_case):
    rec = run_case[-1]
    check_plots(rec)
    units = sorted(v["name"].rsplit("(", 1)[1] for v in rec.blueprint.views("TimeSeries"))
    assert units == ["deg)", "deg)", "m)"]  # A3, heading; position: deviation in metres has its own axis


def test_deviation_is_on_its_own_axis_with_the_records_values(run_case):
    _, _, _, result, _, rec = run_case
    dev = [(r["cycle"], r["deviation"]["xy_m"]) for r in result.records if r["deviation"] is not None]
    got = [(t, v[0]) for t, v in rec.timed("/metrics/deviation_m", "Scalars:scalars", "cycle")]
    assert [t for t, _ in got] == [t for t, _ in dev]
    assert [v for _, v in got] == pytest.approx([v for _, v in dev])
    (pos,) = [v for v in rec.blueprint.views("TimeSeries") if "/metrics/deviation_m" in v["contents"]]
    assert "/metrics/a3_deg" not in pos["contents"]


def test_cycle_timeline_is_the_run_logs_cycle(run_case):
    """At cycle k the view shows the state after cycle k: the estimate and the log row of record k."""
    _, _, lib, result, _, rec = run_case
    rows = rec.timed("/world/run/estimate", "Arrows2D:origins", "cycle")
    assert [t for t, _ in rows] == [r["cycle"] for r in result.records]
    for (_, o), r in zip(rows, result.records, strict=True):
        assert np.allclose(o[0], r["estimate"][:2], atol=1e-5)
    for t, text in rec.timed("/log/cycles", "TextLog:text", "cycle"):
        assert text[0].startswith(f"cycle {t}:"), (t, text)


def test_contact_points_lie_on_the_true_obstacle_boundary(run_case):
    """Where the antennae touched: on the hidden box's boundary (within 1 cm), not inside it."""
    _, world, _, result, _, rec = run_case
    pts = np.asarray(rec.latest("/world/run/contacts", "Points2D:positions", "cycle"))
    assert len(pts) == result.final["contacts"]
    boundary = world.obstacles.boundary
    for p in pts:
        assert boundary.distance(shapely.Point(p)) < 0.01, p
    # the discs' centres (what the run log's contacts_world holds) are not the touched points: each lies a
    # disc radius beyond the nearest one (near a corner it may still be close to the boundary)
    centres = [c for r in result.records for c in r["contacts_world"]]
    assert centres
    r = ExecutorOptions().contact_radius_m
    assert all(np.hypot(*(pts - np.asarray(c)).T).min() > 0.8 * r for c in centres)


def test_contact_discs_are_the_discs_the_replanner_avoided(run_case):
    _, _, _, result, opts, rec = run_case
    rings = [np.asarray(s) for s in rec.latest("/world/run/contact_discs", "LineStrips2D:strips", "cycle")]
    centres = np.array(result.state.contacts)
    assert len(rings) == len(centres) >= 1
    for ring, c in zip(rings, centres, strict=True):
        assert np.allclose(np.hypot(*(ring - c).T), opts.contact_radius_m, atol=1e-5)
    # each disc's near edge is at a touched point (up to the estimate's error)
    touched = np.asarray(rec.latest("/world/run/contacts", "Points2D:positions", "cycle"))
    for c in centres:
        gap = np.abs(np.hypot(*(touched - c).T) - opts.contact_radius_m).min()
        assert gap < 0.05


def test_run_has_the_goal_tolerance_circle(run_case):
    _, _, _, result, _, rec = run_case
    q = result.state.query
    check_goal_tolerance(rec, q.goal, q.tol_xy_m, q.tol_theta_rad)


def test_hidden_obstacle_is_dashed_then_discovered_at_the_first_contact(run_case):
    m, world, _, result, _, rec = run_case
    (hidden,) = hidden_obstacles(m, world)
    cx, cy, sx, sy = HIDDEN_BOX
    assert hidden.symmetric_difference(shapely.box(cx - sx / 2, cy - sy / 2, cx + sx / 2, cy + sy / 2)).area < 1e-9
    dashes = rec.column("/world/true_map/obstacles", "LineStrips2D:strips", static=True)[0]
    assert len(dashes) > 10  # dashed: many short pieces
    assert abs(sum(shapely.LineString(d).length for d in dashes) / hidden.length - 0.08 / 0.14) < 0.05
    first = min(r["cycle"] for r in result.records if r["contacts"])
    rows = rec.timed("/world/true_map/discovered", "LineStrips2D:strips", "cycle")
    assert rows[0][0] == first
    assert shapely.Polygon(rows[0][1][0]).symmetric_difference(hidden).area < 1e-6  # float32 in the file


def test_plan_in_force_changes_at_each_replan(run_case):
    """The initial plan shows from the start; each replanned plan from the cycle after which it was made."""
    _, _, _, result, _, rec = run_case
    rows = rec.timed("/world/plan/path", "LineStrips2D:strips", "cycle")
    plans = result.state.plans
    assert [t for t, _ in rows] == [0] + [c - 1 for c, _, _ in plans[1:]]
    for (_, strips), (_, _, p) in zip(rows, plans, strict=True):
        assert np.allclose(np.asarray(strips[0]), np.asarray(p.path)[:, :2], atol=1e-5)
    past = rec.timed("/world/plan/past", "LineStrips2D:strips", "cycle")
    assert len(past[-1][1]) == len(plans) - 1


def test_replan_timeline_holds_a_snapshot_of_each_replan(run_case):
    _, _, _, result, _, rec = run_case
    n = sum(1 for r in result.records if r["replanned"])
    assert n == result.final["replans"]
    for e in ("/world/plan/path", "/world/run/estimate", "/world/run/true", "/world/run/body", "/world/run/contacts",
              "/world/run/contact_discs", "/metrics/deviation_m", "/log/cycles"):
        assert rec.rows_on(e, "replan") == n, e
    replanned = [r for r in result.records if r["replanned"]]
    for (j, o), r in zip(rec.timed("/world/run/estimate", "Arrows2D:origins", "replan"), replanned, strict=True):
        assert j >= 1 and np.allclose(o[0], r["estimate"][:2], atol=1e-5)


def test_truth_is_drawn_over_the_estimate_and_both_are_distinct(run_case):
    rec = run_case[-1]
    order = {e: rec.column(e, "Arrows2D:draw_order", static=True)[0][0] for e in ("/world/run/estimate", "/world/run/true")}
    assert order["/world/run/true"] > order["/world/run/estimate"]  # thin truth on top of the thick estimate
    cols = {e: tuple(int(rec.column(e, f"{a}:colors", static=True)[0][0]).to_bytes(4, "big"))
            for e, a in (("/world/run/estimate", "Arrows2D"), ("/world/run/true", "Arrows2D"),
                         ("/world/run/observed", "Points2D"))}
    assert len(set(cols.values())) == 3
    assert cols["/world/run/estimate"] not in (pal.TURN_CCW, pal.TURN_CW, pal.TURN_STRAIGHT)


# -- the pieces ---------------------------------------------------------------------------

def _record(completed=False, fraction=0.5, phase=0.5, true_pose=(1.0, 2.0, 0.5), pose_at_contact=None):
    return {"cycle": 3, "completed": completed, "fraction": fraction, "estimate": [1.1, 2.1, 0.6],
            "true_pose": None if true_pose is None else list(true_pose),
            "contacts": [{"point_body_m": [0.8, -0.1], "phase": phase, "force_n": 1.0, "side": "right",
                          "pose_at_contact": pose_at_contact}]}


def test_touched_points_use_truth_else_the_executors_pose():
    (p,) = touched_points(_record())
    assert p[2] and np.allclose(p[:2], se2.apply([1.0, 2.0, 0.5], [0.8, -0.1]))
    (p,) = touched_points(_record(true_pose=None))  # a real robot: the estimate (the contact stopped the cycle)
    assert not p[2] and np.allclose(p[:2], se2.apply([1.1, 2.1, 0.6], [0.8, -0.1]))
    # a contact that did not stop the cycle: the pose at contact, never the end-of-cycle pose
    (p,) = touched_points(_record(completed=True, fraction=1.0, phase=0.3, pose_at_contact=[0.5, 1.5, 0.2]))
    assert not p[2] and np.allclose(p[:2], se2.apply([0.5, 1.5, 0.2], [0.8, -0.1]))
    # an old log without pose_at_contact: the estimate
    (p,) = touched_points(_record(completed=True, fraction=1.0, phase=0.3))
    assert np.allclose(p[:2], se2.apply([1.1, 2.1, 0.6], [0.8, -0.1]))


def test_no_hidden_obstacles_when_the_worlds_agree(run_case):
    m, world, *_ = run_case
    assert hidden_obstacles(world, world) == []
    assert hidden_obstacles(m, m) == []


def test_cycles_without_an_observation_show_none(run_case, tmp_path):
    """Dead-reckoned cycles (no observation) clear the observed point instead of keeping the last one."""
    m, world, lib, result, opts, _ = run_case
    recs = [dict(r, observed_pose=None) if r["cycle"] % 2 else r for r in result.records]
    log_run_recording(tmp_path / "dr.rrd", m, lib, replace(result, records=tuple(recs)), true_map=world)
    rec = Recording(tmp_path / "dr.rrd")
    rows = dict(rec.timed("/world/run/observed", "Points2D:positions", "cycle"))
    for r in recs:
        pts = rows[r["cycle"]]
        if r["observed_pose"] is None:
            assert pts == [], r["cycle"]
        else:
            assert np.allclose(pts[0], r["observed_pose"][:2], atol=1e-5)
    trail = rec.latest("/world/run/trace/observed", "Points2D:positions", "cycle")
    assert len(trail) == sum(r["observed_pose"] is not None for r in recs)


def test_the_viewer_default_contact_radius_is_the_executors():
    from arcnav.viz.run_rerun import DEFAULT_CONTACT_RADIUS_M  # noqa: PLC0415

    assert ExecutorOptions().contact_radius_m == DEFAULT_CONTACT_RADIUS_M
