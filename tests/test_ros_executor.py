"""``arcnav ros executor`` with the simulated robot's driver node, in one process (localhost-only discovery).

Checked from the outside: the simulator's *true* pose (not the executor's estimate) reaches the
shipped scenario's goal through a world with an obstacle the planning map lacks; one estimate is
published per cycle; a new goal replans mid-run; a pose topic that falls silent stops the robot
safely (stop, then release, and no further gait command); a driver that never answers is a fault;
and on the Dynamixel path, a silent pose source stops a cycle at its next control tick with torque
off confirmed inside the protocol 2.0 emulator.
"""
from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")  # skipped only where the ROS extra is truly missing

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"   # before any context exists

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from arcnav.planning.goal import GoalRegion  # noqa: E402
from arcnav.ros import convert  # noqa: E402
from arcnav.ros.executor_node import ExecutorNode  # noqa: E402
from arcnav.ros.map_node import MapPublisherNode  # noqa: E402
from arcnav.ros.session import RosSession  # noqa: E402
from arcnav.ros.sim_node import SimRobotNode  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
MAP = REPO / "maps" / "wall_corner.yaml"
WORLD = REPO / "maps" / "worlds" / "wall_corner_hidden.yaml"
DOMAIN = 1 + (os.getpid() + 37) % 100   # one domain per test process (and not the planner tests')
TOL = (0.4, math.radians(30.0))          # the scenario's tolerance
TOL_PARAMS = [Parameter("goal_tolerance_xy_m", value=TOL[0]), Parameter("goal_tolerance_deg", value=30.0)]


class Watcher:
    """A node that sends goals and keeps what the executor publishes."""

    def __init__(self, session: RosSession, ns: str) -> None:
        self.node = session.add(Node("watcher", namespace=ns, context=session.context))
        self.estimates: list[Odometry] = []
        self.status: list[dict] = []
        self.log: list[dict] = []
        self.diag: list[DiagnosticArray] = []
        self.commands: list[dict] = []
        n = self.node
        n.create_subscription(Odometry, "arcnav_executor/estimate", self.estimates.append, 100)
        n.create_subscription(String, "arcnav_executor/status", lambda m: self.status.append(json.loads(m.data)), 100)
        n.create_subscription(String, "arcnav_executor/run_log", lambda m: self.log.append(json.loads(m.data)), 200)
        n.create_subscription(String, "gait_command", lambda m: self.commands.append(json.loads(m.data)), 100)
        n.create_subscription(DiagnosticArray, "/diagnostics", self.diag.append, 100)
        self.pub_goal = n.create_publisher(PoseStamped, "goal_pose", 10)

    def goal(self, pose: tuple[float, float, float]) -> None:
        self.pub_goal.publish(convert.pose_msg(pose, "map", self.node.get_clock().now().to_msg()))


@pytest.fixture(scope="module")
def graph():
    s = RosSession(domain_id=DOMAIN)
    ns = f"/t{os.getpid()}_exec"
    kw = {"namespace": ns, "context": s.context}
    s.add(MapPublisherNode(parameter_overrides=[Parameter("map_file", value=str(MAP))], **kw))
    sim = s.add(SimRobotNode(parameter_overrides=[Parameter("world", value=str(WORLD)), Parameter("time_scale", value=200.0),
                                                  Parameter("seed", value=3),
                                                  # a precise tracker: the run starts where the scenario does, so the
                                                  # first plan's last leg meets the hidden crate
                                                  Parameter("tracker_sigma", value=[1e-4, 1e-4, 0.01])], **kw))
    # the plain planner (risk 0): with the rebuilt libraries (issue 12) its route no longer grazes the wall's
    # end, and it is the route the demo world's crate stands on (risk 1 keeps a clearance that misses the crate)
    ex = s.add(ExecutorNode(parameter_overrides=TOL_PARAMS + [Parameter("risk", value=0.0)], **kw))
    w = Watcher(s, ns)
    assert s.spin(lambda: ex.last_status.get("state") == "ready", 60), ex.last_status
    s.spin(lambda: ex.pose is not None and ex.pose.fresh() is not None, 5)
    yield s, ex, sim, w
    s.close()


def _run(s: RosSession, ex: ExecutorNode, n_before: int, timeout_s: float = 60.0):
    assert s.spin(lambda: len(ex.results) > n_before, timeout_s), ex.last_status
    s.spin(timeout_s=0.2)     # the last messages (release, final status) arrive
    return ex.results[-1]


