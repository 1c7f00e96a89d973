"""Footprint queries of a grid with polygons, compiled as one pass: the distance filter, then the exact test.

:meth:`namo_bt.planning.grid.OccupancyGrid.poses_free` sorts poses with the distance filter
(:mod:`namo_bt.planning.footprint_filter`) and gives the undecided ones to the exact rectangle-vs-polygon
test (:mod:`namo_bt.planning.rect_polygon`). Done as two compiled calls glued by numpy (index arrays,
fancy indexing, a memo keyed by pose tuples), the glue cost more than both tests: ~87 µs per call of a
handful of poses, tens of thousands of calls per plan. Here both run per pose in one call. The arithmetic is
that of the two separate tests, operand for operand (the filter's cos and sin are numpy's, given by the
caller; the exact test computes its own, as :func:`~namo_bt.planning.rect_polygon.rect_free_at` always
has), so every verdict is the same as before (tested against the two-step path).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from namo_bt.planning.footprint_filter import BLOCKED, FREE, filter_pose
from namo_bt.planning.rect_polygon import rect_free_at


@njit(cache=True, nogil=True)
def _inside(px, py, bounds):
    return bounds[0] <= px <= bounds[2] and bounds[1] <= py <= bounds[3]


@njit(cache=True, nogil=True)
def poses_free_compiled(poses, c, s, grid_bounds, inv, offset, width, offsets, n_discs, flat_dist, core_dist,
                        disc_clear, sure, major_is_heading, hl, hw, exact_bounds, x, y, ring_start, poly_start,
                        boxes, out):
    """out[p]: the footprint at pose p is free (outside the grid bounds: blocked; filter-free: free;
    filter-blocked: blocked; otherwise the exact test of half extents ``hl``, ``hw``)."""
    r = np.empty((4, 2))
    for p in range(poses.shape[0]):
        px, py = poses[p, 0], poses[p, 1]
        if not _inside(px, py, grid_bounds):
            out[p] = False
            continue
        code = filter_pose(px, py, c[p], s[p], grid_bounds[0], grid_bounds[1], inv, offset, width, offsets,
                           n_discs, flat_dist, core_dist, disc_clear, sure, major_is_heading)
        if code & FREE:
            out[p] = True
        elif code & BLOCKED:
            out[p] = False
        else:
            out[p] = rect_free_at(px, py, poses[p, 2], hl, hw, exact_bounds, x, y, ring_start, poly_start, boxes, r)


@njit(cache=True, nogil=True)
def all_free_compiled(poses, c, s, grid_bounds, inv, offset, width, offsets, n_discs, flat_dist, core_dist,
                      disc_clear, sure, major_is_heading, hl, hw, exact_bounds, x, y, ring_start, poly_start,
                      boxes, open_):
    """Whether every pose is free: first the filter over all poses (stop at the first outside or
    filter-blocked one, as it is cheap), then the exact test of the undecided ones in order (stop at the
    first blocked one). ``open_`` (N,) is scratch space."""
    for p in range(poses.shape[0]):
        px, py = poses[p, 0], poses[p, 1]
        if not _inside(px, py, grid_bounds):
            return False
        code = filter_pose(px, py, c[p], s[p], grid_bounds[0], grid_bounds[1], inv, offset, width, offsets,
                           n_discs, flat_dist, core_dist, disc_clear, sure, major_is_heading)
        if code & BLOCKED:
            return False
        open_[p] = code == 0
    r = np.empty((4, 2))
    for p in range(poses.shape[0]):
        if open_[p] and not rect_free_at(poses[p, 0], poses[p, 1], poses[p, 2], hl, hw, exact_bounds, x, y,
                                         ring_start, poly_start, boxes, r):
            return False
    return True
