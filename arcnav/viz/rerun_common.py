"""What every arcnav Rerun recording shares: streams, sinks, the blueprint, the map, start and goal.

The one home of the parts :mod:`arcnav.viz.rerun_log` (maps, plans) and
:mod:`arcnav.viz.run_rerun` (runs) both use. Colours come from
:mod:`arcnav.viz.palette`.

**Application ids.** Each kind of recording has its own application id
(:data:`APP_IDS`: ``arcnav_map``, ``arcnav_plan``, ``arcnav_run``). The Rerun
viewer keeps one blueprint per application id, so a run streamed into a
viewer that shows a plan opens in the run's layout, not the plan's. Each
recording also sends its blueprint as the *active* one.

**Frames.** World metres under ``world``, with one static
``Transform3D(scale=[1, -1, 1])`` on ``world``: Rerun's 2D view draws +y
downwards (image convention) and ignores ViewCoordinates, so the flip makes
the map appear with y up in the ``Spatial2DView`` whose origin is ``/``.
Image pixel ``(col, row)`` covers ``[col, col + 1) x [row, row + 1)`` in the
image entity's frame, so scaling by ``resolution_m`` and translating by
``origin_xy_m`` puts ``Map.occupied[row, col]`` (row 0 at the bottom) exactly
on its cell.

**Blueprint** (:func:`blueprint`). The 2D view of the world on the left; on
the right one time-series view per unit (:class:`Plot`: every series of a plot
has the same unit, read from its entity name's suffix, ``_deg`` or ``_m``)
above the legend and the text log (tabs). The time panel opens on the
``cycle`` timeline, paused, playing :data:`PLAYBACK_FPS` cycles a second when
started; plots show the whole timeline, not a window about the cursor.

**Timelines.** ``cycle`` (sequence) in every recording with time; plans also
have ``time`` (cycle index x the library's ``period_s``), runs ``replan``.
"""
from __future__ import annotations

import hashlib
import uuid
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
from numpy.typing import NDArray

from arcnav.maps.model import Map
from arcnav.viz import palette as pal
from arcnav.viz.plan_geometry import circle_ring, geometry_rings

__all__ = [
    "APP_IDS", "WORLD_FLIP_SCALE", "PLAYBACK_FPS", "DEFAULT_TIMELINE", "ARROW_BODY_FRACTION",
    "ENDPOINT_BODY_FRACTION",
    "DrawOrder", "Radius", "Plot", "unit_of", "padded_range",
    "occupancy_image", "recording_id", "new_stream", "open_sinks", "close_stream", "blueprint",
    "log_map", "log_endpoints", "goal_tolerance_strips", "log_legend", "log_series",
    "arrow_vectors", "dashed_rings",
]

#: Application id of each kind of recording.
APP_IDS = {"map": "arcnav_map", "plan": "arcnav_plan", "run": "arcnav_run"}
#: Scale logged on ``world`` so that the 2D view shows y up.
WORLD_FLIP_SCALE = (1.0, -1.0, 1.0)
#: The timeline the viewer opens on.
DEFAULT_TIMELINE = "cycle"
#: Cycles per second when the user presses play on the ``cycle`` timeline.
PLAYBACK_FPS = 2.0
#: Length of pose arrows as a fraction of the body length (short: they lie on the arcs).
ARROW_BODY_FRACTION = 0.4
#: Length of the start and goal arrows as a fraction of the body length.
ENDPOINT_BODY_FRACTION = 0.6


class DrawOrder:
    """Draw order of each layer in the 2D view (higher is drawn on top)."""

    IMAGE = -10.0
    TREE = 2.0
    HIDDEN = 8.0
    OBSTACLE = 10.0
    PAST_PLAN = 12.0
    FOOTPRINT = 13.0  # under the arcs: the turn sense stays readable where the body is
    PATH = 14.0
    ARCS = 15.0
    DISC = 20.0
    TRACE = 22.0
    BODY = 24.0
    TRUE_POSE = 27.0
    ESTIMATE = 26.0
    OBSERVED = 28.0
    CONTACT = 30.0
    ENDPOINTS = 32.0
    LABEL = 40.0


class Radius:
    """Line widths and point sizes in screen points (constant at any zoom)."""

    HAIR = rr.Radius.ui_points(0.5)
    THIN = rr.Radius.ui_points(0.75)
    LINE = rr.Radius.ui_points(1.0)
    ARC = rr.Radius.ui_points(2.5)
    THICK = rr.Radius.ui_points(2.0)
    ARROW = rr.Radius.ui_points(2.5)
    #: Start and goal arrows: thinner than the arcs they lie on, so the arc's colour shows on both sides.
    ENDPOINT = rr.Radius.ui_points(1.25)
    DOT = rr.Radius.ui_points(2.0)
    POINT = rr.Radius.ui_points(3.0)
    CONTACT = rr.Radius.ui_points(4.5)


