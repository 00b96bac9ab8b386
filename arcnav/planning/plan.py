"""The plan a planner returns: whole gait cycles, each one primitive.

A :class:`Plan` is a frozen value: the query (start, goal, tolerance), the
steps (one gait cycle each, :class:`PlanStep`), the sampled world path and the
search statistics. :func:`plan_to_dict` writes exactly the ``arcnav.plan``
version 1 document of ``../shared/docs/formats.md`` (plus a few extra fields);
:func:`plan_summary` is the short text a person reads.

Honest figures (:func:`plan_figures`, which the planner puts in ``stats``):
``travelled_m`` is the sum of the cycles' arc lengths (each library entry's
``arc_length_m``: ``r |dtheta|``, or the displacement of a straight cycle;
linear in A3 between entries, like the displacement), ``duration_s`` the
cycles times the gait period (``gait.period_s`` of the library). The length
of the undulating body's reference-point polyline (``length_m``, the plan
format's field) is 1.4-1.6 x that and is labelled "body path" in the
summary. ``backward_cycles`` and the final goal error
(:attr:`Plan.goal_error`, position m and heading rad) need only the plan.

Step poses come from :func:`step_poses`: the step's start pose composed with
the primitive's pose track over the cycle; a continuous A3 between library
entries interpolates the two neighbouring tracks linearly (the plan format's
rule, :mod:`arcnav.primitives.interpolation`), so the last pose of the track
is exactly the interpolated displacement.
"""
from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from arcnav import se2
from arcnav.arrays import readonly
from arcnav.frozen import PicklableFrozen
from arcnav.goal_tolerance import tolerance_text, tolerance_to_mapping
from arcnav.planning.goal import GoalRegion
from arcnav.primitives.control import BACKWARD, FORWARD, Control, Direction
from arcnav.primitives.interpolation import (
    A3_EXACT_TOL_DEG,
    LibraryIndex,
    cycle_track,
    displacement,
    neighbours,
)
from arcnav.primitives.library import PrimitiveLibrary
from arcnav.se2 import PoseLike

__all__ = [
    "PlanStep",
    "Plan",
    "step_poses",
    "make_steps",
    "plan_path",
    "plan_to_dict",
    "plan_summary",
    "plan_figures",
    "step_travelled_m",
    "backward_note",
    "rle_sequence",
]

@dataclass(frozen=True)
class PlanStep:
    """One gait cycle: a primitive (or a continuous A3 between entries) and its world poses.

    ``primitive`` is the library id (the nearest entry when ``interpolated``);
    ``start_pose``/``end_pose`` are world ``[x, y, theta]`` (m, rad).
    """

    primitive: str
    a3_deg: float
    k1: float
    direction: Direction
    start_pose: tuple[float, float, float]
    end_pose: tuple[float, float, float]
    interpolated: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "direction", Direction(self.direction))

    @property
    def control(self) -> Control:
        return Control(self.a3_deg, self.k1, self.direction)

    def as_dict(self) -> dict[str, Any]:
        return {"primitive": self.primitive, "a3_deg": float(self.a3_deg), "k1": float(self.k1),
                "direction": self.direction.value, "start_pose": [float(v) for v in self.start_pose],
                "end_pose": [float(v) for v in self.end_pose], "interpolated": bool(self.interpolated)}


def make_steps(lib: PrimitiveLibrary | LibraryIndex, start: PoseLike,
               controls: Sequence[Control | tuple[float, float, str]]) -> tuple[PlanStep, ...]:
    """Chain ``controls`` = ``[(a3_deg, k1, direction), ...]`` from ``start`` into steps.

    Each end pose is its start pose composed with the cycle's displacement, so
    the steps chain exactly.
    """
    p0 = se2.as_poses(np.array(start, dtype=float))
    pose = (float(p0[0]), float(p0[1]), float(se2.wrap_angle(p0[2])))
    out = []
    seen: dict[tuple[float, float, str], tuple[Any, Any]] = {}   # plans repeat their controls: look each up once
    for a3, k1, direction in controls:
        key = (float(a3), float(k1), str(direction))
        hit = seen.get(key)
        if hit is None:
            hit = seen[key] = displacement(lib, float(a3), float(k1), direction)
        d, nearest = hit
        end = se2.compose_one(pose, d)
        interp = abs(nearest.a3_deg - a3) >= A3_EXACT_TOL_DEG
        out.append(PlanStep(nearest.id, float(a3), float(k1), Direction(direction), pose, end, interp))
        pose = end
    return tuple(out)


def step_poses(lib: PrimitiveLibrary | LibraryIndex, step: PlanStep) -> NDArray[np.float64]:
    """World poses ``(M, 3)`` of one step over its cycle (``M >= 9``), start to end."""
    track, _ = cycle_track(lib, step.a3_deg, step.k1, step.direction)
    poses = se2.compose(np.asarray(step.start_pose, dtype=float), track)
    poses[-1] = step.end_pose
    return poses


