"""``arcnav ros demo``: the whole simulated graph in one process, to try the nodes without a robot.

Nodes (default names and topics, remappable with ``--ros-args``): ``arcnav_map`` publishes the
planning map on ``map``; ``arcnav_planner`` plans the scenario (``plan``, ``plan_markers``,
``plan_json``); ``arcnav_sim`` is the simulated robot's driver on the true world (``pose``,
``antenna/left``, ``antenna/right``, ``gait_status``); ``arcnav_executor`` runs the closed loop
with ``robot: topic``; ``arcnav_demo`` sends the scenario's start on ``initialpose`` and its
goal on ``goal_pose`` once the planner and the executor have prepared the map. The demo ends
when the executor's run ends, writes a Rerun recording of it (``--rrd``: the ``arcnav run
--rrd`` views, with the true world's hidden obstacles), and says whether the *true* pose (the
simulator's) reached the goal.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, TypeVar

from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
from rclpy.node import Node
from rclpy.parameter import Parameter

from arcnav import se2
from arcnav.errors import InputError
from arcnav.maps import load_map
from arcnav.maps.model import Map
from arcnav.planning.problem import Query
from arcnav.ros import convert
from arcnav.ros.executor_node import ExecutorNode
from arcnav.ros.map_node import MapPublisherNode
from arcnav.ros.planner_node import PlannerNode
from arcnav.ros.planning import Libraries
from arcnav.ros.session import RosSession
from arcnav.ros.sim_node import SimRobotNode

__all__ = ["DemoResult", "DemoGraph", "run_demo"]

N = TypeVar("N", bound=Node)


@dataclass(frozen=True)
class DemoResult:
    """What the demo's run did: the executor's final record, the planner's status, the simulator's truth."""

    final: dict[str, Any]
    planner_status: dict[str, Any]
    true_pose: tuple[float, float, float]
    true_error_m: float
    true_reached: bool
    wall_s: float
    estimates: int

    @property
    def success(self) -> bool:
        return self.final.get("status") == "reached" and self.true_reached


class DemoGraph:
    """The demo's nodes in ``session`` (module doc); ``overrides`` go to every arcnav node."""

    def __init__(self, session: RosSession, map_path: str, world: str | None = None, time_scale: float = 20.0,
                 seed: int = 0, namespace: str = "", overrides: dict[str, Any] | None = None,
                 query: Query | None = None) -> None:
        self.session = session
        self.map: Map = load_map(map_path)
        self.query = query if query is not None else scenario_query(self.map, map_path)
        self.world: Map = load_map(world) if world else self.map
        kw: dict[str, Any] = {"context": session.context, "namespace": namespace}
        extra = [Parameter(k, value=v) for k, v in (overrides or {}).items()]
        shared = Libraries()   # the library and its swept footprints, built once for both planning nodes
        # made with the executor first: it checks the planner's parameters and its own, so a bad one ends the demo
        # before any node has said anything (one line); the map last (transient local: the others still get it).
        # Added to the session in the order it closes them backwards: the executor releases the robot first.
        made: list[Node] = []
        try:
            self.executor = _made(made, ExecutorNode(parameter_overrides=list(extra), libraries=shared, **kw))
            self.planner = _made(made, PlannerNode(parameter_overrides=list(extra), libraries=shared, **kw))
            start_deg = [float(self.query.start[0]), float(self.query.start[1]), math.degrees(self.query.start[2])]
            self.sim = _made(made, SimRobotNode(true_map=self.world, parameter_overrides=[
                Parameter("world", value=world or map_path), Parameter("time_scale", value=float(time_scale)),
                Parameter("seed", value=int(seed)), Parameter("start", value=start_deg)], **kw))
            self.map_node = _made(made, MapPublisherNode(parameter_overrides=[Parameter("map_file", value=map_path)], **kw))
        except BaseException:
            for node in reversed(made):   # their workers stop with them
                stop = getattr(node, "shutdown", None)
                if callable(stop):
                    stop()
                node.destroy_node()
            raise
        for node in (self.map_node, self.planner, self.sim, self.executor):
            session.add(node)
        self.client: Node = session.add(Node("arcnav_demo", **kw))
        self.pub_goal = self.client.create_publisher(PoseStamped, "goal_pose", 10)
        self.pub_start = self.client.create_publisher(PoseWithCovarianceStamped, "initialpose", 10)

    def ready(self) -> bool:
        return self.planner.last_status.get("state") == "ready" and self.executor.last_status.get("state") == "ready"

    def send_scenario(self) -> None:
        q = self.query
        stamp = self.client.get_clock().now().to_msg()
        st = PoseWithCovarianceStamped()
        st.header.frame_id, st.header.stamp = "map", stamp
        st.pose.pose = convert.pose_msg(q.start, "map", stamp).pose
        self.pub_start.publish(st)
        self.session.spin(timeout_s=0.2)   # the start first: the planner plans from the newest start
        self.pub_goal.publish(convert.pose_msg(q.goal, "map", stamp))


