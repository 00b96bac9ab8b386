"""Exact collision checks and clearance with python-fcl.

What "exact" means here. The world is 2-D; FCL is 3-D. Every 2-D shape
becomes a prism that spans the same height band ``z in [-1, 1]``, so two
prisms meet exactly when their 2-D shapes meet:

* an axis-aligned rectangular obstacle is a solid ``fcl.Box``;
* any other obstacle polygon (holes allowed) is a triangle mesh
  (``fcl.BVHModel``) of its vertical walls plus its interior triangulated
  (constrained Delaunay) at ``z = 0``;
* the body (a footprint or an instantaneous body polygon) is a mesh of its
  walls plus its interior at ``z = 0.5``.

Mesh-mesh tests in FCL only look at surfaces, hence the interiors: if the
outlines cross, the walls meet; if the body lies inside an obstacle, its walls
cross the obstacle's interior at ``z = 0``; if an obstacle lies inside the
body, its walls cross the body's interior at ``z = 0.5``. Distances between
separate prisms are distances between walls, i.e. the 2-D distance. So the
check is exact for the polygons given (up to floating point and touching
contacts, which may go either way); how well the polygons describe the robot
is the footprint module's business (:mod:`arcnav.collision.footprint`).

Out of the map is blocked: four boxes surround the map's bounds.
"""
from __future__ import annotations

import logging
import math
import threading
from collections import OrderedDict
from typing import Any

import fcl
import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import Polygon

from arcnav import se2
from arcnav.collision.footprint import max_radius_m
from arcnav.maps.model import Map
from arcnav.se2 import PoseLike
from arcnav.signals import deferred

__all__ = ["FclBody", "FclWorld", "polygon_mesh", "polygon_parts"]

log = logging.getLogger(__name__)

_Z_HALF = 1.0
_OBSTACLE_SOUP_Z = 0.0
_BODY_SOUP_Z = 0.5
_MAX_BODIES = 64   # bodies a world keeps (FclWorld.body)


def _triangles(poly: Polygon) -> NDArray[np.float64]:
    """Constrained Delaunay triangles of a polygon (holes respected), ``(T, 3, 2)``."""
    tris = shapely.get_parts(shapely.constrained_delaunay_triangles(poly))
    if tris.size == 0:
        return np.zeros((0, 3, 2))
    coords = shapely.get_coordinates(tris).reshape(-1, 4, 2)[:, :3]
    return coords


def polygon_parts(geom: Any) -> list[Polygon]:
    """The non-empty polygons of ``geom`` (any nesting), each made valid first."""
    if geom is None or shapely.is_empty(geom):
        return []
    out: list[Polygon] = []
    for part in shapely.get_parts(geom):
        kind = shapely.get_type_id(part)
        if kind in (6, 7):
            out.extend(polygon_parts(part))
        elif kind == 3 and not part.is_empty:
            if part.is_valid:
                out.append(part)
            else:
                out.extend(p for p in polygon_parts(shapely.make_valid(part)) if p.area > 0)
    return out


def polygon_mesh(poly: Polygon, soup_z: float) -> fcl.BVHModel:
    """A prism mesh of ``poly``: walls over ``z in [-1, 1]`` plus its interior at ``soup_z``."""
    tris = _triangles(poly)
    verts = [np.concatenate([tris.reshape(-1, 2), np.full((tris.shape[0] * 3, 1), soup_z)], axis=1)]
    faces = [np.arange(tris.shape[0] * 3).reshape(-1, 3)]
    n = verts[0].shape[0]
    for ring in [poly.exterior, *poly.interiors]:
        c = np.asarray(ring.coords)[:, :2]
        a, b = c[:-1], c[1:]
        e = a.shape[0]
        quad = np.stack([
            np.c_[a, np.full(e, -_Z_HALF)], np.c_[b, np.full(e, -_Z_HALF)],
            np.c_[b, np.full(e, _Z_HALF)], np.c_[a, np.full(e, _Z_HALF)],
        ], axis=1).reshape(-1, 3)
        k = n + 4 * np.arange(e)[:, None]
        faces.append(np.concatenate([k + np.array([0, 1, 2]), k + np.array([0, 2, 3])]))
        verts.append(quad)
        n += quad.shape[0]
    v = np.concatenate(verts)
    f = np.concatenate(faces).astype(np.int64)
    m = fcl.BVHModel()
    m.beginModel(v.shape[0], f.shape[0])
    m.addSubModel(v, f)
    m.endModel()
    return m


