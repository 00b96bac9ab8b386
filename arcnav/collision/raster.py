"""A fast, conservative collision check for search: footprints rasterised per heading bin.

:class:`RasterChecker` answers "is the swept footprint of primitive ``p``,
started at pose ``(x, y, theta)``, free of obstacles?" for thousands of poses
per call with a few numpy gathers. It may say *blocked* for a pose that is
free (a false alarm), never *free* for a pose that collides.

Why it is conservative (the construction, step by step)
--------------------------------------------------------
Let ``F`` be a footprint (body frame), ``res`` the cell size, and split the
headings into ``B`` bins of width ``D = 2 pi / B``; bin ``b`` is
``[-pi + b D, -pi + (b + 1) D)`` with centre ``t_b``. A query pose
``(x, y, theta)`` lies in the cell with centre ``c`` (so ``|x - c_x|,
|y - c_y| <= res / 2``) and in a bin ``b`` (so ``|theta - t_b| <= D / 2``).
Its world footprint is ``(x, y) + R(theta) F``.

1. Heading bin. ``F_0`` = union of ``R(phi) F`` for ``n + 1`` equally spaced
   ``phi`` in ``[-D/2, D/2]``, buffered by ``rho D / (2 n)`` (``rho`` = the
   largest radius of ``F``): a point at radius ``rho`` rotated by any angle
   between two samples is within ``2 rho sin(D / 4n) <= rho D / (2n)`` of one
   of them. So ``R(phi) F`` is inside ``F_0`` for every ``|phi| <= D/2``, and
   ``R(theta) F`` is inside ``F_b = R(t_b) F_0``.
2. Position. The world footprint is inside ``c + e + F_b`` with ``e`` in the
   square ``S(res/2)`` of half-width ``res / 2``. A map cell with centre
   ``c'`` (a closed square ``c' + S(res/2)``) meets it only if
   ``c' - c`` is in ``G_b = F_b + S(res/2) + S(res/2) = F_b + S(res)``
   (Minkowski sums), i.e. only if the square of half-width ``res`` around
   the lattice point ``c' - c`` meets ``F_b``.
3. So the cell offsets ``(di, dj)`` with ``(dj res, di res)`` in ``G_b``
   cover every cell the footprint can touch, for every pose in that cell and
   bin. They are found exactly, row by row: the band ``|y - di res| <= res``
   is cut out of ``F_b``, each connected piece projected onto x and grown by
   ``res`` (:func:`square_dilation_runs`). A pose is free only if none of
   those cells is blocked. With ``B`` divisible by 4, bin ``b + B/4`` is bin
   ``b`` turned by exactly 90 degrees, as are the square and the lattice, so
   its cells are bin ``b``'s cells turned (no rounding involved).
4. Every polygonal buffer is taken with radius ``r / cos(pi / 4q)`` (``q``
   segments per quarter circle) so that its chords lie outside the true
   disc buffer of radius ``r``, plus ``1e-9 m``; the bands and projections
   are grown by ``1e-9 m`` too: the sets above are supersets (which also
   absorbs a heading exactly on a bin edge rounding into the neighbour bin).

Out of the map is blocked: the raster is padded with blocked cells wider than
any footprint, and a pose whose cell is outside the map is blocked.

Speed: four tests, each sound, tried in order on each pose:

* **certain hit**: the distance transform (EDT, metres between cell centres)
  at the pose cell plus ``res / sqrt 2`` is below the radius of the largest
  disc around the body origin inside every footprint (at least half the bulk
  rectangle's width): a real collision, one gather;
* **disc cover**: ``F_0`` is covered by a few discs ``(q_k, r_k)`` along its
  long axis; disc ``k`` is clear when the EDT at the cell offset
  ``round(R(t_b) q_k / res)`` exceeds ``r_k + 1.5 sqrt(2) res`` (the pose is
  within ``res / sqrt 2`` of its cell centre, the rounded offset within
  ``res / sqrt 2`` of the true centre, an obstacle point within ``res / sqrt 2``
  of its cell centre). All discs clear: free;
* **inner discs** (certain hits): a few discs ``(q_k, rho_k)`` inside the
  footprint; a blocked cell centre within ``rho_k - sqrt(2) res - |q_k| D/2``
  of the looked-up cell is inside the footprint for every pose of the cell
  and bin: blocked, and truly so;
* **row runs**: the rest are checked exactly against the cell set of step 3,
  stored as runs of cells per row; a run of ``n`` cells starting at a cell
  is free iff the free run length there (cells to the next blocked one on
  that row, precomputed) is at least ``n``: one gather per run instead of
  one per cell.
"""
from __future__ import annotations

