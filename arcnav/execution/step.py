"""The closed loop as a pure function: ``step(state, observation, env) -> (state, command)``.

Each call handles the observation of the cycle just run (``None`` before the
first cycle) and decides the next cycle:

a. **estimate** -- predict with the commanded cycle (the part of it that ran)
   and update with the observed pose (:mod:`arcnav.execution.estimator`);
   then **faults**: any hardware fault the robot reports with ``stop`` (error
   bits, voltage, temperature, tracking error, a servo gone: the servo map says
   which stop) ends the run at once, status ``failed``, the reason naming the
   servo and the fault, no command (the runner then stops and releases the robot);
b. **goal** -- the estimate within the plan's goal tolerance shrunk by
   ``goal_margin_sigma`` of its own standard deviation: status ``reached``, no
   command. When the plan runs out with the estimate within the plain tolerance
   only, a short plan to the shrunk tolerance follows (up to ``goal_replans``
   times, while the shrunk tolerance keeps 30 % of the plain one); after that,
   or when there is nothing to plan, within the plain tolerance is ``reached``;
c. **contacts** -- a contact within ``known_contact_tol_m`` of an obstacle
   (or the edge) of the planning map is expected (the antennae reach beyond
   the footprint the planner checks) and only counted, unless such contacts
   stop two cycles running (then they are news: the map may be wrong there);
   each other contact becomes a disc of
   ``contact_radius_m`` just beyond the touched point (its near edge there,
   its centre one radius further along the antenna; world frame) in the *working
   map* (the planning map plus every contact so far); the robot first backs
   off ``backoff_cycles`` straight backward cycles when the library has
   backward gaits, the front is blocked in the working map (the planner's
   conservative check) and the backward cycle is free (exact python-fcl check
   of its swept footprint), then replans;
d. **replanning** -- when the estimate deviates from the plan's pose by more
   than ``replan_xy_m`` / ``replan_theta_rad``, when the plan ran out without
   reaching the goal, or when the next cycle is no longer free from the
   estimate, the normal planner (:meth:`ExecEnv.plan`, the planner service's request path)
   plans again from the estimate on the working map (forward cycles only
   once there are contacts, unless ``replan_backward``: walking backward the
   robot is blind, its antennae are at the head); when it finds nothing
   and some contact discs lie against the planning map's own obstacles (within
   ``contact_radius_m + known_contact_tol_m``: a wall brushed two cycles running
   becomes news, and its disc can shut the door beside it), those discs are
   forgotten and the planner tries again; else
   the robot backs off (if it can) and tries again, up to ``max_retries``
   times in the run; when it cannot back off and no first cycle passed the
   planner's conservative check, it escapes instead: up to 6 cycles, each free
   by the exact python-fcl check, to where the planner's check passes a cycle
   (:func:`escape_cycles`), run as a plan of their own (``planner`` "escape")
   whose end asks for a replan; then the failure ends the run (status
   ``failed`` with the planner's reason);
e. **correction** -- otherwise the next plan step is run with the one
   variable the paper corrects, A3: the continuous A3 (same ``k1`` and
   direction, 0.5 deg grid over the library's range) whose predicted end
   pose is nearest the plan's next pose (``|dxy|^2 + (L/2 dtheta)^2``, ``L``
   the body length) among the cycles that are free in the working map (the
   planner's conservative check, else an exact python-fcl check of the best
   few, preferring one that ends where the planner's check passes a cycle, so
   that a replan from there can start); the planned A3 when correction is off.

Status values: ``running``, ``reached``, ``failed`` (with a reason) and, for
an open-loop replay (``ExecutorOptions(open_loop=True)``: the plan's
controls in order, observations ignored), ``finished``.

Everything here is a frozen value except the planning service
(:class:`~arcnav.planning.service.Planner`), the one deliberately mutable
object: planning contexts (distance fields, footprints) are costly, so
:class:`ExecEnv` plans through one service that keeps a context per working
map (a new one only when a contact changed the map) and prepares the library
once.
"""
from __future__ import annotations

import logging
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from enum import StrEnum
from functools import cached_property
from types import MappingProxyType
from typing import Any

import numpy as np
import shapely

from arcnav import se2
from arcnav.cache import DiskCache
from arcnav.errors import InputError, NoSolutionError
from arcnav.execution.estimator import Estimate, cycle_displacement, cycle_sigma, predict, update
from arcnav.execution.options import ExecutorOptions
from arcnav.execution.robot_interface import CycleCommand, Observation
from arcnav.maps import raster
from arcnav.maps.arcnav_yaml import circle_polygon
from arcnav.maps.model import Map
from arcnav.planning.goal import CHECK_SLACK, GoalRegion
from arcnav.planning.plan import Plan
from arcnav.planning.problem import PlannerOptions, PlanningContext, Query
from arcnav.planning.service import Planner, PlanRequest
from arcnav.primitives.control import BACKWARD, FORWARD, Control, Direction
from arcnav.primitives.library import PrimitiveLibrary
from arcnav.primitives.transitions import TransitionModel, transition_displacement, transition_ends, transition_model
from arcnav.se2 import PoseLike

