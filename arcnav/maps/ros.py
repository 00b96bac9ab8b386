"""ROS map_server maps: a YAML file plus an image (PGM, PNG, ...).

Read as Nav2's ``nav2_map_server`` (``map_io.cpp``) reads them, then turned
into a boolean raster as Nav2's static costmap layer does with its defaults
(``lethal_cost_threshold: 100``, ``trinary_costmap: true``,
``track_unknown_space: true``):

* ``shade`` = mean of the pixel's R, G, B in [0, 1] (grey images: the grey
  value); in ``trinary`` mode an alpha channel is averaged in as a fourth
  channel (255 = opaque), as map_server does.
* ``occ = shade`` if ``negate`` else ``1 - shade``.
* ``trinary``: ``occ > occupied_thresh`` -> occupied (100);
  ``occ < free_thresh`` -> free (0); else unknown (-1).
* ``scale``: a pixel that is not fully opaque -> unknown; otherwise as
  trinary, with the values between the thresholds mapped to 0..100
  (``rint((occ - free) / (occupied - free) * 100)``).
* ``raw``: the value ``round(255 * shade)`` (``negate`` ignored); 0..100 is an
  occupancy percentage, anything above is unknown.
* Boolean: a cell is occupied when its value is 100 and unknown when it is
  -1 (unknown counts as occupied unless ``unknown_is_free``); partial values
  1..99 (``scale``/``raw``) are free, as for that costmap layer; how many
  there are is recorded in ``meta["partial_cells"]``.

Image row 0 is the top row; the raster is flipped so that row 0 is the bottom
one, and cell ``(row, col)`` of the file's grid has its lower-left corner at
``origin + (col res, row res)``.

A non-zero origin yaw (the grid frame rotated about the lower-left pixel) is
supported: the obstacle geometry is the grid's cell boxes rotated into the
world frame, and the raster is re-made, axis-aligned in the world frame, as
the conservative rasterisation of that geometry; cells of the new raster not
entirely inside the rotated image are outside the map (occupied and
unknown). ``meta["origin_yaw_rad"]`` records the yaw and
``meta["image_shape"]`` the file's own grid size.

Limits (:mod:`arcnav.maps.model`): ``resolution`` in [0.001, 100] m per cell, the origin's x and
y within +/-1e6 m and its yaw within +/-4 pi rad, at most 25 M pixels (and 25 M cells after a
yawed grid is resampled), the whole map within +/-1e6 m.
"""
from __future__ import annotations

import logging
import math
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray

from arcnav.errors import InputError
from arcnav.fields import describe, get_mapping, load_yaml, number, number_list, read_text, resolution
from arcnav.maps import raster
from arcnav.maps.model import MAX_COORDINATE_M, MAX_GRID_CELLS, Map, check_extent, check_grid

__all__ = ["read_ros_map", "occupancy_values", "grid_map", "ROS_KEYS"]

log = logging.getLogger(__name__)

ROS_KEYS = ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh", "mode")
MODES = ("trinary", "scale", "raw")
#: Largest image accepted (pixels): the raster limit of every map (Pillow's own decompression-bomb guard is larger).
MAX_PIXELS = MAX_GRID_CELLS
#: Largest |origin yaw| (rad): two turns; a larger number is degrees or a typo.
MAX_ORIGIN_YAW_RAD = 4.0 * math.pi


def _image_channels(path: Path, source: str) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
    """``(rgb_mean_or_grey, alpha)`` in [0, 1], shape (H, W), image row 0 at the top.

    For a 1-channel image the grey value; for colour images the mean of R, G,
    B. ``alpha`` is None when the image has no alpha channel.
    """
    from PIL import Image, UnidentifiedImageError  # noqa: PLC0415

    where = f"image '{path}'"
    try:
        exists, is_dir, is_file = path.exists(), path.is_dir(), path.is_file()
    except (OSError, ValueError) as exc:
        raise InputError(source, f"{where} (from 'image') is not a usable path ({exc})") from None
    if not exists:
        raise InputError(source, f"{where} (from 'image') does not exist")
    if is_dir:
        raise InputError(source, f"{where} (from 'image') is a directory")
    if not is_file:
        raise InputError(source, f"{where} (from 'image') is not a regular file")
    try:
        with Image.open(path) as im:
            w, h = im.size
            if w * h > MAX_PIXELS:
                raise InputError(source, f"{where} has {w} x {h} pixels, more than {MAX_PIXELS}")
            if w == 0 or h == 0:
                raise InputError(source, f"{where} has no pixels")
            im.load()
            mode = im.mode
            if mode in ("I;16", "I;16L", "I;16B", "I;16N", "I"):
                grey = np.asarray(im, dtype=np.float64) / 65535.0
                return np.clip(grey, 0.0, 1.0), None
            if mode == "F":
                raise InputError(source, f"{where} is a floating-point image; map_server reads 8/16-bit images")
            has_alpha = mode in ("LA", "La", "PA", "RGBA", "RGBa") or "transparency" in im.info
            if mode in ("1", "L") and not has_alpha:
                return np.asarray(im.convert("L"), dtype=np.float64) / 255.0, None
            arr = np.asarray(im.convert("RGBA" if has_alpha else "RGB"), dtype=np.float64) / 255.0
    except InputError:
        raise
    except (UnidentifiedImageError, Image.DecompressionBombError) as exc:
        raise InputError(source, f"{where} is not an image Pillow can read ({type(exc).__name__})") from None
    except (OSError, ValueError, SyntaxError, EOFError, MemoryError) as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise InputError(source, f"{where} cannot be decoded: {msg}") from None
    mean = arr[..., :3].mean(axis=-1)
    return mean, (arr[..., 3] if has_alpha else None)


