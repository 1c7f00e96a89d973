"""The pose-space proof's components, labelled heading bin by heading bin (so the labelling can be cancelled
between bins), connect exactly the cells that one 3-D labelling in the 26-neighbourhood with the heading
axis wrapping round connects."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from namo_bt.planning.cancel import PlanningCancelled
from namo_bt.planning.pose_space import _components


def _reference_components(free: np.ndarray) -> np.ndarray:
    """One 3-D labelling (26-neighbourhood), then the first and last heading bins joined where they touch."""
    labels, n = ndimage.label(free, structure=np.ones((3, 3, 3), dtype=bool))
    parent = list(range(n + 1))

    def find(u: int) -> int:
        while parent[u] != u:
            u = parent[u]
        return u

    wrapped = np.concatenate([labels[-1:], labels[:1]])
    pairs, _ = ndimage.label(wrapped > 0, structure=np.ones((3, 3, 3), dtype=bool))
    for piece in range(1, pairs.max() + 1):
        members = np.unique(wrapped[pairs == piece])
        for u in members[1:]:
            parent[find(int(u))] = find(int(members[0]))
    return np.array([find(u) for u in range(n + 1)])[labels]


@pytest.mark.parametrize("seed", range(6))
def test_bin_by_bin_components_connect_what_one_3d_labelling_connects(seed):
    rng = np.random.default_rng(seed)
    free = rng.random((16, 30, 40)) < 0.32 + 0.02 * seed    # near the percolation threshold: many components
    labels, root = _components(free)
    ours = root[labels]
    ref = _reference_components(free)
    assert ((ours > 0) == free).all()
    cells = np.argwhere(free)
    pick = cells[rng.choice(len(cells), size=600)]
    a, b = pick[:300], pick[300:]
    same_ours = ours[tuple(a.T)] == ours[tuple(b.T)]
    same_ref = ref[tuple(a.T)] == ref[tuple(b.T)]
    assert (same_ours == same_ref).all()
    # and the partitions agree as a whole: one of our components is one reference component
    assert len(np.unique(ours[free])) == len(np.unique(ref[free]))
    assert len(np.unique(ours[free] * (ref.max() + 1) + ref[free])) == len(np.unique(ref[free]))


def test_the_labelling_polls_between_heading_bins():
    free = np.ones((48, 20, 20), dtype=bool)     # 6 blocks of 8 bins: 6 polls labelling, 6 joining
    calls = []

    def cancel() -> bool:
        calls.append(1)
        return len(calls) >= 5

    with pytest.raises(PlanningCancelled):
        _components(free, cancel)
    assert len(calls) == 5


def test_a_label_pair_shared_by_hundreds_of_cells_still_joins_the_blocks():
    """Two heading blocks, each one open 6 x 6 slab, touch across each block border through
    (3*6 - 2)**2 = 256 neighbouring cell pairs, all with the same label pair: merging those repeats must
    keep the link (summed as int8 ones, 256 of them wrapped round to a zero entry and the blocks stayed
    apart)."""
    free = np.ones((16, 6, 6), dtype=bool)
    labels, root = _components(free)
    ids = root[labels]
    assert len(np.unique(ids)) == 1 and ids.min() > 0
