"""Fixed 2-D points and "which are within r of q" queries, on a uniform grid of buckets.

The planner asks two such questions in its hot paths (the goal shots: which
composed displacements end near the goal; the smoothing pass: which two-run
windows end near a target) over point sets built once per planning context.
:class:`BallGrid` answers them with a bucket grid (points sorted by cell, one
``searchsorted`` per cell row of the query's box) instead of a k-d tree, which
would cost an import of all of ``scipy.spatial`` (half a second) at start-up.
Results are the indices in ascending order, so callers that break ties by
order are deterministic.
"""
from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["BallGrid"]


class BallGrid:
    """Points ``(N, 2)`` in buckets of ``cell_m`` (default: about 4 points per occupied bucket)."""

    def __init__(self, points: ArrayLike, cell_m: float | None = None) -> None:
        P = np.asarray(points, dtype=float).reshape(-1, 2)
        self.points = P
        n = len(P)
        if n == 0:
            self.cell_m = 1.0
            self._x0 = self._y0 = 0.0
            self._w = self._h = 1
            self._keys = np.zeros(0, np.int64)
            self._order = np.zeros(0, np.int64)
            return
        x0, y0 = P.min(axis=0)
        x1, y1 = P.max(axis=0)
        if cell_m is None:
            area = max((x1 - x0) * (y1 - y0), 1e-12)
            cell_m = max(math.sqrt(4.0 * area / n), 1e-6)
        self.cell_m = float(cell_m)
        self._x0, self._y0 = float(x0), float(y0)
        self._w = int((x1 - x0) / self.cell_m) + 1
        self._h = int((y1 - y0) / self.cell_m) + 1
        cx = ((P[:, 0] - x0) / self.cell_m).astype(np.int64)
        cy = ((P[:, 1] - y0) / self.cell_m).astype(np.int64)
        keys = cy * self._w + cx
        self._order = np.argsort(keys, kind="stable")
        self._keys = keys[self._order]

    def __len__(self) -> int:
        return len(self.points)

    def query_ball_point(self, q: ArrayLike, r: float) -> NDArray[np.int64]:
        """Indices (ascending) of the points within ``r`` of ``q`` (a point ``(2,)``)."""
        if len(self._keys) == 0:
            return np.zeros(0, np.int64)
        qx, qy = float(np.asarray(q)[0]), float(np.asarray(q)[1])
        inv = 1.0 / self.cell_m
        c0 = max(0, int(math.floor((qx - r - self._x0) * inv)))
        c1 = min(self._w - 1, int(math.floor((qx + r - self._x0) * inv)))
        r0 = max(0, int(math.floor((qy - r - self._y0) * inv)))
        r1 = min(self._h - 1, int(math.floor((qy + r - self._y0) * inv)))
        if c0 > c1 or r0 > r1:
            return np.zeros(0, np.int64)
        rows = np.arange(r0, r1 + 1, dtype=np.int64) * self._w
        lo = np.searchsorted(self._keys, rows + c0, side="left")
        hi = np.searchsorted(self._keys, rows + c1, side="right")
        parts = [self._order[a:b] for a, b in zip(lo.tolist(), hi.tolist(), strict=True) if b > a]
        if not parts:
            return np.zeros(0, np.int64)
        cand = np.concatenate(parts)
        d = self.points[cand]
        ok = (d[:, 0] - qx) ** 2 + (d[:, 1] - qy) ** 2 <= r * r
        return np.sort(cand[ok])
