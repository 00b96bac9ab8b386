"""Rerun recordings of maps and plans, read back with ``rerun.chunk.RrdReader``."""
from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import shapely
from rerun.chunk import RrdReader
from rrd_reading import Recording
from shapely.geometry import Polygon
from test_viz_cases import BOXES, box_map, chained_plan, library

from arcnav import se2
from arcnav.viz import palette as pal
from arcnav.viz.rerun_common import ENDPOINT_BODY_FRACTION, unit_of
from arcnav.viz.rerun_log import OCCUPIED_U8, UNKNOWN_U8, log_map_recording, log_plan_recording, occupancy_image

STATIC_PLAN_ENTITIES = {
    "/world", "/world/map/occupancy", "/world/map/obstacles", "/world/map/bounds",
    "/world/plan/start", "/world/plan/goal", "/world/plan/goal_tolerance", "/world/plan/labels", "/world/plan/path",
    "/world/plan/arcs", "/world/plan/cycle_starts", "/legend",
}
CYCLE_ENTITIES = {"/world/robot/footprint", "/world/robot/pose", "/metrics/a3_deg", "/metrics/heading_deg",
                  "/log/steps", "/log/summary", "/log/plan"}


@pytest.fixture(scope="module")
def case():
    lib = library()
    return box_map(), chained_plan(lib), lib


@pytest.fixture(scope="module")
def plan_rrd(case, tmp_path_factory):
    m, plan, lib = case
    path = tmp_path_factory.mktemp("rrd") / "plan.rrd"
    log_plan_recording(path, m, plan, lib, recording_id="test-plan")
    return path, Recording(path)


def test_entity_paths_static_and_temporal(case, plan_rrd):
    _, plan, _ = case
    _, rec = plan_rrd
    assert STATIC_PLAN_ENTITIES | CYCLE_ENTITIES | {"/world/robot/body"} <= rec.entities
    for e in STATIC_PLAN_ENTITIES:
        assert rec.of(e) and all(c.is_static for c in rec.of(e)), e
    n = len(plan["steps"])
    for e in CYCLE_ENTITIES:
        temporal = rec.of(e, static=False)
        assert temporal and all({"cycle", "time"} <= set(c.timeline_names) for c in temporal), e
    assert rec.rows_on("/world/robot/footprint", "cycle") == n
    assert rec.rows_on("/metrics/a3_deg", "cycle") == n
    assert rec.rows_on("/world/robot/pose", "cycle") == n + 1  # every cycle start + the end pose
    assert rec.column("/world/robot/pose", "cycle") == list(range(n + 1))
    # Smooth playback: one body row per path pose, on `time` only.
    body = rec.of("/world/robot/body", static=False)
    assert all(c.timeline_names == ["time"] for c in body)
    assert rec.rows_on("/world/robot/body", "time") == len(plan["path"])
    assert rec.recordings[0].recording_id == "test-plan"


def test_time_timeline_is_cycle_times_period(case, plan_rrd):
    _, plan, lib = case
    _, rec = plan_rrd
    n = len(plan["steps"])
    t_pose = [t.total_seconds() for t in rec.column("/world/robot/pose", "time")]
    assert np.allclose(t_pose, np.arange(n + 1) * lib.period_s)
    t_body = np.array([t.total_seconds() for t in rec.column("/world/robot/body", "time")])
    assert t_body[0] == 0.0 and np.isclose(t_body[-1], n * lib.period_s)
    assert np.all(np.diff(t_body) > 0)
    # The body rectangle at path pose i is centred on path pose i.
    strips = rec.column("/world/robot/body", "LineStrips2D:strips")
    centres = np.array([np.asarray(s[0])[:4].mean(axis=0) for s in strips])
    assert np.allclose(centres, np.asarray(plan["path"])[:, :2], atol=1e-5)


