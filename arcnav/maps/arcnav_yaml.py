"""The project's own map format: a small YAML of vector obstacles and a scenario.

See ``docs/map-format.md`` for the full description. In short::

    format: arcnav.map
    version: 1
    name: wall-corner                 # optional
    description: ...                  # optional
    bounds: [xmin, ymin, xmax, ymax]  # metres
    resolution_m: 0.05                # raster for the fast checker (default 0.05)
    obstacles:
      polygons: [[[x, y], [x, y], [x, y], ...], ...]
      circles: [{centre: [x, y], radius_m: r}, ...]
      boxes: [{centre: [x, y], size: [length_m, width_m], yaw_deg: 0}, ...]
    scenario:                         # optional (or `scenarios:` a list of them)
      start: [x, y, theta_deg]
      goal: [x, y, theta_deg]
      goal_tolerance: {xy_m: 0.3, theta_deg: 30}

Circles become circumscribed 64-gons (the polygon contains the circle). The
obstacle geometry is the union of all obstacles, clipped to the bounds; the
raster is its conservative rasterisation (:func:`arcnav.maps.raster.rasterize`).
If the bounds are not a whole number of cells, the raster is one cell larger
and the strip beyond the declared bounds is an obstacle.

Limits (:mod:`arcnav.maps.model`): ``resolution_m`` (and ``--resolution``) in [0.001, 100] m per
cell, at most 25 M raster cells, the bounds and every coordinate within +/-1e6 m, radii and box
sides at most 2e6 m.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from shapely import affinity

from arcnav.errors import InputError
from arcnav.fields import (
    check_keys,
    check_resolution,
    describe,
    get_mapping,
    load_yaml,
    number,
    number_list,
    point,
    positive,
    read_text,
    resolution,
)
from arcnav.maps import raster
from arcnav.maps.model import MAX_COORDINATE_M, MAX_GRID_CELLS, Map, Scenario, check_grid
from arcnav.maps.validate import scenario_from_dict, validate_scenario

__all__ = ["read_arcnav_map", "FORMAT", "VERSION", "circle_polygon", "DEFAULT_RESOLUTION_M", "MAX_CELLS"]

FORMAT = "arcnav.map"
VERSION = 1
DEFAULT_RESOLUTION_M = 0.05
MAX_CELLS = MAX_GRID_CELLS  # the raster limit of every map format (arcnav.maps.model)
MAX_LENGTH_M = 2.0 * MAX_COORDINATE_M  # a radius or a box side: no longer than the widest map
CIRCLE_QUAD_SEGS = 16  # 64 vertices
TOP_KEYS = ("format", "version", "name", "description", "bounds", "resolution_m", "obstacles", "scenario", "scenarios")
OBSTACLE_KEYS = ("polygons", "circles", "boxes")
CIRCLE_KEYS = ("centre", "center", "radius_m")
BOX_KEYS = ("centre", "center", "size", "yaw_deg")


def circle_polygon(centre: tuple[float, float], radius_m: float, quad_segs: int = CIRCLE_QUAD_SEGS) -> shapely.Polygon:
    """A regular polygon circumscribing the circle (every edge is tangent to it or outside)."""
    n = 4 * quad_segs
    r_out = radius_m / math.cos(math.pi / n)
    return shapely.Point(centre).buffer(r_out, quad_segs=quad_segs)


def map_point(value: Any, source: str, where: str) -> tuple[float, float]:
    """An ``[x, y]`` point (metres) within +/- :data:`~arcnav.maps.model.MAX_COORDINATE_M`."""
    x, y = point(value, source, where)
    for v, name in ((x, "x"), (y, "y")):
        if not -MAX_COORDINATE_M <= v <= MAX_COORDINATE_M:
            raise InputError(source, f"{where}: {name} {v:g} m is beyond the +/-{MAX_COORDINATE_M:g} m of a local "
                                     "metric map")
    return (x, y)


def _length(value: Any, source: str, where: str) -> float:
    out = positive(value, source, where)
    if out > MAX_LENGTH_M:
        raise InputError(source, f"{where} must be at most {MAX_LENGTH_M:g} m, got {value!r}")
    return out


def _centre(d: Any, source: str, where: str) -> tuple[float, float]:
    if "centre" in d and "center" in d:
        raise InputError(source, f"{where}: give 'centre' or 'center', not both")
    key = "centre" if "centre" in d else "center"
    if key not in d:
        raise InputError(source, f"{where}: missing 'centre' ([x, y] in metres)")
    return map_point(d[key], source, f"{where}.{key}")


def _list(doc: Any, key: str, source: str) -> list[Any]:
    value = doc.get(key)
    if value is None:
        return []
    if not isinstance(value, list):
        raise InputError(source, f"obstacles.{key} must be a list, got {describe(value)}")
    return value


def _obstacles(doc: Any, source: str) -> list[Any]:
    if doc is None:
        return []
    d = get_mapping(doc, source, "obstacles")
    check_keys(d, OBSTACLE_KEYS, source, "obstacles")
    geoms: list[Any] = []
    for i, poly in enumerate(_list(d, "polygons", source)):
        where = f"obstacles.polygons[{i}]"
        if not isinstance(poly, list) or len(poly) < 3:
            raise InputError(source, f"{where} must be a list of at least 3 [x, y] points, got {describe(poly)}")
        pts = [map_point(p, source, f"{where}[{j}]") for j, p in enumerate(poly)]
        g = shapely.Polygon(pts)
        if not g.is_valid:
            reason = shapely.is_valid_reason(g)
            raise InputError(source, f"{where} is not a simple polygon ({reason})")
        if not g.area > 0:
            raise InputError(source, f"{where} has zero area")
        geoms.append(g)
    for i, c in enumerate(_list(d, "circles", source)):
        where = f"obstacles.circles[{i}]"
        c = get_mapping(c, source, where)
        check_keys(c, CIRCLE_KEYS, source, where)
        centre = _centre(c, source, where)
        if "radius_m" not in c:
            raise InputError(source, f"{where}: missing 'radius_m'")
        geoms.append(circle_polygon(centre, _length(c["radius_m"], source, f"{where}.radius_m")))
    for i, b in enumerate(_list(d, "boxes", source)):
        where = f"obstacles.boxes[{i}]"
        b = get_mapping(b, source, where)
        check_keys(b, BOX_KEYS, source, where)
        cx, cy = _centre(b, source, where)
        if "size" not in b:
            raise InputError(source, f"{where}: missing 'size' ([length_m, width_m])")
        sx, sy = number_list(b["size"], 2, source, f"{where}.size")
        if not (sx > 0 and sy > 0):
            raise InputError(source, f"{where}.size must be two positive lengths, got [{sx}, {sy}]")
        if max(sx, sy) > MAX_LENGTH_M:
            raise InputError(source, f"{where}.size must be at most {MAX_LENGTH_M:g} m a side, got [{sx:g}, {sy:g}]")
        yaw = number(b.get("yaw_deg", 0.0), source, f"{where}.yaw_deg")
        g = shapely.box(cx - sx / 2, cy - sy / 2, cx + sx / 2, cy + sy / 2)
        geoms.append(affinity.rotate(g, yaw, origin=(cx, cy)) if yaw else g)
    return geoms


def _scenarios(d: Any, source: str) -> list[Scenario]:
    if d.get("scenario") is not None and d.get("scenarios") is not None:
        raise InputError(source, "give 'scenario' or 'scenarios', not both")
    if d.get("scenario") is not None:
        return [scenario_from_dict(d["scenario"], source, "scenario", default_name=str(d.get("name", "")))]
    if d.get("scenarios") is None:
        return []
    items = d["scenarios"]
    if not isinstance(items, list) or not items:
        raise InputError(source, f"'scenarios' must be a non-empty list, got {describe(items)}")
    return [scenario_from_dict(s, source, f"scenarios[{i}]", default_name=str(i)) for i, s in enumerate(items)]


def vector_resolution(resolution_m: Any, doc: Mapping[str, Any], source: str) -> float:
    """Raster cell of a vector map: the flag, else the file's ``resolution_m``, else the default."""
    res = check_resolution(resolution_m, source)
    if res is not None:
        return res
    if doc.get("resolution_m") is not None:
        return resolution(doc["resolution_m"], source, "'resolution_m'")
    return DEFAULT_RESOLUTION_M


