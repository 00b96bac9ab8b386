"""Post-search smoothing of a lattice plan: whole cycles, same checks, lower cost.

The search's lattice cannot represent "keep A3 constant for the next n cycles"
exactly, and its final approach (the continuous-A3 shot or the tracked
Reeds-Shepp curve) picks each cycle's A3 on its own, so raw plans carry
needless steering changes (``CCW 12deg, CW 12deg, ...``; ``CCW 1deg, CW 1deg``
at the end). :func:`smooth_controls` rewrites the control sequence, accepting
a rewrite only when

* every new or moved cycle passes the search's conservative check
  (:class:`~arcnav.collision.search.CycleChecker`),
* the last pose is still within the goal region the planners aim at
  (:meth:`~arcnav.planning.goal.GoalRegion.aimed`), and
* the plan's cost (:class:`~arcnav.planning.costs.CostModel`, the search's
  own: cycles, backward, direction switches, turning, steering change)
  strictly decreases.

It takes its parts explicitly: the cost model, the cycle checker, the
fine tables of the allowed directions (chaining, the final-approach move)
and the :class:`RunGrid` per direction (the steady-run move).

Two moves, repeated until neither lowers the cost or the work budget is used:

1. *Final approach*: from the pose before step ``k`` (the last few steps),
   ``n`` cycles of one continuous A3 that land in the tolerance replace the
   tail; all (k, n, A3) are scored at once from the fine tables' precomputed
   powers (:class:`~arcnav.planning.analytic.FineTable`) and checked for
   collision cheapest first.
2. *Steady runs*: a window of ``L`` consecutive same-direction steps becomes
   the cheapest ``a x s, b x (L - s)`` (whole-degree A3 values, interpolated
   per formats.md; ``a == b`` is one constant run) whose end pose is within
   5 cm (position plus lever arm (1-3 m) to the goal times heading error) of the
   window's; the rest of the plan is re-chained unchanged (a rigid
   transform of its poses), and when its end leaves the tolerance the last
   one or two steps are re-landed with a one-shot.

Budget: the pass counts its work in *evaluations* (one per window whose
two-run rewrite is looked up, one per final-approach scoring, one per
candidate whose cycles are collision-checked) and stops when its budget of
evaluations is used, so a seeded plan is the same whatever the machine's
load. A time limit is kept only as a safety stop; when it fires, the
result says so (:attr:`SmoothResult.stopped`) and the planner logs it. It
counts the CPU time of the planning thread (:func:`time.thread_time`), not
the wall clock: a busy machine, or other requests planned beside it in the
same process (``arcnav serve --socket``), does not make it fire sooner.

The caller re-verifies the result exactly and keeps the raw plan if that fails.
"""
from __future__ import annotations

import itertools
import math
import time
from collections.abc import Container, Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from arcnav import se2
from arcnav.collision.search import CycleChecker
from arcnav.planning.analytic import MAX_POWER, FineTable
from arcnav.planning.ballgrid import BallGrid
from arcnav.planning.costs import CostModel
from arcnav.planning.goal import GoalRegion
from arcnav.primitives.control import BACKWARD, Control, Direction
from arcnav.se2 import PoseLike

__all__ = ["RunGrid", "SmoothResult", "turn_flips", "smooth_controls"]

_WINDOWS = (2, 3, 4, 6, 8, 12, 16)
_TAIL_MAX = 16       # steps at the end the final-approach move may replace
_SHOT_MAX = min(12, MAX_POWER)  # cycles of one A3 the final-approach move may use


class _Work:
    """Evaluations left for one smoothing call, and the thread-CPU-time safety stop (see the module doc)."""

    def __init__(self, evaluations: int, time_limit_s: float) -> None:
        self.limit = int(evaluations)
        self.used = 0
        self.t_stop = time.thread_time() + float(time_limit_s)
        self.stopped: str | None = None  # "budget" or "time limit" once work has been refused

    def spend(self) -> bool:
        """Count one evaluation; False (and nothing counted) once the budget or the safety stop is reached."""
        if self.stopped is not None:
            return False
        if self.used >= self.limit:
            self.stopped = "budget"
            return False
        if time.thread_time() > self.t_stop:
            self.stopped = "time limit"
            return False
        self.used += 1
        return True