def test_metrics_are_the_steps_a3_and_unwrapped_heading(case, tmp_path):
    m, _, lib = case
    # Twenty cycles of the sharpest CCW turn: the heading passes +180 deg.
    plan = chained_plan(lib, ids=["f+20.0_k0.0"] * 20, start=(4.0, 1.0, 2.5))
    log_plan_recording(tmp_path / "turn.rrd", m, plan, lib)
    rec = Recording(tmp_path / "turn.rrd")
    a3 = [v[0] for v in rec.column("/metrics/a3_deg", "Scalars:scalars", static=False)]
    assert a3 == [s["a3_deg"] for s in plan["steps"]]
    heading = np.array([v[0] for v in rec.column("/metrics/heading_deg", "Scalars:scalars", static=False)])
    assert np.allclose(np.diff(heading), 20.0)  # 1 deg of heading per deg of A3, no wrap jump
    assert np.isclose(heading[0], np.degrees(2.5))


def test_occupancy_image_placement_maps_cells_to_world(case, plan_rrd):
    """Read back the image and every transform on its way to the view; compare with the boxes."""
    m, _, _ = case
    _, rec = plan_rrd
    fmt = rec.column("/world/map/occupancy", "Image:format")[0][0]
    buf = np.asarray(rec.column("/world/map/occupancy", "Image:buffer")[0][0], dtype=np.uint8)
    img = buf.reshape(fmt["height"], fmt["width"])
    assert img.shape == m.shape
    np.testing.assert_array_equal(img, occupancy_image(m))
    (tx, ty, _), = rec.column("/world/map/occupancy", "Transform3D:translation")[0]
    (sx, sy, _), = rec.column("/world/map/occupancy", "Transform3D:scale")[0]
    (fx, fy, fz), = rec.column("/world", "Transform3D:scale")[0]
    # Pixel (col, row) covers [col, col+1) x [row, row+1) in the image frame.
    rows, cols = np.mgrid[0:img.shape[0], 0:img.shape[1]]
    wx = tx + sx * (cols + 0.5)
    wy = ty + sy * (rows + 0.5)
    inside = shapely.contains_xy(m.obstacles, wx, wy)
    np.testing.assert_array_equal(img == OCCUPIED_U8, inside)
    # A known cell: the centre of the upper box lands on its world coordinate.
    bx = (BOXES[0][0] + BOXES[0][2]) / 2 + 0.05
    by = (BOXES[0][1] + BOXES[0][3]) / 2 + 0.05
    r, c = m.world_to_cell([bx, by])
    assert img[r, c] == OCCUPIED_U8
    assert np.allclose([wx[r, c], wy[r, c]], [bx, by], atol=1e-6)
    # In the view's frame (y down on screen), the world's y is flipped: a higher
    # world y is drawn higher on the screen.
    assert (fx, fy, fz) == (1.0, -1.0, 1.0)
    assert fy * wy[-1, 0] < fy * wy[0, 0]


def test_obstacle_outlines_are_the_box_rings(case, plan_rrd):
    m, _, _ = case
    _, rec = plan_rrd
    strips = [np.asarray(s) for s in rec.column("/world/map/obstacles", "LineStrips2D:strips")[0]]
    assert len(strips) == len(BOXES)
    for s in strips:
        poly = Polygon(s)
        assert any(poly.equals(shapely.box(*b)) for b in BOXES)


