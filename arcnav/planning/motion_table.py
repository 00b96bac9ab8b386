"""The motion-model heuristic: the library's own obstacle-free cost-to-go, precomputed over a window.

The corridor heuristic (:class:`~arcnav.planning.heuristics.Heuristic`) asks only for room about
the body centre: for a robot that turns weakly (a minimum radius of 2-3 body lengths) it says
"almost there" at a goal one metre to the side, and the search floods every room it has to turn
round in. The motion table says how many cycles the library's own lattice needs on free ground:

* **what it holds**: ``T[d, b, iy, ix]`` (cycles, float32) for the relative pose
  ``(x, y, theta) = (ix - k, iy - k) cell_m, (b - bins / 2) 2 pi / bins`` in the goal's frame: the
  least cost (:class:`~arcnav.planning.costs.CostModel` cycle costs and direction switches; steering
  changes are not charged) of a sequence of successor primitives from that pose to the goal pose,
  whose first cycle has direction ``d`` (0 forward, 1 backward). Both directions, so three-point
  turns and reversing into place are in it;
* **how it is built**: one backward Dijkstra from the goal over the window (``(2 k + 1)^2`` cells x
  ``bins`` heading bins x 2), compiled (``arcnav.planning._core.build_motion_table``); a state keeps the
  continuous pose it was reached with (a hybrid search, as Nav2 Smac's and SBPL's tables do), so
  many cycles of rounding do not add up. It depends on the library's successors, the cost weights
  and the window only, never on a map: built once per library and options and kept in the disk
  cache (kind ``motion-table``) like the other preparation;
* **how it is looked up** (:meth:`MotionTable.query`): a search node reached by a cycle of
  direction ``b`` gets ``min(T[0] + switch(b, 0), T[1] + switch(b, 1))`` at its pose relative to the
  goal (bilinear in position between cell centres, the nearest heading bin: a table that steps by
  cells makes a weighted search wiggle), minimised over goal headings within the heading tolerance (sampled at the bin width), less
  the position tolerance, the corridor's slack and a cycle for the table's noise (:attr:`MotionQuery.tol_cycles`); for any goal
  heading the table ``A[d, iv, iu]`` of the goal's position in the robot's frame (the least ``T``
  over every heading) is used instead. Outside the window the table says 0: the corridor heuristic
  carries the search there. The search takes ``max(corridor, motion)`` (as Nav2 Smac and SBPL do).

It is a heuristic for the weighted search, not an exact bound: cells and bins round the pose by up
to half a cell and half a bin, which :attr:`MotionQuery.tol_cycles` mostly but not provably covers.
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from arcnav import se2
from arcnav.arrays import readonly
from arcnav.cache import DiskCache, pack_arrays, unpack_arrays

log = logging.getLogger(__name__)

__all__ = ["MotionTable", "MotionQuery", "window_half_m"]

_VERSION = 2


def window_half_m(r_min_m: float, step_m: float) -> float:
    """The window's half width (m): room for a turn round at the minimum radius, 3.5 to 10 m."""
    return float(min(10.0, max(3.5, 3.0 * min(r_min_m, 1e3) + 4.0 * step_m)))


@dataclass(frozen=True)
class MotionQuery:
    """The per-query look-up parameters (:meth:`MotionTable.query`): the goal, the goal headings, the tolerance."""

    gx: float
    gy: float
    any_heading: bool
    goal_cos: NDArray[np.float64]    # (m,) per sampled goal heading gth + psi: its cos, sin and the heading itself
    goal_sin: NDArray[np.float64]
    goal_theta: NDArray[np.float64]
    tol_cycles: float                # subtracted from every value (tolerance, slack and noise), cycles


