"""The one-pass compiled footprint query of a grid with polygons gives the verdicts of the two-step path.

The reference composes the parts the one-pass query replaced: the distance filter of
:meth:`OccupancyGrid._classify` and :meth:`ExactObstacles.rects_free` for the poses it leaves open, with
the margin kept up to :func:`touch_for` it.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_planning_rect_polygon import random_polygons

from namo_bt.planning.exact import touch_for
from namo_bt.planning.grid import OccupancyGrid


def two_step(grid: OccupancyGrid, poses: np.ndarray, footprint, margin: float) -> np.ndarray:
    free, todo, _, _, _, _, _, shp = grid._classify(poses, footprint, margin)
    touch = touch_for(margin)
    free[todo] = grid.exact.rects_free(poses[todo], shp.half_length, shp.half_width, touch)
    return free


@pytest.fixture(scope="module")
def grid() -> OccupancyGrid:
    return OccupancyGrid.from_polygons((0.0, 0.0, 10.0, 10.0), random_polygons(np.random.default_rng(5), 18))


@pytest.mark.parametrize(("footprint", "margin"), [((0.9, 0.6), 0.05), ((0.9, 0.6), 0.0), ((0.4, 1.2), 0.2)])
def test_each_verdict_is_the_two_step_one(grid, footprint, margin):
    rng = np.random.default_rng(11)
    poses = np.column_stack([rng.uniform(-0.5, 10.5, 6000), rng.uniform(-0.5, 10.5, 6000),
                             rng.uniform(-np.pi, np.pi, 6000)])
    want = two_step(grid, poses, footprint, margin)
    assert 0.1 < want.mean() < 0.9                              # free and blocked both exercised
    assert np.array_equal(grid.poses_free(poses, footprint, margin), want)


def test_undecided_poses_are_exercised(grid):
    """Poses the filter leaves open (decided on the polygons) make up a real share of the sample."""
    rng = np.random.default_rng(2)
    poses = np.column_stack([rng.uniform(0, 10, 3000), rng.uniform(0, 10, 3000), rng.uniform(-np.pi, np.pi, 3000)])
    _, todo, *_ = grid._classify(poses, (0.9, 0.6), 0.05)
    assert len(todo) > 300


def test_all_free_is_the_conjunction_of_the_verdicts(grid):
    rng = np.random.default_rng(4)
    for _ in range(300):
        x0, y0 = rng.uniform(0.5, 9.5, 2)
        n = int(rng.integers(1, 40))
        seg = np.column_stack([x0 + np.linspace(0, rng.uniform(-2, 2), n), y0 + np.linspace(0, rng.uniform(-2, 2), n),
                               np.full(n, rng.uniform(-np.pi, np.pi))])
        want = bool(two_step(grid, seg, (0.9, 0.6), 0.05).all())
        assert grid.all_free(seg, (0.9, 0.6), 0.05) is want


def test_poses_outside_the_bounds_are_blocked_and_empty_queries_answer(grid):
    outside = np.array([[-1.0, 5.0, 0.0], [5.0, 10.01, 0.0]])
    assert not grid.poses_free(outside, (0.1, 0.1), 0.0).any()
    assert grid.all_free(outside, (0.1, 0.1), 0.0) is False
    assert grid.poses_free(np.zeros((0, 3)), (0.9, 0.6), 0.05).shape == (0,)
    assert grid.all_free(np.zeros((0, 3)), (0.9, 0.6), 0.05) is True