@dataclass(frozen=True)
class SmoothResult:
    """What :func:`smooth_controls` returns: the controls and how much work it did.

    ``stopped`` is ``None`` when the pass ran until nothing lowered the cost,
    ``"budget"`` when its evaluation budget ran out first, ``"time limit"``
    when the CPU-time safety stop fired (the result then depends on the
    machine's speed: the planner logs a warning).
    """

    controls: list[Control]
    evaluations: int
    stopped: str | None


def turn_flips(controls: Sequence[Control]) -> int:
    """Turn-sense flips: sign changes of A3 over the turning cycles (|A3| >= 0.05 deg)."""
    senses = [1 if c[0] > 0 else -1 for c in controls if abs(c[0]) >= 0.05]
    return sum(1 for a, b in itertools.pairwise(senses) if a != b)


def _chain(tables: Mapping[Direction, FineTable], start: PoseLike, controls: Sequence[Control]) -> NDArray[np.float64]:
    """Poses ``(N + 1, 3)`` of ``controls`` chained from ``start`` (linear A3 interpolation, formats.md)."""
    n = len(controls)
    a3 = np.array([c[0] for c in controls], dtype=float)
    disp = np.zeros((n, 3))
    for d, t in tables.items():
        sel = np.array([c[2] == d for c in controls], dtype=bool)
        if sel.any():
            disp[sel] = t.at(a3[sel])
    poses = np.empty((n + 1, 3))
    x, y, th = (float(v) for v in start)
    poses[0] = (x, y, th)
    cos, sin, wrap = math.cos, math.sin, se2.wrap_scalar
    for k, (dx, dy, dth) in enumerate(disp.tolist()):
        c, s_ = cos(th), sin(th)
        x, y = x + c * dx - s_ * dy, y + s_ * dx + c * dy
        th = wrap(th + dth)
        poses[k + 1] = (x, y, th)
    return poses


def _rechain(tables: Mapping[Direction, FineTable], poses: NDArray[np.float64], controls: Sequence[Control],
             i: int) -> NDArray[np.float64]:
    """:func:`_chain` of ``controls`` from the plan's start when only ``controls[i:]`` changed: ``poses[:i + 1]``
    kept, the rest chained from ``poses[i]`` (the chain is sequential, so the same values as chaining it all)."""
    return np.concatenate([poses[:i + 1], _chain(tables, poses[i], controls[i:])[1:]], axis=0)


def _moved(new_end: NDArray[np.float64], inv_pivot: NDArray[np.float64], poses: NDArray[np.float64], a: int,
           b: int) -> NDArray[np.float64]:
    """Rows ``a:b`` of the plan's poses moved rigidly with a window's end (old end ``inverse(inv_pivot)`` to
    ``new_end``): each row on its own, the same values as the whole rest at once."""
    return se2.compose(new_end, se2.compose(inv_pivot, poses[a:b]))


def _free(cycles: CycleChecker, poses: NDArray[np.float64], controls: Sequence[Control]) -> bool:
    n = min(len(poses), len(controls))
    return cycles.check_chain(poses[:n], list(controls)[:n])


_Rechecked = tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]


