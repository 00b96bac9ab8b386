"""The default planner: weighted A* over whole gait cycles (a Hybrid-A*/State Lattice).

Nodes carry continuous SE(2) poses; the closed set is discretised into cells
of ``cell_m`` and ``heading_bins`` heading bins (one node per bin). A node's
successors are the selected library primitives applied for one cycle from its
pose (forward A3 steps, backward ones at a cost); every successor's swept
footprint is checked with the conservative
:class:`~arcnav.collision.search.CycleChecker` in one batch. Cost: the
:class:`~arcnav.planning.costs.CostModel` (gait cycles, backward cycles,
direction switches, turning, steering change, arc excess), added up here from
the arrays it built. The previous A3 is the node's parent edge; it does not
enter the closed-set key. ``f = g + w h`` with the
:class:`~arcnav.planning.heuristics.Heuristic` (2-D Dijkstra distance and
Reeds-Shepp/Dubins distance, in cycles).

Configuration comes in one channel: the weight and the approach from the
context's :class:`~arcnav.planning.problem.PlannerOptions`, the closed set's
discretisation as a :class:`Lattice`, the stopping rules as
:class:`SearchLimits` (an expansion budget, the expansion limit and the
time limit, a safety stop reported in the error when it fires).

Final approach: whenever a node is within reach of the goal, try
:func:`~arcnav.planning.analytic.one_shot` (1-2 cycles of a continuous A3),
and for a constrained goal heading an OMPL Reeds-Shepp/Dubins connection
tracked with whole cycles; the first collision-free connection ends the
search. The caller verifies the plan exactly.

Pockets: the corridor heuristic only asks for room about the body centre, so
it can connect a goal that the swept body cannot walk into; the forward search
would then flood the whole map. :class:`GoalFlood` searches backward from the
goal region, a batch at a time alongside the forward search (the planner starts
it once a query exceeds the fine lattice's budget), and when it closes without
reaching the start the search stops with :class:`GoalPocket`.
"""
from __future__ import annotations

import heapq
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from arcnav import se2
from arcnav.errors import NoSolutionError
from arcnav.planning.analytic import FineTable, one_shot, track_reference
from arcnav.planning.goal import SEARCH_MARGIN
from arcnav.planning.heuristics import Heuristic
from arcnav.planning.problem import PlanningContext, Query
from arcnav.primitives.control import Control, Direction
from arcnav.se2 import PoseLike

log = logging.getLogger(__name__)

# the Reeds-Shepp/Dubins connection (:class:`~arcnav.planning.ompl_adapter.CurvePath`):
# ``(pose, goal, keep) -> (reference poses, directions)``, ``(None, None)`` when there is none or ``keep`` says no
CurvePathFn = Callable[[PoseLike, PoseLike, Callable[[NDArray[np.float64]], bool]],
                       tuple[NDArray[np.float64] | None, NDArray[np.int64] | None]]

__all__ = ["Lattice", "SearchLimits", "SearchResult", "ExpansionBudget", "lattice_search", "lattice_search_python",
           "build_heuristic", "GoalFlood", "GoalPocket", "check_limits", "clearance_weights"]


@dataclass(frozen=True)
class Lattice:
    """The closed set's discretisation: cells of ``cell_m`` (m) x ``heading_bins`` heading bins."""

    cell_m: float
    heading_bins: int


@dataclass(frozen=True)
class SearchLimits:
    """When a search stops without a plan.

    ``expansion_budget`` (None: none) raises :class:`ExpansionBudget` (the
    planner then retries on a coarser lattice); ``max_expansions`` and the
    wall-clock ``deadline`` (a :func:`time.perf_counter` value, ``time_limit_s``
    after the planning started) are safety stops that end the query with a
    :class:`~arcnav.errors.NoSolutionError` saying which one fired.
    """

    deadline: float
    time_limit_s: float
    max_expansions: int
    expansion_budget: int | None = None


class ExpansionBudget(NoSolutionError):
    """The search used its expansion budget (the caller may retry on a coarser lattice)."""

    def __init__(self, reason: str, expansions: int) -> None:
        super().__init__(reason)
        self.expansions = expansions


@dataclass(frozen=True)
class SearchResult:
    """Controls ``[(a3_deg, k1, direction), ...]`` from the start, and statistics."""

    controls: tuple[Control, ...]
    expansions: int
    heuristic_time_s: float
    tree: Any = None  # (E, 2, 2) float array of expanded edges (xy from -> xy to), when requested


