"""One entry point for every map file arcnav reads: :func:`load_map`.

Which reader runs:

* ``.map`` -> Moving AI grid (needs ``resolution_m``); a sibling
  ``NAME.map.scen`` is attached as the map's scenarios.
* ``.geojson`` / ``.json`` -> GeoJSON polygons in metres (a ``.json`` with
  ``"format": "arcnav.map"`` is the arcnav format written as JSON).
* ``.yaml`` / ``.yml`` -> ``format: arcnav.map`` -> the arcnav format; a
  document with an ``image`` key -> ROS map_server.
* Anything else is recognised by its content (``type ...`` header: Moving AI;
  ``{``: GeoJSON; otherwise YAML as above).
* ``.scen``, ``.pgm``, ``.png`` ... are refused with a message saying which
  file to give instead.
"""
from __future__ import annotations

import logging
from pathlib import Path

import shapely

from arcnav.errors import InputError
from arcnav.fields import check_resolution, describe, load_json, load_yaml, read_text
from arcnav.maps.arcnav_yaml import FORMAT, read_arcnav_map
from arcnav.maps.geojson import read_geojson_map
from arcnav.maps.model import Map
from arcnav.maps.movingai import load_scenarios, read_movingai_map
from arcnav.maps.ros import read_ros_map
from arcnav.maps.validate import validate_pose, validate_scenario

__all__ = ["load_map", "load_scenarios", "validate_scenario", "validate_pose", "FORMATS"]

log = logging.getLogger(__name__)

FORMATS = ("ros", "movingai", "geojson", "arcnav")
IMAGE_SUFFIXES = (".pgm", ".png", ".bmp", ".jpg", ".jpeg", ".gif", ".tif", ".tiff", ".ppm", ".pbm")


def _yaml_map(path: Path, source: str, text: str, resolution_m: float | None, unknown_is_free: bool) -> Map:
    doc = load_yaml(text, source)
    if not isinstance(doc, dict):
        raise InputError(source, f"a map YAML must be a mapping at the top level, got {describe(doc)}")
    if "format" in doc:
        if doc["format"] != FORMAT:
            raise InputError(source, f"'format' must be '{FORMAT}', got {describe(doc['format'])}")
        return read_arcnav_map(path, resolution_m, doc=doc)
    if "image" in doc:
        if resolution_m is not None:
            log.warning("%s: a ROS map carries its own resolution; --resolution ignored", source)
        return read_ros_map(path, unknown_is_free, doc=doc)
    raise InputError(
        source, f"not a map: neither 'format: {FORMAT}' (arcnav map) nor 'image:' (ROS map_server YAML) is present"
    )


def load_map(path: str | Path, resolution_m: float | None = None, unknown_is_free: bool = False) -> Map:
    """Read any supported map file into a :class:`Map`.

    Parameters
    ----------
    path : the map file (as the user named it; messages repeat it)
    resolution_m : float, optional
        Metres per cell: required for Moving AI maps, the raster resolution
        for vector maps (overrides the file's), ignored (with a warning) for
        ROS maps, which carry their own.
    unknown_is_free : bool
        ROS maps: treat unknown cells as free instead of blocked.

    Raises
    ------
    InputError
        With a one-line message naming the file for every way it can be wrong.
    """
    source = str(path)
    try:
        return _load(Path(path), source, check_resolution(resolution_m, source), unknown_is_free)
    except InputError:
        raise
    except (ValueError, TypeError, KeyError, IndexError, OverflowError, MemoryError, RecursionError,
            shapely.errors.GEOSException) as exc:  # a malformed file the checks above did not foresee
        log.debug("unexpected error reading %s", source, exc_info=True)
        raise InputError(source, f"cannot be read as a map ({type(exc).__name__}: {exc})") from None


def _load(p: Path, source: str, res: float | None, unknown_is_free: bool) -> Map:
    suffix = p.suffix.lower()
    if suffix == ".scen":
        raise InputError(source, "a .scen file holds scenarios, not a map: give its .map (NAME.map.scen is read with NAME.map)")
    if suffix in IMAGE_SUFFIXES:
        raise InputError(source, "is an image: give the ROS map_server YAML that describes it (image, resolution, origin, ...)")
    if suffix == ".map":
        return read_movingai_map(p, res)
    text = read_text(p, source)
    if suffix in (".geojson", ".json"):
        doc = load_json(text, source)
        if suffix == ".json" and isinstance(doc, dict) and doc.get("format") == FORMAT:
            return read_arcnav_map(p, res, doc=doc)  # the arcnav format written as JSON
        return read_geojson_map(p, res, doc=doc)
    if suffix in (".yaml", ".yml"):
        return _yaml_map(p, source, text, res, unknown_is_free)
    head = text.lstrip()[:64].lower()
    if head.startswith("type ") or head.startswith("height ") or head.startswith("width "):
        return read_movingai_map(p, res)
    if head.startswith("{"):
        doc = load_json(text, source)
        if isinstance(doc, dict) and doc.get("format") == FORMAT:
            return read_arcnav_map(p, res, doc=doc)
        return read_geojson_map(p, res, doc=doc)
    return _yaml_map(p, source, text, res, unknown_is_free)
