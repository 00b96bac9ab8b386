"""The conservative collision check the planner searches with: a disc cover on a distance field.

* :class:`DistanceField` -- a lower bound of the distance to the nearest
  blocked point (occupied cells and everything outside the map) on a fine grid;
* :func:`disc_cover` -- discs whose union contains a footprint polygon;
* :class:`SearchChecker` -- every successor footprint (its disc cover) from
  one start pose against the field in one vectorised look-up (the search's
  expansion), or footprint ``k`` from many poses (the backward goal flood,
  the OMPL control planners); a cycle reported free is free;
* :class:`CycleChecker` -- the planner's one interface to collision: a cycle of
  any (continuous) A3 from a pose, a chain of cycles, the instantaneous body
  at a pose (geometric planners), and the footprint polygon of any cycle for
  the exact check (:class:`~arcnav.collision.fcl_world.FclWorld`);
* :func:`cycle_footprint` / :func:`pose_footprint` -- the footprints the
  planner checks: the swept body of one cycle, the body at one instant, grown
  by the default clearance plus the risk margin.

Why a disc cover and not :class:`~arcnav.collision.raster.RasterChecker`:
the search asks "one start pose, every successor footprint" per expansion,
which one gather over all discs answers; measured on the planner benchmark's
queries by ``benchmarks/bench_search_checker.py`` (docs/maps-and-collision.md, "Collision").

A continuous A3 (the goal shots, the smoothing pass, the executor's
correction) uses the nearest successor's discs grown by how far any body
point can be from that successor's (see :meth:`CycleChecker.entry`).
"""
from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import Point, Polygon

from arcnav import se2
from arcnav.cache import DiskCache, pack_arrays, unpack_arrays
from arcnav.collision.footprint import DEFAULT_MARGIN_M, footprint_from_library, instantaneous_body
from arcnav.maps.model import Map
from arcnav.primitives.control import FORWARD, Control
from arcnav.primitives.interpolation import LibraryIndex, cycle_track, resample_track
from arcnav.primitives.library import Primitive, PrimitiveLibrary
from arcnav.se2 import PoseLike

log = logging.getLogger(__name__)

__all__ = [
    "DistanceField",
    "field_subdivision",
    "disc_cover",
    "disc_covers",
    "pose_disc_cover",
    "SearchChecker",
    "CycleChecker",
    "cycle_footprint",
    "pose_footprint",
]


def cycle_footprint(lib: PrimitiveLibrary | LibraryIndex, primitive: Primitive, margin_m: float) -> Polygon:
    """Swept body of one cycle of a library ``primitive`` in its start frame.

    :func:`arcnav.collision.footprint.footprint_from_library` (GM body and legs
    when the library's robot has a GM morphology, else the bulk rectangle),
    grown by :data:`~arcnav.collision.footprint.DEFAULT_MARGIN_M` plus
    ``margin_m`` (the risk margin).
    """
    lib = lib.lib if isinstance(lib, LibraryIndex) else lib
    return footprint_from_library(lib, primitive, DEFAULT_MARGIN_M + max(0.0, float(margin_m)), max_step_m=0.05)


def pose_footprint(lib: PrimitiveLibrary | LibraryIndex, primitives: Sequence[Primitive], margin_m: float) -> Polygon:
    """The body at one instant (any phase of the given primitives), grown like the cycle footprints."""
    lib = lib.lib if isinstance(lib, LibraryIndex) else lib
    grow = DEFAULT_MARGIN_M + max(0.0, float(margin_m))
    parts = [instantaneous_body(lib, p, grow) for p in primitives]
    u: Any = shapely.union_all(parts)
    return Polygon(u.exterior) if u.geom_type == "Polygon" else Polygon(u.convex_hull.exterior)


