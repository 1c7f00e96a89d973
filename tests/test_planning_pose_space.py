"""The pose-space proof: it proves closed a slot 10 cm narrower than the footprint, never rules
out a free pose, and its components, labelled heading bin by heading bin (so the labelling can be cancelled
between bins), connect exactly the cells that one 3-D labelling in the 26-neighbourhood with the heading
axis wrapping round connects."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import ndimage
from shapely import affinity
from shapely.geometry import box
from shapely.ops import unary_union

from namo_bt.geometry import Pose2
from namo_bt.planning.cancel import PlanningCancelled
from namo_bt.planning.grid import OccupancyGrid
from namo_bt.planning.hybrid_astar import NO_POSE_PATH, plan_hybrid_astar
from namo_bt.planning.navigation import plan_path
from namo_bt.planning.pose_space import (
    HEADING_BINS,
    _components,
    known_disconnected,
    pose_space_connected,
    possibly_free,
)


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


FOOTPRINT, MARGIN = (0.9, 0.6), 0.05      # grown by the margin: 1.0 x 0.7 m


def _two_rooms(slot: float, centre: float = 2.0) -> OccupancyGrid:
    """Two rooms joined by a slot of width ``slot`` in a 0.2 m wall (x = 3 .. 3.2)."""
    walls = [box(3.0, 0.0, 3.2, centre - slot / 2.0), box(3.0, centre + slot / 2.0, 3.2, 4.0)]
    return OccupancyGrid.from_polygons((0, 0, 6, 4), walls, 0.05)


@pytest.mark.parametrize("offset", [0.0, 0.013, 0.027, 0.041])
def test_a_slot_ten_centimetres_narrower_than_the_footprint_is_proven_closed(offset):
    """The footprint with its margin is 0.7 m wide: a 0.6 m slot is closed by 10 cm, wherever it lies against
    the grid. Wholly covered cell centres against a rectangle shrunk by a cell diagonal and the corners'
    swing could not show it (the search then ran to its budget and a sampling fallback); the half-cell
    lattice of polygon points against what a cell's poses really cover does."""
    grid = _two_rooms(0.60, centre=2.0 + offset)
    a, b = Pose2(1.5, 2.0, 0.0), Pose2(4.5, 2.0, 0.0)
    assert not pose_space_connected(grid, a, b, FOOTPRINT, MARGIN)
    res = plan_path(grid, a, b, FOOTPRINT, MARGIN, time_limit=600.0)
    assert res.status == "no_path"


def _l_corridor(width: float) -> OccupancyGrid:
    """Room A (x < 3) and room B (y > 4.5, east of a wall at x = 3 .. 3.2) joined only by an L-shaped corridor
    of ``width`` (east along y = 1, then north along x = 5): as wide as the footprint with its margin, too
    tight for it to turn the corner, which the inscribed disc passes and only the pose-space proof closes."""
    corridor = unary_union([box(3.0, 1.0, 5.0 + width, 1.0 + width), box(5.0, 1.0, 5.0 + width, 4.5)])
    solid = box(3.0, 0.0, 8.0, 4.5).difference(corridor)
    return OccupancyGrid.from_polygons((0, 0, 8, 6), list(getattr(solid, "geoms", [solid])) + [box(3.0, 4.5, 3.2, 6.0)],
                                       0.05)


def test_a_second_query_on_a_grid_whose_proof_is_built_is_answered_before_any_search():
    """The proof is kept with the grid: a later query across the closed corner (another start, another goal)
    is proven closed before Hybrid A* expands a node (it used to expand its lattice to the budget first,
    ~0.3 s, as on namosim's willow_garage_multi_shape), with the same answer."""
    grid = _l_corridor(0.71)
    first = plan_hybrid_astar(grid, Pose2(1.5, 3.0, 0.0), Pose2(5.5, 5.3, 0.0), FOOTPRINT, MARGIN, 600.0)
    assert (first.status, first.reason) == ("no_path", NO_POSE_PATH) and first.expansions > 1000
    a, b = Pose2(1.0, 1.0, 0.5), Pose2(6.5, 5.2, 1.0)
    assert known_disconnected(grid, a, b, FOOTPRINT, MARGIN)
    assert not known_disconnected(grid, a, Pose2(1.5, 5.0, 1.0), FOOTPRINT, MARGIN)      # same room
    second = plan_hybrid_astar(grid, a, b, FOOTPRINT, MARGIN, 600.0)
    assert (second.status, second.expansions, second.reason) == ("no_path", 0, NO_POSE_PATH)
    # a grid whose proof was never built shows nothing, and builds nothing
    fresh = _l_corridor(0.71)
    assert not known_disconnected(fresh, a, b, FOOTPRINT, MARGIN)
    assert not any(isinstance(k, tuple) and k[:1] == ("_pose_space_labels",) for k in fresh.cache)


def test_a_slot_the_footprint_fits_stays_connected_and_is_driven_through():
    grid = _two_rooms(0.74, centre=2.013)
    a, b = Pose2(1.5, 2.0, 0.0), Pose2(4.5, 2.0, 0.0)
    assert pose_space_connected(grid, a, b, FOOTPRINT, MARGIN)
    res = plan_path(grid, a, b, FOOTPRINT, MARGIN, time_limit=600.0)
    assert res.ok and grid.path_free(res.path, FOOTPRINT, MARGIN)


@pytest.mark.parametrize("seed", range(3))
def test_the_polygon_proof_never_rules_out_a_free_pose_among_rotated_boxes(seed):
    """Soundness on clutter: every free pose (exact test, touch allowance included) of 200 000 drawn at
    random, the bounds' edges too, lies in a possibly free cell, at the full and a coarse heading count."""
    rng = np.random.default_rng(seed)
    polys = []
    for _ in range(14):
        w, h = rng.uniform(0.1, 1.2, 2)
        shape = affinity.rotate(box(-w / 2, -h / 2, w / 2, h / 2), rng.uniform(0, 180))
        polys.append(affinity.translate(shape, *rng.uniform(0, [6, 5])))
    bounds = (0.0, 0.0, 6.0 + rng.uniform(0, 0.04), 5.0 + rng.uniform(0, 0.04))
    grid = OccupancyGrid.from_polygons(bounds, polys, 0.05)
    n = 200_000
    poses = np.column_stack([rng.uniform(0, bounds[2], n), rng.uniform(0, bounds[3], n),
                             rng.uniform(-math.pi, math.pi, n)])
    free = grid.poses_free(poses, FOOTPRINT, MARGIN)
    assert free.sum() > 20_000
    i = np.floor(poses[:, 1] / 0.05).astype(int)
    j = np.floor(poses[:, 0] / 0.05).astype(int)
    for bins in (HEADING_BINS, 16):
        pf = possibly_free(grid, FOOTPRINT, MARGIN, bins)
        k = np.rint(poses[:, 2] / (2 * math.pi / bins)).astype(int) % bins
        assert pf[k, i, j][free].all()
        assert pf.mean() < 0.5                        # and it rules out much of the blocked space