def step_travelled_m(lib: PrimitiveLibrary | LibraryIndex, step: PlanStep) -> float:
    """The arc length of one cycle (m): its library entry's ``arc_length_m``; between entries linear in A3."""
    lo, hi, t = neighbours(lib, step.a3_deg, step.k1, step.direction)
    return float((1.0 - t) * lo.arc_length_m + t * hi.arc_length_m)


def plan_figures(lib: PrimitiveLibrary | LibraryIndex, steps: Sequence[PlanStep]) -> dict[str, float]:
    """``travelled_m`` (the sum of the cycles' arc lengths), ``duration_s`` (cycles x the gait period) and
    ``gait_period_s`` of ``steps`` walked with ``lib`` (module doc)."""
    library = lib.lib if isinstance(lib, LibraryIndex) else lib
    period_s = float(library.period_s)
    return {"travelled_m": float(sum(step_travelled_m(lib, st) for st in steps)),
            "duration_s": len(steps) * period_s, "gait_period_s": period_s}


def plan_path(lib: PrimitiveLibrary | LibraryIndex, steps: Sequence[PlanStep], start: PoseLike) -> NDArray[np.float64]:
    """The world path ``(N, 3)``: every step's poses, joints not repeated."""
    if not steps:
        return np.asarray(start, dtype=float).reshape(1, 3)
    # one batched composition: every step's track (joints not repeated) from its start pose
    tracks = [cycle_track(lib, st.a3_deg, st.k1, st.direction)[0] for st in steps]
    local = np.concatenate([tracks[0]] + [t[1:] for t in tracks[1:]], axis=0)
    counts = [len(tracks[0])] + [len(t) - 1 for t in tracks[1:]]
    base = np.repeat(np.array([st.start_pose for st in steps], dtype=float), counts, axis=0)
    path = se2.compose(base, local)
    ends = np.cumsum(counts) - 1
    path[ends] = np.array([st.end_pose for st in steps], dtype=float)  # exactly the chained end poses
    return path




@dataclass(frozen=True)
class Plan(PicklableFrozen):
    """A solved plan (see ``formats.md``, "Plan").

    ``path`` is ``(N, 3)`` world poses (read-only); ``stats`` holds extra
    figures (minimum clearance, direction changes, heuristic time, ...).
    """

    map: str
    library: str
    planner: str
    start: tuple[float, float, float]
    goal: tuple[float, float, float]
    goal_tol_xy_m: float
    goal_tol_theta_rad: float
    steps: tuple[PlanStep, ...]
    path: NDArray[np.float64]
    planning_time_s: float
    expansions: int
    stats: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))
    tree: Any = field(default=None, repr=False, compare=False)  # (E, 2, 2) search-tree edges, when recorded

    def __post_init__(self) -> None:
        object.__setattr__(self, "steps", tuple(self.steps))
        object.__setattr__(self, "path", readonly(self.path))
        object.__setattr__(self, "start", tuple(float(v) for v in self.start))
        object.__setattr__(self, "goal", tuple(float(v) for v in self.goal))
        object.__setattr__(self, "stats", MappingProxyType(dict(self.stats)))

    @property
    def cycles(self) -> int:
        return len(self.steps)

    @property
    def length_m(self) -> float:
        """Length of the path of the body reference point (m)."""
        d = np.diff(self.path[:, :2], axis=0)
        return float(np.hypot(d[:, 0], d[:, 1]).sum()) if len(d) else 0.0

    @property
    def backward_cycles(self) -> int:
        """How many cycles walk backward (the antennae are on the head: backward, the robot is blind)."""
        return sum(1 for s in self.steps if s.direction is BACKWARD)

    @property
    def end_pose(self) -> tuple[float, float, float]:
        """The pose the plan ends at (the start when it has no step)."""
        return self.steps[-1].end_pose if self.steps else self.start

    @property
    def goal_error(self) -> tuple[float, float]:
        """``(m, rad)``: how far the end pose is from the goal position, and from the goal heading (absolute)."""
        return GoalRegion(self.goal, self.goal_tol_xy_m, self.goal_tol_theta_rad).error(self.end_pose)

    @property
    def direction_changes(self) -> int:
        dirs = [s.direction for s in self.steps]
        return sum(1 for a, b in itertools.pairwise(dirs) if a != b)

    def replace(self, **kw: Any) -> Plan:
        d = {f: getattr(self, f) for f in self.__dataclass_fields__}
        d.update(kw)
        return Plan(**d)


