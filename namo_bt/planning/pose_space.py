"""Orientation-aware proof that no path exists: a coarse (x, y, theta) configuration-space flood fill.

The inscribed-disc test (:func:`~namo_bt.planning.grid.centre_connected`) only knows the footprint's width.
This test also knows its length and heading: configuration cell (i, j, b) (grid cell x heading bin) is
*possibly free* unless an occupied cell centre (a cell surely inside an obstacle, when the grid has exact
polygons: :attr:`~namo_bt.planning.grid.OccupancyGrid.core`) lies strictly inside the footprint rectangle at the cell
centre and bin heading, shrunk by how far any pose of the cell can move a point of the rectangle
(half a cell diagonal + corner radius x half a bin). Every free pose lies in a possibly free cell, and a
continuous motion only passes between neighbouring cells (26-neighbourhood, heading wraps), so start and
goal in different connected components of the possibly free cells prove that no path exists. The maps are
built once per grid and footprint (FFT dilation per heading bin) and only when a search needs them.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from namo_bt.geometry import Pose2
from namo_bt.planning.cancel import CancelChecker, check_cancel
from namo_bt.planning.grid import EPS, OccupancyGrid

#: Heading bins of the configuration-space maps.
HEADING_BINS = 64
#: Configuration cells (bins x grid cells) a proof may use: a large map gets fewer (coarser, still sound)
#: heading bins, so that a 30 x 30 m map costs what a 14 x 9 m one does (~3 M cells, ~15 MB of labels).
MAX_CONFIG_CELLS = 3_300_000
#: Heading bins labelled in one call (see :func:`_components`): an eighth of a full map's labelling.
LABEL_BLOCK_BINS = 8


def heading_bins(grid: OccupancyGrid) -> int:
    """HEADING_BINS, fewer (even, at least 16) when the grid is large (see MAX_CONFIG_CELLS)."""
    cells = grid.occupied.size
    if cells * HEADING_BINS <= MAX_CONFIG_CELLS:
        return HEADING_BINS
    return max(16, 2 * int(MAX_CONFIG_CELLS / cells / 2))


def _dilate(spectrum: np.ndarray, shape: tuple[int, int], kernel: np.ndarray, out_shape: tuple[int, int]
            ) -> np.ndarray:
    """Cells whose kernel-shaped neighbourhood contains an occupied cell ('same' size, FFT), given the
    occupancy's spectrum at the full linear-convolution ``shape``."""
    full = np.fft.irfft2(spectrum * np.fft.rfft2(kernel, s=shape), s=shape)
    ry, rx = kernel.shape[0] // 2, kernel.shape[1] // 2
    return full[ry:ry + out_shape[0], rx:rx + out_shape[1]] > 0.5


