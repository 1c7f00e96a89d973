"""Orientation-aware proof that no path exists: a coarse (x, y, theta) configuration-space flood fill.

The inscribed-disc test (:func:`~namo_bt.planning.grid.centre_connected`) only knows the footprint's width.
This test also knows its length and heading. Configuration cell (i, j, b) (grid cell x heading bin) is
*possibly free* unless some point surely inside an obstacle lies strictly inside the footprint at *every*
pose of the cell (centre anywhere in the grid cell, heading within half a bin of the bin's). Every free pose
lies in a possibly free cell, and a continuous motion only passes between neighbouring cells
(26-neighbourhood, heading wraps), so start and goal in different connected components of the possibly
free cells prove that no path exists.

With the real polygons (every planning grid has them) the obstacle points are a lattice of half a cell
(cell corners, edge midpoints and centres) tested against the polygons, and the set a cell's poses all
cover is computed per point, exactly for the translations and up to millimetres for the headings (see
:func:`_kernel`): a slot 10 cm narrower than the footprint with its margin is proven closed wherever it
lies against the grid (the old cell-centre test needed about 20 cm). A grid without polygons falls back
to occupied cell centres against the rectangle shrunk by how far a cell's poses move its corners. The maps
are built once per grid and footprint (FFT correlation per heading bin) and only when a search needs them.
"""

from __future__ import annotations

import math
import threading
from collections import OrderedDict

import numpy as np
import shapely
from scipy import fft as sfft
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from namo_bt.geometry import Pose2
from namo_bt.planning.cancel import CancelChecker, check_cancel
from namo_bt.planning.exact import touch_for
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
    if cached is None:
        if grid.exact is not None:
            cached = _possibly_free_exact(grid, footprint, margin, bins, cancel)
        else:
            cached = _possibly_free_cells(grid, footprint, margin, bins, cancel)
        grid.cache[key] = cached
    return cached


def _possibly_free_cells(grid: OccupancyGrid, footprint: tuple[float, float], margin: float, bins: int,
                         cancel: CancelChecker | None) -> np.ndarray:
    """The test on a grid without polygons: occupied cell centres against the rectangle shrunk by how far
    any pose of a configuration cell moves a point of it."""
    shp = grid.shape_for(footprint, margin)
    res = grid.resolution
    half_bin = math.pi / bins
    shrink = res / math.sqrt(2.0) + shp.corner_radius * 2.0 * math.sin(half_bin / 2.0)
    a, b = shp.half_length - shrink, shp.half_width - shrink
    ny, nx = grid.occupied.shape
    out = np.ones((bins, ny, nx), dtype=bool)
    if a > 0 and b > 0:
        r = math.ceil(math.hypot(a, b) / res) + 1
        occ = np.pad(grid.occupied, r, constant_values=True)     # outside the bounds is blocked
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
    return out