def plan_to_dict(plan: Plan) -> dict[str, Any]:
    """The ``arcnav.plan`` v1 document (formats.md) of ``plan`` (JSON-ready)."""
    out: dict[str, Any] = {
        "format": "arcnav.plan", "version": 1, "status": "solved",
        "map": plan.map, "library": plan.library, "planner": plan.planner,
        "start": [float(v) for v in plan.start], "goal": [float(v) for v in plan.goal],
        "goal_tolerance": tolerance_to_mapping(plan.goal_tol_xy_m, plan.goal_tol_theta_rad),
        "steps": [s.as_dict() for s in plan.steps],
        "path": [[float(v) for v in p] for p in plan.path],
        "cycles": int(plan.cycles), "length_m": float(plan.length_m),
        "planning_time_s": float(plan.planning_time_s), "expansions": int(plan.expansions),
        "direction_changes": int(plan.direction_changes),
        "backward_cycles": int(plan.backward_cycles),
        "goal_error": {"xy_m": plan.goal_error[0], "theta_rad": plan.goal_error[1]},
    }
    for k, v in plan.stats.items():
        if k not in out:
            out[k] = v.item() if isinstance(v, np.generic) else v
    return out


def _label(step: PlanStep) -> str:
    """``CCW A3=12deg``: the turning sense from the step's own heading change (never from the sign of A3:
    a robot may turn CW for A3 > 0), and the magnitude of the turning wave's amplitude A3 (not the turn: a
    cycle at A3 = 12 deg turns the robot by the library's dtheta of it)."""
    a = step.a3_deg
    if abs(a) < 0.05:
        return "FWD" if step.direction is FORWARD else "BWD"
    turn = float(se2.angle_diff(step.end_pose[2], step.start_pose[2]))
    sense = "CCW" if turn > 0 else ("CW" if turn < 0 else ("A3+" if a > 0 else "A3-"))
    mag = f"{abs(a):.0f}" if abs(abs(a) - round(abs(a))) < 0.05 else f"{abs(a):.1f}"
    suffix = "" if step.direction is FORWARD else " BWD"
    return f"{sense} A3={mag}deg{suffix}"


def rle_sequence(steps: Sequence[PlanStep]) -> str:
    """Run-length encoded gait sequence, e.g. ``CCW A3=12deg x3, FWD x5, CW A3=20deg x2``."""
    runs: list[list[Any]] = []
    for st in steps:
        lab = _label(st)
        if runs and runs[-1][0] == lab:
            runs[-1][1] += 1
        else:
            runs.append([lab, 1])
    return ", ".join(f"{lab} x{n}" for lab, n in runs)


def backward_note(cycles: int, backward_cycles: int) -> str | None:
    """The note a plan that walks backward carries (None when it walks forward only)."""
    if backward_cycles <= 0:
        return None
    return (f"{backward_cycles} of {cycles} cycles backward (the antennae face forward: the robot is blind "
            f"walking backward)")


def plan_summary(plan: Plan) -> str:
    """A few lines a person reads: cycles, distance travelled and duration, the body's path, the goal
    reached and its tolerance, time, the RLE gait sequence, and a note when the plan walks backward."""
    st = plan.stats
    walk = f"{plan.cycles} cycles"
    if st.get("travelled_m") is not None:
        walk += f", travelled {float(st['travelled_m']):.2f} m"
    if st.get("duration_s") is not None:
        walk += f" in {float(st['duration_s']):.0f} s"
        if st.get("gait_period_s") is not None:
            walk += f" ({float(st['gait_period_s']):g} s per cycle)"
    err_m, err_rad = plan.goal_error
    lines = [
        f"planner {plan.planner}: {walk}; body path {plan.length_m:.2f} m; "
        f"planned in {plan.planning_time_s:.3f} s ({plan.expansions} expansions)",
        f"goal error {err_m:.3f} m, {np.degrees(err_rad):.1f} deg "
        f"(tolerance {tolerance_text(plan.goal_tol_xy_m, plan.goal_tol_theta_rad)})",
    ]
    extra = []
    if "min_clearance_m" in plan.stats and plan.stats["min_clearance_m"] is not None:
        extra.append(f"min clearance {float(plan.stats['min_clearance_m']):.2f} m")
    extra.append(f"direction changes {plan.direction_changes}")
    if "risk_k" in plan.stats:
        extra.append(f"risk {float(plan.stats['risk_k']):g} sigma (margin {float(plan.stats.get('risk_margin_m', 0.0)):.3f} m)")
    extra.append(f"backward cycles {plan.backward_cycles}")
    lines.append(", ".join(extra))
    lines.append("gaits: " + (rle_sequence(plan.steps) or "(none: start is within the goal tolerance)"))
    note = backward_note(plan.cycles, plan.backward_cycles)
    if note:
        lines.append(f"note: {note}")
    return "\n".join(lines)
