"""Recurrent whole-body policy (paper Eq. 15) and its runtime controller.

:class:`GRUPolicy` is the network: observation normaliser -> MLP encoder -> GRU cell (h_t = GRU(z_t, h_{t-1}))
-> Gaussian actor for ``[a_L, a_R, dx, dy, dz]`` and a critic with two heads (base value, end-effector value).

:class:`LearnedController` implements :class:`~namo_bt.control.interface.WholeBodyController`: it runs the
policy every :data:`~namo_bt.control.observation.POLICY_DT` seconds (holding the action in between), adds the
Cartesian residual to the TCP reference and converts the corrected target to joint targets with the same
Pinocchio DLS IK (:class:`namo_bt.control.ik.ArmIK`) as the analytic controller.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import torch
from torch import nn

from namo_bt.control.interface import ControlInput, ControlOutput
from namo_bt.control.observation import (
    ACTION_DIM,
    ACTION_GROUPS,
    OBS_DIM,
    POLICY_DT,
    RESIDUAL_SCALE,
    TRACK_SCALE,
    bound_action,
    mirror_action,
    mirror_observation,
    observation_from_input,
)

#: The checkpoint shipped with the package (policy weights + config only, loaded on the CPU).
DEFAULT_CHECKPOINT = Path(__file__).with_name("checkpoints") / "wbc_gru.pt"


class RunningNorm(nn.Module):
    """Running mean/variance of observations (updated during rollouts, frozen in the state dict)."""

    def __init__(self, dim: int, clip: float = 8.0) -> None:
        super().__init__()
        self.register_buffer("mean", torch.zeros(dim))
        self.register_buffer("var", torch.ones(dim))
        self.register_buffer("count", torch.tensor(1e-4))
        self.clip = clip

    @torch.no_grad()
    def update(self, x: torch.Tensor) -> None:
        x = x.reshape(-1, x.shape[-1])
        n = x.shape[0]
        mean, var = x.mean(0), x.var(0, unbiased=False)
        delta = mean - self.mean
        total = self.count + n
        self.mean += delta * n / total
        self.var = (self.var * self.count + var * n + delta**2 * self.count * n / total) / total
        self.count = total

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.clamp((x - self.mean) / torch.sqrt(self.var + 1e-8), -self.clip, self.clip)


class GRUPolicy(nn.Module):
    """Actor-critic with a shared GRU memory, grouped Gaussian actions and two value heads."""

    def __init__(self, obs_dim: int = OBS_DIM, hidden: int = 64, encoder: int = 128,
                 action_dim: int = ACTION_DIM, init_log_std: tuple[float, float] = (-0.7, -1.2)) -> None:
        super().__init__()
        self.hidden = hidden
        self.norm = RunningNorm(obs_dim)
        self.encoder = nn.Sequential(nn.Linear(obs_dim, encoder), nn.ELU())
        self.gru = nn.GRUCell(encoder, hidden)
        self.actor = nn.Sequential(nn.Linear(hidden + encoder, 64), nn.ELU(), nn.Linear(64, action_dim))
        self.critic = nn.Sequential(nn.Linear(hidden + encoder, 64), nn.ELU(), nn.Linear(64, 2))
        std0 = torch.full((action_dim,), init_log_std[1])
        std0[: ACTION_GROUPS[0][1]] = init_log_std[0]
        self.log_std = nn.Parameter(std0)         # per-dimension, state independent
        with torch.no_grad():
            self.actor[-1].weight.mul_(0.1)
            self.actor[-1].bias.zero_()

    def initial_state(self, batch: int) -> torch.Tensor:
        return torch.zeros(batch, self.hidden)

    def step(self, obs: torch.Tensor, h: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """One time step: (action mean (B, A), values (B, 2) = [V_b, V_e], new hidden (B, H))."""
        x = self.encoder(self.norm(obs))
        h = self.gru(x, h)
        feat = torch.cat([h, x], dim=-1)
        return self.actor(feat), self.critic(feat), h

    def sequence(self, obs: torch.Tensor, h0: torch.Tensor, starts: torch.Tensor
                 ) -> tuple[torch.Tensor, torch.Tensor]:
        """Unroll over (T, B, D) with the hidden state zeroed where ``starts`` (T, B) marks a new episode."""
        x = self.encoder(self.norm(obs))
        h = h0
        hs = []
        for t in range(obs.shape[0]):
            h = h * (1.0 - starts[t]).unsqueeze(-1)
            h = self.gru(x[t], h)
            hs.append(h)
        feat = torch.cat([torch.stack(hs), x], dim=-1)
        return self.actor(feat), self.critic(feat)


def grouped_log_prob(mean: torch.Tensor, log_std: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    """Gaussian log-probabilities summed per action group: (..., A) -> (..., 2) = [base, end effector]."""
    std = log_std.exp()
    lp = -0.5 * ((actions - mean) / std) ** 2 - log_std - 0.5 * math.log(2.0 * math.pi)
    return torch.stack([lp[..., a:b].sum(-1) for a, b in ACTION_GROUPS], dim=-1)


def grouped_entropy(log_std: torch.Tensor) -> torch.Tensor:
    """Entropy per action group (2,)."""
    ent = 0.5 + 0.5 * math.log(2.0 * math.pi) + log_std
    return torch.stack([ent[a:b].sum() for a, b in ACTION_GROUPS])


def save_policy(policy: GRUPolicy, path: Path, meta: dict | None = None) -> None:
    """Write the small deployable checkpoint: weights, architecture and metadata (no optimiser)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save({"state_dict": policy.state_dict(),
                "arch": {"obs_dim": policy.norm.mean.numel(), "hidden": policy.hidden,
                         "encoder": policy.encoder[0].out_features, "action_dim": policy.log_std.numel()},
                "meta": meta or {}}, path)


