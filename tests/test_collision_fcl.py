"""FclWorld against shapely on synthetic worlds: containment both ways, holes, distances, footprints."""
from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from shapely import affinity

from arcnav.collision import FclWorld, StrTreeChecker, cycle_footprints
from arcnav.maps.model import Map
from arcnav.maps.raster import rasterize
from arcnav.primitives.analytic import analytic_library


def vector_map(polys, bounds=(0.0, 0.0, 10.0, 8.0), res=0.05):
    geom = shapely.union_all(polys) if polys else shapely.MultiPolygon()
    x0, y0, x1, y1 = bounds
    shape = (int(round((y1 - y0) / res)), int(round((x1 - x0) / res)))
    occ = rasterize(geom, (x0, y0), res, shape) if polys else np.zeros(shape, dtype=bool)
    return Map(source="synthetic", format="arcnav", resolution_m=res, origin_xy_m=(x0, y0), occupied=occ,
               unknown=np.zeros_like(occ), obstacles=geom)


def place(poly, pose):
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return affinity.affine_transform(poly, [c, -s, s, c, pose[0], pose[1]])


@pytest.fixture(scope="module")
def world():
    ring = shapely.box(6, 1, 9.5, 4.5).difference(shapely.box(7, 2, 8.5, 3.5))  # a room with a free hole inside
    polys = [
        shapely.box(1, 1, 2, 2),                                   # axis-aligned box -> fcl.Box
        shapely.Polygon([(3, 5), (5, 5.5), (4, 7)]),               # triangle -> mesh
        ring,                                                      # polygon with a hole -> mesh
        shapely.Point(2, 6).buffer(0.6),                            # round -> mesh
        shapely.box(3, 1, 5, 3),                                   # large box
    ]
    m = vector_map(polys)
    return m, FclWorld(m), shapely.union_all(polys)


BODY = shapely.Polygon([(0.4, 0.1), (-0.4, 0.15), (-0.4, -0.15), (0.4, -0.1), (0.5, 0.0)])


@pytest.mark.parametrize("pose,expect", [
    ((0.6, 5.0, 0.0), False),        # free space
    ((1.5, 1.5, 0.3), True),          # body inside nothing, crossing the box
    ((4.0, 2.0, 0.0), True),          # body entirely inside the large box (no outline crossing)
    ((7.75, 2.75, 0.5), False),       # inside the room's hole: free
    ((6.5, 1.5, 0.0), True),          # in the room's wall
    ((9.8, 7.0, 0.0), True),          # crosses the map edge
    ((12.0, 5.0, 0.0), True),         # outside the map
])
def test_collides_known_cases(world, pose, expect):
    m, fw, obstacles = world
    assert fw.collides(BODY, pose) is expect


def test_obstacle_inside_the_body_collides():
    m = vector_map([shapely.box(5, 4, 5.05, 4.05)])
    fw = FclWorld(m)
    big = shapely.box(-1, -1, 1, 1)
    assert fw.collides(big, (5.0, 4.0, 0.2))
    assert not fw.collides(big, (2.0, 4.0, 0.2))


def test_random_poses_agree_with_shapely_and_distances_match(world):
    m, fw, obstacles = world
    x0, y0, x1, y1 = m.bounds
    blocked = shapely.union_all([obstacles, shapely.box(x0 - 20, y0 - 20, x1 + 20, y1 + 20).difference(shapely.box(x0, y0, x1, y1))])
    rng = np.random.default_rng(0)
    K = 1500
    P = np.stack([rng.uniform(x0 - 0.5, x1 + 0.5, K), rng.uniform(y0 - 0.5, y1 + 0.5, K), rng.uniform(-np.pi, np.pi, K)], 1)
    geoms = np.array([place(BODY, p) for p in P])
    truth = shapely.intersects(geoms, blocked)
    got = fw.collides_many(BODY, P)
    d_true = shapely.distance(geoms, blocked)
    disagree = got != truth
    # Only touching contacts may go either way.
    assert np.all(d_true[disagree] < 1e-9)
    assert truth.sum() > 300 and (~truth).sum() > 300
    for k in np.flatnonzero(~truth)[:150]:
        assert fw.min_distance_m(BODY, P[k]) == pytest.approx(d_true[k], abs=1e-6)
    for k in np.flatnonzero(truth)[:20]:
        assert fw.min_distance_m(BODY, P[k]) == 0.0
    st = StrTreeChecker(m, [BODY])
    np.testing.assert_array_equal(st.check(P, 0), ~truth)