def _transform(pose: PoseLike) -> fcl.Transform:
    th = float(pose[2])
    c, s = math.cos(th), math.sin(th)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return fcl.Transform(R, np.array([float(pose[0]), float(pose[1]), 0.0]))


class FclBody:
    """A body polygon (its own frame) as one FCL collision object.

    Build once, place many times (:meth:`FclWorld.collides` moves it).
    """

    def __init__(self, polygon: Polygon) -> None:
        if polygon.geom_type != "Polygon" or polygon.is_empty:
            raise ValueError(f"FclBody needs a non-empty Polygon, got {polygon.geom_type}")
        self.polygon = polygon
        self.radius_m = max_radius_m(polygon)
        self.object = fcl.CollisionObject(polygon_mesh(polygon, _BODY_SOUP_Z), _transform((0.0, 0.0, 0.0)))

    def place(self, pose: PoseLike) -> fcl.CollisionObject:
        self.object.setTransform(_transform(pose))
        return self.object


class FclWorld:
    """The obstacle world of a :class:`Map` in FCL, plus the map boundary.

    Parameters
    ----------
    map_ : Map
    obstacles : shapely geometry, optional
        Obstacle polygons in world metres (default ``map_.obstacles``; when
        that is empty but cells are occupied, the occupied cells are merged
        into boxes).
    boundary : bool
        Block the outside of the map (default True).
    """

    def __init__(self, map_: Map, obstacles: Any = None, boundary: bool = True) -> None:
        self.map = map_
        geom = map_.obstacles if obstacles is None else obstacles
        polys = polygon_parts(geom)
        if not polys and obstacles is None and np.any(map_.occupied):
            polys = list(_cell_boxes(map_))
        self.n_boxes = 0
        self.n_meshes = 0
        objs: list[fcl.CollisionObject] = []
        for p in polys:
            objs.append(self._obstacle_object(p))
        if boundary:
            xmin, ymin, xmax, ymax = map_.bounds
            t = max(xmax - xmin, ymax - ymin) + 1.0
            for b in (shapely.box(xmin - t, ymin - t, xmin, ymax + t), shapely.box(xmax, ymin - t, xmax + t, ymax + t),
                      shapely.box(xmin, ymin - t, xmax, ymin), shapely.box(xmin, ymax, xmax, ymax + t)):
                objs.append(self._obstacle_object(b))
        self._objects = objs  # keep the geometries alive
        self.manager = fcl.DynamicAABBTreeCollisionManager()
        if objs:
            self.manager.registerObjects(objs)
        self.manager.setup()
        # the bodies of the polygons asked about, by geometry (WKB): a caller that builds the same polygon per
        # query shares one body; at most _MAX_BODIES are kept (least recently used first out), so a caller
        # that builds new ones forever does not grow this (arcnav serve: 5 KB per request before)
        self._bodies: OrderedDict[bytes, FclBody] = OrderedDict()
        self._keys: OrderedDict[int, tuple[Polygon, bytes]] = OrderedDict()   # id -> (the polygon, its WKB)
        self._bodies_lock = threading.Lock()
        log.debug("FclWorld: %d boxes, %d meshes", self.n_boxes, self.n_meshes)

    def _obstacle_object(self, p: Polygon) -> fcl.CollisionObject:
        x0, y0, x1, y1 = p.bounds
        if not p.interiors and len(p.exterior.coords) <= 5 and abs(p.area - (x1 - x0) * (y1 - y0)) <= 1e-12 * max(1.0, p.area):
            self.n_boxes += 1
            return fcl.CollisionObject(fcl.Box(x1 - x0, y1 - y0, 2.0 * _Z_HALF),
                                       fcl.Transform(np.array([(x0 + x1) / 2.0, (y0 + y1) / 2.0, 0.0])))
        self.n_meshes += 1
        return fcl.CollisionObject(polygon_mesh(p, _OBSTACLE_SOUP_Z), _transform((0.0, 0.0, 0.0)))

    # -- bodies -----------------------------------------------------------------
    def body(self, shape: Polygon | FclBody) -> FclBody:
        """The :class:`FclBody` of a polygon (cached per geometry, a bounded number of them)."""
        if isinstance(shape, FclBody):
            return shape
        with self._bodies_lock:   # a world may serve threads (arcnav serve --socket)
            known = self._keys.get(id(shape))   # the same polygon object again: its key without re-encoding it
            if known is not None and known[0] is shape:
                key = known[1]
            else:
                key = shape.wkb
                self._keys[id(shape)] = (shape, key)
                while len(self._keys) > _MAX_BODIES:
                    self._keys.popitem(last=False)
            hit = self._bodies.get(key)
            if hit is not None:
                self._bodies.move_to_end(key)
                return hit
        b = FclBody(shape)
        with self._bodies_lock:
            self._bodies[key] = b
            while len(self._bodies) > _MAX_BODIES:
                self._bodies.popitem(last=False)
        return b

    # -- queries ------------------------------------------------------------------
    def collides(self, shape: Polygon | FclBody, pose: PoseLike) -> bool:
        """Whether ``shape`` (its own frame) placed at world ``pose`` meets an obstacle or the outside."""
        obj = self.body(shape).place(pose)
        data = fcl.CollisionData()
        with deferred():   # python-fcl calls back into Python: no signal may land in the callback
            self.manager.collide(obj, data, fcl.defaultCollisionCallback)
        return bool(data.result.is_collision)

    def collides_many(self, shape: Polygon | FclBody, poses: Any) -> NDArray[np.bool_]:
        """:meth:`collides` for each pose of ``(K, 3)`` (a Python loop: ~20-30 us per pose)."""
        b = self.body(shape)
        p = se2.as_poses(poses).reshape(-1, 3)
        out = np.empty(p.shape[0], dtype=bool)
        for k in range(p.shape[0]):
            obj = b.place(p[k])
            data = fcl.CollisionData()
            with deferred():
                self.manager.collide(obj, data, fcl.defaultCollisionCallback)
            out[k] = data.result.is_collision
        return out

    def min_distance_m(self, shape: Polygon | FclBody, pose: PoseLike) -> float:
        """Distance (m) from the placed shape to the nearest obstacle or the map edge (0 if touching)."""
        obj = self.body(shape).place(pose)
        data = fcl.DistanceData()
        with deferred():
            self.manager.distance(obj, data, fcl.defaultDistanceCallback)
        d = float(data.result.min_distance)
        if d <= 0.0 or self.collides(shape, pose):
            return 0.0
        return d


def _cell_boxes(map_: Map) -> list[Polygon]:
    """Occupied cells merged into row runs (boxes), world metres."""
    occ = np.asarray(map_.occupied)
    res = map_.resolution_m
    x0, y0 = map_.origin_xy_m
    padded = np.zeros((occ.shape[0], occ.shape[1] + 2), dtype=np.int8)
    padded[:, 1:-1] = occ
    d = np.diff(padded, axis=1)
    r, a = np.nonzero(d == 1)
    _, b = np.nonzero(d == -1)
    return list(shapely.box(x0 + a * res, y0 + r * res, x0 + b * res, y0 + (r + 1) * res))
