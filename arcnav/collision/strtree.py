"""An exact batched footprint check with a shapely STRtree.

Used as a second, independent oracle in tests and as a baseline in the
benchmark. The footprints are placed at the query poses with numpy (one
``shapely.polygons`` call per footprint), the obstacles sit in an
``STRtree`` and one bulk ``query(..., predicate="intersects")`` answers a
whole batch. Large obstacle polygons are cut into tiles first so that their
bounding boxes stay tight. Outside the map is blocked (a frame of four boxes
around the bounds).
"""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import Polygon

from arcnav import se2
from arcnav.collision.fcl_world import polygon_parts
from arcnav.maps.model import Map

__all__ = ["StrTreeChecker", "tile_geometry", "place_polygons"]


def tile_geometry(geom: Any, tile_m: float) -> NDArray[Any]:
    """Polygonal parts of ``geom`` cut by a square grid of ``tile_m`` (array of polygons)."""
    parts = polygon_parts(geom)
    out: list[Any] = []
    for p in parts:
        x0, y0, x1, y1 = p.bounds
        if max(x1 - x0, y1 - y0) <= tile_m:
            out.append(p)
            continue
        xs = np.arange(math.floor(x0 / tile_m), math.ceil(x1 / tile_m)) * tile_m
        ys = np.arange(math.floor(y0 / tile_m), math.ceil(y1 / tile_m)) * tile_m
        X, Y = np.meshgrid(xs, ys)
        tiles = shapely.box(X.ravel(), Y.ravel(), X.ravel() + tile_m, Y.ravel() + tile_m)
        pieces = shapely.intersection(p, tiles)
        out.extend(g for g in pieces if not g.is_empty and g.area > 0)
    return np.array(out, dtype=object)


def place_polygons(polygon: Polygon, poses: NDArray[np.float64]) -> NDArray[Any]:
    """``polygon`` (hole-free, its own frame) placed at each pose of ``(K, 3)``."""
    ring = np.asarray(polygon.exterior.coords)[:, :2]
    pts = se2.apply(poses[:, None, :], ring[None, :, :])
    return np.asarray(shapely.polygons(pts))


class StrTreeChecker:
    """Exact footprint-vs-obstacle check, batched through an STRtree.

    Parameters
    ----------
    map_ : Map
    footprints : mapping id -> Polygon, or sequence of Polygon
        Hole-free footprints (start body frame), indexed like
        :class:`~arcnav.collision.raster.RasterChecker`.
    obstacles : shapely geometry, optional
        Default ``map_.obstacles``.
    tile_m : float, optional
        Tile size for cutting large obstacles (default: the smallest
        footprint's diameter, at least 4 cells).
    """

    def __init__(self, map_: Map, footprints: Mapping[str, Polygon] | Sequence[Polygon], obstacles: Any = None,
                 tile_m: float | None = None) -> None:
        if isinstance(footprints, Mapping):
            self.ids = tuple(str(k) for k in footprints)
            self.footprints = tuple(footprints[k] for k in footprints)
        else:
            self.footprints = tuple(footprints)
            self.ids = tuple(str(i) for i in range(len(self.footprints)))
        self.map = map_
        geom = map_.obstacles if obstacles is None else obstacles
        if tile_m is None:
            diam = min(2.0 * math.sqrt(fp.area / math.pi) for fp in self.footprints)
            tile_m = max(4.0 * map_.resolution_m, diam)
        tiles = list(tile_geometry(geom, tile_m)) if geom is not None and not shapely.is_empty(geom) else []
        xmin, ymin, xmax, ymax = map_.bounds
        t = max(xmax - xmin, ymax - ymin) + 1.0
        tiles += [shapely.box(xmin - t, ymin - t, xmin, ymax + t), shapely.box(xmax, ymin - t, xmax + t, ymax + t),
                  shapely.box(xmin, ymin - t, xmax, ymin), shapely.box(xmin, ymax, xmax, ymax + t)]
        self.obstacles = np.array(tiles, dtype=object)
        self.tree = shapely.STRtree(self.obstacles)

    def check(self, poses: Any, prim_index: Any = 0) -> NDArray[np.bool_]:
        """Free (True) or colliding for each start pose ``(K, 3)`` with footprints ``prim_index``."""
        p = se2.as_poses(poses).reshape(-1, 3)
        prim = np.broadcast_to(np.asarray(prim_index, dtype=np.int64), (p.shape[0],))
        free = np.ones(p.shape[0], dtype=bool)
        for k in np.unique(prim):
            sel = np.flatnonzero(prim == k)
            geoms = place_polygons(self.footprints[int(k)], p[sel])
            hits = self.tree.query(geoms, predicate="intersects")[0]
            free[sel[hits]] = False
        return free

    def collides_geometry(self, geoms: Any) -> NDArray[np.bool_]:
        """Whether each world geometry meets an obstacle or the outside."""
        g = np.atleast_1d(np.asarray(geoms, dtype=object))
        out = np.zeros(g.shape[0], dtype=bool)
        out[self.tree.query(g, predicate="intersects")[0]] = True
        return out