log = logging.getLogger(__name__)

__all__ = [
    "ExecutorOptions", "ExecState", "ExecEnv", "ReplanReason", "map_with_contacts", "start", "step",
    "plan_deviation",
]

STATUSES = ("running", "reached", "failed", "finished")
_REACHED = "goal reached (estimate within the tolerance)"


class ReplanReason(StrEnum):
    """Why the executor made a plan; the value is what the run log says (``replan_reason``, ``plans``)."""

    INITIAL = "initial"              # the plan the run started with
    CONTACT = "contact"              # an antenna contact added an obstacle
    DEVIATION = "deviation"          # the estimate is off the plan by more than the thresholds
    BLOCKED = "blocked"              # no next cycle is free from the estimate
    PLAN_ENDED = "plan ended"        # the plan ran out short of the goal
    GOAL_NOT_SURE = "goal not sure"  # the plan ran out inside the tolerance but not surely
    NEW_GOAL = "new goal"            # the goal changed during the run (arcnav ros executor: a new goal_pose)


def map_with_contacts(m: Map, points: Sequence[Sequence[float]], radius_m: float) -> Map:
    """``m`` with a disc of ``radius_m`` (a circumscribed 64-gon) at each world point added as an obstacle."""
    if not points:
        return m
    discs = [circle_polygon((float(p[0]), float(p[1])), radius_m) for p in points]
    add = shapely.union_all(discs)
    occ = np.array(m.occupied) | raster.rasterize(add, m.origin_xy_m, m.resolution_m, m.shape)
    obstacles = raster.as_multipolygon(shapely.union_all([m.obstacles, add]))
    meta = dict(m.meta, contacts=len(points))
    return Map(m.source, m.format, m.resolution_m, m.origin_xy_m, occ, m.unknown, obstacles, m.scenarios, meta)


@dataclass(frozen=True)
class ExecEnv:
    """What the executor plans with: the planning map, library, planner and options, the context cache."""

    map: Map
    library: PrimitiveLibrary
    planner_options: PlannerOptions = field(default_factory=PlannerOptions)
    planner: str = "lattice"
    map_name: str = ""
    library_name: str = ""
    disk_cache: DiskCache | None = field(default=None, compare=False, repr=False)  # the preparation's disk cache
    planner_service: Planner | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        if self.planner_service is None:   # the one service that prepares each working map once
            object.__setattr__(self, "planner_service", Planner(self.library, self.planner_options, self.library_name,
                                                                self.disk_cache, max_contexts=4,
                                                                cache_map_fields=False))

    @cached_property
    def transitions(self) -> TransitionModel | None:
        """The library's transition model (:mod:`arcnav.primitives.transitions`), None without one."""
        return transition_model(self.library)

    def plan(self, ctx: PlanningContext, q: Query, map_name: str | None = None) -> Plan:
        """A plan for ``q`` in ``ctx`` (one of :meth:`context`'s) with this environment's planner: its one request path.

        ``map_name`` names the map in the plan (default: this environment's ``map_name``).
        """
        service = self.planner_service
        assert service is not None
        name = self.map_name if map_name is None else map_name
        return service.plan_in(ctx, PlanRequest(q, self.planner, map_name=name, check_poses=False))

    def context(self, contacts: Sequence[Sequence[float]] = (), radius_m: float = 0.2,
                backward: bool | None = None) -> PlanningContext:
        """The planning context of the working map (the map plus discs at ``contacts``).

        ``backward`` overrides the planner options' ``backward`` (None: keep it).
        """
        opts = self.planner_options
        if backward is not None and backward != opts.backward:
            opts = replace(opts, backward=bool(backward))
        if contacts and opts.clearance_cost > 0:
            # after a contact, no clearance cost: it steers the replan along the unseen sides of the touched
            # obstacle (the discs mark only the touched points), where the antenna, which senses ahead of the
            # head, does not feel a body rubbing past (tests/test_execution_loop.py, the hidden box: 163 sampled
            # poses in collision with the cost, none without)
            opts = replace(opts, clearance_cost=0.0)
        key = ("contacts", round(float(radius_m), 6)) + tuple((round(float(p[0]), 6), round(float(p[1]), 6))
                                                              for p in contacts)
        service = self.planner_service
        assert service is not None
        ctx = service.lookup(key, opts)
        if ctx is None:
            ctx = service.context(map_with_contacts(self.map, contacts, radius_m), opts, key=key)
        return ctx


