"""Recurrent PPO pieces: advantage mixing (Eq. 16), grouped log-probs, GAE, smoke training, checkpoints."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from namo_bt.sim.training_env import WBCTrainingEnv

from namo_bt.control.observation import ACTION_DIM, OBS_DIM
from namo_bt.control.policy import GRUPolicy, grouped_log_prob, load_policy, save_policy
from namo_bt.control.ppo import PPOConfig, PPOTrainer, gae, mix_advantages


def test_mix_advantages_cross_couples_base_and_ee():
    adv = torch.tensor([[1.0, 2.0], [-3.0, 0.5]])
    mixed = mix_advantages(adv, 0.25)
    torch.testing.assert_close(mixed, torch.tensor([[1.5, 2.25], [-2.875, -0.25]]))
    torch.testing.assert_close(mix_advantages(adv, 0.0), adv)


def test_grouped_log_prob_sums_per_action_group():
    torch.manual_seed(0)
    mean = torch.randn(7, ACTION_DIM)
    log_std = torch.randn(ACTION_DIM) * 0.3
    act = torch.randn(7, ACTION_DIM)
    lp = grouped_log_prob(mean, log_std, act)
    per_dim = torch.distributions.Normal(mean, log_std.exp()).log_prob(act)
    torch.testing.assert_close(lp[:, 0], per_dim[:, :2].sum(-1))
    torch.testing.assert_close(lp[:, 1], per_dim[:, 2:].sum(-1))
    assert lp.shape == (7, 2)


def test_gae_matches_hand_computation_with_episode_end():
    rewards = np.array([[[1.0, 0.0]], [[0.0, 1.0]], [[1.0, 1.0]]])
    values = np.array([[[0.5, 0.5]], [[0.2, 0.1]], [[0.3, 0.0]]])
    dones = np.array([[0.0], [1.0], [0.0]])
    last = np.array([[1.0, 2.0]])
    g, lam = 0.9, 0.8
    adv, ret = gae(rewards, values, dones, last, g, lam)
    d2 = rewards[2] + g * last - values[2]
    d1 = rewards[1] - values[1]                                    # episode ended: no bootstrap
    d0 = rewards[0] + g * values[1] - values[0]
    np.testing.assert_allclose(adv[2], d2)
    np.testing.assert_allclose(adv[1], d1)
    np.testing.assert_allclose(adv[0], d0 + g * lam * d1)
    np.testing.assert_allclose(ret, adv + values)


def test_sequence_unroll_equals_stepwise_with_resets():
    torch.manual_seed(1)
    policy = GRUPolicy(obs_dim=OBS_DIM, hidden=16)
    obs = torch.randn(5, 3, OBS_DIM)
    starts = torch.zeros(5, 3)
    starts[2, 1] = 1.0
    h0 = torch.randn(3, 16)
    mean_seq, val_seq = policy.sequence(obs, h0, starts)
    h = h0
    for t in range(5):
        h = h * (1 - starts[t]).unsqueeze(-1)
        mean, val, h = policy.step(obs[t], h)
        torch.testing.assert_close(mean, mean_seq[t])
        torch.testing.assert_close(val, val_seq[t])


def test_training_smoke_losses_finite_and_checkpoint_round_trips(tmp_path):
    cfg = PPOConfig(iterations=2, n_envs=8, rollout=8, hidden=16, epochs=2, minibatches=2, checkpoint_every=1, seed=3)
    env = WBCTrainingEnv(cfg.n_envs, seed=3, horizon=30)
    trainer = PPOTrainer(env, cfg, tmp_path / "run")
    curve = trainer.train(progress=False)
    assert len(curve) == 2
    for row in curve:
        for key in ("policy_loss", "value_loss", "approx_kl", "tcp_err_mean", "log_std_mean"):
            assert math.isfinite(row[key]), key
    assert (tmp_path / "run" / "learning_curve.csv").read_text().count("\n") == 3
    # deployable checkpoint: save -> load -> identical outputs
    save_policy(trainer.policy, tmp_path / "p.pt", meta={"rho": cfg.rho})
    loaded, meta = load_policy(tmp_path / "p.pt")
    assert meta["rho"] == pytest.approx(cfg.rho)
    obs = torch.randn(4, OBS_DIM)
    h = torch.randn(4, 16)
    with torch.no_grad():
        a1, v1, h1 = trainer.policy.step(obs, h)
        a2, v2, h2 = loaded.step(obs, h)
    torch.testing.assert_close(a1, a2, rtol=0, atol=0)
    torch.testing.assert_close(v1, v2, rtol=0, atol=0)
    torch.testing.assert_close(h1, h2, rtol=0, atol=0)


def test_resume_continues_from_the_saved_iteration(tmp_path):
    cfg = PPOConfig(iterations=1, n_envs=4, rollout=6, hidden=8, epochs=1, minibatches=1, seed=5)
    first = PPOTrainer(WBCTrainingEnv(4, seed=5, horizon=20), cfg, tmp_path)
    first.train(progress=False)
    weights = {k: v.clone() for k, v in first.policy.state_dict().items()}
    cfg2 = PPOConfig(**{**cfg.__dict__, "iterations": 2})
    second = PPOTrainer(WBCTrainingEnv(4, seed=5, horizon=20), cfg2, tmp_path)
    assert second.resume()
    assert second.iteration == 1 and second.env_steps == first.env_steps
    for k, v in second.policy.state_dict().items():
        torch.testing.assert_close(v, weights[k], rtol=0, atol=0)
    second.train(progress=False)
    assert second.iteration == 2 and len(second.curve) == 2


def test_resume_refuses_a_run_with_other_settings(tmp_path):
    cfg = PPOConfig(iterations=1, n_envs=4, rollout=6, hidden=8, epochs=1, minibatches=1, seed=5, rho=0.3)
    PPOTrainer(WBCTrainingEnv(4, seed=5, horizon=20), cfg, tmp_path).train(progress=False)
    other = PPOConfig(**{**cfg.__dict__, "iterations": 2, "rho": 0.0})
    with pytest.raises(ValueError, match="rho=0.3"):
        PPOTrainer(WBCTrainingEnv(4, seed=5, horizon=20), other, tmp_path).resume()