def occupancy_values(
    shade: NDArray[np.float64],
    alpha: NDArray[np.float64] | None,
    mode: str,
    negate: bool,
    occupied_thresh: float,
    free_thresh: float,
) -> NDArray[np.int8]:
    """map_server's OccupancyGrid values (-1 unknown, 0..100) for an image.

    Parameters
    ----------
    shade : ndarray, shape (H, W)
        Mean of R, G, B (or grey) in [0, 1].
    alpha : ndarray (H, W) or None
        Alpha in [0, 1] (1 = opaque), None if the image has none.
    mode : {"trinary", "scale", "raw"}

    Returns
    -------
    ndarray of int8, shape (H, W), in the image's own row order.
    """
    if mode == "raw":
        value = np.floor(shade * 255.0 + 0.5)  # std::round: halves away from zero
        return np.where(value <= 100, value, -1).astype(np.int8)
    if mode == "trinary" and alpha is not None:
        # map_server averages alpha in as a fourth channel in trinary mode.
        shade = (3.0 * shade + alpha) / 4.0
    occ = shade if negate else 1.0 - shade
    out = np.full(shade.shape, -1, dtype=np.int8)
    if mode == "trinary":
        out[occ < free_thresh] = 0
        out[occupied_thresh < occ] = 100
        return out
    # scale
    mid = np.rint((occ - free_thresh) / (occupied_thresh - free_thresh) * 100.0)
    out = np.clip(mid, 0, 100).astype(np.int8)
    out[occ < free_thresh] = 0
    out[occupied_thresh < occ] = 100
    if alpha is not None:
        out[alpha < 1.0] = -1
    return out