class _Clearances:
    """Lower bounds of the conservative clearance of each cycle of the current plan, kept through rigid moves.

    A steady-run rewrite moves the rest of the plan rigidly, so every later cycle would be checked again
    (hundreds of cycles per window on a long plan). Instead each cycle ``k`` keeps the pose ``ref[k]`` where
    its conservative clearance ``clr[k]`` (:meth:`CycleChecker.cycle_clearances`) was last computed and the
    reach ``reach[k]`` of its disc centres from its start pose. Moved to ``p``, a disc centre moves by at most
    ``|p_xy - ref_xy| + 2 |sin(dtheta / 2)| reach``, and the distance field's look-up
    (:meth:`DistanceField.lower_bound`, one sub-cell's value less its slack) drops by at most that plus one
    slack ``sqrt(2) h``; so ``clr[k] - moved - slack >= floor`` proves that :meth:`CycleChecker.check_chain`
    passes the moved cycle. Only the cycles this cannot prove are looked up again (and re-referenced).
    """

    def __init__(self, cycles: CycleChecker, poses: NDArray[np.float64], controls: Sequence[Control]) -> None:
        self.cycles = cycles
        self.slack_m = float(cycles.dfield.slack_m)
        n = len(controls)
        self.ref = np.array(poses[:n], dtype=float)
        self.clr = cycles.cycle_clearances(self.ref, controls) if n else np.zeros(0)
        self.reach = self.reaches(controls)

    def reaches(self, controls: Sequence[Control]) -> NDArray[np.float64]:
        out = np.empty(len(controls))
        for k, c in enumerate(controls):
            centres = self.cycles.entry(c)[1]
            out[k] = float(np.sqrt((centres ** 2).sum(axis=1).max())) if len(centres) else 0.0
        return out

    def free_moved(self, lo: int, poses: NDArray[np.float64],
                   controls: Sequence[Control]) -> _Rechecked | None:
        """Whether the plan's cycles ``lo, lo + 1, ...`` (unchanged controls) moved to ``poses`` all pass the check.

        Returns ``None`` when one does not, else the indices (plan numbering) of the cycles looked up again, the
        poses they were looked up at and their clearances (for :meth:`accept`).
        """
        n = min(len(poses), len(controls), len(self.clr) - lo)
        if n <= 0:
            return np.zeros(0, dtype=np.int64), np.zeros((0, 3)), np.zeros(0)
        P = poses[:n]
        R = self.ref[lo:lo + n]
        dth = se2.wrap_angle(P[:, 2] - R[:, 2])
        moved = np.hypot(P[:, 0] - R[:, 0], P[:, 1] - R[:, 1]) + 2.0 * np.abs(np.sin(0.5 * dth)) * self.reach[lo:lo + n]
        same = (P == R).all(axis=1)
        bound = np.where(same, self.clr[lo:lo + n], self.clr[lo:lo + n] - moved - self.slack_m)
        need = np.flatnonzero(bound < self.cycles.floor_m)
        if need.size == 0:
            return need, np.zeros((0, 3)), np.zeros(0)
        exact = self.cycles.cycle_clearances(P[need], [controls[int(j)] for j in need])
        if bool((exact < self.cycles.floor_m).any()):
            return None
        return need + lo, P[need], exact

    def accept(self, poses: NDArray[np.float64], controls: Sequence[Control], kept: Sequence[tuple[int, int]],
               rechecked: _Rechecked | None = None) -> None:
        """Take the new plan (``poses``, ``controls``): the cycles in the index ranges ``kept`` are the old plan's
        cycles of the same index (unchanged or moved; ``rechecked`` from :meth:`free_moved` re-references those
        looked up again); every other cycle is new and is looked up now."""
        n = len(controls)
        ref = np.array(poses[:n], dtype=float)
        clr = np.full(n, np.nan)
        reach = np.full(n, np.nan)
        for a, b in kept:
            b = min(b, n, len(self.clr))
            ref[a:b], clr[a:b], reach[a:b] = self.ref[a:b], self.clr[a:b], self.reach[a:b]
        if rechecked is not None and rechecked[0].size:
            idx = rechecked[0]
            ref[idx], clr[idx] = rechecked[1], rechecked[2]
        fresh = np.flatnonzero(np.isnan(clr))
        if fresh.size:
            sub = [controls[int(j)] for j in fresh]
            clr[fresh] = self.cycles.cycle_clearances(ref[fresh], sub)
            reach[fresh] = self.reaches(sub)
        self.ref, self.clr, self.reach = ref, clr, reach