def field_subdivision(resolution_m: float, h: int, w: int, max_h_m: float, max_cells: int) -> int:
    """Sub-cells per map cell side of :class:`DistanceField`: the fewest that make them at most ``max_h_m``,
    reduced until the padded fine grid ``(h + 2) s x (w + 2) s`` holds at most ``max_cells`` (never below 1).

    Computed directly (``s^2 (h + 2)(w + 2) <= max_cells`` iff ``s <= isqrt(max_cells // ((h + 2)(w + 2)))``),
    so any resolution, however large, costs the same.
    """
    fits = math.isqrt(max(0, int(max_cells)) // ((int(h) + 2) * (int(w) + 2)))
    ratio = float(resolution_m) / float(max_h_m) if max_h_m > 0 else math.inf
    want = math.ceil(ratio) if math.isfinite(ratio) else fits
    return max(1, min(want, fits))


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
    def from_map(cls, m: Map, max_h_m: float = 0.025, max_cells: int = 9_000_000,
                 disk_cache: DiskCache | None = None) -> DistanceField:
        """The field of ``m``'s occupied cells (and the map edge), sub-cells at most ``max_h_m``.

        With ``disk_cache`` the field is kept on disk keyed by the map's content (occupancy,
        resolution, origin) and the settings: a second plan on the same map file reads it.
        """
        if disk_cache is not None and disk_cache.enabled:
            occ = np.ascontiguousarray(m.occupied, dtype=bool)
            material = {"occupied": occ, "resolution_m": float(m.resolution_m),
                        "origin_xy_m": [float(v) for v in m.origin_xy_m], "max_h_m": float(max_h_m),
                        "max_cells": int(max_cells)}

            def decode(b: bytes) -> DistanceField:
                a = unpack_arrays(b, ("origin", "h", "field"))
                f = np.asarray(a["field"], dtype=np.float32)
                if f.ndim != 2 or not np.all(np.isfinite(f)) or float(a["h"]) <= 0:
                    raise ValueError("not a distance field")
                f.setflags(write=False)
                return cls((float(a["origin"][0]), float(a["origin"][1])), float(a["h"]), f)

            return disk_cache.get_or_build(
                "distance-field", 1, material, lambda: cls.from_map(m, max_h_m, max_cells),
                lambda d: pack_arrays({"origin": np.array(d.origin_xy_m), "h": np.array(d.h_m), "field": d.field}),
                decode)
        from scipy import ndimage  # noqa: PLC0415  (costs 0.3 s to import: only on a cache miss)

        res = m.resolution_m
        h, w = m.shape
        s = field_subdivision(res, h, w, max_h_m, max_cells)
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


def pose_disc_cover(index: LibraryIndex, successors: Sequence[Primitive], margin_m: float,
                    spacing_m: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Discs of the instantaneous body (phase envelope of the straight and the two extreme forward successors)."""
    fwd = [p for p in successors if p.direction == FORWARD]
    pick = {fwd[0].id: fwd[0], fwd[-1].id: fwd[-1]}
    straight = min(fwd, key=lambda p: abs(p.a3_deg))
    pick[straight.id] = straight
    return disc_cover(pose_footprint(index, list(pick.values()), margin_m), spacing_m)


def disc_covers(footprints: Sequence[Polygon], spacing_m: float) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                                                        NDArray[np.int64]]:
    """The disc covers of ``footprints`` stacked: centres ``(D, 2)``, radii ``(D,)``, owner (footprint index) ``(D,)``."""
    cs, rs, owner = [], [], []
    for k, fp in enumerate(footprints):
        c, r = disc_cover(fp, spacing_m)
        cs.append(c)
        rs.append(r)
        owner.append(np.full(len(r), k, dtype=np.int64))
    return np.concatenate(cs, axis=0), np.concatenate(rs), np.concatenate(owner)


class SearchChecker:
    """Conservative batched collision check of cycles for the search.

    Built from a :class:`DistanceField` and a list of footprints (start-frame
    polygons, one per successor primitive). ``check_all(pose)`` tests every
    footprint from one start pose at once (the search's expansion);
    ``check(poses, index)`` tests ``(K, 3)`` poses against footprints
    ``index (K,)``. A cycle reported free is free (never a false "free").
    """

    def __init__(self, dfield: DistanceField, footprints: Sequence[Polygon], spacing_m: float = 0.05,
                 discs: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64]] | None = None) -> None:
        self.dfield = dfield
        centres, radii, owner = discs if discs is not None else disc_covers(footprints, spacing_m)
        self.centres = np.asarray(centres, dtype=float)
        self.radii = np.asarray(radii, dtype=float) + dfield.slack_m
        self.owner = np.asarray(owner, dtype=np.int64)
        self.n = len(footprints)
        counts = np.bincount(self.owner, minlength=self.n)
        if np.any(counts == 0) or np.any(np.diff(self.owner) < 0):
            raise ValueError("every footprint needs its discs, in footprint order")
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

    def check_all(self, pose: PoseLike) -> NDArray[np.bool_]:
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

    def clearance_all(self, pose: PoseLike) -> NDArray[np.float64]:
        """Per footprint started at ``pose``: the least field value less disc radius over its discs (m; >= 0 iff
        :meth:`check_all` says free; -1 everywhere outside the map): the search's clearance cost reads it."""
        x, y, th = float(pose[0]), float(pose[1]), float(pose[2])
        x0, y0, x1, y1 = self._inner
        if not (x0 <= x < x1 and y0 <= y < y1):
            return np.full(self.n, -1.0)
        c, s = math.cos(th), math.sin(th)
        u = (x - self._ox) * self._inv_h
        v = (y - self._oy) * self._inv_h
        ci = (u + c * self._cx - s * self._cy).astype(np.intp)
        ri = (v + s * self._cx + c * self._cy).astype(np.intp)
        return np.minimum.reduceat(self._flat[ri * self._W + ci] - self.radii, self.starts)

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



class CycleChecker:
    """The planner's conservative check of whole cycles at any A3 (module doc).

    Parameters
    ----------
    index : LibraryIndex
        The library (pose tracks of continuous-A3 cycles).
    dfield : DistanceField
        The map's distance field.
    successors : sequence of Primitive
        The search's successor primitives; ``footprints[i]`` is the swept
        footprint of ``successors[i]`` (start frame, already grown).
    margin_m : float
        The risk margin the footprints carry (the instantaneous body gets it too).
    shape_slack_m : float
        Bound (m per degree of A3) on how much the body shape itself changes
        between A3 values, on top of the pose tracks' difference: 0 for a
        rigid bulk body, 5 mm for the GM body (checked in the tests).
    """

    def __init__(self, index: LibraryIndex, dfield: DistanceField, successors: Sequence[Primitive],
                 footprints: Sequence[Polygon], margin_m: float, shape_slack_m: float, spacing_m: float = 0.05,
                 discs: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64]] | None = None,
                 pose_discs: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None) -> None:
        self.index = index
        self.dfield = dfield
        self.successors = tuple(successors)
        self.footprints = list(footprints)
        self.margin_m = float(margin_m)
        self.shape_slack_m = float(shape_slack_m)
        self.spacing_m = float(spacing_m)
        self.batch = SearchChecker(dfield, self.footprints, spacing_m, discs)
        self.floor_m = 0.0  # what check_chain asks of every disc beyond touching (with_floor)
        if pose_discs is not None:
            self.__dict__["_pose_discs"] = pose_discs
        self._entries: dict[tuple[float, str, float], tuple[Any, NDArray[np.float64], NDArray[np.float64]]] = {}

    # -- successors (the search's expansion) ------------------------------------------
    def check_all(self, pose: PoseLike) -> NDArray[np.bool_]:
        """Free flags ``(n,)`` of every successor cycle from ``pose``."""
        return self.batch.check_all(pose)

    def fits_at(self, pose: PoseLike) -> bool:
        """Whether at least one successor cycle from ``pose`` is free."""
        return bool(self.batch.check_all(np.asarray(pose, dtype=float)).any())

    # -- any A3 -------------------------------------------------------------------------
    def entry(self, control: Control) -> tuple[Any, NDArray[np.float64], NDArray[np.float64]]:
        """``(footprint or None, disc centres, disc radii)`` of one cycle at any A3.

        A successor primitive uses its own footprint. Any other A3 (a library
        entry that is not a successor, or a continuous value) uses the nearest
        successor's footprint grown by ``delta``: the largest distance a body
        point moves between that successor's pose track and this cycle's
        track (``|dxy| + R |dtheta|`` per phase, ``R`` the footprint's reach),
        plus 5 mm, plus :attr:`shape_slack_m` per degree of A3 between them
        for the change of the body shape itself. The footprint polygon is built
        lazily (verification); the search uses the grown disc cover.
        """
        a3_deg, k1, direction = control
        key = (round(float(a3_deg), 6), direction, round(float(k1), 6))
        hit = self._entries.get(key)
        if hit is not None:
            return hit
        cands = [i for i, p in enumerate(self.successors)
                 if p.direction == direction and math.isclose(p.k1, k1, abs_tol=1e-9)]
        if not cands:
            raise ValueError(f"no successor primitives with direction {direction} and k1 {k1}")
        j = min(cands, key=lambda i: abs(self.successors[i].a3_deg - a3_deg))
        sp = self.successors[j]
        ck = self.batch
        a, b = ck.starts[j], (ck.starts[j + 1] if j + 1 < ck.n else len(ck.radii))
        centres = ck.centres[a:b]
        radii = ck.radii[a:b] - self.dfield.slack_m
        entry: tuple[Any, NDArray[np.float64], NDArray[np.float64]]
        if abs(sp.a3_deg - a3_deg) < 1e-6:
            entry = (self.footprints[j], centres, radii)
        else:
            track, _ = cycle_track(self.index, float(a3_deg), float(k1), direction)
            ref = sp.poses
            n = max(len(track), len(ref))
            T = resample_track(track, n) if len(track) != n else track
            S = resample_track(ref, n) if len(ref) != n else ref
            reach = self._reach(j)
            dev = np.hypot(T[:, 0] - S[:, 0], T[:, 1] - S[:, 1]) + reach * np.abs(se2.angle_diff(T[:, 2], S[:, 2]))
            delta = float(dev.max()) + 0.005 + self.shape_slack_m * abs(sp.a3_deg - a3_deg)
            entry = (("grow", j, delta), centres, radii + delta)
        self._entries[key] = entry
        return entry

    def _reach(self, j: int) -> float:
        xy = np.asarray(self.footprints[j].exterior.coords)
        return float(np.hypot(xy[:, 0], xy[:, 1]).max())

    def footprint(self, control: Control) -> Polygon:
        """Footprint polygon (start frame) of one cycle at any A3 (what :meth:`check` checks, as a polygon)."""
        a3_deg, k1, direction = control
        key = (round(float(a3_deg), 6), direction, round(float(k1), 6))
        fp, c, r = self.entry(control)
        if isinstance(fp, tuple):
            _, j, delta = fp
            fp = Polygon(self.footprints[j].buffer(delta + 1e-6, quad_segs=3).exterior)
            self._entries[key] = (fp, c, r)
        return fp

    def check(self, pose: PoseLike, control: Control) -> bool:
        """Whether one cycle (any A3) started at world ``pose`` is free."""
        _, c, r = self.entry(control)
        P = se2.apply(np.asarray(pose, dtype=float), c)
        return bool(np.all(self.dfield.lower_bound(P) >= r))

    def check_chain(self, poses: NDArray[np.float64], controls: Sequence[Control]) -> bool:
        """Whether every cycle ``controls[i]`` started at world ``poses[i]`` passes :meth:`check`.

        The same test as calling :meth:`check` per cycle, with one
        distance-field look-up for all the discs of all the cycles; with a
        floor (:meth:`with_floor`) every disc must clear by it too.
        """
        if not controls:
            return True
        return self.chain_clearance(poses, controls) >= self.floor_m

    def chain_clearance(self, poses: NDArray[np.float64], controls: Sequence[Control]) -> float:
        """The least conservative clearance (m) of the cycles ``controls[i]`` from ``poses[i]``: the least
        distance-field lower bound less disc radius (the search's clearance cost reads the same; inf for none)."""
        if not controls:
            return math.inf
        return float(np.min(self.cycle_clearances(poses, controls)))

    def cycle_clearances(self, poses: NDArray[np.float64], controls: Sequence[Control]) -> NDArray[np.float64]:
        """Each cycle's conservative clearance (m), as :meth:`chain_clearance` takes their least: a lower bound
        of the exact clearance of the cycle's :meth:`footprint` (the discs cover it), shape ``(len(controls),)``."""
        n = len(controls)
        if n == 0:
            return np.zeros(0)
        entries = [self.entry(c) for c in controls]
        counts = np.array([len(e[2]) for e in entries])
        c = np.concatenate([e[1] for e in entries], axis=0)
        r = np.concatenate([e[2] for e in entries])
        P = np.repeat(np.asarray(poses, dtype=float)[:n], counts, axis=0)
        cs, sn = np.cos(P[:, 2]), np.sin(P[:, 2])
        xy = np.stack([P[:, 0] + cs * c[:, 0] - sn * c[:, 1], P[:, 1] + sn * c[:, 0] + cs * c[:, 1]], axis=-1)
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        return np.minimum.reduceat(self.dfield.lower_bound(xy) - r, starts)

    def with_floor(self, floor_m: float) -> CycleChecker:
        """This checker whose chain checks (:meth:`check_chain`, the smoothing pass's) also ask every disc to
        clear by ``floor_m``: smoothing then keeps the clearance the search's cost bought."""
        twin = object.__new__(CycleChecker)
        twin.__dict__.update(self.__dict__)
        twin.floor_m = max(0.0, float(floor_m))
        return twin

    # -- the body about its centre and at one instant ------------------------------------
    @cached_property
    def inscribed_radius_m(self) -> float:
        """Radius of the largest disc about the body centre inside every successor footprint (m)."""
        r = math.inf
        for fp in self.footprints:
            r = min(r, float(fp.exterior.distance(Point(0.0, 0.0))))
        return r

    def maybe_free_centres(self, poses: NDArray[np.float64]) -> NDArray[np.bool_]:
        """False where the body centre surely collides (clearance upper bound below the inscribed radius)."""
        P = np.asarray(poses, dtype=float).reshape(-1, 3)
        upper = self.dfield.lower_bound(P[:, :2]) + self.dfield.slack_m + self.dfield.h_m / math.sqrt(2.0)
        return upper >= self.inscribed_radius_m

    @cached_property
    def _pose_discs(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        return pose_disc_cover(self.index, self.successors, self.margin_m, self.spacing_m)

    def poses_free(self, poses: NDArray[np.float64]) -> NDArray[np.bool_]:
        """:meth:`check_pose` of many world poses ``(K, 3)`` at once."""
        c, r = self._pose_discs
        P = np.asarray(poses, dtype=float).reshape(-1, 3)
        cs, sn = np.cos(P[:, 2])[:, None], np.sin(P[:, 2])[:, None]
        xy = np.stack([P[:, 0:1] + cs * c[None, :, 0] - sn * c[None, :, 1],
                       P[:, 1:2] + sn * c[None, :, 0] + cs * c[None, :, 1]], axis=-1)
        return np.all(self.dfield.lower_bound(xy) >= r[None, :], axis=1)

    def check_pose(self, pose: PoseLike) -> bool:
        """The instantaneous body (phase envelope of the straight and the two extreme forward successors,
        grown like the footprints) at one world pose (the geometric planners' state check)."""
        c, r = self._pose_discs
        P = se2.apply(np.asarray(pose, dtype=float), c)
        return bool(np.all(self.dfield.lower_bound(P) >= r))