import itertools
import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely import affinity
from shapely.geometry import Polygon

from arcnav import se2
from arcnav.maps.model import Map

__all__ = ["RasterChecker", "BinSweep", "outer_buffer", "scanline_runs", "square_dilation_runs"]

log = logging.getLogger(__name__)

_EPS_M = 1e-9
_QUAD_SEGS = 8
_SQRT2 = math.sqrt(2.0)


def outer_buffer(geom: Any, radius_m: float, quad_segs: int = _QUAD_SEGS) -> Any:
    """Polygonal buffer of ``geom`` that contains its exact disc buffer of ``radius_m``.

    GEOS places the round-join vertices on the circle, so the chords cut
    inside it by up to ``r (1 - cos(pi / 4q))``; buffering by
    ``r / cos(pi / 4q)`` puts every chord outside the true circle.
    """
    if radius_m <= 0:
        return geom
    return geom.buffer(radius_m / math.cos(math.pi / (4 * quad_segs)) + _EPS_M, quad_segs=quad_segs)


def scanline_runs(polygon: Any, res_m: float) -> NDArray[np.int64]:
    """Lattice points ``(dj res, di res)`` inside ``polygon`` as row runs.

    Parameters
    ----------
    polygon : shapely Polygon or MultiPolygon
    res_m : float
        Lattice spacing.

    Returns
    -------
    ndarray of int, shape (R, 3)
        ``[di, dj0, dj1]``: row ``di``, columns ``dj0 .. dj1`` inclusive.
        Half-open crossing rule (an edge counts for ``y1 <= y < y2``); points
        exactly on the boundary may fall either way.
    """
    rings = []
    for part in shapely.get_parts(polygon):
        rings.append(np.asarray(part.exterior.coords))
        rings.extend(np.asarray(r.coords) for r in part.interiors)
    edges = np.concatenate([np.concatenate([r[:-1], r[1:]], axis=1) for r in rings])  # (E, 4)
    x1, y1, x2, y2 = edges.T
    ymin, ymax = float(min(y1.min(), y2.min())), float(max(y1.max(), y2.max()))
    rows = np.arange(math.ceil(ymin / res_m), math.floor(ymax / res_m) + 1)
    if rows.size == 0:
        return np.zeros((0, 3), dtype=np.int64)
    y = rows[:, None] * res_m
    cross = ((y1 <= y) & (y < y2)) | ((y2 <= y) & (y < y1))
    with np.errstate(divide="ignore", invalid="ignore"):
        xs = x1 + (y - y1) * (x2 - x1) / (y2 - y1)
    xs = np.where(cross, xs, np.inf)
    xs.sort(axis=1)
    n_cross = cross.sum(axis=1)
    out = []
    for k in range(0, int(n_cross.max()), 2):
        has = n_cross > k + 1
        a = np.ceil(xs[has, k] / res_m).astype(np.int64)
        b = np.floor(xs[has, k + 1] / res_m).astype(np.int64)
        keep = a <= b
        out.append(np.stack([rows[has][keep], a[keep], b[keep]], axis=1))
    runs = np.concatenate(out) if out else np.zeros((0, 3), dtype=np.int64)
    return runs[np.lexsort((runs[:, 1], runs[:, 0]))]


