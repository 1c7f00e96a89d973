"""Per-box pose estimates from camera images: the API the executive uses for ``--perception apriltag``.

Typical use::

    wm = AprilTagWorldModel.from_scene(scene)                 # tags and sizes from the scene file
    report = wm.update(rgb, intrinsics, T_wc, stamp)          # each camera frame
    for box_id, est in wm.estimates().items():                # BoxEstimate(pose, confidence, age_s, stale)
        ...
    check = wm.check_moved("o1", expected_pose)               # MoveCheck(moved, ...) -> replan if moved

* ``image``: HxW grey or HxWx3 RGB uint8. ``intrinsics``: (fx, fy, cx, cy) px or ``CameraIntrinsics``.
  ``T_wc``: 4x4 camera (OpenCV optical frame) in the world, e.g.
  ``namo_bt.perception.camera.camera_pose_from_base(base_pose)``. ``stamp``: seconds (any monotonic clock).
* Bad inputs raise ``PerceptionError`` (one line); the model's state is left untouched.
* A box not seen in a frame keeps its last estimate; its ``age_s`` grows and after ``stale_after_s`` it is
  ``stale``. Stale estimates never claim a box moved.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

from namo_bt.perception.box_pose import BoxObservation, BoxSpec, FitLimits, TagMap, observe_boxes
from namo_bt.perception.camera import CameraIntrinsics, validate_pose_matrix
from namo_bt.perception.detector import TagDetection, TagDetector, to_gray
from namo_bt.perception.errors import PerceptionError
from namo_bt.perception.fusion import BoxFilter, FusionParams

from namo_bt.geometry import Pose2, wrap_angle


@dataclass(frozen=True)
class BoxEstimate:
    """Current belief about one box."""

    pose: Pose2
    confidence: float        # 0..1: precision of the estimate times freshness
    age_s: float             # time since the box was last observed (inf if only seeded)
    stale: bool              # not observed for more than ``stale_after_s``
    sigma_xy: float = 0.0    # 1-sigma position uncertainty (m)
    sigma_yaw: float = 0.0   # 1-sigma heading uncertainty (rad)
    n_observations: int = 0
    ambiguous: bool = False  # only ever seen through tag ids shared by several placements


@dataclass(frozen=True)
class MoveCheck:
    """Result of comparing an estimate with where the box is expected to be."""

    box_id: str
    moved: bool
    known: bool              # a fresh (non-stale) estimate exists
    dxy: float = 0.0         # position difference (m)
    dyaw: float = 0.0        # heading difference (rad, wrapped)
    reason: str = ""


@dataclass
class FrameReport:
    """What one ``update`` did."""

    stamp: float
    detections: list[TagDetection] = field(default_factory=list)
    observations: list[BoxObservation] = field(default_factory=list)
    outcomes: dict[str, str] = field(default_factory=dict)        # box id -> new/fused/pending/moved
    rejected: list[tuple[int, str]] = field(default_factory=list)  # (tag id, reason)
    seconds: float = 0.0


@dataclass(frozen=True)
class WorldModelParams:
    stale_after_s: float = 0.5
    confidence_tau_s: float = 2.0       # confidence halves roughly every 1.4 s unseen
    confidence_sigma_ref: float = 0.03  # position sigma (m) at which precision confidence is 0.5
    fusion: FusionParams = FusionParams()
    limits: FitLimits = FitLimits()
    quad_decimate: float = 1.0


class AprilTagWorldModel:
    """Box estimates keyed by box id, updated from (image, intrinsics, T_wc, stamp)."""

    def __init__(self, boxes: Iterable[BoxSpec], params: WorldModelParams = WorldModelParams()) -> None:
        self.params = params
        self.tag_map = TagMap(boxes)
        self.detector = TagDetector(quad_decimate=params.quad_decimate)
        self.filter = BoxFilter(params.fusion)
        self.latest_stamp: float | None = None

    @staticmethod
    def from_scene(scene: object, params: WorldModelParams = WorldModelParams(),
                   seed_from_scene: bool = False, stamp: float = 0.0) -> AprilTagWorldModel:
        """Model for a ``namo_bt.scene.Scene``; optionally seeded with the scene's poses as a weak prior."""
        wm = AprilTagWorldModel(TagMap.from_scene(scene).boxes.values(), params)
        if seed_from_scene:
            for box in scene.movable:  # type: ignore[attr-defined]
                wm.filter.seed(box.id, box.pose, stamp)
        return wm

    # --- updates ----------------------------------------------------------------------------------
    def update(self, image: object, intrinsics: object, T_wc: object, stamp: float) -> FrameReport:
        """Detect tags in one frame and fuse the box poses they give. Raises ``PerceptionError`` on bad input."""
        t0 = time.perf_counter()
        gray = to_gray(image)
        intr = CameraIntrinsics.coerce(intrinsics, gray.shape)
        T = validate_pose_matrix(T_wc, "T_wc")
        try:
            stamp = float(stamp)
        except (TypeError, ValueError):
            raise PerceptionError(f"stamp must be a number of seconds, got {stamp!r}") from None
        if not math.isfinite(stamp):
            raise PerceptionError(f"stamp must be a finite number of seconds, got {stamp!r}")
        if self.latest_stamp is not None and stamp < self.latest_stamp:
            raise PerceptionError(f"stamp {stamp} is older than the last frame ({self.latest_stamp})")
        detections = self.detector.detect(gray, intr)
        frame = observe_boxes(detections, intr, T, self.tag_map, self.params.limits)
        report = FrameReport(stamp=float(stamp), detections=detections, rejected=list(frame.rejected))
        self.filter.predict(float(stamp))
        chosen = self._resolve_ambiguous(frame.observations, report)
        seen: set[str] = set()
        for obs in chosen:
            report.outcomes[obs.box_id] = self.filter.observe(obs, float(stamp))
            report.observations.append(obs)
            seen.add(obs.box_id)
        self.filter.end_frame(seen)
        self.latest_stamp = float(stamp)
        report.seconds = time.perf_counter() - t0
        return report

    def _resolve_ambiguous(self, observations: list[BoxObservation], report: FrameReport) -> list[BoxObservation]:
        """Keep unique-tag observations; for each shared tag id keep the candidate that agrees with an existing
        estimate or seeded prior (if several boxes are possible and none is tracked, drop it as ambiguous)."""
        unique = [o for o in observations if not o.ambiguous]
        have = {o.box_id for o in unique}
        groups: dict[int, list[BoxObservation]] = {}
        for o in observations:
            if o.ambiguous and o.candidates_of is not None:
                groups.setdefault(o.candidates_of, []).append(o)
        out = list(unique)
        for tag_id, cands in groups.items():
            cands = [c for c in cands if c.box_id not in have]
            if not cands:
                continue
            tracked = [c for c in cands if c.box_id in self.filter.tracks]      # seen or seeded
            consistent = [c for c in tracked if self.filter.is_consistent(c)]
            if len(consistent) >= 1:
                best = min(consistent, key=lambda c: _pose_gap(self.filter.tracks[c.box_id].pose, c.pose))
                out.append(best)
                have.add(best.box_id)
            elif len({c.box_id for c in cands}) == 1 and not tracked:
                out.append(cands[0])       # same box, several faces: pose ambiguous, flagged
                have.add(cands[0].box_id)
            else:
                report.rejected.append((tag_id, "tag id shared by several boxes and no estimate to choose by"))
        return out

    # --- queries ----------------------------------------------------------------------------------
    def estimates(self, now: float | None = None) -> dict[str, BoxEstimate]:
        """Current estimate of every box ever seen (or seeded). ``now`` defaults to the latest frame stamp."""
        t = self.latest_stamp if now is None else float(now)
        out: dict[str, BoxEstimate] = {}
        for box_id, track in self.filter.tracks.items():
            age = math.inf if track.n_observations == 0 else max(0.0, (t if t is not None else 0.0) - track.last_seen)
            precision = 1.0 / (1.0 + (track.sigma_xy / self.params.confidence_sigma_ref) ** 2)
            freshness = 0.0 if math.isinf(age) else math.exp(-age / self.params.confidence_tau_s)
            confidence = precision * freshness * (0.5 if track.ambiguous else 1.0)
            out[box_id] = BoxEstimate(pose=track.pose, confidence=float(confidence), age_s=float(age),
                                      stale=age > self.params.stale_after_s, sigma_xy=track.sigma_xy,
                                      sigma_yaw=track.sigma_yaw, n_observations=track.n_observations,
                                      ambiguous=track.ambiguous)
        return out

    def check_moved(self, box_id: str, expected: Pose2, tol_xy: float = 0.10,
                    tol_yaw: float = math.radians(10.0), now: float | None = None) -> MoveCheck:
        """Did ``box_id`` move away from ``expected`` by more than the tolerances (per a fresh estimate)?

        The estimate's own 2-sigma uncertainty is added to the tolerances so noise alone never triggers.
        Without a fresh estimate the answer is ``moved=False, known=False``: the caller decides.
        """
        est = self.estimates(now).get(box_id)
        if est is None:
            return MoveCheck(box_id, moved=False, known=False, reason="never observed")
        dxy = expected.distance_to(est.pose)
        dyaw = wrap_angle(est.pose.yaw - expected.yaw)
        if est.stale:
            return MoveCheck(box_id, moved=False, known=False, dxy=dxy, dyaw=dyaw,
                             reason=f"estimate stale ({est.age_s:.1f} s old)")
        moved_xy = dxy > tol_xy + 2.0 * est.sigma_xy
        moved_yaw = abs(dyaw) > tol_yaw + 2.0 * est.sigma_yaw
        reason = ""
        if moved_xy or moved_yaw:
            reason = f"moved {dxy:.3f} m, {math.degrees(dyaw):.1f} deg from the expected pose"
        return MoveCheck(box_id, moved=moved_xy or moved_yaw, known=True, dxy=dxy, dyaw=dyaw, reason=reason)

    def moved_boxes(self, expected: Mapping[str, Pose2], **kw: float) -> list[MoveCheck]:
        """``check_moved`` for every expected box; only those that moved."""
        return [c for c in (self.check_moved(b, p, **kw) for b, p in expected.items()) if c.moved]


def _pose_gap(a: Pose2, b: Pose2) -> float:
    return a.distance_to(b) + 0.3 * abs(wrap_angle(a.yaw - b.yaw))


__all__ = ["AprilTagWorldModel", "BoxEstimate", "BoxSpec", "FrameReport", "MoveCheck", "WorldModelParams"]
