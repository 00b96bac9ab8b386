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

Two moves, repeated while time is left:

1. *Final approach*: from the pose before step ``k`` (the last few steps),
   ``n`` cycles of one continuous A3 that land in the tolerance
   (:func:`~arcnav.planning.analytic.one_shot`) replace the tail.
2. *Steady runs*: a window of ``L`` consecutive same-direction steps becomes
   the cheapest ``a x s, b x (L - s)`` (whole-degree A3 values, interpolated
   per formats.md; ``a == b`` is one constant run) whose end pose is within
   5 cm (position plus lever arm (1-3 m) to the goal times heading error) of the
   window's; the rest of the plan is re-chained unchanged (a rigid
   transform of its poses), and when its end leaves the tolerance the last
   one or two steps are re-landed with a one-shot.

The caller re-verifies the result exactly and keeps the raw plan if that fails.
"""
from __future__ import annotations

import math
import time
from typing import Sequence

import numpy as np
from numpy.typing import NDArray

from arcnav import se2
from arcnav.planning.analytic import compose_fixed, one_shot

__all__ = ["plan_cost", "turn_flips", "smooth_controls"]

Control = tuple[float, float, str]

_WINDOWS = (2, 3, 4, 6, 8, 12, 16)
_TAIL_MAX = 16       # steps at the end the final-approach move may replace
_SHOT_MAX = 12       # cycles of one A3 the final-approach move may use


def turn_flips(controls: Sequence[Control]) -> int:
    """Turn-sense flips: sign changes of A3 over the turning cycles (|A3| >= 0.05 deg)."""
    senses = [1 if c[0] > 0 else -1 for c in controls if abs(c[0]) >= 0.05]
    return sum(1 for a, b in zip(senses, senses[1:]) if a != b)


def plan_cost(ctx, controls: Sequence[Control]) -> float:
    """The lattice search's cost of ``controls`` (cycles; see :mod:`.lattice`)."""
    if not controls:
        return 0.0
    o = ctx.opts
    a3 = np.array([c[0] for c in controls], dtype=float)
    bwd = np.array([c[2] == "backward" for c in controls])
    amax = ctx.a3_max_deg
    c = np.where(bwd, o.backward_cost, 1.0) + o.turn_cost * np.minimum(np.abs(a3), amax) / amax
    for t in ctx.fine_tables:
        sel = np.array([x[2] == t.direction for x in controls])
        if sel.any():
            chord = np.interp(a3[sel], t.a3_deg, np.hypot(t.disp[:, 0], t.disp[:, 1]))
            c[sel] += ctx.arc_excess(a3[sel], t.direction, chord)
    total = float(c.sum())
    total += o.direction_change_cost * float(np.count_nonzero(bwd[1:] != bwd[:-1]))
    total += o.steer_change_cost / amax * float(np.abs(np.diff(a3)).sum())
    return total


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
    cos, sin, pi, two_pi = math.cos, math.sin, math.pi, 2.0 * math.pi
    for k, (dx, dy, dth) in enumerate(disp.tolist()):
        c, s_ = cos(th), sin(th)
        x, y = x + c * dx - s_ * dy, y + s_ * dx + c * dy
        th = (th + dth + pi) % two_pi - pi
        poses[k + 1] = (x, y, th)
    return poses


def _in_goal(p: NDArray[np.float64], q) -> bool:
    if math.hypot(p[0] - q.goal[0], p[1] - q.goal[1]) > 0.98 * q.tol_xy_m:
        return False
    return q.tol_theta_rad >= math.pi or abs(float(se2.angle_diff(p[2], q.goal[2]))) <= 0.98 * q.tol_theta_rad


def _free(ctx, poses: NDArray[np.float64], controls: Sequence[Control]) -> bool:
    return all(ctx.check_cycle(p, c[0], c[1], c[2]) for p, c in zip(poses, controls))


def _best_tail(ctx, q, ctrl: list[Control], poses: NDArray[np.float64], k_min: int, cost0: float,
               max_extra: int, t_end: float) -> tuple[list[Control], float] | None:
    """Best (lowest-cost) replacement of ``ctrl[k:]`` by one-shot cycles, ``k >= k_min``."""
    n = len(ctrl)
    tables = list(ctx.fine_tables)
    best = None
    best_cost = cost0
    for k in range(max(0, k_min), n + 1):
        if time.perf_counter() > t_end:
            break
        n_max = min(_SHOT_MAX, n - k + max_extra)
        if n_max < 1:
            continue
        head = ctrl[:k]
        head_cost = plan_cost(ctx, head)
        for cand in one_shot(poses[k], q.goal, q.tol_xy_m, q.tol_theta_rad, tables, n_max=n_max)[:12]:
            new = head + cand
            c = plan_cost(ctx, new) if head else plan_cost(ctx, cand)
            if c >= best_cost - 1e-9 or head_cost >= best_cost:
                continue
            p = _chain(ctx, poses[k], cand)
            if _in_goal(p[-1], q) and _free(ctx, p[:-1], cand):
                best, best_cost = new, c
    return None if best is None else (best, best_cost)