def square_dilation_runs(polygon: Any, res_m: float, half_width_m: float) -> NDArray[np.int64]:
    """Lattice points ``q = (dj res, di res)`` whose square ``q + S(h)`` meets ``polygon``, as row runs.

    That is ``polygon + S(h)`` (Minkowski sum with the closed axis-aligned
    square of half-width ``h``), exactly: for lattice row ``di`` the band
    ``|y - di res| <= h`` is cut out of the polygon, each connected piece is
    projected onto x and the projection is grown by ``h`` on both sides.
    Grown by ``1e-9 m`` more, so boundary cases fall inside.

    Returns ``(R, 3)`` ``[di, dj0, dj1]`` like :func:`scanline_runs`.
    """
    h = float(half_width_m) + _EPS_M
    x0, y0, x1, y1 = polygon.bounds
    rows = np.arange(math.floor((y0 - h) / res_m), math.ceil((y1 + h) / res_m) + 1)
    bands = shapely.box(x0 - 1.0, rows * res_m - h, x1 + 1.0, rows * res_m + h)
    pieces = shapely.intersection(polygon, bands)
    parts, owner = shapely.get_parts(pieces, return_index=True)
    keep = ~shapely.is_empty(parts)
    parts, owner = parts[keep], owner[keep]
    if parts.size == 0:
        return np.zeros((0, 3), dtype=np.int64)
    b = shapely.bounds(parts)
    a = np.ceil((b[:, 0] - h) / res_m).astype(np.int64)
    e = np.floor((b[:, 2] + h) / res_m).astype(np.int64)
    return _merge_runs(np.stack([rows[owner].astype(np.int64), a, e], axis=1))


def _merge_runs(runs: NDArray[np.int64]) -> NDArray[np.int64]:
    """Sort runs ``[row, c0, c1]`` and merge overlapping or adjacent ones of the same row."""
    if runs.shape[0] == 0:
        return runs.reshape(0, 3)
    runs = runs[np.lexsort((runs[:, 1], runs[:, 0]))]
    big = np.int64(1) << 32
    start = runs[:, 0] * big + runs[:, 1]
    end = runs[:, 0] * big + runs[:, 2]
    prev_end = np.maximum.accumulate(end)
    new = np.ones(runs.shape[0], dtype=bool)
    new[1:] = start[1:] > prev_end[:-1] + 1
    first = np.flatnonzero(new)
    last_end = np.maximum.reduceat(end, first) - runs[first, 0] * big
    return np.stack([runs[first, 0], runs[first, 1], last_end], axis=1)


def _rotate_runs_90(runs: NDArray[np.int64]) -> NDArray[np.int64]:
    """Runs of the lattice cell set rotated by +90 deg: ``(di, dj) -> (dj, -di)``."""
    if runs.shape[0] == 0:
        return runs
    counts = runs[:, 2] - runs[:, 1] + 1
    di = np.repeat(runs[:, 0], counts)
    dj = np.concatenate([np.arange(a, b + 1) for a, b in runs[:, 1:]])
    cells = np.stack([dj, -di], axis=1)
    return _merge_runs(np.stack([cells[:, 0], cells[:, 1], cells[:, 1]], axis=1))


@dataclass(frozen=True)
class BinSweep:
    """Precomputed geometry of one footprint for the heading-bin checker.

    ``swept`` is ``F_0`` (the footprint rotated over one bin's half-width
    either way, conservatively buffered), ``grown`` is ``F_0`` buffered by
    ``sqrt(2) res`` (a superset of ``G_0``, used for the raster padding),
    both in the bin-centre frame;
    ``discs`` is ``(n, 3)`` ``[qx, qy, r]`` covering ``F_0``.
    """

    swept: Polygon
    grown: Polygon
    discs: NDArray[np.float64]
    radius_m: float


