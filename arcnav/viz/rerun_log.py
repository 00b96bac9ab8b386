"""Rerun recordings of maps and plans (``arcnav plan --rrd``, ``arcnav map info --rrd``).

Every call builds its own :class:`rerun.RecordingStream` (never the global
one), writes it to an ``.rrd`` file and/or spawns a viewer, and closes it.

Entity tree (world metres, y up)::

    world                      static Transform3D scale (1, -1, 1): see below
    world/map/occupancy        static Image (row 0 = bottom row of Map.occupied)
                               + Transform3D translation = origin, scale = resolution
    world/map/obstacles        static LineStrips2D, obstacle outlines
    world/map/bounds           static LineStrips2D, the raster's outer edge
    world/plan/start, goal     static Arrows2D
    world/plan/goal_tolerance  static LineStrips2D circle of radius goal_tolerance.xy_m
    world/plan/path            static LineStrips2D, the whole path
    world/plan/arcs            static LineStrips2D, one strip per cycle's primitive arc
    world/search/tree          static LineStrips2D (edges) or Points2D (expanded poses)
    world/robot/footprint      timeline cycle (+ time): body footprint of each cycle
    world/robot/pose           timeline cycle (+ time): Arrows2D at each cycle start
    world/robot/body           timeline time only: bulk rectangle at every path pose
    metrics/a3_deg, metrics/heading_deg   timeline cycle (+ time): Scalars
    log/summary (static), log/steps (cycle)   TextLog

Timelines: ``cycle`` (sequence: gait cycle index k, step k starts at k) and
``time`` (duration: cycle index x the library's ``period_s``; path poses in
between get fractional cycle indices).

Why the flip on ``world``: Rerun's 2D view draws +y downwards (image
convention) and ignores ViewCoordinates. Data stay in world metres under
``world``; the one static ``Transform3D(scale=[1, -1, 1])`` on ``world`` makes
the map appear with y up in the ``Spatial2DView`` whose origin is ``/``.
Image pixel ``(col, row)`` covers ``[col, col + 1) x [row, row + 1)`` in the
image entity's frame, so scaling by ``resolution_m`` and translating by
``origin_xy_m`` puts ``Map.occupied[row, col]`` (row 0 at the bottom) exactly on
its cell, with no flip of the raster itself.
"""
from __future__ import annotations

import hashlib
import logging
import uuid
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
from numpy.typing import NDArray

from arcnav import se2
from arcnav.maps.model import Map
from arcnav.primitives.library import PrimitiveLibrary
from arcnav.viz.plan_geometry import PlanGeometry, circle_ring, geometry_rings, plan_geometry, rectangle_ring

__all__ = [
    "APP_ID",
    "WORLD_FLIP_SCALE",
    "occupancy_image",
    "log_map_recording",
    "log_plan_recording",
]

log = logging.getLogger(__name__)

APP_ID = "arcnav"
#: Scale logged on ``world`` so that the 2D view shows y up.
WORLD_FLIP_SCALE = (1.0, -1.0, 1.0)
#: Grey levels of the occupancy image (free, occupied, unknown).
FREE_U8, OCCUPIED_U8, UNKNOWN_U8 = 235, 40, 150
#: Above this many search-tree edges/poses, a regular subsample is logged.
MAX_TREE_ITEMS = 300_000

_C_OBST = (170, 30, 30, 255)
_C_BOUNDS = (90, 90, 90, 255)
_C_PATH = (30, 90, 220, 255)
_C_ARC_CCW = (235, 140, 20, 255)
_C_ARC_CW = (150, 60, 200, 255)
_C_ARC_STRAIGHT = (40, 160, 80, 255)
_C_START = (20, 170, 60, 255)
_C_GOAL = (220, 30, 30, 255)
_C_FOOT = (30, 90, 220, 200)
_C_BODY = (0, 40, 120, 255)
_C_TREE = (120, 120, 120, 90)

_DRAW_IMAGE, _DRAW_TREE, _DRAW_OBST, _DRAW_ARCS, _DRAW_PATH, _DRAW_FOOT, _DRAW_POSE = (
    -10.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0)
_THIN, _LINE, _THICK = rr.Radius.ui_points(0.5), rr.Radius.ui_points(1.0), rr.Radius.ui_points(2.0)


# -- helpers ---------------------------------------------------------------

def occupancy_image(map: Map) -> NDArray[np.uint8]:
    """The greyscale ``(H, W)`` image logged for ``map``: row 0 = ``Map.occupied`` row 0 (bottom)."""
    img = np.full(map.shape, FREE_U8, dtype=np.uint8)
    img[map.occupied] = OCCUPIED_U8
    img[map.unknown] = UNKNOWN_U8
    return img


