"""Fusion over frames and tags: filtering, outlier gating, confirmed moves, ambiguity, confidence and age.

Observations are built by projecting known box corners through a known camera (no renderer needed), then
run through the same fitting code as real images.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from namo_bt.perception.box_pose import BoxSpec, TagMap, fit_box
from namo_bt.perception.camera import CameraIntrinsics, look_at, pose2_matrix, project
from namo_bt.perception.detector import TagDetection
from namo_bt.perception.world_model import AprilTagWorldModel

from namo_bt.geometry import Pose2

SIZE = (0.8, 0.6, 0.5)
INTR = CameraIntrinsics(415.7, 415.7, 320.5, 239.5, 640, 480)


def synthetic_detections(tag_map: TagMap, truth: dict[str, Pose2], T_wc: np.ndarray, noise_px: float = 0.0,
                         seed: int = 0) -> list[TagDetection]:
    """Detections of every tag facing the camera, corners projected from ground truth (+ noise)."""
    rng = np.random.default_rng(seed)
    out = []
    cam = T_wc[:3, 3]
    for pl in (pl for placements in tag_map.by_tag.values() for pl in placements):
        tag_id = pl.tag_id
        T_wb = pose2_matrix(truth[pl.box_id], z=tag_map.boxes[pl.box_id].size[2] / 2)
        T_wt = T_wb @ pl.T_box_tag
        if float((cam - T_wt[:3, 3]) @ -T_wt[:3, 2]) <= 0.0:     # seen from behind
            continue
        corners_w = (T_wb[:3, :3] @ pl.corners_in_box().T).T + T_wb[:3, 3]
        px = project(corners_w, T_wc, INTR.K) + rng.normal(0.0, noise_px, (4, 2))
        if not ((px >= 0).all() and (px[:, 0] < INTR.width).all() and (px[:, 1] < INTR.height).all()):
            continue
        out.append(TagDetection(tag_id, px, px.mean(axis=0), 0, 80.0, None, None, None))
    return out


def feed(wm: AprilTagWorldModel, dets: list[TagDetection], T_wc: np.ndarray, stamp: float) -> dict[str, str]:
    """Run the world model's per-frame logic on given detections (what ``update`` does after detect())."""
    from namo_bt.perception.box_pose import observe_boxes
    from namo_bt.perception.world_model import FrameReport

    frame = observe_boxes(dets, INTR, T_wc, wm.tag_map, wm.params.limits)
    report = FrameReport(stamp=stamp)
    wm.filter.predict(stamp)
    seen = set()
    for obs in wm._resolve_ambiguous(frame.observations, report):
        report.outcomes[obs.box_id] = wm.filter.observe(obs, stamp)
        seen.add(obs.box_id)
    wm.filter.end_frame(seen)
    wm.latest_stamp = stamp
    return report.outcomes


def camera_facing(box: Pose2, distance: float = 1.8, angle: float = 0.3) -> np.ndarray:
    a = box.yaw + angle
    eye = np.array([box.x + distance * math.cos(a), box.y + distance * math.sin(a), 0.95])
    return look_at(eye, np.array([box.x, box.y, 0.25]))


def test_fit_recovers_exact_pose_from_noise_free_corners() -> None:
    box = BoxSpec("o1", SIZE, {"front": 1, "left": 2})
    tm = TagMap([box])
    truth = Pose2(2.0, 1.0, 0.5)
    T = camera_facing(truth, angle=0.6)
    dets = synthetic_detections(tm, {"o1": truth}, T)
    assert sorted(d.tag_id for d in dets) == [1, 2]
    obs = fit_box(box, [(d, tm.by_tag[d.tag_id][0]) for d in dets], INTR, T)
    assert obs is not None and obs.rms_px < 1e-6
    assert obs.pose.distance_to(truth) < 1e-6 and abs(obs.pose.yaw - truth.yaw) < 1e-6
    assert set(obs.faces) == {"front", "left"}


