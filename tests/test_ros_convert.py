"""Message <-> arcnav conversions of ``arcnav.ros`` (no spinning): maps, poses, frames, covariances,
antenna wrenches, the gait-command protocol, the contact window.

Oracles: the ROS map file reader (an OccupancyGrid built from the image by map_server's rule must
give the same Map), quaternion algebra, covariance rotation by hand, and the physics of a
base-mounted force/torque sensor (torque = distance x force).
"""
from __future__ import annotations

import array
import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

pytest.importorskip("rclpy")  # skipped only where the ROS extra is truly missing

from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped, Quaternion  # noqa: E402
from nav_msgs.msg import OccupancyGrid, Odometry  # noqa: E402
from PIL import Image  # noqa: E402

from arcnav.errors import InputError  # noqa: E402
from arcnav.execution.robot_interface import Contact, CycleCommand, Fault  # noqa: E402
from arcnav.maps import load_map  # noqa: E402
from arcnav.maps.ros import occupancy_values  # noqa: E402
from arcnav.primitives.library import default_library_path, load_library  # noqa: E402
from arcnav.ros import convert  # noqa: E402
from arcnav.ros.robots import ContactMonitor, PoseMonitor, cycle_contacts  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
REAL = REPO.parent / "shared" / "maps-real"


def grid_of(values_bottom_first: np.ndarray, res: float, origin: tuple[float, float, float]) -> OccupancyGrid:
    msg = OccupancyGrid()
    msg.info.resolution = res
    msg.info.height, msg.info.width = values_bottom_first.shape
    msg.info.origin.position.x, msg.info.origin.position.y = origin[0], origin[1]
    msg.info.origin.orientation = convert.yaw_to_quaternion(origin[2])
    msg.data = array.array("b", np.ascontiguousarray(values_bottom_first, dtype=np.int8).tobytes())
    return msg


def map_server_values(yaml_path: Path) -> tuple[np.ndarray, dict]:
    import yaml

    doc = yaml.safe_load(yaml_path.read_text())
    with Image.open(yaml_path.parent / doc["image"]) as im:
        shade = np.asarray(im.convert("L"), dtype=float) / 255.0
    v = occupancy_values(shade, None, doc.get("mode", "trinary"), bool(doc["negate"]), doc["occupied_thresh"],
                         doc["free_thresh"])[::-1]
    return v, doc


@pytest.mark.parametrize("name", ["tb3_sandbox", "warehouse"])
@pytest.mark.parametrize("unknown_free", [False, True])
def test_grid_of_a_real_map_reads_as_the_map_file(name, unknown_free):
    path = REAL / f"{name}.yaml"
    if not path.exists():
        pytest.skip("shared real maps not present")
    v, doc = map_server_values(path)
    got = convert.map_from_grid(grid_of(v, doc["resolution"], tuple(doc["origin"])), "/map", unknown_free)
    want = load_map(path, unknown_is_free=unknown_free)
    assert got.resolution_m == pytest.approx(want.resolution_m)
    assert got.origin_xy_m == pytest.approx(want.origin_xy_m)
    assert np.array_equal(got.occupied, want.occupied) and np.array_equal(got.unknown, want.unknown)


def test_grid_with_a_yawed_origin_reads_as_the_yawed_map_file(tmp_path):
    rng = np.random.default_rng(0)
    pix = np.where(rng.random((30, 40)) < 0.1, 0, 254).astype(np.uint8)   # black = occupied
    pix[5:9, 10:20] = 205                                                  # grey = unknown
    Image.fromarray(pix).save(tmp_path / "m.pgm")
    (tmp_path / "m.yaml").write_text("image: m.pgm\nresolution: 0.1\norigin: [1.0, -2.0, 0.3]\nnegate: 0\n"
                                     "occupied_thresh: 0.65\nfree_thresh: 0.196\n")
    v, _ = map_server_values(tmp_path / "m.yaml")
    got = convert.map_from_grid(grid_of(v, 0.1, (1.0, -2.0, 0.3)), "/map")
    want = load_map(tmp_path / "m.yaml")
    assert got.bounds == pytest.approx(want.bounds)
    assert np.array_equal(got.occupied, want.occupied)
    assert got.obstacles.symmetric_difference(want.obstacles).area < 1e-9


def test_values_thresholds_and_unknown():
    v = np.array([[-1, 0, 49, 50, 100, 101 - 128]], dtype=np.int16)   # -27: another negative, counted unknown
    m = convert.map_from_grid(grid_of(v, 1.0, (0, 0, 0)), "/map", occupied_threshold=50)
    assert m.occupied.tolist() == [[True, False, False, True, True, True]]
    assert m.unknown.tolist() == [[True, False, False, False, False, True]]
    m = convert.map_from_grid(grid_of(v, 1.0, (0, 0, 0)), "/map", unknown_is_free=True)   # threshold 100
    assert m.occupied.tolist() == [[False, False, False, False, True, False]]