def _recording_id(*parts: Any) -> str:
    """A deterministic recording id from the content (same input -> same id)."""
    h = hashlib.sha256(repr(parts).encode("utf-8")).hexdigest()
    return str(uuid.uuid5(uuid.NAMESPACE_URL, "arcnav:" + h))


def _new_stream(recording_id: str, name: str) -> rr.RecordingStream:
    # send_properties=False: the default properties carry the wall-clock start
    # time, which would make two recordings of the same plan differ.
    rec = rr.RecordingStream(APP_ID, recording_id=recording_id, send_properties=False)
    rec.set_log_time_enabled(False)
    rec.set_log_tick_enabled(False)
    return rec


def _open_sinks(rec: rr.RecordingStream, path: str | Path | None, spawn: bool, blueprint: rrb.Blueprint) -> None:
    if path is None and not spawn:
        raise ValueError("give a path for the .rrd file, or spawn=True")
    if path is not None:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
    if spawn:
        rec.spawn(connect=path is None, default_blueprint=blueprint)
        if path is not None:
            rec.set_sinks(rr.FileSink(str(path)), rr.GrpcSink(), default_blueprint=blueprint)
    else:
        rec.save(str(path), default_blueprint=blueprint)


def _close(rec: rr.RecordingStream) -> None:
    rec.flush()
    rec.disconnect()


def _spatial_view(map: Map, name: str) -> rrb.Spatial2DView:
    xmin, ymin, xmax, ymax = map.bounds
    pad = 0.02 * max(xmax - xmin, ymax - ymin)
    # The view's frame is "/": y is flipped there (see module docstring).
    bounds = rrb.VisualBounds2D(x_range=[xmin - pad, xmax + pad], y_range=[-ymax - pad, -ymin + pad])
    return rrb.Spatial2DView(origin="/", contents="/world/**", name=name, visual_bounds=bounds)


def _plan_blueprint(map: Map) -> rrb.Blueprint:
    return rrb.Blueprint(
        rrb.Horizontal(
            _spatial_view(map, "plan (world, y up)"),
            rrb.Vertical(
                rrb.TimeSeriesView(origin="/metrics", name="A3 / heading per cycle"),
                rrb.TextLogView(origin="/log", name="log"),
                row_shares=[2, 1],
            ),
            column_shares=[3, 1],
        ),
        collapse_panels=False,
    )


def _map_blueprint(map: Map) -> rrb.Blueprint:
    return rrb.Blueprint(
        rrb.Horizontal(
            _spatial_view(map, "map (world, y up)"),
            rrb.TextLogView(origin="/log", name="log"),
            column_shares=[3, 1],
        ),
    )


def _map_summary(map: Map) -> str:
    h, w = map.shape
    xmin, ymin, xmax, ymax = map.bounds
    return (f"map {map.source} ({map.format}): {w} x {h} cells at {map.resolution_m:g} m, "
            f"x [{xmin:g}, {xmax:g}] y [{ymin:g}, {ymax:g}] m, occupied {100 * map.occupied_fraction:.1f} %")


def _log_map(rec: rr.RecordingStream, map: Map) -> None:
    """Static map entities (the world flip, occupancy image, outlines, bounds)."""
    rec.log("world", rr.Transform3D(scale=WORLD_FLIP_SCALE), static=True)
    x0, y0 = map.origin_xy_m
    res = map.resolution_m
    rec.log(
        "world/map/occupancy",
        rr.Image(occupancy_image(map), color_model="L", draw_order=_DRAW_IMAGE),
        rr.Transform3D(translation=[x0, y0, 0.0], scale=[res, res, 1.0]),
        static=True,
    )
    rings = geometry_rings(map.obstacles)
    if rings:
        rec.log("world/map/obstacles",
                rr.LineStrips2D(rings, colors=_C_OBST, radii=_LINE, draw_order=_DRAW_OBST), static=True)
    xmin, ymin, xmax, ymax = map.bounds
    edge = np.array([[xmin, ymin], [xmax, ymin], [xmax, ymax], [xmin, ymax], [xmin, ymin]])
    rec.log("world/map/bounds", rr.LineStrips2D([edge], colors=_C_BOUNDS, radii=_THIN, draw_order=_DRAW_OBST),
            static=True)
    rec.log("log/summary", rr.TextLog(_map_summary(map), level=rr.TextLogLevel.INFO), static=True)


def _arc_color(turn_rad: float) -> tuple[int, int, int, int]:
    """Orange for a CCW arc, purple for CW, green straight: by the arc's heading change (not the sign of A3)."""
    if turn_rad > 1e-9:
        return _C_ARC_CCW
    if turn_rad < -1e-9:
        return _C_ARC_CW
    return _C_ARC_STRAIGHT


def _arrow(pose: NDArray[np.float64], length_m: float) -> tuple[list[float], list[float]]:
    return [float(pose[0]), float(pose[1])], [length_m * float(np.cos(pose[2])), length_m * float(np.sin(pose[2]))]


