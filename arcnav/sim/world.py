"""The true world as static MuJoCo geometry: obstacles of a map, walls at its edge, rough ground.

:func:`obstacle_shapes` turns a :class:`~arcnav.maps.model.Map` into
:class:`StaticShape` values (world metres, z up, the floor at z = 0):

* raster maps (ROS, Moving AI): the occupied cells merged into boxes
  (maximal row runs, then runs of equal columns stacked);
* vector maps (arcnav YAML, GeoJSON): each obstacle polygon as a box when it
  is a rectangle, a cylinder when it is a circle (the readers' buffered
  circles: every vertex at the same distance from the centroid), otherwise
  split into convex pieces (constrained Delaunay triangles merged while the
  union stays convex, Hertel-Mehlhorn) extruded as convex mesh prisms, so a
  concave polygon or one with holes stays exactly its shape;
* the map's edge closed by four walls outside the bounds (the planner treats
  outside as blocked; a robot touching them has hit an obstacle).

:func:`height_field` draws the seeded rough ground of a terrain preset.
Pure functions of their inputs (no MuJoCo here).
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import MultiPolygon, Polygon

from arcnav.maps.model import Map
from arcnav.sim.physics import HeightField

__all__ = ["StaticShape", "obstacle_shapes", "wall_shapes", "merge_cells", "convex_pieces", "height_field",
           "HeightFieldData"]

RASTER_FORMATS = ("ros", "movingai")


@dataclass(frozen=True)
class StaticShape:
    """One static obstacle geom (world frame, metres, the floor at z = 0).

    ``kind`` ``box`` (``size`` = half extents x, y, z; ``yaw_rad`` about z),
    ``cylinder`` (``size`` = radius, half height) or ``prism`` (``vertices``:
    the convex footprint ``(K, 2)`` counter-clockwise, extruded from 0 to
    ``height``). ``centre`` is the footprint's centre / centroid.
    """

    kind: str
    centre: tuple[float, float]
    size: tuple[float, ...]
    yaw_rad: float = 0.0
    vertices: tuple[tuple[float, float], ...] = ()
    height_m: float = 0.0
    label: str = ""

    def footprint(self) -> Polygon:
        """The shape's 2-D footprint (for checks and drawings)."""
        cx, cy = self.centre
        if self.kind == "box":
            hx, hy = self.size[0], self.size[1]
            c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
            pts = [(cx + c * x - s * y, cy + s * x + c * y) for x, y in ((-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy))]
            return Polygon(pts)
        if self.kind == "cylinder":
            return shapely.Point(cx, cy).buffer(self.size[0], quad_segs=32)
        return Polygon(self.vertices)


def merge_cells(occupied: NDArray[np.bool_]) -> list[tuple[int, int, int, int]]:
    """Cover the true cells of a grid with disjoint rectangles ``(row0, col0, rows, cols)``.

    Each row is split into maximal runs; a run continues the rectangle above it
    when it spans exactly the same columns. Exact (the union is the set of true
    cells), and few rectangles for maps made of walls and blocks.
    """
    occ = np.asarray(occupied, dtype=bool)
    h, w = occ.shape
    open_rects: dict[tuple[int, int], list[int]] = {}   # (col0, cols) -> [row0, rows]
    out: list[tuple[int, int, int, int]] = []
    for r in range(h):
        row = occ[r]
        runs: list[tuple[int, int]] = []
        if row.any():
            d = np.diff(np.concatenate([[0], row.astype(np.int8), [0]]))
            starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
            runs = [(int(s), int(e - s)) for s, e in zip(starts, ends, strict=True)]
        now: dict[tuple[int, int], list[int]] = {}
        for run in runs:
            if run in open_rects:
                rect = open_rects.pop(run)
                rect[1] += 1
                now[run] = rect
            else:
                now[run] = [r, 1]
        for (c0, n), (r0, rows) in open_rects.items():
            out.append((r0, c0, rows, n))
        open_rects = now
    for (c0, n), (r0, rows) in open_rects.items():
        out.append((r0, c0, rows, n))
    out.sort()
    return out


def _is_convex(poly: Polygon, tol: float = 1e-9) -> bool:
    return poly.convex_hull.area - poly.area <= tol * max(1.0, poly.area)


