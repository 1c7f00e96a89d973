"""Determinism of the navigation planner: effort budgets (not the wall clock) decide, and the pose-space
proof of ``no_path``."""

from __future__ import annotations

import math

import numpy as np
from shapely.geometry import box

from namo_bt.geometry import Pose2
from namo_bt.planning.grid import OccupancyGrid, centre_connected
from namo_bt.planning.navigation import plan_path
from namo_bt.planning.pose_space import HEADING_BINS, pose_space_connected, possibly_free

FOOTPRINT = (0.9, 0.6)
MARGIN = 0.05


def maze_grid() -> OccupancyGrid:
    walls = [box(x, 0, x + 0.2, 8.5) if k % 2 == 0 else box(x, 1.5, x + 0.2, 10) for k, x in
             enumerate(np.arange(2.0, 18.0, 2.0))]
    return OccupancyGrid.from_polygons((0, 0, 20, 10), walls, 0.05)


def fresh(grid: OccupancyGrid) -> OccupancyGrid:
    return grid.fresh_copy()


def test_same_call_with_a_budget_gives_identical_output():
    grid = maze_grid()
    start, goal = Pose2(1.0, 1.0, 0.3), Pose2(13.0, 9.0, 2.0)
    runs = [plan_path(fresh(grid), start, goal, FOOTPRINT, MARGIN, time_limit=120.0, max_expansions=6000)
            for _ in range(2)]
    assert runs[0].ok, runs[0].reason
    assert runs[0].path == runs[1].path and runs[0].expansions == runs[1].expansions
    assert runs[0].length == runs[1].length


def test_the_budget_not_the_clock_decides():
    grid = maze_grid()
    start, goal = Pose2(1.0, 1.0, 0.0), Pose2(19.0, 9.0, 0.0)
    # a generous clock with a tiny budget: typed timeout, the same every time, never more work than allowed
    tiny = [plan_path(fresh(grid), start, goal, FOOTPRINT, MARGIN, time_limit=600.0, max_expansions=40)
            for _ in range(2)]
    for res in tiny:
        assert res.status == "timeout" and res.path == [] and math.isinf(res.length)
        assert "budget" in res.reason and res.expansions <= 40
    assert tiny[0].expansions == tiny[1].expansions and tiny[0].reason == tiny[1].reason
    # the same query with the default budget solves it
    full = plan_path(fresh(grid), start, goal, FOOTPRINT, MARGIN, time_limit=600.0)
    assert full.ok and grid.path_free(full.path, FOOTPRINT, MARGIN)


def closet() -> OccupancyGrid:
    """A 1.25 x 0.85 m closet (walls all round): the 1.0 x 0.7 m footprint fits lengthwise only."""
    walls = [box(0, 0, 4, 1.0), box(0, 1.85, 4, 3), box(0, 1.0, 1.0, 1.85), box(2.25, 1.0, 4, 1.85)]
    return OccupancyGrid.from_polygons((0, 0, 4, 3), walls, 0.05)


def test_robot_that_cannot_turn_round_in_a_closet_gets_a_proven_no_path():
    grid = closet()
    start, goal = Pose2(1.625, 1.425, 0.0), Pose2(1.625, 1.425, math.pi)
    assert grid.footprint_free(start, FOOTPRINT, MARGIN) and grid.footprint_free(goal, FOOTPRINT, MARGIN)
    assert centre_connected(grid, start, goal, 0.35)           # the inscribed disc cannot tell ...
    assert not pose_space_connected(grid, start, goal, FOOTPRINT, MARGIN)   # ... position + heading can
    res = plan_path(grid, start, goal, FOOTPRINT, MARGIN, time_limit=600.0)
    assert res.status == "no_path" and res.reason
    # a small rotation inside the closet stays possible and is found
    near = Pose2(1.625, 1.425, math.radians(3.0))
    assert pose_space_connected(grid, start, near, FOOTPRINT, MARGIN)
    assert plan_path(grid, start, near, FOOTPRINT, MARGIN).ok


def test_pose_space_never_rules_out_a_free_pose():
    """Soundness: every free footprint pose lies in a possibly free configuration cell."""
    rng = np.random.default_rng(3)
    grid = OccupancyGrid.from_polygons((0, 0, 6, 4), [box(2.0, 0.0, 2.2, 1.6), box(2.0, 2.4, 2.2, 4.0),
                                                      box(4.0, 1.0, 4.6, 1.8)], 0.05)
    pf = possibly_free(grid, FOOTPRINT, MARGIN)
    poses = np.column_stack([rng.uniform(0, 6, 4000), rng.uniform(0, 4, 4000), rng.uniform(-math.pi, math.pi, 4000)])
    free = grid.poses_free(poses, FOOTPRINT, MARGIN)
    assert free.sum() > 500
    i = np.floor(poses[:, 1] / 0.05).astype(int)
    j = np.floor(poses[:, 0] / 0.05).astype(int)
    k = np.rint(poses[:, 2] / (2 * math.pi / HEADING_BINS)).astype(int) % HEADING_BINS
    assert pf[k, i, j][free].all()
    assert not pf[k, i, j].all()                               # and it does rule out some blocked ones
