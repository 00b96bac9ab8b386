"""The ROS parameters of the nodes: one table per concern, declared with descriptions and ranges.

Each :class:`Param` mirrors a flag of ``arcnav plan`` / ``arcnav run`` (SI units and radians
inside, degrees where a person types an angle, as on the command line). A node declares a
table with :func:`declare`, reads it back with :func:`read`, and validates a change before
it is accepted with :func:`validator` (a value the planner would refuse is rejected with
the planner's own one-line reason; nothing half-applied).

Set them as any ROS parameters: ``arcnav ros planner --ros-args -p risk:=2.0 -p
library:=primitives/robophysical.gm-sim.json`` or ``--params-file arcnav.yaml``; at run time
with ``ros2 param set`` where ros2cli exists (it does not install from PyPI).
"""
from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

from arcnav.errors import InputError
from arcnav.goal_tolerance import ANY_HEADING_WORD, DEFAULT_TOL_THETA_RAD, DEFAULT_TOL_XY_M, tolerance_from_degrees
from arcnav.planning.options import PlannerOptions
from arcnav.settings import Knob, default_of, knob_problem, knobs

__all__ = ["Param", "PLANNER_PARAMS", "FRAME_PARAMS", "declare", "read", "validator", "planner_options",
           "goal_tolerance", "frames_of", "CONTEXT_PARAMS", "knob_params", "options_of"]


