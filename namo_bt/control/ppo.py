"""Recurrent PPO with separate base / end-effector critics and cross-coupled advantages (paper Eq. 16).

* Two reward streams (r_b, r_e) and two value heads give two GAE advantages A_b, A_e (each normalised).
* Cross coupling: Ã_b = A_b + rho A_e, Ã_e = A_e + rho A_b (:func:`mix_advantages`).
* Grouped log-probabilities: group 0 = track commands (v_L, v_R), group 1 = TCP residual (dx, dy, dz); each
  group has its own ratio and clipped surrogate, driven by its own mixed advantage.
* Truncated BPTT over whole rollouts (T steps) from the stored hidden state at the rollout start, with the
  hidden state reset at episode starts; minibatches are groups of environments.

The environment is duck-typed (``n``, ``observe()``, ``step(actions) -> obs, rewards (n, 2), done, info``),
see ``namo_bt.sim.training_env.WBCTrainingEnv``. Training is seeded and resumable.
"""

from __future__ import annotations

import csv
import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from namo_bt.control.policy import GRUPolicy, grouped_entropy, grouped_log_prob, save_policy


@dataclass
class PPOConfig:
    """Hyper-parameters (defaults: a ~15-25 min run on one busy core)."""

    iterations: int = 300
    n_envs: int = 128
    rollout: int = 48
    hidden: int = 64
    lr: float = 5e-4
    gamma: float = 0.98
    lam: float = 0.95
    clip: float = 0.2
    epochs: int = 4
    minibatches: int = 4
    value_coef: float = 0.5
    entropy_coef: float = 0.0
    max_grad_norm: float = 1.0
    rho: float = 0.3                 # advantage coupling of Eq. 16
    target_kl: float = 0.03          # stop the epoch loop early above this approximate KL
    seed: int = 0
    checkpoint_every: int = 10
    extra: dict[str, Any] = field(default_factory=dict)


def mix_advantages(adv: torch.Tensor, rho: float) -> torch.Tensor:
    """Eq. 16 on (..., 2) advantages [A_b, A_e]: [A_b + rho A_e, A_e + rho A_b]."""
    return torch.stack([adv[..., 0] + rho * adv[..., 1], adv[..., 1] + rho * adv[..., 0]], dim=-1)


def gae(rewards: np.ndarray, values: np.ndarray, dones: np.ndarray, last_value: np.ndarray,
        gamma: float, lam: float) -> tuple[np.ndarray, np.ndarray]:
    """Per-stream GAE. rewards/values (T, N, 2), dones (T, N) after each step, last_value (N, 2)."""
    steps = rewards.shape[0]
    adv = np.zeros_like(rewards)
    running = np.zeros_like(last_value)
    for t in reversed(range(steps)):
        nxt = last_value if t == steps - 1 else values[t + 1]
        alive = (1.0 - dones[t])[:, None]
        delta = rewards[t] + gamma * nxt * alive - values[t]
        running = delta + gamma * lam * alive * running
        adv[t] = running
    return adv, adv + values


@dataclass
class Rollout:
    obs: torch.Tensor        # (T, N, D)
    actions: torch.Tensor    # (T, N, A)
    logp: torch.Tensor       # (T, N, 2)
    starts: torch.Tensor     # (T, N): 1 where an episode begins at this step
    h0: torch.Tensor         # (N, H)
    adv: torch.Tensor        # (T, N, 2)
    returns: torch.Tensor    # (T, N, 2)