def test_reaches_the_scenario_goal_through_a_hidden_obstacle(graph):
    s, ex, sim, w = graph
    goal = (11.0, 9.0, 0.0)
    n0, e0, l0 = len(ex.results), len(w.estimates), len(w.log)
    w.goal(goal)
    res = _run(s, ex, n0)
    fin = res.final
    assert fin["status"] == "reached", fin["reason"]
    assert GoalRegion(goal, *TOL).contains(sim.true_pose), sim.true_pose          # the simulator's truth, not the estimate
    cycles = fin["cycles"]
    assert cycles >= 30
    assert len(w.estimates) - e0 == cycles + 1                            # the start, then one per cycle
    est = w.estimates[-1]
    assert est.header.frame_id == "map" and est.child_frame_id == "base_link"
    assert est.pose.covariance[0] > 0 and est.pose.covariance[7] > 0 and est.pose.covariance[35] > 0
    rec = [r for r in w.log[l0:]]
    assert rec[0]["type"] == "header" and rec[-1]["type"] == "final" and rec[-1]["status"] == "reached"
    assert sum(r["type"] == "cycle" for r in rec) == cycles
    assert all(r["observed_pose"] is not None for r in rec if r["type"] == "cycle")   # the pose topic fed every cycle
    # the crate is not on the planning map: the antenna topics told the executor about it
    assert fin["contacts"] >= 1 and fin["replans"] >= 1
    touched = [p for p in fin["contact_points"]]
    # every contact (its disc centre, one disc radius beyond the touch) is at the crate: 0.6 m at (9.3, 9.2)
    assert touched and all(max(abs(p[0] - 9.3), abs(p[1] - 9.2)) < 0.3 + 0.3 for p in touched), touched
    # the driver was stopped and released at the end
    actions = [c["action"] for c in sim.commands]
    assert actions[-2:] == ["stop", "release"]
    assert any(d.status and "executor" in d.status[0].name for d in w.diag)


def test_a_new_goal_during_a_run_replans_to_it(graph):
    s, ex, sim, w = graph
    first, second = (4.0, 9.5, math.pi), (8.0, 10.5, 0.0)
    n0, l0 = len(ex.results), len(w.log)
    w.goal(first)
    assert s.spin(lambda: sum(r["type"] == "cycle" for r in w.log[l0:]) >= 4, 30)
    w.goal(second)
    res = _run(s, ex, n0)
    assert res.final["status"] == "reached", res.final["reason"]
    assert any(r.get("replan_reason") == "new goal" for r in res.records)
    assert GoalRegion(second, *TOL).contains(sim.true_pose), sim.true_pose
    assert len(ex.results) == n0 + 1                                      # one run, retargeted


def test_a_silent_pose_topic_stops_the_robot_safely(graph):
    s, ex, sim, w = graph
    n0, l0, c0 = len(ex.results), len(w.log), len(sim.commands)
    w.goal((11.0, 9.0, 0.0))
    assert s.spin(lambda: sum(r["type"] == "cycle" for r in w.log[l0:]) >= 3, 30)
    sim.set_parameters([Parameter("publish_pose", value=False)])
    t_off = time.monotonic()
    try:
        res = _run(s, ex, n0, 20.0)
        stopped_after = time.monotonic() - t_off
        n_cmd = len(sim.commands)
        s.spin(timeout_s=0.5)
        assert len(sim.commands) == n_cmd                                 # nothing more was sent
    finally:
        sim.set_parameters([Parameter("publish_pose", value=True)])
    fin = res.final
    assert fin["status"] == "failed"
    assert "pose source lost" in fin["reason"] and "robot stopped and released" in fin["reason"]
    actions = [c["action"] for c in sim.commands[c0:]]
    assert actions[-2:] == ["stop", "release"]
    assert stopped_after < ex.pose.timeout_s + 2.0                        # within the timeout, not at the cycle limit
    assert w.status[-1]["state"] == "failed"
    assert s.spin(lambda: ex.pose.fresh() is not None, 5)                  # the pose source is back ...
    n1 = len(ex.results)
    w.goal((11.0, 9.0, 0.0))                                              # ... and the next goal runs again
    assert _run(s, ex, n1).final["status"] == "reached"