@dataclass(frozen=True)
class ExecState:
    """The executor's state between cycles (a value: :func:`step` returns a new one).

    ``plan`` is the current plan; ``index`` the next step of it to run (the
    step whose start pose the robot should now be at); ``contacts`` the world
    contact points so far; ``plans`` every plan with the cycle it was made at
    and why (a :class:`ReplanReason`); ``last`` what the latest step did (deviation, replan
    reason, planning time, correction); ``counters`` totals for the run.
    """

    plan: Plan
    index: int
    estimate: Estimate
    query: Query
    contacts: tuple[tuple[float, float], ...] = ()
    replans: int = 0
    status: str = "running"
    reason: str = ""
    cycle: int = 0
    last_command: CycleCommand | None = None
    from_control: Control | None = None
    backoff_left: int = 0
    known_streak: int = 0
    pending_replan: ReplanReason | None = None
    plans: tuple[tuple[int, ReplanReason, Plan], ...] = ()
    last: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))
    counters: Mapping[str, int] = field(default_factory=lambda: MappingProxyType({}))

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise ValueError(f"status must be one of {STATUSES}, got {self.status!r}")
        object.__setattr__(self, "last", MappingProxyType(dict(self.last)))
        object.__setattr__(self, "counters", MappingProxyType(dict(self.counters)))

    @property
    def target_pose(self) -> tuple[float, float, float]:
        """The plan's pose the robot should be at now (start of step ``index``)."""
        steps = self.plan.steps
        if self.index < len(steps):
            return steps[self.index].start_pose
        return steps[-1].end_pose if steps else self.plan.start


def plan_deviation(pose: PoseLike, target: PoseLike) -> tuple[float, float]:
    """``(|dxy| m, |dtheta| rad)`` between two world poses."""
    return (float(math.hypot(pose[0] - target[0], pose[1] - target[1])),
            float(abs(se2.angle_diff(pose[2], target[2]))))


def start(plan: Plan, options: ExecutorOptions | None = None, estimate: Estimate | None = None) -> ExecState:
    """The initial state: at the plan's start (sigma ``options.initial_sigma``), running the plan."""
    opts = options or ExecutorOptions()
    est = estimate or Estimate.at(plan.start, opts.initial_sigma)
    q = Query(plan.start, plan.goal, plan.goal_tol_xy_m, min(plan.goal_tol_theta_rad, math.pi))
    return ExecState(plan=plan, index=0, estimate=est, query=q, plans=((0, ReplanReason.INITIAL, plan),),
                     counters={"contacts": 0, "corrections": 0, "backoffs": 0, "retries": 0, "known_contacts": 0,
                               "observed": 0, "dead_reckoned": 0})


def _bump(counters: Mapping[str, int], **inc: int) -> dict[str, int]:
    c = dict(counters)
    for k, v in inc.items():
        c[k] = c.get(k, 0) + v
    return c


def _contact_world(obs: Observation, est: Estimate, head_x_m: float, depth_m: float = 0.0) -> list[tuple[float, float]]:
    """World points of the contacts, moved ``depth_m`` further along the antenna.

    The obstacle lies beyond the point the antenna touched: with ``depth_m``
    the contact disc's radius, the disc's near edge is at the touched point.
    The antenna's direction is taken from the head ``(head_x_m, 0)`` to the
    point (body frame).
    """
    out = []
    for c in obs.contacts:
        # The cycle stops at the contact: the pose then is the end-of-cycle estimate.
        stopped_here = (not obs.completed) and c.phase >= obs.fraction - 1e-6
        pose = est.pose if stopped_here else np.asarray(c.pose_at_contact, dtype=float)
        pb = np.asarray(c.point_body_m, dtype=float)
        ray = pb - np.array([head_x_m, 0.0])
        norm = float(np.hypot(ray[0], ray[1]))
        ray = ray / norm if norm > 1e-9 else np.array([1.0, 0.0])
        p = se2.apply(pose, pb + depth_m * ray)
        out.append((float(p[0]), float(p[1])))
    return out


def _is_known(m: Map, p: PoseLike, tol_m: float) -> bool:
    """Whether a touched point is on an obstacle of the planning map (or its edge), within ``tol_m``."""
    xmin, ymin, xmax, ymax = m.bounds
    if min(p[0] - xmin, xmax - p[0], p[1] - ymin, ymax - p[1]) <= tol_m:
        return True
    return bool(not m.obstacles.is_empty and shapely.dwithin(m.obstacles, shapely.Point(p[0], p[1]), tol_m))


def _command(state: ExecState, a3_deg: float, k1: float, direction: Direction) -> CycleCommand:
    return CycleCommand(cycle=state.cycle, a3_deg=float(a3_deg), k1=float(k1), direction=direction)


