"""Vectorised RL environment for the learned whole-body controller: kinematic model + IK + rewards.

The policy outputs ``[a_L, a_R, dx, dy, dz]``, bounded to [-1, 1] by ``bound_action`` exactly as at run time
(track pair scaled together, residual clipped); the Cartesian residual (base frame) corrects the
pushing reference, the corrected TCP target goes through a batched DLS IK (warm-started from the previous
solution) and the arm follows the joint solution. Two reward streams, one per critic (paper Eq. 16):

* ``r_b`` (base): keep the reference inside the arm's comfortable workspace (reachability), avoid
  collisions of the footprint with the box and the side obstacle, smooth and small track commands;
* ``r_e`` (end effector): TCP tracking error, smooth and small residuals.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from namo_bt.sim.kinematic_model import (
    NOMINAL_TCP_BASE,
    KinematicWBCModel,
    Randomisation,
    rotate_vectors,
    world_to_base,
)

from namo_bt.control.observation import (
    ACTION_DIM,
    POLICY_DT,
    PREVIEW_TIMES,
    RESIDUAL_SCALE,
    TRACK_SCALE,
    bound_action,
    build_observation,
)


@dataclass
class RewardWeights:
    """Weights of the base (r_b) and end-effector (r_e) reward terms."""

    track_err: float = 3.0          # r_e: -w * |tcp - ref| (m)
    track_bonus: float = 0.5        # r_e: +w * exp(-(err / 0.03)^2)
    residual_smooth: float = 0.2    # r_e: -w * |d a_res|^2
    residual_effort: float = 0.02   # r_e: -w * |a_res|^2
    reach: float = 3.0              # r_b: -w * max(0, |ref - nominal| - reach_free) (arm comfort)
    reach_free: float = 0.05        # m
    collision: float = 1.0          # r_b: -w per colliding step
    base_smooth: float = 0.1        # r_b: -w * |d a_track|^2
    base_effort: float = 0.01       # r_b: -w * |a_track|^2
    failure: float = 10.0           # both: -w once when the TCP loses the target for good
    lost_distance: float = 0.8      # m: TCP farther than this from the reference ends the episode


class WBCTrainingEnv:
    """n parallel episodes; ``step`` returns (obs, rewards (n, 2) = [r_b, r_e], done, info)."""

    def __init__(self, n: int, seed: int = 0, horizon: int = 150, weights: RewardWeights | None = None,
                 randomisation: Randomisation | None = None, ik_iterations: int = 2) -> None:
        steps = tuple(int(round(t / POLICY_DT)) for t in PREVIEW_TIMES)
        self.model = KinematicWBCModel(n, dt=POLICY_DT, horizon=horizon, seed=seed,
                                       randomisation=randomisation, preview_steps=steps)
        self.n = n
        self.w = weights or RewardWeights()
        self.ik_iterations = ik_iterations
        self.prev_action = np.zeros((n, ACTION_DIM))
        self.q_ik = self.model.q.copy()
        self.ep_return = np.zeros((n, 2))
        self.ep_len = np.zeros(n, dtype=int)

    @property
    def obs_dim(self) -> int:
        return self.observe().shape[1]

    def observe(self) -> np.ndarray:
        """Current observations (n, OBS_DIM)."""
        m = self.model
        base = m.base
        ref = m.reference()
        tcp_base = world_to_base(base, m.tcp_world()[:, None, :])[:, 0]
        return build_observation(
            twist=m.twist, tracks=m.tracks, q=m.q, qd=m.qd, tcp_base=tcp_base,
            target_base=world_to_base(base, ref[:, None, :])[:, 0],
            target_vel_base=rotate_vectors(base[:, 2], m.reference_velocity()[:, None, :], inverse=True)[:, 0],
            preview_base=world_to_base(base, m.previews()),
            occupancy=m.occupancy(), prev_action=self.prev_action)

    def corrected_target(self, action: np.ndarray) -> np.ndarray:
        """World TCP goal: reference + base-frame residual."""
        res = np.clip(action[:, 2:5], -1.0, 1.0) * RESIDUAL_SCALE
        return self.model.reference() + rotate_vectors(self.model.base[:, 2], res[:, None, :])[:, 0]

    def step(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        m, w = self.model, self.w
        a = bound_action(action)                     # the runtime's action mapping (LearnedController)
        goal = self.corrected_target(a)
        self.q_ik, _ = m.kin.solve(self.q_ik, m.target_in_arm_frame(goal), iterations=self.ik_iterations)
        m.step(a[:, :2] * TRACK_SCALE, self.q_ik)
        ref = m.reference()
        err = np.linalg.norm(m.tcp_world() - ref, axis=1)
        ref_base = world_to_base(m.base, ref[:, None, :])[:, 0]
        reach_dev = np.linalg.norm(ref_base - NOMINAL_TCP_BASE, axis=1)
        collided = m.collisions()
        da = a - self.prev_action
        r_e = (-w.track_err * err + w.track_bonus * np.exp(-((err / 0.03) ** 2))
               - w.residual_smooth * (da[:, 2:] ** 2).sum(1) - w.residual_effort * (a[:, 2:] ** 2).sum(1))
        r_b = (-w.reach * np.maximum(0.0, reach_dev - w.reach_free) - w.collision * collided
               - w.base_smooth * (da[:, :2] ** 2).sum(1) - w.base_effort * (a[:, :2] ** 2).sum(1))
        lost = err > w.lost_distance
        r_b = r_b - w.failure * lost
        r_e = r_e - w.failure * lost
        timeout = m.t >= m.horizon
        done = lost | timeout
        rewards = np.stack([r_b, r_e], axis=1)
        self.prev_action = a.copy()
        self.ep_return += rewards
        self.ep_len += 1
        info = {"tcp_err": err, "collision": collided, "reach_dev": reach_dev, "lost": lost,
                "timeout": timeout & ~lost}
        if done.any():
            info["ep_return"] = self.ep_return[done].copy()
            info["ep_len"] = self.ep_len[done].copy()
            self.ep_return[done] = 0.0
            self.ep_len[done] = 0
            m.reset(done)
            self.prev_action[done] = 0.0
            self.q_ik[done] = m.q[done]
        return self.observe(), rewards, done, info

