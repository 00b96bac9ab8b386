"""The goal tolerance as people and documents state it: the defaults, the text and the mapping forms.

A goal pose means a pose: unless asked otherwise, a plan must end within
:data:`DEFAULT_TOL_XY_M` (0.25 m) of the goal position *and*
:data:`DEFAULT_TOL_THETA_RAD` (0.25 rad, 14.3 deg) of the goal heading, the
defaults of Nav2's goal checker (``xy_goal_tolerance``, ``yaw_goal_tolerance``).
Any heading is something the user asks for explicitly:

* text (``arcnav plan/run --goal-tol XY_M,DEG``): ``DEG`` is a number of
  degrees or ``any``; 180 degrees or more also means any heading
  (:func:`tolerance_from_text`, :func:`tolerance_from_degrees`);
* mappings (``arcnav serve`` requests, ``arcnav eval`` specs, ROS parameters,
  the plan document's ``goal_tolerance``): ``{"xy_m", "theta_rad",
  "any_heading"}``, every key optional; ``"any_heading": true``, or a
  ``theta_rad`` of pi or more (how older documents say it), means any heading
  (:func:`tolerance_from_mapping`; :func:`tolerance_to_mapping` writes it).

Every parser returns ``(tol_xy_m, tol_theta_rad)`` with an any-heading
tolerance as exactly :data:`ANY_HEADING_RAD` (pi), which is what
:class:`~arcnav.planning.goal.GoalRegion` takes. :func:`any_heading` is the one
test of "any heading" (``GoalRegion.any_heading`` is it);
:func:`tolerance_text` the one way to say a tolerance to a person.

Pure and cheap: no numpy, nothing of arcnav but its errors. It sits at the
top of the package, beside :mod:`arcnav.se2`, because the map readers (a
scenario's tolerance), the planner, the CLI's ``--help`` text, ``serve``,
ROS and ``eval`` all take a tolerance; :mod:`arcnav.planning.goal`
re-exports it next to :class:`~arcnav.planning.goal.GoalRegion`.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from arcnav.errors import InputError

__all__ = ["DEFAULT_TOL_XY_M", "DEFAULT_TOL_THETA_RAD", "ANY_HEADING_RAD", "ANY_HEADING_WORD", "TOLERANCE_KEYS",
           "any_heading", "tolerance_from_degrees", "tolerance_from_text", "tolerance_from_mapping",
           "tolerance_to_mapping", "tolerance_text", "default_tolerance_text"]

DEFAULT_TOL_XY_M = 0.25       # m: Nav2's goal checker, xy_goal_tolerance
DEFAULT_TOL_THETA_RAD = 0.25  # rad (14.3 deg): Nav2's goal checker, yaw_goal_tolerance
ANY_HEADING_RAD = math.pi     # a heading tolerance of pi (or more) accepts every heading
ANY_HEADING_WORD = "any"      # the text form's word for it (--goal-tol 0.3,any)
TOLERANCE_KEYS = ("xy_m", "theta_rad", "any_heading")  # the mapping form's keys


def any_heading(tol_theta_rad: float) -> bool:
    """Whether a heading tolerance accepts every heading (pi or more): the one test of it."""
    return tol_theta_rad >= ANY_HEADING_RAD


#: The largest position tolerance (m): the maps' coordinates are bounded at 1e6 m (arcnav.fields), so a larger
#: one is a typo, not a goal.
MAX_TOL_XY_M = 1e6


def _positive(value: Any, what: str, hi: float = math.inf) -> float:
    """A finite number in (0, ``hi``] (not a bool, not text), else ``ValueError`` saying what was received."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{what} must be a positive number, got {value!r}")
    try:
        out = float(value)
    except OverflowError:   # an integer too large for a float
        out = math.inf
    if not (math.isfinite(out) and out > 0):
        raise ValueError(f"{what} must be a positive number, got {value!r}")
    if out > hi:
        raise ValueError(f"{what} must be at most {hi:g}, got {value!r}")
    return out


def tolerance_from_degrees(xy_m: Any, theta_deg: Any, source: str, where: str = "") -> tuple[float, float]:
    """``(tol_xy_m, tol_theta_rad)`` of a position tolerance in metres and a heading one in degrees or ``"any"``.

    180 degrees or more is any heading, as ``"any"`` is (:data:`ANY_HEADING_RAD`).
    Raises :class:`InputError` naming ``source`` (and ``where``, a key) otherwise.
    """
    pre = f"{where}: " if where else ""
    try:
        xy = _positive(xy_m, "the position tolerance (m)", MAX_TOL_XY_M)
        if isinstance(theta_deg, str) and theta_deg.strip().lower() == ANY_HEADING_WORD:
            return xy, ANY_HEADING_RAD
        deg = _positive(theta_deg, f"the heading tolerance (degrees or {ANY_HEADING_WORD!r})")
    except ValueError as exc:
        raise InputError(source, f"{pre}{exc}") from None
    return xy, ANY_HEADING_RAD if deg >= 180.0 else math.radians(deg)