def test_filter_averages_noise_over_frames() -> None:
    wm = AprilTagWorldModel([BoxSpec("o1", SIZE, {"front": 1})])
    truth = Pose2(3.0, 0.0, 0.1)
    T = camera_facing(truth, distance=2.5, angle=0.0)
    single = []
    for k in range(12):
        dets = synthetic_detections(wm.tag_map, {"o1": truth}, T, noise_px=0.6, seed=k)
        feed(wm, dets, T, 0.1 * k)
        if k == 0:
            single.append(wm.estimates()["o1"].sigma_xy)
    est = wm.estimates()["o1"]
    assert est.n_observations == 12
    assert est.sigma_xy < 0.6 * single[0]
    assert est.pose.distance_to(truth) < 0.02


def test_single_outlier_is_rejected_and_consistent_jump_is_adopted() -> None:
    wm = AprilTagWorldModel([BoxSpec("o1", SIZE, {"front": 1})])
    flt = wm.filter
    truth = Pose2(3.0, 0.0, 0.1)
    T = camera_facing(truth)
    for k in range(3):
        feed(wm, synthetic_detections(wm.tag_map, {"o1": truth}, T), T, 0.1 * k)
    far = Pose2(3.6, 0.4, 0.1)
    T_far = camera_facing(far)
    assert feed(wm, synthetic_detections(wm.tag_map, {"o1": far}, T_far), T_far, 0.3) == {"o1": "pending"}
    assert wm.estimates()["o1"].pose.distance_to(truth) < 1e-3
    assert feed(wm, synthetic_detections(wm.tag_map, {"o1": truth}, T), T, 0.4) == {"o1": "fused"}
    assert flt.tracks["o1"].rejected_outliers == 1
    # now two agreeing frames at the new place: the box moved
    assert feed(wm, synthetic_detections(wm.tag_map, {"o1": far}, T_far), T_far, 0.5) == {"o1": "pending"}
    assert feed(wm, synthetic_detections(wm.tag_map, {"o1": far}, T_far), T_far, 0.6) == {"o1": "moved"}
    assert wm.estimates()["o1"].pose.distance_to(far) < 1e-3
    assert wm.check_moved("o1", truth).moved


def test_shared_tag_id_is_resolved_by_the_existing_estimate() -> None:
    """Two identical boxes both carry id 7 on the front; each also has a unique tag."""
    boxes = [BoxSpec("a", SIZE, {"front": 7, "left": 1}), BoxSpec("b", SIZE, {"front": 7, "left": 2})]
    wm = AprilTagWorldModel(boxes)
    a, b = Pose2(3.0, 0.0, 0.0), Pose2(3.0, 3.0, 0.0)
    # nothing known yet: the shared tag alone cannot be assigned
    T_a = camera_facing(a, angle=0.0)
    only_shared = [d for d in synthetic_detections(wm.tag_map, {"a": a, "b": b}, T_a) if d.tag_id == 7]
    assert feed(wm, only_shared, T_a, 0.0) == {}
    # learn both boxes through their unique left tags
    for box_id, pose, seed in (("a", a, 1), ("b", b, 2)):
        T = camera_facing(pose, angle=math.pi / 2)
        dets = [d for d in synthetic_detections(wm.tag_map, {"a": a, "b": b}, T) if d.tag_id != 7]
        feed(wm, [d for d in dets if d.tag_id == {"a": 1, "b": 2}[box_id]], T, 0.1 * seed)
    assert set(wm.estimates()) == {"a", "b"}
    # the shared front tag of box b is now assigned to b, not a
    T_b = camera_facing(b, angle=0.0)
    shared_b = [d for d in synthetic_detections(wm.tag_map, {"a": a, "b": b}, T_b) if d.tag_id == 7]
    assert len(shared_b) == 1
    assert feed(wm, shared_b, T_b, 0.5) == {"b": "fused"}
    assert wm.estimates()["b"].pose.distance_to(b) < 1e-3


