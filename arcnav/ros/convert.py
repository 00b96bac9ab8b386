"""ROS messages <-> arcnav values. Pure functions (no node, no spinning).

Frames (REP-105; names configurable, :class:`Frames`): plans, goals and the executor's
estimate are in the **map** frame; a pose source may publish in the map frame or in the
**odom** frame, which is placed in the map frame by a fixed transform (``odom_in_map``,
default identity: there is no tf here, see docs/ros2.md); ``base_link`` is the body
reference point arcnav plans for (the centre of the robot's bulk rectangle, x forward to
the head, y left; REP-103). Yaw is the only rotation: a quaternion with roll or pitch
is refused, angles are wrapped to [-pi, pi).

OccupancyGrid -> :class:`~arcnav.maps.model.Map` by the ROS map reader's own rules
(:func:`arcnav.maps.ros.grid_map`): value -1 unknown (blocked unless ``unknown_is_free``),
a value of at least ``occupied_threshold`` (100, Nav2's ``lethal_cost_threshold``)
occupied, anything else free; a value outside -1..100 (-7; a uint8 costmap's 254, lethal,
cast to int8 is -2; 101) is not a probability, so it is lethal, as Nav2 treats it: an obstacle
whatever ``unknown_is_free`` says (:func:`map_from_grid` counts them in the map's
``meta["out_of_range_cells"]``, :class:`GridNotes` says so once per map); data row 0 is the
bottom row (the message's own order); the origin's yaw is honoured. Map -> OccupancyGrid
writes 100 / 0 / -1 (occupied / free / unknown), so the round trip gives back the same map.

Antenna contacts (``geometry_msgs/WrenchStamped``, one topic per antenna): the wrench of
the obstacle on the antenna in the antenna's base frame (x along the antenna, y to its
left). The contact force is the magnitude of the force's x-y part; where the force has a
y part, the contact lies ``torque.z / force.y`` along the antenna (the bending moment a
strain gauge at the base measures), clipped to its length; otherwise at its tip.

Gait commands (``std_msgs/String`` JSON, for a robot whose servo driver is another
node; :func:`gait_command` / :func:`parse_driver_report`):

* executor -> driver: ``{"action": "run", "cycle", "a3_deg", "k1", "direction", "period_s",
  "run"}`` runs one gait cycle (``cycle`` counts from 0 in each run, ``run`` numbers the runs);
  ``{"action": "stop", "cycle", "reason"}`` holds the shape at once (mid-cycle too);
  ``{"action": "release", "reason"}`` stops and turns torque off.
* driver -> executor: ``{"cycle", "run", "state": "started", "t_start"}`` when a cycle starts and
  ``{"cycle", "run", "state": "done", "completed", "fraction", "t_start", "t_end", "faults": [...]}``
  when it ends: ``run`` echoed from the command (a report without it is matched by cycle only),
  ``t_*`` ROS time in seconds, each fault ``{"kind", "message", "servo_id", "joint", "action":
  "stop" | "warn"}`` as in the run log. Optionally (``arcnav ros sim`` sends them) the ``done``
  report names the messages that belong to the cycle: ``pose_stamp``, the stamp of the pose it
  published on the pose topic at the cycle's end, and ``wrench_stamps``, the stamps of the samples
  it published on every antenna topic for the cycle (its start and its end). The executor then
  waits for exactly those messages instead of a wall-clock window, so what it observes depends
  only on the robot, not on how late the messages arrive (a driver that names them vouches
  that it published them).
"""
from __future__ import annotations

import array
import json
import math
import threading
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, Pose, PoseStamped, PoseWithCovarianceStamped, Quaternion, WrenchStamped
from nav_msgs.msg import MapMetaData, OccupancyGrid, Odometry, Path
from numpy.typing import NDArray
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

from arcnav import se2
from arcnav.errors import InputError
from arcnav.execution.robot_interface import Contact, CycleCommand, Fault
from arcnav.maps import raster
from arcnav.maps.model import Map
from arcnav.maps.ros import grid_map
from arcnav.primitives.control import Direction
from arcnav.primitives.library import PrimitiveLibrary
from arcnav.viz import palette as pal
from arcnav.viz.plan_geometry import circle_ring, plan_geometry

