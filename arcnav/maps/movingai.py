"""Moving AI Lab grid benchmarks: ``.map`` grids and ``.scen`` scenario files.

``.map``::

    type octile
    height H
    width W
    map
    <H rows of W characters>

``@ O T W`` are blocked (out of bounds, trees, water), ``. G S`` free (ground,
swamp). Cells have no physical size: the user gives ``resolution_m``. Text
row 0 is the top row; cell ``(col, row)`` of the file has its centre at
``((col + 0.5) res, (H - row - 0.5) res)`` in the world, i.e. the map's
lower-left corner is the world origin. The resolution must be in [0.001, 100] m per cell, the
grid at most 25 M cells and the map within 1e6 m of the origin (:mod:`arcnav.maps.model`): both
are checked from the header, before the grid is read.

``.scen`` (``version 1``): one query per line, tab-separated: bucket, map
name, map width, map height, start col, start row, goal col, goal row,
optimal 8-connected length (cells). Each becomes a :class:`Scenario` from
the start cell's centre to the goal cell's centre, both headings pointing
from start to goal (any heading accepted at the goal), named
``"b<bucket>-<index>"``; ``extra`` keeps the cells and the optimal length
(cells and metres).
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from arcnav.errors import InputError
from arcnav.fields import check_resolution, read_text
from arcnav.goal_tolerance import ANY_HEADING_RAD, DEFAULT_TOL_XY_M
from arcnav.maps import raster
from arcnav.maps.model import Map, Scenario, check_grid
from arcnav.se2 import wrap_angle

__all__ = ["read_movingai_map", "load_scenarios", "parse_scenarios", "BLOCKED", "FREE"]

BLOCKED = "@OTW"
FREE = ".GS"
_LUT = np.full(256, 2, dtype=np.uint8)  # 0 free, 1 blocked, 2 invalid
for _ch in BLOCKED:
    _LUT[ord(_ch)] = 1
for _ch in FREE:
    _LUT[ord(_ch)] = 0
_LUT.setflags(write=False)


def _header_int(value: str, key: str, source: str, line_no: int) -> int:
    try:
        n = int(value)
    except ValueError:
        raise InputError(source, f"line {line_no}: '{key}' must be a whole number, got '{value}'") from None
    if n <= 0:
        raise InputError(source, f"line {line_no}: '{key}' must be positive, got {n}")
    return n


def _check_resolution(resolution_m: Any, source: str) -> float:
    if resolution_m is None:
        raise InputError(source, "a Moving AI map has no cell size: give --resolution M (metres per cell)")
    res = check_resolution(resolution_m, source)
    assert res is not None
    return res


def read_movingai_map(path: str | Path, resolution_m: float | None, attach_scenarios: bool = True) -> Map:
    """Read a Moving AI ``.map`` file.

    Parameters
    ----------
    path : the ``.map`` file
    resolution_m : float
        Metres per cell (required: the format has none).
    attach_scenarios : bool
        Attach the scenarios of a sibling ``<name>.map.scen`` (or
        ``<name>.scen``) file if there is one.
    """
    source = str(path)
    p = Path(path)
    text = read_text(p, source)
    res = _check_resolution(resolution_m, source)
    lines = text.splitlines()
    header: dict[str, str] = {}
    header_line: dict[str, int] = {}
    i = 0
    while i < len(lines):
        line = lines[i].strip()
        i += 1
        if not line:
            continue
        if line.lower() == "map":
            break
        key, _, value = line.partition(" ")
        key = key.lower()
        if key not in ("type", "height", "width"):
            raise InputError(source, f"line {i}: expected a 'type', 'height', 'width' or 'map' line, got '{line[:30]}'")
        if key in header:
            raise InputError(source, f"line {i}: '{key}' given twice")
        header[key] = value.strip()
        header_line[key] = i
    else:
        raise InputError(source, "no 'map' line: not a Moving AI .map file (it starts 'type octile', 'height', 'width', 'map')")
    for key in ("type", "height", "width"):
        if key not in header:
            raise InputError(source, f"header has no '{key}' line")
    h = _header_int(header["height"], "height", source, header_line["height"])
    w = _header_int(header["width"], "width", source, header_line["width"])
    check_grid(source, (h, w), res, (0.0, 0.0))
    rows = lines[i:]
    while rows and not rows[-1].strip():
        rows.pop()
    if len(rows) < h:
        raise InputError(source, f"truncated grid: header says height {h}, found {len(rows)} rows")
    if len(rows) > h:
        raise InputError(source, f"grid has {len(rows)} rows, header says height {h}")
    rows = [r.rstrip("\r") for r in rows]
    for k, row in enumerate(rows):
        if len(row) != w:
            raise InputError(source, f"line {i + k + 1}: row {k} has {len(row)} cells, header says width {w}")
    try:
        data = np.frombuffer("".join(rows).encode("ascii"), dtype=np.uint8).reshape(h, w)
    except UnicodeEncodeError as exc:
        raise InputError(source, f"grid holds a non-ASCII character at offset {exc.start}") from None
    cls = _LUT[data]
    bad = np.argwhere(cls == 2)
    if bad.size:
        r, c = bad[0]
        raise InputError(
            source, f"line {i + r + 1}: unknown cell '{chr(data[r, c])}' at column {c} (blocked: {BLOCKED}, free: {FREE})"
        )
    occupied = (cls == 1)[::-1]  # text row 0 is the top row
    unknown = np.zeros_like(occupied)
    obstacles = raster.cells_to_geometry(occupied, (0.0, 0.0), res)
    meta: dict[str, Any] = {"type": header["type"], "resolution_from": "--resolution"}
    m = Map(source, "movingai", res, (0.0, 0.0), occupied, unknown, obstacles, (), meta)
    if attach_scenarios:
        for cand in (p.with_name(p.name + ".scen"), p.with_suffix(".scen")):
            if cand.is_file():
                try:
                    scen = load_scenarios(cand, m)
                except InputError as exc:
                    raise InputError(exc.source, f"{exc.message} (the scenarios of {source})") from None
                meta["scenario_file"] = str(cand)
                return Map(source, "movingai", res, (0.0, 0.0), occupied, unknown, obstacles, scen, meta)
    return m


def load_scenarios(scen_path: str | Path, map_: Map) -> tuple[Scenario, ...]:
    """Read a ``.scen`` file as scenarios on ``map_`` (a Moving AI map already read)."""
    source = str(scen_path)
    return parse_scenarios(read_text(Path(scen_path), source), map_, source)


def parse_scenarios(text: str, map_: Map, source: str) -> tuple[Scenario, ...]:
    """Parse ``.scen`` text; every line is checked against the map's size."""
    h, w = map_.shape
    res = map_.resolution_m
    x0, y0 = map_.origin_xy_m
    out: list[Scenario] = []
    lines = text.splitlines()
    start = 0
    first = lines[0].strip().lower() if lines else ""
    if first.startswith("version"):
        version = first.split()[1:] or ["?"]
        if version[0] not in ("1", "1.0"):
            raise InputError(source, f"line 1: unsupported scenario version '{version[0]}' (expected 1)")
        start = 1
    for n, line in enumerate(lines[start:], start=start + 1):
        if not line.strip():
            continue
        fields = line.rstrip("\r").split("\t") if "\t" in line else line.split()
        fields = [f.strip() for f in fields]
        if len(fields) != 9:
            raise InputError(source, f"line {n}: expected 9 tab-separated fields, got {len(fields)}")
        try:
            bucket = int(fields[0])
            mw, mh, sx, sy, gx, gy = (int(v) for v in fields[2:8])
            opt = float(fields[8])
        except ValueError:
            raise InputError(source, f"line {n}: bucket, sizes and cells must be whole numbers, the length a number") from None
        if (mw, mh) != (w, h):
            raise InputError(source, f"line {n}: scenario is for a {mw} x {mh} map, the map is {w} x {h}")
        for what, cx, cy in (("start", sx, sy), ("goal", gx, gy)):
            if not (0 <= cx < w and 0 <= cy < h):
                raise InputError(source, f"line {n}: {what} cell ({cx}, {cy}) is outside the {w} x {h} map")
        if not (math.isfinite(opt) and opt >= 0):
            raise InputError(source, f"line {n}: optimal length must be a non-negative number, got {fields[8]}")
        sxy = (x0 + (sx + 0.5) * res, y0 + (h - sy - 0.5) * res)
        gxy = (x0 + (gx + 0.5) * res, y0 + (h - gy - 0.5) * res)
        heading = wrap_angle(math.atan2(gxy[1] - sxy[1], gxy[0] - sxy[0])) if (sx, sy) != (gx, gy) else 0.0
        index = len(out)
        out.append(
            Scenario(
                start=(sxy[0], sxy[1], heading),
                goal=(gxy[0], gxy[1], heading),
                goal_tol_xy_m=DEFAULT_TOL_XY_M,
                goal_tol_theta_rad=ANY_HEADING_RAD,  # a .scen goal is a cell: its heading is made up
                name=f"b{bucket}-{index}",
                extra={
                    "bucket": bucket,
                    "index": index,
                    "map": fields[1],
                    "start_cell": (sx, sy),
                    "goal_cell": (gx, gy),
                    "optimal_length_cells": opt,
                    "optimal_length_m": opt * res,
                },
            )
        )
    if not out:
        raise InputError(source, "holds no scenarios")
    return tuple(out)
