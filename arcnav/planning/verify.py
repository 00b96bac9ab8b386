"""Independent re-check of a plan: chaining, goal, exact collision, clearance.

:func:`verify_plan` re-derives every step from the library (its displacement
at the step's A3, interpolated between entries when needed), checks that the
steps chain from the start and that the last one ends within the goal
tolerance, and checks every cycle's swept footprint exactly with python-fcl
against the map's occupied cells (and the map edge); with ``body_poses`` it
also checks the bare body rectangle at every path pose. Planners call it on
every result; a failure is a bug, reported as :class:`PlanVerificationError`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from shapely.geometry import Polygon

from arcnav import se2
from arcnav.errors import NoSolutionError
from arcnav.planning.goal import CHECK_SLACK, GoalRegion
from arcnav.planning.plan import Plan, step_poses
from arcnav.planning.problem import PlanningContext
from arcnav.primitives.control import FORWARD, Control
from arcnav.primitives.interpolation import displacement
from arcnav.se2 import PoseLike

__all__ = ["VerifyReport", "PlanVerificationError", "verify_plan"]

CHAIN_TOL = 1e-6


class PlanVerificationError(NoSolutionError):
    """A planner produced a plan that fails the independent re-check (a bug).

    A :class:`NoSolutionError`, so the CLI reports it (exit 1) and never
    writes the plan.
    """


@dataclass(frozen=True)
class VerifyReport:
    ok: bool
    problems: tuple[str, ...] = ()
    min_clearance_m: float | None = None
    checked_cycles: int = 0
    checked_poses: int = 0
    extra: dict[str, Any] = field(default_factory=dict)


def _close(a: PoseLike, b: PoseLike, tol: float = CHAIN_TOL) -> bool:
    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    d[2] = se2.wrap_angle(d[2])
    return bool(np.abs(d).max() <= tol)


def _least_clearance(plan: Plan, ctx: PlanningContext, steps: list[int]) -> float:
    """The least exact (FCL) clearance of the footprints of ``plan.steps[k]`` for ``k in steps``.

    Exact, and cheaper than one FCL distance per cycle: each cycle's conservative clearance (its disc
    cover on the distance field) is a lower bound of its exact one, so the cycles are taken by that bound,
    least first, and the rest are skipped once the bound reaches the least exact clearance found
    (``tests/test_planning_verify.py`` checks the result against the distance of every cycle)."""
    sel = [plan.steps[k] for k in steps]
    lb = ctx.cycles.cycle_clearances(np.array([st.start_pose for st in sel]), [st.control for st in sel])
    best = math.inf
    for i in np.argsort(lb, kind="stable"):
        if lb[i] >= best:
            break
        st = sel[int(i)]
        best = min(best, ctx.exact.min_distance_m(ctx.cycles.footprint(st.control), st.start_pose))
    return best


def verify_plan(plan: Plan, ctx: PlanningContext, *, clearance: bool = True, body_poses: bool = False) -> VerifyReport:
    """Re-check ``plan`` against the library and map of ``ctx`` (module doc)."""
    lib = ctx.index
    problems: list[str] = []
    pose = np.asarray(plan.start, dtype=float)
    for k, st in enumerate(plan.steps):
        if not _close(st.start_pose, pose):
            problems.append(f"step {k} starts at {list(st.start_pose)}, previous end {pose.tolist()}")
        try:
            d, _ = displacement(lib, st.a3_deg, st.k1, st.direction)
        except ValueError as exc:
            problems.append(f"step {k}: {exc}")
            break
        end = se2.compose(np.asarray(st.start_pose, dtype=float), d)
        if not _close(st.end_pose, end):
            problems.append(f"step {k} end {list(st.end_pose)} != start composed with displacement {end.tolist()}")
        pose = np.asarray(st.end_pose, dtype=float)
    if not GoalRegion(plan.goal, plan.goal_tol_xy_m, plan.goal_tol_theta_rad).contains(pose, slack=CHECK_SLACK):
        problems.append(f"last pose {pose.tolist()} is not within the goal tolerance of {list(plan.goal)}")
    exact = ctx.exact
    min_clear = math.inf
    free: list[int] = []
    for k, st in enumerate(plan.steps):
        if exact.collides(ctx.cycles.footprint(st.control), st.start_pose):
            problems.append(f"step {k} ({st.primitive}, a3 {st.a3_deg:.2f} deg) collides at {list(st.start_pose)}")
        else:
            free.append(k)
    if clearance and free:
        min_clear = _least_clearance(plan, ctx, free)
    n_poses = 0
    if body_poses:
        L, W = ctx.lib.body_length_m, ctx.lib.body_width_m
        rect = Polygon([(L / 2, W / 2), (-L / 2, W / 2), (-L / 2, -W / 2), (L / 2, -W / 2)])
        for k, st in enumerate(plan.steps):
            for p in step_poses(lib, st):
                n_poses += 1
                if exact.collides(rect, p):
                    problems.append(f"step {k}: body rectangle collides at {p.tolist()}")
                    break
    if not plan.steps:
        min_clear = exact.min_distance_m(ctx.cycles.footprint(Control(0.0, ctx.opts.k1, FORWARD)), plan.start) \
            if clearance else math.inf
    return VerifyReport(
        ok=not problems, problems=tuple(problems),
        min_clearance_m=None if not math.isfinite(min_clear) else float(min_clear),
        checked_cycles=len(plan.steps), checked_poses=n_poses,
    )
