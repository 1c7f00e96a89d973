"""The push search's per-expansion arithmetic, compiled: the world poses of one expansion (the box after each
mode's step, the robot's contact poses after and before it, the pre-contact poses) and the heuristic of the
box poses after the step.

A push search expands thousands of states, each with a dozen modes. As numpy calls on (M, 3) arrays these two
steps cost ~80 µs per expansion, nearly all of it call overhead; compiled (numba, ``nogil``) they cost a few.
They compute the same floating-point values as the numpy expressions they replace (same operations in the
same order, numpy's round-half-even and Python's float modulo), so a search expands the same states and
returns the same plan (checked against the numpy forms in ``tests/test_planning_push_expansion.py``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from namo_bt.planning.ties import LOOKUP_SNAP

_TWO_PI = 2.0 * math.pi

#: compiled at import (or loaded from numba's cache), not inside the first planning call
_COMPOSE_SIG = "float64[:, ::1](float64, float64, float64, float64[:, ::1])"
_HEURISTIC_SIG = ("float64[::1](float64[:, ::1], int64, float64, float64, float64, float64, float64, "
                  "boolean, float64[::1], float64[::1], float64, float64, float64, int64, int64)")


@njit(_COMPOSE_SIG, cache=True, nogil=True)
def compose_pose(x: float, y: float, t: float, local: np.ndarray) -> np.ndarray:
    """World poses (N, 3) of the object-frame poses ``local`` (N, 3) for an object at (x, y, t)."""
    c, s = math.cos(t), math.sin(t)
    n = local.shape[0]
    out = np.empty((n, 3))
    for k in range(n):
        lx, ly = local[k, 0], local[k, 1]
        out[k, 0] = x + c * lx - s * ly
        out[k, 1] = y + s * lx + c * ly
        out[k, 2] = (t + local[k, 2] + math.pi) % _TWO_PI - math.pi
    return out


@njit(cache=True, nogil=True)
def _cell(v: float, origin: float, res: float) -> int:
    """:func:`namo_bt.planning.ties.cell_index` of one coordinate (rounded to LOOKUP_SNAP, half to even)."""
    return int(math.floor((np.rint(v / LOOKUP_SNAP) * LOOKUP_SNAP - origin) / res + 1e-9))


@njit(_HEURISTIC_SIG, cache=True, nogil=True)
def box_heuristic(poses: np.ndarray, n: int, gx: float, gy: float, gyaw: float, alpha: float, turn_scale: float,
                  has_geo: bool, lower: np.ndarray, penalty: np.ndarray, x0: float, y0: float, res: float,
                  nx: int, ny: int) -> np.ndarray:
    """The push search's heuristic of the first ``n`` rows of ``poses``: alpha x max(distance to the goal
    (at least the geodesic field's lower bound, plus its penalty where unreachable), turn x turn_scale)."""
    out = np.empty(n)
    for k in range(n):
        d = math.hypot(gx - poses[k, 0], gy - poses[k, 1])
        if has_geo:
            i = min(max(_cell(poses[k, 1], y0, res), 0), ny - 1)
            j = min(max(_cell(poses[k, 0], x0, res), 0), nx - 1)
            c = i * nx + j
            d = max(d, lower[c]) + penalty[c]
        turn = abs((gyaw - poses[k, 2] + math.pi) % _TWO_PI - math.pi)
        out[k] = alpha * max(d, turn * turn_scale)
    return out