def unit_of(entity: str) -> str:
    """The unit of a time-series entity from its name's suffix (``metrics/a3_deg`` -> ``deg``)."""
    leaf = entity.rstrip("/").rsplit("/", 1)[-1]
    if "_" not in leaf:
        raise ValueError(f"time-series entity {entity!r} has no unit suffix (_m, _deg, ...)")
    return leaf.rsplit("_", 1)[1]


@dataclass(frozen=True)
class Plot:
    """One time-series view: a title and the scalar entities it shows (all of one unit).

    Raises
    ------
    ValueError
        When the entities' unit suffixes differ.
    """

    name: str
    entities: tuple[str, ...]
    #: Fixed y range ``(low, high)``; default: the viewer fits the data.
    y_range: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        units = {unit_of(e) for e in self.entities}
        if len(units) != 1:
            raise ValueError(f"plot {self.name!r} mixes units {sorted(units)}")

    @property
    def unit(self) -> str:
        return unit_of(self.entities[0])


# -- streams -----------------------------------------------------------------------

def occupancy_image(map: Map) -> NDArray[np.uint8]:
    """The greyscale ``(H, W)`` image logged for ``map``: row 0 = ``Map.occupied`` row 0 (bottom)."""
    img = np.full(map.shape, pal.FREE_U8, dtype=np.uint8)
    img[map.occupied] = pal.OCCUPIED_U8
    img[map.unknown] = pal.UNKNOWN_U8
    return img


def recording_id(*parts: Any) -> str:
    """A deterministic recording id from the content (same input -> same id)."""
    h = hashlib.sha256(repr(parts).encode("utf-8")).hexdigest()
    return str(uuid.uuid5(uuid.NAMESPACE_URL, "arcnav:" + h))


def new_stream(kind: str, rec_id: str) -> rr.RecordingStream:
    """A fresh recording stream of ``kind`` (``map``, ``plan``, ``run``), reproducible (no clocks).

    ``send_properties=False``: the default properties carry the wall-clock
    start time, which would make two recordings of the same content differ.
    """
    rec = rr.RecordingStream(APP_IDS[kind], recording_id=rec_id, send_properties=False)
    rec.set_log_time_enabled(False)
    rec.set_log_tick_enabled(False)
    return rec


def open_sinks(rec: rr.RecordingStream, path: str | Path | None, spawn: bool, bp: rrb.Blueprint) -> None:
    """Write ``rec`` to ``path`` and/or a spawned viewer, with ``bp`` as its active and default blueprint."""
    if path is None and not spawn:
        raise ValueError("give a path for the .rrd file, or spawn=True")
    if path is not None:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
    if spawn:
        rec.spawn(connect=path is None)
        if path is not None:
            rec.set_sinks(rr.FileSink(str(path)), rr.GrpcSink())
    else:
        rec.save(str(path))
    rec.send_blueprint(bp, make_active=True, make_default=True)


def close_stream(rec: rr.RecordingStream) -> None:
    rec.flush()
    rec.disconnect()


# -- the blueprint -------------------------------------------------------------------

def _spatial_view(map: Map, name: str) -> rrb.Spatial2DView:
    xmin, ymin, xmax, ymax = map.bounds
    pad = 0.02 * max(xmax - xmin, ymax - ymin)
    # The view's frame is "/": y is flipped there (see the module doc).
    bounds = rrb.VisualBounds2D(x_range=[xmin - pad, xmax + pad], y_range=[-ymax - pad, -ymin + pad])
    return rrb.Spatial2DView(origin="/", contents="/world/**", name=name, visual_bounds=bounds,
                             background=(45, 45, 48, 255))


def _whole_timeline() -> list[rrb.VisibleTimeRange]:
    inf = rrb.TimeRangeBoundary.infinite()
    return [rrb.VisibleTimeRange(t, start=inf, end=inf) for t in ("cycle", "time", "replan")]


def _plot_view(plot: Plot) -> rrb.TimeSeriesView:
    many = len(plot.entities) > 1
    return rrb.TimeSeriesView(
        origin="/", contents=list(plot.entities), name=plot.name,
        plot_legend=rrb.PlotLegend(rrb.Corner2D.LeftTop, visible=many),
        time_ranges=_whole_timeline(),
        axis_y=rrb.ScalarAxis(range=plot.y_range) if plot.y_range is not None else None,
    )


