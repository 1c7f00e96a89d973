"""Where the robot can get to, on a raster, as the navigation planner would let it.

A route keeps the safety margin all the way, except for its two ends: a start or a goal inside the
margin is left (entered) along a short margin-relaxed motion (:mod:`namo_bt.planning.escape`). So the
robot's reachable region is the part of the map that keeps the margin and is connected to the robot,
plus the cells a relaxed end motion can reach from it. A gap the bare robot fits, but not with its
margin, is passed by no route: a box face behind such a gap is not approachable, whatever the bare
footprint's clearance says (a pushing plan that counted on it would fail at the approach, pose by pose).

The test stays optimistic, as a pruning test must: it uses the footprint's inscribed disc (a rectangle
needs at least its width, plus twice the margin, to pass a gap), less the raster's growth of obstacles,
and lets the relaxed ends reach as far as the longest escape motion along any 8-connected path.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from namo_bt.planning.escape import ESCAPE_DISTANCES

#: 8-connected neighbourhood of a geodesic dilation step (optimistic: diagonal steps count as one cell)
_EIGHT = ndimage.generate_binary_structure(2, 2)


def reach_cells(resolution: float) -> int:
    """Dilation steps that cover the longest margin-relaxed end motion (m) on a raster of ``resolution``."""
    return max(1, math.ceil(max(ESCAPE_DISTANCES) / resolution))


def _grow(seed: np.ndarray, within: np.ndarray, steps: int) -> np.ndarray:
    """Cells of ``within`` at most ``steps`` 8-connected steps from ``seed`` through ``within``."""
    return ndimage.binary_dilation(seed & within, structure=_EIGHT, iterations=steps, mask=within) | (seed & within)


def reachable_region(clearance: np.ndarray, cell: tuple[int, int], bare_radius: float, margin: float,
                     steps: int) -> np.ndarray | None:
    """(ny, nx) bool: centre cells the robot at ``cell`` can reach.

    ``clearance``: distance (m) of each cell to the nearest occupied one; ``bare_radius``: least clearance
    of a cell the bare robot may stand on; ``margin``: the safety margin a route keeps between its ends;
    ``steps``: how far (cells) a relaxed end motion reaches. None when the robot's own cell is not even
    free for the bare robot (pressed into something): the caller then cannot rule anything out.
    """
    bare = clearance > bare_radius
    if not bare[cell]:
        return None
    seed = np.zeros_like(bare)
    seed[cell] = True
    leave = _grow(seed, bare, steps)                    # where the start's relaxed motion may take it
    wide = clearance > bare_radius + margin
    labels, _ = ndimage.label(wide)
    parts = np.unique(labels[leave & wide])
    parts = parts[parts > 0]
    routed = np.isin(labels, parts) | leave              # the margin-keeping components it can enter
    return _grow(routed, bare, steps)                    # plus the goals a relaxed end motion enters