def test_arcs_follow_the_library_circles(case, plan_rrd):
    """Each arc starts/ends at its step's poses and lies on the circle of the primitive's radius."""
    _, plan, lib = case
    _, rec = plan_rrd
    arcs = [np.asarray(a) for a in rec.column("/world/plan/arcs", "LineStrips2D:strips")[0]]
    assert len(arcs) == len(plan["steps"])
    for arc, step in zip(arcs, plan["steps"], strict=True):
        assert np.allclose(arc[0], step["start_pose"][:2], atol=1e-5)
        assert np.allclose(arc[-1], step["end_pose"][:2], atol=1e-5)
        prim = lib.by_id(step["primitive"])
        x, y, th = step["start_pose"]
        if prim.radius_m is None:
            # Straight: all points on the start heading line.
            d = -(arc[:, 0] - x) * np.sin(th) + (arc[:, 1] - y) * np.cos(th)
            assert np.abs(d).max() < 1e-5
        else:
            side = np.sign(prim.dtheta_rad * (1 if prim.direction == "forward" else -1))
            centre = np.array([x - side * prim.radius_m * np.sin(th), y + side * prim.radius_m * np.cos(th)])
            assert np.allclose(np.hypot(*(arc - centre).T), prim.radius_m, atol=1e-5)


def test_given_footprints_are_placed_at_step_starts(case, tmp_path):
    m, plan, lib = case
    fp = {pid: Polygon([(0.8, 0.3), (-0.8, 0.3), (-0.8, -0.3), (0.8, -0.3)]) if pid.startswith("f+0")
          else Polygon([(1.0, 0.4), (-0.7, 0.2), (-0.7, -0.2), (1.0, -0.4)])
          for pid in {s["primitive"] for s in plan["steps"]}}
    path = tmp_path / "fp.rrd"
    log_plan_recording(path, m, plan, lib, footprints=fp, recording_id="fp")
    rec = Recording(path)
    rows = rec.column("/world/robot/footprint", "LineStrips2D:strips")
    assert len(rows) == len(plan["steps"])
    for strips, step in zip(rows, plan["steps"], strict=True):
        assert len(strips) == 1
        want = se2.apply(step["start_pose"], np.asarray(fp[step["primitive"]].exterior.coords))
        assert np.allclose(np.asarray(strips[0]), want, atol=1e-5)


def test_default_footprint_is_bulk_rectangle_on_the_cycle(case, plan_rrd):
    _, plan, lib = case
    _, rec = plan_rrd
    rows = rec.column("/world/robot/footprint", "LineStrips2D:strips")
    for strips, step in zip(rows, plan["steps"], strict=True):
        first = np.asarray(strips[0])
        local = se2.apply(se2.inverse(step["start_pose"]), first)
        hl, hw = lib.body_length_m / 2, lib.body_width_m / 2
        assert np.allclose(np.abs(local), [[hl, hw]] * 5, atol=1e-5)
        last_centre = np.asarray(strips[-1])[:4].mean(axis=0)
        assert np.allclose(last_centre, step["end_pose"][:2], atol=1e-5)


@pytest.mark.parametrize("kind", ["edges", "poses"])
def test_search_tree_is_logged_static(case, tmp_path, kind):
    m, plan, lib = case
    rng = np.random.default_rng(0)
    tree = rng.uniform(0, 5, size=(50, 2, 2)) if kind == "edges" else rng.uniform(0, 5, size=(40, 3))
    path = tmp_path / "tree.rrd"
    log_plan_recording(path, m, plan, lib, tree=tree, recording_id="tree")
    rec = Recording(path)
    assert all(c.is_static for c in rec.of("/world/search/tree"))
    if kind == "edges":
        strips = rec.column("/world/search/tree", "LineStrips2D:strips")[0]
        assert np.allclose(np.asarray(strips), tree, atol=1e-5)
    else:
        pts = rec.column("/world/search/tree", "Points2D:positions")[0]
        assert np.allclose(np.asarray(pts), tree[:, :2], atol=1e-5)


def test_bad_inputs_raise_value_error(case, tmp_path):
    m, plan, lib = case
    with pytest.raises(ValueError, match="tree"):
        log_plan_recording(tmp_path / "a.rrd", m, plan, lib, tree=np.zeros((3, 4)))
    with pytest.raises(ValueError, match="path"):
        log_plan_recording(tmp_path / "b.rrd", m, {k: v for k, v in plan.items() if k != "path"}, lib)
    with pytest.raises(ValueError, match="spawn"):
        log_plan_recording(None, m, plan, lib)


