"""Approach planning from a robot that still touches the box (e.g. after a failed push): it reverses first."""

from __future__ import annotations

from namo_bt.skills.push_executor import ApproachPhase, PushTask

from namo_bt.contact import ContactMode
from namo_bt.control.analytic import AnalyticWholeBodyController
from namo_bt.geometry import Pose2
from namo_bt.planning.grid import OccupancyGrid
from namo_bt.scene import scene_from_dict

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
