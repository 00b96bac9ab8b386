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
    v = np.array([[-1, 0, 49, 50, 100, 101 - 128]], dtype=np.int16)   # -27: outside -1..100, lethal (not unknown)
    m = convert.map_from_grid(grid_of(v, 1.0, (0, 0, 0)), "/map", occupied_threshold=50)
    assert m.occupied.tolist() == [[True, False, False, True, True, True]]
    assert m.unknown.tolist() == [[True, False, False, False, False, False]]
    m = convert.map_from_grid(grid_of(v, 1.0, (0, 0, 0)), "/map", unknown_is_free=True)   # threshold 100
    assert m.occupied.tolist() == [[False, False, False, False, True, True]]
    assert m.meta["out_of_range_cells"] == 1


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


# -- what a cycle's observation is made of, whatever order and delay the messages come with --------------
def _fix(x: float, stamp: float) -> convert.PoseFix:
    return convert.PoseFix((x, 0.0, 0.0), None, stamp, 0.0, "map")


def test_pose_lookups_go_by_stamp_not_by_arrival():
    poses = PoseMonitor("/pose", 1.0)
    for x, t in ((1.0, 10.0), (3.0, 10.3), (2.0, 10.1), (0.5, 9.9)):   # 10.1 overtaken by 10.3, 9.9 very late
        poses.add(_fix(x, t))
    assert poses.wait_stamped_after(10.05, 0.0).stamp_s == 10.1       # the first fix after the end, not the newest
    assert poses.wait_stamped_after(10.0, 0.0).stamp_s == 10.0        # stamped at the end counts
    assert poses.wait_stamped_after(10.4, 0.0) is None
    assert poses.at(10.2).stamp_s == 10.1 and poses.at(10.0).stamp_s == 10.0 and poses.at(9.0) is None
    assert poses.wait_stamped(10.1 + 2e-7, 0.0).pose[0] == 2.0         # a stamp's float rounding is the same stamp
    assert poses.wait_stamped(10.2, 0.01) is None


def test_a_late_sample_is_placed_by_its_stamp():
    spec = convert.AntennaSpec("a", (0.6, 0.0), 0.0, 0.3)
    mon = ContactMonitor([spec], contact_force_n=0.2)
    for t, f in ((1.0, 1.0), (2.0, 0.0), (3.0, 1.0), (2.5, 0.0)):    # 2.5 arrives after 3.0
        mon.add(0, t, f, spec.point_at(0.1))
    assert [s.stamp_s for _, s in mon.events(2.0, 3.0)] == [3.0]       # a rising edge: 2.5 was below
    assert mon.wait_stamped([2.0, 3.0], 0.0) and not mon.wait_stamped([2.0, 3.5], 0.01)
    assert mon.wait_until(3.0, 0.0) and not mon.wait_until(3.5, 0.0)


def test_a_contact_stamped_at_the_cycle_end_is_at_its_end_exactly():
    """Absolute ROS times in float seconds resolve ~0.24 us: the phase of the end's sample must not depend on it."""
    spec = convert.AntennaSpec("a", (0.6, 0.0), 0.0, 0.3)
    lib = load_library(default_library_path())
    t0, t1 = 1_797_553_460.123456, 1_797_553_460.133456    # a 10 ms cycle (time_scale 200)
    for jitter in (0.0, 2.4e-7, -2.4e-7):
        mon = ContactMonitor([spec], contact_force_n=0.2)
        mon.add(0, t0, 0.0, spec.point_at(0.1))
        mon.add(0, t1 + jitter, 1.0, spec.point_at(0.1))
        cs = cycle_contacts(mon, None, lib, CycleCommand(0, 0.0, 0.0, "forward"), (0.0, 0.0, 0.0), t0, t1, 0.65625)
        assert [c.phase for c in cs] == [0.65625]


def test_driver_reports_name_the_cycle_messages():
    text = convert.driver_report(3, "done", 1.0, 2.0, True, 1.0, (), run=0, pose_stamp=2.0, wrench_stamps=(1.0, 2.0))
    rep = convert.parse_driver_report(text)
    assert rep["pose_stamp"] == 2.0 and rep["wrench_stamps"] == (1.0, 2.0)
    rep = convert.parse_driver_report(convert.driver_report(3, "done", 1.0, 2.0))
    assert rep["pose_stamp"] is None and rep["wrench_stamps"] is None
    with pytest.raises(InputError, match="pose_stamp must be finite"):
        convert.parse_driver_report(text.replace('"pose_stamp": 2.0', '"pose_stamp": NaN'))
    t = 1_797_553_460.1234567891
    assert convert.stamp_s(convert.time_msg(convert.exact_stamp_s(t))) == convert.exact_stamp_s(t)


