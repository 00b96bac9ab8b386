"""A map's obstacles as static geometry: exact against the map (shapely), raster cells merged exactly."""
from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import given
from hypothesis import strategies as st
from sim_helpers import REPO

from arcnav.maps import load_map
from arcnav.sim.physics import HeightField
from arcnav.sim.world import convex_pieces, height_field, merge_cells, obstacle_shapes, wall_shapes


@given(st.integers(0, 2**32 - 1), st.floats(0.05, 0.6))
def test_merged_cells_cover_exactly_the_occupied_cells(seed, p):
    occ = np.random.default_rng(seed).random((17, 23)) < p
    cover = np.zeros_like(occ, dtype=int)
    for r0, c0, rows, cols in merge_cells(occ):
        cover[r0:r0 + rows, c0:c0 + cols] += 1
    assert np.array_equal(cover, occ.astype(int))        # every cell once, nothing else


def test_convex_pieces_of_a_polygon_with_a_hole():
    poly = shapely.Polygon([(0, 0), (4, 0), (4, 3), (2, 1.5), (0, 3)], holes=[[(1.6, 0.5), (2.4, 0.5), (2.0, 0.9)]])
    pieces = convex_pieces(poly)
    assert all(abs(q.convex_hull.area - q.area) < 1e-9 for q in pieces)
    assert shapely.union_all(pieces).symmetric_difference(poly).area < 1e-9
    assert sum(q.area for q in pieces) == pytest.approx(poly.area)


@pytest.mark.parametrize("name", ["wall_corner", "narrow_corridor", "baffles", "cluttered_room", "forest"])
def test_shipped_maps_become_their_obstacles(name):
    m = load_map(REPO / "maps" / f"{name}.yaml")
    shapes = obstacle_shapes(m, 0.3)
    union = shapely.union_all([s.footprint() for s in shapes])
    # cylinders are the true circles, the map's buffered circles are inscribed polygons: a sliver between
    assert union.symmetric_difference(m.obstacles).area < 2e-3 * max(m.obstacles.area, 1.0)
    walls = shapely.union_all([s.footprint() for s in wall_shapes(m, 0.3, 0.2)])
    xmin, ymin, xmax, ymax = m.bounds
    assert walls.intersection(shapely.box(xmin, ymin, xmax, ymax)).area < 1e-9       # outside the map only
    assert walls.buffer(1e-6).contains(shapely.box(xmin - 0.2, ymin - 0.2, xmax + 0.2, ymax + 0.2).exterior)


def test_raster_map_boxes_are_the_occupied_cells():
    m = load_map(REPO.parent / "shared" / "maps-real" / "tb3_sandbox.yaml")
    shapes = obstacle_shapes(m, 0.3)
    assert all(s.kind == "box" for s in shapes)
    area = sum(4 * s.size[0] * s.size[1] for s in shapes)
    assert area == pytest.approx(m.occupied.sum() * m.resolution_m**2, rel=1e-9)


def test_height_field_has_its_rms_and_zero_mean_and_a_seed_repeats_it():
    spec = HeightField(rms_height_m=0.008, correlation_length_m=0.1, cell_m=0.02)
    a = height_field(spec, (0, 0, 4, 3), np.random.default_rng(3))
    b = height_field(spec, (0, 0, 4, 3), np.random.default_rng(3))
    assert np.array_equal(a.heights_m, b.heights_m)
    assert abs(a.heights_m.mean()) < 1e-12 and math.isclose(a.heights_m.std(), 0.008, rel_tol=1e-9)
    z = a.heights_m
    lag = round(0.1 / 0.02)           # correlation exp(-1/2) at one correlation length
    r = np.mean(z[:, :-lag] * z[:, lag:]) / z.var()
    assert 0.45 < r < 0.75
