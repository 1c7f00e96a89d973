"""The sliced, cancellable distance transform is scipy's ``distance_transform_edt`` bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from namo_bt.planning.cancel import PlanningCancelled
from namo_bt.planning.distance_field import LINES_PER_SLICE, distance_transform


@pytest.mark.parametrize("seed", range(8))
def test_equals_scipy_on_random_grids(seed):
    rng = np.random.default_rng(seed)
    for _ in range(20):
        ny, nx = (int(n) for n in rng.integers(1, 90, size=2))
        nonzero = rng.random((ny, nx)) < rng.uniform(0.3, 0.999)
        nonzero[rng.integers(ny), rng.integers(nx)] = False          # at least one zero
        assert np.array_equal(distance_transform(nonzero), ndimage.distance_transform_edt(nonzero))


def test_equals_scipy_on_a_map_like_grid_and_polls_per_slice():
    rng = np.random.default_rng(1)
    nonzero = np.ones((3 * LINES_PER_SLICE + 5, 2 * LINES_PER_SLICE + 7), dtype=bool)
    nonzero[0], nonzero[-1], nonzero[:, 0], nonzero[:, -1] = False, False, False, False
    nonzero[40:60, 30:200] = False                                  # a wall
    nonzero[rng.random(nonzero.shape) < 0.002] = False               # clutter
    polls = []

    def never() -> bool:
        polls.append(1)
        return False

    assert np.array_equal(distance_transform(nonzero, never), ndimage.distance_transform_edt(nonzero))
    assert len(polls) == 3 + 4 + 1            # column slices, row slices, the end

    def soon() -> bool:
        polls.append(1)
        return len(polls) > 10

    with pytest.raises(PlanningCancelled):
        distance_transform(nonzero, soon)


def test_a_grid_without_zeros_is_infinitely_far_from_one():
    assert np.isinf(distance_transform(np.ones((4, 5), dtype=bool))).all()
