"""Box pose (x, y, yaw) from the tags visible on its faces in one image.

The box stands upright (no roll or pitch), so the unknowns are x, y, yaw and the centre height z, which
has a soft prior at half the box height (sigma ``HEIGHT_PRIOR_SIGMA``). Leaving z free matters: with z
fixed, a 1 degree camera pitch error moved far boxes by 7-25 cm in range (range came from the elevation
angle); with z free, range comes from the tag's size and the pitch error goes mostly into z.
All visible tag corners of the box are fitted jointly by Levenberg-Marquardt on the reprojection error,
started from OpenCV's IPPE square solution of the largest tag (of IPPE's two mirror solutions, the one with
the most vertical tag is kept; this removes the planar pose flip of small or oblique tags). The fit's
Jacobian gives the (x, y, yaw) covariance for the fusion filter.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np
from namo_bt.perception.camera import CameraIntrinsics
from namo_bt.perception.detector import TagDetection
from namo_bt.perception.tag_layout import TagPlacement, tag_placements
from scipy.optimize import least_squares

from namo_bt.geometry import Pose2, wrap_angle

#: Assumed corner noise (px) for the covariance of a fit.
CORNER_SIGMA_PX = 0.5
#: Prior sigma (m) of the box centre height around half the box height (floor contact, camera extrinsics).
HEIGHT_PRIOR_SIGMA = 0.05


@dataclass(frozen=True)
class BoxSpec:
    """What perception must know about a box: its id, size (length, width, height) and face tags."""

    box_id: str
    size: tuple[float, float, float]
    tags: Mapping[str, int]


class TagMap:
    """tag id -> the placements (box, face) carrying it; usually exactly one."""

    def __init__(self, boxes: Iterable[BoxSpec]) -> None:
        self.boxes: dict[str, BoxSpec] = {}
        self.by_tag: dict[int, list[TagPlacement]] = {}
        for box in boxes:
            if box.box_id in self.boxes:
                raise ValueError(f"duplicate box id {box.box_id!r}")
            self.boxes[box.box_id] = box
            for placement in tag_placements(box.box_id, box.size, box.tags):
                self.by_tag.setdefault(placement.tag_id, []).append(placement)

    @staticmethod
    def from_scene(scene: object) -> TagMap:
        """From a ``namo_bt.scene.Scene``: every movable box (boxes without tags are simply never seen)."""
        return TagMap(BoxSpec(b.id, tuple(b.size), dict(b.tags)) for b in scene.movable)  # type: ignore[attr-defined]


@dataclass(frozen=True)
class BoxObservation:
    """One box's pose from one image."""

    box_id: str
    pose: Pose2
    cov: np.ndarray                  # 3x3 covariance of (x, y, yaw)
    rms_px: float                    # reprojection RMS of the fit
    tag_ids: tuple[int, ...]
    faces: tuple[str, ...]
    distance: float                  # camera-to-box-centre distance (m)
    tilt: float                      # IPPE tag tilt from vertical of the initial solution (rad)
    height_error: float = 0.0        # fitted centre height minus half the box height (m)
    ambiguous: bool = False          # built from a tag id that several placements share
    candidates_of: int | None = None  # the shared tag id, when ``ambiguous``

    @property
    def sigma_xy(self) -> float:
        return float(math.sqrt(max(self.cov[0, 0], self.cov[1, 1])))

    @property
    def sigma_yaw(self) -> float:
        return float(math.sqrt(self.cov[2, 2]))


@dataclass
class FrameObservations:
    """Everything one image said: box observations and why the other detections were not used."""

    observations: list[BoxObservation] = field(default_factory=list)
    rejected: list[tuple[int, str]] = field(default_factory=list)   # (tag id, reason)


def _box_matrix(x: float, y: float, yaw: float, z: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    T[:3, 3] = (x, y, z)
    return T


def _project_box_corners(params: np.ndarray, corners_box: np.ndarray, T_cw: np.ndarray,
                         K: np.ndarray) -> np.ndarray:
    """Pixels of box-frame points for box parameters (x, y, yaw, z)."""
    T_cb = T_cw @ _box_matrix(params[0], params[1], params[2], params[3])
    pc = corners_box @ T_cb[:3, :3].T + T_cb[:3, 3]
    uv = pc @ K.T
    return uv[:, :2] / np.maximum(uv[:, 2:3], 1e-6)


def _initial_pose(det: TagDetection, placement: TagPlacement, intr: CameraIntrinsics,
                  T_wc: np.ndarray) -> tuple[Pose2, float] | None:
    """Planar box pose from one tag by IPPE; returns (pose, tilt) of the more vertical of the two solutions."""
    h = placement.tag_size / 2.0
    # IPPE_SQUARE wants the corners (-h, h), (h, h), (h, -h), (-h, -h): in our y-down tag frame that is
    # BL, BR, TR, TL, so the pose comes out in our tag frame.
    obj = np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])
    img = det.corners[[3, 2, 1, 0]].astype(np.float64)
    ok, rvecs, tvecs, _ = cv2.solvePnPGeneric(obj, img, intr.K, None, flags=cv2.SOLVEPNP_IPPE_SQUARE)
    if not ok or len(rvecs) == 0:
        return None
    best: tuple[float, Pose2] | None = None
    T_tb = np.linalg.inv(placement.T_box_tag)
    for rvec, tvec in zip(rvecs, tvecs, strict=True):
        T_ct = np.eye(4)
        T_ct[:3, :3] = cv2.Rodrigues(rvec)[0]
        T_ct[:3, 3] = np.asarray(tvec).ravel()
        T_wb = T_wc @ T_ct @ T_tb
        tilt = math.acos(float(np.clip(T_wb[2, 2], -1.0, 1.0)))     # box z axis vs world up
        pose = Pose2(float(T_wb[0, 3]), float(T_wb[1, 3]), wrap_angle(math.atan2(T_wb[1, 0], T_wb[0, 0])))
        if best is None or tilt < best[0]:
            best = (tilt, pose)
    assert best is not None
    return best[1], best[0]


