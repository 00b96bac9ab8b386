"""A small PNG picture of a plan on its map (matplotlib, Agg; for the documentation and reports).

:func:`plan_figure` builds the figure (no pyplot, no global state);
:func:`render_plan_png` draws it and writes a palette PNG (typically a few
tens of kB). The map is drawn with ``imshow(origin="lower")`` over the map's
world bounds, so ``Map.occupied`` row 0 (the bottom row) is at the bottom and
the axes are world metres.
"""
from __future__ import annotations

import logging
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection, PolyCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Patch, Wedge
from PIL import Image

from arcnav.goal_tolerance import any_heading, tolerance_text
from arcnav.maps.model import Map
from arcnav.primitives.library import PrimitiveLibrary
from arcnav.viz import palette as pal
from arcnav.viz.plan_geometry import geometry_rings, plan_geometry

__all__ = ["plan_figure", "render_plan_png", "occupancy_display", "view_box", "BACKWARD_DASHES", "ZOOM_SHARE"]

log = logging.getLogger(__name__)

#: Grey levels (0 black .. 1 white) of free, occupied and unknown cells.
FREE_GREY, OCCUPIED_GREY, UNKNOWN_GREY = 1.0, 0.2, 0.65
#: Colours in the palette PNG (enough for the antialiased lines).
PNG_COLORS = 256

_C_OBST = pal.hex_color(pal.OBSTACLE)
_C_PATH = pal.hex_color(pal.PATH)
_C_FOOT = pal.hex_color(pal.FOOTPRINT)
_C_START = pal.hex_color(pal.START)
_C_GOAL = pal.hex_color(pal.GOAL)
#: The dash pattern (in line widths) of a cycle walked backward: the robot is blind walking backward.
BACKWARD_DASHES = (0.0, (2.4, 1.4))
_C_TURN = {sense: pal.hex_color(c) for sense, c in (("ccw", pal.TURN_CCW), ("cw", pal.TURN_CW),
                                                     ("straight", pal.TURN_STRAIGHT))}


def occupancy_display(map: Map) -> np.ndarray:
    """``(H, W)`` grey levels in ``[0, 1]``, row 0 = ``Map.occupied`` row 0 (bottom)."""
    img = np.full(map.shape, FREE_GREY)
    img[map.occupied] = OCCUPIED_GREY
    img[map.unknown] = UNKNOWN_GREY
    return img


def _arrow(ax: Any, pose: np.ndarray, length_m: float, color: str) -> None:
    tip = (pose[0] + length_m * np.cos(pose[2]), pose[1] + length_m * np.sin(pose[2]))
    ax.annotate("", xy=tip, xytext=(pose[0], pose[1]), zorder=6,
                arrowprops=dict(arrowstyle="-|>", color=color, lw=2.0, mutation_scale=14, shrinkA=0, shrinkB=0))
    ax.plot([pose[0]], [pose[1]], "o", color=color, ms=4, zorder=6)


#: Zoom in when what the plan covers (with its margin) spans at most this share of the map in both axes.
ZOOM_SHARE = 0.6


def view_box(bounds: tuple[float, float, float, float], points: np.ndarray, margin_m: float) -> tuple[float, float, float, float]:
    """The part of the map the picture shows: the box of ``points`` (m) grown by ``margin_m`` and squared up
    to the figure's shape, clipped to ``bounds``; the whole map unless that box is at most :data:`ZOOM_SHARE` of
    it in both axes (a plan across a small part of a large SLAM map would be a thin line on a dark page)."""
    xmin, ymin, xmax, ymax = (float(v) for v in bounds)
    P = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(P) == 0:
        return xmin, ymin, xmax, ymax
    x0, y0 = P.min(axis=0) - margin_m
    x1, y1 = P.max(axis=0) + margin_m
    side = max(x1 - x0, y1 - y0)   # a square view: the figure is nearly square and the aspect equal
    cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    x0, x1, y0, y1 = cx - side / 2, cx + side / 2, cy - side / 2, cy + side / 2
    if side > ZOOM_SHARE * (xmax - xmin) or side > ZOOM_SHARE * (ymax - ymin):
        return xmin, ymin, xmax, ymax
    # slide the square inside the map rather than cut it
    dx = max(0.0, xmin - x0) - max(0.0, x1 - xmax)
    dy = max(0.0, ymin - y0) - max(0.0, y1 - ymax)
    return x0 + dx, y0 + dy, x1 + dx, y1 + dy


