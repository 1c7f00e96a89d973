"""Analytic whole-body TCP tracking controller: the baseline behind :class:`WholeBodyController`.

Base: the point P that sits ``tcp_forward`` ahead of the base centre on its x axis is steered onto the
TCP target (look-ahead point control of a unicycle, which inverts exactly for a non-zero look-ahead):
u = feed-forward target velocity + gain * (target - P), v = u . heading, omega = u . left / L. So the
base drives to keep the target at the arm's nominal pushing point and turns toward the direction the
target moves in; the track speeds are scaled together to respect ``max_track_speed``.

Arm: the residual between the target and where the base puts the arm is absorbed by the DLS IK
(:class:`ArmIK`), solved for the base pose and target expected at the end of this control period (so
the arm does not lag one period behind) and warm-started from the previous solution (the measured q
after :meth:`reset`). The pad normal is a secondary IK task: along the base heading by default, or the
direction given with :meth:`AnalyticWholeBodyController.set_pad_direction`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from namo_bt.control.ik import ArmIK, IKResult
from namo_bt.control.interface import ControlInput, ControlOutput
from namo_bt.control.kinematics import integrate_unicycle, tracks_from_twist, twist_from_tracks
from namo_bt.robot_model import ROBOT, RobotGeometry


@dataclass(frozen=True)
class AnalyticControllerParams:
    """Gains and limits of :class:`AnalyticWholeBodyController` (SI units)."""

    tcp_forward: float = ROBOT.push_tcp_forward  # look-ahead L: where the target should sit ahead of the base
    position_gain: float = 1.5                  # 1/s, on the look-ahead point error
    feedforward: float = 1.0                    # fraction of the target velocity fed forward
    max_track_speed: float = ROBOT.max_track_speed
    track_width: float = ROBOT.track_width      # B of the track kinematics
    ik_iterations: int = 4                      # per call (warm-started, so it keeps refining online)
    ik_axis_iterations: int = 2
    keep_pad_level: bool = True                 # ask the IK (secondary task) for a forward, level pad
    predict: bool = True                        # solve for the state at the end of the period

    def for_robot(self, geometry: RobotGeometry, tcp_forward: float | None = None) -> AnalyticControllerParams:
        """These gains for the robot ``geometry``: its pushing point (or ``tcp_forward``), track width and
        track speed limit."""
        return replace(self, tcp_forward=geometry.push_tcp_forward if tcp_forward is None else tcp_forward,
                       track_width=geometry.track_width, max_track_speed=geometry.max_track_speed)


class AnalyticWholeBodyController:
    """Baseline whole-body controller: look-ahead base tracking plus DLS arm IK."""

    def __init__(self, params: AnalyticControllerParams | None = None, ik: ArmIK | None = None) -> None:
        self.params = params or AnalyticControllerParams()
        if self.params.tcp_forward <= 0.05:
            raise ValueError("tcp_forward must be clearly positive (it is the look-ahead distance)")
        self.ik = ik or ArmIK(max_iterations=self.params.ik_iterations,
                              axis_iterations=self.params.ik_axis_iterations)
        self._q_prev: np.ndarray | None = None
        self._pad_direction: np.ndarray | None = None
        self.last_ik: IKResult | None = None
        self.geometry: RobotGeometry = ROBOT     # the robot controlled (see use_robot)

    def set_pad_direction(self, direction_world: np.ndarray | None) -> None:
        """Ask for the pad normal along ``direction_world`` (e.g. the face's inward normal from
        :func:`namo_bt.contact.push_heading`); ``None`` returns to the base heading. Not part of the
        :class:`WholeBodyController` interface: an optional refinement for skills that know the face."""
        if direction_world is None:
            self._pad_direction = None
            return
        d = np.asarray(direction_world, dtype=float).copy()
        norm = float(np.linalg.norm(d))
        if norm < 1e-9:
            raise ValueError("pad direction must be a non-zero vector")
        self._pad_direction = d / norm

    def reset(self) -> None:
        self._q_prev = None
        self.last_ik = None

    def use_robot(self, geometry: RobotGeometry) -> None:
        """Control the robot ``geometry`` (the scene's, ``Scene.robot.geometry``): its tracks and arm mount;
        the look-ahead point moves with the robot's pushing point (a tuned ``tcp_forward`` keeps its offset
        from it). Not part of the :class:`WholeBodyController` interface: the pushing skills call it when a
        controller offers it."""
        shift = geometry.push_tcp_forward - self.geometry.push_tcp_forward
        self.params = self.params.for_robot(geometry, self.params.tcp_forward + shift)
        self.ik.mount = tuple(geometry.arm_mount)
        self.geometry = geometry

    def base_command(self, inp: ControlInput) -> tuple[float, float]:
        """Track speeds (left, right) that bring the look-ahead point onto the moving TCP target."""
        p = self.params
        c, s = math.cos(inp.base.yaw), math.sin(inp.base.yaw)
        look_x = inp.base.x + p.tcp_forward * c
        look_y = inp.base.y + p.tcp_forward * s
        ux = p.feedforward * float(inp.tcp_target_vel[0]) + p.position_gain * (float(inp.tcp_target[0]) - look_x)
        uy = p.feedforward * float(inp.tcp_target_vel[1]) + p.position_gain * (float(inp.tcp_target[1]) - look_y)
        v = c * ux + s * uy
        omega = (-s * ux + c * uy) / p.tcp_forward
        return tracks_from_twist(v, omega, p.track_width, p.max_track_speed)

    def compute(self, inp: ControlInput) -> ControlOutput:
        p = self.params
        v_left, v_right = self.base_command(inp)
        target = np.asarray(inp.tcp_target, dtype=float)
        base = inp.base
        if p.predict:
            v, omega = twist_from_tracks(v_left, v_right, p.track_width)
            base = integrate_unicycle(inp.base, v, omega, inp.dt)
            target = target + np.asarray(inp.tcp_target_vel, dtype=float) * inp.dt
        seed = self._q_prev if self._q_prev is not None else np.asarray(inp.arm_q, dtype=float)
        axis = None
        if self._pad_direction is not None:
            axis = self._pad_direction
        elif p.keep_pad_level:
            axis = np.array([math.cos(base.yaw), math.sin(base.yaw), 0.0])
        result = self.ik.solve_world(target, base, seed, axis)
        self._q_prev = result.q
        self.last_ik = result
        return ControlOutput(v_left=v_left, v_right=v_right, arm_q_target=result.q.copy(), tcp_goal=target)