@dataclass(frozen=True)
class _ClosedSet:
    """The closed-set discretisation: cells of ``1 / inv_cell`` m from the distance field's origin
    x ``bins`` heading bins, one integer key per (cell, bin)."""

    ox: float
    oy: float
    inv_cell: float
    bins: int
    inv_bin: float
    width: int  # cells per row, with a margin

    @classmethod
    def of(cls, ctx: PlanningContext, lattice: Lattice) -> _ClosedSet:
        ox, oy = ctx.dfield.origin_xy_m
        inv_cell = 1.0 / float(lattice.cell_m)
        bins = int(lattice.heading_bins)
        return cls(float(ox), float(oy), inv_cell, bins, bins / (2.0 * math.pi),
                   int(math.ceil((ctx.map.bounds[2] - ox) * inv_cell)) + 4)

    def keys(self, x: NDArray[np.float64], y: NDArray[np.float64], th: NDArray[np.float64]) -> NDArray[np.int64]:
        ix = ((x - self.ox) * self.inv_cell).astype(np.int64)
        iy = ((y - self.oy) * self.inv_cell).astype(np.int64)
        ib = (((th + math.pi) * self.inv_bin).astype(np.int64)) % self.bins
        return (iy * self.width + ix) * self.bins + ib


def build_heuristic(ctx: PlanningContext, q: Query,
                    curve_distance: Callable[[PoseLike, PoseLike], float] | None) -> tuple[Heuristic, np.ndarray]:
    """The query's heuristic and its 2-D distance map (raises NoSolutionError when unreachable)."""
    grid = ctx.corridor
    d2 = grid.distance_from(q.goal[:2], q.start[:2])
    sr, sc = grid.cell_of(np.array(q.start[:2]))
    if not np.isfinite(d2[sr, sc]):
        gr, gc = grid.cell_of(np.array(q.goal[:2]))
        where = "the goal" if not grid.passable[gr, gc] else ("the start" if not grid.passable[sr, sc] else "start and goal")
        raise NoSolutionError(
            f"goal unreachable: no corridor wide enough for the robot (clearance {grid.radius_m:.2f} m "
            f"about the body centre) connects start and goal; {where} has no such room" if where != "start and goal"
            else f"goal unreachable: no corridor wide enough for the robot (clearance {grid.radius_m:.2f} m about "
                 "the body centre) connects start and goal")
    succ = ctx.successors
    motion = None
    if ctx.opts.motion_heuristic:
        aim = q.region.aimed()
        table = ctx.motion_table
        motion = (table, table.query(q.goal, aim.tol_xy_m, aim.tol_theta_rad, succ.step_m, aim.any_heading,
                                     slack_m=grid.cell_m * math.sqrt(2.0)))
    per_cost_m = ctx.metres_per_cost_m   # metres of travel per cycle of cost at best
    h = Heuristic(grid, d2, q.goal, per_cost_m, q.tol_xy_m, q.tol_theta_rad, curve_distance,
                  succ.r_min_m, curve_window_m=3.0 * min(succ.r_min_m, 25.0) + 2.0, motion=motion)
    return h, d2


def _connect(ctx: PlanningContext, pose: np.ndarray, q: Query, tables: list[FineTable]) -> list[Control] | None:
    check = ctx.cycles.check
    for cand in one_shot(pose, q.region, tables, n_max=ctx.opts.approach_cycles):
        p = pose
        ok = True
        for c in cand:
            if not check(p, c):
                ok = False
                break
            p = np.array(se2.compose_one(p, _disp(tables, c.a3_deg, c.direction)))
        if ok:
            return cand
    return None


def _disp(tables: list[FineTable], a3: float, direction: Direction) -> np.ndarray:
    for t in tables:
        if t.direction == direction:
            i = int(np.argmin(np.abs(t.a3_deg - a3)))
            d: np.ndarray = t.disp[i]
            return d
    raise KeyError(direction)


def _curve_connect(ctx: PlanningContext, pose: np.ndarray, q: Query, tables: list[FineTable],
                   curve_path: CurvePathFn | None) -> list[Control] | None:
    """Track the Reeds-Shepp/Dubins connection to the goal with whole cycles (checked as it goes)."""
    if curve_path is None:
        return None
    cycles = ctx.cycles
    maybe_free = cycles.maybe_free_centres
    # cheap rejection, on every sixth sample first: the body centre along the curve must have room, and the
    # body itself must fit on the curve (tracking it with whole cycles costs tens of milliseconds)
    ref, dirs = curve_path(pose, np.asarray(q.goal),
                           lambda P: bool(np.all(maybe_free(P))) and bool(np.all(cycles.poses_free(P[1:]))))
    if ref is None or dirs is None or len(ref) < 2:
        return None
    if not bool(np.all(maybe_free(ref))):
        return None
    return track_reference(pose, ref, dirs, q.region, {t.direction: t for t in tables},
                           n_final=ctx.opts.approach_cycles, cycle_ok=ctx.cycles.check)


