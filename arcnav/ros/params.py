"""The ROS parameters of the nodes: one table per concern, declared with descriptions and ranges.

Each :class:`Param` mirrors a flag of ``arcnav plan`` / ``arcnav run`` (SI units and radians
inside, degrees where a person types an angle, as on the command line). A node declares a
table with :func:`declare`, reads it back with :func:`read`, and validates a change before
it is accepted with :func:`validator` (a value the planner would refuse is rejected with
the planner's own one-line reason; nothing half-applied).

Every value is checked once at start-up, before the node spins: :func:`declare` turns rclpy's
refusals (a wrong type, a value out of the descriptor's range) and :meth:`Param.check`'s (NaN,
the knob's range, a list's length, a topic name) into an :class:`InputError` naming the
parameter (``parameter risk: must be between 0 and 100, got 1e+09``), which the CLI prints as one
line with exit 2; :func:`check_planning` then loads the library and checks the planner name.
The ranges of the knobs are their declarations' (:mod:`arcnav.settings`), not restated here.

Set them as any ROS parameters: ``arcnav ros planner --ros-args -p risk:=2.0 -p
library:=primitives/robophysical.gm-sim.json`` or ``--params-file arcnav.yaml``; at run time
with ``ros2 param set`` where ros2cli exists (it does not install from PyPI).
"""
from __future__ import annotations

import array
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

from arcnav.errors import InputError
from arcnav.fields import MAX_RESOLUTION_M
from arcnav.goal_tolerance import ANY_HEADING_WORD, DEFAULT_TOL_THETA_RAD, DEFAULT_TOL_XY_M, tolerance_from_degrees
from arcnav.planning.options import PlannerOptions
from arcnav.settings import Knob, default_of, knob_problem, knobs

__all__ = ["Param", "PLANNER_PARAMS", "FRAME_PARAMS", "declare", "read", "validator", "planner_options",
           "goal_tolerance", "frames_of", "CONTEXT_PARAMS", "knob_params", "options_of", "check_planning",
           "type_problem", "topic_problem", "plain"]


@dataclass(frozen=True)
class Param:
    """One ROS parameter: name, default (its type is the parameter's), description, optional range.

    ``knob`` is set for a parameter derived from an options field (:func:`knob_params`): its value is
    checked against the knob (in the unit a person types, converted by the knob). Otherwise ``lo`` /
    ``hi`` (``lo_open``: strictly above ``lo``) bound a number, or each number of a list; ``size`` is a
    list's length (0: any); ``nan_ok`` lets a list hold NaN (a value left to a default); ``topic``: the
    text (or each text of a list) is a topic name by rclpy's rules (``optional``: empty means none);
    ``required``: text that must not be empty (a frame). ``static``: read once at start-up (the
    subscriptions are made from it), so a change at run time is refused (``read_only``).
    """

    name: str
    default: Any
    description: str
    lo: float | None = None
    hi: float | None = None
    choices: tuple[str, ...] = ()
    knob: Knob | None = None
    field: str = ""
    lo_open: bool = False
    size: int = 0
    nan_ok: bool = False
    topic: bool = False
    optional: bool = False
    required: bool = False
    static: bool = False

    def descriptor(self) -> ParameterDescriptor:
        d = ParameterDescriptor(name=self.name, description=self.description, read_only=self.static)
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

    def _range(self, kind: type) -> Knob:
        """The bounds of this parameter (or of each item of a list) as a :class:`Knob`, so a value out of them
        is said in the knobs' own words (:func:`arcnav.settings.knob_problem`)."""
        return Knob(self.description, kind=kind, lo=self.lo, hi=self.hi, lo_open=self.lo_open)

    def check(self, value: Any) -> str | None:
        """Why ``value`` is refused, in one line without the name (None: fine): its type, the choices,
        finiteness, the range (the knob's or this parameter's), a list's length, a topic name's rules."""
        value = plain(value)
        why = type_problem(self.default, value)
        if why:
            return why
        if isinstance(value, list):
            return self._check_list(value)
        if isinstance(value, str):
            return self._check_text(value)
        if isinstance(value, bool):
            return None
        if self.knob is not None:
            v = self.knob.from_person(value)
            if self.knob.kind is float and isinstance(v, int):
                v = float(v)
            why = knob_problem(self.knob, v)
            if why and self.knob.person:
                return f"must be {self.knob.range_text(person=True)}, got {_shown(value)}"
            return why
        return knob_problem(self._range(type(self.default)), value)

    def _check_text(self, value: str) -> str | None:
        if self.choices and value not in self.choices:
            return f"must be one of {', '.join(self.choices)}, got {_shown(value)}"
        if self.required and not value.strip():
            return "must not be empty"
        if self.topic and not (self.optional and value == ""):
            return topic_problem(value)
        return None

    def _check_list(self, value: list[Any]) -> str | None:
        if self.size and len(value) != self.size:
            return f"must be a list of {self.size} items, got {len(value)}: {_shown(value)}"
        for i, x in enumerate(value):
            if isinstance(x, str):
                why = topic_problem(x) if self.topic else None
            elif isinstance(x, float) and math.isnan(x) and self.nan_ok:
                why = None
            else:
                why = knob_problem(self._range(float), x)
            if why:
                return f"item {i} of {_shown(value)} {why}"
        return None


