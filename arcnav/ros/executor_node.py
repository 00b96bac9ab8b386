"""``arcnav ros executor``: the closed loop of ``arcnav run``, fed from ROS topics (a node).

The loop is the CLI's (:func:`arcnav.execution.step.step`: Kalman estimate, antenna contacts,
replanning, one-variable A3 correction), run on a **worker thread** that owns the robot, so a
gait cycle that takes seconds never blocks the node's callbacks; the callbacks only hand
messages over (poses, contacts, driver reports, goals) and a watchdog timer checks the pose
source. Robots (``robot`` parameter):

* ``topic`` (default): the servo driver is another node (``arcnav ros sim`` is one): one gait
  command per cycle on ``gait_command`` (``std_msgs/String`` JSON), its start and completion
  read back from ``gait_status`` (:mod:`arcnav.ros.convert`, "Gait commands");
* ``dynamixel``: drives :class:`~arcnav.robot.hardware.DynamixelRobot` on ``port`` with
  ``servo_map`` itself, as ``arcnav run --robot dynamixel`` does (the pose topic is its pose
  source; a stop request reaches a running cycle at its next control tick).

Subscribes ``map`` (transient local), ``goal_pose`` (PoseStamped), ``initialpose``
(PoseWithCovarianceStamped: the start when no pose topic is configured or before it
publishes), the pose topic (``pose_topic``, ``pose_type``: PoseStamped, Odometry or
PoseWithCovarianceStamped, in the map or odom frame; best-effort QoS so both kinds of
publisher match) and the antenna topics (``antenna_topics``: ``geometry_msgs/WrenchStamped``,
one per antenna at ``antenna_angles_deg`` from the head, ``contact_source: wrench``; or the
servo map's antenna load with ``contact_source: servo`` on a Dynamixel robot).

Publishes ``~/estimate`` (``nav_msgs/Odometry`` in the map frame, child ``base_link``, with the
estimate's covariance; once at the start of a run and once per cycle), ``~/plan``
(``nav_msgs/Path``), ``~/plan_markers``, ``~/plan_json`` (the plan in force, on every replan),
``~/status`` (``std_msgs/String`` JSON: ``state`` ``waiting_for_map`` / ``preparing`` / ``ready`` /
``running`` / ``reached`` / ``failed`` / ``interrupted`` / ``error`` / ``bad_input``, with the
reason, cycle, faults), ``~/run_log`` (the ``arcnav.run`` lines: header, one per cycle, final;
``docs/run-format.md``; ``log_path`` also writes them to a file) and ``/diagnostics``
(``diagnostic_msgs/DiagnosticArray``: the executor, the pose source, the robot's faults).

A ``goal_pose`` during a run replans from the current estimate at the end of the cycle in
progress (whole cycles only). Safe stop, as the CLI does (docs/robot.md, "Faults and the safe stop"):
a fault the robot reports with ``stop``, a pose source silent for ``pose_timeout_s`` while a
run is active (``pose source lost``), a driver that does not answer, or SIGINT/SIGTERM end the
run: the robot is stopped and released (``Robot.stop()`` then ``Robot.close()``: torque off), the
final status says why, and the node waits for the next goal (after a signal: exits).

Before it spins the node checks every parameter (:func:`arcnav.ros.params.declare`), the library and
the planner (:func:`arcnav.ros.params.check_planning`) and, for a bus robot, that ``port`` exists and
``servo_map`` loads (:meth:`ExecutorNode._check_robot`): a problem is an :class:`InputError` from the
constructor naming the parameter. The same checks refuse a change at run time, with the reason.
"""
from __future__ import annotations

import json
import logging
import math
import os
import stat
import threading
import time
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped, WrenchStamped
from nav_msgs.msg import OccupancyGrid, Odometry
from nav_msgs.msg import Path as PathMsg
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from arcnav import se2
from arcnav.errors import InputError, NoSolutionError
from arcnav.execution.estimator import Estimate
from arcnav.execution.robot_interface import Robot
from arcnav.execution.runner import RunResult, run
from arcnav.execution.step import ExecEnv, ExecState, ExecutorOptions, ReplanReason
from arcnav.execution.step import start as exec_start
from arcnav.maps.validate import validate_pose, validate_scenario
from arcnav.planning.plan import Plan, plan_to_dict
from arcnav.planning.problem import Query
from arcnav.planning.service import Planner
from arcnav.robot.registry import robot_specs
from arcnav.ros import convert
from arcnav.ros.params import (
    FRAME_PARAMS,
    PLANNER_PARAMS,
    Param,
    check_planning,
    declare,
    frames_of,
    goal_tolerance,
    knob_params,
    options_of,
    planner_options,
    read,
    validator,
)
from arcnav.ros.planner_node import MAP_QOS, MapGoalHandover, pose_message_type
from arcnav.ros.planning import Libraries
from arcnav.ros.robots import (
    AbortableClock,
    AbortFlag,
    ContactMonitor,
    PoseMonitor,
    RobotPoseSource,
    TopicRobot,
    WrenchContacts,
)
from arcnav.ros.session import node_log
from arcnav.textio import LineLog, OutputError, atomic_output