def _best_tail(costs: CostModel, cycles: CycleChecker, tables: Mapping[Direction, FineTable], aim: GoalRegion,
               ctrl: list[Control], poses: NDArray[np.float64], k_min: int, cost0: float,
               max_extra: int, work: _Work, max_checks: int = 48, core: Any = None,
               terms: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None,
               cycle_costs: dict[Direction, NDArray[np.float64]] | None = None) -> tuple[list[Control], float, int] | None:
    """Lowest-cost replacement of ``ctrl[k:]`` (``k >= k_min``) by ``m`` cycles of one continuous A3.

    Every (k, m, A3) combination is scored at once (``m <= len(ctrl) - k +
    max_extra``, the pose after ``m`` cycles from ``poses[k]`` from the fine
    tables' precomputed powers); the candidates that land in ``aim`` and cost
    less than ``cost0`` are then collision-checked, cheapest first, and the
    first free one is returned with its cost and ``k`` (``None`` if none). ``terms``: ``costs.terms(ctrl)``
    when the caller has it; ``cycle_costs``: a cache of each table's per-cycle costs (both elementwise, so the
    same values however they were put together).
    """
    if not work.spend():
        return None
    n = len(ctrl)
    k0 = max(0, k_min)
    ks = np.arange(k0, n + 1)
    c, pair = costs.terms(ctrl) if terms is None else terms
    # head_cost[j] = the cost of ctrl[:ks[j]]
    cum_c = np.concatenate([[0.0], np.cumsum(c)])
    cum_p = np.concatenate([[0.0, 0.0], np.cumsum(pair)])
    head_cost = cum_c[ks] + cum_p[ks]
    m_all = np.arange(1, _SHOT_MAX + 1)
    found: list[tuple[float, int, int, int, FineTable]] = []
    m_max = (n - ks + max_extra).astype(np.int64)
    for d, tab in tables.items():
        if core is None:
            ends = tab.after(poses[k0:n + 1], _SHOT_MAX)                            # (K, M, A, 3)
            ok = aim.contains_many(ends)
            ok &= (m_all[None, :] <= m_max[:, None])[..., None]
            if not ok.any():
                continue
        cyc = None if cycle_costs is None else cycle_costs.get(d)
        if cyc is None:
            cyc = costs.cycle(tab.a3_deg, d, np.hypot(tab.disp[:, 0], tab.disp[:, 1]))  # (A,)
            if cycle_costs is not None:
                cycle_costs[d] = cyc
        junction = np.zeros((len(ks), len(tab.a3_deg)))
        has_prev = ks > 0
        if has_prev.any():
            prev = [ctrl[k - 1] for k in ks[has_prev]]
            pa3 = np.array([p[0] for p in prev])
            pbwd = np.array([p[2] == BACKWARD for p in prev])
            junction[has_prev] = costs.junction(pa3[:, None], pbwd[:, None], tab.a3_deg[None, :], d == BACKWARD)
        if core is not None:   # the same scoring, compiled (csrc/core.cpp tail_scores; tested against the numpy)
            tot, js, ms, ais = core.tail_scores(
                np.ascontiguousarray(poses[k0:n + 1]), tab.powers, _SHOT_MAX, m_max, np.ascontiguousarray(head_cost),
                np.ascontiguousarray(cyc, dtype=float), junction, np.asarray(aim.goal, dtype=float), float(aim.tol_xy_m),
                float(aim.tol_theta_rad), bool(aim.any_heading), float(cost0))
            found.extend((t, int(ks[j]), int(mi), int(ai), tab) for t, j, mi, ai in
                         zip(tot.tolist(), js.tolist(), ms.tolist(), ais.tolist(), strict=True))
            continue
        total = head_cost[:, None, None] + m_all[None, :, None] * cyc[None, None, :] + junction[:, None, :]
        total = np.where(ok, total, np.inf)
        for j, mi, ai in zip(*np.nonzero(total < cost0 - 1e-9), strict=True):
            found.append((float(total[j, mi, ai]), int(ks[j]), int(mi) + 1, int(ai), tab))
    found.sort(key=lambda f: (f[0], f[2]))
    for _tot, k, m, ai, tab in found[:max_checks]:
        if not work.spend():
            break
        cand = [Control(float(tab.a3_deg[ai]), tab.k1, tab.direction)] * m
        p = _chain(tables, poses[k], cand)
        if not aim.contains(p[-1]) or not _free(cycles, p[:-1], cand):
            continue
        new = ctrl[:k] + cand
        return new, costs.plan_cost(new), k
    return None