def plan_figure(
    map: Map,
    plan: Mapping[str, Any],
    library: PrimitiveLibrary,
    footprints: Mapping[str, Any] | None = None,
    dpi: int = 100,
    size_in: tuple[float, float] = (7.0, 6.0),
    failure: Mapping[str, Any] | None = None,
) -> Figure:
    """The plan picture as a matplotlib :class:`~matplotlib.figure.Figure` (Agg canvas attached).

    Occupancy (grey), obstacle outlines, the body footprint at each cycle
    start (light; the swept footprint of the step's primitive when
    ``footprints`` maps primitive ids to shapely polygons in the start body
    frame, else the bulk rectangle), the path drawn as its cycles' arcs coloured
    by turn sense (:mod:`arcnav.viz.palette`), dashed where the cycle walks
    backward (:data:`BACKWARD_DASHES`), with a dot at each cycle start, start
    and goal arrows, the goal tolerance circle and (unless any heading is
    accepted) its heading wedge about the goal arrow; axes in metres, title
    with the cycle count, the distance travelled (when the plan has
    ``travelled_m``), the body's path length and the backward cycles. The one
    axes is ``fig.axes[0]``. On a map much larger than the plan the view zooms
    to the plan (:func:`view_box`; the title says so).

    ``failure`` (for a query that has no plan: a ``plan`` with no steps, its
    ``path`` the start): ``{"reason": str, "gap": (x, y, width_m) or None}``; the
    title says "no plan", the reason goes under it, and the corridor's narrowest
    gap, when known, is ringed.
    """
    geo = plan_geometry(plan, library, footprints)
    fig = Figure(figsize=size_in, dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    xmin, ymin, xmax, ymax = map.bounds
    ax.imshow(occupancy_display(map), cmap="gray", vmin=0.0, vmax=1.0, origin="lower",
              extent=(xmin, xmax, ymin, ymax), interpolation="antialiased", zorder=0)
    rings = geometry_rings(map.obstacles)
    if rings:
        ax.add_collection(LineCollection(rings, colors=_C_OBST, linewidths=0.8, zorder=2))
    foot = [r for rs in geo.start_footprints for r in rs]
    if foot:
        ax.add_collection(PolyCollection(foot, facecolors=_C_FOOT, edgecolors="none", alpha=0.08, zorder=3))
    # The path drawn as its arcs, by turn sense (arcnav.viz.palette), dark dots where cycles meet.
    ax.plot(geo.path[:, 0], geo.path[:, 1], "-", color=_C_PATH, lw=0.6, zorder=4)
    senses = [pal.turn_sense(a, d, t) for a, d, t in zip(geo.a3_deg, geo.directions, geo.turn_rad, strict=True)]
    if geo.n_steps:
        back = [d == "backward" for d in geo.directions]
        ax.add_collection(LineCollection(list(geo.arcs), colors=[_C_TURN[t] for t in senses], linewidths=2.2,
                                         linestyles=[BACKWARD_DASHES if b else "solid" for b in back],
                                         capstyle="butt", zorder=4.5))
        ax.plot(geo.step_starts[:, 0], geo.step_starts[:, 1], "o", color=_C_PATH, ms=2.0, zorder=4.6)
    pts = [geo.path[:, :2], geo.start[None, :2], geo.goal[None, :2]]
    gap = failure.get("gap") if failure else None
    if gap is not None:
        pts.append(np.array([[gap[0], gap[1]]]))
    margin = max(2.0, 2.0 * library.body_length_m, geo.goal_tol_xy_m + 1.0)
    vx0, vy0, vx1, vy1 = view_box(map.bounds, np.concatenate(pts), margin)
    zoomed = (vx0, vy0, vx1, vy1) != (xmin, ymin, xmax, ymax)
    arrow_m = max(0.6 * library.body_length_m, 0.03 * max(vx1 - vx0, vy1 - vy0))
    _arrow(ax, geo.start, arrow_m, _C_START)
    _arrow(ax, geo.goal, arrow_m, _C_GOAL)
    if geo.goal_tol_xy_m > 0:
        ax.add_patch(Circle((geo.goal[0], geo.goal[1]), geo.goal_tol_xy_m, fill=False, ec=_C_GOAL, lw=1.0,
                            ls="--", zorder=5))
    free_heading = any_heading(geo.goal_tol_theta_rad)
    if not free_heading:  # the headings the goal accepts: a wedge about the goal arrow, reaching past the circle
        th, tol = np.degrees(geo.goal[2]), np.degrees(geo.goal_tol_theta_rad)
        ax.add_patch(Wedge((geo.goal[0], geo.goal[1]), max(geo.goal_tol_xy_m, 0.0) + 0.6 * arrow_m, th - tol, th + tol,
                           fc=_C_GOAL, ec=_C_GOAL, alpha=0.2, lw=0.8, zorder=5))
    if gap is not None:
        ring = max(0.5 * float(gap[2]), 0.02 * max(vx1 - vx0, vy1 - vy0))
        ax.add_patch(Circle((gap[0], gap[1]), ring, fill=False, ec=_C_GOAL, lw=2.0, zorder=6))
        ax.annotate(f"narrowest gap {float(gap[2]):.2f} m", (gap[0], gap[1]), xytext=(0, -16), textcoords="offset points",
                    ha="center", color=_C_GOAL, fontsize=8, zorder=7,
                    bbox=dict(boxstyle="round,pad=0.2", fc="white", ec="none", alpha=0.8))
    ax.set_xlim(vx0, vx1)
    ax.set_ylim(vy0, vy1)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    name = Path(str(plan.get("map") or map.source)).name
    n_back = sum(1 for d in geo.directions if d == "backward")
    walk = f"travelled {float(plan['travelled_m']):.2f} m, body path" if plan.get("travelled_m") is not None else "body path"
    back_txt = f", {n_back} backward" if n_back else ""
    zoom_txt = (f"\nview: {vx1 - vx0:.0f} x {vy1 - vy0:.0f} m of the map's {xmax - xmin:.0f} x {ymax - ymin:.0f} m"
                if zoomed else "")
    if failure is not None:
        import textwrap  # noqa: PLC0415

        reason = textwrap.shorten(str(failure.get("reason", "")), 520, placeholder=" ...")
        ax.set_title(f"{name}: no plan ({plan.get('planner', 'plan')}){zoom_txt}\n" + textwrap.fill(reason, 100),
                     fontsize=7, loc="left")
    else:
        ax.set_title(f"{name}: {geo.cycles} cycles{back_txt}, {walk} {geo.length_m:.2f} m "
                     f"({plan.get('planner', 'plan')}){zoom_txt}", fontsize=10)
    tol_txt = tolerance_text(geo.goal_tol_xy_m, geo.goal_tol_theta_rad)
    handles = [
        Patch(facecolor=str(OCCUPIED_GREY), edgecolor=_C_OBST, label="obstacle"),
        *[Line2D([], [], color=_C_TURN[t], lw=2.2, label=f"cycle: {name}") for t, name in
          (("ccw", "CCW"), ("cw", "CW"), ("straight", "straight")) if t in senses],
        *([Line2D([], [], color=_C_PATH, lw=2.2, ls=BACKWARD_DASHES, label=f"walked backward ({n_back} cycles)")]
          if n_back else []),
        *([Line2D([], [], color=_C_PATH, lw=0, marker="o", ms=2.5, label="cycle start"),
           Patch(facecolor=_C_FOOT, edgecolor="none", alpha=0.3, label="body at cycle start")] if geo.n_steps else []),
        Line2D([], [], color=_C_START, lw=2.0, marker=">", label="start"),
        Line2D([], [], color=_C_GOAL, lw=2.0, marker=">", label="goal"),
        Line2D([], [], color=_C_GOAL, lw=1.0, ls="--", label=f"goal tolerance {tol_txt}"),
        *([] if free_heading else [Patch(facecolor=_C_GOAL, edgecolor=_C_GOAL, alpha=0.2, label="goal headings accepted")]),
    ]
    if map.unknown.any():
        handles.insert(1, Patch(facecolor=str(UNKNOWN_GREY), edgecolor="none", label="unknown"))
    # Below the axes: the legend never hides part of the map.
    fig.legend(handles=handles, loc="outside lower center", ncols=3, fontsize=7, frameon=False)
    return fig


def render_plan_png(
    out_path: str | Path,
    map: Map,
    plan: Mapping[str, Any],
    library: PrimitiveLibrary,
    footprints: Mapping[str, Any] | None = None,
    dpi: int = 100,
    size_in: tuple[float, float] = (7.0, 6.0),
    failure: Mapping[str, Any] | None = None,
) -> Path:
    """Write the plan picture (:func:`plan_figure`) as a palette PNG; return its path.

    The image is exactly ``size_in x dpi`` pixels (no tight cropping) and is
    quantised to ``PNG_COLORS`` colours, which keeps it small (well under
    150 kB at the default size).
    """
    fig = plan_figure(map, plan, library, footprints, dpi=dpi, size_in=size_in, failure=failure)
    canvas = fig.canvas
    assert isinstance(canvas, FigureCanvasAgg)  # plan_figure draws on the Agg canvas
    canvas.draw()
    rgb = np.asarray(canvas.buffer_rgba())[..., :3]
    img = Image.fromarray(np.ascontiguousarray(rgb)).quantize(colors=PNG_COLORS, method=Image.Quantize.MEDIANCUT)
    out = Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    img.save(out, format="PNG", optimize=True)
    log.info("wrote %s (%d x %d px, %d bytes)", out, img.width, img.height, out.stat().st_size)
    return out
