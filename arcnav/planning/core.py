"""The compiled search core (``arcnav.planning._core``, ``csrc/core.cpp``) and its adapter.

:func:`lattice_search_compiled` is :func:`~arcnav.planning.lattice.lattice_search` with the
expansion loop, the successors' collision look-ups (disc covers on the distance field), the
clearance cost, the heuristic (corridor and motion table) and the open list in C++ (pybind11). The
compiled loop hands control back here exactly where the Python search runs Python code: every 64
expansions (the time limit, the expansion limit and budget, the backward goal flood) and near the
goal (the one-shot connection and the Reeds-Shepp/Dubins connection, :mod:`.analytic`). Its
arithmetic is the Python search's, operation for operation, so on the same inputs both return the
same plan (``tests/test_planning_core.py``); :attr:`PlannerOptions.search_core
<arcnav.planning.problem.PlannerOptions.search_core>` picks one (``compiled`` by default, ``python``
for the reference).

Two fast paths in the compiled check skip work whose answer is known, never changing it: the
distance field is 1-Lipschitz, so a field value at a footprint's bounding point larger than the
footprint's reach from it (plus the cells' rounding) means every disc clears (the module comment of
``csrc/core.cpp``).

The module is built by ``pip install -e .`` (``setup.py``); the source's SHA-256 is compiled in, and
:func:`load_core` refuses a build older than the source beside it (say ``pip install -e .`` again).
"""
from __future__ import annotations

import hashlib
import logging
import math
import time
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any

import numpy as np

from arcnav.collision.search import SearchChecker
from arcnav.errors import CoreBuildError, NoSolutionError
from arcnav.planning.heuristics import Heuristic
from arcnav.planning.problem import PlanningContext, Query
from arcnav.primitives.control import Control

if TYPE_CHECKING:  # annotations only: lattice imports this module
    from arcnav.planning.lattice import CurvePathFn, GoalFlood, Lattice, SearchLimits, SearchResult

log = logging.getLogger(__name__)

__all__ = ["CoreBuildError", "load_core", "discs_spec", "corridor_spec", "lattice_search_compiled"]

_SOURCE = Path(__file__).resolve().parents[2] / "csrc" / "core.cpp"


def load_core() -> ModuleType:
    """The compiled module ``arcnav.planning._core``; :class:`CoreBuildError` when it is missing or stale."""
    try:
        from arcnav.planning import _core  # noqa: PLC0415
    except ImportError as exc:
        raise CoreBuildError(f"the compiled planner core arcnav.planning._core is not built ({exc}): run `pip install -e .` "
                             "in the repository (it needs a C++ compiler), or plan with search_core='python'") from None
    if _SOURCE.is_file():  # an editable install: the source is beside the package
        want = hashlib.sha256(_SOURCE.read_bytes()).hexdigest()
        if str(_core.SOURCE_HASH) != want:
            raise CoreBuildError(f"the compiled planner core is older than {_SOURCE}: run `pip install -e .` again "
                                 "to rebuild it")
    return _core


GROUP_M = 0.25  # side (m) of the squares a footprint's discs are grouped by (discs_spec)


def discs_spec(checker: SearchChecker, group_m: float = GROUP_M) -> dict[str, Any]:
    """The compiled core's ``discs`` entry for a :class:`~arcnav.collision.search.SearchChecker`.

    Three levels of the same conservative test, each a lower bound of the one below: the pose's own field
    value against the reach of every footprint (``thr_all``), one look-up per footprint at its discs' mean
    (``bx``, ``by``, ``thr``), and one per *group* (the footprint's discs in one ``group_m`` square of its
    start frame, contiguous; ``gx``, ``gy``, ``gthr``, footprint ``k``'s groups ``fgroup[k]:fgroup[k + 1]``,
    group ``g``'s discs ``gstart[g]:gstart[g + 1]``). A level whose bound clears what the search needs skips
    the levels below; near an obstacle only the groups next to it read their discs. Each bound is the field
    at a point less the farthest disc edge from it and ``(sqrt 2 + 1) h`` (the sub-cells' rounding), as the
    field is 1-Lipschitz between sub-cell centres: the verdicts and the clearances below the need are those
    of the discs themselves.
    """
    h = float(checker.dfield.h_m)
    field = checker._flat.reshape(checker._H, checker._W)
    cx0, cy0 = np.asarray(checker._cx, dtype=float), np.asarray(checker._cy, dtype=float)
    radii0 = np.asarray(checker.radii, dtype=float)
    starts = np.append(checker.starts, len(radii0)).astype(np.int64)
    n = checker.n
    slack = (math.sqrt(2.0) + 1.0) * h + 1e-4
    bx, by, thr = np.empty(n), np.empty(n), np.empty(n)
    order, gx, gy, gthr, gstart, fgroup = [], [], [], [], [0], [0]
    side = max(float(group_m), h) / h   # sub-cells
    for k in range(n):
        a, b = int(starts[k]), int(starts[k + 1])
        cx, cy, rr = cx0[a:b], cy0[a:b], radii0[a:b]
        bx[k], by[k] = float(cx.mean()), float(cy.mean())
        thr[k] = float(np.max(np.hypot(cx - bx[k], cy - by[k]) * h + rr)) + slack
        cell = np.floor(cx / side).astype(np.int64) * 1_000_003 + np.floor(cy / side).astype(np.int64)
        _, grp = np.unique(cell, return_inverse=True)
        for g in range(int(grp.max()) + 1):
            idx = np.flatnonzero(grp == g)
            mx, my = float(cx[idx].mean()), float(cy[idx].mean())
            order.append(a + idx)
            gx.append(mx)
            gy.append(my)
            gthr.append(float(np.max(np.hypot(cx[idx] - mx, cy[idx] - my) * h + rr[idx])) + slack)
            gstart.append(gstart[-1] + len(idx))
        fgroup.append(len(gx))
    perm = np.concatenate(order) if order else np.zeros(0, dtype=np.int64)
    thr_all = float(np.max(np.hypot(cx0, cy0) * h + radii0)) + slack
    x0, y0, x1, y1 = checker._inner
    return {"field": field, "ox": float(checker._ox), "oy": float(checker._oy), "inv_h": float(checker._inv_h),
            "h": h, "x0": float(x0), "y0": float(y0), "x1": float(x1), "y1": float(y1),
            "cx": np.ascontiguousarray(cx0[perm]), "cy": np.ascontiguousarray(cy0[perm]),
            "radii": np.ascontiguousarray(radii0[perm]), "starts": starts, "bx": bx, "by": by, "thr": thr,
            "thr_all": thr_all, "gx": np.array(gx), "gy": np.array(gy), "gthr": np.array(gthr),
            "gstart": np.array(gstart, dtype=np.int64), "fgroup": np.array(fgroup, dtype=np.int64)}


