"""Rasters <-> geometry: merged boxes are exact, rasterisation is conservative."""
from __future__ import annotations

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from arcnav.maps.raster import EDGE_TOLERANCE, cell_boxes, cells_to_geometry, rasterize


@settings(max_examples=60, deadline=None)
@given(arrays(np.bool_, st.tuples(st.integers(1, 30), st.integers(1, 30))))
def test_boxes_cover_exactly_the_true_cells(mask):
    boxes = cell_boxes(mask)
    cover = np.zeros(mask.shape, dtype=int)
    for c0, r0, c1, r1 in boxes:
        assert c0 < c1 and r0 < r1
        cover[r0:r1, c0:c1] += 1
    np.testing.assert_array_equal(cover, mask.astype(int))  # disjoint and complete


@settings(max_examples=40, deadline=None)
@given(arrays(np.bool_, st.tuples(st.integers(1, 25), st.integers(1, 25))), st.floats(0.01, 3.0))
def test_geometry_round_trips_through_raster(mask, res):
    geom = cells_to_geometry(mask, (-1.5, 2.25), res)
    assert geom.is_valid
    assert geom.area == pytest.approx(mask.sum() * res * res, rel=1e-9, abs=1e-12)
    np.testing.assert_array_equal(rasterize(geom, (-1.5, 2.25), res, mask.shape), mask)


def brute_force(geom, origin, res, shape):
    """Oracle: one shapely test per cell."""
    h, w = shape
    out = np.zeros(shape, dtype=bool)
    eps = EDGE_TOLERANCE * res
    for r in range(h):
        for c in range(w):
            x0, y0 = origin[0] + c * res, origin[1] + r * res
            out[r, c] = geom.intersects(shapely.box(x0 + eps, y0 + eps, x0 + res - eps, y0 + res - eps))
    return out


@pytest.mark.parametrize("seed", range(4))
def test_rasterize_matches_per_cell_oracle_and_is_conservative(seed):
    rng = np.random.default_rng(seed)
    centres = rng.uniform(0, 6, size=(6, 2))
    shapes = [shapely.Point(c).buffer(r) for c, r in zip(centres, rng.uniform(0.05, 0.9, 6), strict=True)]
    shapes.append(shapely.Polygon([(0.3, 0.3), (5.0, 1.1), (1.0, 0.7)]))  # a thin sliver
    geom = shapely.union_all(shapes)
    origin, res, shape = (-0.2, -0.1), 0.13, (50, 47)
    got = rasterize(geom, origin, res, shape)
    np.testing.assert_array_equal(got, brute_force(geom, origin, res, shape))
    pts = rng.uniform((-0.2, -0.1), (-0.2 + 47 * res, -0.1 + 50 * res), size=(20000, 2))
    inside = shapely.contains_xy(geom, pts[:, 0], pts[:, 1])
    col = np.floor((pts[inside, 0] - origin[0]) / res).astype(int)
    row = np.floor((pts[inside, 1] - origin[1]) / res).astype(int)
    assert got[row, col].all()


@pytest.mark.parametrize("seed", range(3))
def test_rasterize_overlapping_holes_rotated_and_off_grid(seed):
    rng = np.random.default_rng(10 + seed)
    parts = []
    for _ in range(8):  # overlapping rotated boxes, not unioned
        cx, cy, a, b, yaw = rng.uniform([-1, -1, 0.1, 0.1, 0], [5, 4, 3, 1.5, 180])
        parts.append(shapely.affinity.rotate(shapely.box(cx - a, cy - b, cx + a, cy + b), yaw, origin=(cx, cy)))
    parts.append(shapely.Polygon([(0, 0), (4, 0), (4, 3), (0, 3)], [[(1, 1), (3, 1), (3, 2), (1, 2)]]))  # a hole
    parts.append(shapely.box(0.3, 0.2, 1.1, 0.9))  # on grid lines at res 0.1 (floating-point 0.3 etc.)
    geom = shapely.GeometryCollection(parts)
    origin, res, shape = (0.0, 0.0), 0.1, (35, 42)
    want = brute_force(shapely.union_all(parts), origin, res, shape)
    np.testing.assert_array_equal(rasterize(geom, origin, res, shape), want)


def test_grid_aligned_box_does_not_bleed_into_neighbours():
    geom = shapely.box(1.0, 1.0, 2.0, 1.5)
    r = rasterize(geom, (0.0, 0.0), 0.25, (12, 12))
    assert r.sum() == 4 * 2 and r[4:6, 4:8].all()


def test_empty_inputs():
    assert cell_boxes(np.zeros((3, 4), bool)).shape == (0, 4)
    assert cells_to_geometry(np.zeros((3, 4), bool), (0, 0), 1.0).is_empty
    assert not rasterize(shapely.MultiPolygon(), (0, 0), 1.0, (3, 3)).any()
    full = np.ones((5, 7), bool)
    assert cells_to_geometry(full, (0, 0), 1.0).equals(shapely.box(0, 0, 7, 5))
