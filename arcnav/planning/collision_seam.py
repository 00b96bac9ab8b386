"""The one place where the planner meets collision checking.

Everything the planner needs from collision checking goes through this module:

* :func:`cycle_footprint` -- the swept body of one cycle (start frame) as a
  shapely polygon (:mod:`arcnav.collision.footprint`), containing the
  ``body_length_m x body_width_m`` rectangle at every pose of the cycle, grown
  by a margin;
* :class:`SearchChecker` -- a fast *conservative* check of many (pose,
  footprint) pairs, for the search: a disc cover of every footprint tested
  against a fine distance field of the map (outside the map counts as blocked);
* :class:`ExactChecker` -- exact checks with python-fcl
  (:class:`arcnav.collision.fcl_world.FclWorld`), for verifying a finished
  plan, plus clearance.

The search uses its own disc cover rather than
:class:`arcnav.collision.raster.RasterChecker` because its access pattern is
"one start pose, every successor footprint" per expansion, which a single
vectorised lookup over all discs serves best.
"""
from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray
from scipy import ndimage
from shapely.geometry import Polygon

from arcnav.maps.model import Map

log = logging.getLogger(__name__)

__all__ = [
    "body_sweep_margin_m",
    "cycle_footprint",
    "pose_footprint",
    "DistanceField",
    "disc_cover",
    "SearchChecker",
    "ExactChecker",
]


def body_sweep_margin_m(robot: Any) -> float:
    """Clearance margin every footprint gets on top of the risk margin (m)."""
    from arcnav.collision.footprint import DEFAULT_MARGIN_M  # noqa: PLC0415

    return float(DEFAULT_MARGIN_M)


def cycle_footprint(lib: Any, primitive: Any, margin_m: float) -> Polygon:
    """Swept body of one cycle of a library ``primitive`` in its start frame.

    :func:`arcnav.collision.footprint.footprint_from_library` (GM body and legs
    when the library's robot has a GM morphology, else the bulk rectangle),
    grown by the default clearance plus ``margin_m`` (the risk margin).
    """
    from arcnav.collision.footprint import footprint_from_library  # noqa: PLC0415

    return footprint_from_library(lib, primitive, body_sweep_margin_m(lib.robot) + max(0.0, float(margin_m)),
                                  max_step_m=0.05)


def pose_footprint(lib: Any, primitives: Sequence[Any], margin_m: float) -> Polygon:
    """The body at one instant (any phase of the given primitives), grown like the cycle footprints."""
    from arcnav.collision.footprint import instantaneous_body  # noqa: PLC0415

    grow = body_sweep_margin_m(lib.robot) + max(0.0, float(margin_m))
    parts = [instantaneous_body(lib, p, grow) for p in primitives]
    u = shapely.union_all(parts)
    return Polygon(u.exterior) if u.geom_type == "Polygon" else Polygon(u.convex_hull.exterior)


@dataclass(frozen=True)
class DistanceField:
    """Lower bound of the distance to the nearest blocked point, on a fine grid.

    Blocked = occupied cells of the map and everything outside it. The field
    is sampled on sub-cells of size ``h_m = resolution / s``; for a point ``p``
    the distance to the blocked set is at least ``field[sub-cell of p] - sqrt(2) h``
    (Lipschitz bound plus the sub-cell half diagonals), which is what
    :meth:`lower_bound` returns.
    """

    origin_xy_m: tuple[float, float]
    h_m: float
    field: NDArray[np.float32]  # (Hs, Ws), row 0 at the bottom, includes a 1-cell blocked border

    @classmethod
    def from_map(cls, m: Map, max_h_m: float = 0.08, max_cells: int = 9_000_000) -> DistanceField:
        res = m.resolution_m
        s = max(1, int(math.ceil(res / max_h_m)))
        h, w = m.shape
        while s > 1 and (h * s + 2 * s) * (w * s + 2 * s) > max_cells:
            s -= 1
        occ = np.pad(m.occupied, 1, constant_values=True)
        fine = np.repeat(np.repeat(occ, s, axis=0), s, axis=1)
        hs = res / s
        dist = ndimage.distance_transform_edt(~fine).astype(np.float32) * np.float32(hs)
        dist.setflags(write=False)
        x0, y0 = m.origin_xy_m
        return cls((x0 - res, y0 - res), hs, dist)

    @property
    def slack_m(self) -> float:
        return math.sqrt(2.0) * self.h_m

    def lower_bound(self, xy: NDArray[np.float64]) -> NDArray[np.float64]:
        """Lower bound of the distance (m) from points ``(..., 2)`` to the blocked set."""
        p = np.asarray(xy, dtype=float)
        c = ((p[..., 0] - self.origin_xy_m[0]) / self.h_m).astype(np.int64)
        r = ((p[..., 1] - self.origin_xy_m[1]) / self.h_m).astype(np.int64)
        H, W = self.field.shape
        ok = (r >= 0) & (r < H) & (c >= 0) & (c < W) & (p[..., 0] >= self.origin_xy_m[0]) & (p[..., 1] >= self.origin_xy_m[1])
        out = np.full(p.shape[:-1], -1.0)
        out[ok] = self.field[r[ok], c[ok]] - self.slack_m
        return out


