"""``arcnav ros sim``: the simulated robot as a driver node, for trying the graph without a robot.

It plays the part of a real robot's driver and sensors on topics:

* subscribes ``gait_command`` (``std_msgs/String`` JSON, :mod:`arcnav.ros.convert`): each ``run``
  command runs one gait cycle on the robot model, ``stop`` cuts the cycle in progress short
  where the robot is, ``release`` stops and "turns torque off" (a later ``run`` re-engages);
* publishes ``gait_status`` (``started``, then ``done`` with ``completed``, ``fraction``,
  ``t_start``, ``t_end``, faults), the **pose** (``pose_topic``: PoseStamped, or Odometry with
  ``pose_type: odometry``) at ``pose_rate_hz`` with the tracker's noise, as a motion-capture
  system would, and one ``geometry_msgs/WrenchStamped`` per antenna per pose tick during a
  cycle (zero, or the contact force at the moment the antenna stopped the cycle; the torque
  places the contact along the antenna).

Robot models (``model``): ``kinematic`` (:class:`~arcnav.robot.simulated.SimulatedRobot`: the
library's motion with noise, ``turn_scale`` and ``drift_m`` model error, antennae checked
against the true ``world``) or ``mujoco`` (the physics plant, :func:`arcnav.sim.open_mujoco_robot`,
when MuJoCo is installed). A cycle is played out in ``period_s / time_scale`` wall seconds
(``time_scale`` 1: real time; the demo and the tests run faster): the pose moves along the
cycle's true track. ``publish_pose: false`` (settable at run time) silences the pose topic,
which is how the tests make a pose source fail.

A seeded run does the same whatever the machine's load: the tracker's error is drawn once per
cycle from the seed; each cycle's antenna samples begin with one below the threshold stamped
at its start (so a contact in this cycle is a rising edge whether or not a pose tick fell
between it and the last one) and end with the contact's, stamped at its end, with the end's
pose; and the ``done`` report names those stamps (``pose_stamp``, ``wrench_stamps``), so the
executor waits for exactly these messages, however late they arrive, instead of a wall-clock
window (:mod:`arcnav.ros.convert`, "Gait commands").
"""
from __future__ import annotations

import logging
import math
import queue
import threading
import time
from dataclasses import replace
from typing import Any

import numpy as np
from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from std_msgs.msg import String

from arcnav import se2
from arcnav.errors import InputError
from arcnav.execution.robot_interface import Contact, CycleCommand, Observation
from arcnav.maps.model import Map
from arcnav.ros import convert
from arcnav.ros.params import Param, declare, validator
from arcnav.ros.planning import load_library_param

__all__ = ["SimRobotNode", "SIM_PARAMS"]

log = logging.getLogger(__name__)

#: The ``model`` parameter's values -> the robot registry's simulated robots (arcnav.robot.registry)
_SIM_MODELS = {"kinematic": "sim", "mujoco": "mujoco"}

