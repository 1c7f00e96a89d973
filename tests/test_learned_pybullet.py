"""The shipped learned controller in real PyBullet physics: a straight push of a 10 kg box completes."""

from __future__ import annotations

import math

from namo_bt.sim.training_pybullet import straight_push

from namo_bt.control.factory import make_controller


def test_learned_controller_completes_a_straight_push_in_pybullet():
    result = straight_push(make_controller("learned"), mass=10.0, distance=1.2)
    assert result.box_travel > 1.0                      # the box went (almost) all the way
    assert abs(result.box_final[1] - 3.0) < 0.15        # and stayed on the line
    assert abs(math.degrees(result.box_final[2])) < 15.0
    assert result.tcp_err_mean < 0.03                   # TCP stayed on the moving reference
    assert result.tcp_err_max < 0.08