def test_interpolated_step_and_empty_plan(case, tmp_path):
    m, _, lib = case
    plan = chained_plan(lib, a3_override={4: (2.5, 0.0, "forward")})
    log_plan_recording(tmp_path / "i.rrd", m, plan, lib)
    rec = Recording(tmp_path / "i.rrd")
    arc = np.asarray(rec.column("/world/plan/arcs", "LineStrips2D:strips")[0][4])
    assert np.allclose(arc[-1], plan["steps"][4]["end_pose"][:2], atol=1e-5)
    # A start already inside the goal tolerance: no steps, a one-pose path.
    empty = dict(plan, steps=[], path=[plan["start"]], cycles=0)
    log_plan_recording(tmp_path / "e.rrd", m, empty, lib)
    rec = Recording(tmp_path / "e.rrd")
    assert rec.rows_on("/world/robot/pose", "cycle") == 1
    assert "/world/robot/footprint" not in rec.entities


def test_recordings_are_independent_and_reproducible(case, tmp_path):
    m, plan, lib = case
    log_plan_recording(tmp_path / "p1.rrd", m, plan, lib)
    log_map_recording(tmp_path / "m.rrd", m)
    log_plan_recording(tmp_path / "p2.rrd", m, plan, lib)
    p1, mp, p2 = (Recording(tmp_path / n) for n in ("p1.rrd", "m.rrd", "p2.rrd"))
    assert p1.summary == p2.summary
    assert p1.recordings[0].recording_id == p2.recordings[0].recording_id
    assert mp.recordings[0].recording_id != p1.recordings[0].recording_id
    # The map recording holds the map and nothing of the plans logged around it.
    assert mp.entities == {"/world", "/world/map/occupancy", "/world/map/obstacles", "/world/map/bounds",
                           "/log/summary", "/legend"}
    assert all(c.is_static for c in mp.chunks)
    a = p1.column("/world/plan/path", "LineStrips2D:strips")
    b = p2.column("/world/plan/path", "LineStrips2D:strips")
    assert a == b


def test_blueprint_is_in_the_file(plan_rrd):
    path, _ = plan_rrd
    bps = RrdReader(path).blueprints()
    assert len(bps) == 1 and bps[0].application_id == "arcnav_plan"