def fit_box(box: BoxSpec, dets: Sequence[tuple[TagDetection, TagPlacement]], intr: CameraIntrinsics,
            T_wc: np.ndarray) -> BoxObservation | None:
    """Joint planar fit of one box from its detected tags; ``None`` if no initial solution exists."""
    main = max(dets, key=lambda dp: dp[0].side_px)
    init = _initial_pose(main[0], main[1], intr, T_wc)
    if init is None:
        return None
    pose0, tilt = init
    z0 = box.size[2] / 2.0
    corners_box = np.vstack([pl.corners_in_box() for _, pl in dets])
    pixels = np.vstack([d.corners for d, _ in dets])
    T_cw = np.linalg.inv(T_wc)
    K = intr.K
    prior_weight = CORNER_SIGMA_PX / HEIGHT_PRIOR_SIGMA      # height prior in the same units as a pixel

    def residual(q: np.ndarray) -> np.ndarray:
        r_px = (_project_box_corners(q, corners_box, T_cw, K) - pixels).ravel()
        return np.append(r_px, prior_weight * (q[3] - z0))

    sol = least_squares(residual, np.array([*pose0.as_tuple(), z0]), method="lm", x_scale=[0.1, 0.1, 0.1, 0.1])
    r_px = sol.fun[:-1]
    rms = float(math.sqrt(np.mean(r_px**2)))
    J = sol.jac
    try:
        cov = (CORNER_SIGMA_PX**2 * np.linalg.inv(J.T @ J))[:3, :3]
    except np.linalg.LinAlgError:
        cov = np.diag([1.0, 1.0, 1.0])
    x, y, yaw, z = sol.x
    centre_c = T_cw @ np.array([x, y, z, 1.0])
    return BoxObservation(box_id=box.box_id, pose=Pose2(float(x), float(y), wrap_angle(float(yaw))), cov=cov,
                          rms_px=rms, tag_ids=tuple(d.tag_id for d, _ in dets), faces=tuple(pl.face for _, pl in dets),
                          distance=float(np.linalg.norm(centre_c[:3])), tilt=tilt, height_error=float(z - z0))


@dataclass(frozen=True)
class FitLimits:
    """Quality gates for a box observation."""

    max_rms_px: float = 2.0            # reprojection RMS after the fit
    max_tilt_deg: float = 25.0         # the IPPE tag must look roughly vertical
    min_side_px: float = 12.0          # smallest tag that is trusted
    max_distance: float = 8.0          # m
    max_height_error: float = 0.15     # m: fitted centre height vs half the box height (not on the floor?)


def observe_boxes(detections: Sequence[TagDetection], intr: CameraIntrinsics, T_wc: np.ndarray,
                  tag_map: TagMap, limits: FitLimits = FitLimits()) -> FrameObservations:
    """Box observations of one image. Tags shared by several placements give one single-tag candidate
    per placement, flagged ``ambiguous`` (the world model picks the one consistent with its estimate)."""
    out = FrameObservations()
    unique: dict[str, list[tuple[TagDetection, TagPlacement]]] = {}
    shared: list[tuple[TagDetection, list[TagPlacement]]] = []
    for det in detections:
        placements = tag_map.by_tag.get(det.tag_id)
        if not placements:
            out.rejected.append((det.tag_id, "tag id is not on any known box"))
            continue
        if det.side_px < limits.min_side_px:
            out.rejected.append((det.tag_id, f"tag too small ({det.side_px:.1f} px)"))
            continue
        if len(placements) == 1:
            unique.setdefault(placements[0].box_id, []).append((det, placements[0]))
        else:
            shared.append((det, placements))

    def accept(obs: BoxObservation | None, tag_ids: Iterable[int]) -> None:
        ids = list(tag_ids)
        if obs is None:
            out.rejected.extend((t, "no pose solution") for t in ids)
        elif obs.rms_px > limits.max_rms_px:
            out.rejected.extend((t, f"reprojection error {obs.rms_px:.2f} px") for t in ids)
        elif math.degrees(obs.tilt) > limits.max_tilt_deg:
            out.rejected.extend((t, f"tag tilted {math.degrees(obs.tilt):.0f} deg from vertical") for t in ids)
        elif abs(obs.height_error) > limits.max_height_error:
            out.rejected.extend((t, f"box centre {obs.height_error:+.2f} m off its floor height") for t in ids)
        elif obs.distance > limits.max_distance:
            out.rejected.extend((t, f"too far ({obs.distance:.1f} m)") for t in ids)
        else:
            out.observations.append(obs)

    for box_id, dets in unique.items():
        accept(fit_box(tag_map.boxes[box_id], dets, intr, T_wc), (d.tag_id for d, _ in dets))
    for det, placements in shared:
        for placement in placements:
            obs = fit_box(tag_map.boxes[placement.box_id], [(det, placement)], intr, T_wc)
            if obs is not None:
                obs = BoxObservation(**{**obs.__dict__, "ambiguous": True, "candidates_of": det.tag_id})
            accept(obs, [det.tag_id])
    return out
