"""Draw a :class:`~arcnav.maps.model.Map` to a PNG with matplotlib (no pyplot state).

Free cells white, occupied cells black, unknown cells grey (blocked) or pale
yellow (read with unknown treated as free), obstacle outlines in blue, the
default scenario's start (green) and goal (red) as heading arrows with the
goal tolerance circle, axes in metres.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray

__all__ = ["map_image", "draw_map", "save_map_png"]

FREE_RGB = (1.0, 1.0, 1.0)
OCCUPIED_RGB = (0.1, 0.1, 0.1)
UNKNOWN_BLOCKED_RGB = (0.62, 0.62, 0.62)
UNKNOWN_FREE_RGB = (1.0, 0.95, 0.75)


def map_image(map_: Any) -> NDArray[np.float64]:
    """``(H, W, 3)`` RGB image of the raster (row 0 at the bottom, as the map)."""
    h, w = map_.shape
    img = np.empty((h, w, 3), dtype=float)
    img[:] = FREE_RGB
    img[map_.occupied] = OCCUPIED_RGB
    unk = map_.unknown
    img[unk & map_.occupied] = UNKNOWN_BLOCKED_RGB
    img[unk & ~map_.occupied] = UNKNOWN_FREE_RGB
    return img


def _rings(geom: Any) -> list[NDArray[np.float64]]:
    out: list[NDArray[np.float64]] = []
    for poly in shapely.get_parts(geom):
        if shapely.get_type_id(poly) != 3 or poly.is_empty:
            continue
        out.append(np.asarray(poly.exterior.coords))
        out.extend(np.asarray(r.coords) for r in poly.interiors)
    return out


def draw_map(ax: Any, map_: Any, n_scenarios: int = 1, outlines: bool = True) -> None:
    """Draw ``map_`` on a matplotlib Axes (raster, outlines, scenarios)."""
    from matplotlib.collections import LineCollection  # noqa: PLC0415
    from matplotlib.patches import Circle  # noqa: PLC0415

    xmin, ymin, xmax, ymax = map_.bounds
    ax.imshow(map_image(map_), origin="lower", extent=(xmin, xmax, ymin, ymax), interpolation="nearest", zorder=0)
    if outlines and not map_.obstacles.is_empty:
        ax.add_collection(LineCollection(_rings(map_.obstacles), colors="tab:blue", linewidths=0.6, zorder=2))
    size = max(xmax - xmin, ymax - ymin)
    arrow = 0.05 * size
    for k, s in enumerate(map_.scenarios[: max(0, n_scenarios)]):
        for pose, colour, label in ((s.start, "tab:green", "start"), (s.goal, "tab:red", "goal")):
            x, y, th = pose
            ax.annotate(
                "",
                xy=(x + arrow * math.cos(th), y + arrow * math.sin(th)),
                xytext=(x, y),
                arrowprops={"arrowstyle": "-|>", "color": colour, "lw": 2.0},
                zorder=4,
            )
            ax.plot([x], [y], "o", color=colour, ms=5, zorder=5, label=label if k == 0 else None)
        ax.add_patch(Circle(s.goal[:2], s.goal_tol_xy_m, fill=False, ec="tab:red", lw=1.0, ls="--", zorder=3))
    ax.set_xlim(xmin, xmax)
    ax.set_ylim(ymin, ymax)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    if map_.scenarios and n_scenarios > 0:
        ax.legend(loc="best", fontsize="small", framealpha=0.8)


def save_map_png(map_: Any, path: str | Path, n_scenarios: int = 1, dpi: int = 150) -> None:
    """Write the map drawing to ``path`` (PNG)."""
    from matplotlib.figure import Figure  # noqa: PLC0415

    xmin, ymin, xmax, ymax = map_.bounds
    aspect = (ymax - ymin) / (xmax - xmin)
    width_in = 8.0 if aspect <= 1.25 else max(3.0, 8.0 / aspect * 1.25)
    fig = Figure(figsize=(width_in, min(12.0, max(3.0, width_in * aspect + 0.8))), dpi=dpi)
    ax = fig.add_subplot(1, 1, 1)
    draw_map(ax, map_, n_scenarios=n_scenarios)
    name = Path(map_.source).name
    h, w = map_.shape
    ax.set_title(f"{name} ({map_.format}, {w} x {h} cells at {map_.resolution_m:g} m)", fontsize="medium")
    fig.tight_layout()
    fig.savefig(str(path), format="png")
