"""Post-search smoothing of a lattice plan: whole cycles, same checks, lower cost.

The search's lattice cannot represent "keep A3 constant for the next n cycles"
exactly, and its final approach (the continuous-A3 shot or the tracked
Reeds-Shepp curve) picks each cycle's A3 on its own, so raw plans carry
needless steering changes (``CCW 12deg, CW 12deg, ...``; ``CCW 1deg, CW 1deg``
at the end). :func:`smooth_controls` rewrites the control sequence, accepting
a rewrite only when

* every new or moved cycle passes the search's conservative check
  (:meth:`PlanningContext.check_cycle`),
* the last pose is still within the goal tolerance (with the search's 2 %
  margin), and
* the plan's cost (:func:`plan_cost`, the search's own: cycles, backward,
  direction switches, turning, steering change) strictly decreases.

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
load. A wall-time limit is kept only as a safety stop; when it fires, the
result says so (:attr:`SmoothResult.stopped`) and the planner logs it.

The caller re-verifies the result exactly and keeps the raw plan if that fails.
"""
from __future__ import annotations

import itertools
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from arcnav import se2
from arcnav.planning.analytic import MAX_POWER

__all__ = ["RunGrid", "SmoothResult", "build_run_grids", "plan_cost", "turn_flips", "smooth_controls"]

Control = tuple[float, float, str]

_WINDOWS = (2, 3, 4, 6, 8, 12, 16)
_TAIL_MAX = 16       # steps at the end the final-approach move may replace
_SHOT_MAX = min(12, MAX_POWER)  # cycles of one A3 the final-approach move may use


class _Work:
    """Evaluations left for one smoothing call, and the wall-time safety stop (see the module doc)."""

    def __init__(self, evaluations: int, time_limit_s: float) -> None:
        self.limit = int(evaluations)
        self.used = 0
        self.t_stop = time.perf_counter() + float(time_limit_s)
        self.stopped: str | None = None  # "budget" or "time limit" once work has been refused

    def spend(self) -> bool:
        """Count one evaluation; False (and nothing counted) once the budget or the safety stop is reached."""
        if self.stopped is not None:
            return False
        if self.used >= self.limit:
            self.stopped = "budget"
            return False
        if time.perf_counter() > self.t_stop:
            self.stopped = "time limit"
            return False
        self.used += 1
        return True


@dataclass(frozen=True)
class SmoothResult:
    """What :func:`smooth_controls` returns: the controls and how much work it did.

    ``stopped`` is ``None`` when the pass ran until nothing lowered the cost,
    ``"budget"`` when its evaluation budget ran out first, ``"time limit"``
    when the wall-time safety stop fired (the result then depends on the
    machine's load: the planner logs a warning).
    """

    controls: list[Control]
    evaluations: int
    stopped: str | None


def turn_flips(controls: Sequence[Control]) -> int:
    """Turn-sense flips: sign changes of A3 over the turning cycles (|A3| >= 0.05 deg)."""
    senses = [1 if c[0] > 0 else -1 for c in controls if abs(c[0]) >= 0.05]
    return sum(1 for a, b in itertools.pairwise(senses) if a != b)


