"""RasterChecker on synthetic maps: the construction's steps against shapely oracles."""
from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from shapely import affinity

from arcnav import se2
from arcnav.collision.footprint import cycle_footprints
from arcnav.collision.raster import RasterChecker, _rotate_runs_90, outer_buffer, scanline_runs, square_dilation_runs
from arcnav.maps.model import Map
from arcnav.maps.raster import cells_to_geometry, rasterize
from arcnav.primitives.analytic import analytic_library


def make_map(occupied, res=0.05, origin=(-1.0, -2.0)):
    occ = np.asarray(occupied, dtype=bool)
    return Map(source="synthetic", format="arcnav", resolution_m=res, origin_xy_m=origin, occupied=occ,
               unknown=np.zeros_like(occ), obstacles=cells_to_geometry(occ, origin, res))


def polygon_map(polys, shape=(120, 160), res=0.05, origin=(0.0, 0.0)):
    geom = shapely.union_all(polys)
    occ = rasterize(geom, origin, res, shape)
    return Map(source="synthetic", format="arcnav", resolution_m=res, origin_xy_m=origin, occupied=occ,
               unknown=np.zeros_like(occ), obstacles=geom)


@pytest.fixture(scope="module")
def lib():
    return analytic_library(a3_deg=[-20.0, -5.0, 0.0, 10.0, 20.0], body_length_m=0.8, body_width_m=0.2, step_m=0.2)


@pytest.fixture(scope="module")
def fps(lib):
    return cycle_footprints(lib, margin_m=0.01)


def world_fp(fp, pose):
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return affinity.affine_transform(fp, [c, -s, s, c, pose[0], pose[1]])


def cells_touched(map_, geom):
    """Oracle: the map cells whose closed squares meet ``geom`` (as a set of (row, col))."""
    res = map_.resolution_m
    x0, y0 = map_.origin_xy_m
    bx0, by0, bx1, by1 = geom.bounds
    cols = np.arange(math.floor((bx0 - x0) / res) - 1, math.floor((bx1 - x0) / res) + 2)
    rows = np.arange(math.floor((by0 - y0) / res) - 1, math.floor((by1 - y0) / res) + 2)
    C, R = np.meshgrid(cols, rows)
    C, R = C.ravel(), R.ravel()
    boxes = shapely.box(x0 + C * res, y0 + R * res, x0 + (C + 1) * res, y0 + (R + 1) * res)
    hit = shapely.intersects(boxes, geom)
    return set(zip(R[hit].tolist(), C[hit].tolist(), strict=True))


def test_scanline_runs_match_point_in_polygon():
    rng = np.random.default_rng(0)
    for _ in range(20):
        pts = rng.uniform(-1, 1, (12, 2))
        poly = shapely.concave_hull(shapely.multipoints(pts), ratio=0.3).buffer(0.05)
        if poly.geom_type != "Polygon":
            continue
        res = 0.037
        runs = scanline_runs(poly, res)
        got = {(int(r), int(c)) for r, a, b in runs for c in range(a, b + 1)}
        x0, y0, x1, y1 = poly.bounds
        C, R = np.meshgrid(np.arange(math.floor(x0 / res) - 1, math.ceil(x1 / res) + 2),
                           np.arange(math.floor(y0 / res) - 1, math.ceil(y1 / res) + 2))
        inside = shapely.contains_xy(poly, C.ravel() * res, R.ravel() * res)
        want = set(zip(R.ravel()[inside].tolist(), C.ravel()[inside].tolist(), strict=True))
        assert got == want


def test_outer_buffer_contains_the_exact_disc_buffer():
    poly = shapely.Polygon([(0, 0), (1, 0), (1.2, 0.7), (0.3, 0.4), (0, 1)])
    r = 0.2
    g = outer_buffer(poly, r, quad_segs=2)
    # Points exactly at distance r from the polygon, all around it.
    ring = poly.exterior
    d = np.linspace(0, ring.length, 400, endpoint=False)
    base = shapely.get_coordinates(shapely.line_interpolate_point(ring, d))
    ang = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    cand = (base[:, None, :] + r * np.stack([np.cos(ang), np.sin(ang)], -1)[None]).reshape(-1, 2)
    dist = shapely.distance(poly, shapely.points(cand))
    on_circle = cand[np.abs(dist - r) < 1e-9]
    assert on_circle.shape[0] > 100
    assert np.all(shapely.covers(g, shapely.points(on_circle)))
    assert not poly.buffer(r, quad_segs=2).covers(shapely.MultiPoint(on_circle))  # the naive buffer would not