def padded_range(values: Any, step: float, pad: float = 0.1) -> tuple[float, float] | None:
    """A y range about ``values`` padded by ``pad`` of their span and rounded out to ``step`` (None if no finite value)."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if not len(v):
        return None
    lo, hi = float(v.min()), float(v.max())
    span = max(hi - lo, step)
    return (float(np.floor((lo - pad * span) / step) * step), float(np.ceil((hi + pad * span) / step) * step))


def _log_view(kind: str) -> rrb.TextLogView:
    """The text log: cycle, level (WARN: contacts and replans) and message; no entity-path column eating the width."""
    enc = rrb.encodings
    timelines = [] if kind == "map" else [enc.TimelineColumn(DEFAULT_TIMELINE)] + (
        [enc.TimelineColumn("time", visible=False)] if kind == "plan" else [])
    return rrb.TextLogView(origin="/log", name="log", columns=rrb.TextLogColumns(
        timeline_columns=timelines,
        text_log_columns=[enc.TextLogColumn(enc.TextLogColumnKind.EntityPath, visible=False),
                          enc.TextLogColumn(enc.TextLogColumnKind.LogLevel),
                          enc.TextLogColumn(enc.TextLogColumnKind.Body)]))


def blueprint(kind: str, map: Map, title: str, plots: Sequence[Plot] = ()) -> rrb.Blueprint:
    """The layout of a recording of ``kind`` (module doc): one builder for maps, plans and runs."""
    side: list[Any] = [_plot_view(p) for p in plots]
    side.append(rrb.Tabs(rrb.TextDocumentView(origin="/legend", name="how to read"),
                         _log_view(kind), active_tab=0))
    shares = [2.0] * len(plots) + [3.0 if plots else 1.0]
    return rrb.Blueprint(
        rrb.Horizontal(_spatial_view(map, title), rrb.Vertical(*side, row_shares=shares), column_shares=[2.4, 1.0]),
        rrb.TimePanel(timeline=DEFAULT_TIMELINE if kind != "map" else None, play_state="paused", fps=PLAYBACK_FPS,
                      state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        auto_views=False,
    )


# -- shared entities --------------------------------------------------------------------

def map_summary(map: Map) -> str:
    h, w = map.shape
    xmin, ymin, xmax, ymax = map.bounds
    return (f"map {map.source} ({map.format}): {w} x {h} cells at {map.resolution_m:g} m, "
            f"x [{xmin:g}, {xmax:g}] y [{ymin:g}, {ymax:g}] m, occupied {100 * map.occupied_fraction:.1f} %")


def log_map(rec: rr.RecordingStream, map: Map, static_summary: bool = True) -> None:
    """Static map entities: the world flip, occupancy image, obstacle outlines, bounds; and the summary
    line ``log/summary``, static or (``static_summary=False``) at the stream's current time: the text
    log view shows no static rows, so recordings with a ``cycle`` timeline log it at cycle 0."""
    rec.log("world", rr.Transform3D(scale=WORLD_FLIP_SCALE), static=True)
    x0, y0 = map.origin_xy_m
    res = map.resolution_m
    rec.log(
        "world/map/occupancy",
        rr.Image(occupancy_image(map), color_model="L", draw_order=DrawOrder.IMAGE),
        rr.Transform3D(translation=[x0, y0, 0.0], scale=[res, res, 1.0]),
        static=True,
    )
    rings = geometry_rings(map.obstacles)
    if rings:
        rec.log("world/map/obstacles",
                rr.LineStrips2D(rings, colors=pal.OBSTACLE, radii=Radius.LINE, draw_order=DrawOrder.OBSTACLE),
                static=True)
    xmin, ymin, xmax, ymax = map.bounds
    edge = np.array([[xmin, ymin], [xmax, ymin], [xmax, ymax], [xmin, ymax], [xmin, ymin]])
    rec.log("world/map/bounds", rr.LineStrips2D([edge], colors=pal.BOUNDS, radii=Radius.THIN,
                                                draw_order=DrawOrder.OBSTACLE), static=True)
    rec.log("log/summary", rr.TextLog(map_summary(map), level=rr.TextLogLevel.INFO), static=static_summary)


def arrow_vectors(poses: Any, length_m: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Origins ``(N, 2)`` and vectors ``(N, 2)`` of ``length_m`` arrows along the headings of ``poses`` ``(N, 3)``."""
    p = np.atleast_2d(np.asarray(poses, dtype=float))
    return p[:, :2], length_m * np.c_[np.cos(p[:, 2]), np.sin(p[:, 2])]