def test_malformed_grids_are_one_line_errors_naming_the_topic():
    g = grid_of(np.zeros((3, 4)), 0.1, (0, 0, 0))
    g.data = array.array("b", [0] * 11)
    with pytest.raises(InputError, match=r"^/ns/map: the OccupancyGrid has 11 values for 4 x 3 = 12 cells"):
        convert.map_from_grid(g, "/ns/map")
    g = grid_of(np.zeros((3, 4)), 0.1, (0, 0, 0))
    g.info.origin.orientation = Quaternion(x=0.3, y=0.0, z=0.0, w=0.95)
    with pytest.raises(InputError, match="roll or pitch"):
        convert.map_from_grid(g, "/map")
    g.info.origin.orientation.w = 1.0
    g.info.origin.orientation.x = 0.0
    g.info.resolution = 0.0
    with pytest.raises(InputError, match="resolution must be positive"):
        convert.map_from_grid(g, "/map")


def test_map_to_grid_and_back_is_the_same_map():
    m = load_map(REPO / "maps" / "wall_corner.yaml")
    back = convert.map_from_grid(convert.grid_from_map(m), "/map")
    assert np.array_equal(back.occupied, m.occupied) and back.bounds == pytest.approx(m.bounds)


def test_resampled_map_is_conservative():
    rng = np.random.default_rng(1)
    v = np.where(rng.random((60, 80)) < 0.05, 100, 0)
    fine = convert.map_from_grid(grid_of(v, 0.05, (0.3, -1.0, 0.0)), "/map")
    coarse = convert.resample_map(fine, 0.12)
    rows, cols = np.nonzero(fine.occupied)
    corners = [(dx, dy) for dx in (0.001, 0.049) for dy in (0.001, 0.049)]
    for dx, dy in corners:   # every part of every fine occupied cell lies in an occupied coarse cell
        xy = np.stack([0.3 + cols * 0.05 + dx, -1.0 + rows * 0.05 + dy], axis=-1)
        assert coarse.is_occupied(xy).all()
    assert coarse.occupied.mean() < 0.5


@given(st.floats(-10.0, 10.0, allow_nan=False))
def test_yaw_quaternion_round_trip(yaw):
    got = convert.quaternion_to_yaw(convert.yaw_to_quaternion(yaw))
    assert abs(math.remainder(got - yaw, 2 * math.pi)) < 1e-12
    assert -math.pi <= got < math.pi


def test_odometry_covariance_layout_and_back():
    cov = np.array([[0.04, 0.01, 0.002], [0.01, 0.09, -0.003], [0.002, -0.003, 0.0025]])
    msg = convert.odometry_msg((1.0, 2.0, 0.5), cov, convert.Frames(), convert.time_msg(12.5))
    c = np.asarray(msg.pose.covariance).reshape(6, 6)
    assert c[np.ix_([0, 1, 5], [0, 1, 5])] == pytest.approx(cov)
    assert msg.header.frame_id == "map" and msg.child_frame_id == "base_link"
    assert convert.stamp_s(msg.header.stamp) == pytest.approx(12.5)
    fix = convert.pose_from_msg(msg, convert.Frames(), 0.0)
    assert fix.pose == pytest.approx((1.0, 2.0, 0.5)) and fix.sigma == pytest.approx((0.2, 0.3, 0.05))


def test_a_pose_in_odom_is_placed_and_its_covariance_rotated():
    frames = convert.Frames(odom_in_map=(10.0, 0.0, math.pi / 2))
    msg = PoseWithCovarianceStamped()
    msg.header.frame_id = "odom"
    msg.pose.pose = convert.pose_msg((1.0, 0.0, 0.0), "odom", msg.header.stamp).pose
    c = np.zeros((6, 6))
    c[0, 0], c[1, 1], c[5, 5] = 0.01, 0.04, 0.0001      # sigma 0.1 along odom x, 0.2 along odom y
    msg.pose.covariance = c.reshape(-1)
    fix = convert.pose_from_msg(msg, frames, 0.0)
    assert fix.pose == pytest.approx((10.0, 1.0, math.pi / 2))
    assert fix.sigma == pytest.approx((0.2, 0.1, 0.01))  # odom x is map y
    bad = PoseStamped()
    bad.header.frame_id = "laser"
    bad.pose.orientation.w = 1.0
    with pytest.raises(InputError, match="frame 'laser'"):
        convert.pose_from_msg(bad, frames, 0.0)
    no_cov = convert.pose_from_msg(Odometry(), frames, 0.0)   # zero covariance: not stated
    assert no_cov.sigma is None


