"""Run a planner on a query and return a verified :class:`~arcnav.planning.plan.Plan`.

Planner names (``--planner``):

* ``lattice`` (default): the weighted A* over gait cycles (:mod:`.lattice`).
* ``ompl-rrt``, ``ompl-kpiece``, ``ompl-est`` (and ``ompl-sst`` when the
  installed OMPL wheel binds SST): control-based planners, one library
  primitive per control.
* ``ompl-rrtconnect``, ``ompl-rrtstar``: geometric planners in the
  Reeds-Shepp space (Dubins with ``--no-backward``) at the library's minimum
  radius; the curve is converted to whole cycles by a tracking pass that picks
  a continuous A3 per cycle.

The lattice planner's controls then go through the smoothing pass
(:mod:`.smooth`; a work budget of ``max(smooth_evaluations, smooth_evaluations_per_expansion x
expansions)`` evaluations, so a plan does not depend on the machine's load, and a wall-time safety
stop that is logged and reported in ``stats["smooth_stopped"]`` when it fires; counted in the
planning time). Every result is re-checked by :func:`~arcnav.planning.verify.verify_plan`
(chaining, goal, exact python-fcl collision of every cycle's swept
footprint); a plan that fails is never returned.
"""
from __future__ import annotations

import logging
import math
import time
from dataclasses import replace
from typing import Any

import numpy as np

from arcnav.collision.search import CycleChecker
from arcnav.errors import InputError, NoSolutionError
from arcnav.planning import ompl_adapter
from arcnav.planning.analytic import track_reference
from arcnav.planning.diagnose import explain
from arcnav.planning.lattice import (
    ExpansionBudget,
    GoalFlood,
    GoalPocket,
    Lattice,
    SearchLimits,
    SearchResult,
    build_heuristic,
    clearance_weights,
    lattice_search,
)
from arcnav.planning.plan import Plan, make_steps, plan_figures, plan_path
from arcnav.planning.problem import PlannerOptions, PlanningContext, Query
from arcnav.planning.smooth import smooth_controls, turn_flips
from arcnav.planning.verify import PlanVerificationError, verify_plan
from arcnav.primitives.control import BACKWARD, FORWARD, Control

log = logging.getLogger(__name__)

__all__ = ["PLANNERS", "available_planners", "plan_query"]

_CONTROL = {"ompl-rrt": "RRT", "ompl-kpiece": "KPIECE1", "ompl-est": "EST", "ompl-sst": "SST"}
_GEOMETRIC = {"ompl-rrtconnect": "RRTConnect", "ompl-rrtstar": "RRTstar"}
PLANNERS = ("lattice",) + tuple(_CONTROL) + tuple(_GEOMETRIC)


def available_planners() -> tuple[str, ...]:
    """Planner names usable with the installed OMPL (SST detected at run time)."""
    ctl = set(ompl_adapter.control_planners())
    return ("lattice",) + tuple(n for n, c in _CONTROL.items() if c in ctl) + tuple(_GEOMETRIC)


def _smoothing_core(ctx: PlanningContext) -> Any:
    """The compiled core for the smoothing pass's look-ups when the search runs compiled (else numpy)."""
    if ctx.opts.search_core != "compiled":
        return None
    from arcnav.planning.core import load_core  # noqa: PLC0415

    return load_core()


def smooth_evaluations(opts: PlannerOptions, expansions: int) -> int:
    """The smoothing pass's work budget (evaluations) after a search of ``expansions``.

    ``max(smooth_evaluations, smooth_evaluations_per_expansion * expansions)``:
    a hard query, whose plan is long and winding, gets more smoothing.
    """
    return max(int(opts.smooth_evaluations), int(math.ceil(opts.smooth_evaluations_per_expansion * expansions)))


def smooth_time_limit_s(opts: PlannerOptions) -> float:
    """The smoothing pass's wall-time safety stop (s): ``smooth_time_limit_s``, else half the time limit."""
    return float(opts.smooth_time_limit_s) if opts.smooth_time_limit_s is not None else 0.5 * float(opts.time_limit_s)


def _reverse(ctx: PlanningContext) -> bool:
    """Whether the curve connection may reverse (Reeds-Shepp) or not (Dubins)."""
    return bool(ctx.opts.backward and ctx.lib.select(ctx.opts.k1, BACKWARD))