START_BLOCKED = ("no gait cycle from the start pose is collision-free: the swept body (body wave and legs) "
                 "does not fit there at this heading")


def reach_m(ctx: PlanningContext, q: Query) -> float:
    """How near the goal (m) a node tries the one-shot connection (:func:`~arcnav.planning.analytic.one_shot`)."""
    return (ctx.opts.approach_cycles + 0.5) * ctx.successors.step_m + q.tol_xy_m


def curve_window_m(ctx: PlanningContext, reach: float) -> float:
    """How near the goal (m) a node tries the Reeds-Shepp/Dubins connection: two minimum radii beyond the
    one-shot's reach (farther, tracking a curve with whole cycles rarely succeeds and costs tens of ms)."""
    return 2.0 * min(ctx.successors.r_min_m, 25.0) + reach


def clearance_weights(ctx: PlanningContext) -> tuple[float, float]:
    """``(cost, clearance_m)`` of the clearance term: ``cost (1 - m / clearance_m)^2`` cycles for a cycle whose
    conservative clearance ``m`` (the least distance-field value less disc radius) is below ``clearance_m``."""
    o = ctx.opts
    w, m = float(o.clearance_cost), float(o.clearance_m)
    return (w, m) if (w > 0 and m > 0) else (0.0, 1.0)


def check_limits(limits: SearchLimits, expansions: int, goal_flood: GoalFlood | None, start: np.ndarray) -> None:
    """The search's checks every 64 expansions: raise when a limit or the goal flood stops it."""
    if time.perf_counter() > limits.deadline:
        raise NoSolutionError(
            f"time limit {limits.time_limit_s:g} s reached after {expansions} expansions without reaching the goal")
    if expansions > limits.max_expansions:
        raise NoSolutionError(f"expansion limit {limits.max_expansions} reached")
    if limits.expansion_budget is not None and expansions >= limits.expansion_budget:
        raise ExpansionBudget(f"expansion budget {limits.expansion_budget} used", expansions)
    # the goal flood: 64 poses every 256 expansions (a pose of the flood costs about what four expansions do)
    if goal_flood is not None and (expansions & 255) == 0 and not goal_flood.closed and goal_flood.step(64) \
            and not goal_flood.near(start):
        raise GoalPocket(goal_flood.reason())


def exhausted_reason(expansions: int, lattice: Lattice) -> str:
    return (f"search exhausted after {expansions} expansions: no sequence of the selected primitives reaches the goal "
            f"(cell {float(lattice.cell_m):.2f} m, {int(lattice.heading_bins)} heading bins)")


def lattice_search(ctx: PlanningContext, q: Query, heuristic: tuple[Heuristic, np.ndarray], lattice: Lattice,
                   limits: SearchLimits, *, curve_path: CurvePathFn | None = None, record_tree: bool = False,
                   goal_flood: GoalFlood | None = None) -> SearchResult:
    """Weighted A* over gait cycles from ``q.start`` to the goal region (its aimed part, :mod:`.goal`).

    ``heuristic`` is :func:`build_heuristic`'s result; ``lattice`` the closed
    set's discretisation; ``limits`` the stopping rules (:class:`SearchLimits`).
    ``curve_path`` (``pose, goal -> (reference poses, directions)``) enables the
    Reeds-Shepp/Dubins connection for a constrained goal heading.
    ``goal_flood`` (a :class:`GoalFlood`) is advanced by 64 poses every 256
    expansions; when it closes without the start, the search stops with its
    reason.
    Raises :class:`NoSolutionError` (with the reason) when the goal is
    unreachable, the search space is exhausted or a limit stops it.

    Runs the compiled core (:mod:`.core`) unless the options' ``search_core`` is ``python``; this
    function's own loop is the reference both are tested against.
    """
    if ctx.opts.search_core == "compiled" and getattr(heuristic[0], "curve", None) is None:
        # (the compiled heuristic has no Reeds-Shepp term: with the motion table off and a goal heading, the
        # reference search runs)
        from arcnav.planning.core import lattice_search_compiled  # noqa: PLC0415

        return lattice_search_compiled(ctx, q, heuristic, lattice, limits, curve_path=curve_path,
                                       record_tree=record_tree, goal_flood=goal_flood)
    return lattice_search_python(ctx, q, heuristic, lattice, limits, curve_path=curve_path, record_tree=record_tree,
                                 goal_flood=goal_flood)