@dataclass(frozen=True)
class Param:
    """One ROS parameter: name, default (its type is the parameter's), description, optional range.

    ``knob`` is set for a parameter derived from an options field (:func:`knob_params`): its value is
    checked against the knob (in the unit a person types, converted by the knob).
    """

    name: str
    default: Any
    description: str
    lo: float | None = None
    hi: float | None = None
    choices: tuple[str, ...] = ()
    knob: Knob | None = None
    field: str = ""

    def descriptor(self) -> ParameterDescriptor:
        d = ParameterDescriptor(name=self.name, description=self.description)
        if self.choices:
            d.additional_constraints = "one of: " + ", ".join(self.choices)
        if self.lo is not None or self.hi is not None:
            lo = -1e12 if self.lo is None else self.lo
            hi = 1e12 if self.hi is None else self.hi
            if isinstance(self.default, bool):
                pass
            elif isinstance(self.default, int):
                d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(min(hi, 2**63 - 1)), step=0)]
            elif isinstance(self.default, float):
                d.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]
        return d

    def check(self, value: Any) -> str | None:
        """Why ``value`` is refused (None: fine): the choices, finiteness (ranges are checked by rclpy)."""
        if self.choices and value not in self.choices:
            return f"{self.name}: {value!r} is not one of {', '.join(self.choices)}"
        if isinstance(value, float) and not math.isfinite(value):
            return f"{self.name}: must be finite, got {value}"
        if self.knob is not None:
            v = self.knob.from_person(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else value
            if self.knob.kind is float and isinstance(v, int) and not isinstance(v, bool):
                v = float(v)
            why = knob_problem(self.knob, v)
            if why:
                shown = self.knob.range_text(person=True)
                return f"{self.name}: {why if not self.knob.person else f'must be {shown}, got {value!r}'}"
        return None


def knob_params(cls: Any) -> tuple[Param, ...]:
    """The ROS parameters of the knobs of ``cls`` that have a ROS name (:mod:`arcnav.settings`): default,
    description and range from the one declaration, in the unit a person types (degrees for angles)."""
    out = []
    for name, k in knobs(cls).items():
        if k.ros is None:
            continue
        default = k.to_person(default_of(cls, name))
        lo = None if k.lo is None or k.lo_open else k.to_person(k.lo)   # an open bound is checked by the knob
        hi = None if k.hi is None else k.to_person(k.hi)
        if k.kind is bool or k.kind is str:
            lo = hi = None
        out.append(Param(k.ros, default, k.help_text(person=True), lo=lo, hi=hi, choices=k.choices, knob=k, field=name))
    return tuple(out)


def options_of(cls: Any, values: Mapping[str, Any], base: Any = None) -> Any:
    """``cls`` (or ``base`` with fields replaced) from ROS parameter values, by the knobs' ROS names
    (converted from the person's unit; raises the options' own :class:`InputError` for a bad value)."""
    from dataclasses import replace  # noqa: PLC0415

    fields: dict[str, Any] = {}
    for p in knob_params(cls):
        if p.name in values:
            assert p.knob is not None
            v = values[p.name]
            if p.knob.kind is float and isinstance(v, (int, float)) and not isinstance(v, bool):
                v = float(v)
            fields[p.field] = p.knob.from_person(v)
    return replace(base, **fields) if base is not None else cls(**fields)


#: Everything ``arcnav plan`` takes (the map comes from the topic).
PLANNER_PARAMS: tuple[Param, ...] = (
    Param("library", "", "Primitive library file (arcnav.primitives JSON); empty: the shipped calibrated "
                         "robophysical library (as arcnav plan)."),
    Param("planner", "lattice", "Planner: lattice (default), ompl-rrt, ompl-kpiece, ompl-est, ompl-sst (if bound), "
                                "ompl-rrtconnect, ompl-rrtstar.",
          choices=("lattice", "ompl-rrt", "ompl-kpiece", "ompl-est", "ompl-sst", "ompl-rrtconnect", "ompl-rrtstar")),
    Param("resolution_m", 0.0, "Raster the planner checks against (m per cell); 0: the OccupancyGrid's own. A larger "
                               "value re-rasterises conservatively (prepares faster, plans more cautiously).", lo=0.0),
    Param("goal_tolerance_xy_m", DEFAULT_TOL_XY_M, "Goal position tolerance (m), as --goal-tol XY_M (default 0.25, "
                                                  "Nav2's xy_goal_tolerance).", lo=1e-3),
    Param("goal_tolerance_deg", math.degrees(DEFAULT_TOL_THETA_RAD),
          "Goal heading tolerance (deg), as --goal-tol ..,DEG (default 14.3 = 0.25 rad, Nav2's yaw_goal_tolerance; "
          "180 = any heading).", lo=0.1, hi=180.0),
    Param("goal_any_heading", False, "Accept any heading at the goal (as --goal-tol ..,any); default false: a goal "
                                     "pose means a pose."),
    *knob_params(PlannerOptions),   # risk, clearance_m, time_limit_s, weight, backward, k1, a3_step_deg
    Param("seed", 0, "Random seed of the sampling (OMPL) planners, as --seed.", lo=0),
    Param("unknown_is_free", False, "Treat unknown cells (-1) as free (default: blocked, as map info --unknown-free)."),
    Param("occupied_threshold", 100, "OccupancyGrid value from which a cell is an obstacle (Nav2's lethal_cost_threshold; "
                                     "-1 is unknown).", lo=1, hi=100),
)

#: Parameters whose change needs a new planning context (footprints, distance field).
CONTEXT_PARAMS = frozenset({"library", "resolution_m", "risk", "backward", "k1", "a3_step_deg", "unknown_is_free",
                            "occupied_threshold", "weight", "time_limit_s", "seed", "clearance_m"})

#: REP-105 frames (no tf: see docs/ros2.md for bridging).
FRAME_PARAMS: tuple[Param, ...] = (
    Param("map_frame", "map", "The fixed frame of plans, goals and the estimate (REP-105 'map')."),
    Param("odom_frame", "odom", "The odometry frame a pose source may publish in (REP-105 'odom')."),
    Param("base_frame", "base_link", "The robot's body frame: the centre of its bulk rectangle, x to the head."),
    Param("odom_in_map", [0.0, 0.0, 0.0], "Fixed pose of odom in map [x_m, y_m, yaw_deg] (no tf here: the static "
                                          "map->odom transform a localiser would publish)."),
)


def declare(node: Node, table: Sequence[Param]) -> None:
    """Declare every parameter of ``table`` on ``node`` (overrides from ``--ros-args`` apply)."""
    for p in table:
        node.declare_parameter(p.name, p.default, p.descriptor())


def read(node: Node, table: Sequence[Param]) -> dict[str, Any]:
    """The current values of ``table`` (checked: :class:`InputError` naming the parameter)."""
    out = {}
    for p in table:
        v = node.get_parameter(p.name).value
        why = p.check(v)
        if why:
            raise InputError(f"parameter {p.name}", why)
        out[p.name] = list(v) if isinstance(v, (list, tuple)) or hasattr(v, "tolist") else v
    return out


def planner_options(values: Mapping[str, Any]) -> PlannerOptions:
    """:class:`PlannerOptions` of the planner parameters (raises the planner's :class:`InputError`)."""
    out: PlannerOptions = options_of(PlannerOptions, values)
    return out


def goal_tolerance(values: Mapping[str, Any]) -> tuple[float, float]:
    """``(xy_m, theta_rad)`` of the tolerance parameters (``goal_any_heading`` or 180 deg and more: any heading)."""
    theta: Any = ANY_HEADING_WORD if values.get("goal_any_heading", False) else float(values["goal_tolerance_deg"])
    return tolerance_from_degrees(float(values["goal_tolerance_xy_m"]), theta, "parameter goal_tolerance")


def frames_of(values: Mapping[str, Any]) -> Any:
    from arcnav.ros.convert import Frames  # noqa: PLC0415

    o = [float(v) for v in values["odom_in_map"]]
    if len(o) != 3 or not all(math.isfinite(v) for v in o):
        raise InputError("parameter odom_in_map", f"must be [x_m, y_m, yaw_deg], got {o}")
    return Frames(map=str(values["map_frame"]), odom=str(values["odom_frame"]), base=str(values["base_frame"]),
                  odom_in_map=(o[0], o[1], math.radians(o[2])))


def validator(node: Node, tables: Sequence[Sequence[Param]],
              on_change: Callable[[set[str]], None] | None = None) -> Callable[[list[Parameter]], SetParametersResult]:
    """A set-parameters callback that refuses values the node could not use (see the module doc).

    The whole change is checked against the planner's own validation; ``on_change`` is
    called with the names that changed once it is accepted.
    """
    by_name = {p.name: p for t in tables for p in t}

    def cb(params: list[Parameter]) -> SetParametersResult:
        new = {p.name: p.value for p in params}
        for name, v in new.items():
            spec = by_name.get(name)
            why = spec.check(v) if spec is not None else None
            if why:
                return SetParametersResult(successful=False, reason=why)
        planner_names = {p.name for p in PLANNER_PARAMS}
        if planner_names & set(new):
            vals = {n: (new[n] if n in new else node.get_parameter(n).value) for n in planner_names}
            try:
                planner_options(vals)
            except InputError as exc:
                return SetParametersResult(successful=False, reason=exc.one_line())
        if {"odom_in_map"} & set(new):
            try:
                frames_of({**{p.name: node.get_parameter(p.name).value for p in FRAME_PARAMS}, **new})
            except InputError as exc:
                return SetParametersResult(successful=False, reason=exc.one_line())
        if on_change is not None:
            on_change(set(new))
        return SetParametersResult(successful=True)

    return cb
