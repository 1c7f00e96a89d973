"""Path following for the tracked base (kinematics only): planned Hybrid A* paths, reverse segments, stalls."""

from __future__ import annotations

import math

from namo_bt.skills.drive import PathFollower
from shapely.geometry import box as shapely_box

from namo_bt.control.kinematics import integrate_unicycle, twist_from_tracks
from namo_bt.geometry import Pose2, wrap_angle
from namo_bt.planning.grid import OccupancyGrid
from namo_bt.planning.navigation import plan_path
from namo_bt.robot_model import ROBOT


def drive(follower: PathFollower, start: Pose2, seconds: float = 40.0, dt: float = 0.02) -> tuple[Pose2, bool]:
    pose = start
    for _ in range(round(seconds / dt)):
        step = follower.command(pose)
        assert max(abs(step.left), abs(step.right)) <= ROBOT.max_track_speed + 1e-9
        if step.done:
            return pose, True
        v, w = twist_from_tracks(step.left, step.right)
        pose = integrate_unicycle(pose, v, w, dt)
    return pose, False


def test_follows_a_planned_path_around_an_obstacle_to_the_exact_goal_pose():
    grid = OccupancyGrid.from_polygons((0, 0, 8, 6), [shapely_box(3.5, 1.5, 4.5, 4.5)])
    start, goal = Pose2(1.5, 3.0, 0.0), Pose2(6.5, 3.0, math.pi / 2)
    res = plan_path(grid, start, goal, (0.9, 0.6), 0.1)
    assert res.ok, res.reason
    follower = PathFollower(res.path)
    end, done = drive(follower, start)
    assert done
    assert end.distance_to(goal) <= follower.params.position_tolerance + 1e-6
    assert abs(wrap_angle(end.yaw - goal.yaw)) <= follower.params.yaw_tolerance + 1e-6


def test_drives_backwards_along_a_reverse_segment_without_turning_around():
    start = Pose2(3.0, 3.0, 0.0)
    path = [Pose2(3.0 - 0.1 * k, 3.0, 0.0) for k in range(11)]     # straight back by 1 m, heading kept
    end, done = drive(PathFollower(path), start)
    assert done
    assert end.distance_to(path[-1]) <= 0.05
    assert abs(wrap_angle(end.yaw)) < math.radians(10.0)


def test_reports_a_stall_when_the_base_does_not_move():
    follower = PathFollower([Pose2(0.0, 0.0), Pose2(2.0, 0.0)])
    stuck = Pose2(0.0, 0.0)
    assert not follower.stalled(0.0, stuck)
    assert not follower.stalled(follower.params.stall_time - 0.1, stuck)
    assert follower.stalled(follower.params.stall_time + 0.1, stuck)