class PPOTrainer:
    """Owns the policy, optimiser, RNG state, learning curve and checkpoints of one run."""

    CURVE_FIELDS = ("iteration", "env_steps", "wall_s", "ep_return_base", "ep_return_ee", "ep_len",
                    "tcp_err_mean", "tcp_err_final", "collision_rate", "lost_rate", "policy_loss",
                    "value_loss", "approx_kl", "log_std_mean")

    def __init__(self, env: Any, config: PPOConfig, run_dir: Path) -> None:
        self.env, self.cfg, self.run_dir = env, config, Path(run_dir)
        torch.manual_seed(config.seed)
        np.random.seed(config.seed)
        obs_dim = env.observe().shape[1]
        self.policy = GRUPolicy(obs_dim=obs_dim, hidden=config.hidden)
        self.opt = torch.optim.Adam(self.policy.parameters(), lr=config.lr, eps=1e-5)
        self.iteration = 0
        self.env_steps = 0
        self.wall_s = 0.0
        self.curve: list[dict[str, float]] = []
        self.obs = env.observe()
        self.h = self.policy.initial_state(env.n)
        self.starts = np.ones(env.n, dtype=np.float32)
        self.gen = torch.Generator().manual_seed(config.seed)

    # ------------------------------------------------------------------ rollout
    @torch.no_grad()
    def collect(self) -> tuple[Rollout, dict[str, float]]:
        cfg, env = self.cfg, self.env
        steps, n = cfg.rollout, env.n
        obs_buf = np.zeros((steps, n, self.obs.shape[1]), dtype=np.float32)
        act_buf = np.zeros((steps, n, self.policy.log_std.numel()), dtype=np.float32)
        logp_buf = np.zeros((steps, n, 2), dtype=np.float32)
        val_buf = np.zeros((steps, n, 2), dtype=np.float32)
        rew_buf = np.zeros((steps, n, 2), dtype=np.float32)
        done_buf = np.zeros((steps, n), dtype=np.float32)
        start_buf = np.zeros((steps, n), dtype=np.float32)
        h0 = self.h.clone()
        errs, cols, lost, finals, rets, lens = [], [], [], [], [], []
        std = self.policy.log_std.exp()
        for t in range(steps):
            obs_t = torch.from_numpy(self.obs)
            self.policy.norm.update(obs_t)
            h = self.h * (1.0 - torch.from_numpy(self.starts)).unsqueeze(-1)
            mean, value, self.h = self.policy.step(obs_t, h)
            noise = torch.randn(mean.shape, generator=self.gen)
            action = mean + std * noise
            logp = grouped_log_prob(mean, self.policy.log_std, action)
            next_obs, rewards, done, info = env.step(action.numpy().astype(float))
            obs_buf[t], act_buf[t], logp_buf[t] = self.obs, action.numpy(), logp.numpy()
            val_buf[t], rew_buf[t], done_buf[t] = value.numpy(), rewards, done
            start_buf[t] = self.starts
            self.starts = done.astype(np.float32)
            self.obs = next_obs
            errs.append(info["tcp_err"].mean())
            cols.append(info["collision"].mean())
            lost.append(info["lost"].sum())
            if "ep_return" in info:
                rets.append(info["ep_return"])
                lens.append(info["ep_len"])
                finals.append(info["tcp_err"][done])
        h_last = self.h * (1.0 - torch.from_numpy(self.starts)).unsqueeze(-1)
        _, last_value, _ = self.policy.step(torch.from_numpy(self.obs), h_last)
        adv, ret = gae(rew_buf, val_buf, done_buf, last_value.numpy(), cfg.gamma, cfg.lam)
        self.env_steps += steps * n
        stats = {"tcp_err_mean": float(np.mean(errs)), "collision_rate": float(np.mean(cols)),
                 "lost_rate": float(np.sum(lost)) / max(1, sum(len(x) for x in lens))}
        if rets:
            r = np.concatenate(rets)
            stats.update(ep_return_base=float(r[:, 0].mean()), ep_return_ee=float(r[:, 1].mean()),
                         ep_len=float(np.concatenate(lens).mean()),
                         tcp_err_final=float(np.concatenate(finals).mean()))
        roll = Rollout(obs=torch.from_numpy(obs_buf), actions=torch.from_numpy(act_buf),
                       logp=torch.from_numpy(logp_buf), starts=torch.from_numpy(start_buf), h0=h0,
                       adv=torch.from_numpy(adv.astype(np.float32)), returns=torch.from_numpy(ret.astype(np.float32)))
        return roll, stats

    # ------------------------------------------------------------------ update
    def update(self, roll: Rollout) -> dict[str, float]:
        cfg = self.cfg
        adv = roll.adv
        adv = (adv - adv.mean(dim=(0, 1))) / (adv.std(dim=(0, 1)) + 1e-8)
        mixed = mix_advantages(adv, cfg.rho)
        n = roll.obs.shape[1]
        per = max(1, n // cfg.minibatches)
        pl, vl, kls = [], [], []
        for _epoch in range(cfg.epochs):
            perm = torch.randperm(n, generator=self.gen)
            epoch_kl = []
            for k in range(0, n, per):
                idx = perm[k:k + per]
                mean, values = self.policy.sequence(roll.obs[:, idx], roll.h0[idx], roll.starts[:, idx])
                logp = grouped_log_prob(mean, self.policy.log_std, roll.actions[:, idx])
                log_ratio = logp - roll.logp[:, idx]
                ratio = log_ratio.exp()
                a = mixed[:, idx]
                surr = torch.max(-a * ratio, -a * torch.clamp(ratio, 1 - cfg.clip, 1 + cfg.clip))
                policy_loss = surr.mean()
                value_loss = 0.5 * ((values - roll.returns[:, idx]) ** 2).mean()
                entropy = grouped_entropy(self.policy.log_std).sum()
                loss = policy_loss + cfg.value_coef * value_loss - cfg.entropy_coef * entropy
                self.opt.zero_grad()
                loss.backward()
                torch.nn.utils.clip_grad_norm_(self.policy.parameters(), cfg.max_grad_norm)
                self.opt.step()
                with torch.no_grad():
                    kl = ((ratio - 1.0) - log_ratio).mean().item()
                pl.append(policy_loss.item())
                vl.append(value_loss.item())
                epoch_kl.append(kl)
            kls.extend(epoch_kl)
            if np.mean(epoch_kl) > cfg.target_kl:
                break
        with torch.no_grad():
            self.policy.log_std.clamp_(-2.5, 0.0)
        return {"policy_loss": float(np.mean(pl)), "value_loss": float(np.mean(vl)),
                "approx_kl": float(np.mean(kls)), "log_std_mean": float(self.policy.log_std.mean().item())}

    # ------------------------------------------------------------------ loop
    def train(self, progress: bool = True, max_seconds: float | None = None) -> list[dict[str, float]]:
        """Run until ``config.iterations`` (or ``max_seconds`` of wall time in this call, for a shared
        machine); checkpoint every ``checkpoint_every`` and at the end."""
        from tqdm import tqdm

        bar = tqdm(total=self.cfg.iterations, initial=self.iteration, disable=not progress, desc="PPO",
                   unit="it", dynamic_ncols=True)
        started = time.perf_counter()
        while self.iteration < self.cfg.iterations:
            if max_seconds is not None and time.perf_counter() - started > max_seconds:
                self.save()
                break
            t0 = time.perf_counter()
            roll, stats = self.collect()
            stats.update(self.update(roll))
            self.wall_s += time.perf_counter() - t0
            self.iteration += 1
            row = {k: float("nan") for k in self.CURVE_FIELDS}
            row.update(stats, iteration=self.iteration, env_steps=self.env_steps, wall_s=round(self.wall_s, 2))
            self.curve.append(row)
            bar.update(1)
            bar.set_postfix(err=f"{stats['tcp_err_mean']:.3f}", Rb=f"{row['ep_return_base']:.1f}",
                            Re=f"{row['ep_return_ee']:.1f}")
            if self.iteration % self.cfg.checkpoint_every == 0 or self.iteration == self.cfg.iterations:
                self.save()
        bar.close()
        return self.curve

    # ------------------------------------------------------------------ persistence
    def state(self) -> dict[str, Any]:
        return {"policy": self.policy.state_dict(), "opt": self.opt.state_dict(), "iteration": self.iteration,
                "env_steps": self.env_steps, "wall_s": self.wall_s, "config": asdict(self.cfg),
                "curve": self.curve, "torch_rng": self.gen.get_state(),
                "env_rng": json.dumps(self.env.model.rng.bit_generator.state)}

    def save(self) -> None:
        """Write the resumable training checkpoint, the deployable policy, and the learning curve."""
        self.run_dir.mkdir(parents=True, exist_ok=True)
        torch.save(self.state(), self.run_dir / "train_state.pt")
        save_policy(self.policy, self.run_dir / "policy.pt",
                    meta={"rho": self.cfg.rho, "iterations": self.iteration, "env_steps": self.env_steps,
                          "train_wall_s": round(self.wall_s, 1), "seed": self.cfg.seed})
        write_curve(self.curve, self.run_dir / "learning_curve.csv")

    #: Config fields that define a run: resuming with other values would silently mix two experiments.
    RUN_DEFINING = ("rho", "n_envs", "rollout", "hidden", "seed", "gamma", "lam", "clip", "lr")

    def resume(self) -> bool:
        """Load ``train_state.pt`` from the run directory if present (returns whether it did); raises
        ``ValueError`` when it was written with other :attr:`RUN_DEFINING` settings.

        The episode batch in flight is restarted (environments reset with the restored RNG state)."""
        path = self.run_dir / "train_state.pt"
        if not path.exists():
            return False
        blob = torch.load(path, map_location="cpu", weights_only=False)
        saved = blob.get("config", {})
        clash = [f"{k}={saved[k]!r} (now {getattr(self.cfg, k)!r})" for k in self.RUN_DEFINING
                 if k in saved and saved[k] != getattr(self.cfg, k)]
        if clash:
            raise ValueError(f"{path}: this run was trained with {', '.join(clash)}; resume it with the same "
                             f"settings (only the iteration budget may change) or use another run directory")
        self.policy.load_state_dict(blob["policy"])
        self.opt.load_state_dict(blob["opt"])
        self.iteration, self.env_steps, self.wall_s = blob["iteration"], blob["env_steps"], blob["wall_s"]
        self.curve = list(blob["curve"])
        self.gen.set_state(blob["torch_rng"])
        self.env.model.rng.bit_generator.state = json.loads(blob["env_rng"])
        self.env.model.reset(np.ones(self.env.n, dtype=bool))
        self.env.prev_action[:] = 0.0
        self.env.q_ik = self.env.model.q.copy()
        self.obs = self.env.observe()
        self.h = self.policy.initial_state(self.env.n)
        self.starts = np.ones(self.env.n, dtype=np.float32)
        return True


def write_curve(curve: list[dict[str, float]], path: Path) -> None:
    """Learning curve as CSV (one row per iteration)."""
    with open(path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(PPOTrainer.CURVE_FIELDS))
        writer.writeheader()
        for row in curve:
            writer.writerow({k: row.get(k, float("nan")) for k in PPOTrainer.CURVE_FIELDS})


def read_curve(path: Path) -> list[dict[str, float]]:
    """Learning curve rows from a CSV written by :func:`write_curve`."""
    with open(path, newline="") as fh:
        return [{k: float(v) if v not in ("", "nan") else float("nan") for k, v in row.items()}
                for row in csv.DictReader(fh)]


def plot_curves(curves: dict[str, list[dict[str, float]]], path: Path, smooth: int = 6) -> None:
    """PNG of episode returns and TCP error per run (label -> curve), raw (faint) and moving average."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
    for label, curve in curves.items():
        steps = np.array([r["env_steps"] for r in curve]) / 1e6
        for ax, key in zip(axes, ("ep_return_base", "ep_return_ee", "tcp_err_mean"), strict=True):
            y = np.array([r[key] for r in curve], dtype=float)
            ok = np.isfinite(y)                      # iterations in which no episode ended have no return
            x, y = steps[ok], y[ok]
            line = ax.plot(x, y, alpha=0.25)[0]
            if y.size >= smooth:                     # episodes start together: rollouts see phases of them
                kernel = np.ones(smooth) / smooth
                ax.plot(x[smooth - 1:], np.convolve(y, kernel, mode="valid"), color=line.get_color(), label=label)
    for ax, title in zip(axes, ("base return (r_b)", "EE return (r_e)", "mean TCP error (m)"), strict=True):
        ax.set_title(title)
        ax.set_xlabel("env steps (M)")
        ax.grid(alpha=0.3)
    axes[2].set_yscale("log")
    axes[0].legend()
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