def _possibly_free_exact(grid: OccupancyGrid, footprint: tuple[float, float], margin: float, bins: int,
                         cancel: CancelChecker | None) -> np.ndarray:
    """The test on a grid with polygons: obstacle points on the half-cell lattice (see
    :func:`_obstacle_points`) against the set of points that every pose of a configuration cell covers
    (see :func:`_kernel`); one FFT correlation per heading bin sums the four lattice phases."""
    shp = grid.shape_for(footprint, margin)
    res = grid.resolution
    inset = touch_for(margin) + EPS           # a footprint may overlap an obstacle by the touch allowance
    a, b = shp.half_length - inset, shp.half_width - inset
    ny, nx = grid.occupied.shape
    out = np.ones((bins, ny, nx), dtype=bool)
    r = math.ceil(math.hypot(a, b) / res) + 2
    points = _obstacle_points(grid, r)
    # (at least the linear correlation's size, so nothing wraps round; sizes the FFT is fast at)
    shape = tuple(sfft.next_fast_len(n + 2 * r, real=True) for n in points[0].shape)
    spectra = [sfft.rfft2(p.astype(np.float32), s=shape) for p in points]
    kernels = _kernel_spectra(a, b, res, bins, r, shape)
    for k in range((bins + 1) // 2):      # a rectangle at yaw + pi is the same rectangle
        check_cancel(cancel, "pose-space proof")
        total = spectra[0] * kernels[k][0]
        for spectrum, kernel in zip(spectra[1:], kernels[k][1:], strict=True):
            total += spectrum * kernel
        full = sfft.irfft2(total, s=shape)
        out[k] = ~(full[2 * r:2 * r + ny, 2 * r:2 * r + nx] > 0.5)
        if bins % 2 == 0:
            out[k + bins // 2] = out[k]
    return out


#: Obstacle points of the exact test, per cell (x, y in cells from its lower left corner): the corner, the
#: two edge midpoints and the centre make a lattice of half a cell, so that no obstacle boundary lies more
#: than half a cell from a point inside it (cell centres of wholly covered cells lie up to 1.5 cells in).
PHASES = ((0.0, 0.0), (0.5, 0.0), (0.0, 0.5), (0.5, 0.5))
#: Headings sampled across a bin in :func:`_kernel` (the arc between two samples is bounded, see there).
ROTATION_SAMPLES = 9


def _obstacle_points(grid: OccupancyGrid, pad: int) -> list[np.ndarray]:
    """Per phase of PHASES, (ny + 2 pad, nx + 2 pad) bool: lattice point (i, j) of that phase lies in an
    obstacle or outside the bounds (the padding). Points of wholly covered (core) cells are inside; the
    others are tested against each polygon over its bounding box (points on its boundary count)."""
    res = grid.resolution
    xmin, ymin, xmax, ymax = grid.bounds
    ny, nx = grid.occupied.shape
    out = []
    for fx, fy in PHASES:
        inside = grid.core.copy()
        for poly in grid.exact.polygons:
            x0, y0, x1, y1 = poly.bounds
            j0, j1 = max(0, math.ceil((x0 - xmin) / res - fx)), min(nx - 1, math.floor((x1 - xmin) / res - fx))
            i0, i1 = max(0, math.ceil((y0 - ymin) / res - fy)), min(ny - 1, math.floor((y1 - ymin) / res - fy))
            if j1 < j0 or i1 < i0:
                continue
            px = xmin + (np.arange(j0, j1 + 1) + fx) * res
            py = ymin + (np.arange(i0, i1 + 1) + fy) * res
            inside[i0:i1 + 1, j0:j1 + 1] |= shapely.intersects_xy(poly, px[None, :], py[:, None])
        px = xmin + (np.arange(nx) + fx) * res
        py = ymin + (np.arange(ny) + fy) * res
        outside = (py[:, None] > ymax) | (px[None, :] > xmax)     # the last row/column may stick out
        out.append(np.pad(inside | outside, pad, constant_values=True))
    return out


#: Kernel spectra kept (see :func:`_kernel_spectra`): the last map shape and footprint's (40-60 MB; the world
#: variants of one planning call share one map shape).
KERNEL_SPECTRA_KEPT = 1
_KERNEL_SPECTRA: OrderedDict = OrderedDict()
_KERNEL_SPECTRA_LOCK = threading.Lock()       # planning may run in a worker thread beside another


def _kernel_spectra(a: float, b: float, res: float, bins: int, r: int, shape: tuple[int, int]) -> list:
    """Per heading bin (the first half), the spectra of the four phases' flipped kernels at ``shape``: they
    depend on the footprint and map shape only, so the many world variants of one map share them."""
    key = (round(a, 9), round(b, 9), res, bins, r, shape)
    with _KERNEL_SPECTRA_LOCK:
        found = _KERNEL_SPECTRA.get(key)
        if found is not None:
            _KERNEL_SPECTRA.move_to_end(key)
            return found
    found = [[_padded_spectrum(_kernel(a, b, res, 2.0 * math.pi * k / bins, math.pi / bins, r, phase)[::-1, ::-1],
                               shape) for phase in PHASES] for k in range((bins + 1) // 2)]
    with _KERNEL_SPECTRA_LOCK:
        while len(_KERNEL_SPECTRA) >= KERNEL_SPECTRA_KEPT:
            _KERNEL_SPECTRA.popitem(last=False)
        _KERNEL_SPECTRA[key] = found
    return found


def _padded_spectrum(kernel: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """``rfft2(kernel, s=shape)`` for a small kernel: the row transforms of the zero rows are skipped."""
    return sfft.fft(sfft.rfft(kernel, n=shape[1], axis=1), n=shape[0], axis=0)


def _kernel(a: float, b: float, res: float, yaw: float, half_bin: float, r: int,
            phase: tuple[float, float]) -> np.ndarray:
    """(2r+1, 2r+1) float32: 1 where a lattice point of ``phase`` at cell offset (u - r, v - r) lies strictly
    inside the (2a x 2b) rectangle at every pose of the configuration cell (centre anywhere in the cell,
    heading within ``half_bin`` of ``yaw``).

    For a fixed heading the points a cell's poses see form the point minus the cell square, whose images
    are the convex hull of its four corners' images: testing the corners suffices for the convex
    rectangle. Headings are sampled; between two samples a point of radius rho moves at most
    rho * 2 sin(step / 4) from the nearer one, and the rectangle is shrunk by that much."""
    off = np.arange(-r, r + 1, dtype=float)
    qx = ((off[None, :] + phase[0] - 0.5) * res)[None]       # (1, 1, 2r+1): offsets of the lattice points
    qy = ((off[:, None] + phase[1] - 0.5) * res)[None]       # (1, 2r+1, 1)
    step = 2.0 * half_bin / (ROTATION_SAMPLES - 1)
    slack = (np.hypot(qx, qy) + res / math.sqrt(2.0)) * 2.0 * math.sin(step / 4.0)
    theta = yaw + np.linspace(-half_bin, half_bin, ROTATION_SAMPLES)
    corner = np.array([-0.5, 0.5]) * res
    c = np.repeat(np.cos(theta), 4)[:, None, None]            # every (heading sample, square corner)
    s = np.repeat(np.sin(theta), 4)[:, None, None]
    tx = np.tile(np.repeat(corner, 2), ROTATION_SAMPLES)[:, None, None]
    ty = np.tile(np.tile(corner, 2), ROTATION_SAMPLES)[:, None, None]
    dx, dy = qx - tx, qy - ty
    ok = ((np.abs(c * dx + s * dy) < a - slack) & (np.abs(c * dy - s * dx) < b - slack)).all(axis=0)
    return ok.astype(np.float32)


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


def _labels_key(footprint: tuple[float, float], margin: float, bins: int) -> tuple:
    return ("_pose_space_labels", float(footprint[0]), float(footprint[1]), float(margin), bins)


def known_disconnected(grid: OccupancyGrid, a: Pose2, b: Pose2, footprint: tuple[float, float],
                       margin: float) -> bool:
    """True when an earlier query already built this grid's proof for the footprint and it shows that no
    motion joins ``a`` and ``b``; False when it shows nothing or was never built (nothing is built here).
    The proof costs 0.1-0.3 s to build and is kept with the grid, so a later query on the same grid (an
    approach in the world where the route was just proven closed) gets its answer before any search."""
    bins = heading_bins(grid)
    if grid.cache.get(_labels_key(footprint, margin, bins)) is None:
        return False
    return not pose_space_connected(grid, a, b, footprint, margin, bins)


def pose_space_connected(grid: OccupancyGrid, a: Pose2, b: Pose2, footprint: tuple[float, float],
                         margin: float, bins: int | None = None, cancel: CancelChecker | None = None) -> bool:
    """False only when no collision-free motion can join poses ``a`` and ``b`` (see module docstring);
    ``bins`` defaults to :func:`heading_bins` of the grid."""
    bins = bins or heading_bins(grid)
    key = _labels_key(footprint, margin, bins)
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