def _log_tree(rec: rr.RecordingStream, tree: Any) -> None:
    t = np.asarray(tree, dtype=float)
    if t.ndim == 3 and t.shape[1:] == (2, 2):
        kind = "edges"
    elif t.ndim == 2 and t.shape[1] == 3:
        kind = "poses"
    else:
        raise ValueError(f"tree must be (E, 2, 2) edges or (K, 3) poses, got shape {t.shape}")
    if len(t) == 0:
        return
    if len(t) > MAX_TREE_ITEMS:
        stride = int(np.ceil(len(t) / MAX_TREE_ITEMS))
        log.info("search tree: logging every %d-th of %d %s", stride, len(t), kind)
        t = t[::stride]
    if kind == "edges":
        rec.log("world/search/tree", rr.LineStrips2D(t, colors=_C_TREE, radii=_THIN, draw_order=_DRAW_TREE),
                static=True)
    else:
        rec.log("world/search/tree", rr.Points2D(t[:, :2], colors=_C_TREE, radii=_LINE, draw_order=_DRAW_TREE),
                static=True)


def _log_plan(rec: rr.RecordingStream, geo: PlanGeometry, library: PrimitiveLibrary,
              plan: Mapping[str, Any], tree: Any) -> None:
    arrow_m = 0.6 * library.body_length_m
    o, v = _arrow(geo.start, arrow_m)
    rec.log("world/plan/start", rr.Arrows2D(origins=[o], vectors=[v], colors=_C_START, radii=_THICK,
                                            labels="start", draw_order=_DRAW_POSE), static=True)
    o, v = _arrow(geo.goal, arrow_m)
    rec.log("world/plan/goal", rr.Arrows2D(origins=[o], vectors=[v], colors=_C_GOAL, radii=_THICK,
                                           labels="goal", draw_order=_DRAW_POSE), static=True)
    if geo.goal_tol_xy_m > 0:
        rec.log("world/plan/goal_tolerance",
                rr.LineStrips2D([circle_ring(geo.goal[:2], geo.goal_tol_xy_m)], colors=_C_GOAL, radii=_LINE,
                                draw_order=_DRAW_POSE), static=True)
    rec.log("world/plan/path", rr.LineStrips2D([geo.path[:, :2]], colors=_C_PATH, radii=_LINE,
                                               draw_order=_DRAW_PATH), static=True)
    if geo.n_steps:
        rec.log("world/plan/arcs",
                rr.LineStrips2D(list(geo.arcs), colors=[_arc_color(t) for t in geo.turn_rad], radii=_THICK,
                                labels=[f"{k}: {pid}" for k, pid in enumerate(geo.primitive_ids)],
                                show_labels=False, draw_order=_DRAW_ARCS), static=True)
    if tree is not None:
        _log_tree(rec, tree)

    rec.log("metrics/a3_deg", rr.SeriesLines(names="A3 (deg)", colors=_C_ARC_CCW), static=True)
    rec.log("metrics/heading_deg", rr.SeriesLines(names="heading at cycle start (deg, unwrapped)", colors=_C_PATH),
            static=True)
    summary = (f"{plan.get('status', '?')} by {plan.get('planner', '?')}: {geo.cycles} cycles, "
               f"{geo.length_m:.2f} m, planning {float(plan.get('planning_time_s', float('nan'))):.3f} s, "
               f"{plan.get('expansions', '?')} expansions; library {plan.get('library', '?')}")
    rec.log("log/plan", rr.TextLog(summary, level=rr.TextLogLevel.INFO), static=True)

    # Per-cycle data as columns (one row per cycle; fast for long plans). Styles
    # are static components; the per-cycle rows carry only the data.
    n = geo.n_steps
    period_s = library.period_s
    k_all = np.arange(n + 1)
    cycle_idx = [rr.TimeColumn("cycle", sequence=k_all[:n]), rr.TimeColumn("time", duration=k_all[:n] * period_s)]
    if n:
        rec.log("world/robot/footprint", rr.LineStrips2D.from_fields(colors=_C_FOOT, radii=_LINE,
                                                                     draw_order=_DRAW_FOOT), static=True)
        strips = [r for rings in geo.footprints for r in rings]
        rec.send_columns("world/robot/footprint", indexes=cycle_idx,
                         columns=rr.LineStrips2D.columns(strips=strips).partition(
                             [len(rings) for rings in geo.footprints]))
        rec.send_columns("metrics/a3_deg", indexes=cycle_idx, columns=rr.Scalars.columns(scalars=geo.a3_deg))
        rec.send_columns("metrics/heading_deg", indexes=cycle_idx,
                         columns=rr.Scalars.columns(scalars=np.degrees(np.unwrap(geo.step_starts[:, 2]))))
        rec.send_columns("log/steps", indexes=cycle_idx, columns=rr.TextLog.columns(
            text=[f"cycle {k}: {pid} a3 {a3:+.2f} deg {d}"
                  for k, (pid, a3, d) in enumerate(zip(geo.primitive_ids, geo.a3_deg, geo.directions, strict=True))],
            level=[rr.TextLogLevel.DEBUG] * n))
    # The pose arrow at every cycle start, and the end pose closing the last cycle.
    ends = geo.step_ends[-1:] if n else geo.path[-1:]
    poses = np.vstack([geo.step_starts, ends])
    rec.log("world/robot/pose", rr.Arrows2D.from_fields(colors=_C_BODY, radii=_THICK, draw_order=_DRAW_POSE),
            static=True)
    rec.send_columns(
        "world/robot/pose",
        indexes=[rr.TimeColumn("cycle", sequence=k_all), rr.TimeColumn("time", duration=k_all * period_s)],
        columns=rr.Arrows2D.columns(origins=poses[:, :2],
                                    vectors=arrow_m * np.c_[np.cos(poses[:, 2]), np.sin(poses[:, 2])]),
    )

    # Smooth playback on `time` only: the bulk rectangle at every path pose.
    body = rectangle_ring(library.body_length_m, library.body_width_m)
    rects = se2.apply(geo.path[:, None, :], body[None, :, :])  # (P, 5, 2)
    rec.log("world/robot/body", rr.LineStrips2D.from_fields(colors=_C_BODY, radii=_LINE, draw_order=_DRAW_POSE),
            static=True)
    rec.send_columns(
        "world/robot/body",
        indexes=[rr.TimeColumn("time", duration=geo.path_cycle * period_s)],
        columns=rr.LineStrips2D.columns(strips=rects),
    )


