"""Hybrid A* navigation: passages, in-place rotation, yaw wrap, typed failures, path contract."""

from __future__ import annotations

import math

import numpy as np
import pytest
from shapely.geometry import box
from shapely.ops import unary_union

from namo_bt.geometry import Pose2, wrap_angle
from namo_bt.planning.grid import OccupancyGrid
from namo_bt.planning.navigation import PLANNERS, NavResult, check_density, path_length, plan_path
from namo_bt.scene import scene_from_dict

FOOTPRINT = (0.9, 0.6)
MARGIN = 0.05


def gap_grid(gap: float, centre_y: float = 2.0) -> OccupancyGrid:
    """8 x 4 m room split by a wall at x = 4 with one gap of the given width."""
    lo, hi = centre_y - gap / 2, centre_y + gap / 2
    return OccupancyGrid.from_polygons((0, 0, 8, 4), [box(3.9, 0, 4.1, lo), box(3.9, hi, 4.1, 4)], 0.05)


def free_space_grid(bounds, free_boxes) -> OccupancyGrid:
    """Everything inside ``bounds`` is blocked except the union of ``free_boxes``."""
    blocked = box(*bounds).difference(unary_union([box(*b) for b in free_boxes]))
    return OccupancyGrid.from_polygons(bounds, [blocked], 0.05)


def assert_valid(res: NavResult, grid: OccupancyGrid, start: Pose2, goal: Pose2) -> None:
    assert res.ok, res.reason
    assert res.path[0] == start and res.path[-1] == goal
    assert check_density(res.path)
    assert grid.path_free(res.path, FOOTPRINT, MARGIN)
    assert res.length == pytest.approx(path_length(res.path))


def test_gap_that_fits_the_footprint_is_passed():
    grid = gap_grid(0.8)
    start, goal = Pose2(1.0, 1.0, math.pi / 2), Pose2(7.0, 3.0, -math.pi / 2)
    res = plan_path(grid, start, goal, FOOTPRINT, MARGIN)
    assert_valid(res, grid, start, goal)
    crossing = [p for p in res.path if 3.8 < p.x < 4.2]
    assert crossing and all(1.6 < p.y < 2.4 for p in crossing)
    assert res.length < 9.0                 # shortcut, not a jagged lattice path (straight-line bound 6.3)


def test_gap_off_the_cell_grid_is_passed():
    grid = gap_grid(0.8, centre_y=2.03)      # gap edges fall inside cells: effective width 0.75 m
    start, goal = Pose2(1.0, 3.0, 0.0), Pose2(7.0, 1.2, 0.0)
    assert_valid(plan_path(grid, start, goal, FOOTPRINT, MARGIN), grid, start, goal)


def test_gap_narrower_than_the_footprint_has_no_path():
    grid = gap_grid(0.55)
    res = plan_path(grid, Pose2(1.0, 1.0, 0.0), Pose2(7.0, 3.0, 0.0), FOOTPRINT, MARGIN)
    assert res.status == "no_path" and not res.ok
    assert res.path == [] and math.isinf(res.length) and res.reason


def test_corner_too_tight_to_turn_has_no_path_but_a_wider_one_does():
    # L-shaped corridor: along x then up along y. 0.8 m wide: a 1.0 x 0.7 m footprint cannot turn.
    def corridor(w):
        return free_space_grid((0, 0, 6, 6), [(0, 0, 4, w), (4 - w, 0, 4, 6)])

    start, goal = Pose2(0.8, 0.4, 0.0), Pose2(3.6, 5.2, math.pi / 2)
    tight = plan_path(corridor(0.8), start, goal, FOOTPRINT, MARGIN, time_limit=10.0)
    assert tight.status == "no_path", tight.reason
    wide_grid = corridor(1.3)
    start, goal = Pose2(0.8, 0.65, 0.0), Pose2(3.35, 5.2, math.pi / 2)
    assert_valid(plan_path(wide_grid, start, goal, FOOTPRINT, MARGIN), wide_grid, start, goal)


def test_robot_rotates_in_place_in_a_tight_chamber():
    # 1.4 x 1.4 m chamber; the only exit is a 0.8 m corridor going up, which the robot only fits turned 90 deg.
    grid = free_space_grid((0, 0, 3, 5), [(0.8, 0.5, 2.2, 1.9), (1.1, 1.9, 1.9, 3.5), (0.0, 3.5, 3.0, 5.0)])
    start, goal = Pose2(1.5, 1.2, 0.0), Pose2(1.5, 4.2, math.pi / 2)
    res = plan_path(grid, start, goal, FOOTPRINT, MARGIN)
    assert_valid(res, grid, start, goal)
    turned = next(k for k, p in enumerate(res.path) if abs(wrap_angle(abs(p.yaw) - math.pi / 2)) < 0.01)
    # the quarter turn happens inside the chamber, with (almost) no translation before it
    assert all(p.y < 1.9 - 0.35 for p in res.path[: turned + 1])
    assert path_length(res.path[: turned + 1]) < 0.3