@pytest.mark.parametrize("d", [0.01, 0.12, 0.3])
def test_antenna_wrench_round_trip_places_the_contact(d):
    spec = convert.AntennaSpec("antenna/left", (0.6, 0.0), math.radians(30.0), 0.3)
    point = spec.point_at(d)
    w = convert.wrench_msg(spec, Contact(point, 0.8, 0.5, (0.0, 0.0, 0.0)), "antenna_0", convert.time_msg(1.0))
    assert w.wrench.torque.z == pytest.approx(d * w.wrench.force.y)    # the moment at the base
    force, got = convert.contact_from_wrench(w, spec)
    assert force == pytest.approx(0.8) and got == pytest.approx(point, abs=1e-9)
    force, got = convert.contact_from_wrench(convert.wrench_msg(spec, None, "a", convert.time_msg(1.0)), spec)
    assert force == 0.0 and got == pytest.approx(spec.point_at(0.3))


def test_gait_protocol_round_trip_and_malformed_messages():
    cmd = CycleCommand(cycle=7, a3_deg=-12.5, k1=0.2, direction="backward")
    got = convert.parse_gait_command(convert.gait_command(cmd, 4.0))
    assert got["action"] == "run" and got["command"] == cmd and got["period_s"] == 4.0
    assert convert.parse_gait_command(convert.stop_command("release", 7, "done"))["action"] == "release"
    for bad, words in (("{", "not JSON"), ("[1]", "JSON object"), ('{"action": "dance"}', "unknown action"),
                       ('{"cycle": 1, "a3_deg": 1}', "needs cycle, a3_deg, k1, direction"),
                       ('{"cycle": 1, "a3_deg": 1, "k1": 0, "direction": "sideways"}', "needs")):
        with pytest.raises(InputError, match=words):
            convert.parse_gait_command(bad)
    faults = (Fault("temperature", "servo 12 (pitch_2): temperature 85 C above 70 C", 12, "pitch_2"),
              Fault("rate", "late", stop=False))
    rep = convert.parse_driver_report(convert.driver_report(7, "done", 1.0, 5.0, False, 0.4, faults))
    assert rep["completed"] is False and rep["fraction"] == 0.4 and rep["t_end"] == 5.0
    assert rep["faults"] == faults
    assert convert.parse_driver_report(convert.driver_report(7, "started", 1.0))["state"] == "started"
    with pytest.raises(InputError, match="malformed driver report"):
        convert.parse_driver_report(json.dumps({"cycle": "x", "state": "done"}))


def test_contacts_of_a_cycle_are_rising_edges_in_its_window():
    spec = convert.AntennaSpec("a", (0.6, 0.0), 0.0, 0.3)
    mon = ContactMonitor([spec], contact_force_n=0.2)
    for t, f in ((0.1, 0.0), (0.5, 1.0), (0.6, 1.0), (0.7, 0.0), (0.8, 2.0), (1.2, 0.0)):
        mon.add(0, t, f, spec.point_at(0.1))
    assert [s.stamp_s for _, s in mon.events(0.0, 1.0)] == [0.5, 0.8]
    assert [s.stamp_s for _, s in mon.events(0.55, 1.0)] == [0.8]     # 0.6 continues a contact that began before
    lib = load_library(default_library_path())
    poses = PoseMonitor("/pose", 1.0)
    poses.add(convert.PoseFix((1.0, 2.0, 0.0), None, 0.45, 0.0, "map"))
    cmd = CycleCommand(0, 0.0, 0.0, "forward")
    cs = cycle_contacts(mon, poses, lib, cmd, (0.0, 0.0, 0.0), 0.0, 1.0, 0.5)
    assert [c.phase for c in cs] == pytest.approx([0.25, 0.4])        # stamp / window x the fraction that ran
    assert cs[0].pose_at_contact == (1.0, 2.0, 0.0)                   # the pose topic's fix at the stamp
    assert cs[1].force_n == 2.0


def test_reports_of_another_run_are_dropped():
    from arcnav.ros.robots import AbortFlag, TopicRobot

    lib = load_library(default_library_path())
    sent: list[str] = []
    robot = TopicRobot(lib, sent.append, lambda: 0.0, AbortFlag(), None, None, (0.0, 0.0, 0.0), run_id=2,
                       start_timeout_s=0.05)
    cmd = CycleCommand(0, 0.0, 0.0, "forward")
    robot.on_report(convert.parse_driver_report(convert.driver_report(0, "started", 1.0, run=1)))   # a late one
    obs = robot.execute(cmd)
    assert json.loads(sent[0])["run"] == 2 and json.loads(sent[0])["cycle"] == 0
    assert not obs.completed and obs.faults[0].kind == "bus"          # the earlier run's report did not count
    assert json.loads(sent[-1])["action"] == "stop"
    assert convert.parse_gait_command(sent[0])["run"] == 2