def plain(value: Any) -> Any:
    """A parameter's value as plain Python (rclpy gives arrays as ``array.array`` or numpy)."""
    if isinstance(value, (list, tuple)) or hasattr(value, "tolist") or isinstance(value, array.array):
        return [x.item() if hasattr(x, "item") else x for x in value]
    return value


def _shown(value: Any) -> str:
    """A value as a person typed it on ``--ros-args`` (true/false, numbers, text quoted)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, list):
        return "[" + ", ".join(_shown(v) for v in value) + "]"
    if isinstance(value, str):
        return repr(value)
    return str(value)


def _kind_word(default: Any) -> str:
    if isinstance(default, bool):
        return "true or false"
    if isinstance(default, int):
        return "a whole number"
    if isinstance(default, float):
        return "a number"
    return "text"


def _of_kind(default: Any, v: Any) -> bool:
    if isinstance(default, bool) or isinstance(v, bool):
        return isinstance(default, bool) and isinstance(v, bool)
    if isinstance(default, float):
        return isinstance(v, float)
    if isinstance(default, int):
        return isinstance(v, int)
    return isinstance(v, str)


def type_problem(default: Any, value: Any) -> str | None:
    """Why ``value`` is not of the type of ``default`` (ROS parameters are statically typed), or None.

    ``-p risk:=1`` is an integer and ``risk`` a double: the hint says to write ``1.0``.
    """
    value = plain(value)
    if isinstance(default, (list, tuple)):
        item = default[0] if default else ""
        if not isinstance(value, list) or not all(_of_kind(item, x) for x in value):
            if isinstance(value, list) and isinstance(item, float) and all(
                    isinstance(x, (int, float)) and not isinstance(x, bool) for x in value):
                return (f"must be a list of numbers with a decimal point (write "
                        f"{_shown([float(x) for x in value])}), got {_shown(value)}")
            return f"must be a list of {'numbers' if isinstance(item, float) else 'texts'}, got {_shown(value)}"
        return None
    if _of_kind(default, value):
        return None
    if isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
        return f"must be a number with a decimal point (write {value}.0), got the integer {value}"
    if isinstance(default, int) and not isinstance(default, bool) and isinstance(value, float) and value.is_integer():
        return f"must be a whole number (write {int(value)}), got {_shown(value)}"
    return f"must be {_kind_word(default)}, got {_shown(value)}"


def topic_problem(name: str) -> str | None:
    """Why ``name`` is not a topic name (rclpy's rule, its first line), or None."""
    from rclpy.exceptions import InvalidTopicNameException  # noqa: PLC0415
    from rclpy.validate_topic_name import validate_topic_name  # noqa: PLC0415

    try:
        validate_topic_name(name)
    except InvalidTopicNameException as exc:
        why = str(exc).splitlines()[0].removeprefix("Invalid topic name: ").rstrip(":")
        return f"is not a topic name ({why}): {name!r}"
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
                                "ompl-rrtconnect, ompl-rrtstar (checked against arcnav.planning.planner.PLANNERS "
                                "and the installed OMPL).", required=True),
    Param("resolution_m", 0.0, "Raster the planner checks against (m per cell); 0: the OccupancyGrid's own. A larger "
                               "value re-rasterises conservatively (prepares faster, plans more cautiously).", lo=0.0,
          hi=MAX_RESOLUTION_M),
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
    Param("map_frame", "map", "The fixed frame of plans, goals and the estimate (REP-105 'map').", required=True),
    Param("odom_frame", "odom", "The odometry frame a pose source may publish in (REP-105 'odom').", required=True),
    Param("base_frame", "base_link", "The robot's body frame: the centre of its bulk rectangle, x to the head.", required=True),
    Param("odom_in_map", [0.0, 0.0, 0.0], "Fixed pose of odom in map [x_m, y_m, yaw_deg] (no tf here: the static "
                                          "map->odom transform a localiser would publish).", size=3),
)