SIM_PARAMS: tuple[Param, ...] = (
    Param("world", "", "The true world (any map file arcnav reads); it may hold obstacles the planning map lacks."),
    Param("resolution_m", 0.0, "Metres per cell for a Moving AI world; 0: the file's.", lo=0.0),
    Param("library", "", "Primitive library of the robot model; empty: the shipped default."),
    Param("start", [math.nan, math.nan, math.nan], "Start pose [x_m, y_m, theta_deg]; NaN: the world's scenario start.",
          size=3, nan_ok=True),
    Param("model", "kinematic", "kinematic (library motion, noise, model error) or mujoco (the physics plant).",
          choices=tuple(_SIM_MODELS)),
    Param("seed", 0, "Seed of the noise.", lo=0),
    Param("noise", 1.0, "Per-cycle noise: K x the library's sigma (kinematic).", lo=0.0),
    Param("turn_scale", 1.0, "The robot turns F x what the library says (kinematic).", lo=1e-3),
    Param("drift_m", 0.0, "Lateral drift per cycle (m, kinematic)."),
    Param("time_scale", 1.0, "Wall-clock speed-up of a gait cycle (1: real time).", lo=1e-3, hi=1e6),
    Param("pose_rate_hz", 30.0, "Rate of the pose topic (Hz).", lo=0.1, hi=1000.0),
    Param("pose_topic", "pose", "Where the tracked pose is published.", topic=True),
    Param("pose_type", "pose", "pose (PoseStamped) or odometry (nav_msgs/Odometry).", choices=("pose", "odometry")),
    Param("tracker_sigma", [0.01, 0.01, 1.0], "Tracker noise [x_m, y_m, theta_deg] (also the published covariance).",
          size=3, lo=0.0),
    Param("publish_pose", True, "Publish the pose (false: the pose source falls silent)."),
    Param("antenna_topics", ["antenna/left", "antenna/right"], "WrenchStamped topic of each antenna.", topic=True),
    Param("antenna_angles_deg", [30.0, -30.0], "Angle of each antenna to the body axis (deg, CCW positive).",
          lo=-180.0, hi=180.0),
    Param("antenna_length_m", 0.3, "Length of the antennae (m).", lo=0.01, hi=10.0),
    Param("gait_command_topic", "gait_command", "Gait commands in.", topic=True),
    Param("gait_status_topic", "gait_status", "Driver reports out.", topic=True),
    Param("map_frame", "map", "Frame of the published pose.", required=True),
    Param("base_frame", "base_link", "child_frame_id of a published Odometry.", required=True),
)
#: The parameters read while the node runs; the others are read once at start-up (a change at run time is refused).
_SIM_LIVE = frozenset({"publish_pose", "map_frame", "base_frame"})
SIM_PARAMS = tuple(replace(p, static=p.name not in _SIM_LIVE) for p in SIM_PARAMS)