@dataclass(frozen=True)
class MotionTable:
    """The obstacle-free cost-to-go of a library's lattice about the goal (module doc)."""

    cell_m: float
    k: int                      # the window is (2 k + 1) cells wide, centred on the goal
    bins: int
    direction_change_cost: float
    table: NDArray[np.float32]       # (2, bins, n, n)
    any_table: NDArray[np.float32]   # (2, n, n): any goal heading, by the goal's position in the robot frame

    @property
    def n(self) -> int:
        return 2 * self.k + 1

    @property
    def half_window_m(self) -> float:
        return self.k * self.cell_m

    @classmethod
    def build(cls, displacements: NDArray[np.float64], costs: NDArray[np.float64], backward: NDArray[np.bool_],
              direction_change_cost: float, cell_m: float, half_window_m: float, bins: int,
              disk_cache: DiskCache | None = None) -> MotionTable:
        """The table of successors ``displacements (n, 3)`` with cycle ``costs (n,)`` and ``backward (n,)`` flags.

        With ``disk_cache`` the table is kept on disk keyed by everything it depends on.
        """
        from arcnav.planning.core import load_core  # noqa: PLC0415  (the compiled module: only where needed)

        core = load_core()
        disp = np.ascontiguousarray(displacements, dtype=float)
        cost = np.ascontiguousarray(costs, dtype=float)
        bwd = np.ascontiguousarray(backward, dtype=np.int8)
        k = max(1, int(math.ceil(half_window_m / cell_m)))
        bins = int(bins)
        dc = float(direction_change_cost)

        def make() -> MotionTable:
            t = np.asarray(core.build_motion_table(disp, cost, bwd, dc, float(cell_m), k, bins), dtype=np.float32)
            t = _min_filter(t)
            return cls._of(float(cell_m), k, bins, dc, t, _any_heading(t, float(cell_m), k, bins))

        if disk_cache is None or not disk_cache.enabled:
            return make()
        material = {"disp": disp, "cost": cost, "bwd": bwd, "dir_change": dc, "cell_m": float(cell_m), "k": k,
                    "bins": bins, "core": str(core.SOURCE_HASH)}

        def decode(b: bytes) -> MotionTable:
            a = unpack_arrays(b, ("table", "any"))
            t = np.asarray(a["table"], dtype=np.float32)
            n = 2 * k + 1
            if t.shape != (2, bins, n, n) or np.shape(a["any"]) != (2, n, n):
                raise ValueError("not a motion table of these settings")
            return cls._of(float(cell_m), k, bins, dc, t, np.asarray(a["any"], dtype=np.float32))

        return disk_cache.get_or_build("motion-table", _VERSION, material, make,
                                       lambda m: pack_arrays({"table": m.table, "any": m.any_table}), decode)

    @classmethod
    def _of(cls, cell_m: float, k: int, bins: int, dc: float, table: NDArray[np.float32],
            any_table: NDArray[np.float32]) -> MotionTable:
        return cls(cell_m, k, bins, dc, readonly(np.ascontiguousarray(table), dtype=np.float32),
                   readonly(np.ascontiguousarray(any_table), dtype=np.float32))

    # -- look-up ----------------------------------------------------------------------------
    def query(self, goal: tuple[float, float, float], tol_xy_m: float, tol_theta_rad: float,
              step_m: float, any_heading: bool, slack_m: float = 0.0) -> MotionQuery:
        """The look-up parameters of one query (goal pose and tolerance; ``step_m`` the longest cycle).

        Every value is lowered by the position tolerance and ``slack_m`` (the corridor heuristic's own
        slack, so that in open space neither outbids the other by its rounding) in cycles, and by one
        cycle more: the table's own noise (the min filter's cell and bin) must not steer a weighted search
        off a straight line; where the table matters (a turn round) it exceeds the corridor by many cycles.
        """
        bw = 2.0 * math.pi / self.bins
        tol_cycles = (float(tol_xy_m) + float(slack_m)) / float(step_m) + 1.0
        if any_heading:
            th = np.array([float(goal[2])])
        else:
            m = max(1, int(math.ceil(float(tol_theta_rad) / bw)))
            th = float(goal[2]) + np.linspace(-float(tol_theta_rad), float(tol_theta_rad), 2 * m + 1)
        return MotionQuery(float(goal[0]), float(goal[1]), bool(any_heading),
                           readonly(np.cos(th)), readonly(np.sin(th)), readonly(th), float(tol_cycles))

    def spec(self, mq: MotionQuery) -> dict[str, Any]:
        """The compiled core's ``motion`` entry (:mod:`arcnav.planning.core`)."""
        return {"any_heading": mq.any_heading, "n": self.n, "k": self.k, "bins": self.bins,
                "inv_cell": 1.0 / self.cell_m, "inv_bin": self.bins / (2.0 * math.pi),
                "half_bin": math.pi / self.bins, "dir_change": self.direction_change_cost,
                "tol_cycles": mq.tol_cycles, "gx": mq.gx, "gy": mq.gy,
                "table": self.any_table if mq.any_heading else self.table,
                "goal_cos": mq.goal_cos, "goal_sin": mq.goal_sin, "goal_theta": mq.goal_theta}

    def _cell(self, a: float) -> int:
        return int(math.floor(a * (1.0 / self.cell_m) + 0.5)) + self.k

    def _lerp(self, d: int, b: int | None, x: float, y: float) -> float:
        """Bilinear in ``(x, y)`` between cell centres of plane ``d`` (and heading bin ``b``; None: the any-heading
        table); NaN outside the window; a corner no cycle reaches (inf) makes it the nearest cell's value."""
        n, k = self.n, self.k
        gx_ = x * (1.0 / self.cell_m) + float(k)
        gy_ = y * (1.0 / self.cell_m) + float(k)
        fx, fy = math.floor(gx_), math.floor(gy_)
        ix, iy = int(fx), int(fy)
        if ix < 0 or ix + 1 >= n or iy < 0 or iy + 1 >= n:
            return math.nan
        tx, ty = gx_ - fx, gy_ - fy
        plane = self.any_table[d] if b is None else self.table[d, b]
        v00, v01 = float(plane[iy, ix]), float(plane[iy, ix + 1])
        v10, v11 = float(plane[iy + 1, ix]), float(plane[iy + 1, ix + 1])
        if math.isinf(v00) or math.isinf(v01) or math.isinf(v10) or math.isinf(v11):
            return float(plane[iy + (0 if ty < 0.5 else 1), ix + (0 if tx < 0.5 else 1)])
        top = v00 + tx * (v01 - v00)
        bottom = v10 + tx * (v11 - v10)
        return top + ty * (bottom - top)

    def _either(self, b: int | None, x: float, y: float, bwd: int) -> float:
        """The lesser of the two first-cycle directions' values, a direction switch charged against ``bwd``."""
        dc = self.direction_change_cost
        f0, f1 = self._lerp(0, b, x, y), self._lerp(1, b, x, y)
        if math.isnan(f0):
            return math.nan
        a0 = f0 + (dc if bwd == 1 else 0.0)
        a1 = f1 + (dc if bwd == 0 else 0.0)
        return a0 if a0 < a1 else a1

    def cycles(self, mq: MotionQuery, x: float, y: float, th: float, ct: float, st: float, bwd: int) -> float:
        """The heuristic (cycles) of the pose ``(x, y, th)`` (``ct, st``: its cos and sin) reached by a cycle of
        direction ``bwd`` (1 backward, 0 forward, -1 none yet): the reference of the compiled look-up."""
        dx, dy = x - mq.gx, y - mq.gy
        best = math.inf
        if mq.any_heading:
            u = ct * (-dx) + st * (-dy)
            v = -st * (-dx) + ct * (-dy)
            best = self._either(None, u, v, bwd)
            if math.isnan(best):
                return 0.0
        else:
            inv_bin = self.bins / (2.0 * math.pi)
            for c, s, gt in zip(mq.goal_cos.tolist(), mq.goal_sin.tolist(), mq.goal_theta.tolist(), strict=True):
                rx = c * dx + s * dy
                ry = -s * dx + c * dy
                rth = float(se2.wrap_angle(th - gt))
                ib = int(math.floor((rth + math.pi) * inv_bin + 0.5)) % self.bins
                f = self._either(ib, rx, ry, bwd)
                if math.isnan(f):
                    return 0.0
                if f < best:
                    best = f
        v_ = best - mq.tol_cycles
        return v_ if v_ > 0.0 else 0.0

    def cost_to_go(self, rel_pose: tuple[float, float, float], direction: int | None = None) -> float:
        """The table's cost (cycles) from a pose relative to the goal frame, no tolerance subtracted (inf when
        unreached, nan outside the window); ``direction`` 0/1 fixes the first cycle's direction."""
        x, y, th = (float(v) for v in rel_pose)
        ix, iy = self._cell(x), self._cell(y)
        if not (0 <= ix < self.n and 0 <= iy < self.n):
            return math.nan
        ib = int(math.floor((float(se2.wrap_angle(th)) + math.pi) * self.bins / (2.0 * math.pi) + 0.5)) % self.bins
        vals = self.table[:, ib, iy, ix]
        return float(vals.min() if direction is None else vals[int(direction)])


