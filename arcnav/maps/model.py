"""The :class:`Map` every reader returns, and the :class:`Scenario` a map may carry.

Frames and grids (read this once, it holds everywhere in arcnav):

* World frame: metres, x right/east, y up/north, REP-103.
* ``occupied`` is a boolean raster ``(H, W)`` whose **row 0 is the bottom row**
  (smallest y), column 0 the left column (smallest x). Cell ``(row, col)``
  covers ``[x0 + col res, x0 + (col + 1) res) x [y0 + row res, y0 + (row + 1) res)``
  with ``(x0, y0) = origin_xy_m``: its centre is at
  ``(x0 + (col + 0.5) res, y0 + (row + 0.5) res)``. Image files store the top
  row first; readers flip them.
* ``unknown`` marks cells whose state the source did not know (ROS trinary
  maps); they are already counted as ``occupied`` unless the reader was told to
  treat unknown as free.
* ``obstacles`` is the obstacle geometry in world metres as a shapely geometry
  (exact polygons for vector maps; merged cell boxes for raster maps), empty
  when there are none. Bounds outside the map count as blocked for planning.

Limits every reader enforces before it allocates a grid (:func:`check_grid`), so that a wrong
number is one line naming the file, never a hang or an allocation failure: a cell of
:data:`~arcnav.fields.MIN_RESOLUTION_M` to :data:`~arcnav.fields.MAX_RESOLUTION_M` (1 mm to 100 m),
at most :data:`MAX_GRID_CELLS` cells (25 M: 5000 x 5000, a 250 m square at 5 cm; the planner's
distance field and checker hold a few float copies of it), and the whole map (and every
coordinate a file gives) within :data:`MAX_COORDINATE_M` (1000 km) of the origin: a local metric
frame, not geographic coordinates.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from arcnav.errors import InputError
from arcnav.goal_tolerance import DEFAULT_TOL_THETA_RAD, DEFAULT_TOL_XY_M

__all__ = ["Scenario", "Map", "MAX_GRID_CELLS", "MAX_COORDINATE_M", "check_grid", "check_extent"]

#: Most cells of a map's raster (every format; the module doc).
MAX_GRID_CELLS = 25_000_000
#: Largest |x| or |y| (m) of a map's extent and of any coordinate in a map file (the module doc).
MAX_COORDINATE_M = 1.0e6


def check_extent(source: str, bounds: tuple[float, float, float, float], what: str = "the map") -> None:
    """InputError unless ``bounds`` ``(xmin, ymin, xmax, ymax)`` lie within +/- :data:`MAX_COORDINATE_M`."""
    lim = MAX_COORDINATE_M
    if not all(math.isfinite(v) and -lim <= v <= lim for v in bounds):
        xmin, ymin, xmax, ymax = bounds
        raise InputError(source, f"{what} spans x [{xmin:g}, {xmax:g}], y [{ymin:g}, {ymax:g}] m: beyond the "
                                 f"+/-{lim:g} m a local metric map may reach (check the resolution, origin and size)")


def check_grid(source: str, shape: tuple[int, int], resolution_m: float, origin_xy_m: tuple[float, float]) -> None:
    """InputError unless a raster of ``shape`` ``(H, W)`` cells of ``resolution_m`` with its lower-left corner at
    ``origin_xy_m`` has at most :data:`MAX_GRID_CELLS` cells and lies within :func:`check_extent`'s bounds.

    Readers call it before they allocate the raster (the module doc's limits).
    """
    h, w = int(shape[0]), int(shape[1])
    if h * w > MAX_GRID_CELLS:
        raise InputError(source, f"the raster would be {w} x {h} cells at {resolution_m:g} m per cell, more than "
                                 f"{MAX_GRID_CELLS} (use a coarser resolution or a smaller map)")
    x0, y0 = float(origin_xy_m[0]), float(origin_xy_m[1])
    check_extent(source, (x0, y0, x0 + w * resolution_m, y0 + h * resolution_m))


@dataclass(frozen=True)
class Scenario:
    """A planning query: start and goal poses ``[x, y, theta]`` (m, rad) and tolerance."""

    start: tuple[float, float, float]
    goal: tuple[float, float, float]
    goal_tol_xy_m: float = DEFAULT_TOL_XY_M              # default: Nav2's goal checker (arcnav.goal_tolerance)
    goal_tol_theta_rad: float = DEFAULT_TOL_THETA_RAD    # a goal pose means a pose; pi: any heading
    name: str = ""
    extra: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", tuple(float(v) for v in self.start))
        object.__setattr__(self, "goal", tuple(float(v) for v in self.goal))
        if len(self.start) != 3 or len(self.goal) != 3:
            raise ValueError("start and goal must be [x, y, theta]")
        if self.goal_tol_xy_m <= 0 or self.goal_tol_theta_rad <= 0:
            raise ValueError("goal tolerances must be positive")
        object.__setattr__(self, "extra", MappingProxyType(dict(self.extra)))


@dataclass(frozen=True)
class Map:
    """An occupancy map in world metres (see the module docstring for frames).

    Attributes
    ----------
    source : str
        The file it was read from (for messages).
    format : str
        ``"ros"``, ``"movingai"``, ``"geojson"`` or ``"arcnav"``.
    resolution_m : float
        Cell size of ``occupied`` (m per cell).
    origin_xy_m : tuple[float, float]
        World position of the lower-left corner of cell ``(0, 0)``.
    occupied : ndarray of bool, shape (H, W), read-only
        Row 0 at the bottom.
    unknown : ndarray of bool, shape (H, W), read-only
    obstacles : shapely geometry
        Obstacles in world coordinates (Polygon / MultiPolygon / empty).
    scenarios : tuple of Scenario
        Queries shipped with the map (the first is the default).
    meta : mapping
        Reader-specific facts (thresholds, mode, image path, ...).
    """

    source: str
    format: str
    resolution_m: float
    origin_xy_m: tuple[float, float]
    occupied: NDArray[np.bool_]
    unknown: NDArray[np.bool_]
    obstacles: Any
    scenarios: tuple[Scenario, ...] = ()
    meta: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))

    def __post_init__(self) -> None:
        occ = np.array(self.occupied, dtype=bool, copy=True)
        unk = np.array(self.unknown, dtype=bool, copy=True)
        if occ.ndim != 2 or occ.shape != unk.shape:
            raise ValueError(f"occupied/unknown must be equal 2-D shapes, got {occ.shape} and {unk.shape}")
        if not (self.resolution_m > 0):
            raise ValueError(f"resolution_m must be positive, got {self.resolution_m}")
        occ.setflags(write=False)
        unk.setflags(write=False)
        object.__setattr__(self, "occupied", occ)
        object.__setattr__(self, "unknown", unk)
        object.__setattr__(self, "origin_xy_m", (float(self.origin_xy_m[0]), float(self.origin_xy_m[1])))
        object.__setattr__(self, "scenarios", tuple(self.scenarios))
        object.__setattr__(self, "meta", MappingProxyType(dict(self.meta)))

    # -- geometry ---------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int]:
        """``(H, W)`` in cells."""
        h, w = self.occupied.shape
        return int(h), int(w)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """``(xmin, ymin, xmax, ymax)`` of the raster in world metres."""
        h, w = self.shape
        x0, y0 = self.origin_xy_m
        return (x0, y0, x0 + w * self.resolution_m, y0 + h * self.resolution_m)

    @property
    def occupied_fraction(self) -> float:
        return float(self.occupied.mean()) if self.occupied.size else 0.0

    @property
    def scenario(self) -> Scenario | None:
        return self.scenarios[0] if self.scenarios else None

    def world_to_cell(self, xy: Any) -> NDArray[np.int64]:
        """``(..., 2)`` world points -> ``(..., 2)`` integer ``(row, col)`` (may be out of range)."""
        p = np.asarray(xy, dtype=float)
        x0, y0 = self.origin_xy_m
        col = np.floor((p[..., 0] - x0) / self.resolution_m).astype(np.int64)
        row = np.floor((p[..., 1] - y0) / self.resolution_m).astype(np.int64)
        return np.stack([row, col], axis=-1)

    def cell_center(self, row: Any, col: Any) -> NDArray[np.float64]:
        """World ``(x, y)`` of the centre of cell(s) ``(row, col)``."""
        x0, y0 = self.origin_xy_m
        r = np.asarray(row, dtype=float)
        c = np.asarray(col, dtype=float)
        return np.stack([x0 + (c + 0.5) * self.resolution_m, y0 + (r + 0.5) * self.resolution_m], axis=-1)

    def in_bounds(self, xy: Any) -> NDArray[np.bool_]:
        p = np.asarray(xy, dtype=float)
        xmin, ymin, xmax, ymax = self.bounds
        return (p[..., 0] >= xmin) & (p[..., 0] < xmax) & (p[..., 1] >= ymin) & (p[..., 1] < ymax)

    def is_occupied(self, xy: Any) -> NDArray[np.bool_]:
        """Occupancy at world points; outside the map counts as occupied."""
        rc = self.world_to_cell(xy)
        h, w = self.shape
        inside = (rc[..., 0] >= 0) & (rc[..., 0] < h) & (rc[..., 1] >= 0) & (rc[..., 1] < w)
        out = np.ones(rc.shape[:-1], dtype=bool)
        out[inside] = self.occupied[rc[..., 0][inside], rc[..., 1][inside]]
        return out
