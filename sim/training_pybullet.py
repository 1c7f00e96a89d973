"""A straight push in PyBullet driven by any whole-body controller (check of the learned policy off its
training model).

The robot starts behind the back face of one box with the arm at the nominal pushing posture; the TCP
reference is the back-face centre anchor of the *planned* box motion (straight along +x at ``speed`` after a
short wait, stopping after ``distance``), with previews at the policy's preview times and the local
occupancy grid of the observed box. The controller runs at 50 Hz (as many physics steps per control period
as the world's fixed dt gives: 2 of 10 ms with the defaults), commands go straight to
:class:`namo_bt.sim.world.SimWorld` (no transport in between).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet as pb
from namo_bt.sim.world import SimWorld

from namo_bt.control.ik import nominal_push_posture
from namo_bt.control.interface import ControlInput, WholeBodyController
from namo_bt.control.observation import PREVIEW_TIMES, local_occupancy
from namo_bt.robot_model import ROBOT
from namo_bt.scene import scene_from_dict

BOX_SIZE = 0.6
CONTROL_DT = 0.02


def physics_steps_per_control(dt: float) -> int:
    """Physics steps of ``dt`` in one 50 Hz control period; ValueError if ``dt`` does not divide it."""
    n = round(CONTROL_DT / dt)
    if n < 1 or abs(n * dt - CONTROL_DT) > 1e-9:
        raise ValueError(f"physics dt {dt:g} s does not divide the {CONTROL_DT:g} s control period")
    return n


@dataclass
class PushResult:
    box_final: tuple[float, float, float]     # x, y, yaw (rad)
    box_travel: float                         # m along +x
    tcp_err_mean: float                       # m, after the first second
    tcp_err_p95: float
    tcp_err_max: float
    sim_time: float


def straight_push(controller: WholeBodyController, mass: float = 10.0, friction: float = 0.5, speed: float = 0.15,
                  distance: float = 1.2, duration: float = 11.0, start_wait: float = 0.5) -> PushResult:
    """Push one 0.6 m box straight ahead with ``controller``; returns the box motion and TCP errors."""
    box_x, y0 = 5.5, 3.0
    face_x = box_x - BOX_SIZE / 2.0
    start_x = face_x - ROBOT.push_tcp_forward - 0.05
    scene = scene_from_dict({
        "name": "learned-straight-push", "bounds": [0.0, 0.0, 12.0, 6.0],
        "robot": {"footprint": list(ROBOT.footprint), "start": [start_x, y0, 0], "goal": [10.0, y0, 0]},
        "fixed": [],
        "movable": [{"id": "box", "center": [box_x, y0], "size": [BOX_SIZE, BOX_SIZE, 0.5], "yaw": 0,
                     "mass": mass, "friction": friction}]})
    world = SimWorld(scene, seed=0)
    try:
        steps_per_control = physics_steps_per_control(world.physics.dt)
        q0 = nominal_push_posture()
        for joint, value in zip(world.robot.arm, q0, strict=True):
            pb.resetJointState(world.robot.body, joint, float(value), physicsClientId=world.cid)
        world.set_arm_target(q0)
        controller.reset()
        anchor0 = np.array([face_x, y0, ROBOT.push_tcp_height])
        normal = np.array([1.0, 0.0, 0.0])

        def planned(t: float) -> np.ndarray:
            return anchor0 + normal * min(speed * max(0.0, t - start_wait), distance)

        errors = []
        steps = int(round(duration / CONTROL_DT))
        for k in range(steps):
            t = k * CONTROL_DT
            ref = planned(t)
            moving = start_wait < t and speed * (t - start_wait) < distance
            state = world.state(k)
            pose = world.objects(k).poses["box"]
            yaw = pb.getEulerFromQuaternion(pose.orientation)[2]
            occ = local_occupancy((state.base.x, state.base.y, state.base.yaw),
                                  [(pose.position[0], pose.position[1], BOX_SIZE, BOX_SIZE, yaw)])
            inp = ControlInput(base=state.base, base_twist=state.velocity, track_speeds=state.tracks,
                               arm_q=np.array(state.arm_q), arm_qd=np.array(state.arm_dq), tcp=np.array(state.tcp[:3]),
                               tcp_target=ref, tcp_target_vel=normal * speed if moving else np.zeros(3),
                               preview=np.array([planned(t + dt) for dt in PREVIEW_TIMES]), occupancy=occ,
                               dt=CONTROL_DT)
            out = controller.compute(inp)
            world.set_tracks(out.v_left, out.v_right)
            world.set_arm_target(out.arm_q_target)
            world.step(steps_per_control)
            errors.append(float(np.linalg.norm(np.array(state.tcp[:3]) - ref)))
        pose = world.objects(steps).poses["box"]
        yaw = pb.getEulerFromQuaternion(pose.orientation)[2]
        err = np.array(errors[int(1.0 / CONTROL_DT):])
        return PushResult(box_final=(pose.position[0], pose.position[1], yaw), box_travel=pose.position[0] - box_x,
                          tcp_err_mean=float(err.mean()), tcp_err_p95=float(np.percentile(err, 95)),
                          tcp_err_max=float(err.max()), sim_time=world.time)
    finally:
        world.close()


def describe(name: str, r: PushResult) -> str:
    return (f"{name:<10} box travel {r.box_travel:.3f} m, lateral {r.box_final[1] - 3.0:+.3f} m, "
            f"yaw {math.degrees(r.box_final[2]):+.1f} deg; TCP error mean {r.tcp_err_mean * 100:.2f} cm, "
            f"p95 {r.tcp_err_p95 * 100:.2f} cm, max {r.tcp_err_max * 100:.2f} cm")