__all__ = ["ExecutorNode", "EXECUTOR_PARAMS"]

log = logging.getLogger(__name__)

#: How often the pose source's watchdog runs (s).
WATCHDOG_PERIOD_S = 0.05

#: The pose and antenna subscriptions: best effort (so reliable and best-effort publishers both match), as
#: ``qos_profile_sensor_data``, but a deeper queue, so a burst while the process is busy is not dropped.
SENSOR_QOS = QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT, history=HistoryPolicy.KEEP_LAST, depth=100,
                        durability=DurabilityPolicy.VOLATILE)

#: The executor's own robot: gait commands to a driver node on topics (the others are the registry's bus robots)
TOPIC_ROBOT = "topic"
#: The registry's robots the node drives on a servo bus itself (arcnav.robot.registry: not simulated)
_BUS_ROBOTS = tuple(s.name for s in robot_specs() if not s.simulated)

EXECUTOR_PARAMS: tuple[Param, ...] = (
    Param("robot", TOPIC_ROBOT, f"{TOPIC_ROBOT}: gait commands to a driver node; "
          + "; ".join(f"{s.name}: {s.summary} on 'port'" for s in robot_specs() if not s.simulated) + ".",
          choices=(TOPIC_ROBOT, *_BUS_ROBOTS)),
    Param("port", "", "dynamixel: serial port of the servo bus (U2D2, or an emulator's pty)."),
    Param("servo_map", "", "dynamixel: the servo map file (robots/robophysical.servos.yaml)."),
    Param("contact_source", "wrench", "wrench: the antenna topics; servo: the servo map's antenna load (dynamixel); "
                                      "none.", choices=("wrench", "servo", "none"), static=True),
    Param("map_topic", "map", "OccupancyGrid topic (transient local).", topic=True, static=True),
    Param("goal_topic", "goal_pose", "Goal topic (PoseStamped); a new goal during a run replans.", topic=True,
          static=True),
    Param("initialpose_topic", "initialpose", "Start pose when there is no pose topic (PoseWithCovarianceStamped).",
          topic=True, static=True),
    Param("pose_topic", "pose", "The pose source (motion capture, localisation); empty: dead reckoning only.",
          topic=True, optional=True, static=True),
    Param("pose_type", "pose", "Message type of pose_topic.", choices=convert.POSE_TYPES, static=True),
    Param("pose_timeout_s", 1.0, "A pose source silent this long during a run is lost: the robot stops safely (s).",
          lo=0.05, hi=600.0, static=True),
    Param("pose_wait_s", 0.5, "After a cycle, wait this long for a pose stamped after its end (s); else dead reckoning.",
          lo=0.0, hi=60.0),
    Param("pose_sigma", [0.01, 0.01, 1.0], "Standard deviation of a pose without covariance [x_m, y_m, theta_deg].",
          size=3, lo=0.0, lo_open=True),
    Param("antenna_topics", ["antenna/left", "antenna/right"], "WrenchStamped topic of each antenna (contact_source wrench).",
          topic=True, static=True),
    Param("antenna_angles_deg", [30.0, -30.0], "Angle of each antenna to the body axis, from the head (deg, CCW positive).",
          lo=-180.0, hi=180.0, static=True),
    Param("antenna_length_m", 0.3, "Length of the antennae (m).", lo=0.01, hi=10.0),
    Param("contact_force_n", 0.2, "An antenna force from which a wrench sample is a contact (N).", lo=1e-6),
    Param("gait_command_topic", "gait_command", "robot topic: where the gait commands go (std_msgs/String JSON).",
          topic=True, static=True),
    Param("gait_status_topic", "gait_status", "robot topic: the driver's start/completion reports.", topic=True,
          static=True),
    Param("start_timeout_s", 2.0, "robot topic: a driver that does not start a cycle this fast is a fault (s).",
          lo=0.01, hi=600.0),
    Param("cycle_timeout_s", 0.0, "robot topic: a cycle not done after this long is a fault (s; 0: 2 gait periods + 2 s).",
          lo=0.0),
    Param("sync_timeout_s", 10.0, "robot topic: a pose or antenna message the driver's report names (pose_stamp, "
                                  "wrench_stamps) that has not arrived after this long is a fault (s).", lo=0.01, hi=600.0),
    *knob_params(ExecutorOptions),   # correction, replan_xy_m, replan_deg, max_replans, contact_radius_m, ...
    Param("log_path", "", "Also write each run's arcnav.run log (JSON lines) to this file (each run replaces it); empty: none."),
    Param("rrd_path", "", "Write a Rerun recording of each run here when it ends; empty: none."),
)


