"""``arcnav ros planner`` in one process with localhost-only discovery.

Oracle: the ``nav_msgs/Path`` the node publishes for an OccupancyGrid built from a real ROS map
exactly as map_server builds it (the image's values by map_server's rule) must be the path
``arcnav plan MAP.yaml --json`` writes for the same map file and query (same library, same
resolution) within 1e-6: the message reader and the file reader are different code paths.
"""
from __future__ import annotations

import array
import functools
import json
import math
import os
import time
from pathlib import Path

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")  # skipped only where the ROS extra is truly missing

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"   # before any context exists

from nav_msgs.msg import OccupancyGrid  # noqa: E402
from PIL import Image  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from visualization_msgs.msg import Marker  # noqa: E402

from arcnav.cli.main import run as cli  # noqa: E402
from arcnav.maps.ros import occupancy_values  # noqa: E402
from arcnav.ros import convert  # noqa: E402
from arcnav.ros.client import PlannerClient  # noqa: E402
from arcnav.ros.planner_node import PlannerNode  # noqa: E402
from arcnav.ros.session import RosSession  # noqa: E402

REAL = Path(__file__).resolve().parents[2] / "shared" / "maps-real"
WAREHOUSE = REAL / "warehouse.yaml"
DOMAIN = 1 + os.getpid() % 100   # one domain per test process: no cross-talk with other runs
START = (-5.5, -18.0, math.pi / 2)   # up an aisle between two racks, then out of it
GOAL = (-4.0, -1.0, 0.0)

pytestmark = pytest.mark.skipif(not WAREHOUSE.exists(), reason="shared real maps not present")


@functools.lru_cache(maxsize=2)
def map_server_grid(yaml_path: Path, frame: str = "map") -> OccupancyGrid:
    """The OccupancyGrid nav2_map_server publishes for a trinary map (its own rule, from the image)."""
    import yaml

    doc = yaml.safe_load(yaml_path.read_text())
    with Image.open(yaml_path.parent / doc["image"]) as im:
        shade = np.asarray(im.convert("L"), dtype=float) / 255.0
    values = occupancy_values(shade, None, doc.get("mode", "trinary"), bool(doc["negate"]), doc["occupied_thresh"],
                              doc["free_thresh"])[::-1]   # map_server's data: row 0 at the bottom
    msg = OccupancyGrid()
    msg.header.frame_id = frame
    msg.info.resolution = float(doc["resolution"])
    msg.info.height, msg.info.width = values.shape
    msg.info.origin.position.x, msg.info.origin.position.y = float(doc["origin"][0]), float(doc["origin"][1])
    msg.info.origin.orientation.w = 1.0
    msg.data = array.array("b", np.ascontiguousarray(values, dtype=np.int8).tobytes())
    return msg


Client = PlannerClient   # the package's client of the planner node (arcnav.ros.client)


@pytest.fixture(scope="module")
def graph():
    s = RosSession(domain_id=DOMAIN)
    ns = f"/t{os.getpid()}_planner"
    planner = s.add(PlannerNode(namespace=ns, context=s.context))
    client = Client(s, ns)
    client.pub_map.publish(map_server_grid(WAREHOUSE))
    assert s.spin(lambda: planner.last_status.get("state") == "ready", 60), planner.last_status
    client.start(START)
    s.spin(lambda: planner._start is not None, 5)
    yield s, planner, client
    s.close()


