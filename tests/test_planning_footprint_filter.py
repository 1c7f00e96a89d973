"""The compiled distance-filter pass gives the verdicts of its numpy formulation, bit for bit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from namo_bt.planning.footprint_filter import classify
from namo_bt.planning.grid import EPS, SQRT2, OccupancyGrid
from namo_bt.scene import load_scene


def _numpy_classify(grid, poses, footprint, margin):
    """The filter as numpy array expressions (its formulation before it was compiled)."""
    shp = grid.shape_for(footprint, margin)
    flat_dist, width, offset = grid._lookup(shp.corner_radius)
    core_dist = grid._lookup(shp.corner_radius, core=True)[0] if grid.core is not None else flat_dist
    xmin, ymin = grid.bounds[:2]
    inv, res = 1.0 / grid.resolution, grid.resolution
    sure = shp.minor - res / SQRT2 - EPS
    x, y, yaw = poses[:, 0], poses[:, 1], poses[:, 2]
    c, s = np.cos(yaw), np.sin(yaw)
    ax, ay = (c * inv, s * inv) if shp.major_is_heading else (-s * inv, c * inv)
    offs = shp.all_offsets
    fx = ((x - xmin) * inv + offset)[:, None] + offs[None, :] * ax[:, None]
    fy = ((y - ymin) * inv + offset)[:, None] + offs[None, :] * ay[:, None]
    flat = fy.astype(np.intp) * width + fx.astype(np.intp)
    k = len(shp.disc_offsets)
    free = np.all(flat_dist[flat[:, :k]] >= shp.disc_radius + SQRT2 * res, axis=1)
    blocked = np.any(core_dist[flat[:, k:]] < sure, axis=1)
    return free, blocked, (shp, flat_dist, core_dist, width, offset, sure)


@pytest.mark.parametrize("name", ["paper-scene-1", "paper-scene-4", "l-corridor-door-closed"])
@pytest.mark.parametrize("footprint,margin", [((0.9, 0.6), 0.1), ((0.6, 0.9), 0.05), ((0.5, 0.5), 0.0)])
def test_compiled_filter_equals_the_numpy_one(name, footprint, margin):
    scene = load_scene(name)
    grid = OccupancyGrid.from_scene(scene)
    rng = np.random.default_rng(7)
    xmin, ymin, xmax, ymax = grid.bounds
    poses = np.column_stack([rng.uniform(xmin, xmax, 4000), rng.uniform(ymin, ymax, 4000),
                             rng.uniform(-math.pi, math.pi, 4000)])
    poses[::7, 2] = np.round(poses[::7, 2] / (math.pi / 8)) * (math.pi / 8)      # lattice headings too
    ref_free, ref_blocked, (shp, flat_dist, core_dist, width, offset, sure) = _numpy_classify(
        grid, poses, footprint, margin)
    free, blocked, c, s = classify(poses[:, 0], poses[:, 1], poses[:, 2], xmin, ymin, 1.0 / grid.resolution,
                                   offset, width, shp.all_offsets, len(shp.disc_offsets), flat_dist, core_dist,
                                   shp.disc_radius + SQRT2 * grid.resolution, sure, shp.major_is_heading)
    assert np.array_equal(free, ref_free) and np.array_equal(blocked, ref_blocked)
    assert ref_free.any() and ref_blocked.any() and (~(ref_free | ref_blocked)).any()
    assert np.array_equal(c, np.cos(poses[:, 2])) and np.array_equal(s, np.sin(poses[:, 2]))
