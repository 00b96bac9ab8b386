"""Shortest paths on the corridor grid's graph without importing scipy for small graphs.

The corridor heuristic (:mod:`arcnav.planning.heuristics`) runs one Dijkstra from
the goal per query over a few thousand to a few hundred thousand grid cells. SciPy's
``csgraph.dijkstra`` is fast C, but importing ``scipy.sparse.csgraph`` costs about
0.25 s of CPU, more than a whole plan on a small map; ``arcnav plan`` on a lab map
should not pay it. :class:`Graph` holds the edges as compressed rows (numpy only) and
:meth:`Graph.dijkstra` runs the compiled core's heap Dijkstra (``csrc/core.cpp``, about 1 ms for
the 60 000-cell corridor of a 128 m street map, where SciPy's took 7 ms with its conversions);
without a built core it picks by size:

* up to :data:`SMALL_GRAPH_NODES` nodes, a vectorised bucket Dijkstra (Dial's
  algorithm with buckets as wide as the lightest edge): every node whose tentative
  distance is below ``lowest open + lightest edge`` is final (no open node can
  improve it), so each round settles a whole wavefront with a few numpy calls;
* above it, ``scipy.sparse.csgraph.dijkstra`` (imported then, when the search it
  serves costs far more than the import).

All three are exact and give the same distances up to rounding (the test checks them
against each other and a plain heapq Dijkstra).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["Graph", "SMALL_GRAPH_NODES"]

#: Graphs up to this many nodes use the numpy bucket search (module doc).
SMALL_GRAPH_NODES = 40_000


@dataclass(frozen=True)
class Graph:
    """A directed graph as compressed rows: node ``i``'s edges go to ``indices[indptr[i]:indptr[i+1]]``."""

    indptr: NDArray[np.int64]
    indices: NDArray[np.int64]
    weights: NDArray[np.float64]

    @classmethod
    def from_edges(cls, n: int, src: NDArray[np.int64], dst: NDArray[np.int64], w: NDArray[np.float64],
                   symmetric: bool = True) -> Graph:
        """The graph of edges ``src -> dst`` with weights ``w > 0`` (and ``dst -> src`` when ``symmetric``)."""
        src, dst, w = np.asarray(src, np.int64), np.asarray(dst, np.int64), np.asarray(w, float)
        if symmetric:
            src, dst, w = np.concatenate([src, dst]), np.concatenate([dst, src]), np.concatenate([w, w])
        if w.size and not (np.all(np.isfinite(w)) and w.min() > 0):
            raise ValueError("edge weights must be finite and positive")
        order = np.lexsort((dst, src))
        src, dst, w = src[order], dst[order], w[order]
        indptr = np.zeros(n + 1, dtype=np.int64)
        np.cumsum(np.bincount(src, minlength=n), out=indptr[1:])
        for a in (indptr, dst, w):
            a.setflags(write=False)
        return cls(indptr, dst, w)

    @property
    def n_nodes(self) -> int:
        return int(self.indptr.size - 1)

    def dijkstra(self, source: int, limit: float = np.inf) -> NDArray[np.float64]:
        """Distances from ``source`` to every node; ``inf`` where unreached or farther than ``limit``."""
        from arcnav.errors import CoreBuildError  # noqa: PLC0415
        from arcnav.planning.core import load_core  # noqa: PLC0415  (core imports the heuristics, which import this)

        try:
            core = load_core()
        except CoreBuildError:
            core = None
        if core is not None:
            return self.dijkstra_compiled(core, source, limit)
        if self.n_nodes <= SMALL_GRAPH_NODES:
            return self.dijkstra_buckets(source, limit)
        return self.dijkstra_scipy(source, limit)

    def dijkstra_compiled(self, core: Any, source: int, limit: float = np.inf) -> NDArray[np.float64]:
        """The compiled core's heap Dijkstra (``csrc/core.cpp``: ``dijkstra_csr``) on the same graph."""
        if not 0 <= source < self.n_nodes:
            raise IndexError(f"source {source} not in a graph of {self.n_nodes} nodes")
        return np.asarray(core.dijkstra_csr(self.indptr, self.indices, self.weights, int(source), float(limit)))

    def dijkstra_buckets(self, source: int, limit: float = np.inf) -> NDArray[np.float64]:
        """The numpy bucket search (module doc)."""
        n = self.n_nodes
        dist = np.full(n, np.inf)
        if not 0 <= source < n:
            raise IndexError(f"source {source} not in a graph of {n} nodes")
        dist[source] = 0.0
        if self.weights.size == 0:
            return dist
        width = float(self.weights.min())
        done = np.zeros(n, dtype=bool)
        indptr, indices, weights = self.indptr, self.indices, self.weights
        open_ = np.array([source], dtype=np.int64)
        while open_.size:
            d = dist[open_]
            lo = float(d.min())
            if lo > limit:
                break
            sel = d < lo + width
            cur = open_[sel]
            open_ = open_[~sel]
            done[cur] = True
            starts = indptr[cur]
            counts = indptr[cur + 1] - starts
            total = int(counts.sum())
            if total == 0:
                continue
            first = np.cumsum(counts) - counts
            edge = np.repeat(starts - first, counts) + np.arange(total)
            nbr = indices[edge]
            cand = np.repeat(dist[cur], counts) + weights[edge]
            better = ~done[nbr] & (cand < dist[nbr])
            nbr, cand = nbr[better], cand[better]
            if nbr.size:
                np.minimum.at(dist, nbr, cand)
                open_ = np.union1d(open_, nbr)
        dist[dist > limit] = np.inf
        return dist

    def dijkstra_scipy(self, source: int, limit: float = np.inf) -> NDArray[np.float64]:
        """``scipy.sparse.csgraph.dijkstra`` on the same graph."""
        from scipy.sparse import csr_matrix  # noqa: PLC0415  (0.25 s to import: large graphs only)
        from scipy.sparse.csgraph import dijkstra  # noqa: PLC0415

        m: Any = csr_matrix((self.weights, self.indices, self.indptr), shape=(self.n_nodes, self.n_nodes))
        return np.asarray(dijkstra(m, directed=True, indices=np.array([source]), limit=limit)[0])