def possibly_free(grid: OccupancyGrid, footprint: tuple[float, float], margin: float,
                  bins: int = HEADING_BINS, cancel: CancelChecker | None = None) -> np.ndarray:
    """(bins, ny, nx) bool: configuration cells that may contain a free pose (a superset, see module doc);
    ``cancel`` is polled once per heading bin."""
    key = ("_pose_space", float(footprint[0]), float(footprint[1]), float(margin), bins)
    cached = grid.cache.get(key)
    if cached is not None:
        return cached
    shp = grid.shape_for(footprint, margin)
    res = grid.resolution
    half_bin = math.pi / bins
    shrink = res / math.sqrt(2.0) + shp.corner_radius * 2.0 * math.sin(half_bin / 2.0)
    a, b = shp.half_length - shrink, shp.half_width - shrink
    ny, nx = grid.occupied.shape
    out = np.ones((bins, ny, nx), dtype=bool)
    if a > 0 and b > 0:
        r = math.ceil(math.hypot(a, b) / res) + 1
        # cells surely inside an obstacle (with exact polygons, an occupied cell may be mostly free)
        sure = grid.core if grid.core is not None else grid.occupied
        occ = np.pad(sure, r, constant_values=True)     # outside the bounds is blocked
        shape = (occ.shape[0] + 2 * r, occ.shape[1] + 2 * r)
        spectrum = np.fft.rfft2(occ.astype(np.float32), s=shape)
        off = np.arange(-r, r + 1) * res
        gx, gy = np.meshgrid(off, off)
        for k in range((bins + 1) // 2):      # a rectangle at yaw + pi is the same rectangle
            check_cancel(cancel, "pose-space proof")
            yaw = 2.0 * math.pi * k / bins
            c, s = math.cos(yaw), math.sin(yaw)
            lx, ly = c * gx + s * gy, -s * gx + c * gy
            # kernel[u, v] = 1 where an occupied centre at offset (u, v) lies inside the shrunk rectangle
            # (centrally symmetric, so the flip of the convolution does not matter)
            kernel = ((np.abs(lx) < a - EPS) & (np.abs(ly) < b - EPS)).astype(np.float32)
            out[k] = ~_dilate(spectrum, shape, kernel, occ.shape)[r:r + ny, r:r + nx]
            if bins % 2 == 0:
                out[k + bins // 2] = out[k]
    grid.cache[key] = out
    return out


def _components(free: np.ndarray, cancel: CancelChecker | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Connected components of ``free`` in the 26-neighbourhood, the heading axis (0) wrapping round:
    ``(labels, root)``, where ``labels[k, i, j]`` is 0 outside ``free`` and two cells are connected
    exactly when ``root[labels]`` agree (and is non-zero).

    One 3-D labelling of a large map is a single ~150-250 ms call that cannot be interrupted, so the
    heading bins are labelled in blocks of :data:`LABEL_BLOCK_BINS`, ``cancel`` polled between blocks,
    and each block's components are joined to the next block's (the last to the first) wherever they
    touch across the block border."""
    bins = free.shape[0]
    labels = np.zeros(free.shape, dtype=np.int32)
    count = 0
    starts = range(0, bins, LABEL_BLOCK_BINS)
    for k in starts:
        check_cancel(cancel, "pose-space proof")
        block, m = ndimage.label(free[k:k + LABEL_BLOCK_BINS], structure=np.ones((3, 3, 3), dtype=bool))
        labels[k:k + LABEL_BLOCK_BINS] = np.where(block > 0, block + count, 0)
        count += m
    rows, cols = [np.zeros(0, dtype=np.int32)], [np.zeros(0, dtype=np.int32)]
    if len(starts) > 1:
        for k in starts:
            check_cancel(cancel, "pose-space proof")
            u, v = _touching(labels[(k - 1) % bins], labels[k], count + 1)
            rows.append(u)
            cols.append(v)
    u, v = np.concatenate(rows), np.concatenate(cols)
    graph = coo_matrix((np.ones(len(u), dtype=np.int32), (u, v)), shape=(count + 1, count + 1))
    _, comp = connected_components(graph, directed=False)
    root = comp.astype(np.int64) + 1
    root[0] = 0
    return labels, root


def _touching(first: np.ndarray, second: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray]:
    """The distinct label pairs (u in ``first``, v in ``second``) on 8-neighbouring cells of two bins."""
    ny, nx = first.shape
    us, vs = [], []
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            a = first[max(0, di):ny + min(0, di), max(0, dj):nx + min(0, dj)]
            b = second[max(0, -di):ny + min(0, -di), max(0, -dj):nx + min(0, -dj)]
            both = (a > 0) & (b > 0)
            us.append(a[both])
            vs.append(b[both])
    u, v = np.concatenate(us), np.concatenate(vs)
    # tocsr() merges repeated pairs by summing their entries: int32 ones, so thousands of cells sharing one
    # label pair cannot wrap round to a zero entry (int8 ones did at 256)
    pairs = coo_matrix((np.ones(len(u), dtype=np.int32), (u, v)), shape=(size, size)).tocsr()
    r, c = pairs.nonzero()
    return r.astype(np.int32), c.astype(np.int32)


def pose_space_connected(grid: OccupancyGrid, a: Pose2, b: Pose2, footprint: tuple[float, float],
                         margin: float, bins: int | None = None, cancel: CancelChecker | None = None) -> bool:
    """False only when no collision-free motion can join poses ``a`` and ``b`` (see module docstring);
    ``bins`` defaults to :func:`heading_bins` of the grid."""
    bins = bins or heading_bins(grid)
    key = ("_pose_space_labels", float(footprint[0]), float(footprint[1]), float(margin), bins)
    found = grid.cache.get(key)
    if found is None:
        free = possibly_free(grid, footprint, margin, bins, cancel)
        check_cancel(cancel, "pose-space proof")
        found = grid.cache[key] = _components(free, cancel)
    labels, root = found
    ny, nx = grid.occupied.shape

    def label(p: Pose2) -> int:
        i = math.floor((p.y - grid.bounds[1]) / grid.resolution)
        j = math.floor((p.x - grid.bounds[0]) / grid.resolution)
        if not (0 <= i < ny and 0 <= j < nx):
            return 0
        k = round(p.yaw / (2.0 * math.pi / bins)) % bins
        return int(root[labels[k, i, j]])

    la, lb = label(a), label(b)
    return bool(la) and la == lb