def test_yaw_wraps_through_180_degrees():
    grid = OccupancyGrid.empty((0, 0, 8, 4), 0.05)
    start, goal = Pose2.from_deg(1.0, 2.0, 170.0), Pose2.from_deg(6.0, 2.0, -170.0)
    res = plan_path(grid, start, goal, FOOTPRINT, MARGIN)
    assert_valid(res, grid, start, goal)
    steps = [wrap_angle(b.yaw - a.yaw) for a, b in zip(res.path[:-1], res.path[1:], strict=True)]
    assert sum(abs(s) for s in steps) < math.radians(25)     # 20 deg through +-180, not 340 the long way
    assert all(abs(p.yaw) > math.radians(165) for p in res.path)
    # pure rotation in place across the wrap
    spin = plan_path(grid, start, Pose2.from_deg(1.0, 2.0, -170.0), FOOTPRINT, MARGIN)
    assert_valid(spin, grid, start, Pose2.from_deg(1.0, 2.0, -170.0))
    assert spin.length == pytest.approx(0.0, abs=1e-9)
    assert all(abs(p.yaw) >= math.radians(170) - 1e-9 for p in spin.path)


def test_enclosed_goal_has_no_path():
    ring = [box(5, 1, 7.5, 1.2), box(5, 2.8, 7.5, 3.0), box(5, 1, 5.2, 3), box(7.3, 1, 7.5, 3)]
    grid = OccupancyGrid.from_polygons((0, 0, 8, 4), ring, 0.05)
    res = plan_path(grid, Pose2(1.5, 2.0, 0.0), Pose2(6.25, 2.0, 0.0), FOOTPRINT, MARGIN)
    assert res.status == "no_path"
    assert "not reachable" in res.reason


def maze_grid() -> OccupancyGrid:
    walls = [box(x, 0, x + 0.2, 8.5) if k % 2 == 0 else box(x, 1.5, x + 0.2, 10) for k, x in
             enumerate(np.arange(2.0, 18.0, 2.0))]
    return OccupancyGrid.from_polygons((0, 0, 20, 10), walls, 0.05)


def test_tiny_time_limit_on_a_hard_query_times_out():
    grid = maze_grid()
    start, goal = Pose2(1.0, 1.0, 0.0), Pose2(19.0, 9.0, 0.0)
    res = plan_path(grid, start, goal, FOOTPRINT, MARGIN, time_limit=0.005)
    assert res.status == "timeout" and res.reason and res.path == []
    full = plan_path(grid, start, goal, FOOTPRINT, MARGIN, time_limit=10.0)
    assert_valid(full, grid, start, goal)


def test_invalid_start_and_goal_are_typed():
    grid = gap_grid(0.8)
    inside_wall = Pose2(4.0, 0.5, 0.0)
    ok = Pose2(1.0, 1.0, 0.0)
    assert plan_path(grid, inside_wall, ok, FOOTPRINT, MARGIN).status == "invalid_start"
    assert plan_path(grid, ok, inside_wall, FOOTPRINT, MARGIN).status == "invalid_goal"
    assert plan_path(grid, ok, Pose2(9.0, 1.0, 0.0), FOOTPRINT, MARGIN).status == "invalid_goal"   # outside
    with pytest.raises(ValueError):
        plan_path(grid, ok, ok, FOOTPRINT, MARGIN, planner="dijkstra")
    assert PLANNERS == ("hybrid-astar", "ompl")


def test_same_query_gives_the_same_path():
    grid = maze_grid()
    start, goal = Pose2(1.0, 1.0, 0.5), Pose2(9.0, 9.0, 2.0)
    a = plan_path(grid, start, goal, FOOTPRINT, MARGIN, seed=4)
    b = plan_path(grid.fresh_copy(), start, goal, FOOTPRINT,
                  MARGIN, seed=4)
    assert a.ok and a.path == b.path and a.length == b.length


def test_scene_route_is_free_against_the_scene_polygons():
    scene = scene_from_dict({
        "name": "nav-scene", "bounds": [0, 0, 12, 6],
        "robot": {"footprint": [0.9, 0.6], "start": [1, 1, 0], "goal": [11, 5, 90]},
        "fixed": [{"id": "w1", "center": [4, 2], "size": [0.2, 4]}, {"id": "w2", "center": [8, 4], "size": [0.2, 4]},
                  {"id": "post", "center": [6, 3], "size": [0.5, 0.5], "yaw": 30}],
        "movable": [{"id": "b1", "center": [10, 2], "size": [0.8, 0.6, 0.5], "yaw": 15}],
    })
    grid = OccupancyGrid.from_scene(scene)
    margin = scene.planner.safety_margin
    res = plan_path(grid, scene.robot.start, scene.robot.goal, scene.robot.footprint, margin)
    assert res.ok and check_density(res.path)
    from namo_bt.geometry import footprint_polygon

    obstacles = unary_union(scene.obstacle_polygons())
    for p in res.path:
        assert footprint_polygon(p, scene.robot.footprint, margin).intersection(obstacles).area < 1e-9


