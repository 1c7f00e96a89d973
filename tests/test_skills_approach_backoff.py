"""Approach planning from a robot that still touches the box (e.g. after a failed push): it reverses first."""

from __future__ import annotations

import pytest
from namo_bt.skills.link import Observation
from namo_bt.skills.push_executor import ApproachPhase, PushTask
from namo_bt.skills.push_geometry import free_backing_distance
from namo_bt.skills.push_phases import RetreatPhase
from py_trees.common import Status

from namo_bt.contact import ContactMode
from namo_bt.control.analytic import AnalyticWholeBodyController
from namo_bt.geometry import Pose2
from namo_bt.planning.grid import OccupancyGrid
from namo_bt.robot_model import ARM_STOW
from namo_bt.scene import scene_from_dict
from namo_bt.transport.messages import RobotState

SCENE = {
    "name": "touching",
    "bounds": [0, 0, 8, 6],
    "robot": {"footprint": [0.9, 0.6], "start": [1.0, 3.0, 0], "goal": [7.0, 3.0, 0]},
    "movable": [{"id": "b", "center": [4.0, 3.0], "size": [0.6, 0.6, 0.5]}],
}


def test_approach_from_contact_reverses_out_first():
    scene = scene_from_dict(SCENE)
    task = PushTask(scene, "b", AnalyticWholeBodyController())
    # Base front edge 2 cm inside the box's back face: the footprint collides, so a plain query is invalid.
    touching = Pose2(4.0 - 0.3 - 0.45 + 0.02, 3.0, 0.0)
    assert not OccupancyGrid.from_scene(scene).footprint_free(touching, scene.robot.footprint, 0.0)
    res, goal = ApproachPhase(task, ContactMode("left", "C"))._plan(scene, touching)
    assert res.ok, res.reason
    assert res.path[0] == touching and res.path[-1] == goal
    # The first leg drives straight backwards (motion against the heading), without turning.
    first, second = res.path[0], res.path[1]
    assert second.x < first.x and abs(second.y - first.y) < 1e-9 and second.yaw == first.yaw


def _observation(base: Pose2, boxes: dict[str, Pose2], t: float) -> Observation:
    state = RobotState(seq=0, time=t, base=base, velocity=(0.0, 0.0), tracks=(0.0, 0.0), tracks_cmd=(0.0, 0.0),
                       arm_q=tuple(ARM_STOW), arm_dq=(0.0,) * len(ARM_STOW), arm_target=tuple(ARM_STOW),
                       tcp=(base.x + 0.6, base.y, 0.3, 0.0, 0.0, 0.0, 1.0))
    return Observation(state, boxes)


def _back_off(phase: RetreatPhase, base: Pose2, boxes: dict[str, Pose2], dt: float = 0.05):
    """Tick ``phase``, moving the base by its commanded (equal) track speeds, until it ends."""
    for k in range(2000):
        out = phase.tick(_observation(base, boxes, k * dt))
        if out.status != Status.RUNNING:
            return out, base
        v = 0.5 * (out.command.left + out.command.right)
        base = base.compose(v * dt, 0.0)
    raise AssertionError("the back-off never ended")


def test_retreat_stops_short_of_a_box_behind_the_robot():
    # rotated-16007: after pushing a box, the retreat backed its full 0.4 m blind and swept a distractor
    # standing 0.3 m behind the robot. It now keeps the safety margin (0.1 m) to what is behind.
    scene = scene_from_dict({**SCENE, "movable": SCENE["movable"] + [
        {"id": "behind", "center": [2.2, 3.0], "size": [0.6, 0.6, 0.5]}]})
    task = PushTask(scene, "b", AnalyticWholeBodyController())
    base = Pose2(4.0 - 0.3 - 0.45 - 0.01, 3.0, 0.0)            # front edge 1 cm from the pushed box
    boxes = {"b": Pose2(4.0, 3.0, 0.0), "behind": Pose2(2.2, 3.0, 0.0)}
    gap = (base.x - 0.45) - (2.2 + 0.3)                         # 0.29 m between the rear and "behind"
    assert free_backing_distance(task, _observation(base, boxes, 0.0), 0.4) == pytest.approx(gap - 0.1, abs=0.021)
    out, end = _back_off(RetreatPhase(task, distance=0.4), base, boxes)
    assert out.status == Status.SUCCESS and "no more room" in out.reason
    assert (end.x - 0.45) - (2.2 + 0.3) >= 0.1 - 0.03           # the margin kept, up to one tick's travel
    # with nothing behind, it backs the whole distance
    clear = {"b": boxes["b"], "behind": Pose2(1.0, 5.5, 0.0)}
    out, end = _back_off(RetreatPhase(task, distance=0.4), base, clear)
    assert out.status == Status.SUCCESS and base.x - end.x == pytest.approx(0.4, abs=0.03)