# -- public API ------------------------------------------------------------

def log_map_recording(path: str | Path | None, map: Map, spawn: bool = False,
                      recording_id: str | None = None) -> None:
    """Write a Rerun recording of ``map`` alone (static data only).

    Parameters
    ----------
    path : str or Path or None
        The ``.rrd`` file to write (parents created); ``None`` with ``spawn``.
    map : Map
    spawn : bool
        Also spawn a Rerun viewer and stream to it.
    recording_id : str, optional
        Default: derived from the map, so the same map gives the same id.
    """
    rid = recording_id or _recording_id("map", map.source, map.shape, map.resolution_m, map.origin_xy_m,
                                        int(map.occupied.sum()))
    rec = _new_stream(rid, f"arcnav map {Path(map.source).name}")
    _open_sinks(rec, path, spawn, _map_blueprint(map))
    try:
        rec.send_recording_name(f"arcnav map {Path(map.source).name}")
        _log_map(rec, map)
    finally:
        _close(rec)


def log_plan_recording(
    path: str | Path | None,
    map: Map,
    plan: Mapping[str, Any],
    library: PrimitiveLibrary,
    footprints: Mapping[str, Any] | None = None,
    tree: np.ndarray | None = None,
    spawn: bool = False,
    recording_id: str | None = None,
) -> None:
    """Write a Rerun recording of a plan on its map (see the module docstring for the entities).

    Parameters
    ----------
    path : str or Path or None
        The ``.rrd`` file to write (parents created); ``None`` only with ``spawn``.
    map : Map
    plan : mapping
        An ``arcnav.plan`` v1 dict (``formats.md``).
    library : PrimitiveLibrary
        The library the plan used (arcs, body size, ``period_s`` for the ``time`` timeline).
    footprints : mapping of primitive id -> shapely Polygon, optional
        Swept footprint of each primitive in its start body frame (m); drawn at
        each step's start pose. Without it, the bulk rectangle
        ``body_length_m`` x ``body_width_m`` at each path pose of the cycle.
    tree : ndarray, optional
        Search tree: ``(E, 2, 2)`` edges (world x, y of both ends) or ``(K, 3)``
        expanded poses.
    spawn : bool
        Also spawn a Rerun viewer and stream to it (not tested).
    recording_id : str, optional
        Default: derived from the plan's content (same plan -> same id).

    Raises
    ------
    ValueError
        Malformed plan dict or tree, or neither ``path`` nor ``spawn``.
    """
    geo = plan_geometry(plan, library, footprints)
    rid = recording_id or _recording_id(
        "plan", map.source, map.shape, geo.start.tolist(), geo.goal.tolist(), geo.primitive_ids,
        plan.get("planner"), round(geo.length_m, 9))
    name = f"arcnav plan {Path(map.source).name}"
    rec = _new_stream(rid, name)
    _open_sinks(rec, path, spawn, _plan_blueprint(map))
    try:
        rec.send_recording_name(name)
        _log_map(rec, map)
        _log_plan(rec, geo, library, plan, tree)
    finally:
        _close(rec)
