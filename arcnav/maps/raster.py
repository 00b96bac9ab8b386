"""Between rasters and geometry: merged cell boxes, conservative rasterisation.

Both directions are vectorised (numpy + shapely 2 array functions); no Python
loop runs per cell. Rasters follow :mod:`arcnav.maps.model`: row 0 is the
bottom row, cell ``(row, col)`` covers
``[x0 + col res, x0 + (col + 1) res) x [y0 + row res, y0 + (row + 1) res)``.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray

__all__ = ["cell_boxes", "cells_to_geometry", "rasterize", "as_multipolygon", "grid_shape"]

#: Tolerance of :func:`rasterize`, in cells: a polygon that only touches a
#: cell along its edge (as a grid-aligned box does with its neighbours), to
#: within ``1e-9 * res``, does not occupy it.
EDGE_TOLERANCE = 1e-9


def as_multipolygon(geom: Any) -> shapely.MultiPolygon:
    """The polygonal parts of ``geom`` as one MultiPolygon (empty if none)."""
    if geom is None or shapely.is_empty(geom):
        return shapely.MultiPolygon()
    parts = shapely.get_parts(geom)
    polys: list[Any] = []
    for part in parts:
        kind = shapely.get_type_id(part)
        if kind == 3:  # Polygon
            if not part.is_empty:
                polys.append(part)
        elif kind in (6, 7):  # MultiPolygon / GeometryCollection
            polys.extend(as_multipolygon(part).geoms)
    return shapely.MultiPolygon(polys)


def cell_boxes(mask: NDArray[np.bool_]) -> NDArray[np.int64]:
    """Cover the True cells of ``mask`` with disjoint boxes.

    Horizontal runs of each row are merged with identical runs of the rows
    above them.

    Parameters
    ----------
    mask : ndarray of bool, shape (H, W)

    Returns
    -------
    ndarray of int, shape (N, 4)
        ``[col0, row0, col1, row1]`` per box, half-open (cells
        ``col0 <= c < col1``, ``row0 <= r < row1``).
    """
    m = np.asarray(mask, dtype=bool)
    if m.ndim != 2:
        raise ValueError(f"mask must be 2-D, got shape {m.shape}")
    h, w = m.shape
    padded = np.zeros((h, w + 2), dtype=np.int8)
    padded[:, 1:-1] = m
    step = np.diff(padded, axis=1)
    rows, c0 = np.nonzero(step == 1)
    _, c1 = np.nonzero(step == -1)  # same row-major order: run k starts at c0[k], ends at c1[k]
    if rows.size == 0:
        return np.zeros((0, 4), dtype=np.int64)
    order = np.lexsort((rows, c1, c0))
    r, a, b = rows[order], c0[order], c1[order]
    new = np.ones(r.size, dtype=bool)
    new[1:] = ~((a[1:] == a[:-1]) & (b[1:] == b[:-1]) & (r[1:] == r[:-1] + 1))
    first = np.flatnonzero(new)
    last_row = np.maximum.reduceat(r, first)
    return np.stack([a[first], r[first], b[first], last_row + 1], axis=1).astype(np.int64)


def cells_to_geometry(
    mask: NDArray[np.bool_], origin_xy_m: tuple[float, float], resolution_m: float
) -> shapely.MultiPolygon:
    """The union of the True cells of ``mask`` as a valid MultiPolygon in metres.

    About 0.2 s for the 1674 x 1006 Nav2 warehouse map (2 k merged boxes).
    """
    boxes = cell_boxes(mask)
    if boxes.shape[0] == 0:
        return shapely.MultiPolygon()
    x0, y0 = origin_xy_m
    res = float(resolution_m)
    polys = shapely.box(x0 + boxes[:, 0] * res, y0 + boxes[:, 1] * res, x0 + boxes[:, 2] * res, y0 + boxes[:, 3] * res)
    return as_multipolygon(shapely.union_all(polys))


def grid_shape(extent_m: float, resolution_m: float) -> int:
    """Cells needed to cover ``extent_m`` (a whole number if it nearly is one)."""
    n = extent_m / resolution_m
    return max(1, int(round(n)) if abs(n - round(n)) < 1e-6 else int(math.ceil(n)))


def _edges(polys: NDArray[Any]) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """All ring edges of ``polys``: ``(E, 4)`` ``[x1, y1, x2, y2]`` and the polygon index of each."""
    rings, ring_poly = shapely.get_rings(polys, return_index=True)
    coords, ring_idx = shapely.get_coordinates(rings, return_index=True)
    same = ring_idx[:-1] == ring_idx[1:]
    seg = np.concatenate([coords[:-1], coords[1:]], axis=1)[same]
    return seg, ring_poly[ring_idx[:-1][same]]


def _group_ranges(lo: NDArray[np.int64], n: NDArray[np.int64]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """For groups ``g`` with ``n[g]`` members: (group index, lo[g] + 0..n[g]-1) per member."""
    g = np.repeat(np.arange(n.size), n)
    start = np.cumsum(n) - n
    return g, lo[g] + (np.arange(g.size) - start[g])


def rasterize(
    geom: Any,
    origin_xy_m: tuple[float, float],
    resolution_m: float,
    shape: tuple[int, int],
) -> NDArray[np.bool_]:
    """Conservative raster of a polygonal geometry.

    A cell is True when the geometry overlaps it with positive area; a
    polygon that only touches a cell along its edge or at a corner (within
    ``EDGE_TOLERANCE`` cells) does not occupy it. Every point of the
    geometry's interior therefore lies in a True cell.

    Computed without any per-cell geometry: a cell overlaps a polygon iff
    the polygon's boundary passes through the cell's interior (cells found by
    walking each edge across the grid lines) or the cell's centre is inside
    the polygon (a scanline fill along the row centres, even-odd per polygon).

    Parameters
    ----------
    geom : shapely geometry
        Polygons in world metres (other parts are ignored); they may overlap.
    origin_xy_m : (float, float)
        World position of the lower-left corner of cell (0, 0).
    resolution_m : float
        Cell size.
    shape : (int, int)
        ``(H, W)`` of the output.

    Returns
    -------
    ndarray of bool, shape (H, W), row 0 at the bottom.
    """
    h, w = int(shape[0]), int(shape[1])
    out = np.zeros((h, w), dtype=bool)
    polys = shapely.get_parts(as_multipolygon(geom))
    if polys.size == 0 or h == 0 or w == 0:
        return out
    x0, y0 = float(origin_xy_m[0]), float(origin_xy_m[1])
    res = float(resolution_m)
    # clip to the grid (one cell of margin) so that far-away edges cost nothing
    frame = shapely.box(x0 - res, y0 - res, x0 + (w + 1) * res, y0 + (h + 1) * res)
    polys = shapely.get_parts(as_multipolygon(shapely.GeometryCollection(list(shapely.intersection(polys, frame)))))
    if polys.size == 0:
        return out
    seg, pid = _edges(polys)
    u1, v1 = (seg[:, 0] - x0) / res, (seg[:, 1] - y0) / res  # cell units
    u2, v2 = (seg[:, 2] - x0) / res, (seg[:, 3] - y0) / res
    _fill_interior(out, u1, v1, u2, v2, pid)
    _mark_boundary(out, u1, v1, u2, v2)
    return out


def _fill_interior(out: NDArray[np.bool_], u1: Any, v1: Any, u2: Any, v2: Any, pid: Any) -> None:
    """Set cells whose centre is inside a polygon (scanline at row centres)."""
    h, w = out.shape
    vmin, vmax = np.minimum(v1, v2), np.maximum(v1, v2)
    # rows whose centre r + 0.5 lies in [vmin, vmax): the half-open rule counts a vertex once
    r_lo = np.clip(np.ceil(vmin - 0.5), 0, h).astype(np.int64)
    r_hi = np.clip(np.ceil(vmax - 0.5), 0, h).astype(np.int64)
    n = np.maximum(r_hi - r_lo, 0)
    e, r = _group_ranges(r_lo, n)
    if e.size == 0:
        return
    vc = r + 0.5
    u = u1[e] + (vc - v1[e]) * (u2[e] - u1[e]) / (v2[e] - v1[e])
    order = np.lexsort((u, pid[e], r))
    r, u = r[order], u[order]
    # each (row, polygon) group holds an even number of crossings: pair them in order
    ra, ua, ub = r[0::2], u[0::2], u[1::2]
    c_start = np.clip(np.ceil(ua - 0.5), 0, w).astype(np.int64)
    c_end = np.clip(np.ceil(ub - 0.5), 0, w).astype(np.int64)
    diff = np.zeros((h, w + 1), dtype=np.int32)
    np.add.at(diff, (ra, c_start), 1)
    np.add.at(diff, (ra, c_end), -1)
    out |= np.cumsum(diff, axis=1)[:, :w] > 0


def _mark_boundary(out: NDArray[np.bool_], u1: Any, v1: Any, u2: Any, v2: Any) -> None:
    """Set cells whose interior an edge passes through (a supercover walk of each edge)."""
    h, w = out.shape
    du, dv = u2 - u1, v2 - v1
    parts_e = [np.arange(u1.size), np.arange(u1.size)]
    parts_t = [np.zeros(u1.size), np.ones(u1.size)]
    for a, d in ((u1, du), (v1, dv)):
        b = a + d
        lo = np.floor(np.minimum(a, b)).astype(np.int64) + 1
        n = np.maximum(np.ceil(np.maximum(a, b)).astype(np.int64) - lo, 0)
        n[d == 0] = 0
        e, k = _group_ranges(lo, n)
        parts_e.append(e)
        parts_t.append((k - a[e]) / d[e])
    e = np.concatenate(parts_e)
    t = np.concatenate(parts_t)
    order = np.lexsort((t, e))
    e, t = e[order], t[order]
    ok = (e[1:] == e[:-1]) & (t[1:] > t[:-1])
    em = e[:-1][ok]
    tm = 0.5 * (t[:-1][ok] + t[1:][ok])
    um = u1[em] + tm * du[em]
    vm = v1[em] + tm * dv[em]
    tol = EDGE_TOLERANCE
    on_line = (np.abs(um - np.round(um)) < tol) | (np.abs(vm - np.round(vm)) < tol)
    col = np.floor(um).astype(np.int64)
    row = np.floor(vm).astype(np.int64)
    keep = ~on_line & (row >= 0) & (row < h) & (col >= 0) & (col < w)
    out[row[keep], col[keep]] = True
