"""Checks that a planning query makes sense on a map, and scenario parsing.

:func:`validate_scenario` is what the planner calls before searching: a
start or goal outside the map, inside an obstacle or in unknown space is bad
input (exit 2), not a planning failure.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import shapely

from arcnav.errors import InputError
from arcnav.fields import angle_rad, check_keys, describe, get_mapping, number_list, positive
from arcnav.goal_tolerance import ANY_HEADING_RAD, DEFAULT_TOL_THETA_RAD, DEFAULT_TOL_XY_M, any_heading
from arcnav.maps.model import Map, Scenario
from arcnav.se2 import PoseLike, wrap_angle

__all__ = ["validate_pose", "validate_scenario", "scenario_from_dict", "scenario_to_dict"]

SCENARIO_KEYS = ("name", "start", "goal", "goal_tolerance")
TOLERANCE_KEYS = ("xy_m", "theta_deg", "any_heading")
RASTER_FORMATS = ("ros", "movingai")


def _fmt(pose: PoseLike) -> str:
    return f"({pose[0]:.3f}, {pose[1]:.3f})"


def validate_pose(map_: Map, pose: PoseLike, what: str = "start", source: str | None = None) -> None:
    """Raise InputError if the pose's position is outside ``map_`` or not free.

    Parameters
    ----------
    map_ : Map
    pose : ``[x, y, theta]`` (or ``[x, y]``), metres
    what : str
        ``"start"`` or ``"goal"`` (or a longer description), for the message.
    source : str, optional
        What to name in the message (a flag such as ``"--start"``); the map
        file by default.

    Notes
    -----
    Only the reference point is checked here; whether the whole robot fits
    is the collision checker's question. A point is in an obstacle when it
    lies in (or on the boundary of) ``map_.obstacles``; for raster maps that
    geometry is the union of the occupied cells, unknown cells included
    unless the map was read with unknown treated as free.
    """
    src = map_.source if source is None else source
    if len(pose) < 2:
        raise InputError(src, f"{what} must be [x, y, theta], got {len(pose)} numbers")
    x, y = float(pose[0]), float(pose[1])
    if not (math.isfinite(x) and math.isfinite(y)):
        raise InputError(src, f"{what} {_fmt((x, y))} is not a finite position")
    xmin, ymin, xmax, ymax = map_.bounds
    if not bool(map_.in_bounds(np.array([x, y]))):
        raise InputError(
            src, f"{what} {_fmt((x, y))} is outside the map (x in [{xmin:g}, {xmax:g}), y in [{ymin:g}, {ymax:g}))"
        )
    blocked = bool(shapely.intersects_xy(map_.obstacles, x, y))
    if map_.format in RASTER_FORMATS:  # the raster is the source: its cells are the truth
        blocked = blocked or bool(map_.is_occupied(np.array([x, y])))
    if blocked:
        row, col = (int(v) for v in map_.world_to_cell(np.array([x, y])))
        if map_.unknown[row, col] and not map_.meta.get("unknown_is_free", False):
            where = "in unknown space or outside the rotated image" if map_.meta.get("resampled_to_world") else "in unknown space"
            raise InputError(
                src, f"{what} {_fmt((x, y))} is {where} (cell row {row}, col {col}); use --unknown-free to allow unknown cells"
            )
        raise InputError(src, f"{what} {_fmt((x, y))} is inside an obstacle")


def validate_scenario(map_: Map, start: PoseLike, goal: PoseLike, source: str | None = None) -> None:
    """Raise InputError if ``start`` or ``goal`` is outside ``map_`` or inside an obstacle.

    ``source`` names the file or flag to blame (default: the map file).
    """
    validate_pose(map_, start, "start", source)
    validate_pose(map_, goal, "goal", source)


def _pose_deg(value: Any, source: str, where: str) -> tuple[float, float, float]:
    x, y, t = number_list(value, 3, source, f"{where} [x_m, y_m, theta_deg]")
    return (x, y, wrap_angle(angle_rad(t, source, f"{where} theta_deg", "deg")))


def scenario_from_dict(doc: Any, source: str, where: str = "scenario", default_name: str = "") -> Scenario:
    """A :class:`Scenario` from ``{start: [x, y, deg], goal: [...], goal_tolerance: {xy_m, theta_deg}}``.

    Degrees in the file, radians in the result. A missing tolerance (or key)
    is the default, 0.25 m and 0.25 rad (:mod:`arcnav.goal_tolerance`);
    ``any_heading: true`` or ``theta_deg >= 180`` means any heading.
    """
    d = get_mapping(doc, source, where)
    check_keys(d, SCENARIO_KEYS, source, where)
    for key in ("start", "goal"):
        if key not in d:
            raise InputError(source, f"{where}: missing '{key}' ([x_m, y_m, theta_deg])")
    start = _pose_deg(d["start"], source, f"{where}.start")
    goal = _pose_deg(d["goal"], source, f"{where}.goal")
    tol_xy, tol_th = DEFAULT_TOL_XY_M, DEFAULT_TOL_THETA_RAD
    if d.get("goal_tolerance") is not None:
        tw = f"{where}.goal_tolerance"
        tol = get_mapping(d["goal_tolerance"], source, tw)
        check_keys(tol, TOLERANCE_KEYS, source, tw)
        if "xy_m" in tol:
            tol_xy = positive(tol["xy_m"], source, f"{tw}.xy_m")
        if "theta_deg" in tol:
            tol_th = min(ANY_HEADING_RAD, math.radians(positive(tol["theta_deg"], source, f"{tw}.theta_deg")))
        ask = tol.get("any_heading")
        if ask is not None:
            if not isinstance(ask, bool):
                raise InputError(source, f"{tw}.any_heading must be true or false, got {describe(ask)}")
            if "theta_deg" in tol and ask != any_heading(tol_th):
                raise InputError(source, f"{tw}: any_heading {str(ask).lower()} contradicts theta_deg "
                                         f"{tol['theta_deg']} (leave one out)")
            if ask:
                tol_th = ANY_HEADING_RAD
    name = d.get("name", default_name)
    if not isinstance(name, str):
        raise InputError(source, f"{where}.name must be text, got {describe(name)}")
    return Scenario(start=start, goal=goal, goal_tol_xy_m=tol_xy, goal_tol_theta_rad=tol_th, name=name)


def scenario_to_dict(s: Scenario, degrees: bool = False) -> Mapping[str, Any]:
    """Plain-data view of a scenario (radians, or degrees as in map files)."""
    conv = math.degrees if degrees else float
    key = "theta_deg" if degrees else "theta_rad"
    out: dict[str, Any] = {
        "name": s.name,
        "start": [s.start[0], s.start[1], conv(s.start[2])],
        "goal": [s.goal[0], s.goal[1], conv(s.goal[2])],
        "goal_tolerance": {"xy_m": s.goal_tol_xy_m, key: conv(s.goal_tol_theta_rad),
                           "any_heading": any_heading(s.goal_tol_theta_rad)},
    }
    extra = {k: (list(v) if isinstance(v, tuple) else v) for k, v in s.extra.items()}
    if extra:
        out["extra"] = extra
    return out
