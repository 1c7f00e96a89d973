"""Euclidean distance transforms computed in slices, so that a planning call stays cancellable.

The planners' clearance fields (the occupancy grid's distance and core-distance fields, the push search's
clearance maps) are Euclidean distance transforms. scipy's ``distance_transform_edt`` is one call that holds
the GIL: on a 24 x 22 m room at 5 cm it runs for 30-60 ms of CPU during which the cancel checker (issue 17:
a halted planning leaf stops within 50 ms of CPU) cannot run.

Here the exact transform (Felzenszwalb and Huttenlocher's separable algorithm: a 1-D distance down each
column, then the lower envelope of parabolas along each row) is compiled with numba (``nogil``) and runs
:data:`LINES_PER_SLICE` columns or rows at a time, polling the cancel checker between slices. Squared
distances are integers, computed exactly, and the returned distance is their square root as scipy's is, so
the result is scipy's bit for bit (tested on random grids).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from namo_bt.planning.cancel import CancelChecker, check_cancel

#: Columns (first pass) or rows (second pass) transformed between two polls of the cancel checker.
LINES_PER_SLICE = 128
#: Squared distance of a cell with no obstacle in its column (larger than any real one).
_FAR = 1e30

_COLUMNS_SIG = "void(boolean[:, ::1], float64[:, ::1], int64, int64)"
_ROWS_SIG = "void(float64[:, ::1], float64[:, ::1], int64, int64, int64[::1], float64[::1])"


@njit(_COLUMNS_SIG, cache=True, nogil=True)
def _columns(nonzero, g, c0, c1):
    """g[:, c0:c1] = squared distance to the nearest zero of ``nonzero`` in the same column."""
    ny = nonzero.shape[0]
    for j in range(c0, c1):
        d = -1
        for i in range(ny):
            if not nonzero[i, j]:
                d = 0
            elif d >= 0:
                d += 1
            g[i, j] = _FAR if d < 0 else float(d)
        d = -1
        for i in range(ny - 1, -1, -1):
            if not nonzero[i, j]:
                d = 0
            elif d >= 0:
                d += 1
            if d >= 0 and d < g[i, j]:
                g[i, j] = float(d)
        for i in range(ny):
            if g[i, j] < _FAR:
                g[i, j] = g[i, j] * g[i, j]


@njit(_ROWS_SIG, cache=True, nogil=True)
def _rows(g, out, r0, r1, v, z):
    """out[r0:r1] = exact squared distance: per row, the lower envelope of the parabolas
    (x - q)^2 + g[row, q] (``v``, ``z``: work arrays of the row's length and one more)."""
    nx = g.shape[1]
    for r in range(r0, r1):
        k = -1
        for q in range(nx):
            fq = g[r, q]
            if fq >= _FAR:
                continue
            s = -np.inf            # where parabola q starts to be the lowest (against the envelope's last)
            while k >= 0:
                p = v[k]
                s = ((fq + q * q) - (g[r, p] + p * p)) / (2.0 * (q - p))
                if s > z[k]:
                    break
                k -= 1             # parabola p is nowhere the lowest
                s = -np.inf
            k += 1
            v[k] = q
            z[k] = s
            z[k + 1] = np.inf
        if k < 0:
            for q in range(nx):
                out[r, q] = _FAR
            continue
        j = 0
        for q in range(nx):
            while z[j + 1] < q:
                j += 1
            p = v[j]
            out[r, q] = (q - p) * (q - p) + g[r, p]


def distance_transform(nonzero: np.ndarray, cancel: CancelChecker | None = None,
                       where: str = "distance field") -> np.ndarray:
    """Euclidean distance (in cells) from every cell to the nearest zero of ``nonzero`` (as
    ``scipy.ndimage.distance_transform_edt``; infinite everywhere when there is no zero), ``cancel``
    polled every :data:`LINES_PER_SLICE` lines."""
    nonzero = np.ascontiguousarray(nonzero, dtype=bool)
    if nonzero.ndim != 2:
        raise ValueError("distance_transform takes a 2-D array")
    ny, nx = nonzero.shape
    g = np.empty((ny, nx), dtype=np.float64)
    for c in range(0, nx, LINES_PER_SLICE):
        check_cancel(cancel, where)
        _columns(nonzero, g, c, min(nx, c + LINES_PER_SLICE))
    out = np.empty_like(g)
    v = np.empty(max(nx, 1), dtype=np.int64)
    z = np.empty(max(nx, 1) + 1, dtype=np.float64)
    for r in range(0, ny, LINES_PER_SLICE):
        check_cancel(cancel, where)
        _rows(g, out, r, min(ny, r + LINES_PER_SLICE), v, z)
    check_cancel(cancel, where)
    out[out >= _FAR] = np.inf
    return np.sqrt(out, out=out)
