"""Tracked-base kinematics and frame helpers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from namo_bt.control.kinematics import (
    arm_to_world,
    base_to_world,
    direction_world_to_arm,
    integrate_unicycle,
    tracks_from_twist,
    twist_from_tracks,
    world_to_arm,
    world_to_base,
)
from namo_bt.geometry import Pose2
from namo_bt.robot_model import ROBOT


def test_tracks_and_twist_are_inverse():
    # B = 0.5: v_l = 0.3 - 0.5 * 0.4 * 0.5 = 0.2, v_r = 0.4.
    assert tracks_from_twist(0.3, 0.4) == pytest.approx((0.2, 0.4))
    assert twist_from_tracks(0.2, 0.4) == pytest.approx((0.3, 0.4))


def test_arc_integration_matches_fine_euler_steps():
    pose = Pose2(1.0, -0.5, 0.3)
    exact = integrate_unicycle(pose, 0.4, 0.8, 1.0)
    p = pose
    for _ in range(10000):
        p = Pose2(p.x + 0.4 * 1e-4 * math.cos(p.yaw), p.y + 0.4 * 1e-4 * math.sin(p.yaw), p.yaw + 0.8e-4)
    assert (exact.x, exact.y, exact.yaw) == pytest.approx((p.x, p.y, p.yaw), abs=1e-4)
    # Pure rotation stays in place; a straight line keeps the heading.
    assert integrate_unicycle(pose, 0.0, 1.0, 0.5).x == pytest.approx(1.0)
    assert integrate_unicycle(pose, 1.0, 0.0, 2.0).yaw == pytest.approx(0.3)


def test_frames_round_trip():
    base = Pose2(2.0, 1.0, math.pi / 2)
    # Base +x points along world +y: the base-frame point (1, 0, 0.5) is world (2, 2, 0.5).
    assert base_to_world(base, np.array([1.0, 0.0, 0.5])) == pytest.approx([2.0, 2.0, 0.5])
    assert world_to_base(base, np.array([2.0, 2.0, 0.5])) == pytest.approx([1.0, 0.0, 0.5])
    # The arm base sits at the mount: its origin is at mount in the base frame.
    origin = arm_to_world(base, np.zeros(3))
    mx, my, mz = ROBOT.arm_mount
    assert origin == pytest.approx([2.0 - my, 1.0 + mx, mz])
    assert world_to_arm(base, origin) == pytest.approx([0.0, 0.0, 0.0], abs=1e-12)
    assert direction_world_to_arm(base, np.array([0.0, 1.0, 0.0])) == pytest.approx([1.0, 0.0, 0.0], abs=1e-12)