def _min_filter(table: NDArray[np.float32]) -> NDArray[np.float32]:
    """The least value over each state's 3 x 3 cells x 3 heading bins (headings wrap round).

    A hybrid table steps: a chain of whole cycles from the goal visits some cells and skips the next
    one, which only a dearer sequence reaches (a straight chain of 0.30 m cycles on 0.156 m cells skips
    every other cell further out). The filter makes the value optimistic by about a cell and a bin instead.
    """
    out = table.copy()
    _, B, n, _ = table.shape
    p = np.pad(table, ((0, 0), (0, 0), (1, 1), (1, 1)), mode="edge")
    for db in (-1, 0, 1):
        r = np.roll(p, db, axis=1) if db else p
        for dy in (0, 1, 2):
            for dx in (0, 1, 2):
                np.minimum(out, r[:, :, dy:dy + n, dx:dx + n], out=out)
    return out


def _any_heading(table: NDArray[np.float32], cell_m: float, k: int, bins: int) -> NDArray[np.float32]:
    """``A[d, iv, iu]``: the least over heading bins ``b`` of ``T[d, b]`` at the pose whose goal position in the
    robot frame is the cell centre ``(u, v)``: the goal-frame position ``-R(theta_b) (u, v)``, bilinear (a
    gather, so neighbouring cells see the same smooth values)."""
    n = 2 * k + 1
    coords = (np.arange(n) - k) * cell_m
    U, V = np.meshgrid(coords, coords)           # [iv, iu]
    out = np.full((2, n, n), np.inf, dtype=np.float64)
    for b in range(bins):
        th = (b - bins // 2) * 2.0 * math.pi / bins
        c, s = math.cos(th), math.sin(th)
        x = -(c * U - s * V) / cell_m + k
        y = -(s * U + c * V) / cell_m + k
        x0, y0 = np.floor(x), np.floor(y)
        ok = (x0 >= 0) & (x0 + 1 < n) & (y0 >= 0) & (y0 + 1 < n)
        ix, iy = x0[ok].astype(np.int64), y0[ok].astype(np.int64)
        tx, ty = x[ok] - x0[ok], y[ok] - y0[ok]
        for d in (0, 1):
            P = table[d, b].astype(np.float64)
            v00, v01, v10, v11 = P[iy, ix], P[iy, ix + 1], P[iy + 1, ix], P[iy + 1, ix + 1]
            with np.errstate(invalid="ignore"):
                top = v00 + tx * (v01 - v00)
                val = top + ty * ((v10 + tx * (v11 - v10)) - top)
            val = np.where(np.isfinite(val), val, np.minimum(np.minimum(v00, v01), np.minimum(v10, v11)))
            flat = out[d][ok]
            out[d][ok] = np.minimum(flat, val)
    return out.astype(np.float32)