def test_raster_only_map_uses_cell_boxes():
    occ = np.zeros((40, 60), dtype=bool)
    occ[10:20, 30:33] = True
    m = Map(source="synthetic", format="ros", resolution_m=0.1, origin_xy_m=(0.0, 0.0), occupied=occ,
            unknown=np.zeros_like(occ), obstacles=shapely.MultiPolygon())
    fw = FclWorld(m)
    assert fw.n_boxes >= 10 + 4
    assert fw.collides(BODY, (3.1, 1.5, 0.0))
    assert not fw.collides(BODY, (1.0, 1.5, 0.0))


def test_footprints_in_fcl_match_strtree_on_library(world):
    m, fw, obstacles = world
    lib = analytic_library(a3_deg=[-20.0, 0.0, 20.0])
    fps = cycle_footprints(lib)
    st = StrTreeChecker(m, fps)
    rng = np.random.default_rng(7)
    K = 600
    x0, y0, x1, y1 = m.bounds
    P = np.stack([rng.uniform(x0, x1, K), rng.uniform(y0, y1, K), rng.uniform(-np.pi, np.pi, K)], 1)
    idx = rng.integers(0, len(fps), K)
    s_free = st.check(P, idx)
    polys = list(fps.values())
    f_free = np.array([not fw.collides(polys[i], p) for p, i in zip(P, idx, strict=True)])
    np.testing.assert_array_equal(s_free, f_free)


def test_invalid_and_nested_obstacle_geometry_is_handled():
    bowtie = shapely.Polygon([(1, 1), (3, 3), (3, 1), (1, 3)])  # self-intersecting
    overlapping = shapely.MultiPolygon([shapely.box(5, 5, 7, 7), shapely.box(6, 6, 8, 8)])  # invalid multipolygon
    geom = shapely.GeometryCollection([bowtie, overlapping, shapely.Point(0, 0)])
    occ = np.zeros((160, 200), dtype=bool)
    m = Map(source="synthetic", format="geojson", resolution_m=0.05, origin_xy_m=(0.0, 0.0), occupied=occ,
            unknown=occ, obstacles=geom)
    fw = FclWorld(m)
    st = StrTreeChecker(m, [BODY])
    for pose, expect in [((1.5, 2.0, 0.0), True), ((2.6, 1.5, 0.0), True), ((2.0, 1.0, 0.0), False),
                         ((7.5, 7.5, 0.3), True), ((5.0, 2.0, 0.0), False)]:
        assert fw.collides(BODY, pose) is expect
        assert bool(st.check([pose], 0)[0]) is (not expect)


def test_bodies_are_kept_per_geometry_and_bounded(world):
    _, world, _ = world
    # a caller that builds the same polygon for every query (the start/goal check did, per request) shares
    # one body, and one that builds new ones forever does not grow the world (arcnav serve leaked 5 KB a request)
    from arcnav.collision import fcl_world

    a, b = shapely.box(-0.3, -0.1, 0.3, 0.1), shapely.box(-0.3, -0.1, 0.3, 0.1)
    assert a is not b and world.body(a) is world.body(b)
    for i in range(3 * fcl_world._MAX_BODIES):
        world.collides(shapely.box(0.0, 0.0, 0.1 + 0.001 * i, 0.1), (1.5, 0.5, 0.0))
    assert len(world._bodies) <= fcl_world._MAX_BODIES and len(world._keys) <= fcl_world._MAX_BODIES
