"""Occupancy grid: rasterisation and footprint checks agree with exact shapely geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from shapely.geometry import Polygon, box
from shapely.strtree import STRtree

from namo_bt.geometry import Pose2, footprint_polygon, rectangle_polygon
from namo_bt.planning.exact import touch_for
from namo_bt.planning.grid import OccupancyGrid, densify_poses
from namo_bt.scene import scene_from_dict

BOUNDS = (0.0, 0.0, 6.0, 4.0)
POLYS = [
    box(2.0, 0.0, 2.2, 2.5),
    rectangle_polygon(4.3, 2.6, 1.0, 0.5, math.radians(30)),
    Polygon([(0.5, 3.0), (1.5, 3.0), (1.5, 3.8), (1.2, 3.8), (1.2, 3.3), (0.5, 3.3)]),  # non-convex
]
FOOTPRINT = (0.9, 0.6)
MARGIN = 0.05


def cell_boxes(grid: OccupancyGrid):
    ny, nx = grid.occupied.shape
    jj, ii = np.meshgrid(np.arange(nx), np.arange(ny))
    x0 = grid.bounds[0] + jj * grid.resolution
    y0 = grid.bounds[1] + ii * grid.resolution
    return shapely.box(x0, y0, x0 + grid.resolution, y0 + grid.resolution)


def test_rasterisation_marks_exactly_the_cells_a_polygon_overlaps():
    grid = OccupancyGrid.from_polygons(BOUNDS, POLYS, resolution=0.05)
    boxes = cell_boxes(grid)
    expected = np.zeros(grid.occupied.shape, dtype=bool)
    for poly in POLYS:
        expected |= shapely.area(shapely.intersection(boxes, poly)) > 1e-10
    assert grid.occupied.shape == (80, 120)
    assert np.array_equal(grid.occupied, expected)


def _shapely_blocked_by_cells(grid: OccupancyGrid, poses: np.ndarray) -> np.ndarray:
    """Brute force: does the grown footprint overlap an occupied cell or leave the bounds?"""
    boxes = cell_boxes(grid)[grid.occupied]
    tree = STRtree(boxes)
    area = box(*grid.bounds)
    out = np.zeros(len(poses), dtype=bool)
    for k, (x, y, t) in enumerate(poses):
        fp = footprint_polygon(Pose2(x, y, t), FOOTPRINT, MARGIN)
        if fp.difference(area).area > 1e-10:
            out[k] = True
            continue
        near = tree.query(fp)
        out[k] = bool(near.size) and bool(np.any(shapely.area(shapely.intersection(boxes[near], fp)) > 1e-10))
    return out


def test_footprint_check_is_exact_against_the_occupied_cells():
    exact = OccupancyGrid.from_polygons(BOUNDS, POLYS, resolution=0.05)
    grid = OccupancyGrid(exact.bounds, exact.resolution, exact.occupied)     # cells only, no polygons
    rng = np.random.default_rng(3)
    poses = np.stack([rng.uniform(-0.2, 6.2, 600), rng.uniform(-0.2, 4.2, 600), rng.uniform(-4, 4, 600)], axis=1)
    got = grid.poses_free(poses, FOOTPRINT, MARGIN)
    want = ~_shapely_blocked_by_cells(grid, poses)
    assert 50 < got.sum() < 550          # both outcomes are well represented
    assert np.array_equal(got, want)
    # the scalar and vectorised forms agree
    for k in range(0, 600, 37):
        assert grid.footprint_free(Pose2(*poses[k]), FOOTPRINT, MARGIN) == got[k]


def _shapely_blocked(poses: np.ndarray) -> np.ndarray:
    """Brute force against the real polygons: overlap with positive area, or outside the bounds, of the
    footprint grown by the margin less the part of it that may be touched (exact.touch_for)."""
    obstacles = shapely.union_all(POLYS)
    area = box(*BOUNDS)
    out = np.zeros(len(poses), dtype=bool)
    for k, (x, y, t) in enumerate(poses):
        fp = footprint_polygon(Pose2(x, y, t), FOOTPRINT, MARGIN - touch_for(MARGIN))
        out[k] = fp.difference(area).area > 1e-9 or fp.intersection(obstacles).area > 1e-9
    return out


def test_footprint_check_is_exact_against_the_polygons():
    # the cells prune; poses they cannot prove free are decided on the polygons: a grid built from
    # polygons answers exactly as shapely does, also for poses a few cm from an obstacle
    grid = OccupancyGrid.from_polygons(BOUNDS, POLYS, resolution=0.05)
    rng = np.random.default_rng(5)
    poses = np.stack([rng.uniform(-0.2, 6.2, 800), rng.uniform(-0.2, 4.2, 800), rng.uniform(-4, 4, 800)], axis=1)
    got = grid.poses_free(poses, FOOTPRINT, MARGIN)
    want = ~_shapely_blocked(poses)
    cells_only = OccupancyGrid(grid.bounds, grid.resolution, grid.occupied).poses_free(poses, FOOTPRINT, MARGIN)
    assert (got & ~cells_only).sum() >= 3       # poses the cells alone would have rejected
    assert np.array_equal(got, want)
    for k in range(0, 800, 41):
        assert grid.all_free(poses[k:k + 1], FOOTPRINT, MARGIN) == got[k]


def test_a_goal_a_few_cm_inside_a_gap_is_free():
    # 8.4 cm clearance against a 5 cm margin: free, though the 5 cm cells round the wall outwards
    wall = box(0.0, 0.0, 6.0, 0.013)
    grid = OccupancyGrid.from_polygons(BOUNDS, [wall], resolution=0.05)
    pose = Pose2(3.0, 0.013 + 0.3 + 0.084, 0.0)
    assert grid.footprint_free(pose, FOOTPRINT, MARGIN)
    assert not OccupancyGrid(grid.bounds, grid.resolution, grid.occupied).footprint_free(pose, FOOTPRINT, MARGIN)


def test_free_footprint_on_the_grid_is_free_against_the_polygons():
    grid = OccupancyGrid.from_polygons(BOUNDS, POLYS, resolution=0.05)
    rng = np.random.default_rng(11)
    poses = np.stack([rng.uniform(0, 6, 400), rng.uniform(0, 4, 400), rng.uniform(-4, 4, 400)], axis=1)
    free = grid.poses_free(poses, FOOTPRINT, MARGIN)
    obstacles = shapely.union_all(POLYS)
    for (x, y, t) in poses[free]:
        fp = footprint_polygon(Pose2(x, y, t), FOOTPRINT, MARGIN)
        assert fp.intersection(obstacles).area < 1e-10
        assert box(*BOUNDS).buffer(1e-9).contains(fp)


def test_outside_the_bounds_is_blocked():
    grid = OccupancyGrid.empty(BOUNDS, 0.05)
    assert grid.footprint_free(Pose2(3.0, 2.0, 0.3), FOOTPRINT, MARGIN)
    assert not grid.footprint_free(Pose2(0.3, 2.0, 0.0), FOOTPRINT, MARGIN)       # sticks out on the left
    assert not grid.footprint_free(Pose2(-3.0, 2.0, 0.0), FOOTPRINT, MARGIN)      # entirely outside
    assert grid.footprint_free(Pose2(0.5 + 1e-6, 2.0, 0.0), FOOTPRINT, 0.0)        # just inside
    assert grid.footprint_free(Pose2(0.36, 2.0, math.pi / 2), FOOTPRINT, MARGIN)     # turned: narrower in x
    assert not grid.footprint_free(Pose2(0.34, 2.0, math.pi / 2), FOOTPRINT, MARGIN)


def test_path_free_checks_between_poses():
    grid = OccupancyGrid.from_polygons(BOUNDS, [box(2.9, 1.9, 3.1, 2.1)], 0.05)
    a, b = Pose2(1.0, 2.0, 0.0), Pose2(5.0, 2.0, 0.0)
    assert grid.footprint_free(a, FOOTPRINT, MARGIN) and grid.footprint_free(b, FOOTPRINT, MARGIN)
    assert not grid.path_free([a, b], FOOTPRINT, MARGIN)         # the post in between blocks the motion
    c = Pose2(1.0, 1.0, 0.0)
    assert grid.path_free([c, Pose2(5.0, 1.0, 0.0)], FOOTPRINT, MARGIN)


def test_densify_takes_the_short_way_round():
    dense = densify_poses([Pose2(0, 0, math.radians(170)), Pose2(0, 0, math.radians(-170))], 0.05,
                          math.radians(5))
    assert len(dense) == 5
    steps = np.diff(dense[:, 2])
    assert np.allclose(steps, math.radians(5))


def test_from_scene_includes_movables_unless_excluded():
    scene = scene_from_dict({
        "name": "grid-scene", "bounds": [0, 0, 6, 4],
        "robot": {"footprint": [0.9, 0.6], "start": [1, 1, 0], "goal": [5, 1, 0]},
        "fixed": [{"id": "wall", "center": [3, 3.5], "size": [6, 0.2]}],
        "movable": [{"id": "box1", "center": [3, 1.5], "size": [0.8, 0.6, 0.5]}],
    })
    full = OccupancyGrid.from_scene(scene)
    empty = OccupancyGrid.from_scene(scene, exclude=["box1"])
    fixed_only = OccupancyGrid.from_scene(scene, include_movable=False)
    probe = Pose2(3.0, 1.5, 0.0)
    assert not full.footprint_free(probe, FOOTPRINT, MARGIN)
    assert empty.footprint_free(probe, FOOTPRINT, MARGIN)
    assert np.array_equal(empty.occupied, fixed_only.occupied)
    extra = OccupancyGrid.from_scene(scene, include_movable=False, extra_polygons=[box(2.8, 1.3, 3.2, 1.7)])
    assert not extra.footprint_free(probe, FOOTPRINT, MARGIN)
    assert np.array_equal(fixed_only.with_polygons([box(2.8, 1.3, 3.2, 1.7)]).occupied, extra.occupied)


def test_bad_footprint_is_rejected():
    grid = OccupancyGrid.empty(BOUNDS)
    with pytest.raises(ValueError):
        grid.footprint_free(Pose2(1, 1, 0), (0.0, 0.5), 0.0)


def test_the_cell_graph_holds_every_8_neighbour_step_between_free_cells_both_ways():
    """cell_graph writes its rows in order (no edge sort) and stores each edge both ways, so that a
    Dijkstra needs no transpose: its distances are the undirected 8-connected ones, checked here against a
    plain Bellman-Ford relaxation on a small grid with walls."""
    from scipy.sparse.csgraph import dijkstra

    from namo_bt.planning.grid import cell_graph

    rng = np.random.default_rng(3)
    free = rng.random((15, 19)) > 0.3
    g = cell_graph(free, 0.05)
    assert (g != g.T).nnz == 0
    ny, nx = free.shape
    src = int(np.flatnonzero(free.ravel())[0])
    ref = np.full(ny * nx, np.inf)
    ref[src] = 0.0
    steps = [(di, dj, 0.05 * math.hypot(di, dj)) for di in (-1, 0, 1) for dj in (-1, 0, 1) if di or dj]
    for _ in range(ny * nx):
        before = ref.copy()
        for i in range(ny):
            for j in range(nx):
                if not free[i, j] or not math.isfinite(ref[i * nx + j]):
                    continue
                for di, dj, w in steps:
                    a, b = i + di, j + dj
                    if 0 <= a < ny and 0 <= b < nx and free[a, b]:
                        ref[a * nx + b] = min(ref[a * nx + b], ref[i * nx + j] + w)
        if np.array_equal(before, ref):
            break
    got = dijkstra(g, directed=True, indices=src)
    assert np.allclose(got[np.isfinite(ref)], ref[np.isfinite(ref)], atol=1e-9)
    assert np.array_equal(np.isfinite(got), np.isfinite(ref))