def declare(node: Node, table: Sequence[Param]) -> dict[str, Any]:
    """Declare every parameter of ``table`` on ``node`` (overrides from ``--ros-args`` apply) and check each value.

    A value ROS itself refuses (a wrong type, out of the descriptor's range) and one :meth:`Param.check`
    refuses are both an :class:`InputError` naming the parameter, in one line (the CLI: exit 2), never
    rclpy's exception. Returns the values (:func:`read`).
    """
    from rclpy.exceptions import ParameterException  # noqa: PLC0415

    for p in table:
        try:
            node.declare_parameter(p.name, p.default, p.descriptor())
        except ParameterException as exc:
            raise InputError(f"parameter {p.name}", _refused(node, p, exc)) from None
    return read(node, table)


def _refused(node: Node, p: Param, exc: Exception) -> str:
    """Why rclpy refused the override of ``p``, in the parameter's own words: the value is read back by
    declaring it again without a type or a range (the node is not started after this)."""
    why = None
    try:
        node.declare_parameter(p.name, p.default, ParameterDescriptor(dynamic_typing=True))
        why = p.check(node.get_parameter(p.name).value)
    except Exception:  # noqa: BLE001  (then rclpy's own words)
        why = None
    return why or str(exc).splitlines()[0]


def read(node: Node, table: Sequence[Param]) -> dict[str, Any]:
    """The current values of ``table`` (checked: :class:`InputError` naming the parameter)."""
    out = {}
    for p in table:
        v = plain(node.get_parameter(p.name).value)
        why = p.check(v)
        if why:
            raise InputError(f"parameter {p.name}", why)
        out[p.name] = v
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


def check_planning(values: Mapping[str, Any], library: Callable[[str], tuple[Any, str]]) -> None:
    """What a node checks of the planner parameters before it spins (and before a change is accepted): the
    options (the knobs' ranges), the goal tolerance, that the installed OMPL runs the planner, that the
    library loads (``library``: path -> ``(library, name)``, e.g. :meth:`arcnav.ros.planning.Libraries.library`)
    and has primitives for ``k1``. Raises :class:`InputError` naming the parameter."""
    from arcnav.planning.problem import select_successors  # noqa: PLC0415

    opts = planner_options(values)
    goal_tolerance(values)
    name = str(values["planner"])
    if name != "lattice":
        from arcnav.planning.planner import PLANNERS, available_planners  # noqa: PLC0415  (imported when used)

        if name not in PLANNERS:
            raise InputError("parameter planner", f"unknown planner {name!r} (choose from {', '.join(PLANNERS)})")
        if name not in available_planners():
            raise InputError("parameter planner", f"{name}: the installed OMPL wheel does not bind it")
    try:
        lib, lib_name = library(str(values["library"]))
    except InputError as exc:
        raise InputError("parameter library", exc.one_line()) from None
    try:
        select_successors(lib, opts, lib_name)
    except InputError as exc:
        raise InputError("parameter k1", exc.one_line()) from None


def validator(node: Node, tables: Sequence[Sequence[Param]],
              on_change: Callable[[set[str]], None] | None = None,
              check: Callable[[dict[str, Any], set[str]], None] | None = None,
              ) -> Callable[[list[Parameter]], SetParametersResult]:
    """A set-parameters callback that refuses values the node could not use (see the module doc).

    Each value is checked (:meth:`Param.check`), then the whole change against the planner's own
    validation and ``check`` (the node's own, given every value of ``tables`` with the change applied and
    the names that change; it raises :class:`InputError`). The callback never raises: anything unexpected is a refusal with
    its reason. ``on_change`` is called with the names that changed once it is accepted.
    """
    by_name = {p.name: p for t in tables for p in t}

    def verdict(params: list[Parameter]) -> SetParametersResult:
        new = {p.name: plain(p.value) for p in params}
        for name, v in new.items():
            spec = by_name.get(name)
            why = spec.check(v) if spec is not None else None
            if why:
                return SetParametersResult(successful=False, reason=f"parameter {name}: {why}")
        planner_names = {p.name for p in PLANNER_PARAMS}
        try:
            if planner_names & set(new) and planner_names <= set(by_name):
                vals = {n: (new[n] if n in new else node.get_parameter(n).value) for n in planner_names}
                planner_options(vals)
                goal_tolerance(vals)
            if {"odom_in_map"} & set(new):
                frames_of({**{p.name: node.get_parameter(p.name).value for p in FRAME_PARAMS}, **new})
            if check is not None:
                check({**{n: plain(node.get_parameter(n).value) for n in by_name}, **new}, set(new))
        except InputError as exc:
            return SetParametersResult(successful=False, reason=exc.one_line())
        if on_change is not None:
            on_change(set(new))
        return SetParametersResult(successful=True)

    def cb(params: list[Parameter]) -> SetParametersResult:
        try:
            return verdict(params)
        except Exception as exc:  # noqa: BLE001  (a set request never takes the node down: it is refused)
            return SetParametersResult(successful=False, reason=f"refused: {type(exc).__name__}: {exc}")

    return cb
