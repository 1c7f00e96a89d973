"""Planar kinematics of the tracked base and the frames between world, base and arm base.

The base is a differential (skid-steer) drive: forward speed v = (v_l + v_r) / 2 and yaw rate
omega = (v_r - v_l) / B with B = ``ROBOT.track_width``. The Z1 arm base (``link00``) sits at
``ROBOT.arm_mount`` in the base frame with the same heading as the base.
"""

from __future__ import annotations

import math

import numpy as np

from namo_bt.geometry import Pose2, wrap_angle
from namo_bt.robot_model import ROBOT


def twist_from_tracks(v_left: float, v_right: float, track_width: float = ROBOT.track_width
                      ) -> tuple[float, float]:
    """(v, omega) of the base for the given track speeds."""
    return (0.5 * (v_left + v_right), (v_right - v_left) / track_width)


def tracks_from_twist(v: float, omega: float, track_width: float = ROBOT.track_width,
                      max_speed: float = ROBOT.max_track_speed) -> tuple[float, float]:
    """Track speeds (left, right) for a twist, scaled down together so neither exceeds ``max_speed``.

    Scaling both tracks by the same factor keeps the curvature v / omega, so the base stays on the
    intended arc, only slower.
    """
    v_left = v - 0.5 * omega * track_width
    v_right = v + 0.5 * omega * track_width
    peak = max(abs(v_left), abs(v_right))
    if peak > max_speed:
        scale = max_speed / peak
        v_left *= scale
        v_right *= scale
    return (v_left, v_right)


def integrate_unicycle(pose: Pose2, v: float, omega: float, dt: float) -> Pose2:
    """Exact constant-twist integration of the base pose over ``dt`` (arc, or a line when omega ~ 0)."""
    if abs(omega) < 1e-9:
        return Pose2(pose.x + v * dt * math.cos(pose.yaw), pose.y + v * dt * math.sin(pose.yaw), pose.yaw)
    radius = v / omega
    yaw1 = pose.yaw + omega * dt
    return Pose2(
        pose.x + radius * (math.sin(yaw1) - math.sin(pose.yaw)),
        pose.y - radius * (math.cos(yaw1) - math.cos(pose.yaw)),
        wrap_angle(yaw1),
    )


def base_to_world(base: Pose2, point_base: np.ndarray) -> np.ndarray:
    """A 3-D point given in the base frame, expressed in the world frame."""
    c, s = math.cos(base.yaw), math.sin(base.yaw)
    x, y, z = (float(v) for v in point_base)
    return np.array([base.x + c * x - s * y, base.y + s * x + c * y, z])


def world_to_base(base: Pose2, point_world: np.ndarray) -> np.ndarray:
    """A 3-D world point expressed in the base frame."""
    lx, ly = base.to_local(float(point_world[0]), float(point_world[1]))
    return np.array([lx, ly, float(point_world[2])])


def world_to_arm(base: Pose2, point_world: np.ndarray,
                 mount: tuple[float, float, float] = ROBOT.arm_mount) -> np.ndarray:
    """A world point in the arm base (``link00``) frame for the base at ``base``."""
    return world_to_base(base, point_world) - np.asarray(mount, dtype=float)


def arm_to_world(base: Pose2, point_arm: np.ndarray,
                 mount: tuple[float, float, float] = ROBOT.arm_mount) -> np.ndarray:
    """A point given in the arm base frame, in the world frame."""
    return base_to_world(base, np.asarray(point_arm, dtype=float) + np.asarray(mount, dtype=float))


def direction_world_to_arm(base: Pose2, direction_world: np.ndarray) -> np.ndarray:
    """Rotate a world direction into the arm base frame (the arm base shares the base heading)."""
    c, s = math.cos(base.yaw), math.sin(base.yaw)
    dx, dy, dz = (float(v) for v in direction_world)
    return np.array([c * dx + s * dy, -s * dx + c * dy, dz])