def _run_lattice(ctx: PlanningContext, q: Query, record_tree: bool, t_end: float) -> tuple[list[Control], dict[str, Any]]:
    opts = ctx.opts
    r_min = ctx.successors.r_min_m
    dist = ompl_adapter.CurveDistance(r_min, _reverse(ctx))
    path = ompl_adapter.CurvePath(r_min, _reverse(ctx))
    fine = Lattice(ctx.cell_m, opts.heading_bins)
    coarse = Lattice(1.35 * ctx.successors.step_m, 24)  # dead ends flood a fine lattice: fewer, larger bins
    limits = SearchLimits(deadline=t_end, time_limit_s=opts.time_limit_s, max_expansions=opts.max_expansions)
    used = 0
    heur = None
    try:
        t_h = time.perf_counter()
        heur = build_heuristic(ctx, q, dist)
        t_h = time.perf_counter() - t_h

        def search(lattice: Lattice, lim: SearchLimits, flood: GoalFlood | None = None) -> SearchResult:
            return lattice_search(ctx, q, heur, lattice, lim, curve_path=path, record_tree=record_tree, goal_flood=flood)

        try:
            # 1. the fine lattice, with an expansion budget
            res = search(fine, replace(limits, expansion_budget=opts.fine_expansion_budget))
        except ExpansionBudget as exc:
            used += exc.expansions
            # a hard query: also search backward from the goal, a little at a time, in case the goal
            # lies in a pocket the body cannot enter (the forward search would flood the whole map)
            flood = GoalFlood(ctx, q, fine) if opts.pocket_search else None
            try:
                # 2. retry on the coarse lattice
                res = search(coarse, limits, flood)
            except ExpansionBudget:  # pragma: no cover - no budget in phase 2
                raise
            except GoalPocket:
                raise
            except NoSolutionError as exc2:
                if "time limit" in exc2.reason:
                    raise NoSolutionError(f"{exc2.reason} (after {used} expansions on the fine lattice)") from None
                # 3. the coarse lattice is exhausted: finish the fine search with the time left
                res = search(fine, limits, flood)
    except NoSolutionError as exc:
        # say where it was stuck and what would fit (arcnav.planning.diagnose)
        kind = GoalPocket if isinstance(exc, GoalPocket) else NoSolutionError
        raise kind(explain(ctx, q, exc.reason, heur[1] if heur is not None else None)) from None
    finally:
        dist.close()
    info: dict[str, Any] = {"expansions": used + res.expansions, "heuristic_time_s": t_h}
    if res.tree is not None:
        info["tree"] = res.tree
    return list(res.controls), info


def _smoothing_checker(ctx: PlanningContext, q: Query, ctrls: list[Control]) -> CycleChecker:
    """The smoothing pass's checker: with the clearance cost on, its cycles must keep the search plan's least
    clearance, up to the cost's ``clearance_m`` (smoothing shortens plans and would otherwise hug walls again)."""
    w, clear_m = clearance_weights(ctx)
    if w <= 0:
        return ctx.cycles
    poses = np.array([st.start_pose for st in make_steps(ctx.index, q.start, ctrls)])
    m0 = ctx.cycles.chain_clearance(poses, ctrls)
    return ctx.cycles.with_floor(min(m0, clear_m))


def _run_control(ctx: PlanningContext, q: Query, name: str, t_end: float,
                 seed: int) -> tuple[list[Control], dict[str, Any]]:
    checker = ctx.cycles.batch

    def cycle_free(pose: np.ndarray, k: int) -> bool:
        return bool(checker.check(pose[None, :], np.array([k]))[0])

    succ = ctx.successors
    res = ompl_adapter.solve_control(_CONTROL[name], ctx.map.bounds, q.start, q.goal, q.tol_xy_m, q.tol_theta_rad,
                                     succ.displacements, cycle_free, max(0.01, t_end - time.perf_counter()), seed=seed)
    if not res.solved:
        raise NoSolutionError(f"{name}: no exact solution within the time limit ({res.status})")
    return [succ.control(i) for i in res.primitive_indices], {"expansions": 0}


def _run_geometric(ctx: PlanningContext, q: Query, name: str, t_end: float,
                   seed: int) -> tuple[list[Control], dict[str, Any]]:
    goal = np.array(q.goal, dtype=float)
    if q.region.any_heading:  # any heading: aim along the start-goal line
        goal[2] = math.atan2(q.goal[1] - q.start[1], q.goal[0] - q.start[0])
    budget = max(0.01, t_end - time.perf_counter())
    cycles = ctx.cycles
    # the state check is the lattice's own: the swept body of the straight cycle from the state (the same
    # footprint and the same conservative checker every lattice successor is tested with)
    straight = Control(0.0, ctx.opts.k1, FORWARD)
    res = ompl_adapter.solve_geometric(_GEOMETRIC[name], ctx.successors.r_min_m, _reverse(ctx), ctx.map.bounds,
                                       q.start, goal, 0.5 * q.tol_xy_m,
                                       lambda x, y, th: cycles.check((x, y, th), straight), 0.8 * budget,
                                       seed=seed)
    if not res.solved or res.curve is None or res.curve_dirs is None:
        raise NoSolutionError(f"{name}: no exact solution within the time limit ({res.status})")
    ctrls = track_reference(q.start, res.curve, res.curve_dirs, q.region, ctx.fine_tables,
                            n_final=ctx.opts.approach_cycles)
    if ctrls is None:
        raise NoSolutionError(f"{name}: the curve could not be tracked with whole gait cycles to the goal")
    for st in make_steps(ctx.index, q.start, ctrls):
        if not cycles.check(st.start_pose, st.control):
            raise NoSolutionError(f"{name}: the cycles tracking the curve collide (the curve passes too close)")
    return ctrls, {"expansions": 0}


