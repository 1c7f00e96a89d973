"""Perception on the simulator backend's own camera images (sim/world.py SimWorld.render, the frames served
over the protocol): tags from the scene's ``tags:`` entries, image + intrinsics + T_wc as served, poses
recovered; after the robot pushes nothing and turns away, the estimates go stale but stay put."""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import yaml
from namo_bt.perception.world_model import AprilTagWorldModel
from namo_bt.sim.world import SimWorld

from namo_bt.scene import load_scene
from namo_bt.transport.messages import CameraImage

SCENE = {
    "name": "perception-two-boxes",
    "bounds": [0.0, 0.0, 10.0, 6.0],
    "robot": {"footprint": [0.9, 0.6], "start": [1.0, 3.0, 0], "goal": [9.0, 3.0, 0]},
    "fixed": [],
    "movable": [
        {"id": "o1", "center": [3.2, 3.1], "size": [0.8, 0.6, 0.5], "yaw": 10,
         "tags": {"front": 1, "back": 2, "left": 3, "right": 4}},
        {"id": "o2", "center": [3.5, 1.6], "size": [0.6, 0.6, 0.5], "yaw": -20,
         "tags": {"front": 5, "back": 6, "left": 7, "right": 8}},
    ],
}


@pytest.fixture(scope="module")
def sim(tmp_path_factory: pytest.TempPathFactory) -> Iterator[SimWorld]:
    path = Path(tmp_path_factory.mktemp("scene")) / "scene.yaml"
    path.write_text(yaml.safe_dump(SCENE))
    world = SimWorld(load_scene(str(path)))
    yield world
    world.close()


def update_from(wm: AprilTagWorldModel, image: CameraImage):
    decoded = CameraImage.decode(image.encode())          # exactly what a protocol client receives
    return wm.update(decoded.array(), decoded.intrinsics, np.array(decoded.T_wc), decoded.time)


def test_served_frames_give_both_box_poses(sim: SimWorld) -> None:
    wm = AprilTagWorldModel.from_scene(sim.scene)
    report = update_from(wm, sim.render(0))
    assert report.outcomes == {"o1": "new", "o2": "new"}
    for box in sim.scene.movable:
        est = wm.estimates()[box.id]
        assert est.pose.distance_to(box.pose) < 0.02
        assert abs(math.degrees(est.pose.yaw - box.pose.yaw)) < 1.0
        assert not wm.check_moved(box.id, box.pose).moved


def test_turning_away_leaves_estimates_stale_and_unchanged(sim: SimWorld) -> None:
    wm = AprilTagWorldModel.from_scene(sim.scene)
    first = sim.render(0)
    update_from(wm, first)
    before = wm.estimates()
    yaw0 = sim.base_pose_tuple()[2]
    sim.set_tracks(-0.4, 0.4)                      # spin in place, away from the boxes
    steps = 0
    while abs(math.remainder(sim.base_pose_tuple()[2] - yaw0, 2 * math.pi)) < math.radians(150) and steps < 3000:
        sim.step(30)
        steps += 30
    sim.set_tracks(0.0, 0.0)
    sim.step(30)
    assert abs(math.remainder(sim.base_pose_tuple()[2] - yaw0, 2 * math.pi)) > math.radians(120)
    image = sim.render(1)
    assert image.time > first.time + 0.5
    report = update_from(wm, image)
    assert report.detections == []
    after = wm.estimates()
    assert set(after) == {"o1", "o2"}
    for box_id, est in after.items():
        assert est.pose == before[box_id].pose
        assert est.stale and est.age_s == pytest.approx(image.time - first.time, abs=1e-6)
        assert not wm.check_moved(box_id, before[box_id].pose).known