__all__ = [
    "Frames", "PoseFix", "POSE_TYPES", "AntennaSpec",
    "yaw_to_quaternion", "quaternion_to_yaw", "stamp_s", "time_msg",
    "map_from_grid", "GridNotes", "grid_from_map", "resample_map",
    "pose_msg", "pose_from_msg", "path_msg", "path_poses", "plan_markers", "odometry_msg",
    "contact_from_wrench", "wrench_msg",
    "gait_command", "stop_command", "parse_gait_command", "driver_report", "parse_driver_report", "exact_stamp_s",
    "diagnostic_status",
]

#: Message types a pose source may publish (the ``pose_type`` parameter).
POSE_TYPES = ("pose", "odometry", "pose_with_covariance")


# -- time, angles -----------------------------------------------------------------------------
def stamp_s(stamp: TimeMsg) -> float:
    """A ``builtin_interfaces/Time`` in seconds."""
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


def time_msg(t_s: float) -> TimeMsg:
    """Seconds -> ``builtin_interfaces/Time``."""
    ns = int(round(float(t_s) * 1e9))
    return TimeMsg(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def yaw_to_quaternion(yaw: float) -> Quaternion:
    return Quaternion(x=0.0, y=0.0, z=math.sin(0.5 * yaw), w=math.cos(0.5 * yaw))


def quaternion_to_yaw(q: Quaternion, source: str = "pose") -> float:
    """The yaw (rad, [-pi, pi)) of a quaternion that rotates about z only; InputError otherwise."""
    x, y, z, w = float(q.x), float(q.y), float(q.z), float(q.w)
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if not (math.isfinite(n) and n > 1e-9):
        raise InputError(source, f"orientation is not a rotation (quaternion norm {n:g})")
    x, y, z, w = x / n, y / n, z / n, w / n
    if math.hypot(x, y) > 1e-3:  # |sin| of half the tilt: about 0.1 deg
        raise InputError(source, "orientation has roll or pitch: arcnav is planar (REP-103: yaw about z only)")
    return float(se2.wrap_angle(2.0 * math.atan2(z, w)))


@dataclass(frozen=True)
class Frames:
    """REP-105 frame names and the fixed placement of ``odom`` in ``map`` ``(x_m, y_m, yaw_rad)``."""

    map: str = "map"
    odom: str = "odom"
    base: str = "base_link"
    odom_in_map: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def to_map(self, frame_id: str, pose: Sequence[float]) -> tuple[float, float, float] | None:
        """``pose`` given in ``frame_id`` as a map-frame pose; None for a frame it cannot place.

        An empty ``frame_id`` is taken as the map frame (RViz and most tools always set one).
        """
        f = frame_id.lstrip("/")
        if f in ("", self.map.lstrip("/")):
            return (float(pose[0]), float(pose[1]), float(se2.wrap_angle(pose[2])))
        if f == self.odom.lstrip("/"):
            p = se2.compose_one(self.odom_in_map, (float(pose[0]), float(pose[1]), float(pose[2])))
            return (float(p[0]), float(p[1]), float(se2.wrap_angle(p[2])))
        return None

    def rotate_cov_to_map(self, frame_id: str, cov: NDArray[np.float64]) -> NDArray[np.float64]:
        """A 3x3 (x, y, yaw) covariance given in ``frame_id`` expressed in the map frame."""
        if frame_id.lstrip("/") != self.odom.lstrip("/") or self.odom_in_map[2] == 0.0:
            return cov
        c, s = math.cos(self.odom_in_map[2]), math.sin(self.odom_in_map[2])
        R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        return R @ cov @ R.T


# -- maps -------------------------------------------------------------------------------------
def map_from_grid(msg: OccupancyGrid, source: str, unknown_is_free: bool = False,
                  occupied_threshold: int = 100) -> Map:
    """An OccupancyGrid as a :class:`Map` (module doc); :class:`InputError` naming ``source`` when malformed."""
    info = msg.info
    w, h, res = int(info.width), int(info.height), float(info.resolution)
    if w <= 0 or h <= 0:
        raise InputError(source, f"the OccupancyGrid has no cells ({w} x {h})")
    if not (math.isfinite(res) and res > 0):
        raise InputError(source, f"the OccupancyGrid's resolution must be positive, got {res:g}")
    if len(msg.data) != w * h:
        raise InputError(source, f"the OccupancyGrid has {len(msg.data)} values for {w} x {h} = {w * h} cells")
    if not 1 <= occupied_threshold <= 100:
        raise InputError("occupied_threshold", f"must be in 1..100, got {occupied_threshold}")
    o = info.origin
    ox, oy = float(o.position.x), float(o.position.y)
    if not (math.isfinite(ox) and math.isfinite(oy)):
        raise InputError(source, "the OccupancyGrid's origin is not finite")
    yaw = quaternion_to_yaw(o.orientation, f"{source}: origin")
    values = np.frombuffer(bytes(msg.data), dtype=np.int8).reshape(h, w).astype(np.int16) \
        if isinstance(msg.data, (array.array, bytes)) else np.asarray(msg.data, dtype=np.int16).reshape(h, w)
    bad = (values < -1) | (values > 100)
    n_bad = int(np.count_nonzero(bad))
    meta: dict[str, Any] = {"frame_id": msg.header.frame_id, "stamp_s": stamp_s(msg.header.stamp),
                            "occupied_threshold": int(occupied_threshold), "out_of_range_cells": n_bad}
    if n_bad:   # not a probability: lethal (Nav2), never unknown or free
        meta["out_of_range_values"] = [int(v) for v in np.unique(values[bad])[:8]]   # the first few, sorted
        values = np.where(bad, 100, values)
    return grid_map(values, res, (ox, oy, yaw), source, unknown_is_free, meta, occupied_threshold=occupied_threshold)


class GridNotes:
    """The warning about an OccupancyGrid's out-of-range cells, said once per map (module doc).

    :meth:`note` gives the warning's text for a map read by :func:`map_from_grid` the first time a map
    with such cells arrives, and ``None`` again while the same map (the same size, frame and count of
    bad cells) keeps arriving: a costmap republished at 10 Hz is one warning, not one a message.
    Thread-safe; :attr:`said` counts the warnings given.
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._last: tuple[Any, ...] | None = None
        self.said = 0

    def note(self, m: Map) -> str | None:
        n = int(m.meta.get("out_of_range_cells", 0))
        key = (m.meta.get("frame_id"), tuple(m.meta.get("image_shape", m.shape)), n,
               tuple(m.meta.get("out_of_range_values", ())))
        with self._lock:
            if n == 0 or key == self._last:
                if n == 0:
                    self._last = None
                return None
            self._last = key
            self.said += 1
        vals = list(m.meta.get("out_of_range_values", ()))
        hint = "; a uint8 costmap's 254 cast to int8 is -2" if -2 in vals else ""
        return (f"{m.source}: {n} cell{'s' if n != 1 else ''} of the OccupancyGrid outside -1..100 (values "
                f"{', '.join(str(v) for v in vals)}{hint}): taken as lethal (occupied)")


def grid_from_map(m: Map, frame_id: str = "map", stamp: TimeMsg | None = None) -> OccupancyGrid:
    """``m`` as an OccupancyGrid: 100 occupied, -1 unknown, 0 free; row 0 at the bottom; origin at its corner."""
    values = np.zeros(m.shape, dtype=np.int8)
    values[m.occupied] = 100
    values[m.unknown] = -1
    h, w = m.shape
    info = MapMetaData(map_load_time=stamp or TimeMsg(), resolution=float(m.resolution_m), width=int(w), height=int(h),
                       origin=Pose(position=Point(x=float(m.origin_xy_m[0]), y=float(m.origin_xy_m[1]), z=0.0),
                                   orientation=yaw_to_quaternion(0.0)))
    msg = OccupancyGrid(header=Header(frame_id=frame_id, stamp=stamp or TimeMsg()), info=info)
    msg.data = array.array("b", values.tobytes())
    return msg


def resample_map(m: Map, resolution_m: float) -> Map:
    """``m`` on a raster of ``resolution_m`` covering the same bounds, conservatively.

    A new cell is occupied (unknown) when any occupied (unknown) cell of ``m`` overlaps it;
    the obstacle geometry (the exact cells) is kept, so verification still checks the
    original cells. Used for the ``resolution_m`` parameter (a coarser raster of a fine
    SLAM map prepares faster).
    """
    if not (resolution_m > 0 and math.isfinite(resolution_m)):
        raise InputError("resolution_m", f"must be positive, got {resolution_m}")
    if abs(resolution_m - m.resolution_m) < 1e-12:
        return m
    xmin, ymin, xmax, ymax = m.bounds
    shape = (raster.grid_shape(ymax - ymin, resolution_m), raster.grid_shape(xmax - xmin, resolution_m))
    frame = shapely.box(xmin, ymin, xmin + shape[1] * resolution_m, ymin + shape[0] * resolution_m)
    outside = frame.difference(shapely.box(xmin, ymin, xmax, ymax))
    cells = raster.cells_to_geometry(m.occupied, m.origin_xy_m, m.resolution_m)
    unk = raster.cells_to_geometry(m.unknown, m.origin_xy_m, m.resolution_m)
    occ = raster.rasterize(shapely.union_all([cells, outside]), (xmin, ymin), resolution_m, shape)
    unknown = raster.rasterize(unk, (xmin, ymin), resolution_m, shape)
    meta = dict(m.meta, resampled_from_m=float(m.resolution_m))
    return Map(m.source, m.format, float(resolution_m), (xmin, ymin), occ, unknown, m.obstacles, m.scenarios, meta)


# -- poses ------------------------------------------------------------------------------------
def pose_msg(pose: se2.PoseLike, frame_id: str, stamp: TimeMsg) -> PoseStamped:
    out = PoseStamped(header=Header(frame_id=frame_id, stamp=stamp))
    out.pose.position = Point(x=float(pose[0]), y=float(pose[1]), z=0.0)
    out.pose.orientation = yaw_to_quaternion(float(pose[2]))
    return out


@dataclass(frozen=True)
class PoseFix:
    """A pose observation from a topic: map-frame pose, its sigma (None: not stated), stamp, receipt time."""

    pose: tuple[float, float, float]
    sigma: tuple[float, float, float] | None
    stamp_s: float
    received_s: float
    frame_id: str


def _sigma_of(cov: Any) -> NDArray[np.float64] | None:
    c = np.asarray(cov, dtype=float).reshape(6, 6)
    sub = c[np.ix_([0, 1, 5], [0, 1, 5])]
    d = np.diag(sub)
    if not (np.all(np.isfinite(d)) and np.all(d > 0)):
        return None
    return sub


def pose_from_msg(msg: Any, frames: Frames, received_s: float, source: str = "pose") -> PoseFix:
    """A PoseStamped, Odometry or PoseWithCovarianceStamped as a map-frame :class:`PoseFix`.

    Raises :class:`InputError` for a frame other than map/odom, a tilted or non-finite pose.
    """
    header = msg.header
    if isinstance(msg, PoseStamped):
        p, cov = msg.pose, None
    elif isinstance(msg, (Odometry, PoseWithCovarianceStamped)):
        p, cov = msg.pose.pose, msg.pose.covariance
    else:
        raise InputError(source, f"unsupported pose message {type(msg).__name__}")
    x, y = float(p.position.x), float(p.position.y)
    if not (math.isfinite(x) and math.isfinite(y)):
        raise InputError(source, "pose is not finite")
    yaw = quaternion_to_yaw(p.orientation, source)
    world = frames.to_map(header.frame_id, (x, y, yaw))
    if world is None:
        raise InputError(source, f"pose in frame '{header.frame_id}': only '{frames.map}' and '{frames.odom}' "
                                 f"are known (no tf: publish in one of them)")
    sigma = None
    if cov is not None:
        sub = _sigma_of(cov)
        if sub is not None:
            sub = frames.rotate_cov_to_map(header.frame_id, sub)
            s = np.sqrt(np.maximum(np.diag(sub), 0.0))
            sigma = (float(s[0]), float(s[1]), float(s[2]))
    return PoseFix(world, sigma, stamp_s(header.stamp), float(received_s), header.frame_id)


def path_msg(poses: NDArray[np.float64], frame_id: str, stamp: TimeMsg) -> Path:
    """World poses ``(N, 3)`` as a ``nav_msgs/Path`` (one PoseStamped each, same stamp)."""
    P = np.asarray(poses, dtype=float).reshape(-1, 3)
    out = Path(header=Header(frame_id=frame_id, stamp=stamp))
    out.poses = [pose_msg(p, frame_id, stamp) for p in P]
    return out


def path_poses(msg: Path) -> NDArray[np.float64]:
    """``(N, 3)`` poses of a ``nav_msgs/Path`` (yaw from each quaternion)."""
    return np.array([[float(p.pose.position.x), float(p.pose.position.y), quaternion_to_yaw(p.pose.orientation)]
                     for p in msg.poses], dtype=float).reshape(-1, 3)


def _color(rgba: Sequence[int], alpha: float | None = None) -> ColorRGBA:
    return ColorRGBA(r=rgba[0] / 255.0, g=rgba[1] / 255.0, b=rgba[2] / 255.0,
                     a=float(alpha) if alpha is not None else rgba[3] / 255.0)


def _points(xy: NDArray[np.float64]) -> list[Point]:
    return [Point(x=float(p[0]), y=float(p[1]), z=0.0) for p in np.asarray(xy, dtype=float).reshape(-1, 2)]


def _marker(ns: str, mid: int, kind: int, frame_id: str, stamp: TimeMsg, color: ColorRGBA, width_m: float) -> Marker:
    m = Marker(header=Header(frame_id=frame_id, stamp=stamp), ns=ns, id=int(mid), type=kind, action=Marker.ADD)
    m.pose.orientation.w = 1.0
    m.scale.x = float(width_m)
    m.scale.y = float(width_m)
    m.scale.z = float(width_m)
    m.color = color
    return m


def _segments(rings: Sequence[NDArray[np.float64]]) -> NDArray[np.float64]:
    """Closed rings as LINE_LIST point pairs ``(2K, 2)``."""
    pairs = [np.stack([r[:-1], r[1:]], axis=1).reshape(-1, 2) for r in rings if len(r) >= 2]
    return np.concatenate(pairs, axis=0) if pairs else np.zeros((0, 2))


def plan_markers(plan_doc: Mapping[str, Any], library: PrimitiveLibrary, frame_id: str, stamp: TimeMsg,
                 footprints: Mapping[str, Any] | None = None, ns: str = "arcnav_plan") -> MarkerArray:
    """A plan as RViz markers (the Rerun views' visual language, :mod:`arcnav.viz.palette`).

    A DELETEALL first (a shorter plan leaves nothing behind), then: one LINE_STRIP per gait
    cycle coloured by the sense its heading turns (orange CCW, purple CW, green straight),
    dark dots where cycles meet, the body footprint at each cycle's start (the swept
    footprint when ``footprints`` gives it, else the bulk rectangle), the start (thin black
    arrow) and goal (thick red arrow) and the goal tolerance (red circle, and the heading
    rays when the heading tolerance is below 180 deg).
    """
    geo = plan_geometry(plan_doc, library, footprints=footprints)
    out = MarkerArray()
    clear = Marker(header=Header(frame_id=frame_id, stamp=stamp), ns=ns, id=0, action=Marker.DELETEALL)
    out.markers.append(clear)
    turn = geo.turn_rad
    for k, arc in enumerate(geo.arcs):
        col = pal.turn_color(float(geo.a3_deg[k]), geo.directions[k], float(turn[k]))
        m = _marker(f"{ns}/arcs", k, Marker.LINE_STRIP, frame_id, stamp, _color(col), 0.025)
        m.points = _points(arc)
        out.markers.append(m)
    rings = [r for fp in geo.start_footprints for r in fp]
    if rings:
        m = _marker(f"{ns}/footprints", 0, Marker.LINE_LIST, frame_id, stamp, _color(pal.FOOTPRINT, 0.45), 0.006)
        m.points = _points(_segments(rings))
        out.markers.append(m)
    if geo.n_steps:
        m = _marker(f"{ns}/cycle_starts", 0, Marker.SPHERE_LIST, frame_id, stamp, _color(pal.CYCLE_TICK), 0.035)
        m.points = _points(np.concatenate([geo.step_starts[:, :2], geo.step_ends[-1:, :2]], axis=0))
        out.markers.append(m)
    arrow_m = 0.5 * library.body_length_m
    for name, pose, col, width in (("start", geo.start, pal.START, 0.02), ("goal", geo.goal, pal.GOAL, 0.05)):
        m = _marker(f"{ns}/{name}", 0, Marker.ARROW, frame_id, stamp, _color(col), width)
        tip = pose[:2] + arrow_m * np.array([math.cos(pose[2]), math.sin(pose[2])])
        m.points = _points(np.stack([pose[:2], tip]))
        m.scale.x, m.scale.y, m.scale.z = width, 2.0 * width, 2.0 * width  # shaft, head diameter, head length
        out.markers.append(m)
    tol = [circle_ring(geo.goal[:2], geo.goal_tol_xy_m, n=97)]
    if geo.goal_tol_theta_rad < math.pi:
        for s in (-1.0, 1.0):
            a = geo.goal[2] + s * geo.goal_tol_theta_rad
            ray = np.array([geo.goal[:2], geo.goal[:2] + 1.5 * arrow_m * np.array([math.cos(a), math.sin(a)])])
            tol.append(np.concatenate([ray, ray[::-1]]))
    m = _marker(f"{ns}/goal_tolerance", 0, Marker.LINE_LIST, frame_id, stamp, _color(pal.GOAL_TOLERANCE), 0.012)
    m.points = _points(_segments(tol))
    out.markers.append(m)
    return out


def odometry_msg(pose: se2.PoseLike, cov3: NDArray[np.float64], frames: Frames, stamp: TimeMsg,
                 twist: Sequence[float] | None = None, twist_sigma: Sequence[float] | None = None) -> Odometry:
    """An estimate as ``nav_msgs/Odometry`` in the map frame, child ``base_link``.

    The pose covariance (row-major 6x6: x, y, z, roll, pitch, yaw) carries ``cov3`` (x, y,
    yaw, map frame); z, roll and pitch are fixed by the planar model (variance 1e-9, so a
    consumer that inverts it does not divide by zero). ``twist`` ``(vx, vy, wz)`` in the
    body frame (the last cycle's mean velocity), with ``twist_sigma``.
    """
    out = Odometry(header=Header(frame_id=frames.map, stamp=stamp), child_frame_id=frames.base)
    out.pose.pose.position = Point(x=float(pose[0]), y=float(pose[1]), z=0.0)
    out.pose.pose.orientation = yaw_to_quaternion(float(pose[2]))
    c6 = np.diag([0.0, 0.0, 1e-9, 1e-9, 1e-9, 0.0])
    c3 = np.asarray(cov3, dtype=float).reshape(3, 3)
    idx = [0, 1, 5]
    for i, a in enumerate(idx):
        for j, b in enumerate(idx):
            c6[a, b] = c3[i, j]
    out.pose.covariance = c6.reshape(-1)
    t6 = np.diag([1e-9] * 6)
    if twist is not None:
        out.twist.twist.linear.x, out.twist.twist.linear.y = float(twist[0]), float(twist[1])
        out.twist.twist.angular.z = float(twist[2])
        if twist_sigma is not None:
            t6[0, 0], t6[1, 1], t6[5, 5] = (float(s) ** 2 for s in twist_sigma)
    out.twist.covariance = t6.reshape(-1)
    return out


# -- antenna contacts -------------------------------------------------------------------------
@dataclass(frozen=True)
class AntennaSpec:
    """One antenna: its topic, its base in the body frame (m), its angle to the body axis (rad), its length (m)."""

    topic: str
    base_body_m: tuple[float, float]
    angle_rad: float
    length_m: float

    def point_at(self, d_m: float) -> tuple[float, float]:
        d = min(max(float(d_m), 0.0), self.length_m)
        return (self.base_body_m[0] + d * math.cos(self.angle_rad), self.base_body_m[1] + d * math.sin(self.angle_rad))


def contact_from_wrench(msg: WrenchStamped, spec: AntennaSpec) -> tuple[float, tuple[float, float]]:
    """``(force_n, contact point in the body frame)`` of an antenna wrench (module doc)."""
    f = msg.wrench.force
    fx, fy = float(f.x), float(f.y)
    force = math.hypot(fx, fy)
    tz = float(msg.wrench.torque.z)
    if not (math.isfinite(force) and math.isfinite(tz)):
        return 0.0, spec.point_at(spec.length_m)
    d = tz / fy if abs(fy) > 1e-6 else spec.length_m
    if not (0.0 < d <= spec.length_m + 1e-9):
        d = spec.length_m
    return force, spec.point_at(d)


def wrench_msg(spec: AntennaSpec, contact: Contact | None, frame_id: str, stamp: TimeMsg) -> WrenchStamped:
    """The wrench an antenna feels for ``contact`` (None: nothing), in its base frame (module doc)."""
    out = WrenchStamped(header=Header(frame_id=frame_id, stamp=stamp))
    if contact is None:
        return out
    px, py = contact.point_body_m
    bx, by = spec.base_body_m
    ca, sa = math.cos(spec.angle_rad), math.sin(spec.angle_rad)
    d = (px - bx) * ca + (py - by) * sa       # along the antenna
    d = min(max(d, 1e-3), spec.length_m)
    fy = float(contact.force_n)                # pushed sideways: the torque locates the contact
    out.wrench.force.y = fy
    out.wrench.torque.z = d * fy
    return out


# -- gait commands ----------------------------------------------------------------------------
def gait_command(cmd: CycleCommand, period_s: float, run: int | None = None) -> str:
    """The JSON of a ``run`` command (module doc); ``run`` numbers the executor's runs (cycles restart at 0)."""
    d: dict[str, Any] = {"action": "run", "cycle": int(cmd.cycle), "a3_deg": float(cmd.a3_deg), "k1": float(cmd.k1),
                         "direction": str(cmd.direction), "period_s": float(period_s)}
    if run is not None:
        d["run"] = int(run)
    return json.dumps(d)


def stop_command(action: str, cycle: int | None, reason: str) -> str:
    """The JSON of a ``stop`` (hold the shape) or ``release`` (stop, torque off) command."""
    if action not in ("stop", "release"):
        raise ValueError(f"action must be stop or release, got {action!r}")
    return json.dumps({"action": action, "cycle": cycle, "reason": " ".join(reason.split())})


def parse_gait_command(text: str) -> dict[str, Any]:
    """A driver's view of a command: the validated dict (``InputError`` when malformed)."""
    try:
        d = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError("gait_command", f"not JSON ({exc.msg})") from None
    if not isinstance(d, dict):
        raise InputError("gait_command", "must be a JSON object")
    action = d.get("action", "run")
    if action in ("stop", "release"):
        return {"action": action, "cycle": d.get("cycle"), "reason": str(d.get("reason", ""))}
    if action != "run":
        raise InputError("gait_command", f"unknown action {action!r} (run, stop, release)")
    try:
        cmd = CycleCommand(cycle=int(d["cycle"]), a3_deg=float(d["a3_deg"]), k1=float(d["k1"]),
                           direction=Direction(str(d["direction"])))
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError("gait_command", f"a run command needs cycle, a3_deg, k1, direction ({exc})") from None
    if not all(math.isfinite(v) for v in (cmd.a3_deg, cmd.k1)):
        raise InputError("gait_command", "a3_deg and k1 must be finite")
    return {"action": "run", "command": cmd, "period_s": d.get("period_s"), "run": d.get("run")}


def driver_report(cycle: int, state: str, t_start: float, t_end: float | None = None, completed: bool = True,
                  fraction: float = 1.0, faults: Sequence[Fault] = (), run: int | None = None,
                  pose_stamp: float | None = None, wrench_stamps: Sequence[float] | None = None) -> str:
    """The JSON a driver publishes when a cycle starts (``state="started"``) or ends (``"done"``).

    ``run``: the command's ``run``, echoed (so a late report of an earlier run is never taken for this one's).
    ``pose_stamp``, ``wrench_stamps`` (``done``): the stamps of the cycle's own pose and antenna messages
    (module doc), when the driver published them.
    """
    d: dict[str, Any] = {"cycle": int(cycle), "state": state, "t_start": float(t_start)}
    if run is not None:
        d["run"] = int(run)
    if state == "done":
        d.update(completed=bool(completed), fraction=float(fraction), t_end=float(t_end if t_end is not None else t_start),
                 faults=[f.as_dict() for f in faults])
        if pose_stamp is not None:
            d["pose_stamp"] = float(pose_stamp)
        if wrench_stamps is not None:
            d["wrench_stamps"] = [float(t) for t in wrench_stamps]
    return json.dumps(d)


def parse_driver_report(text: str) -> dict[str, Any]:
    """A driver report as a dict with typed fields (``InputError`` when malformed)."""
    try:
        d = json.loads(text)
        cycle = int(d["cycle"])
        state = str(d["state"])
        out: dict[str, Any] = {"cycle": cycle, "state": state, "t_start": float(d.get("t_start", math.nan)),
                               "run": None if d.get("run") is None else int(d["run"])}
        if state == "done":
            frac = float(d.get("fraction", 1.0))
            out.update(completed=bool(d.get("completed", True)), fraction=min(max(frac, 0.0), 1.0),
                       t_end=float(d.get("t_end", math.nan)),
                       faults=tuple(_fault(f) for f in d.get("faults") or ()),
                       pose_stamp=None if d.get("pose_stamp") is None else _finite(d["pose_stamp"], "pose_stamp"),
                       wrench_stamps=None if d.get("wrench_stamps") is None
                       else tuple(_finite(t, "wrench_stamps") for t in d["wrench_stamps"]))
        elif state != "started":
            raise ValueError(f"unknown state {state!r}")
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
        raise InputError("gait_status", f"malformed driver report ({exc})") from None
    return out


def _finite(v: Any, what: str) -> float:
    x = float(v)
    if not math.isfinite(x):
        raise ValueError(f"{what} must be finite, got {v!r}")
    return x


def exact_stamp_s(t_s: float) -> float:
    """``t_s`` as a message stamp reads back (:func:`stamp_s` of :func:`time_msg`): a driver that reports
    the stamps of its messages reports these, so both sides hold the same number."""
    return stamp_s(time_msg(t_s))


def _fault(d: Mapping[str, Any]) -> Fault:
    kind = str(d.get("kind", "bus"))
    from arcnav.execution.robot_interface import FAULT_KINDS  # noqa: PLC0415

    if kind not in FAULT_KINDS:
        kind = "bus"
    sid = d.get("servo_id")
    return Fault(kind, str(d.get("message", kind)), servo_id=None if sid is None else int(sid),
                 joint=d.get("joint"), stop=d.get("action", "stop") != "warn")


# -- diagnostics ------------------------------------------------------------------------------
def diagnostic_status(name: str, level: int, message: str, hardware_id: str = "",
                      values: Mapping[str, Any] | None = None) -> DiagnosticStatus:
    """A ``diagnostic_msgs/DiagnosticStatus`` (level OK=0, WARN=1, ERROR=2, STALE=3) with key-values as text."""
    kv = [KeyValue(key=str(k), value=v if isinstance(v, str) else json.dumps(v)) for k, v in (values or {}).items()]
    return DiagnosticStatus(level=bytes([int(level)]), name=name, message=" ".join(message.split()),
                            hardware_id=hardware_id, values=kv)