def build_vector_map(
    source: str,
    fmt: str,
    bounds: tuple[float, float, float, float],
    resolution_m: float,
    geoms: list[Any],
    scenarios: list[Scenario],
    meta: dict[str, Any],
) -> Map:
    """Union, clip and rasterise vector obstacles into a :class:`Map`; check the scenarios."""
    xmin, ymin, xmax, ymax = bounds
    res = float(resolution_m)
    shape = (raster.grid_shape(ymax - ymin, res), raster.grid_shape(xmax - xmin, res))
    check_grid(source, shape, res, (xmin, ymin))
    declared = shapely.box(xmin, ymin, xmax, ymax)
    frame = shapely.box(xmin, ymin, xmin + shape[1] * res, ymin + shape[0] * res)
    parts = [shapely.intersection(g, declared) for g in geoms]
    sliver = frame.difference(declared)
    if not sliver.is_empty:
        parts.append(sliver)
    obstacles = raster.as_multipolygon(shapely.union_all(parts)) if parts else shapely.MultiPolygon()
    occupied = raster.rasterize(obstacles, (xmin, ymin), res, shape)
    unknown = np.zeros(shape, dtype=bool)
    meta = dict(meta, declared_bounds=(xmin, ymin, xmax, ymax), obstacle_inputs=len(geoms))
    m = Map(source, fmt, res, (xmin, ymin), occupied, unknown, obstacles, tuple(scenarios), meta)
    for i, s in enumerate(m.scenarios):
        label = f"scenario '{s.name}'" if s.name else f"scenario {i}"
        try:
            validate_scenario(m, s.start, s.goal, source)
        except InputError as exc:
            raise InputError(source, f"{label}: {exc.message}") from None
    return m