def corridor_spec(h: Heuristic) -> dict[str, Any]:
    """The compiled core's ``corridor`` entry: the corridor heuristic's bilinear table."""
    hi_v, hi_u = h._hi
    return {"corners": np.ascontiguousarray(h._corners, dtype=float), "corner_w": int(h._corner_w),
            "u0": float(h._u0), "v0": float(h._v0), "inv_cell": float(h._inv_cell), "hi_u": float(hi_u),
            "hi_v": float(hi_v), "slack_m": float(h.slack_m), "inv_step": float(h.inv_step)}


def lattice_search_compiled(ctx: PlanningContext, q: Query, heuristic: tuple[Heuristic, np.ndarray], lattice: Lattice,
                            limits: SearchLimits, *, curve_path: CurvePathFn | None = None, record_tree: bool = False,
                            goal_flood: GoalFlood | None = None) -> SearchResult:
    """:func:`~arcnav.planning.lattice.lattice_search`, compiled (module doc): the same arguments, result and errors."""
    from arcnav.planning import lattice as L  # noqa: PLC0415  (lattice imports this module)

    core = load_core()
    opts = ctx.opts
    t0 = time.perf_counter()
    h_fn, _ = heuristic
    t_h = time.perf_counter() - t0
    tables = list(ctx.fine_tables.values())
    aim = q.region.aimed()
    start = np.array(q.start, dtype=float)
    if aim.contains(start):
        return L.SearchResult((), 0, t_h)
    succ = ctx.successors
    cm = ctx.costs
    D = succ.displacements
    reach_m = L.reach_m(ctx, q)
    keys = L._ClosedSet.of(ctx, lattice)
    curve_on = (not aim.any_heading) and curve_path is not None
    clear_w, clear_m = L.clearance_weights(ctx)
    spec: dict[str, Any] = {
        "discs": ctx.core_discs, "corridor": corridor_spec(h_fn),
        "motion": h_fn.motion_spec() if h_fn.motion is not None else None,
        "dx": np.ascontiguousarray(D[:, 0]), "dy": np.ascontiguousarray(D[:, 1]),
        "dth": np.ascontiguousarray(D[:, 2]),
        "cost": np.ascontiguousarray(cm.successor_costs, dtype=float),
        "a3": np.array([p.a3_deg for p in succ.primitives], dtype=float),
        "bwd": np.ascontiguousarray(succ.is_backward, dtype=np.int8),
        "weight": float(opts.weight), "steer_per_deg": float(cm.steer_per_deg),
        "dir_change": float(cm.direction_change_cost), "clearance_cost": clear_w, "clearance_m": clear_m,
        "key_ox": keys.ox, "key_oy": keys.oy, "key_inv_cell": keys.inv_cell, "key_inv_bin": keys.inv_bin,
        "key_bins": keys.bins, "key_width": keys.width,
        "gx": float(q.goal[0]), "gy": float(q.goal[1]), "gth": float(q.goal[2]), "tol2": float(aim.tol_xy_m) ** 2,
        "theta_free": bool(aim.any_heading), "tol_theta": float(aim.tol_theta_rad), "reach2": reach_m * reach_m,
        "curve_on": bool(curve_on), "curve_window": L.curve_window_m(ctx, reach_m), "record_tree": bool(record_tree),
        "sx": float(start[0]), "sy": float(start[1]), "sth": float(start[2]),
    }
    search = core.LatticeCore(spec)
    controls_of = [succ.control(i) for i in range(len(succ))]

    def done(n: int, tail: list[Control]) -> SearchResult:
        tr = None
        if record_tree:
            t = np.asarray(search.tree())
            tr = t if len(t) else None
        head = [controls_of[int(i)] for i in search.controls_to(n).tolist()]
        return L.SearchResult(tuple(head + tail), int(search.expansions), t_h, tr)

    while True:
        ev, n = search.run()
        if ev == core.TICK:
            L.check_limits(limits, int(search.expansions), goal_flood, start)
        elif ev == core.CONNECT:
            x, y, th = search.node(n)[:3]
            tail = L._connect(ctx, np.array([x, y, th]), q, tables)
            if tail is not None:
                return done(n, tail)
        elif ev == core.CURVE:
            x, y, th = search.node(n)[:3]
            tail = L._curve_connect(ctx, np.array([x, y, th]), q, tables, curve_path)
            if tail is not None:
                return done(n, tail)
        elif ev == core.SOLVED:
            return done(n, [])
        elif ev == core.START_BLOCKED:
            raise NoSolutionError(L.START_BLOCKED)
        else:
            raise NoSolutionError(L.exhausted_reason(int(search.expansions), lattice))
