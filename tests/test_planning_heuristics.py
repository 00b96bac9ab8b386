"""The search heuristic: its interpolation against scipy's, its limited Dijkstra against the full one,
and its admissibility along returned plans (never more cycles than the plan still needs)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from planning_fixtures import small_library, wall_map
from scipy.interpolate import RegularGridInterpolator
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from arcnav.planning.lattice import build_heuristic
from arcnav.planning.planner import plan_query
from arcnav.planning.problem import PlannerOptions, PlanningContext, Query


@pytest.fixture(scope="module")
def ctx():
    c = PlanningContext(wall_map(), small_library(), PlannerOptions(weight=1.0), "small")
    c.prepare()
    return c


def test_corridor_distance_is_bilinear_between_cell_centres(ctx):
    q = Query((2.0, 2.0, 0.0), (12.0, 2.0, 0.0), 0.25, math.pi)
    h, d2 = build_heuristic(ctx, q, None)
    grid = ctx.corridor
    # oracle: scipy's linear interpolator over the cell centres of the (filled, padded) grid
    H, W = h.dist2d.shape
    yc = grid.origin_xy_m[1] + (np.arange(H) - 0.5) * grid.cell_m
    xc = grid.origin_xy_m[0] + (np.arange(W) - 0.5) * grid.cell_m
    interp = RegularGridInterpolator((yc, xc), h.dist2d, method="linear")
    rng = np.random.default_rng(3)
    xy = np.column_stack([rng.uniform(xc[0], xc[-1], 500), rng.uniform(yc[0], yc[-1], 500)])
    np.testing.assert_allclose(h.distance_m(xy), interp(xy[:, ::-1]), rtol=1e-9, atol=1e-9)
    # at the centre of a passable cell the value is that cell's Dijkstra distance
    r, c = np.argwhere(grid.passable & np.isfinite(d2))[len(np.argwhere(grid.passable)) // 2]
    centre = np.array([[grid.origin_xy_m[0] + (c + 0.5) * grid.cell_m, grid.origin_xy_m[1] + (r + 0.5) * grid.cell_m]])
    assert h.distance_m(centre)[0] == pytest.approx(d2[r, c], abs=1e-9)


@pytest.mark.parametrize("start,goal", [((2.0, 2.0), (12.0, 2.0)), ((12.0, 6.5), (2.0, 1.0)), ((3.0, 7.0), (3.5, 1.0))])
def test_limited_dijkstra_is_exact_inside_and_a_lower_bound_outside(ctx, start, goal):
    grid = ctx.corridor
    lim = grid.distance_from(goal, start)
    gr, gc = grid.cell_of(np.array(goal))
    full = np.full(grid.passable.shape, np.inf)
    g = grid.graph   # oracle: SciPy's C Dijkstra on the same edges
    m = csr_matrix((g.weights, g.indices, g.indptr), shape=(g.n_nodes, g.n_nodes))
    full[grid.passable] = dijkstra(m, directed=True, indices=int(grid.ids[gr, gc]))
    sr, sc = grid.cell_of(np.array(start))
    assert lim[sr, sc] == pytest.approx(full[sr, sc])  # the start's own distance is exact
    fin = np.isfinite(full)
    exact = np.isclose(lim[fin], full[fin])
    assert exact.mean() > 0.3
    assert np.all(lim[fin] <= full[fin] + 1e-9)  # never more than the true distance


@pytest.mark.parametrize("theta_tol", [math.pi, math.radians(30)])
def test_heuristic_never_exceeds_the_cycles_a_plan_still_needs(ctx, theta_tol):
    for start, goal in [((2.0, 2.0, 0.0), (12.0, 2.0, 0.0)), ((2.0, 6.5, 0.0), (12.0, 1.5, -0.5))]:
        q = Query(start, goal, 0.25, theta_tol)
        plan = plan_query(ctx, q)
        h, _ = build_heuristic(ctx, q, None)
        poses = np.array([s.start_pose for s in plan.steps])
        remaining = plan.cycles - np.arange(plan.cycles)
        assert np.all(h(poses) <= remaining + 1e-9), (h(poses) - remaining).max()


def _fill_by_filter(d, cell_m, big=1e9):
    """Oracle: the fill done over the whole grid with scipy's minimum filter, twice."""
    from scipy import ndimage

    d = np.array(d, dtype=float)
    d[~np.isfinite(d)] = big
    for _ in range(2):
        nb = ndimage.minimum_filter(d, size=3, mode="nearest") + cell_m * math.sqrt(2.0)
        fill = (d >= big) & (nb < big)
        d[fill] = nb[fill]
    return d


def test_wall_fill_matches_a_whole_grid_minimum_filter(ctx, berlin_corridor):
    rng = np.random.default_rng(11)
    for grid in (ctx.corridor, berlin_corridor):
        d = np.where(grid.passable, rng.uniform(0.0, 50.0, grid.passable.shape), np.inf)
        np.testing.assert_array_equal(grid.fill_walls(d), _fill_by_filter(d, grid.cell_m))
        d[np.argwhere(grid.passable)[0][0], np.argwhere(grid.passable)[0][1]] = np.inf  # an unreached cell
        np.testing.assert_array_equal(grid.fill_walls(d), _fill_by_filter(d, grid.cell_m))


@pytest.fixture(scope="module")
def berlin_corridor():
    from pathlib import Path

    from arcnav.maps import load_map
    from arcnav.primitives.library import default_library_path, load_library

    path = Path(__file__).resolve().parents[2] / "shared" / "maps-real" / "Berlin_0_256.map"
    if not path.exists():
        pytest.skip("../shared/maps-real is not beside the checkout")
    c = PlanningContext(load_map(str(path), resolution_m=0.5), load_library(default_library_path()), PlannerOptions(),
                        str(default_library_path()))
    return c.corridor