class _LazyTrees(Mapping[int, Any]):
    """Ball-query grids (:class:`~arcnav.planning.ballgrid.BallGrid`) of a run grid's end positions, one per window
    length, each built the first time it is asked for."""

    def __init__(self, ends: Mapping[int, NDArray[np.float64]]) -> None:
        self._ends = ends
        self._trees: dict[int, Any] = {}

    def __getitem__(self, L: int) -> Any:
        t = self._trees.get(L)
        if t is None:
            t = self._trees[L] = BallGrid(self._ends[L][..., :2].reshape(-1, 2))
        return t

    def __iter__(self) -> Iterator[int]:
        return iter(self._ends)

    def __len__(self) -> int:
        return len(self._ends)


@dataclass(frozen=True)
class RunGrid:
    """Two-run windows of one direction on a half-degree A3 grid, in the window's start frame.

    For each window length ``L`` of the steady-run move: ``ends[L][s - 1, a, b]``
    is the displacement of ``s`` cycles of ``a3[a]`` then ``L - s`` of
    ``a3[b]`` ``(L, n, n, 3)``, and ``cost[L]`` the matching cost (cycles,
    turning, arc excess, the steering change inside the window; ``inf`` for
    ``s == L`` with ``a != b``, which is the single run ``a x L``). Built once
    per planning context (:meth:`PlanningContext.run_grids`), with a ball-query grid
    of the end positions per ``L``, so a window's candidates are a ball query
    around its end (in its start frame), whatever its start pose.
    """

    direction: Direction
    k1: float
    a3: NDArray[np.float64]
    ends: dict[int, NDArray[np.float64]]
    cost: dict[int, NDArray[np.float64]]
    trees: Mapping[int, Any]  # L -> BallGrid of the end positions (built on first use: :class:`_LazyTrees`)

    @classmethod
    def build(cls, costs: CostModel, tab: FineTable, lengths: Sequence[int] = _WINDOWS) -> RunGrid:
        a3 = np.arange(math.ceil(2 * tab.a3_deg[0]), math.floor(2 * tab.a3_deg[-1]) + 1, 1.0) / 2
        n = len(a3)
        disp = tab.at(a3)
        cyc = costs.cycle(a3, tab.direction, np.hypot(disp[:, 0], disp[:, 1]))
        powers = [np.zeros_like(disp)]
        for _ in range(max(lengths)):
            powers.append(se2.compose_fast(powers[-1], disp))
        steer = costs.steer_per_deg * np.abs(a3[None, :] - a3[:, None])      # (a, b)
        ends, cost = {}, {}
        for L in lengths:
            E = np.empty((L, n, n, 3))
            C = np.empty((L, n, n))
            for s_ in range(1, L + 1):
                E[s_ - 1] = se2.compose(powers[s_][:, None, :], powers[L - s_][None, :, :])
                C[s_ - 1] = s_ * cyc[:, None] + (L - s_) * cyc[None, :] + steer
            C[L - 1] = np.where(np.eye(n, dtype=bool), L * cyc[:, None], np.inf)
            for arr in (E, C):
                arr.setflags(write=False)
            ends[L], cost[L] = E, C
        a3.setflags(write=False)
        return cls(tab.direction, float(tab.k1), a3, ends, cost, _LazyTrees(ends))

    def flat_ends(self, L: int) -> NDArray[np.float64]:
        """``ends[L]`` as ``(L n n, 3)``."""
        return np.ascontiguousarray(self.ends[L]).reshape(-1, 3)

    def flat_cost(self, L: int) -> NDArray[np.float64]:
        """``cost[L]`` flat ``(L n n,)``."""
        return np.ascontiguousarray(self.cost[L]).reshape(-1)

    @classmethod
    def from_arrays(cls, tab: FineTable, ends: Mapping[int, NDArray[np.float64]],
                    cost: Mapping[int, NDArray[np.float64]]) -> RunGrid:
        """The grid of :meth:`build` from its stored ``ends`` and ``cost`` (the ball-query grids rebuilt on use)."""
        a3 = np.arange(math.ceil(2 * tab.a3_deg[0]), math.floor(2 * tab.a3_deg[-1]) + 1, 1.0) / 2
        n = len(a3)
        for L, E in ends.items():
            if E.shape != (L, n, n, 3) or cost[L].shape != (L, n, n):
                raise ValueError(f"stored run grid of length {L} has shape {E.shape}, expected {(L, n, n, 3)}")
        a3.setflags(write=False)
        return cls(tab.direction, float(tab.k1), a3, dict(ends), dict(cost), _LazyTrees(ends))