class _Grid:
    """Whole-degree A3 values of one direction: displacements, per-cycle cost, m-fold compositions."""

    def __init__(self, a3, disp, cost, k1, direction):
        self.a3, self.disp, self.cost, self.k1, self.direction = a3, disp, cost, k1, direction
        self._powers = [np.zeros_like(disp)]

    @classmethod
    def build(cls, ctx, tab) -> "_Grid":
        a3 = np.arange(math.ceil(2 * tab.a3_deg[0]), math.floor(2 * tab.a3_deg[-1]) + 1, 1.0) / 2
        disp = np.stack([np.interp(a3, tab.a3_deg, tab.disp[:, j]) for j in range(3)], axis=-1)
        o = ctx.opts
        amax = ctx.a3_max_deg
        cost = (o.backward_cost if tab.direction == "backward" else 1.0) + o.turn_cost * np.minimum(np.abs(a3), amax) / amax
        cost = cost + ctx.arc_excess(a3, tab.direction, np.hypot(disp[:, 0], disp[:, 1]))
        return cls(a3, disp, cost, tab.k1, tab.direction)

    def power(self, m: int) -> NDArray[np.float64]:
        """Displacement of ``m`` cycles of each A3 ``(n, 3)``."""
        while len(self._powers) <= m:
            self._powers.append(compose_fixed(self._powers[-1], self.disp))
        return self._powers[m]


def _two_runs(ctx, g: _Grid, p0: NDArray[np.float64], tgt: NDArray[np.float64], L: int,
              prev: float | None, nxt: float | None, lever_m: float, tol_m: float = 0.05) -> list[Control] | None:
    """Cheapest ``a x s, b x (L - s)`` (``a == b`` allowed) from ``p0`` that ends within ``tol_m`` of ``tgt``.

    End error: position distance plus ``lever_m`` times the heading error (the
    rest of the plan moves rigidly with the window's end).
    """
    n = len(g.a3)
    w = ctx.opts.steer_change_cost / ctx.a3_max_deg
    best, best_c = None, math.inf
    for s in range(1, L + 1):
        P1 = se2.compose(p0, g.power(s))                          # (n, 3) after s cycles of a
        if s == L:
            ends = P1[:, None, :]
            a_i, b_i = np.arange(n)[:, None], np.arange(n)[:, None]
        else:
            Db = g.power(L - s)
            ends = se2.compose(P1[:, None, :], Db[None, :, :])   # (n, n, 3)
            a_i, b_i = np.arange(n)[:, None], np.arange(n)[None, :]
        err = np.hypot(ends[..., 0] - tgt[0], ends[..., 1] - tgt[1]) + \
            lever_m * np.abs(se2.angle_diff(ends[..., 2], tgt[2]))
        a, b = g.a3[a_i], g.a3[b_i]
        c = s * g.cost[a_i] + (L - s) * g.cost[b_i] + w * np.abs(b - a)
        if prev is not None:
            c = c + w * np.abs(a - prev)
        if nxt is not None:
            c = c + w * np.abs(nxt - b)
        c = np.where(err <= tol_m, np.broadcast_to(c, err.shape), np.inf)
        k = int(np.argmin(c))
        if c.flat[k] < best_c:
            best_c = float(c.flat[k])
            ia, ib = np.unravel_index(k, c.shape)
            ai, bi = float(np.broadcast_to(a, c.shape)[ia, ib]), float(np.broadcast_to(b, c.shape)[ia, ib])
            best = [(ai, g.k1, g.direction)] * s + [(bi, g.k1, g.direction)] * (L - s)
    return best


def smooth_controls(ctx, q, controls: Sequence[Control], budget_s: float = 0.05) -> list[Control]:
    """A lower-cost, still collision-free and goal-reaching rewrite of ``controls`` (module doc).

    Parameters
    ----------
    ctx : PlanningContext
    q : Query
    controls : sequence of (a3_deg, k1, direction)
        The search's controls; they must end within the goal tolerance.
    budget_s : float
        Wall-clock budget (s); the best sequence found so far is returned when it runs out.
    """
    ctrl = list(controls)
    if len(ctrl) < 2:
        return ctrl
    t_end = time.perf_counter() + budget_s
    start = np.asarray(q.start, dtype=float)
    poses = _chain(ctx, start, ctrl)
    if not _in_goal(poses[-1], q):
        return ctrl
    cost = plan_cost(ctx, ctrl)
    tabs = {t.direction: t for t in ctx.fine_tables}
    grids = {d: _Grid.build(ctx, t) for d, t in tabs.items()}

    def tail_move() -> bool:
        nonlocal ctrl, poses, cost
        r = _best_tail(ctx, q, ctrl, poses, len(ctrl) - _TAIL_MAX, cost, 1, t_end)
        if r is None:
            return False
        ctrl, cost = r
        poses = _chain(ctx, start, ctrl)
        return True

    tail_move()
    changed = True
    while changed and time.perf_counter() < t_end:
        changed = False
        for L in _WINDOWS:
            i = 0
            while i + L <= len(ctrl) and time.perf_counter() < t_end:
                win = ctrl[i:i + L]
                d = win[0][2]
                if any(c[2] != d for c in win) or d not in tabs or turn_flips(win) == 0:
                    i += 1
                    continue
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
                c_new = plan_cost(ctx, new)
                if c_new >= cost - 1e-9:
                    i += 1
                    continue
                head = _chain(ctx, poses[i], new_win)
                # the rest moves rigidly with the window's new end pose
                rest = se2.compose(head[-1], se2.relative(poses[i + L], poses[i + L:]))
                new_poses = np.concatenate([poses[:i], head[:-1], rest], axis=0)
                if not _in_goal(new_poses[-1], q):
                    r = _best_tail(ctx, q, new, new_poses, len(new) - 2, cost, 1, t_end)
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
                i += L
        if tail_move():
            changed = True
    return ctrl
