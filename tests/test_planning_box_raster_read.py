"""The compiled read of a box's configuration-space map gives what the numpy read gives."""

from __future__ import annotations

import math

import numpy as np
from shapely.geometry import box

from namo_bt.planning.box_raster import ObstacleRaster, RectCSpace


def test_compiled_read_equals_the_numpy_read_once_tiles_are_built():
    raster = ObstacleRaster((0.0, 0.0, 8.0, 6.0), [box(3.0, 0.0, 3.2, 4.0), box(5.0, 2.5, 6.2, 3.1)])
    cs = RectCSpace(raster, 0.8, 0.5, 0.05)
    rng = np.random.default_rng(3)
    poses = np.column_stack([rng.uniform(-0.5, 8.5, 3000), rng.uniform(-0.5, 6.5, 3000),
                             rng.uniform(-2 * math.pi, 2 * math.pi, 3000)])
    poses[::5, 2] = np.round(poses[::5, 2] / cs.bin_width + 0.5) * cs.bin_width - 0.5 * cs.bin_width  # half bins
    first = cs.free(poses)                      # builds the tiles these poses need (the numpy path)
    again = cs.free(poses)                      # every tile built: the compiled read
    assert np.array_equal(first, again) and np.array_equal(again, cs._free_building(poses))
    assert again.any() and (~again).any()
