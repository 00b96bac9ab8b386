"""The one place where the planner meets collision checking.

Everything the planner needs from collision checking goes through this module:

* :func:`cycle_footprint` -- the swept body of one cycle (start frame) as a
  shapely polygon, containing the ``body_length_m x body_width_m`` rectangle at
  every pose of the cycle, grown by a margin;
* :class:`SearchChecker` -- a fast *conservative* check of many (pose,
  footprint) pairs, for the search: a disc cover of every footprint tested
  against a fine distance field of the map (outside the map counts as blocked);
* :class:`ExactChecker` -- exact checks with python-fcl against the map's
  occupied cells, for verifying a finished plan, plus clearance.

When :mod:`arcnav.collision` provides ``cycle_footprints`` / ``FclWorld`` they
are used for the footprint polygons and the exact checks; the search always
uses the conservative disc cover here (it is the part the speed depends on).
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
import shapely
from numpy.typing import NDArray
from scipy import ndimage
from shapely.geometry import Polygon, box

from arcnav import se2
from arcnav.maps.model import Map

log = logging.getLogger(__name__)

__all__ = [
    "body_sweep_margin_m",
    "cycle_footprint",
    "DistanceField",
    "disc_cover",
    "SearchChecker",
    "ExactChecker",
]


def _external_collision() -> Any:
    try:
        from arcnav import collision as ext  # noqa: PLC0415
    except ImportError:  # pragma: no cover
        return None
    return ext if hasattr(ext, "cycle_footprints") else None


def body_sweep_margin_m(robot: Any) -> float:
    """Extra width the undulating body and legs sweep beyond the bulk rectangle (m).

    Used only while :mod:`arcnav.collision` does not provide swept footprints:
    a quarter of the body width on every side (legs and lateral wave).
    """
    return 0.25 * float(robot["body_width_m"])


def _rect(length_m: float, width_m: float) -> NDArray[np.float64]:
    hl, hw = 0.5 * length_m, 0.5 * width_m
    return np.array([[hl, hw], [-hl, hw], [-hl, -hw], [hl, -hw]])


def cycle_footprint(lib: Any, track: NDArray[np.float64], margin_m: float, primitive: Any = None) -> Polygon:
    """Swept body over one cycle in the cycle's start frame (shapely Polygon).

    Parameters
    ----------
    lib : PrimitiveLibrary
        For the robot's body size.
    track : ndarray (M, 3)
        Body poses over the cycle, start frame.
    margin_m : float
        Clearance added on every side (risk margin); m.
    primitive : Primitive, optional
        The library primitive this track belongs to (used by an external
        footprint provider).
    """
    ext = _external_collision()
    if ext is not None and primitive is not None:
        try:
            fp = ext.cycle_footprints(lib, [primitive], margin_m)
            poly = fp[primitive.id]
            if poly is not None and not poly.is_empty:
                return poly
        except Exception as exc:  # pragma: no cover - external module mismatch
            log.debug("arcnav.collision.cycle_footprints failed (%s); using the planner's own", exc)
    L = float(lib.robot["body_length_m"])
    W = float(lib.robot["body_width_m"])
    grow = body_sweep_margin_m(lib.robot) + max(0.0, float(margin_m)) + 0.002  # + simplify tolerance
    corners = _rect(L, W)
    tr = np.asarray(track, dtype=float)
    # densify so the union of rectangles covers the sweep between samples
    step = max(1e-3, 0.02)
    dens = [tr[0]]
    for a, b in zip(tr[:-1], tr[1:]):
        seg = float(np.hypot(*(b[:2] - a[:2]))) + 0.5 * L * abs(float(se2.angle_diff(b[2], a[2])))
        n = max(1, int(math.ceil(seg / step)))
        u = np.linspace(0.0, 1.0, n + 1)[1:, None]
        d = np.array([b[0] - a[0], b[1] - a[1], float(se2.angle_diff(b[2], a[2]))])
        dens.extend(a + u * d)
    dens = np.array(dens)
    rects = [Polygon(se2.apply(p, corners)) for p in dens]
    poly = shapely.union_all(rects).buffer(grow, join_style="mitre" if grow == 0 else "round", quad_segs=4)
    if poly.geom_type != "Polygon":
        poly = poly.convex_hull
    return shapely.simplify(poly, 0.002)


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
    def from_map(cls, m: Map, max_h_m: float = 0.08, max_cells: int = 9_000_000) -> "DistanceField":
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
    ``g / sqrt 2`` beyond the polygon.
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
        self._field = dfield.field
        self._ox, self._oy = dfield.origin_xy_m
        self._inv_h = 1.0 / dfield.h_m
        self._H, self._W = dfield.field.shape

    def _lookup(self, x: NDArray[np.float64], y: NDArray[np.float64]) -> NDArray[np.float64]:
        c = ((x - self._ox) * self._inv_h)
        r = ((y - self._oy) * self._inv_h)
        bad = (c < 0) | (r < 0) | (c >= self._W) | (r >= self._H)
        ci = np.clip(c, 0, self._W - 1).astype(np.int64)
        ri = np.clip(r, 0, self._H - 1).astype(np.int64)
        v = self._field[ri, ci]
        if bad.any():
            v = np.where(bad, -1.0, v)
        return v

    def check_all(self, pose: Sequence[float]) -> NDArray[np.bool_]:
        """Free flags ``(n,)`` of every footprint started at ``pose``."""
        x, y, th = float(pose[0]), float(pose[1]), float(pose[2])
        c, s = math.cos(th), math.sin(th)
        px = x + c * self.centres[:, 0] - s * self.centres[:, 1]
        py = y + s * self.centres[:, 0] + c * self.centres[:, 1]
        ok = self._lookup(px, py) >= self.radii
        return np.logical_and.reduceat(ok, self.starts)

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


def _triangulate(poly: Polygon) -> NDArray[np.float64]:
    tris = shapely.constrained_delaunay_triangles(poly)
    out = []
    for t in tris.geoms:
        xy = np.asarray(t.exterior.coords)[:3]
        out.append(xy)
    return np.array(out)  # (T, 3, 2)


class ExactChecker:
    """Exact collision checks (python-fcl) of world footprints against the map.

    Obstacles are the map's occupied cells as boxes (adjacent cells in a row
    merged), plus the outside of the map (a polygon must lie inside the map
    bounds). ``collides(polygon, pose)`` places a start-frame polygon at a
    world pose; ``min_distance_m`` gives the clearance of a placed polygon.
    """

    def __init__(self, m: Map) -> None:
        import fcl  # noqa: PLC0415

        self._fcl = fcl
        self.map = m
        res = m.resolution_m
        x0, y0 = m.origin_xy_m
        objs = []
        occ = np.asarray(m.occupied)
        for r in range(occ.shape[0]):
            row = occ[r]
            if not row.any():
                continue
            padded = np.concatenate([[False], row, [False]])
            edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
            for a, b in zip(edges[0::2], edges[1::2]):
                length = (b - a) * res
                cx = x0 + a * res + 0.5 * length
                cy = y0 + (r + 0.5) * res
                obj = fcl.CollisionObject(fcl.Box(length, res, 2.0), fcl.Transform(np.eye(3), np.array([cx, cy, 0.0])))
                objs.append(obj)
        self._objs = objs
        self._manager = fcl.DynamicAABBTreeCollisionManager()
        if objs:
            self._manager.registerObjects(objs)
            self._manager.setup()
        xmin, ymin, xmax, ymax = m.bounds
        self._bounds = box(xmin, ymin, xmax, ymax)
        self._mesh_cache: dict[int, Any] = {}

    def _mesh(self, poly: Polygon) -> Any:
        key = id(poly)
        hit = self._mesh_cache.get(key)
        if hit is not None and hit[0] is poly:
            return hit[1]
        fcl = self._fcl
        tris = _triangulate(poly)
        verts = np.concatenate([tris.reshape(-1, 2), np.zeros((tris.shape[0] * 3, 1))], axis=1)
        idx = np.arange(verts.shape[0]).reshape(-1, 3)
        bvh = fcl.BVHModel()
        bvh.beginModel(len(verts), len(idx))
        bvh.addSubModel(verts, idx)
        bvh.endModel()
        self._mesh_cache[key] = (poly, bvh)
        return bvh

    def _place(self, poly: Polygon, pose: Sequence[float]) -> Any:
        fcl = self._fcl
        th = float(pose[2])
        c, s = math.cos(th), math.sin(th)
        R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        return fcl.CollisionObject(self._mesh(poly), fcl.Transform(R, np.array([float(pose[0]), float(pose[1]), 0.0])))

    def collides(self, poly: Polygon, pose: Sequence[float]) -> bool:
        """Whether ``poly`` (start frame) placed at world ``pose`` touches an obstacle or leaves the map."""
        world = shapely.affinity.affine_transform(poly, _affine(pose))
        if not self._bounds.contains(world):
            return True
        if not self._objs:
            return False
        fcl = self._fcl
        obj = self._place(poly, pose)
        req = fcl.CollisionRequest()
        data = fcl.CollisionData(request=req)
        self._manager.collide(obj, data, fcl.defaultCollisionCallback)
        return bool(data.result.is_collision)

    def min_distance_m(self, poly: Polygon, pose: Sequence[float]) -> float:
        """Distance (m) from the placed polygon to the nearest occupied cell or the map edge."""
        world = shapely.affinity.affine_transform(poly, _affine(pose))
        d_edge = float(self._bounds.exterior.distance(world)) if self._bounds.contains(world) else 0.0
        if not self._objs:
            return d_edge
        fcl = self._fcl
        obj = self._place(poly, pose)
        req = fcl.DistanceRequest()
        data = fcl.DistanceData(request=req)
        self._manager.distance(obj, data, fcl.defaultDistanceCallback)
        return float(min(max(data.result.min_distance, 0.0), d_edge))


def _affine(pose: Sequence[float]) -> list[float]:
    th = float(pose[2])
    c, s = math.cos(th), math.sin(th)
    return [c, -s, s, c, float(pose[0]), float(pose[1])]
