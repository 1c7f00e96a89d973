"""The shipped learned whole-body controller: loading, interface, observation parity, closed-loop tracking."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from namo_bt.sim.training_env import WBCTrainingEnv
from namo_bt.sim.training_eval import control_input, run_episodes, summarise

from namo_bt.control.factory import make_controller
from namo_bt.control.interface import ControlInput
from namo_bt.control.observation import (
    MIRROR_JOINT_SIGN,
    OBS_DIM,
    bound_action,
    mirror_action,
    mirror_observation,
    observation_from_input,
)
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


def _stepped_env(n_envs: int, seed: int, rng_seed: int, steps: int):
    """A training env after ``steps`` random actions, and the per-env inputs of its current state."""
    env = WBCTrainingEnv(n_envs, seed=seed)
    rng = np.random.default_rng(rng_seed)
    for _ in range(steps):
        env.step(rng.uniform(-1, 1, (n_envs, 5)))
    m = env.model
    refs, vel, previews = m.reference(), m.reference_velocity(), m.previews()
    tcp, occ = m.tcp_world(), m.occupancy()
    return env, [control_input(m, i, refs, vel, previews, tcp, occ) for i in range(n_envs)]


def test_runtime_observation_equals_training_observation():
    env, inputs = _stepped_env(6, seed=11, rng_seed=0, steps=5)
    batch = env.observe()
    for i, inp in enumerate(inputs):
        single = observation_from_input(inp, env.prev_action[i])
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


def test_bound_action_keeps_the_turn_when_tracks_saturate():
    raw = np.array([[1.2, 3.6, 0.5, -2.0, 0.1], [0.3, -0.4, 1.5, 0.0, -0.2]])
    out = bound_action(raw)
    assert out[0, 1] == pytest.approx(1.0)
    assert out[0, 0] / out[0, 1] == pytest.approx(1.2 / 3.6)      # same curvature, only slower
    np.testing.assert_allclose(out[0, 2:], [0.5, -1.0, 0.1])      # residual clipped per axis
    np.testing.assert_allclose(out[1], [0.3, -0.4, 1.0, 0.0, -0.2])
    np.testing.assert_allclose(raw[0, :2], [1.2, 3.6])            # input untouched


def test_ablation_checkpoint_has_the_same_training_budget():
    ablation = DEFAULT_CHECKPOINT.with_name("wbc_gru_rho0.pt")
    assert ablation.stat().st_size < 600_000
    _, meta = load_policy(ablation)
    _, main_meta = load_policy()
    assert meta["rho"] == 0.0 and main_meta["rho"] == pytest.approx(0.3)
    assert meta["iterations"] == main_meta["iterations"]
    assert meta["env_steps"] == main_meta["env_steps"]


def test_runtime_options_residual_off_and_pad_axis():
    env = WBCTrainingEnv(1, seed=5)
    m = env.model
    inp = control_input(m, 0, m.reference(), m.reference_velocity(), m.previews(), m.tcp_world(), m.occupancy())
    plain = LearnedController(residual="off")
    out = plain.compute(inp)
    np.testing.assert_allclose(out.tcp_goal, inp.tcp_target)      # the reference goes to the IK unchanged
    full = LearnedController()
    full.set_pad_direction(np.array([0.0, 1.0, 0.0]))             # accepted, ignored without pad_axis
    assert full.compute(inp).v_left == pytest.approx(out.v_left)  # same tracks: the policy is the same
    axis = LearnedController(pad_axis=True)
    axis.set_pad_direction(np.array([0.0, 1.0, 0.0]))
    res = axis.compute(inp)
    assert np.all(np.isfinite(res.arm_q_target))
    with pytest.raises(ValueError, match="residual"):
        LearnedController(residual="sometimes")


def _mirrored_input(inp):
    """The mirror image of a control input about the base's heading line (y -> -y in the base frame)."""
    b = inp.base
    c, s = np.cos(b.yaw), np.sin(b.yaw)

    def point(p):
        p = np.atleast_2d(np.asarray(p, float))
        dx, dy = p[:, 0] - b.x, p[:, 1] - b.y
        lx, ly = c * dx + s * dy, -(-s * dx + c * dy)
        return np.stack([b.x + c * lx - s * ly, b.y + s * lx + c * ly, p[:, 2]], axis=1)

    def vector(v):
        lx, ly = c * v[0] + s * v[1], -(-s * v[0] + c * v[1])
        return np.array([c * lx - s * ly, s * lx + c * ly, v[2]])

    return ControlInput(base=b, base_twist=(inp.base_twist[0], -inp.base_twist[1]),
                        track_speeds=(inp.track_speeds[1], inp.track_speeds[0]),
                        arm_q=inp.arm_q * MIRROR_JOINT_SIGN, arm_qd=inp.arm_qd * MIRROR_JOINT_SIGN,
                        tcp=point(inp.tcp)[0], tcp_target=point(inp.tcp_target)[0],
                        tcp_target_vel=vector(inp.tcp_target_vel), preview=point(inp.preview),
                        occupancy=np.asarray(inp.occupancy)[:, ::-1], dt=inp.dt)


def test_mirror_observation_is_the_observation_of_the_mirrored_situation():
    env, inputs = _stepped_env(3, seed=21, rng_seed=1, steps=8)
    for i, inp in enumerate(inputs):
        prev = env.prev_action[i]
        direct = observation_from_input(_mirrored_input(inp), mirror_action(prev))
        np.testing.assert_allclose(mirror_observation(observation_from_input(inp, prev)), direct, atol=1e-5)
    np.testing.assert_allclose(mirror_action(mirror_action(prev)), prev)


def test_mirror_averaged_controller_is_mirror_symmetric():
    _env, (inp,) = _stepped_env(1, seed=8, rng_seed=4, steps=6)
    a = LearnedController(mirror=True).policy_action(inp)
    b = LearnedController(mirror=True).policy_action(_mirrored_input(inp))
    np.testing.assert_allclose(b, mirror_action(a), atol=1e-5)   # same decision, mirrored
