"""``arcnav ros sim`` with ``model: mujoco`` (the physics plant as the gait driver), in one process.

Oracle: the plant is deterministic for a seed, so a second plant opened directly with
:func:`arcnav.sim.open_mujoco_robot` (same library, world, start and seed) and given the same
commands must end each cycle where the node's plant did; the node's ``gait_status`` reports and
its ``nav_msgs/Odometry`` pose (``pose_type: odometry``, a noiseless tracker) must say so.
"""
from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")  # skipped only where the ROS extra is truly missing
pytest.importorskip("mujoco")

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"   # before any context exists

from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from arcnav.execution.robot_interface import CycleCommand  # noqa: E402
from arcnav.primitives.control import Direction  # noqa: E402
from arcnav.ros import convert  # noqa: E402
from arcnav.ros.session import RosSession  # noqa: E402
from arcnav.ros.sim_node import SimRobotNode  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
WORLD = REPO / "maps" / "wall_corner.yaml"
DOMAIN = 1 + (os.getpid() + 61) % 100   # one domain per test process (not the other ROS tests')
SEED = 5
COMMANDS = [CycleCommand(0, 20.0, 0.0, Direction.FORWARD), CycleCommand(1, -20.0, 0.0, Direction.FORWARD),
            CycleCommand(2, 0.0, 0.0, Direction.BACKWARD)]


def test_mujoco_driver_node_moves_as_the_plant_does():
    from arcnav.maps import load_map
    from arcnav.primitives.library import default_library_path, load_library
    from arcnav.sim import open_mujoco_robot

    world = load_map(str(WORLD))
    assert world.scenario is not None
    start = tuple(float(v) for v in world.scenario.start)
    library = load_library(default_library_path())
    direct = open_mujoco_robot(library, world=world, start_pose=start, seed=SEED, tracker=False)
    try:
        want = [np.asarray(direct.execute(c).true_pose, dtype=float) for c in COMMANDS]
    finally:
        direct.close()

    s = RosSession(domain_id=DOMAIN)
    ns = f"/t{os.getpid()}_mjsim"
    kw = {"namespace": ns, "context": s.context}
    try:
        sim = s.add(SimRobotNode(parameter_overrides=[
            Parameter("world", value=str(WORLD)), Parameter("model", value="mujoco"), Parameter("seed", value=SEED),
            Parameter("time_scale", value=50.0), Parameter("pose_type", value="odometry"),
            Parameter("tracker_sigma", value=[0.0, 0.0, 0.0])], **kw))
        client = s.add(Node("driver_client", **kw))
        reports: list[dict] = []
        poses: list[Odometry] = []
        client.create_subscription(String, "gait_status", lambda m: reports.append(convert.parse_driver_report(m.data)), 20)
        client.create_subscription(Odometry, "pose", poses.append, 200)
        pub = client.create_publisher(String, "gait_command", 10)
        assert s.spin(lambda: bool(poses) and pub.get_subscription_count() > 0, 10)
        assert convert.pose_from_msg(poses[-1], convert.Frames(), 0.0).pose == pytest.approx(start, abs=1e-9)
        for k, cmd in enumerate(COMMANDS):
            pub.publish(String(data=convert.gait_command(cmd, library.period_s, run=7)))
            assert s.spin(lambda k=k: sum(r["state"] == "done" for r in reports) > k, 60), reports[-2:]
            done = [r for r in reports if r["state"] == "done"][k]
            assert done["cycle"] == cmd.cycle and done["run"] == 7
            assert done["t_end"] >= done["t_start"]
            # the cycle's own end-of-cycle fix, the one the report names: a pose-rate tick read a moment
            # before the cycle ended may arrive after it (as it may at the executor, which waits by stamp)
            assert done.get("pose_stamp") is not None, done
            stamp = float(done["pose_stamp"])

            def fixes(stamp: float = stamp) -> list[Odometry]:
                return [m for m in poses if convert.stamp_s(m.header.stamp) == pytest.approx(stamp, abs=1e-9)]

            assert s.spin(lambda: bool(fixes()), 5)
            fix = fixes()[-1]
            got = np.array(convert.pose_from_msg(fix, convert.Frames(), 0.0).pose)
            assert fix.header.frame_id == "map" and fix.child_frame_id == "base_link"
            # where the directly driven plant ended this cycle (the same physics, step for step)
            assert np.hypot(*(got[:2] - want[k][:2])) < 1e-6, (k, got, want[k])
            assert abs(math.remainder(got[2] - want[k][2], 2 * math.pi)) < 1e-6
            assert sim.true_pose == pytest.approx(tuple(want[k]), abs=1e-6)
        # the plant really walked and turned (not a frozen pose)
        assert np.hypot(*(want[0][:2] - np.array(start[:2]))) > 0.05
        assert abs(math.remainder(want[0][2] - start[2], 2 * math.pi)) > math.radians(1.0)
        assert [r["state"] for r in reports] == ["started", "done"] * len(COMMANDS)
        pub.publish(String(data=convert.stop_command("release", None, "test over")))
        assert s.spin(lambda: sim.released, 5)
    finally:
        s.close()
