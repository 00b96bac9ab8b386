"""Rerun recordings of maps and plans (``arcnav plan --rrd``; :func:`log_map_recording` for a map alone).

Every call builds its own :class:`rerun.RecordingStream` (never the global
one), writes it to an ``.rrd`` file and/or spawns a viewer, and closes it.
Streams, the blueprint, the map and the start/goal entities come from
:mod:`arcnav.viz.rerun_common` (application ids ``arcnav_map`` and
``arcnav_plan``); colours from :mod:`arcnav.viz.palette`.

Entity tree (world metres, y up)::

    world                      static Transform3D scale (1, -1, 1) (see rerun_common)
    world/map/occupancy        static Image (row 0 = bottom row of Map.occupied)
                               + Transform3D translation = origin, scale = resolution
    world/map/obstacles        static LineStrips2D, obstacle outlines
    world/map/bounds           static LineStrips2D, the raster's outer edge
    world/plan/start, goal     static Arrows2D
    world/plan/goal_tolerance  static LineStrips2D: circle of radius goal_tolerance.xy_m
                               (+ two rays at the heading tolerance when it is below pi)
    world/plan/labels          static Points2D: the "start" and "goal" labels behind the arrows
    world/plan/path            static LineStrips2D, the whole path (thin, under the arcs)
    world/plan/arcs            static LineStrips2D, one strip per cycle's primitive arc,
                               coloured by turn sense (palette.turn_color)
    world/plan/backward        static LineStrips2D: white dashes over the arcs of the cycles walked
                               backward (only when there are some)
    world/plan/cycle_starts    static Points2D, the poses where cycles meet
    world/search/tree          static LineStrips2D (edges) or Points2D (expanded poses)
    world/robot/footprint      timeline cycle (+ time): body footprint of each cycle
    world/robot/pose           timeline cycle (+ time): Arrows2D at each cycle start
    world/robot/body           timeline time only: bulk rectangle at every path pose
    metrics/a3_deg, metrics/heading_deg   timeline cycle (+ time): Scalars, one plot each
    legend (static TextDocument); TextLog log/summary, log/plan (at cycle 0), log/steps (cycle)

Timelines: ``cycle`` (sequence: gait cycle index k, step k starts at k; the
default) and ``time`` (duration: cycle index x the library's ``period_s``;
path poses in between get fractional cycle indices).
"""
from __future__ import annotations

import logging
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr

from arcnav import se2
from arcnav.goal_tolerance import tolerance_text
from arcnav.maps.model import Map
from arcnav.planning.plan import backward_note
from arcnav.primitives.library import PrimitiveLibrary
from arcnav.viz import palette as pal
from arcnav.viz import rerun_common as rc
from arcnav.viz.plan_geometry import PlanGeometry, plan_geometry, rectangle_ring
from arcnav.viz.rerun_common import WORLD_FLIP_SCALE, DrawOrder, Plot, Radius, occupancy_image

__all__ = [
    "APP_ID",
    "WORLD_FLIP_SCALE",
    "FREE_U8",
    "OCCUPIED_U8",
    "UNKNOWN_U8",
    "PLAN_PLOTS",
    "occupancy_image",
    "log_map_recording",
    "log_plan_recording",
    "log_plan_arcs",
]

log = logging.getLogger(__name__)

#: Application id of plan recordings.
APP_ID = rc.APP_IDS["plan"]
FREE_U8, OCCUPIED_U8, UNKNOWN_U8 = pal.FREE_U8, pal.OCCUPIED_U8, pal.UNKNOWN_U8
#: Above this many search-tree edges/poses, a regular subsample is logged.
MAX_TREE_ITEMS = 300_000
#: The time-series views of a plan recording (one unit each).
PLAN_PLOTS = (
    Plot("A3 per cycle (deg)", ("/metrics/a3_deg",)),
    Plot("heading at cycle start (deg)", ("/metrics/heading_deg",)),
)


# -- helpers ---------------------------------------------------------------