def test_path_matches_the_cli_plan_of_the_same_map_file(graph, tmp_path):
    s, planner, client = graph
    n0 = len(client.paths)
    t0 = time.perf_counter()
    client.goal(GOAL)
    assert s.spin(lambda: len(client.paths) > n0 and len(client.docs) > n0, 30), client.status[-3:]
    latency = time.perf_counter() - t0
    got = convert.path_poses(client.paths[-1])
    assert client.paths[-1].header.frame_id == "map"
    out = tmp_path / "plan.json"
    code = cli(["plan", str(WAREHOUSE), "--start", f"{START[0]},{START[1]},{math.degrees(START[2])}",
                "--goal", f"{GOAL[0]},{GOAL[1]},{math.degrees(GOAL[2])}", "--json", str(out)])
    assert code == 0
    want = np.array(json.loads(out.read_text())["path"])
    assert got.shape == want.shape
    assert np.abs(got[:, :2] - want[:, :2]).max() < 1e-6
    assert np.abs(np.angle(np.exp(1j * (got[:, 2] - want[:, 2])))).max() < 1e-6
    # the plan document on plan_json is the same plan, in the arcnav.plan format
    doc = client.docs[-1]
    assert doc["format"] == "arcnav.plan" and doc["version"] == 1 and doc["map"] == planner.map_topic
    assert np.abs(np.array(doc["path"]) - want).max() < 1e-6
    assert latency < 30.0


def test_markers_draw_each_cycle_in_its_turn_sense(graph):
    s, planner, client = graph
    assert s.spin(lambda: bool(client.markers) and bool(client.docs), 30)
    ma, doc = client.markers[-1], client.docs[-1]
    assert ma.markers[0].action == Marker.DELETEALL
    arcs = [m for m in ma.markers if m.ns.endswith("/arcs")]
    assert len(arcs) == doc["cycles"]
    from arcnav.viz import palette as pal

    for m, st in zip(arcs, doc["steps"], strict=True):
        turn = math.remainder(st["end_pose"][2] - st["start_pose"][2], 2 * math.pi)
        want = pal.turn_color(st["a3_deg"], st["direction"], turn)
        assert (round(m.color.r * 255), round(m.color.g * 255), round(m.color.b * 255)) == want[:3]
        # each arc runs from its cycle's start to its end
        assert math.hypot(m.points[0].x - st["start_pose"][0], m.points[0].y - st["start_pose"][1]) < 1e-6
        assert math.hypot(m.points[-1].x - st["end_pose"][0], m.points[-1].y - st["end_pose"][1]) < 1e-6
    tol = [m for m in ma.markers if m.ns.endswith("/goal_tolerance")][0]
    pts = np.array([(p.x - GOAL[0], p.y - GOAL[1]) for p in tol.points])
    r = np.hypot(pts[:, 0], pts[:, 1])
    xy = doc["goal_tolerance"]["xy_m"]
    circle = pts[np.abs(r - xy) < 1e-6]
    assert len(circle) >= 2 * 96                                   # the circle, as a line list
    assert doc["goal_tolerance"]["any_heading"] is False           # the default: a goal pose means a pose
    # the heading rays: from the goal, at goal theta +/- the heading tolerance
    rays = pts[r > xy + 1e-6]
    ang = sorted({round(math.remainder(math.atan2(y, x) - GOAL[2], 2 * math.pi), 6) for x, y in rays})
    th = doc["goal_tolerance"]["theta_rad"]
    assert ang == pytest.approx([-th, th], abs=1e-5)


def occupied_cell_centre(grid: OccupancyGrid, near: tuple[float, float]) -> tuple[float, float]:
    """The centre of the known-occupied (100) cell nearest ``near``."""
    v = np.frombuffer(bytes(grid.data), dtype=np.int8).reshape(grid.info.height, grid.info.width)
    rows, cols = np.nonzero(v == 100)
    res, ox, oy = grid.info.resolution, grid.info.origin.position.x, grid.info.origin.position.y
    x, y = ox + (cols + 0.5) * res, oy + (rows + 0.5) * res
    k = int(np.argmin(np.hypot(x - near[0], y - near[1])))
    return float(x[k]), float(y[k])


@pytest.mark.parametrize("goal, words", [("wall", "inside an obstacle"),                    # a rack's edge
                                         ((-9.0, -12.0, 0.0), "in unknown space"),          # inside a rack
                                         ((40.0, 0.0, 0.0), "outside the map"),
                                         ((0.0, 0.0, 0.0), "frame 'base_link'")])
