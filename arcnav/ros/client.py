"""A Python client of the planner node: publish the map, the start and goals; keep the plans and statuses.

For scripts and notebooks that drive ``arcnav ros planner`` in the same process (the tests and
``benchmarks/bench_ros.py`` do)::

    with RosSession() as s:
        planner = s.add(PlannerNode(namespace="/demo", context=s.context))
        c = PlannerClient(s, "/demo")
        c.pub_map.publish(grid_from_map(load_map("maps/wall_corner.yaml")))
        s.spin(lambda: planner.last_status.get("state") == "ready", 60)
        c.start((2.0, 3.0, 0.0)); c.goal((11.0, 9.0, 0.0))
        s.spin(lambda: c.paths, 30)
"""
from __future__ import annotations

import json
from typing import Any

from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
from nav_msgs.msg import OccupancyGrid
from nav_msgs.msg import Path as PathMsg
from rclpy.node import Node
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from arcnav.ros import convert
from arcnav.ros.planner_node import MAP_QOS
from arcnav.ros.session import RosSession

__all__ = ["PlannerClient"]


class PlannerClient:
    """A node in ``ns`` that talks to the planner node there: publishes ``map``, ``initialpose`` and
    ``goal_pose``; keeps every ``plan`` (nav_msgs/Path), ``plan_json`` (arcnav.plan documents),
    ``plan_markers`` and ``arcnav_planner/status`` message it receives, in order."""

    def __init__(self, session: RosSession, ns: str) -> None:
        self.node = session.add(Node("client", namespace=ns, context=session.context))
        self.paths: list[PathMsg] = []
        self.docs: list[dict[str, Any]] = []
        self.markers: list[MarkerArray] = []
        self.status: list[dict[str, Any]] = []
        n = self.node
        n.create_subscription(PathMsg, "plan", self.paths.append, 10)
        n.create_subscription(String, "plan_json", lambda m: self.docs.append(json.loads(m.data)), 10)
        n.create_subscription(MarkerArray, "plan_markers", self.markers.append, 10)
        n.create_subscription(String, "arcnav_planner/status", lambda m: self.status.append(json.loads(m.data)), 50)
        self.pub_map = n.create_publisher(OccupancyGrid, "map", MAP_QOS)
        self.pub_goal = n.create_publisher(PoseStamped, "goal_pose", 10)
        self.pub_start = n.create_publisher(PoseWithCovarianceStamped, "initialpose", 10)

    def start(self, pose: tuple[float, float, float]) -> None:
        """Publish the start pose (as RViz's 2D Pose Estimate does), in ``map``."""
        m = PoseWithCovarianceStamped()
        m.header.frame_id = "map"
        m.pose.pose = convert.pose_msg(pose, "map", m.header.stamp).pose
        self.pub_start.publish(m)

    def goal(self, pose: tuple[float, float, float], frame: str = "map") -> None:
        """Publish a goal pose (as RViz's 2D Goal Pose does)."""
        self.pub_goal.publish(convert.pose_msg(pose, frame, self.node.get_clock().now().to_msg()))

    def states(self) -> list[str]:
        """The planner's status states received so far."""
        return [s["state"] for s in self.status]
