"""Fusion of box observations over tags and frames: a small Kalman filter per box with outlier gating.

State per box: (x, y, yaw) with covariance, random-walk process noise (boxes stand still unless pushed).
* Several observations of one box in one frame (e.g. ambiguous candidates resolved) are fused one by one.
* An observation far from the estimate (Mahalanobis gate *and* an absolute gate) is held as *pending*;
  it is adopted only when ``confirm_frames`` consecutive frames agree with it (the box really moved),
  otherwise it is dropped as an outlier. So a single wrong decode never moves an estimate.
* A box not observed keeps its last estimate; its age grows and it is reported stale.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from namo_bt.perception.box_pose import BoxObservation

from namo_bt.geometry import Pose2, wrap_angle


@dataclass(frozen=True)
class FusionParams:
    """Tuning of the per-box filter."""

    q_xy: float = 0.02**2          # position random walk (m^2/s); real pushes are caught by the jump logic
    q_yaw: float = math.radians(2.0) ** 2   # heading random walk (rad^2/s)
    min_sigma_xy: float = 0.003    # floor on an observation's position sigma (m): model error
    min_sigma_yaw: float = math.radians(0.3)
    sigma_growth_per_m2: float = 0.004   # extra position sigma per (distance in m)^2: far tags are worse
    gate_chi2: float = 16.27       # chi-square, 3 dof, p = 0.999
    gate_xy: float = 0.05          # ... and an absolute jump (m) or
    gate_yaw: float = math.radians(5.0)  # ... heading jump (rad) before an observation counts as an outlier
    confirm_frames: int = 2        # consecutive agreeing outliers that mean "the box moved"


@dataclass
class BoxTrack:
    """Filter state of one box."""

    box_id: str
    mean: np.ndarray               # (x, y, yaw)
    cov: np.ndarray                # 3x3
    last_seen: float               # stamp of the last accepted observation (s)
    last_time: float               # stamp the state was predicted to
    n_observations: int = 1
    ambiguous: bool = False
    pending: list[BoxObservation] = field(default_factory=list)
    rejected_outliers: int = 0

    @property
    def pose(self) -> Pose2:
        return Pose2(float(self.mean[0]), float(self.mean[1]), wrap_angle(float(self.mean[2])))

    @property
    def sigma_xy(self) -> float:
        return float(math.sqrt(max(self.cov[0, 0], self.cov[1, 1])))

    @property
    def sigma_yaw(self) -> float:
        return float(math.sqrt(self.cov[2, 2]))


def observation_covariance(obs: BoxObservation, params: FusionParams) -> np.ndarray:
    """The fit's covariance, inflated by model-error floors that grow with distance."""
    floor_xy = params.min_sigma_xy + params.sigma_growth_per_m2 * obs.distance**2
    R = np.array(obs.cov, dtype=float).copy()
    R[0, 0] += floor_xy**2
    R[1, 1] += floor_xy**2
    R[2, 2] += params.min_sigma_yaw**2
    return R


def innovation(track_mean: np.ndarray, pose: Pose2) -> np.ndarray:
    return np.array([pose.x - track_mean[0], pose.y - track_mean[1], wrap_angle(pose.yaw - track_mean[2])])


def mahalanobis2(track: BoxTrack, obs: BoxObservation, params: FusionParams) -> float:
    """Squared Mahalanobis distance of ``obs`` from ``track`` (both covariances)."""
    nu = innovation(track.mean, obs.pose)
    S = track.cov + observation_covariance(obs, params)
    return float(nu @ np.linalg.solve(S, nu))


