"""``arcnav ros planner``: plans from the map topic to RViz goals (a node).

Subscribes

* ``map`` (``nav_msgs/OccupancyGrid``, transient local and reliable as map_server publishes
  it): read by the ROS map reader's rules (:func:`arcnav.ros.convert.map_from_grid`); the
  planning context (footprints, distance field, heuristic grids) is prepared once per map
  message, on the worker thread, as soon as it arrives;
* ``goal_pose`` (``geometry_msgs/PoseStamped``, RViz's "2D Goal Pose");
* ``initialpose`` (``geometry_msgs/PoseWithCovarianceStamped``, RViz's "2D Pose Estimate"),
  or any pose topic (``start_topic`` / ``start_type``: ``pose``, ``odometry``,
  ``pose_with_covariance``) for the start: the newest pose received when a goal arrives.

Publishes

* ``plan`` (``nav_msgs/Path``, map frame): the dense path of whole gait cycles (the plan
  document's ``path``, at least 8 poses per cycle);
* ``plan_markers`` (``visualization_msgs/MarkerArray``): the arcs coloured by turn sense,
  the body footprints at cycle starts, start, goal and the goal tolerance;
* ``plan_json`` (``std_msgs/String``): the ``arcnav.plan`` v1 document (``../shared/docs/formats.md``);
* ``~/status`` (``std_msgs/String``, JSON ``{"state", "message", "goal_seq", ...}``) and
  ``/diagnostics`` (``diagnostic_msgs/DiagnosticArray``): ``waiting_for_map``, ``preparing``,
  ``ready``, ``planning``, ``solved``, ``no_plan`` (a well-formed goal with no plan, the
  planner's reason), ``bad_input`` (a goal or start outside the map or in an obstacle, a frame it
  cannot place, a malformed map; nothing is published on ``plan`` then), ``error``.

Planning runs on a worker thread; a goal that arrives while it plans replaces any goal still
waiting (the newest wins). Parameters: :data:`arcnav.ros.params.PLANNER_PARAMS`, the frames,
and the topic names, all checked before the node spins (a bad value, a library that does not load,
an unknown planner: :class:`~arcnav.errors.InputError` from the constructor) and at every change
(refused with the reason). OccupancyGrid values outside -1..100 are lethal, with one warning per map.
"""
from __future__ import annotations

import json
import logging
import math
import threading
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
from nav_msgs.msg import OccupancyGrid, Odometry, Path
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from arcnav.errors import InputError, NoSolutionError
from arcnav.maps.model import Map
from arcnav.planning.plan import backward_note, plan_to_dict
from arcnav.ros import convert
from arcnav.ros.params import (
    FRAME_PARAMS,
    PLANNER_PARAMS,
    Param,
    check_planning,
    declare,
    frames_of,
    goal_tolerance,
    planner_options,
    read,
    validator,
)
from arcnav.ros.planning import Libraries, PlanningSetup
from arcnav.ros.session import node_log

__all__ = ["PlannerNode", "MapGoalHandover", "TOPIC_PARAMS", "MAP_QOS", "pose_message_type"]

log = logging.getLogger(__name__)

#: map_server's QoS: late joiners still get the map.
MAP_QOS = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE)

#: Read once at start-up (the subscriptions are made from them): a change at run time is refused.
TOPIC_PARAMS: tuple[Param, ...] = (
    Param("map_topic", "map", "OccupancyGrid topic (transient local).", topic=True, static=True),
    Param("goal_topic", "goal_pose", "Goal topic (geometry_msgs/PoseStamped; RViz 2D Goal Pose).", topic=True,
          static=True),
    Param("start_topic", "initialpose", "Start pose topic (RViz 2D Pose Estimate by default).", topic=True, static=True),
    Param("start_type", "pose_with_covariance", "Message type of start_topic.", choices=convert.POSE_TYPES, static=True),
)


def pose_message_type(kind: str) -> Any:
    return {"pose": PoseStamped, "odometry": Odometry, "pose_with_covariance": PoseWithCovarianceStamped}[kind]


class MapGoalHandover:
    """The map, goal and planner-parameter callbacks the planner and executor nodes share: they hand the
    message to the node's worker thread under ``_cond`` and never block (the node sets ``_cond``,
    ``_map_msg``, ``_map_seq``, ``_goal`` and ``_goal_seq`` before it subscribes)."""

    _cond: threading.Condition
    _map_msg: OccupancyGrid | None
    _map_seq: int
    _goal: tuple[int, Any] | None
    _goal_seq: int

    def _on_params_set(self, params: list[Any]) -> None:
        """A planner parameter changed: the worker prepares the last map again with it (before the next goal or
        run)."""
        if {p.name for p in params} & {p.name for p in PLANNER_PARAMS}:
            with self._cond:
                if self._map_msg is not None:
                    self._map_seq += 1
                    self._cond.notify_all()

    def _on_map(self, msg: OccupancyGrid) -> None:
        with self._cond:
            self._map_msg = msg
            self._map_seq += 1
            self._cond.notify_all()

    def _on_goal(self, msg: PoseStamped) -> None:
        with self._cond:
            self._goal_seq += 1
            self._goal = (self._goal_seq, msg)
            self._cond.notify_all()


