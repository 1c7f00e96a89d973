"""The IK's Pinocchio model agrees with the robot PyBullet simulates (same URDF, same mount, same pad)."""

from __future__ import annotations

import math

import numpy as np
import pybullet as pb
import pytest
from namo_bt.sim.robot import PAD_LINK, com_height, urdf_file

from namo_bt.control.ik import ArmIK
from namo_bt.geometry import Pose2
from namo_bt.robot_model import ARM_JOINTS


@pytest.fixture()
def bullet():
    client = pb.connect(pb.DIRECT)
    yield client
    pb.disconnect(client)


def test_pad_centre_matches_pybullet(bullet):
    base = Pose2(1.5, -0.7, math.radians(35.0))
    body = pb.loadURDF(str(urdf_file()), [base.x, base.y, com_height()],
                       pb.getQuaternionFromEuler([0.0, 0.0, base.yaw]), useFixedBase=True,
                       physicsClientId=bullet)
    index = {pb.getJointInfo(body, j, physicsClientId=bullet)[1].decode(): j
             for j in range(pb.getNumJoints(body, physicsClientId=bullet))}
    links = {pb.getJointInfo(body, j, physicsClientId=bullet)[12].decode(): j
             for j in range(pb.getNumJoints(body, physicsClientId=bullet))}
    ik = ArmIK()
    rng = np.random.default_rng(4)
    for _ in range(10):
        q = rng.uniform(ik.lower, ik.upper)
        for name, value in zip(ARM_JOINTS, q, strict=True):
            pb.resetJointState(body, index[name], float(value), physicsClientId=bullet)
        pad = pb.getLinkState(body, links[PAD_LINK], computeForwardKinematics=True, physicsClientId=bullet)
        assert np.linalg.norm(np.array(pad[4]) - ik.fk_world(q, base)) < 1e-4
