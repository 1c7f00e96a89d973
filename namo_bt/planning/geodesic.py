"""Shortest-path distances over a cell graph, computed in slices so that a planning call stays cancellable.

The distance fields of the planners (Hybrid A*'s heuristic, the push search's geodesic to the goal, the
relocation targets' geodesic distance from the box) are one Dijkstra each over a cell graph
(:func:`namo_bt.planning.grid.cell_graph`). scipy's ``dijkstra`` holds the GIL for the whole call and checks
and copies the whole graph first: on a 24 x 22 m room (211 000 cells) one field takes ~50 ms of CPU during
which neither the cancel checker (issue 17: a halted planning leaf stops within 50 ms of CPU) nor the tree's
tick thread can run, and even a search limited to 5 m pays ~10 ms for the checks.

Here the search is compiled (numba, ``nogil``) and runs :data:`SLICE_POPS` settled nodes at a time, polling
the cancel checker between slices; its state (distances, settled flags, a binary heap with lazy deletion)
lives in arrays between slices. The result is bit-identical to scipy's: with positive edge weights the
distances are the unique solution of ``d(v) = min_u fl(d(u) + w(u, v))`` (each settled node's value comes
from neighbours settled before it), whatever order equal keys leave the heap in; a node farther than
``limit`` stays ``inf`` as with scipy's ``limit``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numba import njit
from scipy.sparse import csr_matrix

from namo_bt.planning.cancel import CancelChecker, check_cancel

#: Nodes settled between two polls of the cancel checker (about 10 ms of CPU on this machine).
SLICE_POPS = 50_000


#: The compiled signature (given, so the function is compiled, or loaded from numba's cache, at import and
#: not inside the first planning call): scipy stores the graphs' index arrays as int32 below 2**31 edges.
_SIGNATURE = "int64(int32[::1], int32[::1], float64[::1], float64[::1], boolean[::1], float64[::1], int64[::1], " \
             "int64, float64, int64)"


@njit(_SIGNATURE, cache=True, nogil=True)
def _settle(indptr, indices, weights, dist, done, heap_key, heap_node, size, limit, max_pops):
    """Pop and settle up to ``max_pops`` heap entries (stale ones skipped); returns the heap's new size."""
    pops = 0
    while size > 0 and pops < max_pops:
        d = heap_key[0]
        u = heap_node[0]
        size -= 1
        if size > 0:                       # move the last entry to the root and sift it down
            key, node = heap_key[size], heap_node[size]
            i = 0
            while True:
                c = 2 * i + 1
                if c >= size:
                    break
                if c + 1 < size and heap_key[c + 1] < heap_key[c]:
                    c += 1
                if heap_key[c] >= key:
                    break
                heap_key[i], heap_node[i] = heap_key[c], heap_node[c]
                i = c
            heap_key[i], heap_node[i] = key, node
        if done[u]:
            continue
        done[u] = True
        pops += 1
        for k in range(indptr[u], indptr[u + 1]):
            v = indices[k]
            if done[v]:
                continue
            nd = d + weights[k]
            if nd <= limit and nd < dist[v]:
                dist[v] = nd
                i = size                   # push and sift up
                size += 1
                while i > 0:
                    p = (i - 1) // 2
                    if heap_key[p] <= nd:
                        break
                    heap_key[i], heap_node[i] = heap_key[p], heap_node[p]
                    i = p
                heap_key[i], heap_node[i] = nd, v
    return size


def shortest_distances(graph: csr_matrix, sources: int | Sequence[int], limit: float = math.inf,
                       cancel: CancelChecker | None = None, where: str = "distance field") -> np.ndarray:
    """(N,) distances from the nearest of ``sources`` (scipy's ``dijkstra(graph, directed=True,
    indices=sources, min_only=True, limit=limit)``), ``inf`` where unreachable or beyond ``limit``;
    ``cancel`` is polled between slices of :data:`SLICE_POPS` settled nodes."""
    n = graph.shape[0]
    src = np.unique(np.atleast_1d(np.asarray(sources, dtype=np.int64)))
    dist = np.full(n, np.inf)
    if len(src) == 0:
        return dist
    done = np.zeros(n, dtype=np.bool_)
    capacity = graph.nnz + len(src)        # every push lowers some distance: at most one per edge
    heap_key = np.empty(capacity, dtype=np.float64)
    heap_node = np.empty(capacity, dtype=np.int64)
    dist[src] = 0.0
    heap_key[:len(src)] = 0.0              # equal keys: already a heap
    heap_node[:len(src)] = src
    size = len(src)
    weights = np.ascontiguousarray(graph.data, dtype=np.float64)
    indptr = np.ascontiguousarray(graph.indptr, dtype=np.int32)     # no copy for scipy's own int32 arrays
    indices = np.ascontiguousarray(graph.indices, dtype=np.int32)
    bound = float(limit)
    while size > 0:
        check_cancel(cancel, where)
        size = _settle(indptr, indices, weights, dist, done, heap_key, heap_node, size, bound,
                       SLICE_POPS)
    return dist
