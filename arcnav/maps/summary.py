"""What ``arcnav map info`` reports about a :class:`Map`, as plain JSON-ready data."""
from __future__ import annotations

import math
from typing import Any

import numpy as np
import shapely

from arcnav.goal_tolerance import any_heading
from arcnav.maps.model import Map, Scenario
from arcnav.maps.validate import scenario_to_dict

__all__ = ["map_summary", "summary_lines", "json_safe"]


def json_safe(value: Any) -> Any:
    """Tuples -> lists, numpy scalars -> Python, mappings -> dicts (recursively)."""
    if isinstance(value, dict) or hasattr(value, "items"):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def map_summary(m: Map) -> dict[str, Any]:
    """Everything ``map info --json`` prints (metres, radians)."""
    h, w = m.shape
    parts = shapely.get_parts(m.obstacles)
    return json_safe(
        {
            "map": m.source,
            "format": m.format,
            "size_cells": [w, h],
            "resolution_m": m.resolution_m,
            "origin_xy_m": list(m.origin_xy_m),
            "bounds_m": list(m.bounds),
            "occupied_fraction": m.occupied_fraction,
            "unknown_fraction": float(m.unknown.mean()) if m.unknown.size else 0.0,
            "obstacle_count": int(parts.size),
            "obstacle_area_m2": float(m.obstacles.area),
            "scenario_count": len(m.scenarios),
            "scenario": scenario_to_dict(m.scenario) if m.scenario is not None else None,
            "meta": dict(m.meta),
        }
    )


def _pose(p: tuple[float, float, float]) -> str:
    return f"({p[0]:.2f}, {p[1]:.2f}, {math.degrees(p[2]):.1f} deg)"


def _scenario_text(s: Scenario) -> str:
    tol = "any heading" if any_heading(s.goal_tol_theta_rad) else f"{math.degrees(s.goal_tol_theta_rad):.0f} deg"
    name = f"'{s.name}' " if s.name else ""
    return f"{name}start {_pose(s.start)} -> goal {_pose(s.goal)}, tolerance {s.goal_tol_xy_m:g} m / {tol}"


def summary_lines(m: Map) -> list[tuple[str, str]]:
    """``(label, text)`` rows of the plain ``map info`` table."""
    h, w = m.shape
    xmin, ymin, xmax, ymax = m.bounds
    parts = shapely.get_parts(m.obstacles)
    name = m.meta.get("name")
    rows = [
        ("map", m.source),
        ("format", m.format + (f" ({name})" if name else "")),
        ("size", f"{w} x {h} cells"),
        ("resolution", f"{m.resolution_m:g} m/cell"),
        ("bounds", f"x [{xmin:g}, {xmax:g}] m, y [{ymin:g}, {ymax:g}] m ({xmax - xmin:g} x {ymax - ymin:g} m)"),
        (
            "occupied",
            f"{100 * m.occupied_fraction:.2f} % of cells"
            + (f" (unknown {100 * float(m.unknown.mean()):.2f} %, counted as "
               f"{'free' if m.meta.get('unknown_is_free') else 'blocked'})" if m.unknown.any() else ""),
        ),
        ("obstacles", f"{parts.size} polygon{'s' if parts.size != 1 else ''}, {m.obstacles.area:.2f} m2"),
    ]
    if m.format == "ros":
        rows.append(("ros", f"mode {m.meta['mode']}, negate {int(m.meta['negate'])}, thresholds "
                            f"free < {m.meta['free_thresh']:g} < unknown < {m.meta['occupied_thresh']:g} < occupied"
                            + (f", origin yaw {m.meta['origin_yaw_rad']:g} rad (resampled)"
                               if m.meta.get("resampled_to_world") else "")))
    if not m.scenarios:
        rows.append(("scenario", "none"))
    elif len(m.scenarios) == 1:
        rows.append(("scenario", _scenario_text(m.scenarios[0])))
    else:
        src = m.meta.get("scenario_file")
        rows.append(("scenarios", f"{len(m.scenarios)}" + (f" from {src}" if src else "")
                     + f"; first: {_scenario_text(m.scenarios[0])}"))
    return rows