_PLANNER_NAMES = frozenset(p.name for p in PLANNER_PARAMS)
#: What :meth:`ExecutorNode._check_robot` reads (a change of another parameter does not look at the port again).
_ROBOT_NAMES = frozenset({"library", "robot", "port", "servo_map", "contact_source", "pose_sigma", "antenna_topics",
                          "antenna_angles_deg", "log_path", "rrd_path"})


def _deg3(v: Any) -> tuple[float, float, float]:
    a = [float(x) for x in v]
    if len(a) != 3 or not all(math.isfinite(x) and x > 0 for x in a):
        raise InputError("parameter pose_sigma", f"must be three positive numbers [x_m, y_m, theta_deg], got {a}")
    return (a[0], a[1], math.radians(a[2]))


class _LogSink:
    """The run loop's log for the node: each line published on the log topic, and written to ``log_path``
    when there is one (a file that breaks is reported and left; the run and the topic go on)."""

    broken = None

    def __init__(self, node: Any, fh: LineLog | None) -> None:
        self.node, self.fh = node, fh

    def write_line(self, line: str) -> None:
        self.node.pub_log.publish(String(data=line))
        if self.fh is not None and self.fh.broken is None:
            try:
                self.fh.write_line(line)
            except OutputError as exc:
                self.node.get_logger().error(exc.one_line())