def _send(state: ExecState, cmd: CycleCommand, last: dict[str, Any], **changes: Any) -> tuple[ExecState, CycleCommand]:
    last = dict(last, command=cmd.control)
    return replace(state, last_command=cmd, cycle=state.cycle + 1, last=last, **changes), cmd


def _best_a3(ctx: PlanningContext, est_pose: np.ndarray, k1: float, direction: Direction, target: PoseLike,
             step_deg: float, planned_a3_deg: float, exact_tries: int = 6, transitions: TransitionModel | None = None,
             previous: Control | None = None) -> float | None:
    """The continuous A3 whose predicted end pose best matches ``target`` among free cycles (None: none free).

    Candidates: a ``step_deg`` grid over the library's range, its entries and the planned A3, each
    cycle's displacement by the plan format's rule (:class:`~arcnav.primitives.interpolation.DisplacementTable`),
    composed with the transition model's excess after ``previous`` when there is one.
    Free: the planner's conservative check; when no candidate passes it, the
    ``exact_tries`` best are checked exactly (python-fcl, the cycle's swept footprint).
    """
    lib = ctx.index
    if not lib.select(k1, direction):
        return None
    tab = lib.table(k1, direction)
    a_lo, a_hi = float(tab.a3_deg[0]), float(tab.a3_deg[-1])
    n = max(2, int(round((a_hi - a_lo) / step_deg)) + 1)
    a3 = np.unique(np.concatenate([np.linspace(a_lo, a_hi, n), tab.a3_deg, [min(max(planned_a3_deg, a_lo), a_hi)]]))
    ends = se2.compose_fast(est_pose, transition_ends(lib, transitions, previous, a3, k1, direction))
    half_l = 0.5 * ctx.lib.body_length_m
    cost = (ends[:, 0] - target[0]) ** 2 + (ends[:, 1] - target[1]) ** 2 \
        + (half_l * se2.angle_diff(ends[:, 2], target[2])) ** 2
    order = np.argsort(cost, kind="stable")
    for j in order:
        if ctx.cycles.check(est_pose, Control(float(a3[j]), k1, direction)):
            return float(a3[j])
    # the conservative check finds none (a tight plan, a small deviation): the best few, checked exactly,
    # preferring one that ends where the planner's own check passes a cycle (else a replan from there
    # would find no free first cycle: the robot would have walked itself into a pose it cannot plan from)
    free = [int(j) for j in order[:exact_tries]
            if not ctx.exact.collides(ctx.cycles.footprint(Control(float(a3[j]), k1, direction)), est_pose)]
    for j in free:
        if start_room_m(ctx, ends[j]) >= 0.0:
            return float(a3[j])
    return float(a3[free[0]]) if free else None


def _escape_plan(state: ExecState, env: ExecEnv, ctx: PlanningContext, pose: PoseLike, controls: list[Control]) -> Plan:
    """The escape cycles (:func:`escape_cycles`) from ``pose`` as a plan toward the query's goal (not reaching it)."""
    from arcnav.planning.plan import make_steps, plan_path  # noqa: PLC0415

    q = state.query
    steps = make_steps(ctx.index, se2.pose_tuple(pose), controls)
    return Plan(map=env.map_name, library=state.plan.library, planner="escape", start=se2.pose_tuple(pose),
                goal=q.goal, goal_tol_xy_m=q.tol_xy_m, goal_tol_theta_rad=q.tol_theta_rad, steps=steps,
                path=plan_path(ctx.index, steps, se2.pose_tuple(pose)), planning_time_s=0.0, expansions=0)


def _start_blocked(reason: str | None) -> bool:
    """Whether a planner failure says that no first cycle from the start passes its check."""
    from arcnav.planning.lattice import START_BLOCKED  # noqa: PLC0415

    return bool(reason) and START_BLOCKED.split(":")[0] in str(reason)


def start_room_m(ctx: PlanningContext, pose: PoseLike) -> float:
    """The best conservative clearance (m) of a first cycle from ``pose``: the largest, over the context's
    successors, of the planner's check's clearance (:meth:`~arcnav.collision.search.CycleChecker.cycle_clearances`).
    At least 0 where the planner can start (it starts where one successor passes its check)."""
    succ = ctx.successors
    n = len(succ.displacements)
    ctrls = [succ.control(i) for i in range(n)]
    return float(np.max(ctx.cycles.cycle_clearances(np.repeat(np.asarray(pose, dtype=float)[None, :3], n, axis=0), ctrls)))