def _made(made: list[Node], node: N) -> N:
    made.append(node)
    return node


def scenario_query(m: Map, map_path: str) -> Query:
    """The map's own scenario as the demo's query (start, goal, tolerance)."""
    sc = m.scenario
    if sc is None:
        raise InputError(map_path, "has no scenario (start, goal): give --start X,Y,DEG and --goal X,Y,DEG")
    return Query(se2.pose_tuple(sc.start), se2.pose_tuple(sc.goal), float(sc.goal_tol_xy_m),
                 min(float(sc.goal_tol_theta_rad), math.pi))


def run_demo(map_path: str, world: str | None = None, time_scale: float = 20.0, seed: int = 0, rrd: str | None = None,
             timeout_s: float = 600.0, args: list[str] | None = None, domain_id: int | None = None,
             on_ready: Any = None, critical: Any = None, overrides: dict[str, Any] | None = None,
             query: Query | None = None) -> DemoResult:
    """Run the demo graph to the end of the executor's run (module doc); ``critical``: see :class:`RosSession`;
    ``overrides``: parameters of every arcnav node (over the query's goal tolerance); ``query``: the start, goal and
    tolerance to send (default: the map's scenario)."""
    t0 = time.monotonic()
    with RosSession(args, domain_id, critical=critical) as session:
        q = query if query is not None else scenario_query(load_map(map_path), map_path)
        tol = {"goal_tolerance_xy_m": float(q.tol_xy_m), "goal_tolerance_deg": math.degrees(q.tol_theta_rad)}
        g = DemoGraph(session, map_path, world, time_scale, seed, overrides={**tol, **(overrides or {})}, query=q)
        try:
            if not session.spin(g.ready, timeout_s):
                raise InputError("arcnav ros demo", f"the nodes did not prepare the map within {timeout_s:g} s")
            if on_ready is not None:
                on_ready(g)
            g.send_scenario()
            if not session.spin(lambda: bool(g.executor.results), max(1.0, timeout_s - (time.monotonic() - t0))):
                g.executor.request_stop("the demo timed out", "failed")
                session.spin(lambda: bool(g.executor.results), 30.0)
        except KeyboardInterrupt as exc:   # SIGINT / SIGTERM: the executor stops the robot and says why
            g.executor.shutdown(f"interrupted ({getattr(exc, 'signal_name', 'SIGINT')})")
            raise
        session.spin(timeout_s=0.2)   # the final messages (release, status) go out
        res = g.executor.results[-1] if g.executor.results else None
        final = dict(res.final) if res is not None else {"status": "error", "reason": "the run did not end"}
        if rrd and res is not None:
            g.executor.write_recording(rrd, res, true_map=g.world if g.world is not g.map else None)
        tp = g.sim.true_pose
        err = math.hypot(tp[0] - q.goal[0], tp[1] - q.goal[1])
        reached = q.region.contains(tp)
        return DemoResult(final=final, planner_status=dict(g.planner.last_status), true_pose=tp, true_error_m=err,
                          true_reached=reached, wall_s=time.monotonic() - t0, estimates=g.executor.estimates_published)
