"""Goal connection with whole gait cycles: continuous A3 shots and curve tracking.

Whole cycles cannot land exactly on a goal pose, so the last cycles use a
continuous A3 between library entries (linear interpolation, the plan
format's rule) chosen so that the last cycle ends inside the goal tolerance:

* :func:`one_shot` -- from a pose, ``n = 1 .. n_max`` cycles of one constant
  continuous A3 (each direction allowed) that end within the tolerance;
  vectorised over a fine A3 grid.
* :func:`track_reference` -- follow a reference curve (an OMPL Reeds-Shepp or
  Dubins connection, or a geometric planner's path) with whole cycles, picking
  per cycle the continuous A3 whose end pose best matches the curve one cycle
  ahead, and finish with :func:`one_shot`. The caller verifies the result.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import NDArray

from arcnav import se2
from arcnav.planning.ballgrid import BallGrid
from arcnav.planning.goal import GoalRegion
from arcnav.primitives.control import BACKWARD, FORWARD, Control, Direction
from arcnav.primitives.interpolation import DisplacementTable, LibraryIndex, displacement_table
from arcnav.primitives.library import PrimitiveLibrary
from arcnav.se2 import PoseLike

__all__ = ["MAX_POWER", "FineTable", "one_shot", "track_reference"]

MAX_POWER = 16  # cycles of one constant A3 whose displacement each FineTable keeps


@dataclass(frozen=True)
class FineTable:
    """Displacements of a fine A3 grid (one ``k1``, one direction).

    ``disp[i]`` is one cycle at ``a3_deg[i]`` (linear interpolation between
    library entries, the plan format's rule); ``powers[m - 1, i]`` is ``m``
    cycles of it composed (``1 <= m <= MAX_POWER``), so "n cycles of one A3
    from a pose" is a single batched composition.
    """

    direction: Direction
    k1: float
    a3_deg: NDArray[np.float64]
    disp: NDArray[np.float64]
    powers: NDArray[np.float64]

    @classmethod
    def build(cls, lib: PrimitiveLibrary | LibraryIndex, k1: float, direction: Direction,
              step_deg: float = 0.25) -> FineTable:
        """The table of ``(k1, direction)`` on a ``step_deg`` grid over the library's range, plus its entries."""
        tab = displacement_table(lib, k1, direction)
        a_lo, a_hi = float(tab.a3_deg[0]), float(tab.a3_deg[-1])
        n = max(2, int(round((a_hi - a_lo) / step_deg)) + 1)
        a3 = np.unique(np.concatenate([np.linspace(a_lo, a_hi, n), tab.a3_deg]))
        return cls.from_displacements(direction, float(k1), a3, tab.at(a3))

    @classmethod
    def from_displacements(cls, direction: Direction, k1: float, a3_deg: NDArray[np.float64],
                           disp: NDArray[np.float64]) -> FineTable:
        """Table of given one-cycle displacements ``disp (n, 3)`` at ``a3_deg (n,)`` (powers computed)."""
        a3 = np.array(a3_deg, dtype=float)
        d = np.array(disp, dtype=float)
        pw = np.empty((MAX_POWER,) + d.shape)
        pw[0] = d
        for m in range(1, MAX_POWER):
            pw[m] = se2.compose_fast(pw[m - 1], d)
        for arr in (a3, d, pw):
            arr.setflags(write=False)
        return cls(Direction(direction), float(k1), a3, d, pw)

    def at(self, a3_deg: Any) -> NDArray[np.float64]:
        """One cycle's displacement ``(..., 3)`` at ``a3_deg (...)``: the plan format's linear rule on this
        table's grid (which holds the library's entries, so the same as on the entries; exact on the grid)."""
        return DisplacementTable(self.a3_deg, self.disp).at(a3_deg)

    @cached_property
    def end_tree(self) -> BallGrid:
        """Ball queries over the end positions ``powers[m, i, :2]`` (flat index ``m * n + i``, ``n = len(a3_deg)``)."""
        return BallGrid(np.asarray(self.powers[:, :, :2]).reshape(-1, 2))

    def after(self, pose: NDArray[np.float64], n_max: int) -> NDArray[np.float64]:
        """Poses ``(..., n_max, n, 3)`` after ``1 .. n_max`` cycles of each A3 from ``pose (..., 3)``."""
        if not 1 <= n_max <= MAX_POWER:
            raise ValueError(f"n_max must be in [1, {MAX_POWER}], got {n_max}")
        p = np.asarray(pose, dtype=float)[..., None, None, :]
        return se2.compose(p, self.powers[:n_max])


def one_shot(pose: PoseLike, goal: GoalRegion, tables: Sequence[FineTable],
             n_max: int = 2) -> list[list[Control]]:
    """Candidate control sequences (best first) that end in the aimed goal region (:meth:`GoalRegion.aimed`).

    Each candidate is ``n`` (``1 <= n <= n_max``) cycles of one continuous A3
    in one direction; ordered by number of cycles, then by the goal error
    (``dxy / tol_xy + dtheta / tol_theta``), at most three per ``n`` and table.
    Worked in the frame of ``pose``: the goal there is compared with each
    table's composed displacements (:attr:`FineTable.end_tree` finds those
    within the aimed ``tol_xy`` without looking at the rest). Collision is the caller's job.
    """
    out: list[tuple[int, float, list[Control]]] = []
    if n_max < 1:
        return []
    m_max = min(n_max, MAX_POWER)
    # the goal in the frame of `pose`
    g, tol_xy_m, tol_theta_rad = goal.goal, goal.tol_xy_m, goal.tol_theta_rad
    aim = goal.aimed()
    c, s = math.cos(float(pose[2])), math.sin(float(pose[2]))
    dx, dy = float(g[0]) - float(pose[0]), float(g[1]) - float(pose[1])
    rx, ry = c * dx + s * dy, -s * dx + c * dy
    rth = float(g[2]) - float(pose[2])
    r_xy = aim.tol_xy_m
    free_heading = goal.any_heading
    for tab in tables:
        n = len(tab.a3_deg)
        flat = tab.end_tree.query_ball_point((rx, ry), r_xy)
        if not flat.size:
            continue
        m_idx, i_idx = flat // n, flat % n
        keep = m_idx < m_max
        if not keep.any():
            continue
        m_idx, i_idx = m_idx[keep], i_idx[keep]
        P = tab.powers[m_idx, i_idx]
        dxy = np.hypot(P[:, 0] - rx, P[:, 1] - ry)
        if free_heading:
            dth = np.zeros_like(dxy)
        else:
            dth = np.abs(se2.angle_diff(P[:, 2], rth))
        ok = (dxy <= r_xy) & (dth <= aim.tol_theta_rad)
        if not ok.any():
            continue
        score = dxy / tol_xy_m + (0.0 if free_heading else dth / tol_theta_rad)
        m_idx, i_idx, score = m_idx[ok], i_idx[ok], score[ok]
        order = np.lexsort((i_idx, score, m_idx))  # by n, then score (then A3 index: deterministic)
        taken: dict[int, int] = {}
        for k in order.tolist():
            mm = int(m_idx[k])
            if taken.get(mm, 0) >= 3:
                continue
            taken[mm] = taken.get(mm, 0) + 1
            nn = mm + 1
            out.append((nn, float(score[k]), [Control(float(tab.a3_deg[i_idx[k]]), tab.k1, tab.direction)] * nn))
    out.sort(key=lambda t: (t[0], t[1]))
    return [c for _, _, c in out]


def _resample_by_length(ref: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    d = np.hypot(np.diff(ref[:, 0]), np.diff(ref[:, 1]))
    cum = np.concatenate([[0.0], np.cumsum(d)])
    return ref, cum


def track_reference(start: PoseLike, ref: NDArray[np.float64], ref_dirs: NDArray[np.int64],
                    goal: GoalRegion, tables: Mapping[Direction, FineTable], n_final: int = 2,
                    heading_weight_m: float = 0.3,
                    max_cycles: int | None = None,
                    cycle_ok: Callable[[NDArray[np.float64], Control], bool] | None = None) -> list[Control] | None:
    """Whole cycles that follow ``ref`` from ``start`` and end within the goal tolerance.

    Parameters
    ----------
    start : (3,)
        World start pose; ``ref[0]`` should be (near) it.
    ref : ndarray (N, 3)
        Reference curve, dense (spacing well below one cycle).
    ref_dirs : ndarray (N,)
        +1 where the curve is driven forward, -1 backward.
    goal : GoalRegion
        The goal; the last cycles land in its aimed region.
    tables : mapping direction -> FineTable
        Continuous-A3 displacement tables of the allowed directions.

    cycle_ok : callable(pose, control) -> bool, optional
        Collision check of each chosen cycle; tracking stops (``None``) at the
        first cycle that fails.

    Returns the controls or ``None`` when the tracking does not reach the goal.
    """
    ref = np.asarray(ref, dtype=float)
    ref, cum = _resample_by_length(ref)
    total = float(cum[-1])
    pose = np.asarray(start, dtype=float).copy()
    controls: list[Control] = []
    idx = 0
    steps = {d: float(np.median(np.hypot(t.disp[:, 0], t.disp[:, 1]))) for d, t in tables.items()}
    limit = max_cycles if max_cycles is not None else int(2 * total / max(1e-6, min(steps.values()))) + 10
    dirs_arr = np.asarray(ref_dirs)
    # run_end[j]: last index of the constant-direction run containing j (the next cusp)
    change = np.flatnonzero(np.diff(dirs_arr) != 0)
    ends_of_runs = np.concatenate([change, [len(dirs_arr) - 1]])
    run_end = ends_of_runs[np.searchsorted(ends_of_runs, np.arange(len(dirs_arr)))]
    reach_final = (n_final + 0.5) * max(steps.values()) + goal.tol_xy_m
    all_tables = list(tables.values())
    for _ in range(limit):
        shots = one_shot(pose, goal, all_tables, n_max=n_final) if goal.distance_m(pose) < reach_final else []
        for shot in shots:
            if cycle_ok is None:
                return controls + shot
            p = pose
            good = True
            for ctl in shot:
                if not cycle_ok(p, ctl):
                    good = False
                    break
                p = se2.compose_fast(p, tables[ctl[2]].disp[np.argmin(np.abs(tables[ctl[2]].a3_deg - ctl[0]))][None, :])[0]
            if good:
                return controls + shot
        hi = min(len(ref), idx + 200)
        win = ref[idx:hi]
        j = idx + int(np.argmin(np.hypot(win[:, 0] - pose[0], win[:, 1] - pose[1])))
        idx = j
        dname = FORWARD if dirs_arr[min(j, len(dirs_arr) - 1)] >= 0 else BACKWARD
        if dname not in tables:
            return None
        tab = tables[dname]
        # distance to the next cusp limits how far to look ahead
        k = int(run_end[min(j, len(run_end) - 1)])
        target_s = min(cum[j] + steps[dname], cum[k])
        t = int(np.clip(np.searchsorted(cum, target_s), 0, len(ref) - 1))
        tgt = ref[t]
        ends = se2.compose_fast(pose, tab.disp)
        err = np.hypot(ends[:, 0] - tgt[0], ends[:, 1] - tgt[1]) ** 2 + (heading_weight_m * se2.angle_diff(ends[:, 2], tgt[2])) ** 2
        i = int(np.argmin(err))
        ctl = Control(float(tab.a3_deg[i]), tab.k1, dname)
        if cycle_ok is not None and not cycle_ok(pose, ctl):
            return None
        controls.append(ctl)
        pose = ends[i]
        if cum[j] >= total - 1e-9 and goal.distance_m(pose) > 3 * max(steps.values()):
            return None
    return None