def test_a_driver_that_never_answers_is_a_fault(graph):
    s = graph[0]
    ns = f"/t{os.getpid()}_nodriver"
    kw = {"namespace": ns, "context": s.context}
    mp = s.add(MapPublisherNode(parameter_overrides=[Parameter("map_file", value=str(MAP))], **kw))
    ex = s.add(ExecutorNode(parameter_overrides=[Parameter("pose_topic", value=""), Parameter("start_timeout_s", value=0.3),
                                                 Parameter("risk", value=1.0)],   # the graph's footprints serve
                            libraries=graph[1].libraries, **kw))
    w = Watcher(s, ns)
    assert s.spin(lambda: ex.last_status.get("state") == "ready", 60), ex.last_status
    st = convert.PoseWithCovarianceStamped()
    st.header.frame_id = "map"
    st.pose.pose = convert.pose_msg(mp.map.scenario.start, "map", st.header.stamp).pose
    pub = w.node.create_publisher(convert.PoseWithCovarianceStamped, "initialpose", 10)
    pub.publish(st)
    s.spin(lambda: ex._initial is not None, 5)
    w.goal(mp.map.scenario.goal)
    res = _run(s, ex, 0, 20.0)
    assert res.final["status"] == "failed"
    assert "did not start cycle 0" in res.final["reason"]
    assert res.final["faults"] and res.final["fault_details"][0]["kind"] == "bus"
    assert [c["action"] for c in w.commands][-2:] == ["stop", "release"]


def test_an_odometry_pose_source_feeds_every_cycle(graph):
    """``pose_type: odometry`` on both ends (a localisation node's ``nav_msgs/Odometry``): each cycle's
    observation is the driver's pose after it, with the message's own covariance as its sigma."""
    s, ex0, _, _ = graph
    ns = f"/t{os.getpid()}_odom"
    kw = {"namespace": ns, "context": s.context}
    odom = [Parameter("pose_type", value="odometry")]
    s.add(MapPublisherNode(parameter_overrides=[Parameter("map_file", value=str(MAP))], **kw))
    sim = s.add(SimRobotNode(parameter_overrides=odom + [Parameter("world", value=str(MAP)), Parameter("time_scale", value=200.0),
                                                         Parameter("seed", value=4),
                                                         Parameter("tracker_sigma", value=[0.004, 0.004, 0.5])], **kw))
    ex = s.add(ExecutorNode(parameter_overrides=odom + TOL_PARAMS, libraries=ex0.libraries, **kw))
    w = Watcher(s, ns)
    published: list[tuple[float, float, float]] = []
    w.node.create_subscription(Odometry, "pose", lambda m: published.append(
        convert.pose_from_msg(m, convert.Frames(), 0.0).pose), 1000)
    assert s.spin(lambda: ex.last_status.get("state") == "ready", 60), ex.last_status
    assert s.spin(lambda: ex.pose.fresh() is not None, 5)
    goal = (5.0, 3.5, 0.0)
    w.goal(goal)
    res = _run(s, ex, 0)
    assert res.final["status"] == "reached", res.final["reason"]
    assert GoalRegion(goal, *TOL).contains(sim.true_pose), sim.true_pose
    cycles = [r for r in w.log if r["type"] == "cycle"]
    assert len(cycles) == res.final["cycles"] >= 3
    pub = np.array(published)
    for r in cycles:                                   # each observation is one of the Odometry poses, not dead reckoning
        z = r["observed_pose"]
        assert z is not None
        assert np.abs(pub - np.array(z)).max(axis=1).min() < 1e-9, r["cycle"]
    fix = ex.pose.fresh()
    assert fix is not None and fix.sigma == pytest.approx([0.004, 0.004, math.radians(0.5)], rel=1e-6)


PERIOD_S = 2.5   # the Dynamixel tests' gait period (s)