def _bin_sweep(fp: Polygon, half_bin_rad: float, res_m: float, n_rot: int, n_discs: int | None) -> BinSweep:
    coords = np.asarray(fp.exterior.coords)
    rho = float(np.sqrt((coords**2).sum(axis=1)).max())
    angles = np.linspace(-half_bin_rad, half_bin_rad, n_rot + 1)
    rotated = [affinity.rotate(fp, a, origin=(0.0, 0.0), use_radians=True) for a in angles]
    step = 2.0 * half_bin_rad / n_rot
    swept = outer_buffer(shapely.union_all(rotated), rho * step / 2.0)
    if swept.geom_type != "Polygon":
        swept = Polygon(swept.convex_hull.exterior)
    grown = outer_buffer(swept, _SQRT2 * res_m)
    # Disc cover along the long (x) axis of the swept footprint.
    x0, y0, x1, y1 = swept.bounds
    if n_discs is None:
        n_discs = int(np.clip(round((x1 - x0) / max(y1 - y0, 1e-9)) + 1, 1, 8))
    edges = np.linspace(x0, x1, n_discs + 1)
    discs = []
    for a, b in itertools.pairwise(edges):
        piece = swept.intersection(shapely.box(a - _EPS_M, y0 - 1.0, b + _EPS_M, y1 + 1.0))
        if piece.is_empty:
            continue
        px0, py0, px1, py1 = piece.bounds
        q = np.array([(px0 + px1) / 2.0, (py0 + py1) / 2.0])
        pts = shapely.get_coordinates(piece)
        r = float(np.sqrt(((pts - q) ** 2).sum(axis=1)).max())
        discs.append([q[0], q[1], r])
    g = np.asarray(grown.exterior.coords)
    return BinSweep(swept=swept, grown=grown, discs=np.array(discs), radius_m=float(np.sqrt((g**2).sum(axis=1)).max()))


