"""The corridor graph's Dijkstra (planning/gridgraph.py): the numpy bucket search against SciPy's C Dijkstra
and against a plain heapq Dijkstra, with and without a limit; the heuristic's numpy stencils against scipy.ndimage."""
from __future__ import annotations

import heapq
import math

import numpy as np
import pytest
from scipy import ndimage

from arcnav.planning.core import load_core
from arcnav.planning.gridgraph import SMALL_GRAPH_NODES, Graph
from arcnav.planning.heuristics import _dilate3, _min3


def _grid_graph(rng, h, w, p_block):
    free = rng.random((h, w)) > p_block
    ids = -np.ones((h, w), np.int64)
    ids[free] = np.arange(int(free.sum()))
    src, dst, wt = [], [], []
    r, c = np.nonzero(free)
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1), (1, 2), (2, 1)):
        r2, c2 = r + dr, c + dc
        ok = (r2 < h) & (c2 >= 0) & (c2 < w)
        ok[ok] &= free[r2[ok], c2[ok]]
        src.append(ids[r[ok], c[ok]])
        dst.append(ids[r2[ok], c2[ok]])
        wt.append(np.full(int(ok.sum()), 0.25 * math.hypot(dr, dc)))
    return Graph.from_edges(int(free.sum()), np.concatenate(src), np.concatenate(dst), np.concatenate(wt))


def _heapq(g: Graph, s: int, limit: float) -> np.ndarray:
    dist = np.full(g.n_nodes, np.inf)
    dist[s] = 0.0
    pq = [(0.0, s)]
    while pq:
        d, u = heapq.heappop(pq)
        if d > dist[u] or d > limit:
            continue
        for k in range(g.indptr[u], g.indptr[u + 1]):
            v, nd = int(g.indices[k]), d + float(g.weights[k])
            if nd < dist[v]:
                dist[v] = nd
                heapq.heappush(pq, (nd, v))
    dist[dist > limit] = np.inf
    return dist


@pytest.mark.parametrize("seed,h,w,p", [(0, 30, 40, 0.2), (1, 60, 50, 0.35), (2, 12, 90, 0.05), (3, 5, 5, 0.6)])
@pytest.mark.parametrize("limit", [np.inf, 3.0])
def test_bucket_dijkstra_equals_scipy_and_heapq(seed, h, w, p, limit):
    rng = np.random.default_rng(seed)
    g = _grid_graph(rng, h, w, p)
    for s in rng.choice(g.n_nodes, size=3, replace=False):
        a = g.dijkstra_buckets(int(s), limit)
        b = g.dijkstra_scipy(int(s), limit)
        c = _heapq(g, int(s), limit)
        d = g.dijkstra_compiled(load_core(), int(s), limit)
        for other in (b, c, d):
            assert np.array_equal(np.isinf(a), np.isinf(other))
            fin = np.isfinite(a)
            assert np.allclose(a[fin], other[fin], rtol=0, atol=1e-9)


def test_the_choice_depends_on_the_graph_only():
    rng = np.random.default_rng(4)
    small = _grid_graph(rng, 20, 20, 0.1)
    assert small.n_nodes <= SMALL_GRAPH_NODES
    assert np.array_equal(small.dijkstra(0), small.dijkstra_buckets(0))
    with pytest.raises(ValueError):
        Graph.from_edges(2, np.array([0]), np.array([1]), np.array([0.0]))
    lone = Graph.from_edges(3, np.array([], np.int64), np.array([], np.int64), np.array([]))
    assert lone.dijkstra(1).tolist() == [math.inf, 0.0, math.inf]


def test_numpy_stencils_equal_scipy_ndimage():
    rng = np.random.default_rng(5)
    a = rng.random((17, 23)) > 0.7
    assert np.array_equal(_dilate3(a), ndimage.binary_dilation(a, structure=np.ones((3, 3), bool)))
    d = rng.random((17, 23))
    d[rng.random(d.shape) > 0.8] = 1e9
    assert np.array_equal(_min3(d), ndimage.minimum_filter(d, size=3, mode="nearest"))
