"""TCP tracking recorder used by the pushing benchmark: error split, transparent wrapping of both controllers."""

from __future__ import annotations

import math

import numpy as np

from namo_bt.control.analytic import AnalyticWholeBodyController
from namo_bt.control.factory import make_controller
from namo_bt.control.ik import ArmIK, nominal_push_posture
from namo_bt.control.interface import ControlInput
from namo_bt.control.recorder import TrackingRecorder, split_error
from namo_bt.geometry import Pose2


def pushing_input(t: float) -> ControlInput:
    """The base at rest, arm at the nominal pushing posture, the reference moving ahead and sideways."""
    base = Pose2(1.0, 2.0, 0.3)
    q = nominal_push_posture()
    tcp = ArmIK().fk_world(q, base)
    heading = np.array([math.cos(base.yaw), math.sin(base.yaw), 0.0])
    left = np.array([-heading[1], heading[0], 0.0])
    target = tcp + heading * (0.03 + 0.1 * t) + left * 0.02
    return ControlInput(base=base, base_twist=(0.0, 0.0), track_speeds=(0.0, 0.0), arm_q=q, arm_qd=np.zeros(6),
                        tcp=tcp, tcp_target=target, tcp_target_vel=heading * 0.1, dt=0.02)


def test_split_error_separates_press_from_cross_track():
    along, cross = split_error(np.array([0.03, 0.04, -0.01]), np.array([2.0, 0.0, 0.0]))
    assert math.isclose(along, 0.03)
    assert math.isclose(cross, math.hypot(0.04, 0.01))
    along, cross = split_error(np.array([0.0, -0.05, 0.0]), np.array([0.0, -1.0, 0.0]))
    assert math.isclose(along, 0.05) and cross < 1e-12


def test_recorder_is_transparent_and_records_every_step():
    for name in ("analytic", "learned"):
        plain, wrapped = make_controller(name), TrackingRecorder(make_controller(name))
        plain.reset()
        wrapped.reset()
        normal = np.array([math.cos(0.3), math.sin(0.3), 0.0])
        wrapped.set_pad_direction(normal)          # accepted for every controller
        if isinstance(plain, AnalyticWholeBodyController):
            plain.set_pad_direction(normal)        # ... and passed on only where the controller has it
        for k in range(5):
            inp = pushing_input(0.02 * k)
            a, b = plain.compute(inp), wrapped.compute(inp)
            assert (a.v_left, a.v_right) == (b.v_left, b.v_right)
            assert np.allclose(a.arm_q_target, b.arm_q_target)
        stats = wrapped.summary()
        assert stats.steps == 5
        err = np.asarray(inp.tcp_target) - np.asarray(inp.tcp)
        along, cross = split_error(err, normal)
        assert math.isclose(wrapped.log.norm[-1], float(np.linalg.norm(err)))
        assert math.isclose(wrapped.log.cross[-1], cross) and math.isclose(wrapped.log.normal[-1], along)
        assert math.isclose(cross, 0.02, abs_tol=1e-9)       # the sideways offset, without the press
        assert 0.0 <= stats.cross_median <= stats.norm_p95 + 1e-12


def test_recorder_without_steps_reports_zeros_and_delegates_attributes():
    rec = TrackingRecorder(make_controller("learned"))
    assert rec.summary().steps == 0 and rec.summary().norm_p95 == 0.0
    assert rec.meta == rec.inner.meta               # other attributes reach the wrapped controller