def _two_runs(costs: CostModel, g: RunGrid, p0: NDArray[np.float64], tgt: NDArray[np.float64], L: int,
              prev: float | None, nxt: float | None, lever_m: float, tol_m: float = 0.05,
              core: Any = None) -> list[Control] | None:
    """Cheapest ``a x s, b x (L - s)`` (``a == b`` allowed) from ``p0`` that ends within ``tol_m`` of ``tgt``.

    End error: position distance plus ``lever_m`` times the heading error (the
    rest of the plan moves rigidly with the window's end). ``core``: the compiled
    core does the look-up after the change of frame (``two_runs_pick``: the same
    arithmetic, tested against this numpy).
    """
    c0, s0 = math.cos(p0[2]), math.sin(p0[2])       # the target in the window's start frame
    dx, dy = tgt[0] - p0[0], tgt[1] - p0[1]
    rel = (c0 * dx + s0 * dy, -s0 * dx + c0 * dy, tgt[2] - p0[2])
    if core is not None:
        t = g.trees[L]
        k = core.two_runs_pick(t._keys, t._order, t._x0, t._y0, 1.0 / t.cell_m, t._w, t._h,
                               g.flat_ends(L), g.flat_cost(L), g.a3, len(g.a3), np.array(rel, dtype=float), float(tol_m),
                               float(lever_m), prev is not None, 0.0 if prev is None else float(prev), nxt is not None,
                               0.0 if nxt is None else float(nxt), float(costs.steer_per_deg))
        if k < 0:
            return None
        si, ia, ib = (int(v) for v in np.unravel_index(int(k), g.cost[L].shape))
        return [Control(float(g.a3[ia]), g.k1, g.direction)] * (si + 1) + \
            [Control(float(g.a3[ib]), g.k1, g.direction)] * (L - si - 1)
    idx = g.trees[L].query_ball_point(rel[:2], tol_m)
    if idx.size == 0:
        return None
    E = g.ends[L].reshape(-1, 3)[idx]
    err = np.hypot(E[:, 0] - rel[0], E[:, 1] - rel[1]) + \
        lever_m * np.abs(se2.wrap_angle(E[:, 2] - rel[2]))
    idx = idx[err <= tol_m]
    if idx.size == 0:
        return None
    si, ia, ib = np.unravel_index(idx, g.cost[L].shape)
    c = g.cost[L].reshape(-1)[idx]
    w = costs.steer_per_deg
    if prev is not None:
        c = c + w * np.abs(g.a3[ia] - prev)
    if nxt is not None:
        c = c + w * np.abs(nxt - g.a3[ib])
    # the flat order (s, then a, then b) breaks ties as before: fewest first-run cycles
    order = np.lexsort((idx, c))
    k = int(order[0])
    if not math.isfinite(float(c[k])):
        return None
    s_ = int(si[k]) + 1
    return [Control(float(g.a3[ia[k]]), g.k1, g.direction)] * s_ + [Control(float(g.a3[ib[k]]), g.k1, g.direction)] * (L - s_)


