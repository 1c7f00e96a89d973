"""The sliced Dijkstra of the distance fields (namo_bt.planning.geodesic): scipy's distances, bit for bit,
and a cancel checker polled between slices."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.sparse.csgraph import dijkstra

from namo_bt.planning import geodesic
from namo_bt.planning.cancel import PlanningCancelled
from namo_bt.planning.geodesic import shortest_distances
from namo_bt.planning.grid import cell_graph


@pytest.mark.parametrize("seed", range(12))
def test_distances_equal_scipys_bit_for_bit(seed):
    rng = np.random.default_rng(seed)
    ny, nx = (int(v) for v in rng.integers(15, 120, 2))
    free = rng.random((ny, nx)) > rng.uniform(0.0, 0.4)       # random walls: many equal-length paths
    graph = cell_graph(free, float(rng.choice([0.05, 0.0725, 0.15])))
    sources = [int(v) for v in rng.integers(0, ny * nx, int(rng.integers(1, 4)))]
    limit = math.inf if seed % 2 else float(rng.uniform(0.3, 4.0))
    want = dijkstra(graph, directed=True, indices=sources, min_only=True, limit=limit)
    got = shortest_distances(graph, sources, limit)
    assert np.array_equal(got, want)
    assert np.isinf(got[~free.ravel() & ~np.isin(np.arange(ny * nx), sources)]).all()


def test_a_node_exactly_at_the_limit_is_kept_and_one_beyond_is_not():
    graph = cell_graph(np.ones((1, 6), dtype=bool), 1.0)
    assert shortest_distances(graph, 0, 2.0).tolist() == [0.0, 1.0, 2.0, math.inf, math.inf, math.inf]
    assert np.isinf(shortest_distances(graph, [])).all()


def test_the_cancel_checker_is_polled_between_slices(monkeypatch):
    monkeypatch.setattr(geodesic, "SLICE_POPS", 500)
    graph = cell_graph(np.ones((100, 100), dtype=bool), 0.05)
    polls = []

    def never() -> bool:
        polls.append(1)
        return False

    shortest_distances(graph, 0, cancel=never)
    assert len(polls) == 10000 // 500               # one poll before each slice of 500 settled nodes
    calls = []

    def after_three() -> bool:
        calls.append(1)
        return len(calls) > 3

    with pytest.raises(PlanningCancelled, match="distance field"):
        shortest_distances(graph, 0, cancel=after_three)
    assert len(calls) == 4