def lattice_search_python(ctx: PlanningContext, q: Query, heuristic: tuple[Heuristic, np.ndarray], lattice: Lattice,
                          limits: SearchLimits, *, curve_path: CurvePathFn | None = None, record_tree: bool = False,
                          goal_flood: GoalFlood | None = None) -> SearchResult:
    """:func:`lattice_search` in Python: the reference of the compiled core (the same decisions in the same order)."""
    opts = ctx.opts
    w = float(opts.weight)
    t0 = time.perf_counter()
    h_fn, _ = heuristic
    t_h = time.perf_counter() - t0
    h_xyt = getattr(h_fn, "of_xyt", None)  # a Heuristic takes coordinate arrays (no stacking)
    motion = getattr(h_fn, "motion", None)
    tables = list(ctx.fine_tables.values())
    region = q.region
    aim = region.aimed()

    start = np.array(q.start, dtype=float)
    if aim.contains(start):
        return SearchResult((), 0, t_h)
    succ = ctx.successors
    cost_model = ctx.costs
    # direct connection from the start (short queries)
    reach = reach_m(ctx, q)
    reach2 = reach * reach
    D = succ.displacements
    Dx, Dy, Dth = D[:, 0].copy(), D[:, 1].copy(), D[:, 2].copy()
    cdth = [math.cos(v) for v in Dth.tolist()]
    sdth = [math.sin(v) for v in Dth.tolist()]
    dir_change = cost_model.direction_change_cost
    steer_w = cost_model.steer_per_deg
    clear_w, clear_m = clearance_weights(ctx)
    checker = ctx.cycles.batch
    check_all = checker.check_all
    key_of = _ClosedSet.of(ctx, lattice).keys
    gx, gy = q.goal[0], q.goal[1]
    # the goal test, inlined: the aimed region's tolerances
    tol2 = aim.tol_xy_m ** 2
    theta_free = aim.any_heading
    tol_theta = aim.tol_theta_rad
    heading_goal = q.goal[2]
    curve_on = (not theta_free) and curve_path is not None

    # node: (x, y, theta, g, parent, successor index, backward flag, key)
    k0 = int(key_of(start[0:1], start[1:2], start[2:3])[0])
    nodes: list[tuple[float, float, float, float, int, int, int, int]] = [
        (float(start[0]), float(start[1]), float(start[2]), 0.0, -1, -1, -1, k0)]
    CLOSED = -1.0
    best_g: dict[int, float] = {k0: 0.0}  # CLOSED marks expanded keys
    h0 = float(h_fn(start[None, :])[0])
    if motion is not None:
        h0 = max(h0, h_fn.motion_cycles(float(start[0]), float(start[1]), float(start[2]),
                                        math.cos(float(start[2])), math.sin(float(start[2])), -1))
    heap: list[tuple[float, int]] = [(w * h0, 0)]
    expansions = 0
    tree: list[tuple[float, float, float, float]] = [] if record_tree else None  # type: ignore[assignment]
    next_curve = curve_fails = 0
    window = curve_window_m(ctx, reach)
    controls_of = [succ.control(i) for i in range(len(succ))]
    a3_of = [c.a3_deg for c in controls_of]
    costs_l = cost_model.successor_costs.tolist()
    bwd_l = [1 if b else 0 for b in succ.is_backward]
    heappush, heappop = heapq.heappush, heapq.heappop

    def controls_to(n: int) -> list[Control]:
        out: list[Control] = []
        while n > 0:
            out.append(controls_of[nodes[n][5]])
            n = nodes[n][4]
        out.reverse()
        return out

    def done(n: int, tail: list[Control]) -> SearchResult:
        tr = None
        if record_tree and tree:
            tr = np.array(tree).reshape(-1, 2, 2)
        return SearchResult(tuple(controls_to(n) + tail), expansions, t_h, tr)

    while heap:
        _, n = heappop(heap)
        x, y, th, g_n, _, _, b_n, kn = nodes[n]
        if best_g.get(kn) == CLOSED:
            continue
        best_g[kn] = CLOSED
        expansions += 1
        if (expansions & 63) == 0:
            check_limits(limits, expansions, goal_flood, start)
        ex, ey = x - gx, y - gy
        d2 = ex * ex + ey * ey
        pose = np.array([x, y, th])
        if d2 < reach2:
            tail = _connect(ctx, pose, q, tables)
            if tail is not None:
                return done(n, tail)
        if curve_on:
            dist_goal = math.sqrt(d2)
            if dist_goal < window and expansions >= next_curve:
                # analytic expansion, more often the closer the node (Nav2's rule)
                tail = _curve_connect(ctx, pose, q, tables, curve_path)
                if tail is not None:
                    return done(n, tail)
                # the next attempt after a while, longer after every failure (untrackable curves cluster)
                next_curve = expansions + max(1, int(32.0 * dist_goal / window)) * (1 << min(curve_fails, 6))
                curve_fails += 1
        if clear_w > 0:
            margin = checker.clearance_all(pose)
            idx = np.flatnonzero(margin >= 0.0)
        else:
            idx = np.flatnonzero(check_all(pose))
        if idx.size == 0:
            if n == 0:
                raise NoSolutionError(START_BLOCKED)
            continue
        pen = [0.0] * len(idx)
        if clear_w > 0:
            for j, mj in enumerate(margin[idx].tolist()):
                if mj < clear_m:
                    t = 1.0 - mj / clear_m
                    pen[j] = clear_w * t * t
        c, s = math.cos(th), math.sin(th)
        dxi, dyi = Dx[idx], Dy[idx]
        sx = x + c * dxi - s * dyi
        sy = y + s * dxi + c * dyi
        sth = se2.wrap_angle(th + Dth[idx])
        ks = key_of(sx, sy, sth).tolist()
        hs = (h_xyt(sx, sy, sth) if h_xyt is not None else h_fn(np.stack([sx, sy, sth], axis=-1))).tolist()
        sxl, syl, stl = sx.tolist(), sy.tolist(), sth.tolist()
        i_n = nodes[n][5]
        a3_n = a3_of[i_n] if i_n >= 0 else None
        for j, i in enumerate(idx.tolist()):
            k = ks[j]
            b = bwd_l[i]
            g2 = g_n + costs_l[i]
            if a3_n is not None:
                g2 += steer_w * abs(a3_of[i] - a3_n)
            if b_n >= 0 and b != b_n:
                g2 += dir_change
            g2 += pen[j]
            old = best_g.get(k)
            if old is not None and (old == CLOSED or g2 >= old):
                continue
            best_g[k] = g2
            m = len(nodes)
            xj, yj, tj = sxl[j], syl[j], stl[j]
            nodes.append((xj, yj, tj, g2, n, i, b, k))
            if record_tree:
                tree.append((x, y, xj, yj))
            ddx, ddy = xj - gx, yj - gy
            if ddx * ddx + ddy * ddy <= tol2 and (theta_free or abs(se2.angle_diff(tj, heading_goal)) <= tol_theta):
                return done(m, [])
            hj = hs[j]
            if motion is not None:
                ct = c * cdth[i] - s * sdth[i]
                st = s * cdth[i] + c * sdth[i]
                hm = h_fn.motion_cycles(xj, yj, tj, ct, st, b)
                if hm > hj:
                    hj = hm
            heappush(heap, (g2 + w * hj, m))
    raise NoSolutionError(exhausted_reason(expansions, lattice))