def convex_pieces(poly: Polygon) -> list[Polygon]:
    """Split a polygon (holes allowed) into convex pieces whose union is the polygon.

    Constrained Delaunay triangles (shapely/GEOS), merged greedily across shared
    edges while the merged piece stays convex (Hertel-Mehlhorn: at most four
    times the minimum number of convex pieces).
    """
    if _is_convex(poly) and not poly.interiors:
        return [poly]
    tris = [t for t in shapely.get_parts(shapely.constrained_delaunay_triangles(poly)) if t.area > 1e-12]
    pieces: list[Polygon] = list(tris)
    merged = True
    while merged:
        merged = False
        for i in range(len(pieces)):
            for j in range(i + 1, len(pieces)):
                a, b = pieces[i], pieces[j]
                shared = a.boundary.intersection(b.boundary)
                if shared.length <= 1e-9:
                    continue
                u = shapely.union(a, b)
                if isinstance(u, Polygon) and not u.interiors and _is_convex(u):
                    pieces[i] = shapely.normalize(shapely.simplify(u, 0.0))
                    del pieces[j]
                    merged = True
                    break
            if merged:
                break
    return pieces


def _ccw(coords: NDArray[np.float64]) -> NDArray[np.float64]:
    x, y = coords[:, 0], coords[:, 1]
    area2 = float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
    return coords if area2 > 0 else coords[::-1]


def _rectangle(poly: Polygon) -> tuple[tuple[float, float], tuple[float, float], float] | None:
    """``(centre, (half_len, half_wid), yaw)`` when ``poly`` is a rectangle, else None."""
    if poly.interiors:
        return None
    simple = shapely.simplify(poly, 1e-9)
    coords = np.asarray(simple.exterior.coords)[:-1]
    if len(coords) != 4:
        return None
    rect = simple.minimum_rotated_rectangle
    if abs(rect.area - simple.area) > 1e-6 * max(simple.area, 1e-9):
        return None
    e1, e2 = coords[1] - coords[0], coords[2] - coords[1]
    c = coords.mean(axis=0)
    return (float(c[0]), float(c[1])), (0.5 * float(np.hypot(*e1)), 0.5 * float(np.hypot(*e2))), float(math.atan2(e1[1], e1[0]))


def _circle(poly: Polygon) -> tuple[tuple[float, float], float] | None:
    """``(centre, radius)`` when ``poly`` is a buffered circle (>= 16 vertices equidistant from the centroid)."""
    if poly.interiors:
        return None
    coords = np.asarray(poly.exterior.coords)[:-1]
    if len(coords) < 16:
        return None
    c = np.asarray(poly.centroid.coords[0])
    r = np.hypot(*(coords - c).T)
    if r.max() - r.min() > 1e-3 * r.mean():
        return None
    return (float(c[0]), float(c[1])), float(r.mean())


def _polygons(geom: Any) -> list[Polygon]:
    if geom is None or getattr(geom, "is_empty", True):
        return []
    if isinstance(geom, Polygon):
        return [geom]
    if isinstance(geom, MultiPolygon):
        return list(geom.geoms)
    return [g for g in shapely.get_parts(geom) if isinstance(g, Polygon)]


def obstacle_shapes(world: Map, height_m: float) -> list[StaticShape]:
    """The static obstacles of a map (module doc), ``height_m`` tall, without the edge walls."""
    out: list[StaticShape] = []
    hz = 0.5 * float(height_m)
    if world.format in RASTER_FORMATS:
        res = world.resolution_m
        x0, y0 = world.origin_xy_m
        for r0, c0, rows, cols in merge_cells(world.occupied):
            out.append(StaticShape("box", (x0 + (c0 + 0.5 * cols) * res, y0 + (r0 + 0.5 * rows) * res),
                                   (0.5 * cols * res, 0.5 * rows * res, hz), label=f"cells r{r0} c{c0}"))
        return out
    for k, poly in enumerate(_polygons(world.obstacles)):
        rect = _rectangle(poly)
        if rect is not None:
            c, (hx, hy), yaw = rect
            out.append(StaticShape("box", c, (hx, hy, hz), yaw_rad=yaw, label=f"obstacle {k}"))
            continue
        circ = _circle(poly)
        if circ is not None:
            out.append(StaticShape("cylinder", circ[0], (circ[1], hz), label=f"obstacle {k}"))
            continue
        for j, piece in enumerate(convex_pieces(poly)):
            coords = _ccw(np.asarray(shapely.simplify(piece, 1e-9).exterior.coords)[:-1])
            cen = piece.centroid
            out.append(StaticShape("prism", (float(cen.x), float(cen.y)), (), vertices=tuple(map(tuple, coords.tolist())),
                                   height_m=float(height_m), label=f"obstacle {k} piece {j}"))
    return out