def tolerance_from_text(text: str, flag: str) -> tuple[float, float]:
    """``XY_M,DEG`` (``DEG`` a number or ``any``; 180 or more: any heading) -> ``(tol_xy_m, tol_theta_rad)``.

    Raises :class:`InputError` naming ``flag`` with one line saying what is wrong.
    """
    form = f"XY_M,DEG (metres, then degrees or {ANY_HEADING_WORD!r})"
    parts = [p.strip() for p in str(text).split(",")]
    if len(parts) != 2 or not all(parts):
        raise InputError(flag, f"expected {form}, got {text!r}")
    try:
        xy = float(parts[0])
        deg: Any = parts[1] if parts[1].lower() == ANY_HEADING_WORD else float(parts[1])
    except ValueError:
        raise InputError(flag, f"expected {form}, got {text!r}") from None
    if not (math.isfinite(xy) and xy > 0) or (isinstance(deg, float) and not (math.isfinite(deg) and deg > 0)):
        raise InputError(flag, f"tolerances must be positive numbers, got {text!r}")
    return tolerance_from_degrees(xy, deg, flag)


def tolerance_from_mapping(value: Any, source: str,
                           default: tuple[float, float] = (DEFAULT_TOL_XY_M, DEFAULT_TOL_THETA_RAD)) -> tuple[float, float]:
    """``{"xy_m", "theta_rad", "any_heading"}`` (each optional) -> ``(tol_xy_m, tol_theta_rad)``.

    A missing key takes ``default`` (the defaults of the module doc);
    ``"any_heading": true`` or ``theta_rad >= pi`` is any heading; ``"any_heading": false``
    asks for the heading (``theta_rad``, or the default). ``None`` is the default.
    Raises :class:`InputError` naming ``source`` for another key, a value that
    is not a positive number (or a bool), or ``any_heading`` contradicting ``theta_rad``.
    """
    if value is None:
        value = {}
    if not isinstance(value, Mapping):
        raise InputError(source, f"must be an object with {', '.join(TOLERANCE_KEYS)} (each optional), got {value!r}")
    unknown = sorted(str(k) for k in value if k not in TOLERANCE_KEYS)
    if unknown:
        raise InputError(source, f"unknown key(s) {', '.join(unknown)} (allowed: {', '.join(TOLERANCE_KEYS)})")
    ask = value.get("any_heading")
    if ask is not None and not isinstance(ask, bool):
        raise InputError(source, f"any_heading must be true or false, got {ask!r}")
    try:
        xy = _positive(value["xy_m"], "xy_m", MAX_TOL_XY_M) if "xy_m" in value else float(default[0])
        th = _positive(value["theta_rad"], "theta_rad") if "theta_rad" in value else None
    except ValueError as exc:
        raise InputError(source, str(exc)) from None
    if ask is True:
        if th is not None and not any_heading(th):
            raise InputError(source, f"any_heading true contradicts theta_rad {th:g} (leave one out)")
        return xy, ANY_HEADING_RAD
    if th is None:
        th = float(default[1])
    if any_heading(th):
        if ask is False:
            raise InputError(source, f"any_heading false contradicts theta_rad {th:g} (pi or more: any heading)")
        return xy, ANY_HEADING_RAD
    return xy, th


def tolerance_to_mapping(tol_xy_m: float, tol_theta_rad: float) -> dict[str, Any]:
    """The mapping form ``{"xy_m", "theta_rad", "any_heading"}`` (``theta_rad`` pi when any heading)."""
    free = any_heading(tol_theta_rad)
    return {"xy_m": float(tol_xy_m), "theta_rad": ANY_HEADING_RAD if free else float(tol_theta_rad),
            "any_heading": free}


def tolerance_text(tol_xy_m: float, tol_theta_rad: float) -> str:
    """``0.25 m, 14.3 deg`` or ``0.25 m, any heading``: a tolerance as a person reads it."""
    head = "any heading" if any_heading(tol_theta_rad) else f"{math.degrees(tol_theta_rad):.1f} deg"
    return f"{tol_xy_m:g} m, {head}"


def default_tolerance_text() -> str:
    """``default 0.25 m, 14.3 deg; 'any' for any heading``: what a flag's help says of it."""
    return f"default {tolerance_text(DEFAULT_TOL_XY_M, DEFAULT_TOL_THETA_RAD)}; {ANY_HEADING_WORD!r} for any heading"
