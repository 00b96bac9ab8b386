"""Narrow passages (doors) as gates the planner crosses analytically.

**Finding them** (:func:`find_gates`, once per map): the free space's medial
axis (cells whose nearest obstacle points, from ``scipy.ndimage``'s feature
transform, lie on opposite sides: at least ``min_separation`` times the
clearance apart) where the clearance is between the body's half-width
(narrower: nothing can pass) and ``max_half_width_m`` (wider: the search
passes without help). Connected pieces of it are passages; each becomes a
:class:`Gate`: its narrowest point, the axis (the direction along which the
clearance grows fastest from there, i.e. into the open on both sides), its
clear width (twice the clearance there) and its length along the axis (how
far the clearance stays narrow).

**Using them** (:func:`route_gates`, per query): the gates the 2-D corridor
route from the start to the goal passes through, in order, each oriented the
way the route crosses it. The planner then plans to a pose a body length before
each gate, crosses it with whole cycles tracking the straight line through it
(:func:`crossing`), and goes on from the far side (:mod:`arcnav.planning.planner`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

__all__ = ["Gate", "find_gates", "route_gates"]


@dataclass(frozen=True)
class Gate:
    """A narrow passage: centre (m), axis angle (rad, the passage's direction), clear width and length (m)."""

    x: float
    y: float
    axis_rad: float
    width_m: float
    length_m: float

    def oriented(self, forward: bool) -> Gate:
        if forward:
            return self
        a = self.axis_rad + math.pi
        return Gate(self.x, self.y, (a + math.pi) % (2 * math.pi) - math.pi, self.width_m, self.length_m)

    def pose_at(self, s_m: float) -> tuple[float, float, float]:
        """The pose ``s_m`` along the axis from the centre (negative: before it), heading along the axis."""
        return (self.x + s_m * math.cos(self.axis_rad), self.y + s_m * math.sin(self.axis_rad), self.axis_rad)


def _clearance(occ: NDArray[np.bool_], res: float) -> tuple[NDArray[np.float64], NDArray[Any]]:
    """Distance (m) of every cell centre to the nearest occupied cell's edge, and that cell's indices."""
    padded = np.pad(occ, 1, constant_values=True)
    d, ind = ndimage.distance_transform_edt(~padded, return_indices=True)
    d = d[1:-1, 1:-1] * res - 0.5 * res
    ind = ind[:, 1:-1, 1:-1] - 1
    return d, ind


def find_gates(occupied: NDArray[np.bool_], origin_xy_m: tuple[float, float], resolution_m: float,
               min_half_width_m: float, max_half_width_m: float, min_separation: float = 1.6,
               max_length_m: float = 3.0) -> list[Gate]:
    """The map's narrow passages (module doc). ``occupied`` is ``(H, W)``, row 0 at the bottom."""
    occ = np.asarray(occupied, dtype=bool)
    res = float(resolution_m)
    d, ind = _clearance(occ, res)
    H, W = occ.shape
    free = ~occ
    band = free & (d >= min_half_width_m) & (d <= max_half_width_m)
    if not band.any():
        return []
    # medial axis: a neighbour's nearest obstacle point far from this cell's (obstacles on both sides)
    fr, fc = ind[0], ind[1]
    ridge = np.zeros_like(band)
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        r2 = np.clip(np.arange(H)[:, None] + dr, 0, H - 1)
        c2 = np.clip(np.arange(W)[None, :] + dc, 0, W - 1)
        sep = np.hypot(fr - fr[r2, c2], fc - fc[r2, c2]) * res
        ridge |= sep >= min_separation * np.maximum(d, res)
    ridge &= band
    labels, n = ndimage.label(ridge, structure=np.ones((3, 3), bool))
    gates: list[Gate] = []
    ox, oy = origin_xy_m
    dirs = np.linspace(0.0, math.pi, 36, endpoint=False)
    ts = np.linspace(0.2, 1.2, 11)
    for k in range(1, n + 1):
        rr, cc = np.nonzero(labels == k)
        if rr.size < 2:
            continue
        j = int(np.argmin(d[rr, cc]))
        r0, c0 = int(rr[j]), int(cc[j])
        x0, y0 = ox + (c0 + 0.5) * res, oy + (r0 + 0.5) * res
        # the axis: the direction (both ways) along which the clearance grows the most
        best, axis = -1.0, 0.0
        for a in dirs:
            tot = 0.0
            for sgn in (1.0, -1.0):
                px = x0 + sgn * ts * math.cos(a)
                py = y0 + sgn * ts * math.sin(a)
                ci = np.clip(((px - ox) / res).astype(np.int64), 0, W - 1)
                ri = np.clip(((py - oy) / res).astype(np.int64), 0, H - 1)
                tot += float(np.sum(np.where(occ[ri, ci], -1.0, d[ri, ci])))
            if tot > best:
                best, axis = tot, float(a)
        # length: how far along the axis the clearance stays at most max_half_width
        along = np.arange(-max_length_m, max_length_m + 1e-9, res)
        px, py = x0 + along * math.cos(axis), y0 + along * math.sin(axis)
        ci = np.clip(((px - ox) / res).astype(np.int64), 0, W - 1)
        ri = np.clip(((py - oy) / res).astype(np.int64), 0, H - 1)
        narrow = ~occ[ri, ci] & (d[ri, ci] <= max_half_width_m)
        mid = len(along) // 2
        lo = mid
        while lo > 0 and narrow[lo - 1]:
            lo -= 1
        hi = mid
        while hi < len(along) - 1 and narrow[hi + 1]:
            hi += 1
        length = float(along[hi] - along[lo])
        if length > 2.0 * max_length_m - 2 * res:  # a long narrow corridor, not a door: the search handles it
            continue
        centre_s = 0.5 * (along[hi] + along[lo])
        # a passage opens out at both ends (a room's corner, a dead end, does not)
        ends = []
        for s_end in (along[lo] - 0.3, along[hi] + 0.3):
            ex, ey = x0 + s_end * math.cos(axis), y0 + s_end * math.sin(axis)
            ce, re_ = int((ex - ox) / res), int((ey - oy) / res)
            ends.append(0 <= re_ < H and 0 <= ce < W and not occ[re_, ce] and d[re_, ce] > max_half_width_m)
        if not all(ends):
            continue
        gates.append(Gate(x0 + centre_s * math.cos(axis), y0 + centre_s * math.sin(axis),
                          (axis + math.pi) % (2 * math.pi) - math.pi, 2.0 * float(d[r0, c0]), length))
    return gates


def route_gates(gates: list[Gate], route_xy: NDArray[np.float64], near_m: float) -> list[Gate]:
    """The gates ``route_xy (N, 2)`` passes within ``near_m`` of, in route order, oriented along the route."""
    route = np.asarray(route_xy, dtype=float)
    if len(route) < 2 or not gates:
        return []
    hits = []
    for g in gates:
        dd = np.hypot(route[:, 0] - g.x, route[:, 1] - g.y)
        i = int(np.argmin(dd))
        if dd[i] > near_m:
            continue
        i0, i1 = max(0, i - 3), min(len(route) - 1, i + 3)
        v = route[i1] - route[i0]
        fwd = v[0] * math.cos(g.axis_rad) + v[1] * math.sin(g.axis_rad) >= 0.0
        hits.append((i, g.oriented(fwd)))
    hits.sort(key=lambda t: t[0])
    return [g for _, g in hits]