@pytest.mark.skipif(shutil.which("rerun") is None, reason="the rerun CLI is not on PATH")
def test_rerun_cli_verifies_the_file(plan_rrd):
    path, _ = plan_rrd
    out = subprocess.run(["rerun", "rrd", "verify", str(path)], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "verified without error" in out.stdout + out.stderr


REAL_MAPS = Path(__file__).resolve().parents[1].parent / "shared" / "maps-real"


@pytest.mark.skipif(not (REAL_MAPS / "warehouse.yaml").exists(), reason="shared real maps not present")
def test_real_ros_map_recording_keeps_every_cell(tmp_path):
    """The Nav2 warehouse map (1006 x 1674, with unknown cells): the image is the raster, cell for cell."""
    from arcnav.maps.load import load_map

    m = load_map(REAL_MAPS / "warehouse.yaml")
    log_map_recording(tmp_path / "w.rrd", m)
    rec = Recording(tmp_path / "w.rrd")
    fmt = rec.column("/world/map/occupancy", "Image:format")[0][0]
    img = np.asarray(rec.column("/world/map/occupancy", "Image:buffer")[0][0], dtype=np.uint8)
    img = img.reshape(fmt["height"], fmt["width"])
    assert img.shape == m.shape
    assert int((img == UNKNOWN_U8).sum()) == int(m.unknown.sum()) > 0
    assert int((img == OCCUPIED_U8).sum()) == int((m.occupied & ~m.unknown).sum())
    (tx, ty, _), = rec.column("/world/map/occupancy", "Transform3D:translation")[0]
    assert np.allclose([tx, ty], m.origin_xy_m, atol=1e-6)


# -- what the views rely on -----------------------------------------------------------

def test_each_kind_has_its_own_application_id(case, plan_rrd, tmp_path):
    """A viewer keeps one blueprint per application id: a plan and a map must not share one."""
    m, _, _ = case
    _, plan = plan_rrd
    log_map_recording(tmp_path / "m.rrd", m)
    mp = Recording(tmp_path / "m.rrd")
    assert plan.application_id == "arcnav_plan" and plan.blueprint.application_ids == ["arcnav_plan"]
    assert mp.application_id == "arcnav_map" and mp.blueprint.application_ids == ["arcnav_map"]


def test_plan_blueprint_opens_paused_on_the_cycle_timeline(plan_rrd):
    _, rec = plan_rrd
    bp = rec.blueprint
    assert bp.component("/time_panel", "TimePanelBlueprint:timeline") == "cycle"
    assert bp.component("/time_panel", "TimePanelBlueprint:play_state") == 1  # paused
    assert 0 < bp.component("/time_panel", "TimePanelBlueprint:fps") <= 5  # a person can follow it
    (view,) = bp.views("2D")
    assert view["origin"] == "/" and view["contents"] == ["/world/**"]


def _scalar_entities(rec: Recording) -> set[str]:
    return {e for e in rec.entities if any("Scalars:scalars" in c.to_record_batch().schema.names for c in rec.of(e))}


def check_plots(rec: Recording) -> None:
    """Every scalar series is named and coloured and in exactly one plot; no plot mixes units."""
    scalars = _scalar_entities(rec)
    assert scalars
    plots = rec.blueprint.views("TimeSeries")
    seen: list[str] = []
    for v in plots:
        assert all(not q.endswith("**") for q in v["contents"]), v  # explicit entities, not a subtree
        units = {unit_of(e) for e in v["contents"]}
        assert len(units) == 1, (v["name"], units)
        assert f"({units.pop()})" in v["name"], v["name"]  # the unit is in the plot's title
        # the whole timeline, not a window about the cursor
        ranges = rec.blueprint.time_ranges[v["path"]]
        assert ranges["cycle"] == ranges["time"] == ("Infinite", "Infinite"), ranges
        seen.extend(v["contents"])
    assert sorted(seen) == sorted(scalars)  # each series in one plot, every plot's series exist
    for e in scalars:
        names = rec.column(e, "SeriesLines:names", static=True)
        colors = rec.column(e, "SeriesLines:colors", static=True)
        assert names and names[0] and names[0][0].strip(), e
        assert colors and colors[0], e


def test_plan_series_are_named_one_unit_per_plot(plan_rrd):
    _, rec = plan_rrd
    check_plots(rec)
    assert {v["name"] for v in rec.blueprint.views("TimeSeries")} == {"A3 per cycle (deg)", "heading at cycle start (deg)"}


def test_plan_path_is_drawn_as_turn_sense_arcs(case, plan_rrd):
    """Each arc has its step's turn-sense colour and lies above the (thinner) path line."""
    _, plan, lib = case
    _, rec = plan_rrd
    colors = rec.column("/world/plan/arcs", "LineStrips2D:colors")[0]
    for c, step in zip(colors, plan["steps"], strict=True):
        dth = se2.wrap_angle(step["end_pose"][2] - step["start_pose"][2])
        want = pal.TURN_STRAIGHT if abs(step["a3_deg"]) < 1e-9 else (pal.TURN_CCW if dth > 0 else pal.TURN_CW)
        rgba = tuple(int(c).to_bytes(4, "big"))
        assert rgba == want, (step["primitive"], rgba)
    order = {e: rec.column(e, "LineStrips2D:draw_order")[0][0] for e in ("/world/plan/arcs", "/world/plan/path")}
    assert order["/world/plan/arcs"] > order["/world/plan/path"]
    radii = {e: rec.column(e, "LineStrips2D:radii")[0][0] for e in ("/world/plan/arcs", "/world/plan/path")}
    # ui radii are stored negative: a larger magnitude is a wider line
    assert abs(radii["/world/plan/arcs"]) > 2 * abs(radii["/world/plan/path"])


def check_goal_tolerance(rec: Recording, goal, tol_xy_m: float, tol_theta_rad: float) -> None:
    strips = [np.asarray(s) for s in rec.column("/world/plan/goal_tolerance", "LineStrips2D:strips")[0]]
    circle = [s for s in strips if len(s) > 10]
    assert len(circle) == 1
    assert np.allclose(np.hypot(*(circle[0] - np.asarray(goal[:2])).T), tol_xy_m, atol=1e-5)
    rays = [s for s in strips if len(s) == 2]
    if tol_theta_rad < np.pi:
        angles = sorted(float(se2.wrap_angle(np.arctan2(*(r[1] - r[0])[::-1]) - goal[2])) for r in rays)
        assert np.allclose(angles, [-tol_theta_rad, tol_theta_rad], atol=1e-5)
    else:
        assert not rays


def test_plan_goal_tolerance_circle_and_heading_rays(case, plan_rrd, tmp_path):
    _, plan, lib = case
    _, rec = plan_rrd
    check_goal_tolerance(rec, plan["goal"], plan["goal_tolerance"]["xy_m"], plan["goal_tolerance"]["theta_rad"])
    m = case[0]
    tight = dict(plan, goal_tolerance={"xy_m": 0.3, "theta_rad": 0.4})
    log_plan_recording(tmp_path / "t.rrd", m, tight, lib)
    check_goal_tolerance(Recording(tmp_path / "t.rrd"), plan["goal"], 0.3, 0.4)


def test_start_goal_labels_are_dark_and_off_the_arrows(case, plan_rrd):
    _, plan, lib = case
    _, rec = plan_rrd
    labels = rec.column("/world/plan/labels", "Points2D:labels")[0]
    pts = np.asarray(rec.column("/world/plan/labels", "Points2D:positions")[0])
    assert labels == ["start", "goal"]
    arrow_m = ENDPOINT_BODY_FRACTION * lib.body_length_m
    for p, pose in zip(pts, (plan["start"], plan["goal"]), strict=True):
        a = np.asarray(pose[:2])
        b = a + arrow_m * np.array([np.cos(pose[2]), np.sin(pose[2])])
        assert shapely.LineString([a, b]).distance(shapely.Point(p)) > 0.2 * arrow_m
    (c,) = rec.column("/world/plan/labels", "Points2D:colors")[0]
    assert max(int(c).to_bytes(4, "big")[:3]) < 80  # dark text on the light free space


def test_summary_lines_are_in_the_log_at_cycle_0(plan_rrd):
    """The viewer's text log shows no static rows: the map and plan summaries are rows at cycle 0."""
    _, rec = plan_rrd
    for e in ("/log/summary", "/log/plan"):
        (row,) = rec.timed(e, "TextLog:text", "cycle")
        assert row[0] == 0 and row[1][0], e
    assert "solved" in rec.timed("/log/plan", "TextLog:text", "cycle")[0][1][0]
    (log_view,) = rec.blueprint.views("TextLog")
    assert log_view["origin"] == "/log"


def test_turn_sense_is_the_way_the_heading_turns_both_directions():
    """Oracle: the sign of each library cycle's heading change, forward and backward (w1 flipped)."""
    from planning_fixtures import small_library

    lib = small_library()
    assert {p.direction for p in lib} == {"forward", "backward"}
    for p in lib:
        want = "straight" if p.a3_deg == 0 else ("ccw" if p.dtheta_rad > 0 else "cw")
        assert pal.turn_sense(p.a3_deg, p.direction) == want, p.id
