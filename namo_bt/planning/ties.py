"""Robust tie-breaking of the planner's choices between options of (nearly) equal cost.

A simulator reports poses a fraction of a millimetre off the scene's; costs then move by ~1e-3. A choice
by the raw cost (``min``, ``sort``) between options that cost the same (a box pushed left or right of a
corridor, two reference paths round a symmetric obstacle) flips on that noise. Costs closer than
:data:`COST_TIE` count as equal here, and the tie goes to the option with the smaller key: a key that does
not move with the noise (a candidate's lattice index, a hypothesis's or path's index).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, TypeVar

import numpy as np

T = TypeVar("T")

#: Costs (J_man, J_total, path length in m) closer than this are a tie: 1 cm of travel, ten times the
#: cost noise of a scene moved by 0.5 mm / 0.05 deg.
COST_TIE = 0.01


def rank_with_ties(items: Sequence[T], costs: Sequence[float], keys: Sequence[Any]) -> list[T]:
    """``items`` cheapest first, where the items within COST_TIE of the cheapest one left are a tie group,
    ordered by ``keys``; then the next group, and so on."""
    left = sorted(range(len(items)), key=lambda i: (costs[i], keys[i]))
    out: list[T] = []
    while left:
        cut = costs[left[0]] + COST_TIE
        group = [i for i in left if costs[i] <= cut]
        out += [items[i] for i in sorted(group, key=lambda i: keys[i])]
        left = [i for i in left if costs[i] > cut]
    return out



#: Resolution (m) at which positions are rounded before a raster cell is looked up for them.
LOOKUP_SNAP = 0.01


def cell_index(v, origin: float, res: float):
    """Index of the raster cell (size ``res`` from ``origin``) of the coordinate(s) ``v``, taken at ``v``
    rounded to LOOKUP_SNAP. Scenes on round coordinates put lattice points and box centres exactly on cell
    borders, where a point 0.1 mm off would see the neighbouring cell (another heuristic value, another
    geodesic distance, another search); rounded first, it sees the same cell. Scalars give an int, arrays
    an int64 array (neither clipped to the raster)."""
    if isinstance(v, float | int):
        # the scalar path of the searches' inner loops: Python's round() rounds half to even as np.round
        # does, so the cell is the same as the array path's, at a tenth of the cost
        return math.floor((round(v / LOOKUP_SNAP) * LOOKUP_SNAP - origin) / res + 1e-9)
    snapped = np.round(np.asarray(v, dtype=float) / LOOKUP_SNAP) * LOOKUP_SNAP
    idx = np.floor((snapped - origin) / res + 1e-9).astype(np.int64)
    return int(idx) if idx.ndim == 0 else idx
