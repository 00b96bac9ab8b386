"""Plan geometry shared by the renderers: cycle boundaries, rings, arcs."""
from __future__ import annotations

import numpy as np
import pytest
import shapely
from shapely.geometry import MultiPolygon, Polygon, box
from test_viz_cases import chained_plan, library

from arcnav.viz.plan_geometry import cycle_boundaries, geometry_rings, plan_geometry


def test_cycle_boundaries_uniform_and_resampled_paths():
    lib = library()
    plan = chained_plan(lib)
    n = len(plan["steps"])
    per = len(lib.primitives[0].poses) - 1
    geo = plan_geometry(plan, lib)
    np.testing.assert_array_equal(geo.boundaries, np.arange(n + 1) * per)
    assert geo.path_cycle[0] == 0.0 and geo.path_cycle[-1] == n
    np.testing.assert_allclose(geo.path_cycle, np.arange(len(plan["path"])) / per)
    # A path with 8 poses per cycle (the format's minimum): boundaries still on the step ends.
    path = np.asarray(plan["path"])
    keep = np.arange(0, len(path), per // 8)
    b = cycle_boundaries(path[keep], np.array([s["end_pose"] for s in plan["steps"]]))
    np.testing.assert_array_equal(b, np.arange(n + 1) * 8)


def test_cycle_boundaries_on_a_path_that_revisits_a_pose():
    """Forward, back, forward: (1, 0, 0) is reached at cycles 1 and 3; boundaries must not jump ahead."""
    steps = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    u = np.linspace(0, 1, 9)[1:]
    x = np.concatenate([[0.0], u, 1 - u, u])
    path = np.c_[x, np.zeros_like(x), np.zeros_like(x)]
    np.testing.assert_array_equal(cycle_boundaries(path, steps), [0, 8, 16, 24])


def test_geometry_rings_polygons_holes_and_empties():
    donut = box(0, 0, 4, 4).difference(box(1, 1, 2, 2))
    geom = MultiPolygon([donut, box(10, 10, 11, 12)])
    rings = geometry_rings(geom)
    assert len(rings) == 3
    areas = sorted(abs(Polygon(r).area) for r in rings)
    assert np.allclose(areas, [1.0, 2.0, 16.0])
    assert all(np.allclose(r[0], r[-1]) for r in rings)
    assert geometry_rings(None) == []
    assert geometry_rings(Polygon()) == []
    assert geometry_rings(shapely.GeometryCollection([donut, shapely.LineString([(0, 0), (1, 1)])])).__len__() == 3


def test_geometry_rings_decimates_huge_outlines():
    rng = np.random.default_rng(0)
    t = np.sort(rng.uniform(0, 2 * np.pi, 5000))
    r = 10 + rng.uniform(-0.01, 0.01, t.size)
    blob = Polygon(np.c_[r * np.cos(t), r * np.sin(t)])
    rings = geometry_rings(blob, max_vertices=500)
    n = sum(len(x) for x in rings)
    assert n <= 500
    # Still the same shape to within a few tolerances.
    assert Polygon(rings[0]).symmetric_difference(blob).area < 0.02 * blob.area


def test_plan_geometry_rejects_malformed_plans():
    lib = library()
    plan = chained_plan(lib)
    with pytest.raises(ValueError, match="start"):
        plan_geometry({**plan, "start": [0, 0]}, lib)
    with pytest.raises(ValueError, match="steps"):
        plan_geometry({**plan, "steps": [{"primitive": "x"}]}, lib)
    with pytest.raises(ValueError, match="path"):
        plan_geometry({**plan, "path": [[0, 0]]}, lib)


def test_unknown_primitive_id_falls_back_to_the_twist_arc():
    lib = library()
    plan = chained_plan(lib)
    steps = [dict(s, primitive="not-in-library") for s in plan["steps"]]
    geo = plan_geometry({**plan, "steps": steps}, lib)
    ref = plan_geometry(plan, lib)
    for a, b in zip(geo.arcs, ref.arcs, strict=True):
        # Same circle (exact arcs): end points agree, middle point agrees.
        assert np.allclose(a[[0, -1]], b[[0, -1]], atol=1e-9)
        assert np.allclose(a[len(a) // 2], b[len(b) // 2], atol=1e-9)
