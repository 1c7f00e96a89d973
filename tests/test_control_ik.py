"""Z1 pad DLS IK on the real Pinocchio model: reachability, limits, FK round trip, pad axis."""

from __future__ import annotations

import math

import numpy as np
import pytest

from namo_bt.control.ik import ArmIK, nominal_push_posture
from namo_bt.control.kinematics import arm_to_world, world_to_arm
from namo_bt.geometry import Pose2
from namo_bt.robot_model import ARM_STOW, ROBOT


@pytest.fixture(scope="module")
def ik() -> ArmIK:
    return ArmIK(max_iterations=60)


@pytest.fixture(scope="module")
def nominal() -> np.ndarray:
    return nominal_push_posture()


def _inside(ik: ArmIK, q: np.ndarray) -> bool:
    return bool(np.all(q >= ik.lower - 1e-9) and np.all(q <= ik.upper + 1e-9))


def test_fk_of_stow_is_above_the_base_front(ik):
    tcp = ik.fk(np.array(ARM_STOW))
    # Folded arm: pad in front of and above link00 (tip at (0.050, 0, 0.251) plus 0.10 pad along x).
    assert tcp == pytest.approx([0.150, 0.0, 0.251], abs=2e-3)


def test_reaches_fk_targets_from_nearby_seeds(ik):
    rng = np.random.default_rng(1)
    for _ in range(40):
        q_true = rng.uniform(ik.lower, ik.upper)
        target = ik.fk(q_true)
        seed = ik.clamp(q_true + rng.normal(0.0, 0.25, 6))
        res = ik.solve(target, seed)
        assert res.converged, (q_true, res)
        assert res.error < 5e-3
        assert np.linalg.norm(ik.fk(res.q) - target) < 5e-3     # FK of the solution is the target
        assert _inside(ik, res.q)


def test_reaches_the_pushing_workspace_from_the_nominal_posture(ik, nominal):
    rng = np.random.default_rng(2)
    centre = ik.fk(nominal)
    for _ in range(40):
        target = centre + rng.uniform(-0.10, 0.10, 3)
        res = ik.solve(target, nominal, np.array([1.0, 0.0, 0.0]))
        assert res.converged and res.error < 5e-3
        assert np.linalg.norm(ik.fk(res.q) - target) < 5e-3
        assert _inside(ik, res.q)


def test_nominal_push_posture_is_the_flattest_pad_the_limits_allow(ik, nominal):
    # The pushing point (0.42, 0, -0.04) in the arm frame is reached exactly, but a level pad is not:
    # joint 4 sits on its -1.518 limit and the pad still pitches down ~35 deg (brute-force minimum 35.1).
    target = np.array([ROBOT.push_tcp_forward, 0.0, ROBOT.push_tcp_height]) - np.array(ROBOT.arm_mount)
    assert ik.fk(nominal) == pytest.approx(target, abs=1e-4)
    assert nominal[3] == pytest.approx(ik.lower[3], abs=2e-3)
    axis = ik.pad_axis(nominal)
    assert math.degrees(math.atan2(-axis[2], axis[0])) == pytest.approx(35.1, abs=1.0)


def test_level_pad_where_reachable(ik, nominal):
    # Further out and higher a level pad is feasible: both tasks are met.
    target = np.array([0.70, 0.0, 0.05])
    res = ik.solve(target, nominal, np.array([1.0, 0.0, 0.0]), max_iterations=100)
    assert res.converged and res.error < 5e-3
    assert res.axis_error < 0.03


def test_unreachable_target_gives_a_bounded_best_effort(ik, nominal):
    target = np.array([2.0, 0.3, 0.2])
    res = ik.solve(target, nominal)
    assert not res.converged
    assert _inside(ik, res.q)
    reach = np.linalg.norm(ik.fk(res.q) - target)
    assert reach == pytest.approx(res.error, abs=1e-9)
    assert reach < np.linalg.norm(ik.fk(nominal) - target) - 0.2   # it stretched toward the target
    assert res.error > 1.0


def test_joint_limits_hold_for_arbitrary_targets(ik):
    rng = np.random.default_rng(3)
    for _ in range(30):
        target = rng.uniform([-1.0, -1.0, -0.6], [1.0, 1.0, 1.0])
        res = ik.solve(target, np.array(ARM_STOW), max_iterations=15)
        assert _inside(ik, res.q)
        assert np.linalg.norm(ik.fk(res.q) - target) == pytest.approx(res.error, abs=1e-9)


def test_world_frame_solve_matches_fk_world(ik, nominal):
    base = Pose2(1.0, -2.0, math.radians(120.0))
    target = arm_to_world(base, ik.fk(nominal) + np.array([0.05, -0.04, 0.03]))
    res = ik.solve_world(target, base, nominal)
    assert res.converged
    assert np.linalg.norm(ik.fk_world(res.q, base) - target) < 5e-3
    assert np.allclose(world_to_arm(base, arm_to_world(base, np.array([0.1, 0.2, 0.3]))), [0.1, 0.2, 0.3])