def _topic_robot(poses, contacts, sent, **kw):
    from arcnav.ros.robots import AbortFlag, TopicRobot

    lib = load_library(default_library_path())
    return TopicRobot(lib, sent.append, lambda: 0.0, AbortFlag(), poses, contacts, (0.0, 0.0, 0.0), run_id=0, **kw)


def test_the_named_messages_are_waited_for_and_their_absence_is_a_fault():
    import threading

    spec = convert.AntennaSpec("a", (0.6, 0.0), 0.0, 0.3)
    poses, contacts, sent = PoseMonitor("/pose", 1.0), ContactMonitor([spec], 0.2), []
    robot = _topic_robot(poses, contacts, sent, sync_timeout_s=5.0, pose_wait_s=0.0, contact_grace_s=0.0)
    cmd = CycleCommand(0, 0.0, 0.0, "forward")
    robot.on_report(convert.parse_driver_report(convert.driver_report(0, "started", 1.0, run=0)))
    robot.on_report(convert.parse_driver_report(convert.driver_report(
        0, "done", 1.0, 2.0, False, 0.5, run=0, pose_stamp=2.0, wrench_stamps=(1.0, 2.0))))
    poses.add(_fix(9.0, 2.5))                   # a later fix came first: not the cycle's
    contacts.add(0, 1.0, 0.0, spec.point_at(0.1))

    def late() -> None:                         # the cycle's own messages, well after any grace window
        poses.add(_fix(7.0, 2.0))
        contacts.add(0, 2.0, 1.0, spec.point_at(0.1))

    timer = threading.Timer(0.3, late)
    timer.start()
    obs = robot.execute(cmd)
    timer.join()
    assert obs.pose[0] == 7.0 and not obs.faults
    assert [c.phase for c in obs.contacts] == [0.5] and obs.contacts[0].pose_at_contact[0] == 7.0

    poses, contacts, sent = PoseMonitor("/pose", 1.0), ContactMonitor([spec], 0.2), []
    robot = _topic_robot(poses, contacts, sent, sync_timeout_s=0.05)
    robot.on_report(convert.parse_driver_report(convert.driver_report(0, "started", 1.0, run=0)))
    robot.on_report(convert.parse_driver_report(convert.driver_report(
        0, "done", 1.0, 2.0, True, 1.0, run=0, pose_stamp=2.0, wrench_stamps=(1.0, 2.0))))
    poses.add(_fix(9.0, 2.5))                   # a fix after the end, but not the one named
    obs = robot.execute(cmd)
    assert obs.pose is None and [f.kind for f in obs.faults] == ["bus"] and obs.faults[0].stop
    assert "the pose stamped 2.000000 on /pose and the antenna samples stamped 1.000000, 2.000000 on a" \
           in obs.faults[0].message and "did not arrive within 0.05 s" in obs.faults[0].message


def test_the_watchdog_does_not_count_its_own_stall_as_the_sources_silence(monkeypatch):
    """Unbound on a stand-in node, with a scripted clock: a 3 s stall of the node's callbacks, then the
    timer first (the fixes of the stall still queued); then a source that is really silent."""
    from types import SimpleNamespace

    from arcnav.ros import executor_node
    from arcnav.ros.robots import AbortFlag

    clock = [100.0]
    monkeypatch.setattr(executor_node.time, "monotonic", lambda: clock[0])
    poses = PoseMonitor("/pose", 1.0)
    poses.add(convert.PoseFix((0.0, 0.0, 0.0), None, 0.0, 100.0, "map"))
    node = SimpleNamespace(_wd_last_s=100.0, _wd_fix_s=None, _wd_stalled_s=0.0, pose=poses, _running=True,
                           abort=AbortFlag())

    def tick(dt: float) -> None:
        clock[0] += dt
        executor_node.ExecutorNode._watchdog(node)

    tick(0.05)
    tick(3.0)                    # the stall: the watchdog's first run after it
    tick(0.05)
    assert not node.abort.is_set
    poses.add(convert.PoseFix((0.0, 0.0, 0.0), None, 1.0, clock[0], "map"))   # the queued fixes come in
    for _ in range(19):
        tick(0.05)
    assert not node.abort.is_set  # 0.95 s of running time without a fix
    tick(0.05)
    tick(0.05)
    assert node.abort.is_set and "pose source lost: no pose for 1.05 s on /pose" in node.abort._reason