def log_plan_arcs(rec: rr.RecordingStream, base: str, geo: PlanGeometry, static: bool = True) -> None:
    """A plan's path drawn as its arcs under ``base`` (``path``, ``arcs``, ``backward``, ``cycle_starts``).

    The arcs are thick and coloured by turn sense, the path a thin dark line
    under them (visible only where an arc is missing), the cycles walked
    backward carry white dashes over their arc (``backward``, an entity of its
    own, so it can be toggled), and small dark dots mark the poses where cycles
    meet, so that two cycles of one sense stay apart.
    With ``static=False`` the entities are logged at the stream's current time
    (a run's plan in force).
    """
    rec.log(f"{base}/path", rr.LineStrips2D([geo.path[:, :2]], colors=pal.PATH, radii=Radius.HAIR,
                                            draw_order=DrawOrder.PATH), static=static)
    if geo.n_steps:
        rec.log(f"{base}/arcs",
                rr.LineStrips2D(list(geo.arcs), colors=[pal.turn_color(a, d, t) for a, d, t in zip(geo.a3_deg, geo.directions,
                                                                                                   geo.turn_rad, strict=True)],
                                radii=Radius.ARC,
                                labels=[f"{k}: {pid}" for k, pid in enumerate(geo.primitive_ids)],
                                show_labels=False, draw_order=DrawOrder.ARCS), static=static)
        back = [arc for arc, d in zip(geo.arcs, geo.directions, strict=True) if d == "backward"]
        if back:
            # about four dashes per cycle
            dash_m = max(float(np.median([np.hypot(*np.diff(a, axis=0).T).sum() for a in back])) / 6.5, 1e-3)
            dashes = rc.dashed_rings(back, dash_m, 0.6 * dash_m)
            rec.log(f"{base}/backward", rr.LineStrips2D(dashes, colors=pal.BACKWARD, radii=Radius.LINE,
                                                        draw_order=DrawOrder.ARCS + 0.25), static=static)
        elif not static:
            rec.log(f"{base}/backward", rr.Clear(recursive=False))
        ticks = np.vstack([geo.step_starts[:, :2], geo.step_ends[-1:, :2]])
        rec.log(f"{base}/cycle_starts", rr.Points2D(ticks, colors=pal.CYCLE_TICK, radii=Radius.DOT,
                                                    draw_order=DrawOrder.ARCS + 0.5), static=static)
    elif not static:
        rec.log(f"{base}/arcs", rr.Clear(recursive=False))
        rec.log(f"{base}/backward", rr.Clear(recursive=False))
        rec.log(f"{base}/cycle_starts", rr.Clear(recursive=False))


def _map_legend(map: Map) -> str:
    return (f"**Map** `{Path(map.source).name}`: {rc.map_summary(map)}\n\n"
            "- light grey: free, black: occupied, mid grey: unknown cells\n"
            "- dark red outlines: obstacles; grey frame: the map's bounds\n")


def _plan_legend(map: Map, geo: PlanGeometry, plan: Mapping[str, Any], period_s: float) -> str:
    tol = tolerance_text(geo.goal_tol_xy_m, geo.goal_tol_theta_rad)
    n_back = sum(1 for d in geo.directions if d == "backward")
    walk = f"travelled {float(plan['travelled_m']):.2f} m, " if plan.get("travelled_m") is not None else ""
    note = backward_note(geo.cycles, n_back)
    return (
        f"**Plan** on `{Path(map.source).name}`: {geo.cycles} cycles, {walk}body path {geo.length_m:.2f} m "
        f"({plan.get('status', '?')}, {plan.get('planner', '?')})\n\n"
        + (f"**Note**: {note}\n\n" if note else "") +
        "- one arc per gait cycle: **orange** CCW, **purple** CW, **green** straight; dots where cycles meet\n"
        "- **white dashes** over an arc: a cycle walked backward (`world/plan/backward`)\n"
        "- **blue**: the body over the cycle at the time cursor, and its start pose\n"
        f"- **black** / **red** arrows: start / goal; red circle (and rays): goal tolerance ({tol})\n"
        "- dark red outlines: obstacles; mid grey cells: unknown\n\n"
        f"`cycle`: one step per gait cycle (opens paused; play runs {rc.PLAYBACK_FPS:g} cycles/s); "
        f"`time`: cycle x {period_s:g} s, the body moving along the path.\n"
    )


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
        rec.log("world/search/tree", rr.LineStrips2D(t, colors=pal.TREE, radii=Radius.HAIR, draw_order=DrawOrder.TREE),
                static=True)
    else:
        rec.log("world/search/tree", rr.Points2D(t[:, :2], colors=pal.TREE, radii=Radius.LINE,
                                                 draw_order=DrawOrder.TREE), static=True)


