"""Perception inputs: image/intrinsics/transform validation, camera frames and tag layout geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest
from namo_bt.perception.box_pose import BoxSpec
from namo_bt.perception.camera import (
    CameraIntrinsics,
    base_to_camera,
    camera_pose_from_base,
    look_at,
    validate_pose_matrix,
)
from namo_bt.perception.detector import TagDetector, to_gray
from namo_bt.perception.errors import PerceptionError
from namo_bt.perception.tag_layout import FACES, TAG_FRACTION, tag_placements
from namo_bt.perception.world_model import AprilTagWorldModel
from namo_bt.sim.tags import tag_image

from namo_bt.geometry import Pose2
from namo_bt.robot_model import CAMERA

GOOD_K = CAMERA.intrinsics


@pytest.fixture(scope="module")
def tag_frame() -> np.ndarray:
    """A 640x480 grey frame with tag 5 (from our generator) pasted in the middle."""
    frame = np.full((480, 640), 255, np.uint8)
    tag = tag_image(5)
    frame[112:368, 192:448] = tag
    return frame


@pytest.mark.parametrize(
    "image, message",
    [
        (np.zeros((480, 640), np.float32), "uint8"),
        (np.zeros((480, 640, 2), np.uint8), "shape"),
        (np.zeros((2, 480, 640, 3), np.uint8), "shape"),
        (np.zeros((8, 8), np.uint8), "too small"),
        (np.zeros((0, 640), np.uint8), "too small"),
        ([[0, 1], [2, 3]], "numpy array"),
        (None, "numpy array"),
    ],
)
def test_corrupted_images_raise_perception_error(image: object, message: str) -> None:
    with pytest.raises(PerceptionError, match=message):
        TagDetector().detect(image, GOOD_K)


@pytest.mark.parametrize(
    "intrinsics, message",
    [
        ((0.0, 415.0, 320.0, 240.0), "positive"),
        ((415.0, -1.0, 320.0, 240.0), "positive"),
        ((415.0, 415.0, 900.0, 240.0), "outside"),
        ((415.0, 415.0, 320.0, -5.0), "outside"),
        ((415.0, float("nan"), 320.0, 240.0), "finite"),
        ((415.0, 415.0, 320.0), "4 values"),
        ("fx", "numbers"),
        (CameraIntrinsics(415.0, 415.0, 160.0, 120.0, 320, 240), "320x240"),
    ],
)
def test_wrong_intrinsics_raise_perception_error(tag_frame: np.ndarray, intrinsics: object, message: str) -> None:
    with pytest.raises(PerceptionError, match=message):
        TagDetector().detect(tag_frame, intrinsics)


def test_garbage_image_gives_no_detection_and_no_crash() -> None:
    rng = np.random.default_rng(3)
    for image in (rng.integers(0, 256, (480, 640), dtype=np.uint8),
                  rng.integers(0, 256, (240, 320, 3), dtype=np.uint8),
                  np.zeros((480, 640), np.uint8), np.full((480, 640, 4), 255, np.uint8)):
        h, w = image.shape[:2]
        intrinsics = (GOOD_K[0] * h / 480, GOOD_K[1] * h / 480, w / 2, h / 2)
        assert TagDetector(tag_size=0.2).detect(image, intrinsics) == []


def test_generated_tag_is_detected_with_its_id(tag_frame: np.ndarray) -> None:
    dets = TagDetector(tag_size=0.2).detect(np.dstack([tag_frame] * 3), GOOD_K)
    assert [d.tag_id for d in dets] == [5]
    # corners come back TL, TR, BR, BL of the upright tag (black square is 200 px inside a 256 px plate)
    expected = np.array([[220, 140], [420, 140], [420, 340], [220, 340]], float)
    assert np.abs(dets[0].corners - expected).max() < 1.5
    assert dets[0].pose_t is not None and dets[0].pose_t[2] > 0


def test_world_model_rejects_bad_transform_and_stamp_without_changing_state(tag_frame: np.ndarray) -> None:
    wm = AprilTagWorldModel([BoxSpec("o1", (0.8, 0.6, 0.5), {"front": 5})])
    bad_T = np.eye(4)
    bad_T[0, 0] = 2.0
    for T, message in ((bad_T, "rotation"), (np.eye(3), "4x4"), (np.full((4, 4), np.nan), "NaN")):
        with pytest.raises(PerceptionError, match=message):
            wm.update(tag_frame, GOOD_K, T, 1.0)
    with pytest.raises(PerceptionError, match="stamp"):
        wm.update(tag_frame, GOOD_K, np.eye(4), float("inf"))
    assert wm.estimates() == {} and wm.latest_stamp is None


def test_to_gray_weights_rgb() -> None:
    img = np.zeros((20, 20, 3), np.uint8)
    img[..., 1] = 200
    assert int(to_gray(img)[0, 0]) == round(0.587 * 200)


def test_pose_matrix_validation_accepts_rigid_transforms() -> None:
    T = camera_pose_from_base(Pose2(1.0, 2.0, 0.7))
    assert np.allclose(validate_pose_matrix(T), T)


def test_base_camera_looks_forward_and_down() -> None:
    T_bc = base_to_camera(CAMERA)
    forward, down, right = T_bc[:3, 2], T_bc[:3, 1], T_bc[:3, 0]
    assert forward[0] > 0.9 and forward[2] == pytest.approx(-math.sin(CAMERA.pitch))
    assert right == pytest.approx([0.0, -1.0, 0.0])
    assert down[2] < -0.9
    assert np.allclose(T_bc[:3, :3] @ T_bc[:3, :3].T, np.eye(3)) and np.linalg.det(T_bc[:3, :3]) > 0
    T_wc = camera_pose_from_base(Pose2(0.0, 0.0, math.pi / 2))
    assert T_wc[:3, 2][1] > 0.9          # base turned to +y: camera looks along +y
    assert T_wc[2, 3] == pytest.approx(CAMERA.position[2])
    T_wb = np.eye(4)
    T_wb[:2, :2] = [[0.0, -1.0], [1.0, 0.0]]
    assert np.allclose(camera_pose_from_base(T_wb), T_wc)
    with pytest.raises(PerceptionError, match="base pose"):
        camera_pose_from_base(np.zeros((4, 4)))


def test_look_at_points_the_optical_axis_at_the_target() -> None:
    T = look_at(np.array([0.0, 0.0, 1.0]), np.array([2.0, 1.0, 0.0]))
    d = np.array([2.0, 1.0, -1.0])
    assert np.allclose(T[:3, 2], d / np.linalg.norm(d))
    assert T[:3, 1][2] < 0                 # image y points down in the world


@pytest.mark.parametrize("face", FACES)
def test_tag_frames_sit_on_their_faces_and_read_upright_from_outside(face: str) -> None:
    size = (0.8, 0.6, 0.5)
    (pl,) = tag_placements("b", size, {face: 3})
    R, t = pl.T_box_tag[:3, :3], pl.T_box_tag[:3, 3]
    assert np.allclose(R.T @ R, np.eye(3)) and np.linalg.det(R) == pytest.approx(1.0)
    normal = -R[:, 2]                                   # tag z points into the box
    assert np.allclose(t / np.linalg.norm(t), normal)
    half = size[0] / 2 if face in ("front", "back") else size[1] / 2
    assert float(t @ normal) == pytest.approx(half, abs=0.005)
    assert R[:, 1] == pytest.approx([0.0, 0.0, -1.0])   # tag y is down
    # viewer outside looking at the face: right = forward x up, forward = -normal
    assert np.allclose(R[:, 0], np.cross(-normal, [0.0, 0.0, 1.0]))
    assert pl.tag_size == pytest.approx(TAG_FRACTION * pl.plate_edge)
    corners = pl.corners_in_box()
    assert corners[0, 2] > corners[3, 2]                # TL above BL


def test_tag_layout_rejects_unknown_faces() -> None:
    with pytest.raises(ValueError, match="unknown tag face"):
        tag_placements("b", (1, 1, 1), {"top": 3})