class RasterChecker:
    """Conservative batched collision check of primitive footprints on a raster.

    Parameters
    ----------
    map_ : Map
        ``occupied`` is the blocked raster (unknown cells are already in it).
    footprints : mapping id -> Polygon, or sequence of Polygon
        One footprint per primitive, in the start body frame (see
        :mod:`arcnav.collision.footprint`). Their order gives ``prim_index``.
    n_heading_bins : int
        Heading bins over ``[-pi, pi)`` (72 = 5 deg).
    rotation_samples : int
        Rotations sampled per bin to build each bin's sweep.
    inscribed_radius_m : float, optional
        Radius of a disc around the body origin that every footprint contains
        (default: the largest disc around the origin inside the smallest
        footprint, found from the footprints themselves).
    n_discs : int, optional
        Discs of the first-pass cover (default: by the footprint's aspect).
    n_inner : int
        At most this many inner discs per footprint for the certain-hit test.
    chunk : int
        Poses per internal batch (bounds temporary memory).

    Notes
    -----
    See the module docstring for why a pose reported free is free.
    """

    def __init__(
        self,
        map_: Map,
        footprints: Mapping[str, Polygon] | Sequence[Polygon],
        n_heading_bins: int = 72,
        rotation_samples: int = 4,
        inscribed_radius_m: float | None = None,
        n_discs: int | None = None,
        n_inner: int = 6,
        chunk: int = 32768,
    ) -> None:
        if isinstance(footprints, Mapping):
            ids = tuple(str(k) for k in footprints)
            polys = [footprints[k] for k in footprints]
        else:
            polys = list(footprints)
            ids = tuple(str(i) for i in range(len(polys)))
        if not polys:
            raise ValueError("RasterChecker needs at least one footprint")
        if n_heading_bins < 1 or rotation_samples < 1:
            raise ValueError("n_heading_bins and rotation_samples must be >= 1")
        self.map = map_
        self.ids = ids
        self.footprints = tuple(polys)
        self.n_bins = int(n_heading_bins)
        self.bin_width_rad = 2.0 * math.pi / self.n_bins
        self.res_m = float(map_.resolution_m)
        self.chunk = int(chunk)
        res = self.res_m

        self.sweeps = tuple(_bin_sweep(fp, self.bin_width_rad / 2.0, res, rotation_samples, n_discs) for fp in polys)
        reach = max(s.radius_m for s in self.sweeps)
        self.pad = int(math.ceil(reach / res)) + 2
        h, w = map_.shape
        pad = self.pad
        blocked = np.ones((h + 2 * pad, w + 2 * pad), dtype=bool)
        blocked[pad:pad + h, pad:pad + w] = map_.occupied
        self.blocked = blocked
        hp, wp = blocked.shape
        self.stride = wp + 1
        # Free run length: N[i, j] = free cells from (i, j) rightwards up to the
        # next blocked one (the right pad is blocked). A run of n cells starting
        # at (i, j) is free iff N[i, j] >= n: one gather per run.
        cols = np.arange(wp)
        nxt = np.where(blocked, cols[None, :], wp)
        nxt = np.minimum.accumulate(nxt[:, ::-1], axis=1)[:, ::-1]
        run_dtype = np.uint16 if wp < 2**16 else np.uint32
        N = np.zeros((hp, wp + 1), dtype=run_dtype)
        N[:, :wp] = nxt - cols[None, :]
        self._N = N.ravel()
        self._N.setflags(write=False)
        self._idx_dtype = np.int32 if N.size < 2**31 else np.int64
        # EDT in metres from each cell centre to the nearest blocked cell centre.
        dt = np.zeros((hp, wp + 1), dtype=np.float32)
        from scipy import ndimage  # noqa: PLC0415  (scipy.ndimage costs 0.3 s to import: only when used)

        dt[:, :wp] = ndimage.distance_transform_edt(~blocked) * res
        self._dt = dt.ravel()
        self._dt.setflags(write=False)
        self.blocked.setflags(write=False)

        if inscribed_radius_m is None:
            inscribed_radius_m = min(_origin_inradius(fp) for fp in polys)
        self.inscribed_radius_m = float(inscribed_radius_m)

        centers = -math.pi + (np.arange(self.n_bins) + 0.5) * self.bin_width_rad
        self.bin_centers_rad = centers
        n_p = len(polys)
        runs_per: list[list[NDArray[np.int64]]] = []
        max_runs = 1
        quarter = self.n_bins // 4 if self.n_bins % 4 == 0 else self.n_bins
        for s in self.sweeps:
            per_bin: list[NDArray[np.int64]] = []
            for t in centers[:quarter]:
                f_b = affinity.rotate(s.swept, t, origin=(0.0, 0.0), use_radians=True)
                per_bin.append(square_dilation_runs(f_b, res, res))
            # Bin b + B/4 is bin b turned by exactly 90 deg, and so are the
            # square and the lattice: rotate the cell sets instead of recomputing.
            while len(per_bin) < self.n_bins:
                per_bin.append(_rotate_runs_90(per_bin[len(per_bin) - quarter]))
            max_runs = max(max_runs, max(r.shape[0] for r in per_bin))
            runs_per.append(per_bin)
        self.max_runs = max_runs
        idt = self._idx_dtype
        off = np.zeros((n_p * self.n_bins, max_runs), dtype=idt)
        need = np.zeros((n_p * self.n_bins, max_runs), dtype=run_dtype)  # dummy runs: need 0, always free
        self._runs = tuple(tuple(r for r in per) for per in runs_per)
        for p in range(n_p):
            for b in range(self.n_bins):
                r = runs_per[p][b]
                k = p * self.n_bins + b
                off[k, : r.shape[0]] = r[:, 0] * self.stride + r[:, 1]
                need[k, : r.shape[0]] = r[:, 2] - r[:, 1] + 1
        self._off, self._need = off, need
        # Disc cover per (primitive, bin): flat cell offset and threshold.
        n_d = max(s.discs.shape[0] for s in self.sweeps)
        doff = np.zeros((n_p * self.n_bins, n_d), dtype=idt)
        dthr = np.zeros((n_p, n_d), dtype=np.float32)
        slack = 1.5 * _SQRT2 * res + 1e-6
        for p, s in enumerate(self.sweeps):
            d = np.concatenate([s.discs, np.repeat(s.discs[-1:], n_d - s.discs.shape[0], axis=0)])
            dthr[p] = d[:, 2] + slack
            c, sn = np.cos(centers)[:, None], np.sin(centers)[:, None]
            qx = c * d[None, :, 0] - sn * d[None, :, 1]
            qy = sn * d[None, :, 0] + c * d[None, :, 1]
            disc_off = np.rint(qy / res).astype(np.int64) * self.stride + np.rint(qx / res).astype(np.int64)
            doff[p * self.n_bins:(p + 1) * self.n_bins] = disc_off.astype(idt)
        self._doff, self._dthr = doff, dthr
        self._hit_thr = np.float32(self.inscribed_radius_m - res / _SQRT2 - 1e-6)
        # Inner discs (certain hits): centres q inside each footprint F with
        # rho_q = dist(q, outside of F). The disc (P + R(theta) q, rho_q) lies in
        # the world footprint; the cell looked up is within sqrt(2) res +
        # |q| D / 2 of its centre, so a blocked cell centre closer than
        # rho_q - sqrt(2) res - |q| D / 2 to it is inside the footprint.
        inner = [_inner_discs(fp, res, self.bin_width_rad, n_inner) for fp in polys]
        n_i = max(1, max(q.shape[0] for q in inner))
        ioff = np.zeros((n_p * self.n_bins, n_i), dtype=idt)
        ithr = np.full((n_p, n_i), -1.0, dtype=np.float32)  # padding: never a hit
        for p, q in enumerate(inner):
            if q.shape[0] == 0:
                continue
            ithr[p, : q.shape[0]] = q[:, 2]
            c, sn = np.cos(centers)[:, None], np.sin(centers)[:, None]
            qx = c * q[None, :, 0] - sn * q[None, :, 1]
            qy = sn * q[None, :, 0] + c * q[None, :, 1]
            ioff[p * self.n_bins:(p + 1) * self.n_bins, : q.shape[0]] = (
                np.rint(qy / res).astype(np.int64) * self.stride + np.rint(qx / res).astype(np.int64)).astype(idt)
        self._ioffT = np.ascontiguousarray(ioff.T)
        self._ithrT = np.ascontiguousarray(ithr.T)
        self.inner_discs = tuple(inner)
        # Transposed copies: gathers come out as (runs or discs, poses), so the
        # per-pose reductions run over axis 0 (whole rows at a time).
        self._offT = np.ascontiguousarray(off.T)
        self._needT = np.ascontiguousarray(need.T)
        self._doffT = np.ascontiguousarray(doff.T)
        self._dthrT = np.ascontiguousarray(dthr.T)
        for a in (self._off, self._need, self._doff, self._dthr, self._offT, self._needT, self._doffT, self._dthrT,
                  self._ioffT, self._ithrT):
            a.setflags(write=False)
        log.debug("RasterChecker: %d footprints x %d bins, pad %d cells, <= %d runs, %d discs",
                  n_p, self.n_bins, pad, max_runs, n_d)

    # -- indexing -------------------------------------------------------------
    def index_of(self, primitive_id: str) -> int:
        """Position of a footprint id in ``prim_index``."""
        return self.ids.index(primitive_id)

    def heading_bin(self, theta_rad: Any) -> NDArray[np.int64]:
        """Heading bin of angles (any range): ``floor((theta + pi) / D) mod B``."""
        t = np.asarray(theta_rad, dtype=float)
        return np.floor((t + math.pi) / self.bin_width_rad).astype(np.int64) % self.n_bins

    def _cells(self, xy: NDArray[np.float64]) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
        """Flat base index (padded layout) and in-map mask of world points."""
        x0, y0 = self.map.origin_xy_m
        h, w = self.map.shape
        col = np.floor((xy[..., 0] - x0) / self.res_m)
        row = np.floor((xy[..., 1] - y0) / self.res_m)
        inside = (row >= 0) & (row < h) & (col >= 0) & (col < w)
        base = (np.where(inside, row, 0) + self.pad) * self.stride + (np.where(inside, col, 0) + self.pad)
        return base.astype(self._idx_dtype), inside

    # -- the check --------------------------------------------------------------
    def check(self, poses: Any, prim_index: Any = 0, stats: dict[str, int] | None = None) -> NDArray[np.bool_]:
        """Free (True) or blocked for each cycle start pose.

        Parameters
        ----------
        poses : array, shape (K, 3)
            World start poses ``[x, y, theta]`` (m, rad) of the cycles.
        prim_index : int or array of int, shape (K,)
            Which footprint each pose uses.
        stats : dict, optional
            Filled with how many poses each stage decided (``outside``,
            ``certain_hit``, ``disc_free``, ``runs``).

        Returns
        -------
        ndarray of bool, shape (K,)
            True only if the footprint is certainly free (see module docstring).
        """
        p = se2.as_poses(poses).reshape(-1, 3)
        k_all = p.shape[0]
        prim = np.broadcast_to(np.asarray(prim_index, dtype=np.int64), (k_all,))
        if k_all and (prim.min() < 0 or prim.max() >= len(self.footprints)):
            raise IndexError(f"prim_index out of range [0, {len(self.footprints)})")
        out = np.empty(k_all, dtype=bool)
        for s in range(0, k_all, self.chunk):
            e = min(k_all, s + self.chunk)
            out[s:e] = self._check_chunk(p[s:e], prim[s:e], stats)
        return out

    #: Stage codes of :meth:`decisions`.
    OUTSIDE, CERTAIN_HIT, DISC_FREE, INNER_HIT, RUNS_FREE, RUNS_BLOCKED = range(6)

    def decisions(self, poses: Any, prim_index: Any = 0) -> NDArray[np.int8]:
        """Which stage decided each pose (``OUTSIDE`` ... ``RUNS_BLOCKED``), for tests and diagnostics."""
        p = se2.as_poses(poses).reshape(-1, 3)
        prim = np.broadcast_to(np.asarray(prim_index, dtype=np.int64), (p.shape[0],))
        stage = np.full(p.shape[0], -1, dtype=np.int8)
        self._check_chunk(p, prim, None, stage)
        return stage

    def _check_chunk(self, p: NDArray[np.float64], prim: NDArray[np.int64], stats: dict[str, int] | None,
                     stage: NDArray[np.int8] | None = None) -> NDArray[np.bool_]:
        # Every index below stays inside the padded arrays (the pad is wider
        # than any footprint; out-of-map poses are looked up at the first
        # in-map cell and masked), so take(..., mode="clip") only skips
        # numpy's bounds checks.
        base, inside = self._cells(p[:, :2])
        finite = np.isfinite(p[:, 2])
        if not finite.all():  # a NaN heading has no bin: blocked
            inside &= finite
            p = np.where(finite[:, None], p, 0.0)
        pb = prim * self.n_bins + self.heading_bin(p[:, 2])
        free = np.zeros(p.shape[0], dtype=bool)
        d0 = self._dt.take(base, mode="clip")
        todo = inside & (d0 >= self._hit_thr)
        if stage is not None:
            stage[~inside] = self.OUTSIDE
            stage[inside & ~todo] = self.CERTAIN_HIT
        idx = np.flatnonzero(todo)
        n_disc = n_inner = 0
        if idx.size:
            bi = base[idx]
            dd = self._dt.take(self._doffT.take(pb[idx], axis=1, mode="clip") + bi, mode="clip")
            disc_free = (dd > self._dthrT.take(prim[idx], axis=1, mode="clip")).all(axis=0)
            free[idx[disc_free]] = True
            n_disc = int(disc_free.sum())
            if stage is not None:
                stage[idx[disc_free]] = self.DISC_FREE
            idx = idx[~disc_free]
        if idx.size:
            hit_in = (self._dt.take(self._ioffT.take(pb[idx], axis=1, mode="clip") + base[idx], mode="clip")
                      < self._ithrT.take(prim[idx], axis=1, mode="clip")).any(axis=0)
            n_inner = int(hit_in.sum())
            if stage is not None:
                stage[idx[hit_in]] = self.INNER_HIT
            idx = idx[~hit_in]
        if idx.size:
            k = pb[idx]
            g = self._N.take(self._offT.take(k, axis=1, mode="clip") + base[idx], mode="clip")
            hit = (g < self._needT.take(k, axis=1, mode="clip")).any(axis=0)
            free[idx[~hit]] = True
            if stage is not None:
                stage[idx] = np.where(hit, self.RUNS_BLOCKED, self.RUNS_FREE)
        if stats is not None:
            stats["outside"] = stats.get("outside", 0) + int((~inside).sum())
            stats["certain_hit"] = stats.get("certain_hit", 0) + int((inside & ~todo).sum()) + n_inner
            stats["disc_free"] = stats.get("disc_free", 0) + n_disc
            stats["runs"] = stats.get("runs", 0) + int(idx.size)
        return free

    def check_ids(self, poses: Any, primitive_ids: Sequence[str] | str) -> NDArray[np.bool_]:
        """:meth:`check` with footprint ids instead of indices."""
        if isinstance(primitive_ids, str):
            return self.check(poses, self.index_of(primitive_ids))
        return self.check(poses, np.array([self.index_of(i) for i in primitive_ids], dtype=np.int64))

    # -- inspection -------------------------------------------------------------
    def covered_cells(self, pose: Any, prim_index: int) -> NDArray[np.int64]:
        """Map cells ``(row, col)`` the check looks at for one pose (may be out of range)."""
        p = se2.as_poses(pose).reshape(3)
        rc = self.map.world_to_cell(p[:2])
        runs = self._runs[int(prim_index)][int(self.heading_bin(p[2]))]
        cells = [np.stack([np.full(b - a + 1, r), np.arange(a, b + 1)], axis=1) for r, a, b in runs]
        out = np.concatenate(cells) if cells else np.zeros((0, 2), dtype=np.int64)
        return out + rc[None, :]

    def clearance_m(self, xy: Any) -> NDArray[np.float64]:
        """Lower bound of the distance (m) from world points to the nearest blocked cell.

        ``max(0, EDT(cell) - sqrt(2) res)``: the point is within ``res/sqrt 2``
        of its cell centre and an obstacle point within ``res/sqrt 2`` of its
        cell's centre, so the true clearance is at least this and at most
        ``sqrt(2) res`` more. Zero outside the map. Shape ``(...,)``.
        """
        q = np.asarray(xy, dtype=float)
        base, inside = self._cells(q)
        d = self._dt[base].astype(float) - _SQRT2 * self.res_m
        return np.where(inside, np.maximum(d, 0.0), 0.0)


