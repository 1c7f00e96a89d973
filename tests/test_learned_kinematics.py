"""The vectorised training model: Z1 FK against Pinocchio, DLS IK, references, base dynamics, occupancy."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from namo_bt.sim.kinematic_model import (
    NOMINAL_TCP_ARM,
    Z1_LOWER,
    Z1_UPPER,
    KinematicWBCModel,
    Randomisation,
    Z1Kinematics,
    generate_references,
    occupancy_grids,
)

from namo_bt.contact import ContactMode, anchor_point
from namo_bt.control.ik import ArmIK
from namo_bt.control.observation import OCC_CELLS
from namo_bt.robot_model import ARM_TIP_FRAME, ROBOT, z1_urdf_path


@pytest.fixture(scope="module")
def pin_model():
    model = pin.buildModelFromUrdf(str(z1_urdf_path()))
    model = pin.buildReducedModel(model, [model.getJointId("jointGripper")], pin.neutral(model))
    return model, model.createData(), model.getFrameId(ARM_TIP_FRAME, pin.FrameType.BODY)


def test_fk_matches_pinocchio(pin_model):
    model, data, fid = pin_model
    q = np.random.default_rng(3).uniform(Z1_LOWER, Z1_UPPER, (50, 6))
    tcp, _ = Z1Kinematics().fk(q)
    rot = Z1Kinematics().tip_rotation(q)
    for i in range(q.shape[0]):
        pin.forwardKinematics(model, data, q[i])
        pin.updateFramePlacement(model, data, fid)
        frame = data.oMf[fid]
        expected = frame.translation + frame.rotation[:, 0] * ROBOT.pad_offset
        np.testing.assert_allclose(tcp[i], expected, atol=1e-9)
        np.testing.assert_allclose(rot[i], frame.rotation, atol=1e-9)


def test_fk_matches_arm_ik_tcp():
    ik = ArmIK()
    q = np.random.default_rng(4).uniform(Z1_LOWER, Z1_UPPER, (10, 6))
    tcp, _ = Z1Kinematics().fk(q)
    for i in range(10):
        np.testing.assert_allclose(tcp[i], ik.fk(q[i]), atol=1e-9)


def test_jacobian_matches_finite_differences():
    kin = Z1Kinematics()
    q = np.random.default_rng(5).uniform(Z1_LOWER, Z1_UPPER, (5, 6))
    _, jac = kin.fk(q, with_jacobian=True)
    eps = 1e-6
    for k in range(6):
        dq = np.zeros(6)
        dq[k] = eps
        fd = (kin.fk(q + dq)[0] - kin.fk(q - dq)[0]) / (2 * eps)
        np.testing.assert_allclose(jac[:, :, k], fd, atol=1e-6)


def test_batched_dls_reaches_pushing_workspace():
    kin = Z1Kinematics()
    rng = np.random.default_rng(6)
    targets = NOMINAL_TCP_ARM + rng.uniform(-0.1, 0.1, (64, 3))
    q0 = np.tile([0.0, 1.5, -1.0, -0.3, 0.0, 0.0], (64, 1))
    q, residual = kin.solve(q0, targets, iterations=30)
    assert residual.max() < 2e-3
    assert np.all(q >= Z1_LOWER - 1e-12) and np.all(q <= Z1_UPPER + 1e-12)
    np.testing.assert_allclose(kin.fk(q)[0], targets, atol=2e-3)


def test_references_start_on_contact_anchors_and_move_smoothly():
    rng = np.random.default_rng(7)
    refs = generate_references(rng, 32, 150, 0.1)
    for i in range(32):
        mode = ContactMode(refs.face[i], "LCR"[refs.anchor[i, 0]])
        r = anchor_point(tuple(refs.size[i]), mode)
        x, y, yaw = refs.box[i, 0]
        world = np.array([x + math.cos(yaw) * r[0] - math.sin(yaw) * r[1], y + math.sin(yaw) * r[0] + math.cos(yaw) * r[1]])
        np.testing.assert_allclose(refs.tcp[i, 0, :2], world, atol=0.02)
    step = np.linalg.norm(np.diff(refs.tcp, axis=1), axis=2)
    same_anchor = np.diff(refs.anchor, axis=1) == 0
    assert step[same_anchor].max() < 0.25 * 0.1 + 0.02            # at most the top push speed (+ noise)
    assert (step > 0.01).mean() > 0.2                                # the targets really move
    assert (~same_anchor).any()                                      # anchor switches happen


def test_base_follows_unicycle_without_slip_or_latency():
    rand = Randomisation(latency_steps=(0, 0), track_tau=(1e-6, 1e-6), slip=(0.0, 0.0), width_scale=(1.0, 1.0))
    model = KinematicWBCModel(2, dt=0.1, seed=0, randomisation=rand)
    start = model.base.copy()
    for _ in range(10):
        model.step(np.array([[0.3, 0.3], [-0.2, 0.2]]), model.q.copy())
    yaw0 = start[0, 2]
    np.testing.assert_allclose(model.base[0, :2], start[0, :2] + 0.3 * np.array([math.cos(yaw0), math.sin(yaw0)]),
                               atol=1e-6)
    turned = (model.base[1, 2] - start[1, 2] + math.pi) % (2 * math.pi) - math.pi
    assert turned == pytest.approx(0.4 / ROBOT.track_width * 1.0, abs=1e-6)
    np.testing.assert_allclose(model.base[1, :2], start[1, :2], atol=1e-9)


def test_latency_delays_commands():
    rand = Randomisation(latency_steps=(2, 2), track_tau=(1e-6, 1e-6), slip=(0.0, 0.0))
    model = KinematicWBCModel(1, dt=0.1, seed=0, randomisation=rand)
    model.step(np.array([[0.4, 0.4]]), model.q.copy())
    model.step(np.zeros((1, 2)), model.q.copy())
    assert np.allclose(model.tracks, 0.0)
    model.step(np.zeros((1, 2)), model.q.copy())
    np.testing.assert_allclose(model.tracks, [[0.4, 0.4]], atol=1e-6)


def test_occupancy_marks_a_box_ahead():
    base = np.array([[0.0, 0.0, 0.0]])
    box = np.array([[0.75, 0.0, 0.4, 0.4, 0.0]])
    occ = occupancy_grids(base, [box])[0]
    assert occ.shape == (OCC_CELLS, OCC_CELLS)
    assert occ[6, 3] == 1.0 and occ[6, 4] == 1.0     # rows along +x: cell centres at x = 0.625
    assert occ[:4].sum() == 0.0                      # nothing behind the base
