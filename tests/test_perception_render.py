"""End to end in real PyBullet (DIRECT, ER_TINY_RENDERER) with real pupil-apriltags: tag plates on boxes,
camera images, box poses recovered; occlusion and no-tag views leave the estimate stale, not wrong."""

from __future__ import annotations

import math
import os
from collections.abc import Iterator

import numpy as np
import pybullet as p
import pybullet_data
import pytest
from namo_bt.perception.box_pose import BoxSpec
from namo_bt.perception.camera import camera_pose_from_base, look_at
from namo_bt.perception.world_model import AprilTagWorldModel
from namo_bt.sim.tags import add_tagged_box, forget_tag_plates, intrinsics_for, move_box, render_camera

from namo_bt.geometry import Pose2, wrap_angle

SIZE = (0.8, 0.6, 0.5)
TAGS = {"front": 11, "back": 12, "left": 13, "right": 14}
BOX = Pose2(3.0, 0.5, 0.4)
W, H = 320, 240          # small frames keep the suite fast; the benchmark uses 640x480


@pytest.fixture(scope="module")
def world() -> Iterator[tuple[int, int]]:
    client = p.connect(p.DIRECT)
    p.setGravity(0, 0, -9.81, physicsClientId=client)
    p.loadURDF(os.path.join(pybullet_data.getDataPath(), "plane.urdf"), physicsClientId=client)
    body, plates = add_tagged_box(client, SIZE, BOX.x, BOX.y, BOX.yaw, TAGS)
    assert len(plates) == 4
    yield client, body
    forget_tag_plates(client)
    p.disconnect(client)


@pytest.fixture(autouse=True)
def box_home(world: tuple[int, int]) -> None:
    client, body = world
    move_box(client, body, BOX.x, BOX.y, BOX.yaw, SIZE[2] / 2)


def model() -> AprilTagWorldModel:
    return AprilTagWorldModel([BoxSpec("o1", SIZE, TAGS)])


def view_of_box(box: Pose2, distance: float, angle: float, face_yaw: float = 0.0) -> np.ndarray:
    """Camera at ``distance`` from the face whose outward normal is at ``face_yaw`` in the box frame,
    ``angle`` off that normal, at the robot camera's height, looking at the box centre."""
    a = box.yaw + face_yaw + angle
    half = SIZE[0] / 2 if abs(math.sin(face_yaw)) < 0.5 else SIZE[1] / 2
    eye = np.array([box.x + (half + distance) * math.cos(a), box.y + (half + distance) * math.sin(a), 0.95])
    return look_at(eye, np.array([box.x, box.y, SIZE[2] / 2]))


def frame(client: int, T_wc: np.ndarray, w: int = W, h: int = H) -> tuple[np.ndarray, tuple[float, ...]]:
    rgb, _ = render_camera(client, T_wc, width=w, height=h)
    return rgb, intrinsics_for(width=w, height=h)