def _cost_terms(ctx, controls: Sequence[Control]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The search's cost split into per-cycle terms ``(N,)`` and per-junction terms ``(N - 1,)``."""
    o = ctx.opts
    a3 = np.array([c[0] for c in controls], dtype=float)
    bwd = np.array([c[2] == "backward" for c in controls], dtype=bool)
    amax = ctx.a3_max_deg
    c = np.where(bwd, o.backward_cost, 1.0) + o.turn_cost * np.minimum(np.abs(a3), amax) / amax
    for t in ctx.fine_tables:
        sel = np.array([x[2] == t.direction for x in controls], dtype=bool)
        if sel.any():
            chord = np.interp(a3[sel], t.a3_deg, np.hypot(t.disp[:, 0], t.disp[:, 1]))
            c[sel] += ctx.arc_excess(a3[sel], t.direction, chord)
    pair = o.direction_change_cost * (bwd[1:] != bwd[:-1]) + o.steer_change_cost / amax * np.abs(np.diff(a3))
    return c, pair


def plan_cost(ctx, controls: Sequence[Control]) -> float:
    """The lattice search's cost of ``controls`` (cycles; see :mod:`.lattice`)."""
    if not controls:
        return 0.0
    c, pair = _cost_terms(ctx, controls)
    return float(c.sum()) + float(pair.sum())


def _cycle_costs(ctx, tab) -> NDArray[np.float64]:
    """Per-cycle cost of every A3 of a fine table ``(n,)`` (the per-cycle part of :func:`plan_cost`)."""
    o = ctx.opts
    amax = ctx.a3_max_deg
    base = o.backward_cost if tab.direction == "backward" else 1.0
    return base + o.turn_cost * np.minimum(np.abs(tab.a3_deg), amax) / amax + \
        ctx.arc_excess(tab.a3_deg, tab.direction, np.hypot(tab.disp[:, 0], tab.disp[:, 1]))


def _chain(ctx, start: Sequence[float], controls: Sequence[Control]) -> NDArray[np.float64]:
    """Poses ``(N + 1, 3)`` of ``controls`` chained from ``start`` (linear A3 interpolation, formats.md)."""
    n = len(controls)
    a3 = np.array([c[0] for c in controls], dtype=float)
    disp = np.zeros((n, 3))
    for t in ctx.fine_tables:
        sel = np.array([c[2] == t.direction for c in controls], dtype=bool)
        if sel.any():
            for j in range(3):
                disp[sel, j] = np.interp(a3[sel], t.a3_deg, t.disp[:, j])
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


def _in_goal(p: NDArray[np.float64], q) -> bool:
    if math.hypot(p[0] - q.goal[0], p[1] - q.goal[1]) > 0.98 * q.tol_xy_m:
        return False
    return q.tol_theta_rad >= math.pi or abs(float(se2.angle_diff(p[2], q.goal[2]))) <= 0.98 * q.tol_theta_rad


def _free(ctx, poses: NDArray[np.float64], controls: Sequence[Control]) -> bool:
    n = min(len(poses), len(controls))
    return ctx.check_cycles(poses[:n], list(controls)[:n])


def _best_tail(ctx, q, ctrl: list[Control], poses: NDArray[np.float64], k_min: int, cost0: float,
               max_extra: int, work: _Work, max_checks: int = 48) -> tuple[list[Control], float] | None:
    """Lowest-cost replacement of ``ctrl[k:]`` (``k >= k_min``) by ``m`` cycles of one continuous A3.

    Every (k, m, A3) combination is scored at once (``m <= len(ctrl) - k +
    max_extra``, the pose after ``m`` cycles from ``poses[k]`` from the fine
    tables' precomputed powers); the candidates that land in the goal
    tolerance and cost less than ``cost0`` are then collision-checked,
    cheapest first, and the first free one is returned (``None`` if none).
    """
    if not work.spend():
        return None
    n = len(ctrl)
    k0 = max(0, k_min)
    ks = np.arange(k0, n + 1)
    c, pair = _cost_terms(ctx, ctrl)
    # head_cost[j] = plan_cost(ctrl[:ks[j]])
    cum_c = np.concatenate([[0.0], np.cumsum(c)])
    cum_p = np.concatenate([[0.0, 0.0], np.cumsum(pair)])
    head_cost = cum_c[ks] + cum_p[ks]
    o = ctx.opts
    w = o.steer_change_cost / ctx.a3_max_deg
    m_all = np.arange(1, _SHOT_MAX + 1)
    found: list[tuple[float, int, int, int, object]] = []
    for tab in ctx.fine_tables:
        ends = tab.after(poses[k0:n + 1], _SHOT_MAX)                            # (K, M, A, 3)
        dxy = np.hypot(ends[..., 0] - q.goal[0], ends[..., 1] - q.goal[1])
        ok = dxy <= 0.98 * q.tol_xy_m
        if q.tol_theta_rad < math.pi:
            ok &= np.abs(se2.angle_diff(ends[..., 2], q.goal[2])) <= 0.98 * q.tol_theta_rad
        ok &= (m_all[None, :] <= (n - ks + max_extra)[:, None])[..., None]
        if not ok.any():
            continue
        cyc = _cycle_costs(ctx, tab)                                            # (A,)
        junction = np.zeros((len(ks), len(tab.a3_deg)))
        has_prev = ks > 0
        if has_prev.any():
            prev = [ctrl[k - 1] for k in ks[has_prev]]
            pa3 = np.array([p[0] for p in prev])
            pbwd = np.array([p[2] == "backward" for p in prev])
            junction[has_prev] = w * np.abs(tab.a3_deg[None, :] - pa3[:, None]) + \
                (o.direction_change_cost * (pbwd != (tab.direction == "backward")))[:, None]
        total = head_cost[:, None, None] + m_all[None, :, None] * cyc[None, None, :] + junction[:, None, :]
        total = np.where(ok, total, np.inf)
        for j, mi, ai in zip(*np.nonzero(total < cost0 - 1e-9), strict=True):
            found.append((float(total[j, mi, ai]), int(ks[j]), int(mi) + 1, int(ai), tab))
    found.sort(key=lambda f: (f[0], f[2]))
    for _tot, k, m, ai, tab in found[:max_checks]:
        if not work.spend():
            break
        cand = [(float(tab.a3_deg[ai]), tab.k1, tab.direction)] * m
        p = _chain(ctx, poses[k], cand)
        if not _in_goal(p[-1], q) or not _free(ctx, p[:-1], cand):
            continue
        new = ctrl[:k] + cand
        return new, plan_cost(ctx, new)
    return None


@dataclass(frozen=True)
class RunGrid:
    """Two-run windows of one direction on a half-degree A3 grid, in the window's start frame.

    For each window length ``L`` of the steady-run move: ``ends[L][s - 1, a, b]``
    is the displacement of ``s`` cycles of ``a3[a]`` then ``L - s`` of
    ``a3[b]`` ``(L, n, n, 3)``, and ``cost[L]`` the matching cost (cycles,
    turning, arc excess, the steering change inside the window; ``inf`` for
    ``s == L`` with ``a != b``, which is the single run ``a x L``). Built once
    per planning context (:meth:`PlanningContext.run_grids`), with a k-d tree
    of the end positions per ``L``, so a window's candidates are a ball query
    around its end (in its start frame), whatever its start pose.
    """

    direction: str
    k1: float
    a3: NDArray[np.float64]
    ends: dict[int, NDArray[np.float64]]
    cost: dict[int, NDArray[np.float64]]
    trees: dict[int, cKDTree]

    @classmethod
    def build(cls, ctx, tab, lengths: Sequence[int] = _WINDOWS) -> RunGrid:
        a3 = np.arange(math.ceil(2 * tab.a3_deg[0]), math.floor(2 * tab.a3_deg[-1]) + 1, 1.0) / 2
        n = len(a3)
        disp = np.stack([np.interp(a3, tab.a3_deg, tab.disp[:, j]) for j in range(3)], axis=-1)
        o = ctx.opts
        amax = ctx.a3_max_deg
        cyc = (o.backward_cost if tab.direction == "backward" else 1.0) + o.turn_cost * np.minimum(np.abs(a3), amax) / amax
        cyc = cyc + ctx.arc_excess(a3, tab.direction, np.hypot(disp[:, 0], disp[:, 1]))
        powers = [np.zeros_like(disp)]
        for _ in range(max(lengths)):
            powers.append(se2.compose_fast(powers[-1], disp))
        w = o.steer_change_cost / amax
        steer = w * np.abs(a3[None, :] - a3[:, None])                       # (a, b)
        ends, cost, trees = {}, {}, {}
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
            trees[L] = cKDTree(E[..., :2].reshape(-1, 2))
        a3.setflags(write=False)
        return cls(tab.direction, float(tab.k1), a3, ends, cost, trees)


def build_run_grids(ctx) -> dict[str, RunGrid]:
    """One :class:`RunGrid` per allowed direction of ``ctx`` (its fine tables)."""
    return {t.direction: RunGrid.build(ctx, t) for t in ctx.fine_tables}


def _two_runs(ctx, g: RunGrid, p0: NDArray[np.float64], tgt: NDArray[np.float64], L: int,
              prev: float | None, nxt: float | None, lever_m: float, tol_m: float = 0.05) -> list[Control] | None:
    """Cheapest ``a x s, b x (L - s)`` (``a == b`` allowed) from ``p0`` that ends within ``tol_m`` of ``tgt``.

    End error: position distance plus ``lever_m`` times the heading error (the
    rest of the plan moves rigidly with the window's end).
    """
    c0, s0 = math.cos(p0[2]), math.sin(p0[2])       # the target in the window's start frame
    dx, dy = tgt[0] - p0[0], tgt[1] - p0[1]
    rel = (c0 * dx + s0 * dy, -s0 * dx + c0 * dy, tgt[2] - p0[2])
    idx = np.asarray(g.trees[L].query_ball_point(rel[:2], tol_m), dtype=np.int64)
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
    w = ctx.opts.steer_change_cost / ctx.a3_max_deg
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
    return [(float(g.a3[ia[k]]), g.k1, g.direction)] * s_ + [(float(g.a3[ib[k]]), g.k1, g.direction)] * (L - s_)


def _window_starts(ctrl: Sequence[Control], L: int, directions) -> NDArray[np.int64]:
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
    return i[same & has_flip]


def smooth_controls(ctx, q, controls: Sequence[Control], evaluations: int = 4000,
                    time_limit_s: float = 1.0) -> SmoothResult:
    """A lower-cost, still collision-free and goal-reaching rewrite of ``controls`` (module doc).

    Parameters
    ----------
    ctx : PlanningContext
    q : Query
    controls : sequence of (a3_deg, k1, direction)
        The search's controls; they must end within the goal tolerance.
    evaluations : int
        Work budget (evaluations, module doc); the best sequence found so far is returned when it is used.
    time_limit_s : float
        Wall-time safety stop (s); reported in :attr:`SmoothResult.stopped` when it fires.
    """
    ctrl = list(controls)
    work = _Work(evaluations, time_limit_s)
    if len(ctrl) < 2:
        return SmoothResult(ctrl, 0, None)
    start = np.asarray(q.start, dtype=float)
    poses = _chain(ctx, start, ctrl)
    if not _in_goal(poses[-1], q):
        return SmoothResult(ctrl, 0, None)
    cost = plan_cost(ctx, ctrl)
    tabs = {t.direction: t for t in ctx.fine_tables}
    grids = ctx.run_grids

    def tail_move() -> bool:
        nonlocal ctrl, poses, cost
        r = _best_tail(ctx, q, ctrl, poses, len(ctrl) - _TAIL_MAX, cost, 1, work)
        if r is None:
            return False
        ctrl, cost = r
        poses = _chain(ctx, start, ctrl)
        return True

    tail_move()
    while work.stopped is None:
        changed = False
        for L in _WINDOWS:
            starts = _window_starts(ctrl, L, tabs)
            i = 0
            while True:
                later = starts[starts >= i]
                if later.size == 0 or not work.spend():
                    break
                i = int(later[0])
                d = ctrl[i][2]
                tgt = poses[i + L]
                lever = min(3.0, max(1.0, float(np.hypot(q.goal[0] - tgt[0], q.goal[1] - tgt[1]))))
                prev = ctrl[i - 1][0] if i > 0 and ctrl[i - 1][2] == d else None
                nxt = ctrl[i + L][0] if i + L < len(ctrl) and ctrl[i + L][2] == d else None
                best = _two_runs(ctx, grids[d], poses[i], tgt, L, prev, nxt, lever)
                if best is None:
                    i += 1
                    continue
                new_win = best
                new = ctrl[:i] + new_win + ctrl[i + L:]
                # only the window and its two junctions change: exact cost difference on the slice
                lo, hi = max(0, i - 1), i + L + 1
                c_new = cost + plan_cost(ctx, new[lo:hi]) - plan_cost(ctx, ctrl[lo:hi])
                if c_new >= cost - 1e-9:
                    i += 1
                    continue
                head = _chain(ctx, poses[i], new_win)
                # the rest moves rigidly with the window's new end pose
                rest = se2.compose(head[-1], se2.relative(poses[i + L], poses[i + L:]))
                new_poses = np.concatenate([poses[:i], head[:-1], rest], axis=0)
                if not _in_goal(new_poses[-1], q):
                    r = _best_tail(ctx, q, new, new_poses, len(new) - 2, cost, 1, work)
                    if r is None:
                        i += 1
                        continue
                    new_t, c_new = r
                    if not _free(ctx, head[:-1], new_win) or \
                            not _free(ctx, rest[:-1], ctrl[i + L:len(ctrl)][:len(rest) - 1]):
                        i += 1
                        continue
                    new = new_t
                elif not (_free(ctx, head[:-1], new_win) and _free(ctx, rest[:-1], ctrl[i + L:])):
                    i += 1
                    continue
                ctrl, cost = new, c_new
                poses = _chain(ctx, start, ctrl)
                changed = True
                starts = _window_starts(ctrl, L, tabs)
                i += L
        if not changed:
            break  # the tail was re-landed after the last change: nothing left to try
        tail_move()
    return SmoothResult(ctrl, work.used, work.stopped)