@pytest.mark.parametrize("cause", ["silent pose source", "overheating servo"])
def test_dynamixel_robot_stops_safely_within_a_cycle(tmp_path, cause):
    """``robot: dynamixel`` on the protocol 2.0 emulator (``arcnav robot emulate``, its own process): a pose
    topic that falls silent, or a servo that overheats mid-cycle, stops the cycle under way and every
    servo's torque is off, read back inside the emulator."""
    import subprocess
    import sys

    import yaml

    from arcnav.primitives.library import default_library_path, library_to_dict, load_library
    from arcnav.robot.servomap import load_servo_map

    d = library_to_dict(load_library(default_library_path()))
    d["gait"]["period_s"] = PERIOD_S                 # real-clock cycles, short enough for a test
    lib_file = tmp_path / "lib.json"
    lib_file.write_text(json.dumps(d))
    smap_doc = yaml.safe_load((REPO / "robots" / "robophysical.servos.yaml").read_text())
    smap_doc["control_rate_hz"] = 25.0
    smap_doc["fault_actions"]["tracking_error"] = "warn"   # this test is about other faults (an emulator lags under load)
    smap_file = tmp_path / "servos.yaml"
    smap_file.write_text(yaml.safe_dump(smap_doc))
    n_servos = len(load_servo_map(smap_file).ids)
    fault = ["--fault", f"12:overheat@{1.3 * PERIOD_S}"] if cause == "overheating servo" else []
    emu = subprocess.Popen([sys.executable, "-m", "arcnav.cli.main", "robot", "emulate", "--servo-map", str(smap_file),
                            "--speed-ticks-per-s", "100000", *fault], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                           text=True, cwd=REPO)
    s = RosSession(domain_id=DOMAIN)
    try:
        assert emu.stdout is not None
        port = emu.stdout.readline().strip()
        assert port.startswith("/dev/"), emu.stderr.read() if emu.stderr else ""
        ns = f"/t{os.getpid()}_dxl_{cause.split()[1]}"
        kw = {"namespace": ns, "context": s.context}
        mp = s.add(MapPublisherNode(parameter_overrides=[Parameter("map_file", value=str(MAP))], **kw))
        ex = s.add(ExecutorNode(parameter_overrides=[
            Parameter("robot", value="dynamixel"), Parameter("port", value=port),
            Parameter("servo_map", value=str(smap_file)), Parameter("library", value=str(lib_file)),
            Parameter("contact_source", value="none"), Parameter("pose_timeout_s", value=0.5)], **kw))
        poser = s.add(Node("mocap", **kw))
        pub = poser.create_publisher(PoseStamped, "pose", 10)
        start = mp.map.scenario.start
        on = {"publish": True}
        poser.create_timer(0.02, lambda: on["publish"] and pub.publish(
            convert.pose_msg(start, "map", poser.get_clock().now().to_msg())))
        w = Watcher(s, ns)
        assert s.spin(lambda: ex.last_status.get("state") == "ready", 60), ex.last_status
        assert s.spin(lambda: ex.pose.fresh() is not None, 5)
        w.goal(mp.map.scenario.goal)
        assert s.spin(lambda: any(r["type"] == "cycle" for r in w.log), 20), ex.last_status
        t_off = time.monotonic()
        if cause == "silent pose source":
            on["publish"] = False
        assert s.spin(lambda: bool(ex.results), 30.0), ex.last_status
        stopped_after = time.monotonic() - t_off
        s.spin(timeout_s=0.2)
        res = ex.results[-1]
    finally:
        s.close()
        emu.terminate()
        _, emu_err = emu.communicate(timeout=10)
    fin = res.final
    cycles = [r for r in w.log if r["type"] == "cycle"]
    if cause == "silent pose source":
        assert fin["status"] == "failed" and "pose source lost" in fin["reason"], fin["reason"]
        assert stopped_after < 0.6 * PERIOD_S, stopped_after   # the cycle under way was cut, well inside a period
        assert fin["cycles"] == len(cycles)                    # and never logged as run
    else:
        assert fin["status"] == "failed" and "hardware fault: servo 12" in fin["reason"], fin["reason"]
        assert not cycles[-1]["completed"] and cycles[-1]["fraction"] < 1.0   # the cycle stopped where it was
        assert any(f["servo_id"] == 12 and f["action"] == "stop" for f in fin["fault_details"])
        diag = [st for a in w.diag for st in a.status if st.name.endswith(": robot")]
        assert diag and diag[-1].level == b"\x02" and "servo 12" in diag[-1].message   # ERROR on /diagnostics
    assert fin["shutdown"]["may_be_powered"] == [] and fin["shutdown"]["torque_off_confirmed"] >= n_servos - 1
    assert "stopped; torque on: none" in emu_err           # read inside the emulator: torque off on every servo
