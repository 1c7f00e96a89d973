"""The distance-filter pass of the occupancy grid's footprint queries, compiled.

:meth:`namo_bt.planning.grid.OccupancyGrid.poses_free` first sorts poses with two distance-field look-ups
per point of the footprint's axis: *free* when every covering disc is clear of occupied cells, *blocked*
when an inscribed disc reaches a cell surely inside an obstacle; only the rest get the exact test. Written
with numpy, one call on a handful of poses spent ~170 µs building a dozen small temporary arrays (the
planners make tens of thousands of such calls); compiled, the same arithmetic runs per pose and stops at the
first disc that decides. Every value is computed with the same operations in the same order as the numpy
version (products and sums of the same float64 operands, truncation to the cell index), so the verdicts
are the same bit for bit (tested against that version).
"""

from __future__ import annotations

import numpy as np
from numba import njit

_SIGNATURE = ("void(float64[:], float64[:], float64[:], float64[:], float64, float64, float64, float64, int64, "
              "float64[::1], int64, float64[::1], float64[::1], float64, float64, boolean, boolean[::1], "
              "boolean[::1])")


#: :func:`filter_pose` verdict bits (both clear: undecided, the exact test decides).
FREE = 1
BLOCKED = 2


@njit(cache=True, nogil=True)
def filter_pose(px, py, c, s, xmin, ymin, inv, offset, width, offsets, n_discs, flat_dist, core_dist,
                disc_clear, sure, major_is_heading):
    """FREE when every covering disc (the first ``n_discs`` ``offsets`` along the major axis) has distance
    >= ``disc_clear``, or'ed with BLOCKED when an inscribed disc (the other offsets) has core distance
    < ``sure``: the verdict of one pose at (px, py) heading (c, s)."""
    if major_is_heading:
        ax, ay = c * inv, s * inv
    else:
        ax, ay = -s * inv, c * inv
    bx = (px - xmin) * inv + offset
    by = (py - ymin) * inv + offset
    code = FREE
    for m in range(n_discs):
        k = int(by + offsets[m] * ay) * width + int(bx + offsets[m] * ax)
        if not flat_dist[k] >= disc_clear:
            code = 0
            break
    for m in range(n_discs, offsets.shape[0]):
        k = int(by + offsets[m] * ay) * width + int(bx + offsets[m] * ax)
        if core_dist[k] < sure:
            return code | BLOCKED
    return code


@njit(_SIGNATURE, cache=True, nogil=True)
def classify_poses(x, y, c, s, xmin, ymin, inv, offset, width, offsets, n_discs, flat_dist, core_dist,
                   disc_clear, sure, major_is_heading, free, blocked):
    """free[p], blocked[p]: the :func:`filter_pose` verdict of each pose."""
    for p in range(x.shape[0]):
        code = filter_pose(x[p], y[p], c[p], s[p], xmin, ymin, inv, offset, width, offsets, n_discs, flat_dist,
                           core_dist, disc_clear, sure, major_is_heading)
        free[p] = (code & FREE) != 0
        blocked[p] = (code & BLOCKED) != 0


def classify(x: np.ndarray, y: np.ndarray, yaw: np.ndarray, xmin: float, ymin: float, inv: float,
             offset: float, width: int, offsets: np.ndarray, n_discs: int, flat_dist: np.ndarray,
             core_dist: np.ndarray, disc_clear: float, sure: float, major_is_heading: bool
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(free, blocked, cos, sin) of poses at ``x, y, yaw`` (see :func:`classify_poses`); cos and sin are
    numpy's, as the exact tests that follow use them."""
    c, s = np.cos(yaw), np.sin(yaw)
    n = len(x)
    free = np.empty(n, dtype=bool)
    blocked = np.empty(n, dtype=bool)
    classify_poses(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64), c, s, float(xmin),
                   float(ymin), float(inv), float(offset), int(width), np.ascontiguousarray(offsets, dtype=np.float64),
                   int(n_discs), flat_dist, core_dist, float(disc_clear), float(sure), bool(major_is_heading),
                   free, blocked)
    return free, blocked, c, s