class ExecutorNode(MapGoalHandover, Node):
    """The executor node (module doc). ``shutdown(reason)`` stops a run safely and ends the worker."""

    def __init__(self, node_name: str = "arcnav_executor", libraries: Libraries | None = None, **kwargs: Any) -> None:
        """``libraries``: libraries and their footprints, to share with other nodes of the process (the demo)."""
        super().__init__(node_name, **kwargs)
        tables = (PLANNER_PARAMS, FRAME_PARAMS, EXECUTOR_PARAMS)
        # every parameter, the library, the planner, the port and the servo map are checked before anything is
        # made: one InputError naming the parameter (the CLI: one line, exit 2)
        values = {k: x for t in tables for k, x in declare(self, t).items()}
        self.libraries = libraries if libraries is not None else Libraries()
        self._check_values(values)
        self.add_on_set_parameters_callback(validator(self, tables, check=self._check_values))
        self.add_post_set_parameters_callback(self._on_params_set)
        v = read(self, EXECUTOR_PARAMS)
        self.frames = frames_of(read(self, FRAME_PARAMS))
        self._grid_notes = convert.GridNotes()
        self._cond = threading.Condition()
        self._stop = False
        self._map_msg: OccupancyGrid | None = None
        self._map_seq = 0
        self._env: tuple[int, ExecEnv] | None = None
        self._goal: tuple[int, Any] | None = None
        self._goal_seq = 0
        self._initial: convert.PoseFix | None = None
        self._running = False
        self.abort = AbortFlag()
        self.last_status: dict[str, Any] = {}
        self.results: list[RunResult] = []
        self.estimates_published = 0
        self.map_topic = self.resolve_topic_name(v["map_topic"])
        # topics
        self.pub_est = self.create_publisher(Odometry, "~/estimate", 10)
        self.pub_plan = self.create_publisher(PathMsg, "~/plan", 1)
        self.pub_markers = self.create_publisher(MarkerArray, "~/plan_markers", 1)
        self.pub_json = self.create_publisher(String, "~/plan_json", 1)
        self.pub_status = self.create_publisher(String, "~/status", 10)
        self.pub_log = self.create_publisher(String, "~/run_log", 50)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_subscription(OccupancyGrid, v["map_topic"], self._on_map, MAP_QOS)
        self.create_subscription(PoseStamped, v["goal_topic"], self._on_goal, 10)
        self.create_subscription(PoseWithCovarianceStamped, v["initialpose_topic"], self._on_initial, 10)
        self.pose: PoseMonitor | None = None
        if v["pose_topic"]:
            self.pose = PoseMonitor(self.resolve_topic_name(v["pose_topic"]), v["pose_timeout_s"])
            self.create_subscription(pose_message_type(v["pose_type"]), v["pose_topic"], self._on_pose,
                                     SENSOR_QOS)
        self.contacts: ContactMonitor | None = None
        if v["contact_source"] == "wrench":
            self._antenna_topics = [str(t) for t in v["antenna_topics"]]
            self._antenna_angles = [math.radians(float(a)) for a in v["antenna_angles_deg"]]
            for i, topic in enumerate(self._antenna_topics):
                self.create_subscription(WrenchStamped, topic, lambda m, i=i: self._on_wrench(i, m), SENSOR_QOS)
        self.pub_cmd = self.create_publisher(String, v["gait_command_topic"], 10)
        self._topic_robot: TopicRobot | None = None
        self.create_subscription(String, v["gait_status_topic"], self._on_report, 10)
        self._wd_last_s = time.monotonic()
        self._wd_fix_s: float | None = None
        self._wd_stalled_s = 0.0
        self.create_timer(WATCHDOG_PERIOD_S, self._watchdog)
        self._status("waiting_for_map", f"waiting for an OccupancyGrid on {self.map_topic}")
        self._worker = threading.Thread(target=self._work, name="arcnav-executor", daemon=True)
        self._worker.start()

    def _check_values(self, v: Mapping[str, Any], changed: set[str] | None = None) -> None:
        """What the node needs of its parameters (``v``: every table's values), at start-up and before a change
        of ``changed`` is accepted (None: all): the planner's (:func:`check_planning`: the library loads, the
        planner exists) and :meth:`_check_robot`'s. Raises :class:`InputError` naming the parameter."""
        frames_of(v)
        if changed is None or changed & _PLANNER_NAMES:
            check_planning(v, self.libraries.library)
        if changed is None or changed & _ROBOT_NAMES:
            self._check_robot(v, self.libraries.library(str(v["library"]))[0])

    @staticmethod
    def _check_robot(v: Mapping[str, Any], lib: Any) -> None:
        """The robot's parameters: a bus robot's serial port exists and its servo map loads and fits the library's
        robot; the contact source suits the robot; one angle per antenna topic; the output files can be written."""
        if v["robot"] != TOPIC_ROBOT and not (v["port"] and v["servo_map"]):
            raise InputError("parameter robot", f"{v['robot']} needs the 'port' and 'servo_map' parameters")
        if v["contact_source"] == "servo" and v["robot"] == TOPIC_ROBOT:
            raise InputError("parameter contact_source", f"servo (the servo map's antenna) needs robot {' or '.join(_BUS_ROBOTS)}")
        _deg3(v["pose_sigma"])
        if v["contact_source"] == "wrench" and len(v["antenna_topics"]) != len(v["antenna_angles_deg"]):
            raise InputError("parameter antenna_angles_deg", f"needs one angle per antenna topic "
                             f"({len(v['antenna_topics'])} topics, {len(v['antenna_angles_deg'])} angles)")
        if v["robot"] != TOPIC_ROBOT:
            port = str(v["port"])
            if not os.path.exists(port):
                raise InputError("parameter port", f"{port}: no such serial device (is the adapter plugged in?)")
            if os.name == "posix" and not stat.S_ISCHR(os.stat(port).st_mode):
                raise InputError("parameter port", f"{port}: is not a serial device (not a character device)")
            from arcnav.robot.servomap import load_servo_map  # noqa: PLC0415

            try:
                load_servo_map(str(v["servo_map"])).check_robot(int(lib.robot["n_segments"]))
            except InputError as exc:
                raise InputError("parameter servo_map", exc.one_line()) from None
        for name in ("log_path", "rrd_path"):
            out = str(v[name])
            if out and (os.path.isdir(out) or not os.path.isdir(os.path.dirname(os.path.abspath(out)))):
                why = "is a directory" if os.path.isdir(out) else "its directory does not exist"
                raise InputError(f"parameter {name}", f"{out}: {why}")

    # -- callbacks: hand over, never block ---------------------------------------------------------
    def _on_initial(self, msg: PoseWithCovarianceStamped) -> None:
        try:
            self._initial = convert.pose_from_msg(msg, self.frames, time.monotonic(), "initialpose")
        except InputError as exc:
            self._status("bad_input", f"initial pose ignored: {exc.one_line()}")

    def _on_pose(self, msg: Any) -> None:
        assert self.pose is not None
        try:
            self.pose.add(convert.pose_from_msg(msg, self.frames, time.monotonic(), self.pose.topic))
        except InputError as exc:
            if self.pose.rejected % 100 == 0:
                self.get_logger().warning(f"pose ignored: {exc.one_line()}")
            self.pose.reject(exc.one_line())

    def _on_wrench(self, i: int, msg: WrenchStamped) -> None:
        if self.contacts is not None:
            spec = self.contacts.specs[i]
            force, point = convert.contact_from_wrench(msg, spec)
            self.contacts.add(i, convert.stamp_s(msg.header.stamp), force, point)

    def _on_report(self, msg: String) -> None:
        try:
            rep = convert.parse_driver_report(msg.data)
        except InputError as exc:
            self.get_logger().warning(exc.one_line())
            return
        robot = self._topic_robot
        if robot is not None:
            robot.on_report(rep)

    def _watchdog(self) -> None:
        """A run whose pose source went silent is stopped (the worker sees the abort flag at once).

        Time this node's own callbacks could not run (a stalled process: the watchdog's timer came
        late) does not count as the source's silence: the fixes that arrived meanwhile are still
        queued behind this timer. Stalls count from the newest fix on; a source silent through
        ``pose_timeout_s`` of the node's running time is lost.
        """
        now = time.monotonic()
        gap, self._wd_last_s = now - self._wd_last_s, now
        if self.pose is None:
            return
        newest = self.pose.latest()
        if newest is None or newest.received_s != self._wd_fix_s:
            self._wd_fix_s = None if newest is None else newest.received_s
            self._wd_stalled_s = 0.0
        self._wd_stalled_s += max(0.0, gap - 2.0 * WATCHDOG_PERIOD_S)
        if not self._running or self.abort.is_set:
            return
        age = self.pose.age_s(now) - self._wd_stalled_s
        if age > self.pose.timeout_s:
            age = self.pose.age_s(now)
            what = "no pose yet" if math.isinf(age) else f"no pose for {age:.2f} s"
            self.abort.set(f"pose source lost: {what} on {self.pose.topic} (pose_timeout_s {self.pose.timeout_s:g})")

    def now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    # -- the worker --------------------------------------------------------------------------------
    def _work(self) -> None:
        done_map = 0
        while True:
            with self._cond:
                while not self._stop and self._map_seq == done_map and self._goal is None:
                    self._cond.wait(0.5)
                if self._stop:
                    return
                new_map = self._map_msg if self._map_seq != done_map else None
                seq = self._map_seq
                goal = self._goal if new_map is None else None
                if goal is not None:
                    self._goal = None
            try:
                if new_map is not None:
                    done_map = seq
                    self._prepare(new_map, seq)
                elif goal is not None:
                    self._run_goal(*goal)
            except Exception as exc:  # noqa: BLE001  (the node says what went wrong and waits for the next goal)
                log.exception("executor worker")
                self._status("error", f"{type(exc).__name__}: {exc}")

    def _prepare(self, msg: OccupancyGrid, seq: int) -> None:
        values = read(self, PLANNER_PARAMS)
        self._status("preparing", f"preparing map {seq} ({msg.info.width} x {msg.info.height} cells)")
        t0 = time.perf_counter()
        try:
            m = convert.map_from_grid(msg, self.map_topic, bool(values["unknown_is_free"]), int(values["occupied_threshold"]))
            note = self._grid_notes.note(m)
            if note:
                node_log(self, "warning", note)
            if values["resolution_m"] > 0:
                m = convert.resample_map(m, float(values["resolution_m"]))
            lib, lib_name = self.libraries.library(str(values["library"]))
            opts = planner_options(values)
            # the executor's own service (a context per working map, the contact discs' maps not cached on
            # disk), with the library's footprints shared by every map and by the other nodes of the process
            service = Planner(lib, opts, lib_name, max_contexts=4, cache_map_fields=False,
                              footprint_cache=self.libraries.footprints(lib_name))
            env = ExecEnv(m, lib, opts, str(values["planner"]), map_name=self.map_topic, library_name=lib_name,
                          planner_service=service)
            with self.libraries.building(lib_name):
                env.context(())
        except InputError as exc:
            self._status("bad_input", f"map {seq} not prepared: {exc.one_line()}")
            return
        self._env = (seq, env)
        v = read(self, EXECUTOR_PARAMS)
        if v["contact_source"] == "wrench":   # the antennae start at the head of this library's robot
            head = 0.5 * env.library.body_length_m
            specs = [convert.AntennaSpec(t, (head, 0.0), a, float(v["antenna_length_m"]))
                     for t, a in zip(self._antenna_topics, self._antenna_angles, strict=True)]
            self.contacts = ContactMonitor(specs, float(v["contact_force_n"]))
        self._status("ready", f"map {seq} prepared in {time.perf_counter() - t0:.2f} s")

    def _exec_options(self, v: Mapping[str, Any]) -> ExecutorOptions:
        sig = _deg3(v["pose_sigma"])
        opts: ExecutorOptions = options_of(ExecutorOptions, v, base=ExecutorOptions(tracker_sigma=sig, initial_sigma=sig))
        return opts

    def _start_pose(self, sigma: tuple[float, float, float]) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """Where the run starts: a fresh pose from the pose topic, else initialpose, else the last estimate."""
        if self.pose is not None:
            fix = self.pose.fresh()
            if fix is None:
                raise InputError(self.pose.topic, f"no pose within {self.pose.timeout_s:g} s: the pose source must "
                                 f"publish before a run starts")
            return fix.pose, fix.sigma or sigma
        if self._initial is not None:
            return self._initial.pose, self._initial.sigma or sigma
        if self.results:
            est = self.results[-1].state.estimate
            return tuple(float(x) for x in est.pose), tuple(float(x) for x in est.sigma)  # type: ignore[return-value]
        raise InputError("initialpose", "no start pose: publish initialpose (RViz 2D Pose Estimate) or set pose_topic")

    def _open_robot(self, v: Mapping[str, Any], lib: Any, start: tuple[float, float, float]) -> Robot:
        if v["robot"] == TOPIC_ROBOT:
            robot = TopicRobot(lib, lambda text: self.pub_cmd.publish(String(data=text)), self.now_s, self.abort, self.pose,
                               self.contacts, start, start_timeout_s=float(v["start_timeout_s"]),
                               cycle_timeout_s=float(v["cycle_timeout_s"]) or None, pose_wait_s=float(v["pose_wait_s"]),
                               sync_timeout_s=float(v["sync_timeout_s"]), command_topic=self.pub_cmd.topic_name, run_id=len(self.results))
            self._topic_robot = robot
            return robot
        from arcnav.robot.registry import RobotOptions, robot_spec  # noqa: PLC0415

        # a robot of the registry (arcnav.robot.registry) on its own bus, with the node's stop request in its clock
        dxl = robot_spec(str(v["robot"]), "parameter robot").open(
            lib, None, start, RobotOptions(tracker=False, port=str(v["port"]), servo_map=str(v["servo_map"]),
                                           clock=AbortableClock(self.abort),
                                           contact_source="antenna" if v["contact_source"] == "servo" else None))
        if self.pose is not None:   # the pose topic is its pose source (what open() makes of "udp:PORT")
            dxl.pose_source = RobotPoseSource(self.pose, _deg3(v["pose_sigma"]))
        bot: Robot = dxl
        if self.contacts is not None:
            bot = WrenchContacts(bot, self.contacts, self.pose, lib, self.now_s, start)
        return bot

    def _run_goal(self, goal_seq: int, msg: PoseStamped) -> None:
        if self._env is None:
            self._status("bad_input", f"goal {goal_seq} ignored: no map yet on {self.map_topic}")
            return
        _, env = self._env
        v = read(self, EXECUTOR_PARAMS)
        pv = read(self, PLANNER_PARAMS)
        self.frames = frames_of(read(self, FRAME_PARAMS))
        try:
            opts = self._exec_options(v)
            gfix = convert.pose_from_msg(msg, self.frames, time.monotonic(), "goal")
            start, sigma = self._start_pose(opts.initial_sigma)
            tol = goal_tolerance(pv)
            validate_scenario(env.map, start, gfix.pose, source=self.map_topic)
        except InputError as exc:
            self._status("bad_input", f"goal {goal_seq}: {exc.one_line()}")
            return
        query = Query(start, gfix.pose, tol[0], min(tol[1], math.pi))
        self._status("planning", f"goal {goal_seq}: planning from ({start[0]:.2f}, {start[1]:.2f})", goal_seq=goal_seq)
        try:
            plan = env.plan(env.context(()), query, map_name=self.map_topic)
        except InputError as exc:
            self._status("bad_input", f"goal {goal_seq}: {exc.one_line()}", goal_seq=goal_seq)
            return
        except NoSolutionError as exc:
            self._status("failed", f"goal {goal_seq}: no plan: {exc.reason}", goal_seq=goal_seq)
            return
        self._run(env, plan, opts, v, Estimate.at(start, sigma), goal_seq)

    def _take_goal(self) -> tuple[int, Any] | None:
        with self._cond:
            g, self._goal = self._goal, None
            return g

    def _retarget(self, state: ExecState, env: ExecEnv, goal_seq: int, msg: PoseStamped) -> ExecState:
        """A new goal during a run: the next step replans to it from the estimate (reason ``new goal``)."""
        try:
            g = convert.pose_from_msg(msg, self.frames, time.monotonic(), "goal").pose
            validate_pose(env.map, g, "goal", source=self.map_topic)
        except InputError as exc:
            self._status("bad_input", f"goal {goal_seq} ignored, the run goes on: {exc.one_line()}", goal_seq=goal_seq)
            return state
        tol = goal_tolerance(read(self, PLANNER_PARAMS))
        q = Query(tuple(float(x) for x in state.estimate.pose), g, tol[0], min(tol[1], math.pi))  # type: ignore[arg-type]
        self._status("running", f"goal {goal_seq}: new goal, replanning", goal_seq=goal_seq)
        return replace(state, query=q, pending_replan=ReplanReason.NEW_GOAL, counters=dict(state.counters, goal_replans=0))

    def _run(self, env: ExecEnv, plan: Plan, opts: ExecutorOptions, v: Mapping[str, Any], est0: Estimate,
             goal_seq: int) -> None:
        """One run to its end (module doc); the robot is stopped and released whatever happens."""
        self.abort.clear()
        with self._cond:
            if self._stop:
                self.abort.set("node shutdown", "interrupted")
        header_extra = {"robot": f"ros:{v['robot']}", "world": None, "sim": None, "goal_seq": goal_seq}
        state = exec_start(plan, opts, est0)
        log_fh = None
        if v["log_path"]:
            try:
                log_fh = LineLog.open(str(v["log_path"]), f"log_path {v['log_path']}")
            except (InputError, OutputError) as exc:
                self._status("bad_input", f"goal {goal_seq}: {exc.one_line()}")
                return
        records: list[Mapping[str, Any]] = []
        seen: dict[str, Any] = {"plans": 0, "estimate": state.estimate}

        def open_robot() -> Robot:
            bot = self._open_robot(v, env.library, tuple(float(x) for x in est0.pose))  # type: ignore[arg-type]
            self._publish_plan(env, plan)
            self._publish_estimate(state.estimate, None)
            self._status("running", f"goal {goal_seq}: running {plan.cycles} cycles", goal_seq=goal_seq, cycle=0)
            seen["plans"] = 1
            return bot

        def on_observation(st: ExecState, obs: Any) -> ExecState:
            newer = self._take_goal()
            if newer is not None and st.status == "running":
                st = self._retarget(st, env, *newer)
            return st

        def on_cycle(rec: Mapping[str, Any], st: ExecState) -> None:
            records.append(rec)
            self._publish_estimate(st.estimate, seen["estimate"], float(rec["fraction"]))
            seen["estimate"] = st.estimate
            if len(st.plans) != seen["plans"]:
                seen["plans"] = len(st.plans)
                self._publish_plan(env, st.plan)
            self._status("running", f"cycle {rec['cycle']}: estimate ({rec['estimate'][0]:.2f}, "
                                    f"{rec['estimate'][1]:.2f})" + (f", replanned ({rec['replan_reason']})"
                                                                    if rec["replanned"] else ""),
                         goal_seq=goal_seq, cycle=rec["cycle"], faults=rec.get("faults", []))

        self._running = True
        result: RunResult | None = None
        try:
            # the one run loop (arcnav.execution.runner.run), with the node's hooks: the stop request is
            # checked before every cycle, a new goal taken after each observation, topics published per cycle
            result = run(None, state, env, opts, on_cycle=on_cycle, log_file=_LogSink(self, log_fh),
                         header_extra=header_extra, check_signals=self.abort.raise_if_set, open_robot=open_robot,
                         on_observation=on_observation)
        except Exception as exc:  # noqa: BLE001  (the loop wrote its final line; the node stays up)
            log.exception("run")
            final = getattr(exc, "run_final", None) or {"status": "error", "reason": f"{type(exc).__name__}: {exc}",
                                                          "cycles": len(records), "replans": 0}
            result = RunResult(state=state, records=tuple(records), final=final)
        finally:
            self._running = False
            self._topic_robot = None
            if log_fh is not None:
                log_fh.close()
        self.results.append(result)
        final = result.final
        status = str(final["status"])
        reason = str(final["reason"])
        fin_err = final.get("final_error") or {}
        self._status(status, f"goal {goal_seq}: {status}: {reason}", goal_seq=goal_seq, cycles=int(final.get("cycles", 0)),
                     replans=int(final.get("replans", 0)), final_error_m=fin_err.get("xy_m"),
                     faults=final.get("faults", []))
        if v["rrd_path"]:
            self.write_recording(str(v["rrd_path"]), result)

    def write_recording(self, path: str, result: RunResult | None = None, true_map: Any = None) -> None:
        """A Rerun recording (``arcnav run --rrd``'s) of ``result`` (default the last run)."""
        from arcnav.viz.run_rerun import log_run_recording  # noqa: PLC0415

        res = result or (self.results[-1] if self.results else None)
        if res is None or self._env is None:
            return
        env = self._env[1]
        try:
            with atomic_output(Path(path), f"rrd_path {path}") as tmp:
                log_run_recording(tmp, env.map, env.library, res, true_map=true_map,
                                  contact_radius_m=float(self.get_parameter("contact_radius_m").value))
        except (InputError, OutputError) as exc:
            self.get_logger().error(exc.one_line())

    # -- publishing ----------------------------------------------------------------------------------
    def _publish_estimate(self, est: Estimate, prev: Estimate | None, fraction: float = 1.0) -> None:
        twist = None
        if prev is not None:
            period = float(self._env[1].library.period_s) if self._env else 1.0
            rel = se2.relative(np.asarray(prev.pose), np.asarray(est.pose))
            twist = tuple(float(x) / max(period * max(fraction, 1e-3), 1e-9) for x in rel)
        stamp = self.get_clock().now().to_msg()
        self.pub_est.publish(convert.odometry_msg(est.pose, est.cov, self.frames, stamp, twist))
        self.estimates_published += 1

    def _publish_plan(self, env: ExecEnv, plan: Plan) -> None:
        stamp = self.get_clock().now().to_msg()
        doc = plan_to_dict(plan)
        self.pub_plan.publish(convert.path_msg(plan.path, self.frames.map, stamp))
        self.pub_markers.publish(convert.plan_markers(doc, env.library, self.frames.map, stamp,
                                                      ns="arcnav_executor_plan"))
        self.pub_json.publish(String(data=json.dumps(doc)))

    def _status(self, state: str, message: str, **extra: Any) -> None:
        d: dict[str, Any] = {"node": self.get_fully_qualified_name(), "state": state, "message": " ".join(message.split()),
                             **extra}
        if self.pose is not None:
            age = self.pose.age_s()
            d["pose_age_s"] = None if math.isinf(age) else round(age, 3)
        self.last_status = d
        if state != "running" or "replanned" in message:
            node_log(self, "error" if state in ("failed", "error", "bad_input", "interrupted") else "info", d["message"])
        self.pub_status.publish(String(data=json.dumps(d)))
        level = DiagnosticStatus.OK[0]
        if state in ("failed", "error", "bad_input", "interrupted"):
            level = DiagnosticStatus.ERROR[0]
        elif state == "waiting_for_map":
            level = DiagnosticStatus.WARN[0]
        name = self.get_fully_qualified_name()
        st = [convert.diagnostic_status(f"{name}: executor", level, d["message"],
                                        values={k: d[k] for k in ("state", "cycle", "goal_seq") if k in d})]
        if self.pose is not None:
            age = self.pose.age_s()
            ok = age <= self.pose.timeout_s
            st.append(convert.diagnostic_status(
                f"{name}: pose source", DiagnosticStatus.OK[0] if ok else DiagnosticStatus.WARN[0],
                f"{self.pose.topic}: " + ("fresh" if ok else ("no pose yet" if math.isinf(age) else f"silent for {age:.1f} s")),
                values={"rejected": self.pose.rejected, "last_error": self.pose.last_error}))
        if d.get("faults"):
            st.append(convert.diagnostic_status(f"{name}: robot", DiagnosticStatus.ERROR[0] if state != "running"
                                                else DiagnosticStatus.WARN[0], "; ".join(d["faults"])[:500],
                                                values={"faults": d["faults"]}))
        arr = DiagnosticArray(status=st)
        arr.header.stamp = self.get_clock().now().to_msg()
        self.pub_diag.publish(arr)

    # -- shutdown ------------------------------------------------------------------------------------
    def request_stop(self, reason: str, status: str = "interrupted") -> None:
        """Stop a run at once (at the robot's next wait or control tick) and end the worker."""
        self.abort.set(reason, status)
        with self._cond:
            self._stop = True
            self._cond.notify_all()

    def shutdown(self, reason: str = "node shutdown", timeout_s: float = 30.0) -> None:
        self.request_stop(reason)
        if self._worker.is_alive() and threading.current_thread() is not self._worker:
            self._worker.join(timeout=timeout_s)