def test_confidence_decays_with_age_and_staleness_follows() -> None:
    wm = AprilTagWorldModel([BoxSpec("o1", SIZE, {"front": 1})])
    truth = Pose2(2.0, 0.0, 0.0)
    T = camera_facing(truth, distance=1.5, angle=0.0)
    feed(wm, synthetic_detections(wm.tag_map, {"o1": truth}, T), T, 10.0)
    fresh = wm.estimates()["o1"]
    later = wm.estimates(now=10.3)["o1"]
    old = wm.estimates(now=14.0)["o1"]
    assert fresh.age_s == 0.0 and not fresh.stale
    assert later.age_s == pytest.approx(0.3) and not later.stale
    assert old.stale and old.age_s == pytest.approx(4.0)
    assert fresh.confidence > later.confidence > old.confidence > 0.0
    assert old.pose == fresh.pose


def test_seeded_prior_is_never_fresh_until_seen() -> None:
    wm = AprilTagWorldModel([BoxSpec("o1", SIZE, {"front": 1})])
    wm.filter.seed("o1", Pose2(2.0, 0.0, 0.0), 0.0)
    est = wm.estimates(now=0.0)["o1"]
    assert est.stale and est.confidence == 0.0 and math.isinf(est.age_s)
    assert not wm.check_moved("o1", Pose2(5.0, 5.0, 0.0)).known
    truth = Pose2(2.2, 0.1, 0.05)
    T = camera_facing(truth, angle=0.0)
    feed(wm, synthetic_detections(wm.tag_map, {"o1": truth}, T), T, 1.0)
    est = wm.estimates()["o1"]
    assert not est.stale and est.pose.distance_to(truth) < 0.01


def test_moved_check_respects_tolerances() -> None:
    wm = AprilTagWorldModel([BoxSpec("o1", SIZE, {"front": 1})])
    truth = Pose2(2.0, 0.0, 0.0)
    T = camera_facing(truth, distance=1.2, angle=0.0)
    feed(wm, synthetic_detections(wm.tag_map, {"o1": truth}, T), T, 0.0)
    assert not wm.check_moved("o1", Pose2(2.05, 0.0, 0.0)).moved
    assert wm.check_moved("o1", Pose2(2.3, 0.0, 0.0)).moved
    assert wm.check_moved("o1", Pose2(2.0, 0.0, math.radians(25))).moved
    assert [c.box_id for c in wm.moved_boxes({"o1": Pose2(1.0, 0.0, 0.0)})] == ["o1"]
    assert not wm.check_moved("nope", truth).known


def test_same_id_on_two_faces_of_one_box_is_flagged_then_resolved_by_the_estimate() -> None:
    """A square box carrying id 9 on both front and left: one tag gives two poses 90 degrees apart."""
    square = (0.6, 0.6, 0.5)
    wm = AprilTagWorldModel([BoxSpec("s", square, {"front": 9, "left": 9})])
    truth = Pose2(2.5, 0.0, 0.2)
    T = camera_facing(truth, distance=1.6, angle=0.0)          # looking at the front face only
    dets = [d for d in synthetic_detections(wm.tag_map, {"s": truth}, T) if abs(d.center[0] - 320) < 100]
    assert len(dets) == 1
    assert feed(wm, dets, T, 0.0) == {"s": "new"}
    first = wm.estimates()["s"]
    assert first.ambiguous and first.confidence <= 0.5
    # a prior (e.g. the scene or the plan) picks the right face: seed near the truth and look again
    wm2 = AprilTagWorldModel([BoxSpec("s", square, {"front": 9, "left": 9})])
    wm2.filter.seed("s", Pose2(2.45, 0.05, 0.1), 0.0, sigma_xy=0.1, sigma_yaw=0.3)
    assert feed(wm2, dets, T, 0.1) == {"s": "fused"}
    est = wm2.estimates()["s"]
    assert abs(est.pose.yaw - truth.yaw) < math.radians(3.0) and est.pose.distance_to(truth) < 0.03
