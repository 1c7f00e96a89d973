"""The shipped learned whole-body controller: loading, interface, observation parity, closed-loop tracking."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from namo_bt.sim.training_env import WBCTrainingEnv
from namo_bt.sim.training_eval import control_input, run_episodes, summarise

from namo_bt.control.factory import make_controller
from namo_bt.control.observation import OBS_DIM, observation_from_input
from namo_bt.control.policy import DEFAULT_CHECKPOINT, LearnedController, load_policy


def test_shipped_checkpoint_is_small_and_loads_weights_only():
    assert DEFAULT_CHECKPOINT.is_file()
    assert DEFAULT_CHECKPOINT.stat().st_size < 600_000
    policy, meta = load_policy()
    assert policy.norm.mean.numel() == OBS_DIM
    assert {"rho", "iterations", "env_steps"} <= set(meta)
    for tensor in policy.state_dict().values():
        assert torch.isfinite(tensor).all()


def test_factory_selects_controllers_by_name():
    learned = make_controller("learned")
    analytic = make_controller("analytic")
    assert isinstance(learned, LearnedController)
    assert type(analytic).__name__ == "AnalyticWholeBodyController"
    for ctrl in (learned, analytic):
        for name in ("reset", "compute"):           # the WholeBodyController protocol
            assert callable(getattr(ctrl, name))
        ctrl.reset()
    with pytest.raises(ValueError, match="unknown controller"):
        make_controller("mpc")


def test_runtime_observation_equals_training_observation():
    env = WBCTrainingEnv(6, seed=11)
    rng = np.random.default_rng(0)
    for _ in range(5):
        env.step(rng.uniform(-1, 1, (6, 5)))
    m = env.model
    batch = env.observe()
    refs, vel, previews = m.reference(), m.reference_velocity(), m.previews()
    tcp, occ = m.tcp_world(), m.occupancy()
    for i in range(6):
        single = observation_from_input(control_input(m, i, refs, vel, previews, tcp, occ), env.prev_action[i])
        np.testing.assert_allclose(single[0], batch[i], atol=1e-5)


def test_recurrent_state_resets():
    ctrl = LearnedController()
    env = WBCTrainingEnv(1, seed=2)
    m = env.model
    inp = control_input(m, 0, m.reference(), m.reference_velocity(), m.previews(), m.tcp_world(), m.occupancy())
    first = ctrl.compute(inp)
    for _ in range(5):
        ctrl.compute(inp)
    ctrl.reset()
    again = ctrl.compute(inp)
    assert again.v_left == pytest.approx(first.v_left, abs=1e-6)
    np.testing.assert_allclose(again.arm_q_target, first.arm_q_target, atol=1e-9)
    assert abs(first.v_left) <= 0.6 + 1e-9 and abs(first.v_right) <= 0.6 + 1e-9


def test_learned_controller_tracks_pushing_references_in_the_kinematic_model():
    metrics = run_episodes(lambda: make_controller("learned"), episodes=6, seed=99)
    s = summarise("learned", metrics)
    assert s.mean_err < 0.02                 # mean TCP error outside anchor-switch transients (m)
    assert s.p95_max_err < 0.08
    assert s.completion >= 4 / 6             # kept contact and ended on the target
    assert s.collision_frac < 0.05
