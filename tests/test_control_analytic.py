"""Closed-loop check of the analytic whole-body controller on a kinematic robot.

The test integrates the tracked base as a unicycle from the commanded track speeds and moves the arm
joints toward their targets (instantly, or as a first-order lag), then measures the real TCP (Pinocchio
FK at the simulated base pose) against the moving target.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from namo_bt.control.analytic import AnalyticControllerParams, AnalyticWholeBodyController
from namo_bt.control.ik import nominal_push_posture
from namo_bt.control.interface import ControlInput, ControlOutput, WholeBodyController
from namo_bt.control.kinematics import integrate_unicycle, tracks_from_twist, twist_from_tracks
from namo_bt.geometry import Pose2
from namo_bt.robot_model import ROBOT

DT = 0.02
SPEED = 0.2
H = ROBOT.push_tcp_height
Trajectory = Callable[[float], tuple[np.ndarray, np.ndarray]]


def straight(t: float) -> tuple[np.ndarray, np.ndarray]:
    return np.array([ROBOT.push_tcp_forward + SPEED * t, 0.08, H]), np.array([SPEED, 0.0, 0.0])


def curve(t: float, radius: float = 1.2) -> tuple[np.ndarray, np.ndarray]:
    a = SPEED * t / radius
    p = np.array([ROBOT.push_tcp_forward + radius * math.sin(a), radius * (1.0 - math.cos(a)), H])
    return p, np.array([SPEED * math.cos(a), SPEED * math.sin(a), 0.0])


def closed_loop(controller: AnalyticWholeBodyController, traj: Trajectory, duration: float = 8.0,
                arm_tau: float = 0.0, track_tau: float = 0.0, slip: float = 0.0
                ) -> tuple[np.ndarray, list[np.ndarray], list[tuple[float, float]]]:
    """Run the loop; returns TCP errors per step, arm commands and track commands.

    ``track_tau`` makes the real track speeds follow the commands as a first-order lag and ``slip``
    scales them down (the tracks deliver only 1 - slip of the speed), both unknown to the controller.
    """
    base = Pose2(0.0, 0.0, 0.0)
    q = nominal_push_posture()
    tracks = (0.0, 0.0)
    ik = controller.ik
    errors, commands, track_log = [], [], []
    controller.reset()
    for k in range(int(duration / DT)):
        t = k * DT
        target, target_vel = traj(t)
        inp = ControlInput(base=base, base_twist=twist_from_tracks(*tracks), track_speeds=tracks, arm_q=q,
                           arm_qd=np.zeros(6), tcp=ik.fk_world(q, base), tcp_target=target,
                           tcp_target_vel=target_vel, dt=DT)
        out = controller.compute(inp)
        beta = 1.0 if track_tau <= 0 else min(1.0, DT / track_tau)
        tracks = (tracks[0] + beta * (out.v_left - tracks[0]), tracks[1] + beta * (out.v_right - tracks[1]))
        v, omega = twist_from_tracks((1.0 - slip) * tracks[0], (1.0 - slip) * tracks[1])
        base = integrate_unicycle(base, v, omega, DT)
        alpha = 1.0 if arm_tau <= 0 else min(1.0, DT / arm_tau)
        q = q + alpha * (out.arm_q_target - q)
        errors.append(float(np.linalg.norm(ik.fk_world(q, base) - traj(t + DT)[0])))
        commands.append(out.arm_q_target)
        track_log.append((out.v_left, out.v_right))
    return np.array(errors), commands, track_log


@pytest.fixture(scope="module")
def controller() -> AnalyticWholeBodyController:
    return AnalyticWholeBodyController()


def test_satisfies_the_interface():
    ctl: WholeBodyController = AnalyticWholeBodyController()
    ctl.reset()
    q = nominal_push_posture()
    target = np.array([ROBOT.push_tcp_forward, 0.0, H])
    out = ctl.compute(ControlInput(base=Pose2(0.0, 0.0, 0.0), base_twist=(0.0, 0.0), track_speeds=(0.0, 0.0),
                                   arm_q=q, arm_qd=np.zeros(6), tcp=target, tcp_target=target,
                                   tcp_target_vel=np.zeros(3)))
    assert isinstance(out, ControlOutput)
    assert out.arm_q_target.shape == (6,)
    assert out.v_left == pytest.approx(0.0, abs=1e-6) and out.v_right == pytest.approx(0.0, abs=1e-6)


@pytest.mark.parametrize("traj", [straight, curve], ids=["straight", "curve"])
def test_tracks_a_moving_target_within_3cm(controller, traj):
    errors, commands, tracks = closed_loop(controller, traj)
    steady = errors[int(2.0 / DT):]
    assert steady.max() < 0.03, steady.max()
    ik = controller.ik
    for q in commands:
        assert np.all(q >= ik.lower - 1e-9) and np.all(q <= ik.upper + 1e-9)
    assert max(max(abs(a), abs(b)) for a, b in tracks) <= ROBOT.max_track_speed + 1e-9


def test_tracks_with_a_lagging_arm(controller):
    errors, _, _ = closed_loop(controller, curve, arm_tau=0.05)
    assert errors[int(2.0 / DT):].max() < 0.03


def test_arm_absorbs_track_lag_and_slip(controller):
    # Tracks lag 0.1 s and deliver 10 % less speed than commanded; feedback on the look-ahead point
    # recovers the base, the arm takes up the residual.
    errors, _, _ = closed_loop(controller, curve, arm_tau=0.05, track_tau=0.1, slip=0.1)
    assert errors[int(2.0 / DT):].max() < 0.03


def test_the_base_carries_the_arm_along():
    # Without base motion (zero gains) the arm alone cannot follow a target that travels 1.6 m.
    still = AnalyticWholeBodyController(AnalyticControllerParams(position_gain=0.0, feedforward=0.0))
    errors, _, tracks = closed_loop(still, straight)
    assert errors[-1] > 0.5
    assert all(a == 0.0 and b == 0.0 for a, b in tracks)


def test_track_speed_saturation_keeps_curvature():
    v_left, v_right = tracks_from_twist(2.0, 1.0)
    assert max(abs(v_left), abs(v_right)) == pytest.approx(ROBOT.max_track_speed)
    v, omega = twist_from_tracks(v_left, v_right)
    assert v / omega == pytest.approx(2.0)


def test_pad_direction_request_turns_the_pad():
    # Pad asked to face 30 deg left of the base heading: the arm turns the pad that way, the TCP holds.
    ctl = AnalyticWholeBodyController()
    yaw = math.radians(30.0)
    ctl.set_pad_direction(np.array([math.cos(yaw), math.sin(yaw), 0.0]))
    q = nominal_push_posture()
    target = np.array([ROBOT.push_tcp_forward, 0.0, H])
    inp = ControlInput(base=Pose2(0.0, 0.0, 0.0), base_twist=(0.0, 0.0), track_speeds=(0.0, 0.0), arm_q=q,
                       arm_qd=np.zeros(6), tcp=target, tcp_target=target, tcp_target_vel=np.zeros(3))
    for _ in range(30):
        out = ctl.compute(inp)
    # The pad cannot be level here (joint-limit bound), so the secondary task trades a little azimuth for
    # pitch: measured 42.9 deg azimuth and 18.8 deg off the request, against 44.9 deg off at the nominal
    # posture (which points straight ahead, pitched down 35 deg).
    wanted = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    axis = ctl.ik.pad_axis(out.arm_q_target)
    before = math.degrees(math.acos(float(ctl.ik.pad_axis(q) @ wanted)))
    after = math.degrees(math.acos(float(axis @ wanted)))
    assert after < before - 15.0
    assert math.atan2(axis[1], axis[0]) == pytest.approx(yaw, abs=math.radians(15.0))
    assert np.linalg.norm(ctl.ik.fk_world(out.arm_q_target, inp.base) - target) < 5e-3
    with pytest.raises(ValueError):
        ctl.set_pad_direction(np.zeros(3))