def wall_shapes(world: Map, height_m: float, thickness_m: float, piece_m: float = 1.0) -> list[StaticShape]:
    """Walls just outside the map's bounds (the planner's 'outside is blocked'), in pieces of at most
    ``piece_m`` so that MuJoCo's broad phase can discard the far ones (one 30 m box overlaps everything)."""
    xmin, ymin, xmax, ymax = world.bounds
    t, hz = float(thickness_m), 0.5 * float(height_m)
    out: list[StaticShape] = []

    def run(label: str, a: float, b: float, fixed: float, along_x: bool) -> None:
        n = max(1, int(math.ceil((b - a) / piece_m)))
        edges = np.linspace(a, b, n + 1)
        for k, (lo, hi) in enumerate(itertools.pairwise(edges)):
            c, h = 0.5 * (lo + hi), 0.5 * (hi - lo)
            if along_x:
                out.append(StaticShape("box", (float(c), fixed), (float(h), 0.5 * t, hz), label=f"edge {label} {k}"))
            else:
                out.append(StaticShape("box", (fixed, float(c)), (0.5 * t, float(h), hz), label=f"edge {label} {k}"))

    run("south", xmin - t, xmax + t, ymin - 0.5 * t, True)
    run("north", xmin - t, xmax + t, ymax + 0.5 * t, True)
    run("west", ymin, ymax, xmin - 0.5 * t, False)
    run("east", ymin, ymax, xmax + 0.5 * t, False)
    return out


@dataclass(frozen=True)
class HeightFieldData:
    """A height grid ``heights_m (rows, cols)`` (row 0 at ``y0``), centred at ``centre``, cell ``cell_m``."""

    heights_m: NDArray[np.float64]
    centre: tuple[float, float]
    cell_m: float

    @property
    def half_size(self) -> tuple[float, float]:
        rows, cols = self.heights_m.shape
        return 0.5 * (cols - 1) * self.cell_m, 0.5 * (rows - 1) * self.cell_m

    def height_at(self, xy: NDArray[np.float64]) -> NDArray[np.float64]:
        """Bilinear height at world points ``(..., 2)`` (clamped at the edge)."""
        p = np.asarray(xy, dtype=float)
        rows, cols = self.heights_m.shape
        hx, hy = self.half_size
        u = np.clip((p[..., 0] - self.centre[0] + hx) / self.cell_m, 0, cols - 1.000001)
        v = np.clip((p[..., 1] - self.centre[1] + hy) / self.cell_m, 0, rows - 1.000001)
        i, j = np.floor(v).astype(int), np.floor(u).astype(int)
        fv, fu = v - i, u - j
        z = self.heights_m
        return ((1 - fv) * ((1 - fu) * z[i, j] + fu * z[i, j + 1]) + fv * ((1 - fu) * z[i + 1, j] + fu * z[i + 1, j + 1]))


def height_field(spec: HeightField, bounds: tuple[float, float, float, float], rng: np.random.Generator,
                 margin_m: float = 1.0) -> HeightFieldData:
    """Seeded Gaussian rough ground over ``bounds`` (+ ``margin_m``): rms ``spec.rms_height_m``, zero mean,
    autocorrelation ``exp(-d^2 / (2 l^2))`` with ``l = spec.correlation_length_m`` (white noise filtered by a
    Gaussian in Fourier space)."""
    xmin, ymin, xmax, ymax = bounds
    xmin, ymin, xmax, ymax = xmin - margin_m, ymin - margin_m, xmax + margin_m, ymax + margin_m
    cell = spec.cell_m
    cols = int(math.ceil((xmax - xmin) / cell)) + 1
    rows = int(math.ceil((ymax - ymin) / cell)) + 1
    noise = rng.standard_normal((rows, cols))
    ky = np.fft.fftfreq(rows, d=cell)[:, None]
    kx = np.fft.rfftfreq(cols, d=cell)[None, :]
    s = spec.correlation_length_m / math.sqrt(2.0)   # white noise * Gaussian kernel of sd s: correlation exp(-d^2 / (4 s^2))
    filt = np.exp(-2.0 * (math.pi * s) ** 2 * (kx**2 + ky**2))
    z = np.fft.irfft2(np.fft.rfft2(noise) * filt, s=(rows, cols))
    z -= z.mean()
    sd = float(z.std())
    z = z * (spec.rms_height_m / sd) if sd > 0 else z
    centre = (xmin + 0.5 * (cols - 1) * cell, ymin + 0.5 * (rows - 1) * cell)
    z.setflags(write=False)
    return HeightFieldData(heights_m=z, centre=centre, cell_m=cell)