def test_square_dilation_runs_match_box_intersection_and_rotate_exactly():
    rng = np.random.default_rng(10)
    for _ in range(15):
        pts = rng.uniform(-1, 1, (10, 2))
        poly = shapely.concave_hull(shapely.multipoints(pts), ratio=0.2)
        if poly.geom_type != "Polygon" or poly.area < 0.05:
            continue
        res = 0.06
        runs = square_dilation_runs(poly, res, res)
        got = {(int(r), int(c)) for r, a, b in runs for c in range(a, b + 1)}
        x0, y0, x1, y1 = poly.bounds
        C, R = np.meshgrid(np.arange(math.floor(x0 / res) - 3, math.ceil(x1 / res) + 4),
                           np.arange(math.floor(y0 / res) - 3, math.ceil(y1 / res) + 4))
        C, R = C.ravel(), R.ravel()
        hit = shapely.intersects(shapely.box((C - 1) * res, (R - 1) * res, (C + 1) * res, (R + 1) * res), poly)
        assert got == set(zip(R[hit].tolist(), C[hit].tolist(), strict=True))
        turned = square_dilation_runs(affinity.rotate(poly, 90, origin=(0, 0)), res, res)
        np.testing.assert_array_equal(_rotate_runs_90(runs), turned)


@pytest.mark.parametrize("n_bins", [10, 72])
def test_covered_cells_contain_every_touched_cell_incl_bin_edges(lib, fps, n_bins):
    m = make_map(np.zeros((200, 200), dtype=bool))
    rc = RasterChecker(m, fps, n_heading_bins=n_bins)
    rng = np.random.default_rng(1)
    res = m.resolution_m
    width = 2 * math.pi / n_bins
    x0, y0 = m.origin_xy_m
    checked = 0
    n_trials = 30 if n_bins == 10 else 24
    for trial in range(n_trials):
        p = int(rng.integers(len(fps)))
        b = int(rng.integers(n_bins))
        edge = -math.pi + b * width
        thetas = [edge, edge + 1e-12, edge + width - 1e-12, edge + width * rng.uniform()]
        cell = rng.integers(60, 140, 2)
        # corners and a random point of the cell
        offs = [(0.0, 0.0), (res * (1 - 1e-12), 0.0), (0.0, res * (1 - 1e-12)), (res * (1 - 1e-12),) * 2,
                tuple(rng.uniform(0, res, 2))]
        for th in thetas:
            for dx, dy in offs:
                pose = (x0 + cell[1] * res + dx, y0 + cell[0] * res + dy, th)
                covered = {tuple(rc_) for rc_ in rc.covered_cells(pose, p).tolist()}
                touched = cells_touched(m, world_fp(rc.footprints[p], pose))
                assert touched <= covered, (trial, th, dx, dy)
                checked += 1
    assert checked == n_trials * 4 * 5


def test_heading_bin_assignment_and_wrap():
    m = make_map(np.zeros((10, 10), dtype=bool))
    rc = RasterChecker(m, [shapely.box(-0.1, -0.05, 0.1, 0.05)], n_heading_bins=72)
    w = 2 * math.pi / 72
    th = np.array([-math.pi, -math.pi + w - 1e-12, -math.pi + 1.5 * w, 0.0, math.pi - 1e-12, math.pi, 3 * math.pi])
    np.testing.assert_array_equal(rc.heading_bin(th), [0, 0, 1, 36, 71, 0, 0])
    # Anywhere, exactly on an edge included, the bin centre is within half a bin (+ rounding).
    t = np.concatenate([-math.pi + np.arange(73) * w, np.random.default_rng(0).uniform(-7, 7, 1000)])
    centre = rc.bin_centers_rad[rc.heading_bin(t)]
    assert np.all(np.abs(se2.angle_diff(t, centre)) <= w / 2 + 1e-12)


def test_single_obstacle_cell_no_misses_and_few_false_alarms(lib, fps):
    occ = np.zeros((80, 80), dtype=bool)
    occ[40, 40] = True
    m = make_map(occ)
    rc = RasterChecker(m, fps)
    rng = np.random.default_rng(2)
    K = 4000
    x0, y0, x1, y1 = m.bounds
    P = np.stack([rng.uniform(x0 + 1, x1 - 1, K), rng.uniform(y0 + 1, y1 - 1, K), rng.uniform(-np.pi, np.pi, K)], 1)
    idx = rng.integers(0, len(fps), K)
    free = rc.check(P, idx)
    obstacle = m.obstacles
    truth_free = ~shapely.intersects(np.array([world_fp(rc.footprints[i], p) for p, i in zip(P, idx, strict=True)]), obstacle)
    assert not np.any(free & ~truth_free)
    false_alarms = int((~free & truth_free).sum())
    assert truth_free.sum() > 1000 and (~truth_free).sum() > 200
    # conservative, but not absurdly so: most truly free poses are reported free
    assert false_alarms < 0.2 * truth_free.sum()


def test_map_boundary_is_blocked(lib, fps):
    m = make_map(np.zeros((60, 60), dtype=bool))
    rc = RasterChecker(m, fps)
    x0, y0, x1, y1 = m.bounds
    inside = shapely.box(x0, y0, x1, y1)
    rng = np.random.default_rng(3)
    K = 3000
    P = np.stack([rng.uniform(x0 - 0.5, x1 + 0.5, K), rng.uniform(y0 - 0.5, y1 + 0.5, K), rng.uniform(-np.pi, np.pi, K)], 1)
    free = rc.check(P, 2)
    within = shapely.within(np.array([world_fp(rc.footprints[2], p) for p in P]), inside)
    assert not np.any(free & ~within)
    assert free.sum() > 0.5 * within.sum()
    assert not rc.check([[x1 + 0.1, 0.0, 0.0]], 0)[0]


