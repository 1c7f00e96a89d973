"""pupil-apriltags wrapper: validates the image and intrinsics, returns plain detection records.

Bad inputs (wrong shape or dtype, empty, NaN, non-positive focal length, principal point outside the image)
raise ``PerceptionError`` with one clear line; a valid image with no tag (or random noise) simply yields
no detections.
"""

from __future__ import annotations

import atexit
import threading
from dataclasses import dataclass

import numpy as np
from namo_bt.perception.camera import CameraIntrinsics
from namo_bt.perception.errors import PerceptionError
from pupil_apriltags import Detector

TAG_FAMILY = "tag36h11"
MIN_IMAGE_SIDE = 16

# pupil-apriltags 1.0.4's Detector.__del__ frees the tag family before the detector that still points at
# it (use after free): destroying detectors segfaulted about one pytest run in two here. So detectors are
# created once per configuration, shared (each with a lock: one detect at a time), and never destroyed;
# at exit their pointers are dropped so __del__ does nothing (the OS reclaims the memory).
_DETECTORS: dict[tuple[float, int], tuple[Detector, threading.Lock]] = {}
_DETECTORS_LOCK = threading.Lock()


def _shared_detector(quad_decimate: float, nthreads: int) -> tuple[Detector, threading.Lock]:
    key = (float(quad_decimate), int(nthreads))
    with _DETECTORS_LOCK:
        if key not in _DETECTORS:
            det = Detector(families=TAG_FAMILY, nthreads=key[1], quad_decimate=key[0], refine_edges=1,
                           decode_sharpening=0.25)
            _DETECTORS[key] = (det, threading.Lock())
        return _DETECTORS[key]


@atexit.register
def _disarm_detectors() -> None:
    for det, _ in _DETECTORS.values():
        det.tag_detector_ptr = None


@dataclass(frozen=True)
class TagDetection:
    """One decoded tag: id, the 4 corner pixels (tag-frame order, see ``TagPlacement.corners_in_box``),
    quality figures and the detector's own 6-DoF pose of the tag in the camera frame (when a size is known)."""

    tag_id: int
    corners: np.ndarray          # 4x2 pixels
    center: np.ndarray           # 2 pixels
    hamming: int
    decision_margin: float
    pose_R: np.ndarray | None    # 3x3, tag frame -> camera frame
    pose_t: np.ndarray | None    # 3, tag centre in the camera frame (m)
    pose_err: float | None

    @property
    def side_px(self) -> float:
        """Mean edge length in pixels (how big the tag looks)."""
        c = self.corners
        return float(np.mean(np.linalg.norm(c - np.roll(c, -1, axis=0), axis=1)))


def to_gray(image: object) -> np.ndarray:
    """Validate ``image`` (HxW, HxWx3 RGB or HxWx4 RGBA, uint8) and return a contiguous grey uint8 array."""
    if not isinstance(image, np.ndarray):
        raise PerceptionError(f"image must be a numpy array, got {type(image).__name__}")
    if image.dtype != np.uint8:
        raise PerceptionError(f"image must be uint8, got dtype {image.dtype}")
    if image.ndim == 3 and image.shape[2] in (3, 4):
        rgb = image[:, :, :3].astype(np.float32)
        gray = (rgb @ np.array([0.299, 0.587, 0.114], dtype=np.float32)).round().astype(np.uint8)
    elif image.ndim == 2:
        gray = image
    else:
        raise PerceptionError(f"image must be HxW, HxWx3 or HxWx4, got shape {image.shape}")
    if min(gray.shape) < MIN_IMAGE_SIDE:
        raise PerceptionError(f"image is too small ({gray.shape[1]}x{gray.shape[0]}), need >= {MIN_IMAGE_SIDE} px")
    return np.ascontiguousarray(gray)


class TagDetector:
    """tag36h11 detector. With ``tag_size`` (black-square edge, m) and intrinsics, each detection also
    carries pupil-apriltags' own 6-DoF pose (box poses use a planar refinement instead, see box_pose.py)."""

    def __init__(self, tag_size: float | None = None, *, quad_decimate: float = 1.0, nthreads: int = 1,
                 max_hamming: int = 1, min_decision_margin: float = 20.0) -> None:
        if tag_size is not None and not tag_size > 0.0:
            raise PerceptionError(f"tag_size must be positive, got {tag_size}")
        if not quad_decimate >= 1.0:
            raise PerceptionError(f"quad_decimate must be >= 1, got {quad_decimate}")
        self._detector, self._lock = _shared_detector(quad_decimate, nthreads)
        self.tag_size = tag_size
        self.max_hamming = max_hamming
        self.min_decision_margin = min_decision_margin

    def detect(self, image: object, intrinsics: object | None = None) -> list[TagDetection]:
        """Detections in ``image``; ``intrinsics`` ((fx, fy, cx, cy) or ``CameraIntrinsics``) is validated
        against the image when given. Unreliable decodes (hamming, decision margin) are dropped."""
        gray = to_gray(image)
        intr = CameraIntrinsics.coerce(intrinsics, gray.shape) if intrinsics is not None else None
        with_pose = intr is not None and self.tag_size is not None
        with self._lock:
            if with_pose:
                raw = self._detector.detect(gray, True, intr.as_tuple(), self.tag_size)  # type: ignore[union-attr]
            else:
                raw = self._detector.detect(gray)
        out: list[TagDetection] = []
        for d in raw:
            if d.hamming > self.max_hamming or d.decision_margin < self.min_decision_margin:
                continue
            corners = tag_frame_order(np.asarray(d.corners, dtype=float))
            pose_R = np.asarray(d.pose_R, dtype=float) if with_pose else None
            pose_t = np.asarray(d.pose_t, dtype=float).ravel() if with_pose else None
            pose_err = float(d.pose_err) if with_pose else None
            out.append(TagDetection(int(d.tag_id), corners, np.asarray(d.center, dtype=float), int(d.hamming),
                                    float(d.decision_margin), pose_R, pose_t, pose_err))
        return out


def tag_frame_order(corners: np.ndarray) -> np.ndarray:
    """Reorder pupil-apriltags' corners to TL, TR, BR, BL of the tag seen upright (tag frame x right, y down).

    pupil-apriltags lists them counter-clockwise starting at the tag-frame corner (-, +), i.e.
    bottom-left, bottom-right, top-right, top-left (checked against rendered ground truth in the tests).
    """
    return corners[[3, 2, 1, 0]]