def _window_starts(ctrl: Sequence[Control], L: int, directions: Container[Direction]) -> NDArray[np.int64]:
    """Starts ``i`` of the windows ``ctrl[i:i + L]`` worth rewriting, ascending.

    A window qualifies when all its cycles share one direction (one of
    ``directions``) and it holds a turn-sense flip (two consecutive turning
    cycles, ``|A3| >= 0.05`` deg, of opposite sense; as :func:`turn_flips`).
    """
    n = len(ctrl)
    if n < L:
        return np.zeros(0, dtype=np.int64)
    a3 = np.array([c[0] for c in ctrl], dtype=float)
    dirs = [c[2] for c in ctrl]
    known = np.array([d in directions for d in dirs], dtype=bool)
    change = np.array([dirs[k] != dirs[k + 1] for k in range(n - 1)], dtype=np.int64)
    cum_change = np.concatenate([[0], np.cumsum(change)])
    i = np.arange(n - L + 1)
    same = (cum_change[i + L - 1] - cum_change[i] == 0) & known[i]
    nz = np.flatnonzero(np.abs(a3) >= 0.05)
    flip = np.flatnonzero(np.sign(a3[nz[1:]]) != np.sign(a3[nz[:-1]]))
    j1, j2 = nz[flip], nz[flip + 1]
    # pair (j1, j2) lies in the window starting at i iff j2 - L + 1 <= i <= j1
    mark = np.zeros(n - L + 2, dtype=np.int64)
    lo = np.clip(j2 - L + 1, 0, n - L + 1)
    hi = np.clip(j1 + 1, 0, n - L + 1)
    keep = lo < hi
    np.add.at(mark, lo[keep], 1)
    np.add.at(mark, hi[keep], -1)
    has_flip = np.cumsum(mark)[:n - L + 1] > 0
    starts: NDArray[np.int64] = i[same & has_flip]
    return starts


