"""GeoJSON obstacle maps in a local metric frame (metres, x east, y north).

Accepted: a FeatureCollection, a Feature, or a bare geometry, whose
geometries are Polygon, MultiPolygon or GeometryCollections of them
(features with a null geometry are skipped; points and lines are rejected:
they have no area to avoid). Polygons must be valid (no self-intersection).
Every linear ring is closed, as RFC 7946 (sec. 3.1.6) has it: at least four
positions, the last equal to the first; an open ring is an error naming the
feature (its index in ``features``) and the ring. Coordinates are within
+/-1e6 m (:mod:`arcnav.maps.model`).

Extent: the top-level ``bbox`` member (``[xmin, ymin, xmax, ymax]``, or the
6-number 3-D form) if present, else the obstacles' bounds grown by 10 % of the
larger side (at least 1 m) on every side. Raster resolution: ``resolution_m``
given by the caller (``--resolution``), else a top-level ``resolution_m``
member, else 0.05 m. An optional top-level ``scenario`` member has the same
form as in arcnav map files (degrees).

RFC 7946 GeoJSON is longitude/latitude; a file that declares a geographic
``crs`` (``EPSG:4326``, ``CRS84``) is rejected: project it to metres first.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import shapely

from arcnav.errors import InputError
from arcnav.fields import describe, get_mapping, load_json, number, read_text
from arcnav.maps.arcnav_yaml import build_vector_map, parse_bounds, vector_resolution
from arcnav.maps.model import MAX_COORDINATE_M, Map
from arcnav.maps.validate import scenario_from_dict

__all__ = ["read_geojson_map"]

GEOMETRY_TYPES = ("Polygon", "MultiPolygon", "GeometryCollection", "Point", "MultiPoint", "LineString", "MultiLineString")


def _position(p: Any, source: str, where: str) -> tuple[float, float]:
    if not isinstance(p, list) or len(p) < 2:
        raise InputError(source, f"{where} must be a position [x, y], got {describe(p)}")
    lim = MAX_COORDINATE_M
    return (number(p[0], source, f"{where}[0]", lo=-lim, hi=lim), number(p[1], source, f"{where}[1]", lo=-lim, hi=lim))


def _ring(r: Any, source: str, where: str) -> list[tuple[float, float]]:
    """A linear ring (RFC 7946 sec. 3.1.6: >= 4 positions, the last equal to the first), without its closing position."""
    if not isinstance(r, list):
        raise InputError(source, f"{where} must be a list of positions, got {describe(r)}")
    pts = [_position(p, source, f"{where}[{i}]") for i, p in enumerate(r)]
    if len(pts) < 4:
        raise InputError(source, f"{where} is a linear ring of {len(pts)} position(s); RFC 7946 asks for at least 4, "
                                 "the last equal to the first")
    if pts[0] != pts[-1]:
        raise InputError(source, f"{where} is not closed: its last position {list(pts[-1])} differs from its first "
                                 f"{list(pts[0])} (RFC 7946: a linear ring ends where it starts)")
    return pts[:-1]


def _polygon(coords: Any, source: str, where: str) -> shapely.Polygon:
    if not isinstance(coords, list) or not coords:
        raise InputError(source, f"{where}.coordinates must be a non-empty list of rings, got {describe(coords)}")
    rings = [_ring(r, source, f"{where}.coordinates[{i}]") for i, r in enumerate(coords)]
    g = shapely.Polygon(rings[0], rings[1:])
    if not g.is_valid:
        raise InputError(source, f"{where} is not a valid polygon ({shapely.is_valid_reason(g)})")
    if not g.area > 0:
        raise InputError(source, f"{where} has zero area")
    return g


def _geometry(g: Any, source: str, where: str, depth: int = 0) -> list[shapely.Polygon]:
    g = get_mapping(g, source, where)
    kind = g.get("type")
    if kind not in GEOMETRY_TYPES:
        raise InputError(source, f"{where}: 'type' must be a GeoJSON geometry type, got {describe(kind)}")
    if kind == "Polygon":
        return [_polygon(g.get("coordinates"), source, where)]
    if kind == "MultiPolygon":
        coords = g.get("coordinates")
        if not isinstance(coords, list):
            raise InputError(source, f"{where}.coordinates must be a list of polygons, got {describe(coords)}")
        return [_polygon(c, source, f"{where}.coordinates[{i}]") for i, c in enumerate(coords)]
    if kind == "GeometryCollection":
        if depth > 8:
            raise InputError(source, f"{where}: geometry collections nested too deep")
        geoms = g.get("geometries")
        if not isinstance(geoms, list):
            raise InputError(source, f"{where}.geometries must be a list, got {describe(geoms)}")
        out: list[shapely.Polygon] = []
        for i, sub in enumerate(geoms):
            out.extend(_geometry(sub, source, f"{where}.geometries[{i}]", depth + 1))
        return out
    raise InputError(source, f"{where}: {kind} has no area; arcnav reads Polygon and MultiPolygon obstacles")


def _check_crs(d: Any, source: str) -> None:
    crs = d.get("crs")
    if crs is None:
        return
    text = str(crs).upper()
    if "4326" in text or "CRS84" in text or "WGS" in text:
        raise InputError(source, "declares a geographic crs (longitude/latitude); arcnav needs metres in a local frame")


def read_geojson_map(path: str | Path, resolution_m: float | None = None, doc: Any = None) -> Map:
    """Read a GeoJSON file of obstacle polygons (metres) into a :class:`Map`."""
    source = str(path)
    if doc is None:
        doc = load_json(read_text(Path(path), source), source)
    d = get_mapping(doc, source, "a GeoJSON document")
    kind = d.get("type")
    _check_crs(d, source)
    polys: list[shapely.Polygon] = []
    if kind == "FeatureCollection":
        feats = d.get("features")
        if not isinstance(feats, list):
            raise InputError(source, f"'features' must be a list, got {describe(feats)}")
    elif kind == "Feature":
        feats = [d]
    elif kind in GEOMETRY_TYPES:
        feats = [{"type": "Feature", "geometry": d}]
    else:
        raise InputError(source, f"'type' must be FeatureCollection, Feature or a geometry type, got {describe(kind)}")
    for i, f in enumerate(feats):
        where = f"features[{i}]" if kind == "FeatureCollection" else "feature"
        f = get_mapping(f, source, where)
        if f.get("type") != "Feature":
            raise InputError(source, f"{where}: 'type' must be 'Feature', got {describe(f.get('type'))}")
        if "geometry" not in f:
            raise InputError(source, f"{where}: missing 'geometry'")
        if f["geometry"] is None:
            continue
        polys.extend(_geometry(f["geometry"], source, f"{where}.geometry"))
    if d.get("bbox") is not None:
        bb = d["bbox"]
        if isinstance(bb, list) and len(bb) == 6:
            bb = [bb[0], bb[1], bb[3], bb[4]]
        bounds = parse_bounds(bb, source, "'bbox'")
    elif polys:
        xmin, ymin, xmax, ymax = shapely.MultiPolygon(polys).bounds
        margin = max(1.0, 0.1 * max(xmax - xmin, ymax - ymin))
        bounds = (xmin - margin, ymin - margin, xmax + margin, ymax + margin)
    else:
        raise InputError(source, "no polygons and no 'bbox': the map's extent is unknown")
    res = vector_resolution(resolution_m, d, source)
    scenarios = []
    if d.get("scenario") is not None:
        scenarios.append(scenario_from_dict(d["scenario"], source, "scenario"))
    meta = {"features": len(feats), "bbox_given": d.get("bbox") is not None}
    return build_vector_map(source, "geojson", bounds, res, polys, scenarios, meta)