def goal_tolerance_strips(goal: Any, tol_xy_m: float, tol_theta_rad: float,
                          ray_m: float) -> list[NDArray[np.float64]]:
    """The goal tolerance as strips: the circle of ``tol_xy_m`` about the goal, and (when the heading
    tolerance is below pi) the two rays at ``goal theta +/- tol_theta_rad`` of length ``ray_m``."""
    g = np.asarray(goal, dtype=float)
    out: list[NDArray[np.float64]] = []
    if tol_xy_m > 0:
        out.append(circle_ring(g[:2], tol_xy_m, n=129))
    if tol_theta_rad < np.pi:
        for s in (-1.0, 1.0):
            a = g[2] + s * tol_theta_rad
            out.append(np.array([g[:2], g[:2] + ray_m * np.array([np.cos(a), np.sin(a)])]))
    return out


def log_endpoints(rec: rr.RecordingStream, start: Any, goal: Any, tol_xy_m: float, tol_theta_rad: float,
                  body_length_m: float) -> None:
    """Static start and goal arrows, the goal tolerance, and their labels (below the poses, not over the arrows).

    The goal arrow is thick (nothing lies under it); the start arrow is thin,
    so the first arc's colour shows on both sides of it. The heading
    tolerance rays are thin and reach past the circle, so the arrow between
    them stays the goal's heading.
    """
    s, g = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    arrow_m = ENDPOINT_BODY_FRACTION * body_length_m
    for name, pose, col, radius in (("start", s, pal.START, Radius.ENDPOINT), ("goal", g, pal.GOAL, Radius.ARROW)):
        o, v = arrow_vectors(pose, arrow_m)
        rec.log(f"world/plan/{name}", rr.Arrows2D(origins=o, vectors=v, colors=col, radii=radius,
                                                 draw_order=DrawOrder.ENDPOINTS), static=True)
    strips = goal_tolerance_strips(g, tol_xy_m, tol_theta_rad, max(tol_xy_m, 0.0) + 0.6 * arrow_m)
    if strips:
        rec.log("world/plan/goal_tolerance",
                rr.LineStrips2D(strips, colors=pal.GOAL_TOLERANCE, radii=Radius.THIN, draw_order=DrawOrder.ENDPOINTS),
                static=True)
    # Labels below each pose (under the tolerance circle for the goal), so they hide neither arrow.
    drop = 0.35 * arrow_m
    pts = [s[:2] - [0.0, drop], g[:2] - [0.0, max(tol_xy_m, 0.0) + drop]]
    rec.log("world/plan/labels", rr.Points2D(pts, labels=["start", "goal"], colors=pal.LABEL, radii=Radius.HAIR,
                                             show_labels=True, draw_order=DrawOrder.LABEL), static=True)


def log_series(rec: rr.RecordingStream, entity: str, name: str, color: pal.RGBA, width: float = 1.5,
               step: str | None = None) -> None:
    """The static style of one named, coloured time series.

    ``step``: ``"after"`` holds each value until the next (a plan's cycle k
    spans [k, k + 1)), ``"before"`` draws it back to the previous one (a run's
    cycle k spans (k - 1, k]); default: straight lines between the values.
    """
    unit_of(entity)  # every series entity names its unit
    mode = {None: rr.components.InterpolationMode.Linear, "after": rr.components.InterpolationMode.StepAfter,
            "before": rr.components.InterpolationMode.StepBefore}[step]
    rec.log(entity, rr.SeriesLines(names=name, colors=color, widths=width, interpolation_mode=mode), static=True)


def log_legend(rec: rr.RecordingStream, markdown: str) -> None:
    """The static "how to read" text shown beside the log."""
    rec.log("legend", rr.TextDocument(markdown, media_type=rr.MediaType.MARKDOWN), static=True)


def dashed_rings(rings: Sequence[NDArray[np.float64]], dash_m: float, gap_m: float) -> list[NDArray[np.float64]]:
    """The rings cut into dashes of ``dash_m`` with gaps of ``gap_m`` (for outlines of things not yet known)."""
    out: list[NDArray[np.float64]] = []
    period = dash_m + gap_m
    for r in rings:
        r = np.asarray(r, dtype=float)
        seg = np.hypot(*np.diff(r, axis=0).T)
        s = np.r_[0.0, np.cumsum(seg)]
        total = float(s[-1])
        if total <= 0:
            continue
        for a in np.arange(0.0, total, period):
            b = min(a + dash_m, total)
            t = np.r_[a, s[(s > a) & (s < b)], b]
            out.append(np.c_[np.interp(t, s, r[:, 0]), np.interp(t, s, r[:, 1])])
    return out