def smooth_controls(start: PoseLike, goal: GoalRegion, controls: Sequence[Control], *, costs: CostModel,
                    cycles: CycleChecker, tables: Mapping[Direction, FineTable], grids: Mapping[Direction, RunGrid],
                    evaluations: int = 4000, time_limit_s: float = 1.0, core: Any = None) -> SmoothResult:
    """A lower-cost, still collision-free and goal-reaching rewrite of ``controls`` (module doc).

    Parameters
    ----------
    start : (3,)
        The plan's start pose.
    goal : GoalRegion
        The query's goal region (the pass keeps the plan's end in its aimed region).
    controls : sequence of Control
        The search's controls; they must end within the aimed goal region.
    costs, cycles, tables, grids
        The planning context's cost model, cycle checker, fine tables and run grids.
    evaluations : int
        Work budget (evaluations, module doc); the best sequence found so far is returned when it is used.
    time_limit_s : float
        Safety stop (s of this thread's CPU time); reported in :attr:`SmoothResult.stopped` when it fires.
    core : module, optional
        The compiled planner core (:func:`arcnav.planning.core.load_core`): the two hot look-ups run in it with
        the same arithmetic (the same result); ``None``: numpy.
    """
    ctrl = list(controls)
    work = _Work(evaluations, time_limit_s)
    if len(ctrl) < 2:
        return SmoothResult(ctrl, 0, None)
    start_pose = np.asarray(start, dtype=float)
    aim = goal.aimed()
    poses = _chain(tables, start_pose, ctrl)
    if not aim.contains(poses[-1]):
        return SmoothResult(ctrl, 0, None)
    cost = costs.plan_cost(ctrl)
    clear = _Clearances(cycles, poses, ctrl)
    # the current plan's per-cycle and per-junction cost terms (elementwise: a rewrite's are spliced from them)
    cur_c, cur_p = costs.terms(ctrl)
    cyc_cache: dict[Direction, NDArray[np.float64]] = {}

    def tail_move() -> bool:
        nonlocal ctrl, poses, cost, cur_c, cur_p
        r = _best_tail(costs, cycles, tables, aim, ctrl, poses, len(ctrl) - _TAIL_MAX, cost, 1, work, core=core,
                       terms=(cur_c, cur_p), cycle_costs=cyc_cache)
        if r is None:
            return False
        ctrl, cost, k = r
        cur_c, cur_p = costs.terms(ctrl)
        poses = _rechain(tables, poses, ctrl, k)
        clear.accept(poses, ctrl, [(0, k)])
        return True

    tail_move()
    while work.stopped is None:
        changed = False
        for L in _WINDOWS:
            starts = _window_starts(ctrl, L, tables)
            i = 0
            while True:
                later = starts[starts >= i]
                if later.size == 0 or not work.spend():
                    break
                i = int(later[0])
                d = ctrl[i][2]
                tgt = poses[i + L]
                lever = min(3.0, max(1.0, float(np.hypot(goal.goal[0] - tgt[0], goal.goal[1] - tgt[1]))))
                prev = ctrl[i - 1][0] if i > 0 and ctrl[i - 1][2] == d else None
                nxt = ctrl[i + L][0] if i + L < len(ctrl) and ctrl[i + L][2] == d else None
                best = _two_runs(costs, grids[d], poses[i], tgt, L, prev, nxt, lever, core=core)
                if best is None:
                    i += 1
                    continue
                new_win = best
                new = ctrl[:i] + new_win + ctrl[i + L:]
                # only the window and its two junctions change: exact cost difference on the slice (the old
                # slice's sums from the current terms: the same values, summed the same way, as plan_cost's)
                lo, hi = max(0, i - 1), min(i + L + 1, len(ctrl))
                c_s, p_s = costs.terms(new[lo:hi])
                c_new = cost + (float(c_s.sum()) + float(p_s.sum())) - \
                    (float(cur_c[lo:hi].sum()) + float(cur_p[lo:hi - 1].sum()))
                if c_new >= cost - 1e-9:
                    i += 1
                    continue
                head = _chain(tables, poses[i], new_win)
                n_c = len(ctrl)
                # the rest moves rigidly with the window's new end pose; its rows are made as they are needed
                # (each row on its own, the same values as the whole rest at once)
                inv_pivot = se2.inverse(poses[i + L])
                end = len(new)  # the old cycles i + L .. end - 1 move rigidly; a re-landed tail replaces those after
                new_terms = (np.concatenate([cur_c[:lo], c_s, cur_c[hi:]]),
                             np.concatenate([cur_p[:lo], p_s, cur_p[hi - 1:]]))
                relanded = False
                if not aim.contains(_moved(head[-1], inv_pivot, poses, n_c, n_c + 1)[0]):
                    # the re-landing reads the poses from len - 2 on: those rows of the new plan's poses
                    k0 = max(0, n_c - 2)
                    new_poses = np.full((n_c + 1, 3), np.nan)
                    lo_r = max(k0, i + L)
                    new_poses[lo_r:] = _moved(head[-1], inv_pivot, poses, lo_r, n_c + 1)
                    for row in range(k0, lo_r):
                        new_poses[row] = poses[row] if row < i else head[row - i]
                    r = _best_tail(costs, cycles, tables, aim, new, new_poses, len(new) - 2, cost, 1, work, core=core,
                                   terms=new_terms, cycle_costs=cyc_cache)
                    if r is None:
                        i += 1
                        continue
                    new, c_new, end = r
                    end = max(end, i + L)
                    relanded = True
                if not _free(cycles, head[:-1], new_win):
                    i += 1
                    continue
                rechecked = clear.free_moved(i + L, _moved(head[-1], inv_pivot, poses, i + L, max(end, i + L)),
                                             ctrl[i + L:end])
                if rechecked is None:
                    i += 1
                    continue
                ctrl, cost = new, c_new
                cur_c, cur_p = costs.terms(ctrl) if relanded else new_terms
                poses = _rechain(tables, poses, ctrl, i)
                clear.accept(poses, ctrl, [(0, i), (i + L, end)], rechecked)
                changed = True
                starts = _window_starts(ctrl, L, tables)
                i += L
        if not changed:
            break  # the tail was re-landed after the last change: nothing left to try
        tail_move()
    return SmoothResult(ctrl, work.used, work.stopped)