def escape_cycles(ctx: PlanningContext, pose: PoseLike, depth: int = 6, beam: int = 8) -> list[Control] | None:
    """A few cycles out of a pose the planner cannot start from (no successor passes its conservative check).

    A beam search over the context's successors (forward only when the context is), each cycle's swept
    footprint checked exactly (python-fcl) from where the previous one ends, ranked by the room it leaves for
    the planner (:func:`start_room_m`): up to ``depth`` cycles, the ``beam`` roomiest sequences kept at each
    depth. Returns the shortest sequence that ends where the planner can start (room >= 0), else the one
    that ends with the most room if that is more than ``pose`` has, else None (nothing is free exactly).
    """
    succ = ctx.successors
    ctrls = [succ.control(i) for i in range(len(succ.displacements))]
    here = start_room_m(ctx, pose)
    layer: list[tuple[float, np.ndarray, list[Control]]] = [(here, np.asarray(pose, dtype=float), [])]
    best: tuple[float, list[Control]] | None = None
    for _ in range(depth):
        nxt: list[tuple[float, np.ndarray, list[Control]]] = []
        for _, p, seq in layer:
            ends = se2.compose_fast(p, succ.displacements)
            for i, c in enumerate(ctrls):
                if ctx.exact.collides(ctx.cycles.footprint(c), p):
                    continue
                room = start_room_m(ctx, ends[i])
                if room >= 0.0:
                    return [*seq, c]
                nxt.append((room, ends[i], [*seq, c]))
        if not nxt:
            break
        nxt.sort(key=lambda t: -t[0])
        layer = nxt[:beam]
        if best is None or layer[0][0] > best[0]:
            best = (layer[0][0], layer[0][2])
    return best[1] if best is not None and best[0] > here + 1e-9 else None


def _replan(state: ExecState, env: ExecEnv, opts: ExecutorOptions, ctx: PlanningContext, why: ReplanReason,
            last: dict[str, Any], goal: GoalRegion | None = None) -> ExecState:
    """Plan from the estimate to ``goal`` (default: the query's) on the working map; a failed state when it cannot."""
    if state.replans >= opts.max_replans:
        return replace(state, status="failed", reason=f"needed a replan ({why}) after {state.replans} replans (the limit)",
                       last=dict(last, replan=why))
    g = goal if goal is not None else state.query.region
    q = Query(se2.pose_tuple(state.estimate.pose), state.query.goal, g.tol_xy_m, g.tol_theta_rad)
    t0 = time.perf_counter()
    try:
        plan = _plan(ctx, q, env)
    except NoSolutionError as exc:
        return replace(state, status="failed", reason=f"replanning ({why}) failed: {exc.reason}",
                       replans=state.replans + 1, last=dict(last, replan=why, planning_time_s=time.perf_counter() - t0))
    except InputError as exc:
        return replace(state, status="failed", reason=f"replanning ({why}) failed: {exc.message}",
                       replans=state.replans + 1, last=dict(last, replan=why, planning_time_s=time.perf_counter() - t0))
    dt = time.perf_counter() - t0
    log.info("cycle %d: replanned (%s) in %.3f s: %d cycles", state.cycle, why, dt, plan.cycles)
    return replace(state, plan=plan, index=0, replans=state.replans + 1, pending_replan=None, backoff_left=0,
                   plans=state.plans + ((state.cycle, why, plan),),
                   last=dict(last, replan=why, planning_time_s=dt))


def _can_back_off(ctx: PlanningContext, pose: PoseLike, k1: float) -> bool:
    """Whether a straight backward cycle from ``pose`` is free (exact check of its swept footprint)."""
    sel = ctx.lib.select(k1, BACKWARD)
    if not sel:
        return False
    straight = min(sel, key=lambda p: abs(p.a3_deg))
    return not ctx.exact.collides(ctx.library_footprint(straight), pose)



def _plan(ctx: PlanningContext, q: Query, env: ExecEnv) -> Plan:
    return env.plan(ctx, q)


Step = tuple["ExecState", CycleCommand | None]


def step(state: ExecState, observation: Observation | None, env: ExecEnv,
         options: ExecutorOptions | None = None) -> Step:
    """One cycle of the closed loop (module doc); ``(new state, next command or None when done)``.

    The phases, in order: :func:`_estimate_phase` (a), :func:`_fault_phase`
    (a'), :func:`_goal_phase` (b), the cycle limit, :func:`_contact_phase`
    (c), :func:`_backoff_phase`, :func:`_replan_phase` (d) and
    :func:`_run_phase` (e). Each of (a')-(d) may end the step with its
    result; the others return the state the next phase starts from.
    """
    opts = options or ExecutorOptions()
    if state.status != "running":
        return state, None
    state = _estimate_phase(state, observation, env, opts)
    last: dict[str, Any] = {"deviation": plan_deviation(state.estimate.pose, state.target_pose)}
    done = _fault_phase(state, observation, last)
    if done is not None:
        return done
    if opts.open_loop:
        return _open_loop(state, last)
    done, tighten = _goal_phase(state, opts, last)
    if done is not None:
        return done
    if state.cycle >= opts.max_cycles:
        return replace(state, status="failed", reason=f"goal not reached within {opts.max_cycles} cycles",
                       last=last), None
    state = _contact_phase(state, observation, env, opts, last)
    # backward cycles are blind (the antennae are at the head): once the map is known to be wrong
    # somewhere, plans go forward only (the back-off cycles are checked exactly)
    ctx = env.context(state.contacts, opts.contact_radius_m,
                      backward=None if (not state.contacts or opts.replan_backward) else False)
    state, done = _backoff_phase(state, ctx, env, last)
    if done is not None:
        return done
    return _replan_phase(state, env, opts, ctx, last, tighten)