def test_start_equal_to_goal_is_a_trivial_path():
    grid = gap_grid(0.8)
    pose = Pose2(1.0, 1.0, 0.3)
    res = plan_path(grid, pose, pose, FOOTPRINT, MARGIN)
    assert res.ok and res.path[0] == pose and res.path[-1] == pose and res.length == 0.0


@pytest.mark.parametrize("seed", range(6))
def test_random_clutter_paths_keep_the_contract(seed):
    """Random boxes: every answer is typed, and every found path is dense, exact at both ends and free."""
    from namo_bt.geometry import rectangle_polygon

    rng = np.random.default_rng(seed)
    boxes = [rectangle_polygon(rng.uniform(1.5, 10.5), rng.uniform(0, 6), rng.uniform(0.3, 1.5), rng.uniform(0.3, 1.5),
                               rng.uniform(-3, 3)) for _ in range(14)]
    grid = OccupancyGrid.from_polygons((0, 0, 12, 6), boxes, 0.05)
    start = Pose2(0.7, rng.uniform(1, 5), rng.uniform(-3, 3))
    goal = Pose2(11.3, rng.uniform(1, 5), rng.uniform(-3, 3))
    res = plan_path(grid, start, goal, FOOTPRINT, MARGIN, time_limit=1.0)
    assert res.status in ("ok", "no_path", "timeout", "invalid_start", "invalid_goal")
    assert res.ok == bool(res.path) and res.ok == math.isfinite(res.length)
    if res.ok:
        assert_valid(res, grid, start, goal)
    else:
        assert res.reason


def test_robot_that_cannot_turn_where_it_stands_backs_up_first():
    # Right after a push: a box 2 cm in front of the (margin-grown) footprint at an off-lattice yaw of 10 deg,
    # so turning in place even 5 degrees sweeps a front corner (3.5 cm) into the box.
    from namo_bt.geometry import rectangle_polygon

    yaw = math.radians(10)
    start = Pose2(3.0, 2.0, yaw)
    front = FOOTPRINT[0] / 2 + MARGIN + 0.02 + 0.3
    boxp = rectangle_polygon(3.0 + front * math.cos(yaw), 2.0 + front * math.sin(yaw), 0.6, 1.2, yaw)
    grid = OccupancyGrid.from_polygons((0, 0, 8, 5), [boxp], 0.05)
    assert not grid.path_free([start, Pose2(3.0, 2.0, yaw + math.radians(5))], FOOTPRINT, MARGIN)
    assert not grid.path_free([start, Pose2(3.0, 2.0, yaw - math.radians(5))], FOOTPRINT, MARGIN)
    goal = Pose2(1.0, 4.0, math.pi / 2)
    res = plan_path(grid, start, goal, FOOTPRINT, MARGIN)
    assert_valid(res, grid, start, goal)
    first_turn = next(k for k, p in enumerate(res.path) if abs(wrap_angle(p.yaw - yaw)) > math.radians(1))
    backed = res.path[first_turn]
    assert backed.distance_to(start) > 0.05                    # it drove before it turned ...
    assert (backed.x - start.x) * math.cos(yaw) + (backed.y - start.y) * math.sin(yaw) < 0   # ... backwards


def test_a_turn_the_heading_ring_rules_out_really_sweeps_a_colliding_pose():
    """The ring prune of analytic shots only drops turns that collide: wherever it says "surely blocked",
    a densely sampled turn over the same arc hits something."""
    from namo_bt.planning.hybrid_astar import HybridAStar

    grid = gap_grid(0.8)
    rng = np.random.default_rng(7)
    search = HybridAStar(grid, Pose2(1.0, 1.0, 0.0), Pose2(7.0, 3.0, 0.0), FOOTPRINT, MARGIN, deadline=math.inf)
    ruled_out = 0
    for _ in range(300):
        x, y = rng.uniform(3.2, 4.8), rng.uniform(0.5, 3.5)
        yaw0, delta = rng.uniform(-math.pi, math.pi), rng.uniform(-2 * math.pi, 2 * math.pi)
        if not search.turn_surely_blocked(x, y, yaw0, delta):
            continue
        ruled_out += 1
        yaws = yaw0 + delta * np.linspace(0.0, 1.0, 721)
        dense = np.column_stack([np.full_like(yaws, x), np.full_like(yaws, y), yaws])
        assert not grid.poses_free(dense, FOOTPRINT, MARGIN).all(), (x, y, yaw0, delta)
    assert ruled_out > 20                      # the test exercised the prune


def test_goal_beside_a_wall_with_no_room_to_turn_is_entered_straight():
    """A pose 10 cm from a long wall, facing along it: no turn is possible there or anywhere on
    its heading line, yet the search reaches it (the ring prune drops the hopeless shots, not the path)."""
    grid = OccupancyGrid.from_polygons((0, 0, 8, 6), [box(3.0, 2.0, 3.2, 6.0)], 0.05)
    start, goal = Pose2(6.0, 1.0, 0.0), Pose2(3.6, 4.0, -math.pi / 2)
    res = plan_path(grid, start, goal, FOOTPRINT, MARGIN)
    assert_valid(res, grid, start, goal)
