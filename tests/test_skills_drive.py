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


def test_backs_away_the_whole_planned_leg_before_turning_on_the_spot():
    """against_wall-10005: the base stands facing a wall 2 cm away; its path backs 25 cm away, turns on the
    spot and drives off along the wall. The look-ahead (30 cm) reached past the turn, so the base turned at
    once, with its corners against the wall, and wobbled there for 120 s. It must not look past a pivot it
    has not reached: the base is 25 cm from the wall when it starts to turn."""
    wall_y = 5.41
    start = Pose2(4.88, 5.88, -math.pi / 2)                  # front 2 cm from the wall below it
    back = [Pose2(4.88, 5.88 + 0.05 * k, -math.pi / 2) for k in range(6)]            # reverse 25 cm
    turn = Pose2(4.88, 6.13, math.pi)                         # the turn on the spot, merged
    away = [Pose2(4.88 - 0.1 * k, 6.13, math.pi) for k in range(1, 15)]
    follower = PathFollower([*back, turn, *away])
    assert follower.pivots, "the turn on the spot is a pivot"
    pose, least = start, math.inf
    for _ in range(round(30.0 / 0.02)):
        step = follower.command(pose)
        if step.done:
            break
        v, w = twist_from_tracks(step.left, step.right)
        turning = abs(w) > 0.3 and abs(v) < 0.05
        if turning:
            least = min(least, pose.y - wall_y)
        pose = integrate_unicycle(pose, v, w, 0.02)
    assert step.done
    assert least > 0.2, f"turned on the spot {least:.2f} m from the wall"