class GoalPocket(NoSolutionError):
    """The goal lies in a pocket the robot cannot walk into (found by :class:`GoalFlood`)."""


class GoalFlood:
    """A search backward from the goal region, run in batches: does the goal lie in a closed pocket?

    A flood over the forward search's closed-set discretisation (``cell_m`` x
    ``heading_bins``) from goal poses (the goal and four points at half the
    tolerance, each at every heading bin the tolerance admits) through the
    predecessors ``p = g * d_i^-1`` of every successor primitive ``i`` whose
    cycle from ``p`` passes the search's own check. When it runs out of poses
    (:attr:`closed`), no sequence of the selected primitives enters that region
    from anywhere else -- the forward search would flood the rest of the map
    before saying so. Like the forward search's own "exhausted", this holds at
    the discretisation's resolution; it is not a proof in the continuum.
    """

    def __init__(self, ctx: PlanningContext, q: Query, lattice: Lattice) -> None:
        self._inv = se2.inverse(ctx.successors.displacements)
        self._checker = ctx.cycles.batch
        self._compiled = ctx.core_discs if ctx.opts.search_core == "compiled" else None
        if self._compiled is not None:
            from arcnav.planning.core import load_core  # noqa: PLC0415

            self._core: Any = load_core()  # once: load_core checks the build against its source file
        self._grid = g = _ClosedSet.of(ctx, lattice)
        gx, gy, gth = (float(v) for v in q.goal)
        h = 0.5 * q.tol_xy_m
        if q.tol_theta_rad >= math.pi:
            headings = (np.arange(g.bins) + 0.5) / g.inv_bin - math.pi
        else:
            n_th = max(1, int(math.ceil(q.tol_theta_rad * g.inv_bin)))
            headings = gth + np.linspace(-q.tol_theta_rad, q.tol_theta_rad, 2 * n_th + 1) * SEARCH_MARGIN
        seeds = np.array([(gx + dx, gy + dy, t) for dx, dy in ((0, 0), (h, 0), (-h, 0), (0, h), (0, -h))
                          for t in headings])
        seeds[:, 2] = se2.wrap_angle(seeds[:, 2])
        self._seen: set[int] = set()
        self._frontier: list[NDArray[np.float64]] = []
        self._flood: Any = None   # the compiled flood (csrc/core.cpp GoalFloodCore): the same batches, in C++
        if self._compiled is not None:
            keys = {"ox": g.ox, "oy": g.oy, "inv_cell": g.inv_cell, "bins": g.bins, "inv_bin": g.inv_bin,
                    "width": g.width}
            self._flood = self._core.GoalFlood(self._compiled, np.ascontiguousarray(self._inv, dtype=float), keys,
                                               np.ascontiguousarray(seeds, dtype=float))
        else:
            self._add(seeds)
        self._expansions = 0

    def _add(self, P: np.ndarray) -> None:
        keys = self._grid.keys(P[:, 0], P[:, 1], P[:, 2]).tolist()
        seen = self._seen
        new = []
        for j, k in enumerate(keys):
            if k not in seen:
                seen.add(k)
                new.append(j)
        if new:
            self._frontier.append(P[new])

    @property
    def closed(self) -> bool:
        return bool(self._flood.closed) if self._flood is not None else not self._frontier

    @property
    def expansions(self) -> int:
        """Frontier poses expanded so far."""
        return int(self._flood.expansions) if self._flood is not None else self._expansions

    def near(self, pose: PoseLike) -> bool:
        """Whether the flood reached ``pose``'s cell x bin or one next to it (the start inside the pocket)."""
        if self._flood is not None:
            return bool(self._flood.near(float(pose[0]), float(pose[1]), float(pose[2])))
        g = self._grid
        d = np.array([-1.0, 0.0, 1.0])
        dx, dy, db = (a.ravel() for a in np.meshgrid(d, d, d, indexing="ij"))
        x = float(pose[0]) + dx / g.inv_cell
        y = float(pose[1]) + dy / g.inv_cell
        th = float(se2.wrap_angle(pose[2])) + db / g.inv_bin
        return any(k in self._seen for k in g.keys(x, y, th).tolist())

    def reason(self) -> str:
        return (f"goal unreachable: searched backward, the goal region closes after {self.reached} poses "
                f"({1.0 / self._grid.inv_cell:.2f} m cells, {self._grid.bins} heading bins) without reaching the start: "
                "no sequence of the selected primitives walks into it from outside (a pocket the swept "
                "body cannot enter)")

    @property
    def reached(self) -> int:
        """Distinct cells x heading bins reached so far."""
        return int(self._flood.reached) if self._flood is not None else len(self._seen)

    def _check_each(self, pred: NDArray[np.float64]) -> NDArray[np.bool_]:
        return self._checker.check_each(pred)

    def step(self, n_poses: int, batch: int = 64) -> bool:
        """Expand up to ``n_poses`` frontier poses (``batch`` at a time); True once closed."""
        if self._flood is not None:
            return bool(self._flood.step(int(n_poses), int(batch)))
        done = 0
        while self._frontier and done < n_poses:
            P = self._frontier.pop()
            if len(P) > batch:
                self._frontier.append(P[batch:])
                P = P[:batch]
            done += len(P)
            pred = se2.compose(P[:, None, :], self._inv[None, :, :])  # (k, n, 3): cycles ending at P
            free = self._check_each(pred)
            if free.any():
                self._add(pred[free])
        self._expansions += done
        return self.closed