def _parse(doc: Any, source: str) -> dict[str, Any]:
    doc = get_mapping(doc, source, "a ROS map YAML")
    missing = [k for k in ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh") if k not in doc]
    if missing:
        raise InputError(source, f"missing required field '{missing[0]}' (a ROS map YAML needs {', '.join(ROS_KEYS[:6])})")
    image = doc["image"]
    if not isinstance(image, str) or not image.strip():
        raise InputError(source, f"'image' must be a file name, got {describe(image)}")
    res = resolution(doc["resolution"], source, "'resolution'")
    origin = number_list(doc["origin"], 3, source, "'origin'")
    for k, name in ((0, "x"), (1, "y")):
        number(origin[k], source, f"'origin' {name}", lo=-MAX_COORDINATE_M, hi=MAX_COORDINATE_M)
    number(origin[2], source, "'origin' yaw (radians)", lo=-MAX_ORIGIN_YAW_RAD, hi=MAX_ORIGIN_YAW_RAD)
    negate = doc["negate"]
    if negate not in (0, 1) or isinstance(negate, float):  # True/False compare equal to 1/0
        raise InputError(source, f"'negate' must be 0 or 1 (or true/false), got {describe(negate)}")
    occ_t = number(doc["occupied_thresh"], source, "'occupied_thresh'")
    free_t = number(doc["free_thresh"], source, "'free_thresh'")
    for name, v in (("occupied_thresh", occ_t), ("free_thresh", free_t)):
        if not 0.0 <= v <= 1.0:
            raise InputError(source, f"'{name}' must be in [0, 1], got {v}")
    if not free_t < occ_t:
        raise InputError(source, f"'free_thresh' ({free_t}) must be smaller than 'occupied_thresh' ({occ_t})")
    mode = doc.get("mode", "trinary")
    if mode is None:
        mode = "trinary"
    if not isinstance(mode, str) or mode not in MODES:
        raise InputError(source, f"'mode' must be one of {', '.join(MODES)}, got {describe(mode)}")
    return {
        "image": image.strip(),
        "resolution": res,
        "origin": origin,
        "negate": bool(negate),
        "occupied_thresh": occ_t,
        "free_thresh": free_t,
        "mode": mode,
    }


def read_ros_map(path: str | Path, unknown_is_free: bool = False, doc: Any = None) -> Map:
    """Read a ROS map_server YAML and its image into a :class:`Map`.

    Parameters
    ----------
    path : path of the YAML file
    unknown_is_free : bool
        Treat unknown cells as free (default: blocked).
    doc : already-parsed YAML document, optional (saves reading twice)

    Raises
    ------
    InputError
        For any problem with the YAML or the image (message names the file).
    """
    source = str(path)
    yaml_path = Path(path)
    if doc is None:
        doc = load_yaml(read_text(yaml_path, source), source)
    p = _parse(doc, source)
    img_path = Path(p["image"]).expanduser()
    if not img_path.is_absolute():
        img_path = yaml_path.parent / img_path
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Pillow's palette / size warnings: the limits are checked here
        shade, alpha = _image_channels(img_path, source)
    values = occupancy_values(shade, alpha, p["mode"], p["negate"], p["occupied_thresh"], p["free_thresh"])
    values = values[::-1]  # image top row first -> row 0 at the bottom
    meta: dict[str, Any] = {
        "image": str(img_path),
        "mode": p["mode"],
        "negate": p["negate"],
        "occupied_thresh": p["occupied_thresh"],
        "free_thresh": p["free_thresh"],
    }
    return grid_map(values, p["resolution"], p["origin"], source, unknown_is_free, meta)


def grid_map(
    values: NDArray[np.integer],
    resolution_m: float,
    origin: tuple[float, float, float] | list[float],
    source: str,
    unknown_is_free: bool = False,
    meta: dict[str, Any] | None = None,
    occupied_threshold: int = 100,
) -> Map:
    """A :class:`Map` from OccupancyGrid values, by the rules of the module doc.

    ``values`` ``(H, W)`` are map_server's values (-1 unknown, 0..100), **row 0 at the
    bottom** (as an ``nav_msgs/OccupancyGrid`` stores them); ``origin`` the pose
    ``(x, y, yaw)`` of the lower-left corner of cell ``(0, 0)``. A cell is occupied
    when its value is at least ``occupied_threshold`` (100: Nav2's
    ``lethal_cost_threshold``), unknown when it is -1 (blocked unless
    ``unknown_is_free``). :func:`read_ros_map` ends here; so does the ROS
    bridge's OccupancyGrid reader (``arcnav.ros``).
    """
    values = np.asarray(values)
    res = resolution(float(resolution_m), source, "the resolution")
    ox, oy, yaw = (float(v) for v in origin)
    if values.ndim != 2:
        raise InputError(source, f"the grid must be 2-D, got shape {values.shape}")
    check_grid(source, values.shape, res, (ox, oy))
    unknown = values == -1
    occupied = values >= int(occupied_threshold)
    if not unknown_is_free:
        occupied = occupied | unknown
    h, w = values.shape
    meta = dict(meta or {})
    meta.update({
        "origin_yaw_rad": float(yaw),
        "image_shape": (h, w),
        "unknown_is_free": bool(unknown_is_free),
        "occupied_known_cells": int((values >= int(occupied_threshold)).sum()),
        "unknown_cells": int(unknown.sum()),
        "partial_cells": int(((values > 0) & (values < int(occupied_threshold))).sum()),
    })
    if abs(math.remainder(yaw, 2 * math.pi)) < 1e-12:
        obstacles = raster.cells_to_geometry(occupied, (ox, oy), res)
        return Map(source, "ros", res, (ox, oy), occupied, unknown, obstacles, (), meta)
    return _rotated(source, res, (ox, oy, yaw), occupied, unknown, meta)


def _rotated(
    source: str,
    res: float,
    origin: tuple[float, float, float],
    occupied: NDArray[np.bool_],
    unknown: NDArray[np.bool_],
    meta: dict[str, Any],
) -> Map:
    """Resample a yawed grid into an axis-aligned world raster (see module doc)."""
    ox, oy, yaw = origin
    c, s = math.cos(yaw), math.sin(yaw)
    T = [c, -s, s, c, ox, oy]  # grid frame -> world
    h, w = occupied.shape
    obs_w = shapely.affinity.affine_transform(raster.cells_to_geometry(occupied, (0.0, 0.0), res), T)
    unk_w = shapely.affinity.affine_transform(raster.cells_to_geometry(unknown, (0.0, 0.0), res), T)
    rect_w = shapely.affinity.affine_transform(shapely.box(0.0, 0.0, w * res, h * res), T)
    xmin, ymin, xmax, ymax = rect_w.bounds
    check_extent(source, (xmin, ymin, xmax, ymax), "the rotated map")
    x0, y0 = math.floor(xmin / res + 1e-9) * res, math.floor(ymin / res + 1e-9) * res
    shape = (raster.grid_shape(ymax - y0, res), raster.grid_shape(xmax - x0, res))
    check_grid(source, shape, res, (x0, y0))
    frame = shapely.box(x0, y0, x0 + shape[1] * res, y0 + shape[0] * res)
    outside = frame.difference(rect_w)
    out_cells = raster.rasterize(outside, (x0, y0), res, shape)
    occ_world = raster.rasterize(obs_w, (x0, y0), res, shape) | out_cells
    unk_world = raster.rasterize(unk_w, (x0, y0), res, shape) | out_cells
    obstacles = raster.as_multipolygon(shapely.union_all([obs_w, outside]))
    meta = dict(meta, resampled_to_world=True)
    log.info("%s: origin yaw %.4f rad: raster resampled into the world frame", source, yaw)
    return Map(source, "ros", res, (x0, y0), occ_world, unk_world, obstacles, (), meta)
