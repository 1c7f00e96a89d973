"""Online re-evaluation of the mode selection on a quasi-static box (sticking-contact motion model).

Each step re-runs :func:`select_mode` on the moved box with the current face/anchor, applies a 2 cm push of
the chosen mode through :func:`sticking_motion` (which, unlike Eq. 13, includes the lateral drift of
off-centre pushes) and counts face switches. This checks that stage 1 alignment, stage 2 position + yaw
regulation and the hysteresis compose into pushes that finish within tolerance.
"""

from __future__ import annotations

import math

import pytest

from namo_bt.contact import apply_object_motion, select_mode, sticking_motion
from namo_bt.geometry import Pose2

SIZE = (0.6, 0.6, 0.5)


def push_until_reached(target: Pose2, steps: int = 400, s: float = 0.02) -> tuple[Pose2, int, int]:
    box, face, anchor, switches = Pose2(0.0, 0.0, 0.0), None, None, 0
    for k in range(steps):
        d = select_mode(box, SIZE, target, face, current_anchor=anchor)
        if d.reached:
            return box, switches, k
        if face is not None and d.face != face:
            switches += 1
        face, anchor = d.face, d.mode.anchor
        box = apply_object_motion(box, *sticking_motion(SIZE, d.mode, s))
    raise AssertionError(f"target {target} not reached in {steps} pushes, box at {box}")


@pytest.mark.parametrize(
    ("target", "max_switches"),
    [
        (Pose2(2.0, 0.0, 0.0), 0),                     # straight push from back/C
        (Pose2(0.0, 2.0, 0.0), 0),                     # straight push from the right (-y) face
        (Pose2(2.0, 0.5, 0.3), 0),                     # offset target: stage-1 alignment, stage-2 yaw
        (Pose2(2.0, 1.0, 0.0), 1),                     # 27 deg off: align, then fix the yaw from the side
        (Pose2(2.0, -1.0, -0.8), 1),
        (Pose2(1.5, 0.0, 0.5), 1),                     # pure yaw change on the way
    ],
)
def test_online_selection_reaches_the_target(target, max_switches):
    box, switches, _ = push_until_reached(target)
    assert box.distance_to(target) <= 0.05
    assert abs(math.remainder(box.yaw - target.yaw, 2 * math.pi)) <= math.radians(5.0)
    assert switches <= max_switches


def test_straight_push_never_leaves_the_centre():
    box, face, anchor = Pose2(0.0, 0.0, 0.0), None, None
    for _ in range(50):
        d = select_mode(box, SIZE, Pose2(2.0, 0.0, 0.0), face, current_anchor=anchor)
        assert str(d.mode) == "back/C"
        face, anchor = d.face, d.mode.anchor
        box = apply_object_motion(box, *sticking_motion(SIZE, d.mode, 0.02))