def parse_bounds(value: Any, source: str, where: str = "'bounds'") -> tuple[float, float, float, float]:
    """``[xmin, ymin, xmax, ymax]`` with ``xmin < xmax`` and ``ymin < ymax``."""
    xmin, ymin, xmax, ymax = number_list(value, 4, source, f"{where} [xmin, ymin, xmax, ymax]")
    if not (xmin < xmax and ymin < ymax):
        raise InputError(source, f"{where} must have xmin < xmax and ymin < ymax, got {[xmin, ymin, xmax, ymax]}")
    if max(abs(xmin), abs(ymin), abs(xmax), abs(ymax)) > MAX_COORDINATE_M:
        raise InputError(source, f"{where} {[xmin, ymin, xmax, ymax]} reaches beyond the +/-{MAX_COORDINATE_M:g} m "
                                 "of a local metric map")
    return (xmin, ymin, xmax, ymax)


def read_arcnav_map(path: str | Path, resolution_m: float | None = None, doc: Any = None) -> Map:
    """Read an ``arcnav.map`` YAML file.

    Parameters
    ----------
    path : the YAML file
    resolution_m : float, optional
        Overrides the file's ``resolution_m`` (raster only; obstacles are exact).
    doc : already-parsed YAML document, optional
    """
    source = str(path)
    if doc is None:
        doc = load_yaml(read_text(Path(path), source), source)
    d = get_mapping(doc, source, "an arcnav map")
    if d.get("format") != FORMAT:
        raise InputError(source, f"'format' must be '{FORMAT}', got {describe(d.get('format'))}")
    check_keys(d, TOP_KEYS, source, "an arcnav map")
    version = d.get("version")
    if isinstance(version, bool) or not isinstance(version, int):
        raise InputError(source, f"'version' must be the whole number {VERSION}, got {describe(version)}")
    if version != VERSION:
        raise InputError(source, f"'version' {version} is not supported (this arcnav reads version {VERSION})")
    for key in ("name", "description"):
        if d.get(key) is not None and not isinstance(d[key], str):
            raise InputError(source, f"'{key}' must be text, got {describe(d[key])}")
    if "bounds" not in d:
        raise InputError(source, "missing required field 'bounds' ([xmin, ymin, xmax, ymax] in metres)")
    bounds = parse_bounds(d["bounds"], source)
    res = vector_resolution(resolution_m, d, source)
    geoms = _obstacles(d.get("obstacles"), source)
    scenarios = _scenarios(d, source)
    meta = {"name": d.get("name") or "", "description": " ".join(str(d.get("description") or "").split())}
    return build_vector_map(source, "arcnav", bounds, res, geoms, scenarios, meta)