def _estimate_phase(state: ExecState, obs: Observation | None, env: ExecEnv,
                    opts: ExecutorOptions) -> ExecState:
    """(a) Predict with the cycle that ran (the part of it; a transition cycle by the library's
    transition model), update with the observed pose."""
    lib = env.library
    est = state.estimate
    counters = dict(state.counters)
    from_control = state.from_control
    if obs is not None and state.last_command is not None:
        c = state.last_command
        f = 1.0 if obs.completed else float(obs.fraction)
        model = env.transitions if opts.use_transitions else None
        d, ex_sig = transition_displacement(lib, model, state.from_control, c.control, f)
        if ex_sig is None:
            d = cycle_displacement(lib, c.a3_deg, c.k1, c.direction, f)
        sig = opts.process_noise_scale * cycle_sigma(lib, c.a3_deg, c.k1, c.direction)
        if ex_sig is not None:
            sig = np.hypot(sig, opts.process_noise_scale * ex_sig / math.sqrt(max(f, 1e-9)))   # predict: Q = sig^2 f
            counters = _bump(counters, transitions=1)
        sig = np.maximum(sig, np.asarray(opts.min_process_sigma, dtype=float))
        est = predict(est, d, sig, f)
        from_control = c.control if obs.completed else None
        if obs.pose is not None and not opts.open_loop:
            est = update(est, obs.pose, obs.pose_sigma if obs.pose_sigma is not None else opts.tracker_sigma)
            counters = _bump(counters, observed=1)
        else:
            counters = _bump(counters, dead_reckoned=1)
    return replace(state, estimate=est, counters=counters, from_control=from_control)


def _fault_phase(state: ExecState, obs: Observation | None, last: dict[str, Any]) -> Step | None:
    """(a') Hardware faults that stop the robot: nothing else matters (open loop too)."""
    stops = [f for f in obs.faults if f.stop] if obs is not None else []
    if not stops:
        return None
    more = f" (+{len(stops) - 1} more)" if len(stops) > 1 else ""
    return replace(state, status="failed", reason=f"hardware fault: {stops[0].message}{more}",
                   counters=_bump(state.counters, faults=len(stops)), last=last), None


def _goal_phase(state: ExecState, opts: ExecutorOptions,
                last: dict[str, Any]) -> tuple[Step | None, GoalRegion | None]:
    """(b) ``(reached, None)``, or ``(None, the shrunk goal region to plan to)`` when the plan has
    run out inside the tolerance but not surely, or ``(None, None)``: carry on."""
    q = state.query
    region = q.region
    pose = state.estimate.pose
    if not region.contains(pose, slack=CHECK_SLACK):
        return None, None
    # sure enough (k sigma inside the tolerance), or nothing left of the plan to get surer with
    sig = state.estimate.sigma
    k = opts.goal_margin_sigma
    margin_xy = k * float(math.hypot(sig[0], sig[1]))
    if region.shrunk(margin_xy, k * sig[2]).contains(pose, slack=CHECK_SLACK):
        return (replace(state, status="reached", reason=_REACHED, last=last), None), None
    if state.index >= len(state.plan.steps):
        # the plan has run out inside the tolerance but not surely: a few cycles more toward
        # the goal, planned to the tolerance shrunk by the margin (at most goal_replans times)
        tight_xy = q.tol_xy_m - margin_xy
        tight_th = q.tol_theta_rad if q.tol_theta_rad >= math.pi else q.tol_theta_rad - k * float(sig[2])
        if (state.counters.get("goal_replans", 0) < opts.goal_replans and state.replans < opts.max_replans
                and tight_xy >= 0.3 * q.tol_xy_m and tight_th >= 0.3 * q.tol_theta_rad):
            return None, GoalRegion(q.goal, tight_xy, tight_th)
        return (replace(state, status="reached", reason=_REACHED, last=last), None), None
    return None, None


