"""The shipped learned controller in real PyBullet physics: a straight push of a 10 kg box completes."""

from __future__ import annotations

import math

import pytest
from namo_bt.sim.training_pybullet import physics_steps_per_control, straight_push

from namo_bt.control.factory import make_controller


def test_learned_controller_completes_a_straight_push_in_pybullet():
    result = straight_push(make_controller("learned"), mass=10.0, distance=1.2, duration=11.0)
    assert result.sim_time == pytest.approx(11.0)       # 50 Hz control: simulated time matches control time
    assert result.box_travel > 1.0                      # the box went (almost) all the way
    assert abs(result.box_final[1] - 3.0) < 0.15        # and stayed on the line
    assert abs(math.degrees(result.box_final[2])) < 15.0
    assert result.tcp_err_mean < 0.03                   # TCP stayed on the moving reference
    assert result.tcp_err_max < 0.08


def test_physics_steps_per_control_follow_the_worlds_dt():
    assert physics_steps_per_control(0.01) == 2
    assert physics_steps_per_control(0.0025) == 8
    with pytest.raises(ValueError, match="does not divide"):
        physics_steps_per_control(0.015)