def test_bad_goal_is_an_error_status_and_no_plan(graph, goal, words):
    s, planner, client = graph
    if goal == "wall":
        goal = (*occupied_cell_centre(map_server_grid(WAREHOUSE), (-8.0, -12.0)), 0.0)
    n_paths, n_status = len(client.paths), len(client.status)
    frame = "base_link" if "frame" in words else "map"
    client.goal(goal, frame)
    assert s.spin(lambda: any(x["state"] == "bad_input" for x in client.status[n_status:]), 20), client.status[-3:]
    bad = [x for x in client.status[n_status:] if x["state"] == "bad_input"][-1]
    assert words in bad["message"]
    s.spin(timeout_s=0.3)
    assert len(client.paths) == n_paths            # no plan published
    # the node is alive: the next good goal is planned
    client.goal(GOAL)
    assert s.spin(lambda: len(client.paths) > n_paths, 30), client.status[-3:]


def test_map_and_library_prepared_once_per_map_message(graph):
    s, planner, client = graph
    prep = planner.setup.prepared
    n_paths = len(client.paths)
    client.goal((2.0, -12.0, -math.pi / 2))
    assert s.spin(lambda: len(client.paths) > n_paths, 30), client.status[-3:]
    assert planner.setup.prepared is prep                       # the same context served every goal
    assert client.states().count("preparing") <= 1 and "preparing" not in client.states()[1:]


def test_parameters_are_declared_with_descriptions_and_checked(graph):
    s, planner, _ = graph
    from arcnav.ros.params import FRAME_PARAMS, PLANNER_PARAMS

    names = [p.name for p in PLANNER_PARAMS + FRAME_PARAMS]
    for d in planner.describe_parameters(names):
        assert d.description, d.name
    for flag in ("library", "planner", "resolution_m", "goal_tolerance_xy_m", "goal_tolerance_deg", "risk",
                 "time_limit_s"):
        assert planner.has_parameter(flag)
    res = planner.set_parameters([Parameter("weight", value=0.5)])[0]          # below its range
    assert not res.successful
    res = planner.set_parameters([Parameter("planner", value="dijkstra")])[0]  # not a planner
    assert not res.successful and "dijkstra" in res.reason
    assert planner.get_parameter("weight").value == 1.5
    # a valid change prepares the last map again with it, before the next goal
    assert planner.set_parameters([Parameter("weight", value=2.0)])[0].successful
    assert s.spin(lambda: (p := planner.setup.prepared) is not None and p.options.weight == 2.0, 30)
    assert planner.last_status["state"] == "ready"


def test_the_goal_tolerance_parameters_default_to_a_pose_and_any_heading_is_asked_for():
    from arcnav.errors import InputError
    from arcnav.ros.params import PLANNER_PARAMS, goal_tolerance

    defaults = {p.name: p.default for p in PLANNER_PARAMS}
    assert defaults["goal_any_heading"] is False
    assert goal_tolerance(defaults) == pytest.approx((0.25, 0.25))                  # Nav2's goal checker
    assert goal_tolerance({**defaults, "goal_any_heading": True}) == (0.25, math.pi)
    assert goal_tolerance({**defaults, "goal_tolerance_deg": 180.0}) == (0.25, math.pi)
    assert goal_tolerance({**defaults, "goal_tolerance_deg": 30.0}) == pytest.approx((0.25, math.radians(30)))
    with pytest.raises(InputError, match="goal_tolerance"):
        goal_tolerance({**defaults, "goal_tolerance_xy_m": -1.0})


def test_odom_goal_is_placed_by_the_fixed_transform():
    frames = convert.Frames(odom_in_map=(1.0, 2.0, math.pi / 2))
    p = frames.to_map("odom", (1.0, 0.0, 0.0))
    assert p == pytest.approx((1.0, 3.0, math.pi / 2))
    assert frames.to_map("map", (1.0, 0.0, 0.0)) == (1.0, 0.0, 0.0)
    assert frames.to_map("camera", (1.0, 0.0, 0.0)) is None