class SimRobotNode(Node):
    """The simulated robot's driver (module doc); :attr:`robot` is the model, :attr:`commands` what it received."""

    def __init__(self, node_name: str = "arcnav_sim", true_map: Map | None = None, **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        v = declare(self, SIM_PARAMS)   # every value checked: InputError naming the parameter (the CLI: exit 2)
        self.add_on_set_parameters_callback(validator(self, (SIM_PARAMS,)))
        from arcnav.maps import load_map, validate_pose  # noqa: PLC0415

        if true_map is None:
            if not v["world"]:
                raise InputError("parameter world", "the simulated robot needs its true world (a map file)")
            try:
                true_map = load_map(str(v["world"]), resolution_m=float(v["resolution_m"]) or None)
            except InputError as exc:
                raise InputError("parameter world", exc.one_line()) from None
        self.world = true_map
        try:
            self.library, self.library_name = load_library_param(str(v["library"]))
        except InputError as exc:
            raise InputError("parameter library", exc.one_line()) from None
        start = [float(x) for x in v["start"]]
        if len(start) != 3:
            raise InputError("parameter start", f"must be [x_m, y_m, theta_deg], got {start}")
        if any(math.isnan(x) for x in start):
            sc = true_map.scenario
            if sc is None:
                raise InputError("parameter start", f"the world {true_map.source} has no scenario: give start")
            pose0 = tuple(float(x) for x in sc.start)
        else:
            pose0 = (start[0], start[1], math.radians(start[2]))
        validate_pose(true_map, pose0, "start", source="parameter start")
        ts = [float(x) for x in v["tracker_sigma"]]
        self.tracker_sigma = (ts[0], ts[1], math.radians(ts[2]))
        self.angles = [math.radians(float(a)) for a in v["antenna_angles_deg"]]
        topics = [str(t) for t in v["antenna_topics"]]
        if len(topics) != len(self.angles):
            raise InputError("parameter antenna_angles_deg", "needs one angle per antenna topic")
        head = 0.5 * self.library.body_length_m
        self.specs = [convert.AntennaSpec(t, (head, 0.0), a, float(v["antenna_length_m"]))
                      for t, a in zip(topics, self.angles, strict=True)]
        self.seed = int(v["seed"])
        self.rng = np.random.default_rng(self.seed)      # the motion's noise (one draw per cycle, in order)
        self.cycles_run = 0
        self.time_scale = float(v["time_scale"])
        self.robot = self._model(v, pose0)
        self._pose = np.array(pose0, dtype=float)
        self._lock = threading.Lock()
        self._cycle_active = False
        self.commands: list[dict[str, Any]] = []
        self.released = False
        self._queue: queue.Queue[dict[str, Any] | None] = queue.Queue()
        self._stop_cycle = threading.Event()
        self.pose_type = str(v["pose_type"])
        msg_type = Odometry if self.pose_type == "odometry" else PoseStamped
        self.pub_pose = self.create_publisher(msg_type, v["pose_topic"], 10)
        self.pub_wrench = [self.create_publisher(WrenchStamped, t, 10) for t in topics]
        self.pub_status = self.create_publisher(String, v["gait_status_topic"], 10)
        self.create_subscription(String, v["gait_command_topic"], self._on_command, 10)
        self.create_timer(1.0 / float(v["pose_rate_hz"]), self._tick)
        self._worker = threading.Thread(target=self._work, name="arcnav-sim", daemon=True)
        self._worker.start()
        self.get_logger().info(f"simulated robot ({v['model']}) at ({pose0[0]:.2f}, {pose0[1]:.2f}) in {true_map.source}, "
                               f"cycles {self.time_scale:g} x real time")

    def _model(self, v: Any, pose0: tuple[float, ...]) -> Any:
        """The simulated robot, from the registry (arcnav.robot.registry): ``kinematic`` is its ``sim``."""
        from arcnav.robot.registry import RobotOptions, robot_spec  # noqa: PLC0415

        spec = robot_spec(_SIM_MODELS[str(v["model"])], "parameter model")
        own = spec.own
        o = RobotOptions(seed=int(v["seed"]), tracker=False,
                         noise=float(v["noise"]) if "noise" in own else None,
                         turn_scale=float(v["turn_scale"]) if "turn_scale" in own else None,
                         drift_m=float(v["drift_m"]) if "drift_m" in own else None,
                         antenna_length_m=float(v["antenna_length_m"]) if "antenna_length_m" in own else None,
                         antenna_angles_rad=tuple(self.angles) if "antenna_angles_rad" in own else None)
        return spec.open(self.library, self.world, tuple(pose0), o)   # type: ignore[arg-type]

    @property
    def true_pose(self) -> tuple[float, float, float]:
        with self._lock:
            return (float(self._pose[0]), float(self._pose[1]), float(self._pose[2]))

    def now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    # -- topics ----------------------------------------------------------------------------------
    def _on_command(self, msg: String) -> None:
        try:
            cmd = convert.parse_gait_command(msg.data)
        except InputError as exc:
            self.get_logger().warning(exc.one_line())
            return
        self.commands.append(cmd)
        if cmd["action"] in ("stop", "release"):
            self._stop_cycle.set()
            if cmd["action"] == "release":
                self.released = True
            # drop queued cycles: a stop means stop
            try:
                while True:
                    self._queue.get_nowait()
            except queue.Empty:
                pass
        else:
            self._queue.put(cmd)

    def _publish_pose(self, stamp_s: float) -> bool:
        """Publish the tracked pose stamped ``stamp_s`` (False: ``publish_pose`` is off)."""
        if not bool(self.get_parameter("publish_pose").value):
            return False
        p = self.true_pose
        # the tracker's error: one seeded draw per cycle, so a seeded run is the same whatever the timing
        err = np.random.default_rng([self.seed, 1, self.cycles_run]).normal(0.0, 1.0, 3)
        z = np.array(p) + err * np.asarray(self.tracker_sigma)
        z[2] = se2.wrap_angle(z[2])
        stamp = convert.time_msg(stamp_s)
        frame = str(self.get_parameter("map_frame").value)
        if self.pose_type == "odometry":
            cov = np.diag(np.square(self.tracker_sigma))
            msg: Any = convert.odometry_msg(z, cov, convert.Frames(map=frame, base=str(self.get_parameter("base_frame").value)),
                                            stamp)
        else:
            msg = convert.pose_msg(z, frame, stamp)
        self.pub_pose.publish(msg)
        return True

    def _publish_wrenches(self, stamp_s: float, contacts: dict[int, Contact] | None = None) -> None:
        stamp = convert.time_msg(stamp_s)
        for i, pub in enumerate(self.pub_wrench):
            c = (contacts or {}).get(i)
            pub.publish(convert.wrench_msg(self.specs[i], c, f"antenna_{i}", stamp))

    def _tick(self) -> None:
        t = self.now_s()
        self._publish_pose(t)
        with self._lock:
            active = self._cycle_active
        if active:
            self._publish_wrenches(t)

    def _antenna_of(self, c: Contact) -> int:
        head = self.specs[0].base_body_m
        ang = math.atan2(c.point_body_m[1] - head[1], c.point_body_m[0] - head[0])
        return int(np.argmin([abs(se2.angle_diff(ang, a)) for a in self.angles]))

    # -- the worker: one cycle at a time -----------------------------------------------------------
    def _work(self) -> None:
        while True:
            item = self._queue.get()
            if item is None:
                return
            try:
                self._cycle(item["command"], item.get("run"))
            except Exception as exc:  # noqa: BLE001  (a driver reports, it does not die)
                log.exception("sim cycle")
                self.get_logger().error(f"cycle failed: {exc}")

    def _cycle(self, cmd: CycleCommand, run: int | None = None) -> None:
        self._stop_cycle.clear()
        if self.released:
            self.released = False
            self.get_logger().info("re-engaged after a release")
        start = np.array(self.true_pose)
        t_start = convert.exact_stamp_s(self.now_s())
        self._publish_wrenches(t_start)   # every cycle's samples begin below the threshold (module doc)
        self.pub_status.publish(String(data=convert.driver_report(cmd.cycle, "started", t_start, run=run)))
        obs: Observation = self.robot.execute(cmd)
        true_end = np.asarray(obs.true_pose if obs.true_pose is not None else start, dtype=float)
        tracks = getattr(self.robot, "true_poses", None)
        track = np.asarray(tracks[-1], dtype=float) if tracks else np.stack([start, true_end])
        dur = float(self.library.period_s) * obs.fraction / self.time_scale
        with self._lock:
            self._cycle_active = True
        t0 = time.monotonic()
        played = 1.0
        while True:
            e = (time.monotonic() - t0) / dur if dur > 0 else 1.0
            u = min(max(e, 0.0), 1.0)
            k = u * (len(track) - 1)
            j = min(int(k), len(track) - 2) if len(track) > 1 else 0
            w = k - j
            if len(track) > 1:
                a, b = track[j], track[j + 1]
                pose = (1 - w) * a + w * b
                pose[2] = a[2] + w * se2.angle_diff(b[2], a[2])
            else:
                pose = track[0].copy()
            with self._lock:
                self._pose = np.array([pose[0], pose[1], se2.wrap_angle(pose[2])])
            if self._stop_cycle.is_set() and u < 1.0:
                played = u
                break
            if u >= 1.0:
                break
            time.sleep(min(0.005, max(dur / 50.0, 0.0005)))
        with self._lock:
            self._cycle_active = False
        completed = obs.completed and played >= 1.0
        self.cycles_run += 1
        fraction = obs.fraction * played
        contacts: dict[int, Contact] = {}
        if played < 1.0:
            # the stop cut the cycle short here: the model continues from where the robot is
            if hasattr(self.robot, "pose"):
                self.robot.pose = np.array(self.true_pose)
        else:
            for c in obs.contacts:
                contacts[self._antenna_of(c)] = c
        t_end = convert.exact_stamp_s(max(self.now_s(), t_start + 1e-4))   # never the start's stamp
        self._publish_wrenches(t_end, contacts)
        posed = self._publish_pose(t_end)
        # the report names the cycle's own messages: the executor waits for exactly these (module doc)
        self.pub_status.publish(String(data=convert.driver_report(
            cmd.cycle, "done", t_start, t_end, completed, fraction, obs.faults, run=run,
            pose_stamp=t_end if posed else None, wrench_stamps=(t_start, t_end))))

    def shutdown(self) -> None:
        self._stop_cycle.set()
        self._queue.put(None)
        if self._worker.is_alive():
            self._worker.join(timeout=5.0)
        close = getattr(self.robot, "close", None)
        if callable(close):
            close()