@pytest.mark.parametrize("distance, angle_deg, face_yaw, width, tol_xy, tol_yaw_deg", [
    (1.0, 0.0, 0.0, 320, 0.02, 2.0),
    (1.0, 45.0, math.pi, 320, 0.02, 2.0),
    (2.0, 25.0, math.pi / 2, 320, 0.03, 2.0),
    (2.0, -45.0, -math.pi / 2, 320, 0.03, 2.0),
    (3.0, 0.0, 0.0, 640, 0.03, 2.0),        # a 3 m tag is ~25 px wide at 320x240: use full size
    (3.0, 30.0, math.pi, 640, 0.03, 2.0),
])
def test_box_pose_recovered_from_rendered_tags(world: tuple[int, int], distance: float, angle_deg: float,
                                               face_yaw: float, width: int, tol_xy: float,
                                               tol_yaw_deg: float) -> None:
    client, _ = world
    T = view_of_box(BOX, distance, math.radians(angle_deg), face_yaw)
    rgb, K = frame(client, T, width, width * 3 // 4)
    wm = model()
    report = wm.update(rgb, K, T, 0.0)
    est = wm.estimates()["o1"]
    assert report.outcomes == {"o1": "new"}
    assert est.pose.distance_to(BOX) < tol_xy, (est.pose, report.observations)
    assert abs(math.degrees(wrap_angle(est.pose.yaw - BOX.yaw))) < tol_yaw_deg
    assert not est.stale and est.confidence > 0.1


def test_full_resolution_robot_camera_frame_is_accurate(world: tuple[int, int]) -> None:
    """The real mount (namo_bt.robot_model.CAMERA) on a robot 1.5 m in front of the box's front face."""
    client, _ = world
    base = BOX.compose(SIZE[0] / 2 + 1.5 + 0.3, 0.1, math.pi)     # facing the box's front face
    T = camera_pose_from_base(base)
    rgb, K = frame(client, T, 640, 480)
    wm = model()
    wm.update(rgb, K, T, 0.0)
    est = wm.estimates()["o1"]
    assert est.pose.distance_to(BOX) < 0.01
    assert abs(math.degrees(wrap_angle(est.pose.yaw - BOX.yaw))) < 1.0


def test_occlusion_and_looking_away_keep_the_estimate_stale_not_wrong(world: tuple[int, int]) -> None:
    client, box_body = world
    T = view_of_box(BOX, 1.5, math.radians(10.0))
    wm = model()
    for k in range(3):
        wm.update(*frame(client, T), T, 0.1 * k)
    seen = wm.estimates()["o1"]
    assert not seen.stale and seen.pose.distance_to(BOX) < 0.02

    # a wall between camera and box: nothing detected
    eye = T[:3, 3]
    mid = 0.5 * (eye + np.array([BOX.x, BOX.y, 0.5]))
    wall_col = p.createCollisionShape(p.GEOM_BOX, halfExtents=[0.05, 1.0, 1.0], physicsClientId=client)
    wall_vis = p.createVisualShape(p.GEOM_BOX, halfExtents=[0.05, 1.0, 1.0], rgbaColor=[0.3, 0.3, 0.8, 1],
                                   physicsClientId=client)
    yaw = math.atan2(BOX.y - eye[1], BOX.x - eye[0])
    wall = p.createMultiBody(0.0, wall_col, wall_vis, [mid[0], mid[1], 1.0],
                             p.getQuaternionFromEuler([0.0, 0.0, yaw]), physicsClientId=client)
    try:
        report = wm.update(*frame(client, T), T, 1.0)
        assert report.detections == []
    finally:
        p.removeBody(wall, physicsClientId=client)
    occluded = wm.estimates()["o1"]
    assert occluded.stale and occluded.age_s == pytest.approx(0.8)
    assert occluded.pose == seen.pose                               # kept, not changed
    assert occluded.confidence < seen.confidence

    # the box is pushed away while the camera looks elsewhere: the old estimate stays (stale), never wrong
    move_box(client, box_body, BOX.x + 0.5, BOX.y, BOX.yaw, SIZE[2] / 2)
    away = look_at(np.array([0.0, 0.0, 0.95]), np.array([-3.0, 0.0, 0.0]))
    report = wm.update(*frame(client, away), away, 2.0)
    assert report.detections == []
    est = wm.estimates()["o1"]
    assert est.stale and est.pose == seen.pose
    check = wm.check_moved("o1", BOX)
    assert not check.moved and not check.known and "stale" in check.reason


def test_box_moved_is_adopted_after_confirmation_and_flagged(world: tuple[int, int]) -> None:
    client, box_body = world
    T = view_of_box(BOX, 1.5, 0.0)
    wm = model()
    wm.update(*frame(client, T), T, 0.0)
    assert not wm.check_moved("o1", BOX).moved

    moved = Pose2(BOX.x + 0.25, BOX.y - 0.15, BOX.yaw + 0.2)
    move_box(client, box_body, moved.x, moved.y, moved.yaw, SIZE[2] / 2)
    first = wm.update(*frame(client, T), T, 0.1)
    assert first.outcomes["o1"] == "pending"                       # one frame is not enough
    assert wm.estimates()["o1"].pose.distance_to(BOX) < 0.02
    second = wm.update(*frame(client, T), T, 0.2)
    assert second.outcomes["o1"] == "moved"
    est = wm.estimates()["o1"]
    assert est.pose.distance_to(moved) < 0.03
    check = wm.check_moved("o1", BOX)
    assert check.moved and check.known and check.dxy > 0.2


def test_a_wrong_camera_transform_for_one_frame_is_rejected_as_outlier(world: tuple[int, int]) -> None:
    client, _ = world
    T = view_of_box(BOX, 1.5, math.radians(15.0))
    rgb, K = frame(client, T)
    wm = model()
    wm.update(rgb, K, T, 0.0)
    wm.update(rgb, K, T, 0.1)
    glitch = T.copy()
    glitch[:3, 3] += [0.4, -0.3, 0.0]                             # odometry jump in one frame only
    assert wm.update(rgb, K, glitch, 0.2).outcomes["o1"] == "pending"
    assert wm.update(rgb, K, T, 0.3).outcomes["o1"] == "fused"
    est = wm.estimates()["o1"]
    assert est.pose.distance_to(BOX) < 0.02 and not est.stale
    assert wm.filter.tracks["o1"].rejected_outliers == 1


def test_plates_follow_a_box_pushed_by_physics(world: tuple[int, int]) -> None:
    client, box_body = world
    p.resetBaseVelocity(box_body, [0.8, 0.0, 0.0], [0.0, 0.0, 0.6], physicsClientId=client)
    for _ in range(120):
        p.stepSimulation(physicsClientId=client)
    (x, y, _), quat = p.getBasePositionAndOrientation(box_body, physicsClientId=client)
    truth = Pose2(x, y, p.getEulerFromQuaternion(quat)[2])
    assert truth.distance_to(BOX) > 0.05
    T = view_of_box(truth, 1.5, math.radians(-20.0))
    wm = model()
    wm.update(*frame(client, T), T, 0.0)
    est = wm.estimates()["o1"]
    assert est.pose.distance_to(truth) < 0.02
    assert abs(wrap_angle(est.pose.yaw - truth.yaw)) < math.radians(2.0)


@pytest.mark.parametrize("face, face_yaw", [("front", 0.0), ("back", math.pi), ("left", math.pi / 2),
                                            ("right", -math.pi / 2)])
def test_each_face_tag_reads_upright_from_outside(world: tuple[int, int], face: str, face_yaw: float) -> None:
    """The detector's own 6-DoF tag pose matches the placed tag frame: right id, not mirrored, not rotated."""
    from namo_bt.perception.camera import pose2_matrix
    from namo_bt.perception.detector import TagDetector
    from namo_bt.perception.tag_layout import tag_placements

    client, _ = world
    (pl,) = tag_placements("o1", SIZE, {face: TAGS[face]})
    T = view_of_box(BOX, 1.2, math.radians(10.0), face_yaw)
    rgb, K = frame(client, T, 640, 480)
    dets = TagDetector(tag_size=pl.tag_size).detect(rgb, K)
    assert [d.tag_id for d in dets] == [TAGS[face]]
    R_seen = T[:3, :3] @ dets[0].pose_R
    R_true = (pose2_matrix(BOX, SIZE[2] / 2) @ pl.T_box_tag)[:3, :3]
    angle = math.degrees(math.acos(np.clip((np.trace(R_seen.T @ R_true) - 1.0) / 2.0, -1.0, 1.0)))
    assert angle < 3.0


def test_two_boxes_in_one_frame_are_both_estimated() -> None:
    client = p.connect(p.DIRECT)
    try:
        a, b = Pose2(3.0, 0.7, 0.3), Pose2(3.2, -0.8, -0.5)
        add_tagged_box(client, SIZE, a.x, a.y, a.yaw, TAGS)
        tags_b = {"front": 21, "back": 22, "left": 23, "right": 24}
        add_tagged_box(client, SIZE, b.x, b.y, b.yaw, tags_b)
        T = look_at(np.array([0.8, 0.0, 0.95]), np.array([3.1, 0.0, 0.25]))
        wm = AprilTagWorldModel([BoxSpec("a", SIZE, TAGS), BoxSpec("b", SIZE, tags_b)])
        wm.update(*frame(client, T, 640, 480), T, 0.0)
        est = wm.estimates()
        assert set(est) == {"a", "b"}
        assert est["a"].pose.distance_to(a) < 0.02 and est["b"].pose.distance_to(b) < 0.02
    finally:
        forget_tag_plates(client)
        p.disconnect(client)


def test_knocked_over_box_is_rejected_not_misread(world: tuple[int, int]) -> None:
    """A box lying on its side breaks the upright-box model: its tags are rejected, no estimate appears."""
    client, box_body = world
    p.resetBasePositionAndOrientation(box_body, [BOX.x, BOX.y, SIZE[1] / 2],
                                      p.getQuaternionFromEuler([math.pi / 2, 0.0, BOX.yaw]), physicsClientId=client)
    T = view_of_box(BOX, 1.2, math.radians(5.0))
    wm = model()
    report = wm.update(*frame(client, T, 640, 480), T, 0.0)
    assert report.detections, "the front tag (now lying sideways) should still be decoded"
    assert "o1" not in wm.estimates()
    assert any("tilted" in reason or "reprojection" in reason for _, reason in report.rejected)


def test_one_degree_camera_pitch_error_costs_centimetres_not_decimetres(world: tuple[int, int]) -> None:
    """Extrinsic error: perception is told a pitch 1 degree off; the free, softly constrained box height
    absorbs most of it (a fixed-height fit was off by 7-25 cm at 1.5-3 m)."""
    client, _ = world
    T = view_of_box(BOX, 2.0, math.radians(20.0))
    rgb, K = frame(client, T, 640, 480)
    e = math.radians(1.0)
    tilt = np.eye(4)
    tilt[1:3, 1:3] = [[math.cos(e), -math.sin(e)], [math.sin(e), math.cos(e)]]
    wm = model()
    wm.update(rgb, K, T @ tilt, 0.0)
    est = wm.estimates()["o1"]
    assert est.pose.distance_to(BOX) < 0.03
    assert abs(math.degrees(wrap_angle(est.pose.yaw - BOX.yaw))) < 1.0
