"""Navigate gives up when the base keeps moving without getting closer to the goal (no endless shuffling)."""

from __future__ import annotations

import math
import time

import pytest
from namo_bt.skills.drive import NavigateParams
from namo_bt.skills.link import Observation
from namo_bt.skills.navigate import NavigatePhase
from py_trees.common import Status

from namo_bt.geometry import Pose2
from namo_bt.robot_model import ARM_STOW
from namo_bt.scene import scene_from_dict
from namo_bt.transport.messages import RobotState

SCENE = scene_from_dict({
    "name": "open-floor",
    "bounds": [0.0, 0.0, 10.0, 6.0],
    "robot": {"footprint": [0.9, 0.6], "start": [1.5, 3.0, 0.0], "goal": [8.0, 3.0, 0.0]},
})


def observation(base: Pose2, t: float) -> Observation:
    state = RobotState(seq=0, time=t, base=base, velocity=(0.0, 0.0), tracks=(0.0, 0.0), tracks_cmd=(0.0, 0.0),
                       arm_q=tuple(ARM_STOW), arm_dq=(0.0,) * len(ARM_STOW), arm_target=tuple(ARM_STOW),
                       tcp=(base.x, base.y, 0.3, 0.0, 0.0, 0.0, 1.0))
    return Observation(state, {})


@pytest.mark.parametrize("window", [NavigateParams().progress_time, 12.0])
def test_navigation_that_moves_but_makes_no_progress_fails_after_the_progress_window(window):
    """The window is the ``navigate.progress_time`` of the configuration (default 30 s)."""
    phase = NavigatePhase(SCENE, Pose2(8.0, 3.0, 0.0), [], position_tolerance=0.1, yaw_tolerance=math.radians(10),
                          settings=NavigateParams(progress_time=window))
    start = Pose2(1.5, 3.0, 0.0)
    deadline = time.monotonic() + 20.0
    while phase.follower is None and time.monotonic() < deadline:      # planning runs in a worker thread
        assert phase.tick(observation(start, 0.0)).status == Status.RUNNING
        time.sleep(0.01)
    assert phase.follower is not None
    # the base shuffles back and forth by 5 cm (never "stalled": it keeps moving), never closer to the goal
    t, out = 0.0, None
    while t < 2.0 * window:
        t += 0.5
        out = phase.tick(observation(Pose2(1.5 - 0.05 * (int(t * 2) % 2), 3.0, 0.0), t))
        if out.status != Status.RUNNING:
            break
    assert out is not None and out.status == Status.FAILURE and "no progress" in out.reason, out
    assert window <= t <= window + 2.0
