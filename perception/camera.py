"""Pinhole camera model and the camera-to-world transform of the robot's base camera.

Camera frame = OpenCV optical frame: x right, y down, z forward (the frame pupil-apriltags returns poses
in). ``T_wc`` is the 4x4 pose of that frame in the world: p_world = T_wc @ p_camera.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from namo_bt.perception.errors import PerceptionError

from namo_bt.geometry import Pose2
from namo_bt.robot_model import CAMERA, CameraMount


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics in pixels for an image of ``width`` x ``height`` (no distortion)."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def as_tuple(self) -> tuple[float, float, float, float]:
        return (self.fx, self.fy, self.cx, self.cy)

    @staticmethod
    def from_mount(mount: CameraMount = CAMERA) -> CameraIntrinsics:
        fx, fy, cx, cy = mount.intrinsics
        return CameraIntrinsics(fx, fy, cx, cy, mount.width, mount.height)

    @staticmethod
    def coerce(value: object, image_shape: tuple[int, ...]) -> CameraIntrinsics:
        """Accept ``CameraIntrinsics`` or a 4-sequence (fx, fy, cx, cy) for an image of ``image_shape``;
        validate it against that image. Raises ``PerceptionError`` with the reason."""
        h, w = int(image_shape[0]), int(image_shape[1])
        if isinstance(value, CameraIntrinsics):
            intr = value
            if (intr.width, intr.height) != (w, h):
                raise PerceptionError(
                    f"intrinsics are for a {intr.width}x{intr.height} image but the image is {w}x{h}")
        else:
            try:
                vals = [float(v) for v in value]  # type: ignore[union-attr]
            except (TypeError, ValueError):
                raise PerceptionError(f"intrinsics must be (fx, fy, cx, cy) numbers, got {value!r}") from None
            if len(vals) != 4:
                raise PerceptionError(f"intrinsics must have 4 values (fx, fy, cx, cy), got {len(vals)}")
            intr = CameraIntrinsics(vals[0], vals[1], vals[2], vals[3], w, h)
        intr.validate()
        return intr

    def validate(self) -> None:
        """Reject non-finite or non-positive focal lengths and a principal point outside the image."""
        vals = (self.fx, self.fy, self.cx, self.cy)
        if not all(math.isfinite(v) for v in vals):
            raise PerceptionError(f"intrinsics must be finite, got fx={self.fx} fy={self.fy} cx={self.cx} cy={self.cy}")
        if self.fx <= 0.0 or self.fy <= 0.0:
            raise PerceptionError(f"focal lengths must be positive, got fx={self.fx} fy={self.fy}")
        if not (0.0 <= self.cx <= self.width and 0.0 <= self.cy <= self.height):
            raise PerceptionError(
                f"principal point ({self.cx}, {self.cy}) lies outside the {self.width}x{self.height} image")


def validate_pose_matrix(T: object, name: str = "T_wc") -> np.ndarray:
    """Return ``T`` as a float 4x4 rigid transform, or raise ``PerceptionError`` saying what is wrong."""
    try:
        M = np.asarray(T, dtype=float)
    except (TypeError, ValueError):
        raise PerceptionError(f"{name} must be a 4x4 matrix of numbers") from None
    if M.shape != (4, 4):
        raise PerceptionError(f"{name} must be 4x4, got shape {M.shape}")
    if not np.all(np.isfinite(M)):
        raise PerceptionError(f"{name} contains NaN or infinity")
    R = M[:3, :3]
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-5) or np.linalg.det(R) < 0.0:
        raise PerceptionError(f"{name} rotation is not a proper rotation matrix")
    if not np.allclose(M[3], [0.0, 0.0, 0.0, 1.0]):
        raise PerceptionError(f"{name} last row must be [0, 0, 0, 1]")
    return M


def base_to_camera(mount: CameraMount = CAMERA) -> np.ndarray:
    """4x4 pose of the optical frame in the base frame: looking along base +x, pitched down by ``mount.pitch``."""
    c, s = math.cos(mount.pitch), math.sin(mount.pitch)
    forward = np.array([c, 0.0, -s])
    right = np.array([0.0, -1.0, 0.0])
    down = np.cross(forward, right)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2] = right, down, forward
    T[:3, 3] = mount.position
    return T


def pose2_matrix(pose: Pose2, z: float = 0.0) -> np.ndarray:
    """4x4 transform of a planar pose at height ``z``."""
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    T[:3, 3] = (pose.x, pose.y, z)
    return T


def camera_pose_from_base(base_pose: Pose2 | np.ndarray, mount: CameraMount = CAMERA) -> np.ndarray:
    """T_wc of the base camera for a robot whose base frame (on the ground) is at ``base_pose``: a planar
    ``Pose2`` or a full 4x4 base pose (e.g. from the simulator's state, if the base pitches or rolls)."""
    T_wb = pose2_matrix(base_pose) if isinstance(base_pose, Pose2) else validate_pose_matrix(base_pose, "base pose")
    return T_wb @ base_to_camera(mount)


def look_at(eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    """T_wc of a camera at ``eye`` looking at ``target`` (optical frame, world z up), for tests and benchmarks."""
    up = np.array([0.0, 0.0, 1.0])
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    forward = target - eye
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, up)
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = right, down, forward, eye
    return T


def project(points_world: np.ndarray, T_wc: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Pixel coordinates (Nx2) of world points (Nx3) seen by a camera at T_wc."""
    T_cw = np.linalg.inv(T_wc)
    pc = points_world @ T_cw[:3, :3].T + T_cw[:3, 3]
    uv = pc @ K.T
    return uv[:, :2] / uv[:, 2:3]
