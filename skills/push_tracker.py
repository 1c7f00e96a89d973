"""Pusher tracking: one controller step that moves the pushing point toward a reference on a face.

The reference is a point ``depth`` m past the face plane at the mode's anchor, moving along the face
normal at ``speed``. An arm pusher (:attr:`namo_bt.pushers.Pusher.uses_arm`) tracks it with the
whole-body controller on the TCP; a pusher without an arm steers the base's front-edge centre with the
analytic look-ahead law and keeps the arm stowed. Both add an integral of the pusher's lag behind the
reference along the normal (the arm yields under the push load, its joints are force limited, and the
controller tracks kinematically, so without it the pad stalls short of its reference at low push speeds).
"""

from __future__ import annotations

import numpy as np
from namo_bt.skills.link import Observation
from namo_bt.skills.push_geometry import normal_world
from namo_bt.skills.push_task import PushTask

from namo_bt.contact import ContactMode, anchor_world, tcp_reference
from namo_bt.control.analytic import AnalyticControllerParams, AnalyticWholeBodyController
from namo_bt.control.interface import ControlInput
from namo_bt.geometry import Pose2
from namo_bt.robot_model import ARM_STOW
from namo_bt.transport.messages import Command


def clamp_tracks(left: float, right: float, v: float) -> tuple[float, float]:
    return max(-v, min(v, left)), max(-v, min(v, right))


class PusherTracker:
    """Turns a pusher reference (point on/in the face, its velocity) into a command for the task's pusher."""

    def __init__(self, task: PushTask) -> None:
        self.task = task
        pusher = task.pusher
        geometry = task.geometry
        #: the base-only law for a pusher without an arm (its pushing point is the base front)
        self.base_law = None if pusher.uses_arm else AnalyticWholeBodyController(
            AnalyticControllerParams().for_robot(geometry, pusher.reach))
        use_robot = getattr(task.controller, "use_robot", None)
        if pusher.uses_arm and callable(use_robot):
            use_robot(geometry)         # the arm controller's pushing point, tracks and arm mount
        self._fresh = True
        self._offset = 0.0
        self._key: tuple | None = None

    def reset(self) -> None:
        self.task.controller.reset()
        self._fresh = True
        self._offset = 0.0

    def _integrate(self, mode: ContactMode, error: float) -> float:
        """The lag integral along the face normal (restarted for every new mode)."""
        key = (mode.face, mode.anchor)
        if key != self._key:
            self._key, self._offset = key, 0.0
        cfg = self.task.config
        self._offset = max(0.0, min(cfg.max_lag_offset, self._offset + cfg.lag_gain * error * cfg.control_dt))
        return self._offset

    def command(self, obs: Observation, box: Pose2, mode: ContactMode, depth: float, speed: float) -> Command:
        """The command that moves the pushing point to ``depth`` past ``mode``'s anchor at ``speed``."""
        n = normal_world(box, mode.face)
        if self.base_law is not None:
            return self._base_command(obs, box, mode, n, depth, speed)
        return self._arm_command(obs, box, mode, n, depth, speed)

    def _base_command(self, obs: Observation, box: Pose2, mode: ContactMode, n: np.ndarray, depth: float,
                      speed: float) -> Command:
        task = self.task
        r = anchor_world(box, task.box_size, mode)
        target = np.array([r[0] + depth * n[0], r[1] + depth * n[1], 0.0])
        point = np.array(task.pusher.pushing_point(obs.state.base, obs.state.tcp))
        target = target + n * self._integrate(mode, float((target[:2] - point) @ n[:2]))
        left, right = self.base_law.base_command(self._input(obs, target, n * speed))
        left, right = clamp_tracks(left, right, task.geometry.max_track_speed)
        return Command(left, right, tuple(ARM_STOW))

    def _arm_command(self, obs: Observation, box: Pose2, mode: ContactMode, n: np.ndarray, depth: float,
                     speed: float) -> Command:
        task = self.task
        target = tcp_reference(box, task.box_size, mode, penetration=depth)
        lag = float((target[:2] - np.array(obs.state.tcp[:2])) @ n[:2])
        target = target + n * self._integrate(mode, lag)
        set_dir = getattr(task.controller, "set_pad_direction", None)
        if callable(set_dir):
            set_dir(n)
        if self._fresh:
            task.controller.reset()
            self._fresh = False
        out = task.controller.compute(self._input(obs, target, n * speed))
        left, right = clamp_tracks(out.v_left, out.v_right, task.geometry.max_track_speed)
        return Command(left, right, tuple(float(q) for q in out.arm_q_target))

    def _input(self, obs: Observation, target: np.ndarray, vel: np.ndarray) -> ControlInput:
        s = obs.state
        return ControlInput(base=s.base, base_twist=tuple(s.velocity), track_speeds=tuple(s.tracks),
                            arm_q=np.array(s.arm_q), arm_qd=np.array(s.arm_dq), tcp=np.array(s.tcp[:3]),
                            tcp_target=target, tcp_target_vel=vel, dt=self.task.config.control_dt)