def test_certain_hit_and_disc_stage_agree_with_truth(lib, fps):
    rng = np.random.default_rng(4)
    polys = [shapely.Point(rng.uniform(0, 8), rng.uniform(0, 6)).buffer(rng.uniform(0.05, 0.4)) for _ in range(25)]
    polys.append(shapely.Polygon([(2, 1), (5, 1.3), (3, 1.6)]))
    m = polygon_map(polys)
    rc = RasterChecker(m, fps)
    K = 6000
    x0, y0, x1, y1 = m.bounds
    P = np.stack([rng.uniform(x0 - 0.3, x1 + 0.3, K), rng.uniform(y0 - 0.3, y1 + 0.3, K), rng.uniform(-np.pi, np.pi, K)], 1)
    idx = rng.integers(0, len(fps), K)
    stats: dict[str, int] = {}
    free = rc.check(P, idx, stats=stats)
    geoms = np.array([world_fp(rc.footprints[i], p) for p, i in zip(P, idx, strict=True)])
    truth_free = ~shapely.intersects(geoms, m.obstacles) & shapely.within(geoms, shapely.box(x0, y0, x1, y1))
    assert not np.any(free & ~truth_free)
    assert stats["certain_hit"] > 0 and stats["disc_free"] > 0 and stats["runs"] > 0
    assert sum(stats.values()) == K
    stage = rc.decisions(P, idx)
    for code in (rc.OUTSIDE, rc.CERTAIN_HIT, rc.DISC_FREE, rc.INNER_HIT, rc.RUNS_FREE, rc.RUNS_BLOCKED):
        assert np.any(stage == code), code
    np.testing.assert_array_equal(free, np.isin(stage, [rc.DISC_FREE, rc.RUNS_FREE]))
    # every "certain hit" (origin disc or inner discs) is a real collision
    certain = np.isin(stage, [rc.CERTAIN_HIT, rc.INNER_HIT])
    assert certain.sum() == stats["certain_hit"]
    assert not np.any(truth_free[certain])


def test_clearance_is_a_tight_lower_bound():
    rng = np.random.default_rng(5)
    polys = [shapely.box(1, 1, 2, 1.5), shapely.Point(5, 4).buffer(0.7)]
    m = polygon_map(polys, shape=(120, 160), res=0.05)
    rc = RasterChecker(m, [shapely.box(-0.2, -0.1, 0.2, 0.1)])
    xy = np.stack([rng.uniform(0, 8, 2000), rng.uniform(0, 6, 2000)], 1)
    x0, y0, x1, y1 = m.bounds
    frame = shapely.box(x0 - 1, y0 - 1, x1 + 1, y1 + 1).difference(shapely.box(x0, y0, x1, y1))
    truth = shapely.distance(shapely.union_all(polys + [frame]), shapely.points(xy))
    lb = rc.clearance_m(xy)
    assert np.all(lb <= truth + 1e-9)
    assert np.all(lb >= truth - 3 * math.sqrt(2) * m.resolution_m)


def test_inputs():
    m = make_map(np.zeros((20, 20), dtype=bool))
    fp = {"a": shapely.box(-0.1, -0.05, 0.1, 0.05), "b": shapely.box(-0.2, -0.05, 0.2, 0.05)}
    rc = RasterChecker(m, fp)
    assert rc.ids == ("a", "b")
    with pytest.raises(IndexError):
        rc.check([[0.0, 0.0, 0.0]], 2)
    with pytest.raises(ValueError):
        RasterChecker(m, [])
    poses = np.array([[-0.5, -1.5, 0.0], [-0.5, -1.5, 1.0]])
    np.testing.assert_array_equal(rc.check(poses, 0), rc.check_ids(poses, "a"))
    np.testing.assert_array_equal(rc.check(poses, [0, 1]), rc.check_ids(poses, ["a", "b"]))
    assert rc.check(np.zeros((0, 3)), 0).shape == (0,)
    # non-finite poses are blocked
    assert rc.check([[-0.5, -1.5, 0.0]], 0)[0]
    assert not rc.check([[-0.5, -1.5, np.nan], [np.nan, -1.5, 0.0], [np.inf, 0.0, 0.0]], 0).any()
    # a chunk boundary does not change answers
    rc2 = RasterChecker(m, fp, chunk=3)
    rng = np.random.default_rng(6)
    P = np.c_[rng.uniform(-1, 0, 50), rng.uniform(-2, -1, 50), rng.uniform(-4, 4, 50)]
    np.testing.assert_array_equal(rc.check(P, 1), rc2.check(P, 1))
    assert se2.wrap_angle(4.0) == pytest.approx(4.0 - 2 * math.pi)