class PlannerNode(MapGoalHandover, Node):
    """The planner node (module doc). ``shutdown()`` stops its worker."""

    def __init__(self, node_name: str = "arcnav_planner", libraries: Libraries | None = None, **kwargs: Any) -> None:
        """``libraries``: libraries and their footprints, to share with other nodes of the process (the demo)."""
        super().__init__(node_name, **kwargs)
        # every parameter checked before anything is made: one InputError naming it (the CLI: one line, exit 2)
        values = {k: v for table in (PLANNER_PARAMS, FRAME_PARAMS, TOPIC_PARAMS) for k, v in declare(self, table).items()}
        frames_of(values)
        self.setup = PlanningSetup(libraries)
        check_planning(values, self.setup.library)   # the library loads, the planner exists, before the node spins
        self.add_on_set_parameters_callback(validator(self, (PLANNER_PARAMS, FRAME_PARAMS, TOPIC_PARAMS),
                                                      check=self._check_change))
        self.add_post_set_parameters_callback(self._on_params_set)
        topics = read(self, TOPIC_PARAMS)
        self._grid_notes = convert.GridNotes()
        self._cond = threading.Condition()
        self._map_msg: OccupancyGrid | None = None
        self._map_seq = 0
        self._map_done = 0
        self._goal: tuple[int, Any] | None = None
        self._goal_seq = 0
        self._start: convert.PoseFix | None = None
        self._maps: tuple[int, Map] | None = None
        self._stop = False
        self.map_topic = self.resolve_topic_name(topics["map_topic"])
        self.pub_plan = self.create_publisher(Path, "plan", 1)
        self.pub_markers = self.create_publisher(MarkerArray, "plan_markers", 1)
        self.pub_json = self.create_publisher(String, "plan_json", 1)
        self.pub_status = self.create_publisher(String, "~/status", 10)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_subscription(OccupancyGrid, topics["map_topic"], self._on_map, MAP_QOS)
        self.create_subscription(PoseStamped, topics["goal_topic"], self._on_goal, 10)
        self.create_subscription(pose_message_type(topics["start_type"]), topics["start_topic"], self._on_start, 10)
        self.last_status: dict[str, Any] = {}
        self._status("waiting_for_map", f"waiting for an OccupancyGrid on {self.map_topic}")
        self._worker = threading.Thread(target=self._work, name="arcnav-planner", daemon=True)
        self._worker.start()

    def _check_change(self, values: dict[str, Any], changed: set[str]) -> None:
        """A change of planner parameters is checked as at start-up (the library loads, the planner exists)."""
        if changed & {p.name for p in PLANNER_PARAMS}:
            check_planning(values, self.setup.library)

    # -- callbacks (executor thread): parse, hand over, never block ---------------------------------
    def _on_start(self, msg: Any) -> None:
        try:
            frames = frames_of(read(self, FRAME_PARAMS))
            fix = convert.pose_from_msg(msg, frames, time.monotonic(), "start pose")
        except InputError as exc:
            self._status("bad_input", f"start pose ignored: {exc.one_line()}")
            return
        with self._cond:
            self._start = fix

    # -- the worker ------------------------------------------------------------------------------
    def _work(self) -> None:
        while True:
            with self._cond:
                while not self._stop and self._map_seq == self._map_done and self._goal is None:
                    self._cond.wait(0.5)
                if self._stop:
                    return
                new_map = self._map_msg if self._map_seq != self._map_done else None
                seq = self._map_seq
                goal = None if new_map is not None else self._goal
                if goal is not None:
                    self._goal = None
            try:
                if new_map is not None:
                    self._prepare(new_map, seq)
                elif goal is not None:
                    self._plan(*goal)
            except Exception as exc:  # noqa: BLE001  (a node never dies of one bad request: it says why)
                log.exception("planner worker")
                self._status("error", f"{type(exc).__name__}: {exc}")

    def _prepare(self, msg: OccupancyGrid, seq: int) -> None:
        self._map_done = seq
        values = read(self, PLANNER_PARAMS)
        self._status("preparing", f"preparing map {seq} ({msg.info.width} x {msg.info.height} cells)")
        try:
            m = convert.map_from_grid(msg, self.map_topic, bool(values["unknown_is_free"]),
                                      int(values["occupied_threshold"]))
            note = self._grid_notes.note(m)
            if note:
                node_log(self, "warning", note)
            if values["resolution_m"] > 0:
                m = convert.resample_map(m, float(values["resolution_m"]))
            self._maps = (seq, m)
            prep = self.setup.prepare(m, seq, str(values["library"]), planner_options(values))
        except InputError as exc:
            self._status("bad_input", f"map {seq} not prepared: {exc.one_line()}")
            return
        self._status("ready", f"map {seq} prepared in {prep.preparation_time_s:.2f} s", preparation_time_s=prep.preparation_time_s)

    def _plan(self, goal_seq: int, msg: PoseStamped) -> None:
        values = read(self, PLANNER_PARAMS)
        frames = frames_of(read(self, FRAME_PARAMS))
        maps = self._maps
        if maps is None:
            self._status("bad_input", f"goal {goal_seq} ignored: no map yet on {self.map_topic}", goal_seq=goal_seq)
            return
        try:
            gfix = convert.pose_from_msg(msg, frames, time.monotonic(), "goal")
        except InputError as exc:
            self._status("bad_input", f"goal {goal_seq}: {exc.one_line()}", goal_seq=goal_seq)
            return
        with self._cond:
            start = self._start
        if start is None:
            self._status("bad_input", f"goal {goal_seq}: no start pose yet (publish one on "
                                      f"{self.resolve_topic_name(read(self, TOPIC_PARAMS)['start_topic'])})",
                         goal_seq=goal_seq, goal=list(gfix.pose))
            return
        seq, m = maps
        try:
            prep = self.setup.prepare(m, seq, str(values["library"]), planner_options(values))
            self._status("planning", f"goal {goal_seq}: planning", goal_seq=goal_seq, goal=list(gfix.pose),
                         start=list(start.pose))
            t0 = time.perf_counter()
            plan = self.setup.plan(prep, start.pose, gfix.pose, goal_tolerance(values), str(values["planner"]),
                                   self.map_topic, seed=int(values["seed"]))
            latency = time.perf_counter() - t0
        except InputError as exc:
            self._status("bad_input", f"goal {goal_seq}: {exc.one_line()}", goal_seq=goal_seq, goal=list(gfix.pose))
            return
        except NoSolutionError as exc:
            self._status("no_plan", f"goal {goal_seq}: no plan: {exc.reason}", goal_seq=goal_seq, goal=list(gfix.pose))
            return
        stamp = self.get_clock().now().to_msg()
        doc = plan_to_dict(plan)
        doc["preparation_time_s"] = prep.preparation_time_s
        self.pub_plan.publish(convert.path_msg(plan.path, frames.map, stamp))
        self.pub_markers.publish(convert.plan_markers(doc, prep.library, frames.map, stamp,
                                                      footprints=self.setup.footprints(prep, plan)))
        self.pub_json.publish(String(data=json.dumps(doc)))
        note = backward_note(plan.cycles, plan.backward_cycles)
        self._status("solved", f"goal {goal_seq}: {plan.cycles} cycles, travelled {doc.get('travelled_m', 0.0):.2f} m "
                               f"(body path {plan.length_m:.2f} m), planned in {plan.planning_time_s:.3f} s"
                               + (f"; {note}" if note else ""), goal_seq=goal_seq, goal=list(gfix.pose),
                     start=list(start.pose), cycles=plan.cycles, planning_time_s=plan.planning_time_s,
                     service_time_s=latency, backward_cycles=plan.backward_cycles)

    # -- status ------------------------------------------------------------------------------------
    def _status(self, state: str, message: str, **extra: Any) -> None:
        d = {"node": self.get_fully_qualified_name(), "state": state, "message": " ".join(message.split()), **extra}
        d = {k: (v if not isinstance(v, float) or math.isfinite(v) else None) for k, v in d.items()}
        self.last_status = d
        node_log(self, "error" if state in ("bad_input", "error") else "warning" if state == "no_plan" else "info",
                 d["message"])
        self.pub_status.publish(String(data=json.dumps(d)))
        level = {"bad_input": DiagnosticStatus.ERROR, "error": DiagnosticStatus.ERROR,
                 "no_plan": DiagnosticStatus.WARN, "waiting_for_map": DiagnosticStatus.WARN}.get(state, DiagnosticStatus.OK)
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        arr.status = [convert.diagnostic_status(f"{self.get_fully_qualified_name()}: planning", level[0], d["message"],
                                                values={"state": state, **extra})]
        self.pub_diag.publish(arr)

    def shutdown(self) -> None:
        with self._cond:
            self._stop = True
            self._cond.notify_all()
        if self._worker.is_alive() and threading.current_thread() is not self._worker:
            self._worker.join(timeout=10.0)
