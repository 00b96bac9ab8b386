"""The search's conservative check (arcnav.collision.search): disc covers cover, the check is conservative against FCL and shapely."""
from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from planning_fixtures import grid_map, small_library
from shapely.geometry import Point, Polygon

from arcnav import se2
from arcnav.collision.search import DistanceField, disc_cover
from arcnav.planning.problem import PlannerOptions, PlanningContext
from arcnav.primitives.control import Control, Direction
from arcnav.primitives.interpolation import cycle_track
from arcnav.primitives.library import Primitive


def cluttered(seed: int = 0):
    rng = np.random.default_rng(seed)
    occ = rng.random((60, 90)) < 0.004
    occ[20:40, 40:43] = True
    return grid_map(occ, 0.1)


@pytest.fixture(scope="module")
def ctx():
    return PlanningContext(cluttered(), small_library(), PlannerOptions())


def test_disc_cover_covers_polygon():
    rng = np.random.default_rng(1)
    poly = Polygon([(0, 0), (1.2, 0.1), (1.0, 0.5), (0.3, 0.35), (0.1, 0.9)])
    c, r = disc_cover(poly, 0.1)
    pts = rng.uniform(-0.1, 1.3, size=(4000, 2))
    inside = shapely.contains_xy(poly, pts[:, 0], pts[:, 1])
    d = np.hypot(pts[inside, None, 0] - c[None, :, 0], pts[inside, None, 1] - c[None, :, 1])
    assert np.all((d <= r[None, :] + 1e-12).any(axis=1))
    # and the discs reach at most spacing * sqrt(2) beyond the polygon
    grown = poly.buffer(0.1 * math.sqrt(2) + 1e-6, quad_segs=32)
    for ci, ri in zip(c, r, strict=True):
        assert grown.covers(Point(ci).buffer(ri * (1 - 1e-3), quad_segs=8))


def test_distance_field_is_a_lower_bound():
    m = cluttered(2)
    df = DistanceField.from_map(m)
    rng = np.random.default_rng(2)
    pts = rng.uniform([0, 0], [9, 6], size=(500, 2))
    lb = df.lower_bound(pts)
    xmin, ymin, xmax, ymax = m.bounds
    blocked = shapely.union(m.obstacles, shapely.box(xmin, ymin, xmax, ymax).buffer(5.0, join_style="mitre")
                            .difference(shapely.box(xmin, ymin, xmax, ymax)))
    true = shapely.distance(blocked, shapely.points(pts))
    inside = shapely.contains_xy(m.obstacles, pts[:, 0], pts[:, 1])
    true[inside] = 0.0
    assert np.all(lb <= true + 1e-9)
    assert np.median(true - lb) < 0.2  # and not uselessly loose


def test_search_check_never_reports_a_colliding_cycle_free(ctx):
    rng = np.random.default_rng(3)
    xmin, ymin, xmax, ymax = ctx.map.bounds
    n_free = 0
    for _ in range(250):
        pose = np.array([rng.uniform(xmin, xmax), rng.uniform(ymin, ymax), rng.uniform(-math.pi, math.pi)])
        free = ctx.cycles.batch.check_all(pose)
        both = ctx.cycles.batch.check(np.repeat(pose[None], len(free), axis=0), np.arange(len(free)))
        assert np.array_equal(free, both)
        for k in np.flatnonzero(free):
            n_free += 1
            assert not ctx.exact.collides(ctx.cycles.footprints[k], pose)
    assert n_free > 50  # the test exercised free cycles


def test_check_each_is_check_with_one_pose_per_footprint(ctx):
    rng = np.random.default_rng(5)
    xmin, ymin, xmax, ymax = ctx.map.bounds
    n = ctx.cycles.batch.n
    agree_free = 0
    for _ in range(200):
        # poses around the map, some outside it
        P = np.column_stack([rng.uniform(xmin - 1, xmax + 1, n), rng.uniform(ymin - 1, ymax + 1, n),
                             rng.uniform(-math.pi, math.pi, n)])
        each = ctx.cycles.batch.check_each(P)
        ref = ctx.cycles.batch.check(P, np.arange(n))
        ref &= (P[:, 0] >= xmin) & (P[:, 0] < xmax) & (P[:, 1] >= ymin) & (P[:, 1] < ymax)
        assert np.array_equal(each, ref)
        agree_free += int(each.sum())
    assert agree_free > 50


def test_footprints_contain_the_body_rectangle(ctx):
    lib = ctx.lib
    L, W = lib.body_length_m, lib.body_width_m
    rect = np.array([[L / 2, W / 2], [-L / 2, W / 2], [-L / 2, -W / 2], [L / 2, -W / 2]])
    for p, fp in zip(ctx.successors.primitives, ctx.cycles.footprints, strict=True):
        for pose in p.poses:
            assert fp.buffer(1e-7).covers(Polygon(se2.apply(pose, rect)))


@pytest.mark.parametrize("a3", [0.4, 2.5, 7.3, -13.6, 19.2])
@pytest.mark.parametrize("direction", ["forward", "backward"])
def test_continuous_a3_footprint_contains_its_swept_body(ctx, a3, direction):
    from arcnav.collision.footprint import footprint_from_library

    fp = ctx.cycles.footprint(Control(a3, 0.0, Direction(direction)))
    track, _ = cycle_track(ctx.lib, a3, 0.0, direction)
    true = footprint_from_library(ctx.lib, Primitive.from_displacement("x", a3, 0.0, direction, track), 0.02)
    assert fp.buffer(1e-6).covers(true)


def test_check_cycle_agrees_with_exact_for_continuous_a3(ctx):
    rng = np.random.default_rng(4)
    xmin, ymin, xmax, ymax = ctx.map.bounds
    hits = 0
    for _ in range(150):
        pose = np.array([rng.uniform(xmin, xmax), rng.uniform(ymin, ymax), rng.uniform(-math.pi, math.pi)])
        a3 = float(rng.uniform(-20, 20))
        c = Control(a3, 0.0, Direction.FORWARD)
        if ctx.cycles.check(pose, c):
            hits += 1
            assert not ctx.exact.collides(ctx.cycles.footprint(c), pose)
    assert hits > 10
