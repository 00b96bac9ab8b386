"""BallGrid against brute force and scipy's k-d tree (independent oracles) on random and degenerate point sets."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from arcnav.planning.ballgrid import BallGrid


@pytest.mark.parametrize("n, cell", [(1, None), (7, None), (500, None), (3000, 0.05), (3000, 5.0)])
def test_ball_queries_match_brute_force_and_a_kd_tree(n, cell):
    rng = np.random.default_rng(n)
    P = rng.normal(size=(n, 2)) * rng.uniform(0.1, 3.0, size=2)
    g = BallGrid(P, cell)
    tree = cKDTree(P)
    for _ in range(200):
        q = rng.normal(size=2) * 2.0
        r = float(rng.uniform(0.0, 1.5))
        got = g.query_ball_point(q, r)
        brute = np.flatnonzero(np.hypot(P[:, 0] - q[0], P[:, 1] - q[1]) <= r)
        np.testing.assert_array_equal(got, brute)                      # ascending, exact
        np.testing.assert_array_equal(got, np.sort(tree.query_ball_point(q, r)))


def test_degenerate_sets():
    assert BallGrid(np.zeros((0, 2))).query_ball_point((0, 0), 1.0).size == 0
    same = BallGrid(np.zeros((5, 2)))                                   # all points at one place
    np.testing.assert_array_equal(same.query_ball_point((0, 0), 0.0), np.arange(5))
    assert same.query_ball_point((1.0, 0.0), 0.5).size == 0
    line = BallGrid(np.c_[np.linspace(0, 1, 11), np.zeros(11)])         # zero extent in y
    np.testing.assert_array_equal(line.query_ball_point((0.5, 0.0), 0.15), [4, 5, 6])