def _contact_phase(state: ExecState, obs: Observation | None, env: ExecEnv, opts: ExecutorOptions,
                   last: dict[str, Any]) -> ExecState:
    """(c) New antenna contacts become disc obstacles (and a pending replan, a back-off); known ones are counted."""
    if obs is None or not obs.contacts:
        return replace(state, known_streak=0) if state.known_streak else state
    lib = env.library
    est = state.estimate
    contacts = state.contacts
    head_x = 0.5 * lib.body_length_m
    touched = _contact_world(obs, est, head_x)
    centres = _contact_world(obs, est, head_x, opts.contact_radius_m)
    known = [_is_known(env.map, p, opts.known_contact_tol_m) for p in touched]
    if all(known) and state.known_streak >= 1:
        # stopped by "known" obstacles twice running: no progress, so treat them as news
        known = [False] * len(known)
    pts = [c for c, k in zip(centres, known, strict=True) if not k]
    new = [p for p in pts if all(math.hypot(p[0] - q0[0], p[1] - q0[1]) > 0.5 * opts.contact_radius_m
                                 for q0 in contacts)]
    counters = _bump(state.counters, contacts=len(obs.contacts), known_contacts=sum(known))
    backing = state.last_command is not None and state.last_command.direction == BACKWARD
    if pts and backing and not new:
        # still touching, while backing off, what the last contact already added: the back-off goes on
        # (restarting it on every such cycle would back off for ever)
        state = replace(state, counters=counters)
    elif pts:
        back = opts.backoff_cycles if lib.select(env.planner_options.k1, BACKWARD) else 0
        state = replace(state, contacts=contacts + tuple(new), pending_replan=ReplanReason.CONTACT,
                        backoff_left=back, counters=counters, known_streak=0)
    else:  # only obstacles the map already has: nothing new to plan around
        state = replace(state, counters=counters, known_streak=state.known_streak + 1)
    last["contacts_world"] = pts
    last["known_contacts_world"] = [p for p, k in zip(touched, known, strict=True) if k]
    return state


def _backoff_phase(state: ExecState, ctx: PlanningContext, env: ExecEnv,
                   last: dict[str, Any]) -> tuple[ExecState, Step | None]:
    """Back off with a straight backward cycle while a back-off is pending and the front is blocked."""
    if state.backoff_left <= 0:
        return state, None
    # the planner's check is conservative near the body (it may call a pose next to a
    # contact blocked both ways): backing off along the body axis is decided exactly
    pose = state.estimate.pose
    k1 = env.planner_options.k1
    retry = state.pending_replan not in (None, ReplanReason.CONTACT)  # backing off to retry a failed replan
    front_blocked = retry or not ctx.cycles.check(pose, Control(0.0, k1, FORWARD))
    if front_blocked and _can_back_off(ctx, pose, k1):
        cmd = _command(state, 0.0, k1, BACKWARD)
        return state, _send(state, cmd, dict(last, backoff=True), backoff_left=state.backoff_left - 1,
                            counters=_bump(state.counters, backoffs=1))
    return replace(state, backoff_left=0), None


def _replan_reason(state: ExecState, opts: ExecutorOptions, last: dict[str, Any],
                   tighten: GoalRegion | None) -> ReplanReason | None:
    why = state.pending_replan
    dev = last["deviation"]
    if why is None and tighten is not None:  # the plan has ended: deviating from it is moot
        why = ReplanReason.GOAL_NOT_SURE
    if why is None and (dev[0] > opts.replan_xy_m or dev[1] > opts.replan_theta_rad):
        why = ReplanReason.DEVIATION
    if why is None and state.index >= len(state.plan.steps):
        why = ReplanReason.PLAN_ENDED
    return why


