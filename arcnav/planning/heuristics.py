"""Search heuristics: obstacle-aware 2-D distance and Reeds-Shepp/Dubins distance.

* :class:`CorridorGrid` (once per map and clearance radius): the map's cells
  (aggregated to about 0.25 m for fine maps) marked *passable* when some point
  inside has a clearance of at least ``radius_m`` -- an optimistic test, so a
  path of the body centre that keeps that clearance only crosses passable
  cells, and "no 8-connected passable path" proves the query unreachable.
* :meth:`CorridorGrid.distance_from` (once per query): Dijkstra from the goal
  over passable cells, 16-connected (knight moves only between passable cells
  on both sides of their midpoint) (:class:`~arcnav.planning.gridgraph.Graph`), metres, limited to the
  region a search can plausibly need (sized from the start's own distance;
  cells beyond get the limit, a lower bound).
* :meth:`CorridorGrid.fill_walls`: non-passable cells next to passable ones
  take their neighbours' distance plus a cell diagonal, so interpolation near
  walls stays finite (two rings; the rings are found once per grid).
* :class:`Heuristic`: ``max(2-D distance, curve distance) / step_m`` in gait
  cycles, minus the goal tolerance; the curve (Reeds-Shepp with backward
  cycles, Dubins without) at the library's minimum turning radius, computed by
  OMPL through :mod:`arcnav.planning.ompl_adapter`, near the goal only (far
  away the 2-D distance dominates anyway). With the motion table
  (:mod:`arcnav.planning.motion_table`, the default) the search takes
  ``max(2-D distance / step_m, motion table)`` and the curve term is dropped.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import NDArray

from arcnav.collision.search import DistanceField
from arcnav.planning.gridgraph import Graph
from arcnav.planning.motion_table import MotionQuery, MotionTable
from arcnav.se2 import PoseLike

__all__ = ["CorridorGrid", "Heuristic"]

# 16-connected moves (each undirected edge once): the grid distance overestimates a
# straight line by at most 2.8 % (8-connected: 8.2 %), so it ranks routes as the robot's
# cycle count does and a weighted search is not drawn onto octile staircases.
_MOVES = ((0, 1), (1, 0), (1, 1), (1, -1), (1, 2), (2, 1), (1, -2), (2, -1))
_KNIGHT_VIA = {(1, 2): ((0, 1), (1, 1)), (2, 1): ((1, 0), (1, 1)),
               (1, -2): ((0, -1), (1, -1)), (2, -1): ((1, 0), (1, -1))}


def _dijkstra(graph: Graph, source: int, limit: float = np.inf) -> NDArray[np.float64]:
    """Dijkstra distances from one node (``inf`` beyond ``limit``)."""
    return graph.dijkstra(source, limit)


def _dilate3(a: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """Binary dilation by a 3 x 3 square (outside the array counts as false)."""
    H, W = a.shape
    p = np.pad(a, 1, constant_values=False)
    out = np.zeros_like(a)
    for dr in (0, 1, 2):
        for dc in (0, 1, 2):
            out |= p[dr:dr + H, dc:dc + W]
    return out


def _min3(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """3 x 3 minimum filter, the edge repeated outside."""
    H, W = a.shape
    p = np.pad(a, 1, mode="edge")
    out = a.copy()
    for dr in (0, 1, 2):
        for dc in (0, 1, 2):
            np.minimum(out, p[dr:dr + H, dc:dc + W], out=out)
    return out


@dataclass(frozen=True)
class CorridorGrid:
    """Passable cells for the body centre at a clearance ``radius_m`` (see module doc).

    ``passable`` is ``(Hc, Wc)`` with row 0 at the bottom; cell ``(r, c)``
    covers ``[ox + c cell_m, ...)`` with ``(ox, oy) = origin_xy_m``.
    """

    origin_xy_m: tuple[float, float]
    cell_m: float
    radius_m: float
    passable: NDArray[np.bool_]
    ids: NDArray[np.int64]
    graph: Graph

    @classmethod
    def build(cls, dfield: DistanceField, map_resolution_m: float, radius_m: float, target_cell_m: float = 0.25) -> CorridorGrid:
        s_map = max(1, int(round(map_resolution_m / dfield.h_m)))  # sub-cells per map cell
        agg = max(1, int(math.floor(target_cell_m / map_resolution_m + 1e-9)))
        b = s_map * agg
        f = np.asarray(dfield.field)
        H, W = f.shape[0] // b, f.shape[1] // b
        pooled = f[: H * b, : W * b].reshape(H, b, W, b).max(axis=(1, 3))
        upper = pooled + dfield.h_m / math.sqrt(2.0)  # clearance upper bound anywhere in the cell
        passable = upper >= radius_m
        ids = -np.ones((H, W), dtype=np.int64)
        n = int(passable.sum())
        ids[passable] = np.arange(n)
        cell = dfield.h_m * b
        r, c = np.nonzero(passable)
        src, dst, wt = [], [], []
        for dr, dc in _MOVES:
            r2, c2 = r + dr, c + dc
            ok = (r2 >= 0) & (r2 < H) & (c2 >= 0) & (c2 < W)
            ok[ok] &= passable[r2[ok], c2[ok]]
            if abs(dr) + abs(dc) == 3:
                # a knight move crosses the two cells beside its segment's midpoint: both must be passable
                (ar, ac), (br, bc) = _KNIGHT_VIA[(dr, dc)]
                ok[ok] &= passable[r[ok] + ar, c[ok] + ac] & passable[r[ok] + br, c[ok] + bc]
            ww = math.hypot(dr, dc)
            src.append(ids[r[ok], c[ok]])
            dst.append(ids[r2[ok], c2[ok]])
            wt.append(np.full(int(ok.sum()), ww * cell))
        graph = Graph.from_edges(n, np.concatenate(src), np.concatenate(dst), np.concatenate(wt), symmetric=True)
        passable.setflags(write=False)
        ids.setflags(write=False)
        return cls(dfield.origin_xy_m, cell, float(radius_m), passable, ids, graph)

    @cached_property
    def _wall_rings(self) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
        """Flat indices (in the grid padded by one cell) of the two rings of non-passable cells
        around the passable ones, and of each ring cell's 3 x 3 neighbourhood."""
        H, W = self.passable.shape
        P = np.pad(self.passable, 1, constant_values=False)
        off = np.array([dr * (W + 2) + dc for dr in (-1, 0, 1) for dc in (-1, 0, 1)], dtype=np.int64)
        near1 = _dilate3(P) & ~P
        near1[0, :] = near1[-1, :] = near1[:, 0] = near1[:, -1] = False  # the padding itself
        near2 = _dilate3(near1) & ~P & ~near1
        near2[0, :] = near2[-1, :] = near2[:, 0] = near2[:, -1] = False
        r1 = np.flatnonzero(near1.ravel())
        r2 = np.flatnonzero(near2.ravel())
        return r1, r1[:, None] + off[None, :], r2, r2[:, None] + off[None, :]

    def fill_walls(self, dist: NDArray[np.float64], big: float = 1e9) -> NDArray[np.float64]:
        """``dist (H, W)`` with non-finite cells set to ``big``, then two rings of them around
        the finite ones set to the least 3 x 3 neighbour plus a cell diagonal (one ring at a time)."""
        d = np.array(dist, dtype=float)
        bad = ~np.isfinite(d)
        d[bad] = big
        diag = self.cell_m * math.sqrt(2.0)
        if bad[self.passable].any():  # unreached passable cells: the rings differ, filter the whole grid
            for _ in range(2):
                nb = _min3(d) + diag
                fill = (d >= big) & (nb < big)
                d[fill] = nb[fill]
            return d
        H, W = d.shape
        f = np.pad(d, 1, constant_values=big).ravel()
        r1, n1, r2, n2 = self._wall_rings
        for ring, nbr in ((r1, n1), (r2, n2)):
            v = f[nbr].min(axis=1) + diag
            f[ring] = np.where(v < big, v, big)
        return f.reshape(H + 2, W + 2)[1:-1, 1:-1].copy()

    def cell_of(self, xy: NDArray[np.float64]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        p = np.asarray(xy, dtype=float)
        c = np.floor((p[..., 0] - self.origin_xy_m[0]) / self.cell_m).astype(np.int64)
        r = np.floor((p[..., 1] - self.origin_xy_m[1]) / self.cell_m).astype(np.int64)
        H, W = self.passable.shape
        return np.clip(r, 0, H - 1), np.clip(c, 0, W - 1)

    def distance_from(self, goal_xy: tuple[float, float], start_xy: tuple[float, float] | None = None) -> NDArray[np.float64]:
        """Grid distance (m) from the goal to every cell; ``inf`` where not reached.

        With ``start_xy`` the search is limited to what can matter for that
        start (see the comment in the body); cells beyond the limit get the
        limit, which is a lower bound of their distance.
        """
        H, W = self.passable.shape
        gr, gc = self.cell_of(np.array(goal_xy))
        gid = int(self.ids[gr, gc])
        out = np.full((H, W), np.inf)
        if gid < 0:
            return out
        limit = np.inf
        if start_xy is None:
            d = _dijkstra(self.graph, gid)
        else:
            # What can matter for a search from the start: cells up to a little more than the
            # start's own distance d_s (weighted A* does not expand cells whose cost-to-go exceeds
            # the path's cost; beyond the limit the value `limit` is still a lower bound). The
            # first pass guesses d_s from the straight line e; when the start is farther than the
            # guess allows for (a detour) the pass is redone to 1.25 d_s + 8 m, and unlimited when
            # the start is not reached at all.
            sr, sc = self.cell_of(np.array(start_xy))
            sid = int(self.ids[sr, sc])
            e = math.hypot(start_xy[0] - goal_xy[0], start_xy[1] - goal_xy[1])
            limit = 1.25 * e + 8.0
            d = _dijkstra(self.graph, gid, limit)
            d_s = float(d[sid]) if sid >= 0 else math.inf
            if not math.isfinite(d_s):
                limit = 3.0 * e + 20.0
                d = _dijkstra(self.graph, gid, limit)
                d_s = float(d[sid]) if sid >= 0 else math.inf
                if not math.isfinite(d_s):
                    d = _dijkstra(self.graph, gid)
                    limit = np.inf
            if math.isfinite(limit) and 1.1 * d_s + 4.0 > limit:
                limit = 1.25 * d_s + 8.0
                d = _dijkstra(self.graph, gid, limit)
        out[self.passable] = d
        if np.isfinite(limit):
            # cells beyond the limit are at least `limit` away: a valid lower bound
            out[self.passable & ~np.isfinite(out)] = limit
        return out


class Heuristic:
    """Cost-to-go estimate in gait cycles for poses ``(K, 3)``.

    ``h = max(d2d, curve) / step_m - tol_cycles`` (``step_m``: metres per cycle of cost at best, the
    successors' greatest chord / cost, which the search passes), where ``d2d`` is the
    corridor-grid distance from the goal (minus the grid's cell diagonal, so
    it does not overestimate by the cell quantisation) and ``curve`` the
    Reeds-Shepp/Dubins distance to the goal pose at the minimum radius,
    evaluated only within ``curve_window_m`` of the goal and only when the goal
    heading is constrained.
    """

    def __init__(self, grid: CorridorGrid, dist2d: NDArray[np.float64], goal: tuple[float, float, float],
                 step_m: float, tol_xy_m: float, tol_theta_rad: float,
                 curve_distance: Callable[[PoseLike, PoseLike], float] | None,
                 r_min_m: float, curve_window_m: float, motion: tuple[MotionTable, MotionQuery] | None = None) -> None:
        self.grid = grid
        # the motion table (:mod:`.motion_table`): the search takes max(this heuristic, the table's); it
        # replaces the Reeds-Shepp/Dubins term, which only knows the minimum radius
        self.motion = motion
        self.goal = np.asarray(goal, dtype=float)
        self._goal_t = tuple(float(v) for v in self.goal)
        self.inv_step = 1.0 / step_m
        self.slack_m = grid.cell_m * math.sqrt(2.0) + tol_xy_m
        self.curve = curve_distance if (tol_theta_rad < math.pi and motion is None) else None
        self.curve_slack_m = tol_xy_m + tol_theta_rad * r_min_m
        self.window2 = curve_window_m ** 2
        # Fill non-passable cells with the distance of their passable neighbours
        # (plus one cell) so bilinear interpolation near walls stays finite, then
        # pad by one cell: lookups need no bounds checks.
        self.dist2d = np.pad(grid.fill_walls(dist2d), 1, mode="edge")
        # cell-centre coordinates of the padded grid: centre of padded cell (r, c) is at
        # origin + (c - 1 + 0.5) cell
        self._u0 = grid.origin_xy_m[0] - 0.5 * grid.cell_m
        self._v0 = grid.origin_xy_m[1] - 0.5 * grid.cell_m
        self._inv_cell = 1.0 / grid.cell_m
        # per cell (r, c): f(r, c), f(r, c+1) - f(r, c), f(r+1, c), f(r+1, c+1) - f(r+1, c) (edge repeated)
        a = np.pad(self.dist2d, ((0, 1), (0, 1)), mode="edge")
        Hd, Wd = self.dist2d.shape
        self._corners = np.stack([a[:-1, :-1], a[:-1, 1:] - a[:-1, :-1], a[1:, :-1], a[1:, 1:] - a[1:, :-1]],
                                 axis=-1).reshape(Hd * Wd, 4)
        self._corner_w = Wd
        self._hi = (float(Hd - 1), float(Wd - 1))

    def motion_cycles(self, x: float, y: float, th: float, ct: float, st: float, bwd: int) -> float:
        """The motion table's heuristic (cycles) of a pose reached by a cycle of direction ``bwd`` (0 when off)."""
        if self.motion is None:
            return 0.0
        table, mq = self.motion
        return table.cycles(mq, x, y, th, ct, st, bwd)

    def motion_spec(self) -> dict[str, Any] | None:
        """The compiled core's ``motion`` entry (None without a motion table)."""
        if self.motion is None:
            return None
        table, mq = self.motion
        return table.spec(mq)

    def distance_m(self, xy: NDArray[np.float64]) -> NDArray[np.float64]:
        """Bilinearly interpolated corridor distance (m) at points ``(K, 2)``."""
        return self._distance_xy(xy[:, 0], xy[:, 1])

    def _distance_xy(self, x: NDArray[np.float64], y: NDArray[np.float64]) -> NDArray[np.float64]:
        # bilinear on the padded grid, coordinates outside it clamped to its edge (the search calls
        # this once per expansion: one gather of the four corners from a table built per query)
        hi_v, hi_u = self._hi
        v = np.clip((y - self._v0) * self._inv_cell, 0.0, hi_v)
        u = np.clip((x - self._u0) * self._inv_cell, 0.0, hi_u)
        r = v.astype(np.intp)
        c = u.astype(np.intp)
        fr = v - r
        fc = u - c
        q = self._corners[r * self._corner_w + c]
        top = q[..., 0] + fc * q[..., 1]
        bottom = q[..., 2] + fc * q[..., 3]
        d: NDArray[np.float64] = top + fr * (bottom - top)
        return d

    def __call__(self, poses: NDArray[np.float64]) -> NDArray[np.float64]:
        p = np.asarray(poses, dtype=float).reshape(-1, 3)
        return self.of_xyt(p[:, 0], p[:, 1], p[:, 2])

    def of_xyt(self, x: NDArray[np.float64], y: NDArray[np.float64], theta: NDArray[np.float64]) -> NDArray[np.float64]:
        """The heuristic of poses given as coordinate arrays ``x, y, theta (K,)`` (cycles)."""
        d = self._distance_xy(x, y) - self.slack_m
        if self.curve is not None:
            dx = x - self.goal[0]
            dy = y - self.goal[1]
            near = np.flatnonzero(dx * dx + dy * dy < self.window2)
            if near.size:
                g = self._goal_t
                for i in near.tolist():
                    dc = self.curve((float(x[i]), float(y[i]), float(theta[i])), g) - self.curve_slack_m
                    if dc > d[i]:
                        d[i] = dc
        return np.maximum(d, 0.0) * self.inv_step
