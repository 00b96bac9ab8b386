"""``arcnav ros map``: a map_server stand-in that publishes any map file arcnav reads.

Reads ``map_file`` with :func:`arcnav.maps.load_map` (ROS map_server YAML, Moving AI ``.map``
with ``resolution_m``, GeoJSON, arcnav's YAML) and publishes it once on ``map`` as a
``nav_msgs/OccupancyGrid`` (transient local, reliable, depth 1: as ``nav2_map_server`` does,
so a node started later still receives it): 100 occupied, 0 free, -1 unknown, in the map
frame. Setting ``map_file`` at run time publishes the new map. A file that does not load is
one line on the log and on ``~/status``; the node keeps the map it had.
"""
from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

from nav_msgs.msg import OccupancyGrid
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import String

from arcnav.errors import InputError
from arcnav.fields import MAX_RESOLUTION_M
from arcnav.maps.model import Map
from arcnav.ros import convert
from arcnav.ros.params import Param, declare, validator
from arcnav.ros.planner_node import MAP_QOS
from arcnav.ros.session import node_log

__all__ = ["MapPublisherNode", "MAP_PARAMS"]

MAP_PARAMS: tuple[Param, ...] = (
    Param("map_file", "", "The map file to publish (any format arcnav reads)."),
    Param("resolution_m", 0.0, "Metres per cell for Moving AI maps, the raster of vector maps; 0: the file's.", lo=0.0,
          hi=MAX_RESOLUTION_M),
    Param("unknown_is_free", False, "ROS maps: publish unknown cells as free."),
    Param("map_frame", "map", "frame_id of the published grid.", required=True),
    Param("map_topic", "map", "Topic of the OccupancyGrid.", topic=True, static=True),
)


class MapPublisherNode(Node):
    """Publishes ``map_file`` (module doc); :attr:`map` is the last map published."""

    def __init__(self, node_name: str = "arcnav_map", **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        v = declare(self, MAP_PARAMS)   # every value checked: InputError naming the parameter (the CLI: exit 2)
        self.pub = self.create_publisher(OccupancyGrid, v["map_topic"], MAP_QOS)
        self.pub_status = self.create_publisher(String, "~/status", 10)
        self.map: Map | None = None
        self.published = 0
        checked = validator(self, (MAP_PARAMS,))
        self.add_on_set_parameters_callback(lambda params: _first_refusal(checked(params), lambda: self._on_params(params)))
        if v["map_file"]:
            self.publish_file(v["map_file"], v["resolution_m"], v["unknown_is_free"])

    def publish_file(self, path: str, resolution_m: float = 0.0, unknown_is_free: bool = False) -> Map | None:
        from arcnav.maps import load_map  # noqa: PLC0415

        try:
            m = load_map(path, resolution_m=resolution_m or None, unknown_is_free=bool(unknown_is_free))
        except InputError as exc:
            self._say("bad_input", exc.one_line())
            return None
        self.publish_map(m)
        return m

    def publish_map(self, m: Map) -> None:
        frame = str(self.get_parameter("map_frame").value)
        now = self.get_clock().now().to_msg()
        self.pub.publish(convert.grid_from_map(m, frame, now))
        self.map = m
        self.published += 1
        h, w = m.shape
        self._say("published", f"{m.source}: {w} x {h} cells at {m.resolution_m:g} m on {self.pub.topic_name}")

    def _say(self, state: str, message: str) -> None:
        node_log(self, "error" if state == "bad_input" else "info", message)
        self.pub_status.publish(String(data=json.dumps({"node": self.get_fully_qualified_name(), "state": state,
                                                        "message": message})))

    def _on_params(self, params: list[Parameter]) -> SetParametersResult:
        new = {p.name: p.value for p in params}
        if "map_file" in new and new["map_file"]:
            res = float(new.get("resolution_m", self.get_parameter("resolution_m").value))
            unk = bool(new.get("unknown_is_free", self.get_parameter("unknown_is_free").value))
            try:
                m = self.publish_file(str(new["map_file"]), res, unk)
            except Exception as exc:  # noqa: BLE001  (a set request never takes the node down: it is refused)
                return SetParametersResult(successful=False, reason=f"{new['map_file']}: {type(exc).__name__}: {exc}")
            if m is None:
                return SetParametersResult(successful=False, reason=f"{new['map_file']}: does not load (see ~/status)")
        return SetParametersResult(successful=True)


def _first_refusal(result: SetParametersResult, then: Callable[[], SetParametersResult]) -> SetParametersResult:
    """``result`` when it refuses, else ``then()``: the values are checked before a new file is published."""
    return result if not result.successful else then()