def _replan_phase(state: ExecState, env: ExecEnv, opts: ExecutorOptions, ctx: PlanningContext,
                  last: dict[str, Any], tighten: GoalRegion | None) -> Step:
    """(d) Plan again when there is a reason (:class:`ReplanReason`), else correct the next step's A3; then (e)."""
    est = state.estimate
    k1 = env.planner_options.k1
    why = _replan_reason(state, opts, last, tighten)
    a3 = None
    if why is None:
        stp = state.plan.steps[state.index]
        if opts.correction:
            a3 = _best_a3(ctx, est.pose, stp.k1, stp.direction, stp.end_pose, opts.correction_step_deg, stp.a3_deg,
                          transitions=env.transitions if opts.use_transitions else None, previous=state.from_control)
        elif ctx.cycles.check(est.pose, stp.control) or \
                not ctx.exact.collides(ctx.cycles.footprint(stp.control), est.pose):
            a3 = stp.a3_deg
        if a3 is None:
            why = ReplanReason.BLOCKED
    if why == ReplanReason.GOAL_NOT_SURE and tighten is not None:
        st = replace(state, counters=_bump(state.counters, goal_replans=1))
        new = _replan(st, env, opts, ctx, why, last, goal=tighten)
        if new.status != "running" or not new.plan.steps:
            # nothing to walk (or no plan): the estimate is within the tolerance all the same
            return replace(state, status="reached", reason=_REACHED, replans=new.replans, last=dict(new.last)), None
        return _run_phase(new, new.plan.steps[0].a3_deg, dict(new.last))
    if why is not None:
        failed = _replan(state, env, opts, ctx, why, last)
        if failed.status != "running" and failed.replans > state.replans and state.contacts \
                and state.counters.get("retries", 0) < opts.max_retries:
            # contact discs against the map's own obstacles (a wall brushed two cycles running becomes
            # news, and its disc can shut the door beside it): forget them and plan again
            keep = tuple(c for c in state.contacts
                         if not _is_known(env.map, c, opts.contact_radius_m + opts.known_contact_tol_m))
            if len(keep) < len(state.contacts):
                log.info("cycle %d: %s; forgetting %d contact disc(s) on mapped obstacles to retry", state.cycle,
                         failed.reason, len(state.contacts) - len(keep))
                st = replace(state, contacts=keep, replans=failed.replans,
                             counters=_bump(state.counters, retries=1, forgotten_contacts=len(state.contacts) - len(keep)))
                ctx2 = env.context(keep, opts.contact_radius_m,
                                   backward=None if (not keep or opts.replan_backward) else False)
                # planned or not, what follows carries on from here (a failure may still back off or escape)
                failed = _replan(st, env, opts, ctx2, why, dict(last, replan_failed=failed.reason, forgot=True))
                state, ctx = replace(state, contacts=keep, counters=st.counters), ctx2
        if failed.status != "running" and failed.replans > state.replans \
                and state.counters.get("retries", 0) < opts.max_retries and _can_back_off(ctx, est.pose, k1):
            # the planner found nothing from here (too close to an obstacle for its conservative
            # check, typically): back off and plan again
            log.info("cycle %d: %s; backing off to retry", state.cycle, failed.reason)
            st = replace(state, replans=failed.replans, pending_replan=why, backoff_left=opts.backoff_cycles - 1,
                         counters=_bump(state.counters, retries=1, backoffs=1))
            return _send(st, _command(st, 0.0, k1, BACKWARD),
                         dict(failed.last, backoff=True, replan_failed=failed.reason))
        esc = escape_cycles(ctx, est.pose) if (
            failed.status != "running" and failed.replans > state.replans and _start_blocked(failed.reason)
            and state.counters.get("retries", 0) < opts.max_retries) else None
        if esc:
            # no first cycle passes the planner's conservative check and the robot cannot back off: a few
            # cycles free by the exact check, toward where the planner can start, as a plan of their own (its
            # end asks for a replan)
            log.info("cycle %d: %s; escaping with %d cycle(s) to retry", state.cycle, failed.reason, len(esc))
            plan = _escape_plan(state, env, ctx, est.pose, esc)
            st = replace(state, plan=plan, index=0, replans=failed.replans, pending_replan=None, backoff_left=0,
                         plans=state.plans + ((state.cycle, why, plan),),
                         counters=_bump(state.counters, retries=1, escapes=1))
            return _run_phase(st, esc[0].a3_deg, dict(failed.last, escape=len(esc), replan_failed=failed.reason))
        state = failed
        if state.status != "running":
            return state, None
        if not state.plan.steps:
            return replace(state, status="reached", reason=_REACHED), None
        return _run_phase(state, state.plan.steps[0].a3_deg, dict(state.last))
    assert a3 is not None
    return _run_phase(state, a3, last)


def _run_phase(state: ExecState, a3_deg: float, last: dict[str, Any]) -> Step:
    """(e) Run the next plan step with ``a3_deg`` (the corrected A3)."""
    stp = state.plan.steps[state.index]
    corrected = abs(float(a3_deg) - stp.a3_deg) > 1e-9
    last = dict(last, planned_a3_deg=stp.a3_deg, corrected=corrected)
    cmd = _command(state, float(a3_deg), stp.k1, stp.direction)
    return _send(state, cmd, last, index=state.index + 1,
                 counters=_bump(state.counters, corrections=int(corrected)))


def _open_loop(state: ExecState, last: dict[str, Any]) -> tuple[ExecState, CycleCommand | None]:
    if state.index >= len(state.plan.steps):
        return replace(state, status="finished", reason="open loop: every plan step was run", last=last), None
    stp = state.plan.steps[state.index]
    cmd = _command(state, stp.a3_deg, stp.k1, stp.direction)
    return _send(state, cmd, dict(last, planned_a3_deg=stp.a3_deg, corrected=False), index=state.index + 1)