def _inner_discs(fp: Polygon, res_m: float, bin_width_rad: float, n_max: int) -> NDArray[np.float64]:
    """Certain-hit discs ``[qx, qy, threshold]`` inside ``fp`` (see ``RasterChecker.__init__``).

    Candidates on a grid along the footprint's x axis (and its quarter
    widths); kept when the threshold ``dist(q, outside) - sqrt(2) res -
    |q| D / 2`` is positive; the ``n_max`` with the largest thresholds.
    """
    if n_max <= 0:
        return np.zeros((0, 3))
    x0, y0, x1, y1 = fp.bounds
    xs = np.linspace(x0, x1, 4 * n_max + 2)[1:-1]
    ys = np.array([0.0, 0.25 * (y1 - y0), -0.25 * (y1 - y0)]) + 0.5 * (y0 + y1)
    X, Y = np.meshgrid(xs, ys)
    q = np.stack([X.ravel(), Y.ravel()], axis=1)
    inside = shapely.contains_xy(fp, q[:, 0], q[:, 1])
    q = q[inside]
    if q.shape[0] == 0:
        return np.zeros((0, 3))
    rho = shapely.distance(fp.exterior, shapely.points(q))
    thr = rho - _SQRT2 * res_m - np.hypot(q[:, 0], q[:, 1]) * bin_width_rad / 2.0 - 1e-6
    keep = thr > 0
    q, thr = q[keep], thr[keep]
    chosen: list[int] = []
    # Greedy: largest threshold first, skip candidates whose disc mostly repeats a chosen one.
    for i in np.argsort(-thr):
        if len(chosen) >= n_max:
            break
        if all(np.hypot(*(q[i] - q[j])) > 0.5 * (thr[i] + thr[j]) for j in chosen):
            chosen.append(int(i))
    return np.c_[q[chosen], thr[chosen]] if chosen else np.zeros((0, 3))


def _origin_inradius(fp: Polygon) -> float:
    """Radius of the largest disc around the origin inside ``fp`` (0 if outside)."""
    origin = shapely.Point(0.0, 0.0)
    if not fp.contains(origin):
        return 0.0
    return float(fp.exterior.distance(origin))