def load_policy(path: Path | str = DEFAULT_CHECKPOINT) -> tuple[GRUPolicy, dict]:
    """Load a checkpoint written by :func:`save_policy` on the CPU (weights only, no pickled code)."""
    blob = torch.load(Path(path), map_location="cpu", weights_only=True)
    arch = blob["arch"]
    policy = GRUPolicy(obs_dim=int(arch["obs_dim"]), hidden=int(arch["hidden"]), encoder=int(arch["encoder"]),
                       action_dim=int(arch["action_dim"]))
    policy.load_state_dict(blob["state_dict"])
    policy.eval()
    return policy, dict(blob.get("meta", {}))


class LearnedController:
    """The learned whole-body controller (``--controller learned``), deterministic (action mean).

    The network output is bounded with :func:`~namo_bt.control.observation.bound_action` (track pair scaled
    together, as in training). Options: ``checkpoint`` (default :data:`DEFAULT_CHECKPOINT`); ``pad_axis``
    uses the pushing direction a skill gives with :meth:`set_pad_direction` as the IK's secondary pad-axis
    task (the analytic controller's IK set-up; off by default, as in training, where the IK is position
    only); ``residual='off'`` drops the policy's Cartesian residual (learned base, plain IK: a diagnostic);
    ``mirror`` (default on) also runs the policy on the mirror image of the situation (y -> -y in the base
    frame, own recurrent state) and averages the two actions, mirrored back: the task is left/right
    symmetric (:func:`~namo_bt.control.observation.mirror_observation`) but a trained policy is not quite,
    and in PyBullet pushing its bias showed as a wobbling box, anchor chatter and a larger TCP error;
    ``mirror=False`` runs the bare policy (as in training).
    """

    RESIDUAL_MODES = ("full", "off")

    def __init__(self, checkpoint: Path | str | None = None, ik: object | None = None,
                 policy_dt: float = POLICY_DT, keep_pad_level: bool = False, pad_axis: bool = False,
                 residual: str = "full", mirror: bool = True) -> None:
        if residual not in self.RESIDUAL_MODES:
            raise ValueError(f"residual must be one of {', '.join(self.RESIDUAL_MODES)}, got {residual!r}")
        from namo_bt.control.analytic import AnalyticControllerParams
        from namo_bt.control.ik import ArmIK

        self.policy, self.meta = load_policy(checkpoint or DEFAULT_CHECKPOINT)
        # the same IK configuration as the analytic controller (warm-started, a few iterations per call)
        p = AnalyticControllerParams()
        self.ik = ik if ik is not None else ArmIK(max_iterations=p.ik_iterations, axis_iterations=p.ik_axis_iterations)
        self.policy_dt = policy_dt
        self.keep_pad_level = keep_pad_level
        self.pad_axis = pad_axis
        self.residual = residual
        self.mirror = mirror
        self._push_direction: np.ndarray | None = None
        self.reset()

    def set_pad_direction(self, direction_world: np.ndarray | None) -> None:
        """The pushing direction (face inward normal) from the skill, or ``None``; the IK's pad-axis task when
        ``pad_axis`` is on (as the analytic controller does), otherwise ignored."""
        if direction_world is None:
            self._push_direction = None
            return
        d = np.array([direction_world[0], direction_world[1], 0.0], dtype=float)
        norm = float(np.linalg.norm(d))
        self._push_direction = d / norm if norm > 1e-9 else None

    def reset(self) -> None:
        self.h = self.policy.initial_state(1)
        self.h_mirror = self.policy.initial_state(1)
        self.action = np.zeros(ACTION_DIM)
        self.since_policy = math.inf
        self.q_seed: np.ndarray | None = None

    @torch.no_grad()
    def policy_action(self, inp: ControlInput) -> np.ndarray:
        """Run one recurrent policy step on ``inp`` and return the bounded action (5,), see
        :func:`~namo_bt.control.observation.bound_action`."""
        obs = observation_from_input(inp, self.action)
        threads = torch.get_num_threads()
        torch.set_num_threads(1)          # a tiny network: intra-op threads only add latency
        try:
            if not self.mirror:
                mean, _values, self.h = self.policy.step(torch.from_numpy(obs), self.h)
                return bound_action(mean[0].numpy().astype(float))
            # the situation and its mirror image in one batch, each with its own recurrent state
            both = torch.from_numpy(np.concatenate([obs, mirror_observation(obs)]))
            mean, _values, h = self.policy.step(both, torch.cat([self.h, self.h_mirror]))
            self.h, self.h_mirror = h[:1], h[1:]
        finally:
            torch.set_num_threads(threads)
        raw = mean.numpy().astype(float)
        return bound_action(0.5 * (raw[0] + mirror_action(raw[1])))

    def compute(self, inp: ControlInput) -> ControlOutput:
        self.since_policy += inp.dt
        if self.since_policy >= self.policy_dt - 1e-9:
            self.action = self.policy_action(inp)
            self.since_policy = 0.0
        res_base = self.action[2:5] * RESIDUAL_SCALE
        c, s = math.cos(inp.base.yaw), math.sin(inp.base.yaw)
        residual = np.array([c * res_base[0] - s * res_base[1], s * res_base[0] + c * res_base[1], res_base[2]])
        if self.residual == "off":
            residual[:] = 0.0
        goal = np.asarray(inp.tcp_target, float) + residual
        seed = np.asarray(inp.arm_q, float) if self.q_seed is None else self.q_seed
        axis = None
        if self.pad_axis and self._push_direction is not None:
            axis = self._push_direction
        elif self.keep_pad_level:
            axis = np.array([c, s, 0.0])
        result = self.ik.solve_world(goal, inp.base, seed, axis)
        self.q_seed = result.q
        v_left, v_right = (self.action[:2] * TRACK_SCALE).tolist()
        return ControlOutput(v_left=float(v_left), v_right=float(v_right), arm_q_target=result.q.copy(),
                             tcp_goal=goal)