def disc_cover(poly: Polygon, spacing_m: float = 0.1) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Discs whose union contains ``poly``: centres ``(n, 2)`` and radii ``(n,)`` (m).

    Grid points ``q`` (spacing ``g``) within ``g / sqrt 2`` of the polygon carry
    balls of radius ``g / sqrt 2`` that together cover it; a greedy pass
    replaces them by fewer discs ``(q, d_in(q) + g / sqrt 2)`` centred deep
    inside (``d_in`` the distance to the polygon's outside), each covering every
    small ball within ``d_in(q)`` of its centre. Discs reach at most
    ``g sqrt 2`` beyond the polygon.
    """
    g = float(spacing_m)
    rg = g / math.sqrt(2.0)
    xmin, ymin, xmax, ymax = poly.bounds
    xs = np.arange(xmin - g, xmax + g + 1e-12, g)
    ys = np.arange(ymin - g, ymax + g + 1e-12, g)
    X, Y = np.meshgrid(xs, ys)
    pts = np.stack([X.ravel(), Y.ravel()], axis=-1)
    geoms = shapely.points(pts)
    dist_out = shapely.distance(poly, geoms)
    cand = dist_out <= rg + 1e-12
    pts = pts[cand]
    inside = shapely.contains_xy(poly, pts[:, 0], pts[:, 1])
    d_in = np.where(inside, shapely.distance(poly.exterior, shapely.points(pts)), 0.0)
    order = np.argsort(-d_in, kind="stable")
    covered = np.zeros(len(pts), dtype=bool)
    centres, radii = [], []
    for i in order:
        if covered[i]:
            continue
        c = pts[i]
        rad = d_in[i]
        centres.append(c)
        radii.append(rad + rg)
        near = np.hypot(pts[:, 0] - c[0], pts[:, 1] - c[1]) <= rad + 1e-12
        covered |= near
        covered[i] = True
    return np.array(centres).reshape(-1, 2), np.array(radii)


class SearchChecker:
    """Conservative batched collision check of cycles for the search.

    Built from a :class:`DistanceField` and a list of footprints (start-frame
    polygons, one per successor primitive). ``check_all(pose)`` tests every
    footprint from one start pose at once (the search's expansion);
    ``check(poses, index)`` tests ``(K, 3)`` poses against footprints
    ``index (K,)``. A cycle reported free is free (never a false "free").
    """

    def __init__(self, dfield: DistanceField, footprints: Sequence[Polygon], spacing_m: float = 0.1) -> None:
        self.dfield = dfield
        cs, rs, owner = [], [], []
        for k, fp in enumerate(footprints):
            c, r = disc_cover(fp, spacing_m)
            cs.append(c)
            rs.append(r)
            owner.append(np.full(len(r), k))
        self.centres = np.concatenate(cs, axis=0)
        self.radii = np.concatenate(rs) + dfield.slack_m
        self.owner = np.concatenate(owner)
        self.n = len(footprints)
        counts = np.array([len(r) for r in rs])
        self.starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
        # pad the field with a blocked border wider than any disc's reach, so
        # lookups from poses inside the map never need bounds checks
        reach = float(np.max(np.hypot(self.centres[:, 0], self.centres[:, 1]) + self.radii)) if len(self.radii) else 0.0
        pad = int(math.ceil(reach / dfield.h_m)) + 2
        self._pad = pad
        padded = np.pad(np.asarray(dfield.field, dtype=np.float32), pad, constant_values=-1.0)
        self._flat = padded.ravel()
        self._ox = dfield.origin_xy_m[0] - pad * dfield.h_m
        self._oy = dfield.origin_xy_m[1] - pad * dfield.h_m
        self._inv_h = 1.0 / dfield.h_m
        self._H, self._W = padded.shape
        self._cx = self.centres[:, 0] * self._inv_h
        self._cy = self.centres[:, 1] * self._inv_h
        self._inner = (dfield.origin_xy_m[0], dfield.origin_xy_m[1],
                       dfield.origin_xy_m[0] + dfield.field.shape[1] * dfield.h_m,
                       dfield.origin_xy_m[1] + dfield.field.shape[0] * dfield.h_m)

    def _lookup(self, x: NDArray[np.float64], y: NDArray[np.float64]) -> NDArray[np.float64]:
        c = np.clip(((x - self._ox) * self._inv_h).astype(np.int64), 0, self._W - 1)
        r = np.clip(((y - self._oy) * self._inv_h).astype(np.int64), 0, self._H - 1)
        return self._flat[r * self._W + c]

    def check_all(self, pose: Sequence[float]) -> NDArray[np.bool_]:
        """Free flags ``(n,)`` of every footprint started at ``pose``."""
        x, y, th = float(pose[0]), float(pose[1]), float(pose[2])
        x0, y0, x1, y1 = self._inner
        if not (x0 <= x < x1 and y0 <= y < y1):
            return np.zeros(self.n, dtype=bool)
        c, s = math.cos(th), math.sin(th)
        u = (x - self._ox) * self._inv_h
        v = (y - self._oy) * self._inv_h
        ci = (u + c * self._cx - s * self._cy).astype(np.intp)
        ri = (v + s * self._cx + c * self._cy).astype(np.intp)
        ok = self._flat[ri * self._W + ci] >= self.radii
        return np.logical_and.reduceat(ok, self.starts)

    def check_each(self, poses: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Free flags ``(..., n)``: footprint ``k`` started at ``poses[..., k, :]`` (``poses (..., n, 3)``)."""
        P = np.asarray(poses, dtype=float)
        if P.shape[-2:] != (self.n, 3):
            raise ValueError(f"expected poses of shape (..., {self.n}, 3), got {P.shape}")
        x0, y0, x1, y1 = self._inner
        inside = (P[..., 0] >= x0) & (P[..., 0] < x1) & (P[..., 1] >= y0) & (P[..., 1] < y1)
        Q = P[..., self.owner, :]
        c, s = np.cos(Q[..., 2]), np.sin(Q[..., 2])
        ci = ((Q[..., 0] - self._ox) * self._inv_h + c * self._cx - s * self._cy).astype(np.intp)
        ri = ((Q[..., 1] - self._oy) * self._inv_h + s * self._cx + c * self._cy).astype(np.intp)
        np.clip(ci, 0, self._W - 1, out=ci)
        np.clip(ri, 0, self._H - 1, out=ri)
        ok = self._flat[ri * self._W + ci] >= self.radii
        return np.logical_and.reduceat(ok, self.starts, axis=-1) & inside

    def check(self, poses: NDArray[np.float64], index: NDArray[np.int64]) -> NDArray[np.bool_]:
        """Free flags ``(K,)`` for poses ``(K, 3)`` with footprint indices ``(K,)``."""
        poses = np.asarray(poses, dtype=float).reshape(-1, 3)
        index = np.asarray(index, dtype=np.int64).reshape(-1)
        out = np.empty(len(index), dtype=bool)
        for k in np.unique(index):
            sel = index == k
            a, b = self.starts[k], (self.starts[k + 1] if k + 1 < self.n else len(self.radii))
            cen = self.centres[a:b]
            P = poses[sel]
            c, s = np.cos(P[:, 2])[:, None], np.sin(P[:, 2])[:, None]
            px = P[:, 0:1] + c * cen[None, :, 0] - s * cen[None, :, 1]
            py = P[:, 1:2] + s * cen[None, :, 0] + c * cen[None, :, 1]
            out[sel] = np.all(self._lookup(px, py) >= self.radii[a:b][None, :], axis=1)
        return out

    def clearance_lower_bound_m(self, xy: NDArray[np.float64]) -> NDArray[np.float64]:
        return self.dfield.lower_bound(xy)


class ExactChecker:
    """Exact checks (python-fcl, :class:`arcnav.collision.fcl_world.FclWorld`) against the map.

    Obstacles are the map's obstacle polygons (or its occupied cells) and the
    outside of the map. ``collides(polygon, pose)`` places a start-frame
    polygon at a world pose; ``min_distance_m`` gives its clearance.
    """

    def __init__(self, m: Map) -> None:
        from arcnav.collision.fcl_world import FclWorld  # noqa: PLC0415

        self.map = m
        self.world = FclWorld(m)

    def collides(self, poly: Polygon, pose: Sequence[float]) -> bool:
        return bool(self.world.collides(poly, pose))

    def min_distance_m(self, poly: Polygon, pose: Sequence[float]) -> float:
        return float(self.world.min_distance_m(poly, pose))