def _log_plan(rec: rr.RecordingStream, geo: PlanGeometry, library: PrimitiveLibrary,
              plan: Mapping[str, Any], tree: Any) -> None:
    arrow_m = rc.ARROW_BODY_FRACTION * library.body_length_m
    rc.log_endpoints(rec, geo.start, geo.goal, geo.goal_tol_xy_m, geo.goal_tol_theta_rad, library.body_length_m)
    log_plan_arcs(rec, "world/plan", geo)
    if tree is not None:
        _log_tree(rec, tree)

    rc.log_series(rec, "metrics/a3_deg", "A3 (deg)", pal.SERIES_A3, step="after")
    rc.log_series(rec, "metrics/heading_deg", "heading at cycle start (deg, unwrapped)", pal.SERIES_HEADING)
    summary = (f"{plan.get('status', '?')} by {plan.get('planner', '?')}: {geo.cycles} cycles, "
               f"{geo.length_m:.2f} m, planning {float(plan.get('planning_time_s', float('nan'))):.3f} s, "
               f"{plan.get('expansions', '?')} expansions; library {plan.get('library', '?')}")
    rec.log("log/plan", rr.TextLog(summary, level=rr.TextLogLevel.INFO))  # at cycle 0 (see rc.log_map)

    # Per-cycle data as columns (one row per cycle; fast for long plans). Styles
    # are static components; the per-cycle rows carry only the data.
    n = geo.n_steps
    period_s = library.period_s
    k_all = np.arange(n + 1)
    cycle_idx = [rr.TimeColumn("cycle", sequence=k_all[:n]), rr.TimeColumn("time", duration=k_all[:n] * period_s)]
    if n:
        rec.log("world/robot/footprint", rr.LineStrips2D.from_fields(colors=pal.FOOTPRINT, radii=Radius.LINE,
                                                                     draw_order=DrawOrder.FOOTPRINT), static=True)
        strips = [r for rings in geo.footprints for r in rings]
        rec.send_columns("world/robot/footprint", indexes=cycle_idx,
                         columns=rr.LineStrips2D.columns(strips=strips).partition(
                             [len(rings) for rings in geo.footprints]))
        rec.send_columns("metrics/a3_deg", indexes=cycle_idx, columns=rr.Scalars.columns(scalars=geo.a3_deg))
        rec.send_columns("metrics/heading_deg", indexes=cycle_idx,
                         columns=rr.Scalars.columns(scalars=np.degrees(np.unwrap(geo.step_starts[:, 2]))))
        rec.send_columns("log/steps", indexes=cycle_idx, columns=rr.TextLog.columns(
            text=[f"cycle {k}: {pid}, A3 {a3:+.2f} deg {d} ({pal.turn_sense(a3, d, t)})"
                  for k, (pid, a3, d, t) in enumerate(zip(geo.primitive_ids, geo.a3_deg, geo.directions, geo.turn_rad,
                                                          strict=True))],
            level=[rr.TextLogLevel.DEBUG] * n))
    # The pose arrow at every cycle start, and the end pose closing the last cycle.
    ends = geo.step_ends[-1:] if n else geo.path[-1:]
    poses = np.vstack([geo.step_starts, ends])
    rec.log("world/robot/pose", rr.Arrows2D.from_fields(colors=pal.BODY_PLAN, radii=Radius.ARROW,
                                                        draw_order=DrawOrder.ESTIMATE), static=True)
    o, v = rc.arrow_vectors(poses, arrow_m)
    rec.send_columns(
        "world/robot/pose",
        indexes=[rr.TimeColumn("cycle", sequence=k_all), rr.TimeColumn("time", duration=k_all * period_s)],
        columns=rr.Arrows2D.columns(origins=o, vectors=v),
    )

    # Smooth playback on `time` only: the bulk rectangle at every path pose.
    body = rectangle_ring(library.body_length_m, library.body_width_m)
    rects = se2.apply(geo.path[:, None, :], body[None, :, :])  # (P, 5, 2)
    rec.log("world/robot/body", rr.LineStrips2D.from_fields(colors=pal.BODY_PLAN, radii=Radius.LINE,
                                                            draw_order=DrawOrder.BODY), static=True)
    rec.send_columns(
        "world/robot/body",
        indexes=[rr.TimeColumn("time", duration=geo.path_cycle * period_s)],
        columns=rr.LineStrips2D.columns(strips=rects),  # type: ignore[arg-type]  # (P, 5, 2) arrays: rerun takes them, its hints omit them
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
    rid = recording_id or rc.recording_id("map", map.source, map.shape, map.resolution_m, map.origin_xy_m,
                                          int(map.occupied.sum()))
    name = f"arcnav map {Path(map.source).name}"
    rec = rc.new_stream("map", rid)
    rc.open_sinks(rec, path, spawn, rc.blueprint("map", map, f"map {Path(map.source).name} (world, y up)"))
    try:
        rec.send_recording_name(name)
        rc.log_map(rec, map)
        rc.log_legend(rec, _map_legend(map))
    finally:
        rc.close_stream(rec)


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
    rid = recording_id or rc.recording_id(
        "plan", map.source, map.shape, geo.start.tolist(), geo.goal.tolist(), geo.primitive_ids,
        plan.get("planner"), round(geo.length_m, 9))
    name = f"arcnav plan {Path(map.source).name}"
    rec = rc.new_stream("plan", rid)
    heading: Any = np.degrees(np.unwrap(geo.step_starts[:, 2])) if geo.n_steps else []
    plots = (Plot(PLAN_PLOTS[0].name, PLAN_PLOTS[0].entities, rc.padded_range(list(geo.a3_deg) + [0.0], 5.0)),
             Plot(PLAN_PLOTS[1].name, PLAN_PLOTS[1].entities, rc.padded_range(heading, 10.0)))
    rc.open_sinks(rec, path, spawn, rc.blueprint("plan", map, f"plan on {Path(map.source).name} (world, y up)", plots))
    try:
        rec.send_recording_name(name)
        rec.set_time("cycle", sequence=0)
        rec.set_time("time", duration=0.0)
        rc.log_map(rec, map, static_summary=False)
        _log_plan(rec, geo, library, plan, tree)
        rc.log_legend(rec, _plan_legend(map, geo, plan, library.period_s))
    finally:
        rc.close_stream(rec)