def plan_query(ctx: PlanningContext, q: Query, planner: str = "lattice", *, map_name: str = "",
               record_tree: bool = False, verify: bool = True, seed: int = 0) -> Plan:
    """Plan ``q`` with ``planner``; verified. Raises NoSolutionError / InputError.

    ``seed`` seeds the sampling (OMPL) planners' solve (the lattice is deterministic). Outside this
    package, plan through :meth:`arcnav.planning.service.Planner.plan` (a :class:`PlanRequest`).
    """
    if planner not in PLANNERS:
        raise InputError("planner", f"unknown planner {planner!r} (choose from {', '.join(PLANNERS)})")
    if planner == "ompl-sst" and "SST" not in ompl_adapter.control_planners():
        raise InputError("planner", "ompl-sst: the installed OMPL wheel does not bind SST (no constructor)")
    ctx.validate_query(q, map_name or None)
    ctx.prepare()  # per-map structures: not part of a query's planning time
    if planner in _GEOMETRIC:
        ctx.cycles.check_pose(q.start)  # builds the instantaneous body once per context
    t0 = time.perf_counter()
    t_end = t0 + ctx.opts.time_limit_s
    raw_ctrls = None
    if planner == "lattice":
        ctrls, info = _run_lattice(ctx, q, record_tree, t_end)
        if ctx.opts.smooth and ctrls:
            ts = time.perf_counter()
            raw_ctrls = ctrls
            sm = smooth_controls(q.start, q.region, ctrls, costs=ctx.costs, cycles=_smoothing_checker(ctx, q, ctrls),
                                 tables=ctx.fine_tables,
                                 grids=ctx.run_grids, evaluations=smooth_evaluations(ctx.opts, int(info["expansions"])),
                                 time_limit_s=smooth_time_limit_s(ctx.opts), core=_smoothing_core(ctx))
            ctrls = sm.controls
            info["smooth_time_s"] = time.perf_counter() - ts
            info["smooth_evaluations"] = sm.evaluations
            info["smooth_stopped"] = sm.stopped
            if sm.stopped == "time limit":
                log.warning("smoothing stopped by its %.2f s safety limit after %d evaluations: the plan may differ "
                            "from run to run", smooth_time_limit_s(ctx.opts), sm.evaluations)
            info["raw_cycles"] = len(raw_ctrls)
            info["raw_turn_flips"] = turn_flips(raw_ctrls)
    elif planner in _CONTROL:
        ctrls, info = _run_control(ctx, q, planner, t_end, seed)
    else:
        ctrls, info = _run_geometric(ctx, q, planner, t_end, seed)
    steps = make_steps(ctx.index, q.start, ctrls)
    t_plan = time.perf_counter() - t0
    path = plan_path(ctx.index, steps, q.start)
    stats: dict[str, Any] = {
        "risk_k": float(ctx.opts.risk_k), "risk_margin_m": float(ctx.margin_m),
        "weight": float(ctx.opts.weight) if planner == "lattice" else None,
        "heuristic_time_s": float(info.get("heuristic_time_s", 0.0)),
        "turn_flips": turn_flips(ctrls),
        **plan_figures(ctx.index, steps),  # travelled_m, duration_s, gait_period_s
    }
    for k in ("smooth_time_s", "smooth_evaluations", "smooth_stopped", "raw_cycles", "raw_turn_flips"):
        if k in info:
            stats[k] = info[k]
    plan = Plan(map=map_name, library=ctx.library_name, planner=planner, start=q.start, goal=q.goal,
                goal_tol_xy_m=q.tol_xy_m, goal_tol_theta_rad=q.tol_theta_rad, steps=steps, path=path,
                planning_time_s=t_plan, expansions=int(info.get("expansions", 0)), stats=stats)
    if verify:
        tv = time.perf_counter()
        rep = verify_plan(plan, ctx)
        if not rep.ok and raw_ctrls is not None:
            # the smoothing pass's checks are the search's own, so this should not happen: keep the raw plan
            log.warning("smoothed plan fails verification (%s); keeping the search's plan", rep.problems[0])
            steps = make_steps(ctx.index, q.start, raw_ctrls)
            stats["turn_flips"] = turn_flips(raw_ctrls)
            stats.update(plan_figures(ctx.index, steps))
            stats["smooth_time_s"] = None
            plan = plan.replace(steps=steps, path=plan_path(ctx.index, steps, q.start), stats=stats)
            rep = verify_plan(plan, ctx)
        if not rep.ok:
            raise PlanVerificationError(f"{planner} produced a plan that fails verification: {'; '.join(rep.problems[:3])}")
        stats["min_clearance_m"] = rep.min_clearance_m
        stats["verify_time_s"] = time.perf_counter() - tv
        plan = plan.replace(stats=stats)
    if "tree" in info:
        plan = plan.replace(tree=info["tree"])
    return plan