class BoxFilter:
    """All box tracks; ``predict`` to a stamp, then ``observe`` each observation of that frame."""

    def __init__(self, params: FusionParams = FusionParams()) -> None:
        self.params = params
        self.tracks: dict[str, BoxTrack] = {}

    def seed(self, box_id: str, pose: Pose2, stamp: float, sigma_xy: float = 0.5,
             sigma_yaw: float = math.radians(30.0)) -> None:
        """Start a box from a prior (e.g. the scene file); it counts as never seen until observed."""
        self.tracks[box_id] = BoxTrack(box_id, np.array(pose.as_tuple(), dtype=float),
                                       np.diag([sigma_xy**2, sigma_xy**2, sigma_yaw**2]),
                                       last_seen=-math.inf, last_time=stamp, n_observations=0)

    def predict(self, stamp: float) -> None:
        """Grow every track's uncertainty to ``stamp``."""
        for track in self.tracks.values():
            dt = max(0.0, stamp - track.last_time)
            track.cov = track.cov + np.diag([self.params.q_xy, self.params.q_xy, self.params.q_yaw]) * dt
            track.last_time = max(track.last_time, stamp)

    def is_consistent(self, obs: BoxObservation) -> bool:
        """True if ``obs`` passes the gate of its box's track or seeded prior (or the box has neither)."""
        track = self.tracks.get(obs.box_id)
        if track is None:
            return True
        return not self._is_outlier(track, obs)

    def _is_outlier(self, track: BoxTrack, obs: BoxObservation) -> bool:
        nu = innovation(track.mean, obs.pose)
        big_jump = math.hypot(nu[0], nu[1]) > self.params.gate_xy or abs(nu[2]) > self.params.gate_yaw
        return big_jump and mahalanobis2(track, obs, self.params) > self.params.gate_chi2

    def observe(self, obs: BoxObservation, stamp: float) -> str:
        """Fuse one observation; returns what happened: 'new', 'fused', 'pending', 'moved'."""
        track = self.tracks.get(obs.box_id)
        R = observation_covariance(obs, self.params)
        if track is None or track.n_observations == 0 and track.sigma_xy > 0.2:
            self.tracks[obs.box_id] = BoxTrack(obs.box_id, np.array(obs.pose.as_tuple(), dtype=float), R,
                                               last_seen=stamp, last_time=stamp, ambiguous=obs.ambiguous)
            return "new"
        if self._is_outlier(track, obs):
            return self._hold_pending(track, obs, R, stamp)
        track.rejected_outliers += len(track.pending)     # the estimate was right after all
        track.pending.clear()
        nu = innovation(track.mean, obs.pose)
        S = track.cov + R
        K = track.cov @ np.linalg.inv(S)
        track.mean = track.mean + K @ nu
        track.mean[2] = wrap_angle(track.mean[2])
        track.cov = (np.eye(3) - K) @ track.cov
        track.cov = 0.5 * (track.cov + track.cov.T)
        track.last_seen = stamp
        track.n_observations += 1
        track.ambiguous = track.ambiguous and obs.ambiguous
        return "fused"

    def _hold_pending(self, track: BoxTrack, obs: BoxObservation, R: np.ndarray, stamp: float) -> str:
        """An outlier: keep it aside; enough agreeing outliers in a row mean the box moved."""
        if track.pending:
            last = track.pending[-1]
            nu = innovation(np.array(last.pose.as_tuple()), obs.pose)
            S = observation_covariance(last, self.params) + R
            if float(nu @ np.linalg.solve(S, nu)) > self.params.gate_chi2 and (
                    math.hypot(nu[0], nu[1]) > self.params.gate_xy or abs(nu[2]) > self.params.gate_yaw):
                track.rejected_outliers += len(track.pending)
                track.pending.clear()
        track.pending.append(obs)
        if len(track.pending) >= self.params.confirm_frames:
            self.tracks[obs.box_id] = BoxTrack(obs.box_id, np.array(obs.pose.as_tuple(), dtype=float), R,
                                               last_seen=stamp, last_time=stamp, n_observations=1,
                                               ambiguous=obs.ambiguous)
            return "moved"
        return "pending"

    def end_frame(self, seen: set[str]) -> None:
        """Pending outliers of boxes not seen this frame are no longer consecutive: drop them."""
        for box_id, track in self.tracks.items():
            if box_id not in seen and track.pending:
                track.rejected_outliers += len(track.pending)
                track.pending.clear()
