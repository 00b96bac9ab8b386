"""A heading-aware corridor: where the body fits, and in which headings (for the search heuristic).

The 2-D corridor (:class:`~arcnav.planning.heuristics.CorridorGrid`) only asks
for room about the body centre, so in front of a door every heading looks as
good as the one the body can actually pass in, and the search floods the room
looking for the approach. :class:`PoseCorridor` adds the heading: a coarse
grid of states ``(row, col, heading bin)`` (about 0.2 m x 0.2 m x 11.25 deg),
a state being *maybe free* unless the body (the straight gait's undulating
body, as a disc cover) surely collides at every pose the state stands for.
The test is optimistic (sound in that direction): a disc at body offset ``q``
moves by at most ``delta = cell / sqrt 2 + |q| bin / 2`` over the state's
poses, so the state is blocked only if some disc has clearance below
``r - delta`` at the state's nominal pose.

Moves between states are short arcs, forward (and backward, charged the
planner's backward factor, when backward cycles are allowed) with a heading
change of at most one bin, no sharper than the library's minimum radius
allows (a turn sharper than that is not a move). :meth:`PoseCorridor.distance_to`
runs one Dijkstra (scipy) from the goal's states over the reversed moves and
returns a cost-to-go in metres of travel per state; :meth:`PoseCorridor.lookup`
reads it for poses (the best of the neighbouring states, minus a slack for
the quantisation), so it stays a guide that does not overstate much: the
search uses ``max`` of it and the existing heuristic, and never uses it to
declare a query unreachable (an infinite value falls back to the 2-D one).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

__all__ = ["PoseCorridor"]


@dataclass(frozen=True)
class _Moves:
    """Per start bin: the moves (end cell offset, end bin, length)."""

    dr: NDArray[np.int64]    # (B, M)
    dc: NDArray[np.int64]
    db: NDArray[np.int64]    # heading change in bins
    length: NDArray[np.float64]
    cost_factor: NDArray[np.float64]


def _moves(bins: int, cell_m: float, r_min_m: float, backward: bool, backward_factor: float) -> _Moves:
    """Arc moves from each heading bin whose end lands near a cell centre (rounding error below a third of a cell)."""
    dth = 2.0 * math.pi / bins
    rows = []
    for b in range(bins):
        th = b * dth
        row = []
        for sign, factor in ((1.0, 1.0),) + (((-1.0, backward_factor),) if backward else ()):
            for turn in (-1, 0, 1):
                best = None
                for k in np.arange(1.5, 4.01, 0.25):
                    L = k * cell_m
                    if turn and L / dth < r_min_m:   # sharper than the library can turn
                        continue
                    if turn == 0:
                        ex, ey = math.cos(th) * L, math.sin(th) * L
                    else:
                        R = L / dth
                        # arc of angle turn*dth: chord at the mean heading
                        chord = 2.0 * R * math.sin(dth / 2.0)
                        ex = math.cos(th + turn * dth / 2.0) * chord
                        ey = math.sin(th + turn * dth / 2.0) * chord
                    ex, ey = sign * ex, sign * ey
                    ic, ir = round(ex / cell_m), round(ey / cell_m)
                    err = math.hypot(ex - ic * cell_m, ey - ir * cell_m)
                    if best is None or err < best[0] - 1e-9:
                        best = (err, ir, ic, L)
                if best is None or best[0] > cell_m / 3.0:
                    continue
                _, ir, ic, L = best
                row.append((ir, ic, turn, L, factor))
        rows.append(row)
    m = max(len(r) for r in rows)
    dr = np.zeros((bins, m), np.int64)
    dc = np.zeros((bins, m), np.int64)
    db = np.zeros((bins, m), np.int64)
    ln = np.full((bins, m), np.inf)
    cf = np.ones((bins, m))
    for b, r in enumerate(rows):
        for j, (ir, ic, t, L, f) in enumerate(r):
            dr[b, j], dc[b, j], db[b, j], ln[b, j], cf[b, j] = ir, ic, t, L, f
    return _Moves(dr, dc, db, ln, cf)


class PoseCorridor:
    """States ``(row, col, bin)`` where the body may fit, and the moves between them (module doc)."""

    def __init__(self, free: NDArray[np.bool_], origin_xy_m: tuple[float, float], cell_m: float, bins: int,
                 moves: _Moves) -> None:
        self.free = free                      # (H, W, B)
        self.origin_xy_m = origin_xy_m
        self.cell_m = float(cell_m)
        self.bins = int(bins)
        self.moves = moves
        H, W, B = free.shape
        self.shape = (H, W, B)
        self._graph_rev = self._build_graph()

    @classmethod
    def build(cls, dfield: Any, bounds: tuple[float, float, float, float], disc_centres: NDArray[np.float64],
              disc_radii: NDArray[np.float64], r_min_m: float, backward: bool, backward_factor: float = 1.5,
              cell_m: float = 0.2, bins: int = 32) -> PoseCorridor:
        """From the map's distance field and the body's disc cover (centres in the body frame, radii)."""
        x0, y0, x1, y1 = bounds
        W = max(1, int(math.ceil((x1 - x0) / cell_m)))
        H = max(1, int(math.ceil((y1 - y0) / cell_m)))
        xs = x0 + (np.arange(W) + 0.5) * cell_m
        ys = y0 + (np.arange(H) + 0.5) * cell_m
        th = np.arange(bins) * (2.0 * math.pi / bins)
        c = np.asarray(disc_centres, float)
        rad = np.asarray(disc_radii, float)
        reach = np.hypot(c[:, 0], c[:, 1])
        delta = cell_m / math.sqrt(2.0) + reach * (math.pi / bins)   # half a bin of rotation
        need = rad - delta - dfield.slack_m                          # clearance below this: surely blocked
        free = np.ones((H, W, bins), dtype=bool)
        X, Y = np.meshgrid(xs, ys)                                   # (H, W)
        for b in range(bins):
            cs, sn = math.cos(th[b]), math.sin(th[b])
            wx = c[:, 0] * cs - c[:, 1] * sn
            wy = c[:, 0] * sn + c[:, 1] * cs
            ok = np.ones((H, W), dtype=bool)
            for i in np.argsort(-need):                              # the most demanding discs first
                if need[i] <= 0:
                    break
                pts = np.stack([X + wx[i], Y + wy[i]], axis=-1)
                clear = dfield.lower_bound(pts) + dfield.slack_m    # the sampled clearance (an upper bound - slack)
                ok &= clear >= need[i]
            free[:, :, b] = ok
        moves = _moves(bins, cell_m, r_min_m, backward, backward_factor)
        return cls(free, (x0, y0), cell_m, bins, moves)

    def _build_graph(self) -> Any:
        H, W, B = self.shape
        mv = self.moves
        idx = np.arange(H * W * B).reshape(H, W, B)
        src, dst, wt = [], [], []
        rr, cc = np.meshgrid(np.arange(H), np.arange(W), indexing="ij")
        for b in range(B):
            for j in range(mv.dr.shape[1]):
                L = mv.length[b, j]
                if not np.isfinite(L):
                    continue
                r2, c2, b2 = rr + mv.dr[b, j], cc + mv.dc[b, j], (b + mv.db[b, j]) % B
                ok = (r2 >= 0) & (r2 < H) & (c2 >= 0) & (c2 < W)
                ok &= self.free[:, :, b]
                ok[ok] &= self.free[r2[ok], c2[ok], b2]
                # the move's middle must be maybe free too (a door's wall between two free states)
                rm = np.clip(np.rint(rr + 0.5 * mv.dr[b, j]).astype(np.int64), 0, H - 1)
                cm = np.clip(np.rint(cc + 0.5 * mv.dc[b, j]).astype(np.int64), 0, W - 1)
                ok &= self.free[rm, cm, b] | self.free[rm, cm, b2]
                s = idx[:, :, b][ok]
                d = idx[r2[ok], c2[ok], b2]
                src.append(s)
                dst.append(d)
                wt.append(np.full(s.size, L * mv.cost_factor[b, j]))
        s = np.concatenate(src) if src else np.zeros(0, np.int64)
        d = np.concatenate(dst) if dst else np.zeros(0, np.int64)
        w = np.concatenate(wt) if wt else np.zeros(0)
        n = H * W * B
        # reversed: Dijkstra from the goal gives each state's cost to reach the goal
        return csr_matrix((w, (d, s)), shape=(n, n))

    def state_of(self, x: NDArray[np.float64], y: NDArray[np.float64], th: NDArray[np.float64]):
        c = np.floor((np.asarray(x) - self.origin_xy_m[0]) / self.cell_m).astype(np.int64)
        r = np.floor((np.asarray(y) - self.origin_xy_m[1]) / self.cell_m).astype(np.int64)
        b = np.rint(np.mod(np.asarray(th), 2.0 * math.pi) / (2.0 * math.pi / self.bins)).astype(np.int64) % self.bins
        H, W, _ = self.shape
        return np.clip(r, 0, H - 1), np.clip(c, 0, W - 1), b

    def distance_to(self, goal_xy: tuple[float, float], tol_xy_m: float, goal_theta: float | None = None,
                    tol_theta_rad: float = math.pi, limit_m: float = math.inf) -> NDArray[np.float64]:
        """Cost-to-go (m of travel, backward moves charged) of every state ``(H, W, B)``; inf where unknown."""
        H, W, B = self.shape
        xs = self.origin_xy_m[0] + (np.arange(W) + 0.5) * self.cell_m
        ys = self.origin_xy_m[1] + (np.arange(H) + 0.5) * self.cell_m
        X, Y = np.meshgrid(xs, ys)
        near = np.hypot(X - goal_xy[0], Y - goal_xy[1]) <= max(tol_xy_m, self.cell_m / math.sqrt(2.0))
        r, c = np.nonzero(near)
        th = np.arange(B) * (2.0 * math.pi / B)
        if goal_theta is None or tol_theta_rad >= math.pi:
            bsel = np.arange(B)
        else:
            dd = np.abs((th - goal_theta + math.pi) % (2.0 * math.pi) - math.pi)
            bsel = np.flatnonzero(dd <= tol_theta_rad + math.pi / B)
        idx = (r[:, None] * W + c[:, None]) * B + bsel[None, :]
        idx = idx.ravel()
        if idx.size == 0:
            return np.full((H, W, B), np.inf)
        d = dijkstra(self._graph_rev, directed=True, indices=idx, min_only=True,
                     limit=limit_m if math.isfinite(limit_m) else np.inf)
        return np.asarray(d).reshape(H, W, B)

    def lookup(self, dist: NDArray[np.float64], x: NDArray[np.float64], y: NDArray[np.float64],
               th: NDArray[np.float64]) -> NDArray[np.float64]:
        """The cost-to-go (m) at poses: the best of the 2 x 2 neighbouring cells and the 2 nearest bins, minus slack."""
        H, W, B = self.shape
        u = (np.asarray(x) - self.origin_xy_m[0]) / self.cell_m - 0.5
        v = (np.asarray(y) - self.origin_xy_m[1]) / self.cell_m - 0.5
        c0 = np.clip(np.floor(u).astype(np.int64), 0, W - 1)
        r0 = np.clip(np.floor(v).astype(np.int64), 0, H - 1)
        c1, r1 = np.minimum(c0 + 1, W - 1), np.minimum(r0 + 1, H - 1)
        fb = np.mod(np.asarray(th), 2.0 * math.pi) / (2.0 * math.pi / B)
        b0 = np.floor(fb).astype(np.int64) % B
        b1 = (b0 + 1) % B
        best = np.full(np.shape(u), np.inf)
        for r in (r0, r1):
            for c in (c0, c1):
                for b in (b0, b1):
                    best = np.minimum(best, dist[r, c, b])
        return best - self.cell_m * math.sqrt(2.0)
