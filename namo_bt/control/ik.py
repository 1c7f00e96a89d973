"""Damped least-squares inverse kinematics of the Z1 arm's pusher pad (Pinocchio, same URDF as the sim).

The model is the Z1 URDF with the gripper joint locked (``buildReducedModel``), rooted at the arm base
``link00``. The TCP is the pad centre: ``ROBOT.pad_offset`` along the x axis of ``ARM_TIP_FRAME``; that
axis is also the pad normal ("pad axis"), which a push wants horizontal and along the pushing direction.

Tasks, in strict priority: (1) TCP position; (2) optionally the pad axis direction, inside the null space
of (1), so an unreachable pad orientation never costs position accuracy (at the nominal pushing point the
Z1's joint-4 limit forces the pad to pitch down at least 35 deg: a level pad is not reachable there);
(3) optionally a pull toward a rest posture in what is left. Joint limits are kept by an active set (a
joint on a limit that a step would push further is frozen and the step recomputed without it; a step
that would overshoot a limit is shortened to land on it) followed by a clamp, so every returned q is
inside the limits. ``converged`` refers to the position. Iterations are bounded; a warm-started
position solve takes one or two iterations (~0.2 ms), each pad-axis iteration ~0.3 ms.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import pinocchio as pin

from namo_bt.control.kinematics import arm_to_world, direction_world_to_arm, world_to_arm
from namo_bt.geometry import Pose2
from namo_bt.robot_model import ARM_JOINTS, ARM_TIP_FRAME, ROBOT, RobotGeometry, z1_urdf_path

TCP_FRAME = "pusher_tcp"


@dataclass
class IKResult:
    """Outcome of :meth:`ArmIK.solve`. ``error`` is the TCP position error (m) left at ``q``."""

    q: np.ndarray
    error: float
    iterations: int
    converged: bool
    axis_error: float = 0.0        # angle (rad) between pad axis and the requested one (0 if none)
    limited: tuple[int, ...] = ()  # indices of joints that ended on a limit


@lru_cache(maxsize=4)
def _reduced_model(urdf: str, pad_offset: float) -> pin.Model:
    full = pin.buildModelFromUrdf(urdf)
    locked = [full.getJointId(name) for name in full.names if name not in ARM_JOINTS and name != "universe"]
    model = pin.buildReducedModel(full, locked, pin.neutral(full))
    if tuple(model.names[1:]) != ARM_JOINTS:
        raise ValueError(f"{urdf}: expected arm joints {ARM_JOINTS}, got {tuple(model.names[1:])}")
    tip_id = model.getFrameId(ARM_TIP_FRAME, pin.FrameType.BODY)
    if tip_id >= model.nframes:
        raise ValueError(f"frame {ARM_TIP_FRAME!r} not found in {urdf}")
    tip = model.frames[tip_id]
    pad = pin.SE3(np.eye(3), np.array([pad_offset, 0.0, 0.0]))
    model.addFrame(pin.Frame(TCP_FRAME, tip.parentJoint, tip_id, tip.placement * pad, pin.FrameType.OP_FRAME))
    return model


class ArmIK:
    """Position (+ optional pad-axis) DLS IK for the Z1 pad, in the arm base frame or in the world.

    All vectors are numpy arrays; joint vectors have 6 entries in ``ARM_JOINTS`` order.

    Parameters: ``damping`` (DLS lambda), ``max_iterations``/``tolerance`` (position, m) bound a call;
    ``axis_gain`` scales the pad-axis correction per iteration, ``axis_tolerance`` (rad) ends it early,
    ``axis_iterations`` stops refining the axis after that many iterations once the position has
    converged (warm-started callers keep refining on the next call), ``axis_gate`` (m) enables the axis
    task only near the position solution, ``axis_weight`` (m/rad) breaks ties when picking the best
    iterate, ``max_step`` (rad) bounds one step, ``rest_q``/``posture_gain`` give the null-space posture.
    ``mount`` is where the arm base sits in the robot's base frame (the world-frame methods use it; set it
    to the scene robot's ``arm_mount``, see :func:`namo_bt.robot_model.robot_geometry_for`).
    """

    def __init__(self, urdf_path: str | None = None, pad_offset: float = ROBOT.pad_offset,
                 damping: float = 0.02, max_iterations: int = 25, tolerance: float = 1e-3,
                 axis_gain: float = 0.5, axis_weight: float = 0.01, axis_tolerance: float = 0.02,
                 axis_iterations: int = 8, axis_gate: float = 0.03, max_step: float = 0.4,
                 rest_q: np.ndarray | None = None, posture_gain: float = 0.2,
                 mount: tuple[float, float, float] = ROBOT.arm_mount) -> None:
        self.mount = tuple(float(v) for v in mount)
        model = _reduced_model(str(urdf_path or z1_urdf_path()), float(pad_offset))
        self.model = model
        self.data = model.createData()
        self.tcp_id = model.getFrameId(TCP_FRAME)
        self.lower = np.array(model.lowerPositionLimit, dtype=float)
        self.upper = np.array(model.upperPositionLimit, dtype=float)
        self.velocity_limit = np.array(model.velocityLimit, dtype=float)
        self.damping = float(damping)
        self.max_iterations = int(max_iterations)
        self.tolerance = float(tolerance)
        self.axis_gain = float(axis_gain)
        self.axis_weight = float(axis_weight)
        self.axis_iterations = int(axis_iterations)
        self.axis_gate = float(axis_gate)
        self.axis_tolerance = float(axis_tolerance)
        self.max_step = float(max_step)
        self.rest_q = None if rest_q is None else np.asarray(rest_q, dtype=float).copy()
        self.posture_gain = float(posture_gain)

    # ---- forward kinematics ------------------------------------------------------------------------
    def _update(self, q: np.ndarray) -> pin.SE3:
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.tcp_id]

    def fk(self, q: np.ndarray) -> np.ndarray:
        """TCP (pad centre) position in the arm base frame."""
        return self._update(np.asarray(q, dtype=float)).translation.copy()

    def pad_axis(self, q: np.ndarray) -> np.ndarray:
        """Pad normal (tip frame x axis) in the arm base frame."""
        return self._update(np.asarray(q, dtype=float)).rotation[:, 0].copy()

    def fk_world(self, q: np.ndarray, base: Pose2) -> np.ndarray:
        """TCP position in the world frame for the base at ``base``."""
        return arm_to_world(base, self.fk(q), self.mount)

    def clamp(self, q: np.ndarray) -> np.ndarray:
        """``q`` clipped into the joint limits."""
        return np.clip(np.asarray(q, dtype=float), self.lower, self.upper)

    # ---- inverse kinematics ------------------------------------------------------------------------
    def _task(self, q: np.ndarray, target: np.ndarray, axis: np.ndarray | None
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None, float, float]:
        """Position task (J, e), pad-axis task (J, e) or None, and both error magnitudes at ``q``."""
        oMt = self._update(q)
        jac = pin.computeFrameJacobian(self.model, self.data, q, self.tcp_id, pin.LOCAL_WORLD_ALIGNED)
        e_pos = target - oMt.translation
        pos_err = float(np.linalg.norm(e_pos))
        if axis is None:
            return jac[:3], e_pos, None, None, pos_err, 0.0
        a = oMt.rotation[:, 0]
        # Rotation that swings a onto the target axis; only its two components across a matter
        # (spinning about the pad axis changes nothing), expressed on the tip frame's y and z axes.
        rot = np.array([a[1] * axis[2] - a[2] * axis[1], a[2] * axis[0] - a[0] * axis[2],
                        a[0] * axis[1] - a[1] * axis[0]])
        axis_err = float(np.arctan2(np.linalg.norm(rot), float(a @ axis)))
        across = oMt.rotation[:, 1:].T                   # (2, 3): tip y and z axes
        return jac[:3], e_pos, across @ jac[3:], across @ rot, pos_err, axis_err

    def _pinv_and_null(self, jac: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Damped pseudo-inverse of ``jac`` and the projector onto its null space.

        The projector is undamped (regularised only against exact singularity), so a lower-priority step
        taken through it leaves this task untouched to first order, unlike a damped projector.
        """
        gram = jac @ jac.T
        eye = np.eye(gram.shape[0])
        pinv = jac.T @ np.linalg.inv(gram + self.damping * self.damping * eye)
        null = np.eye(jac.shape[1]) - jac.T @ np.linalg.inv(gram + 1e-10 * eye) @ jac
        return pinv, null

    def _step(self, q: np.ndarray, j_pos: np.ndarray, e_pos: np.ndarray, j_axis: np.ndarray | None,
              e_axis: np.ndarray | None) -> np.ndarray:
        """One prioritised, limit-aware DLS step.

        Priority 1 is the TCP position, priority 2 the pad axis inside the position task's null space
        (only once the position error is below ``axis_gate``: during large moves the secondary task would
        drag joints into their limits and trap the primary in a local minimum),
        priority 3 the pull toward ``rest_q`` in what is left. Joints sitting on a limit that the step
        would push further are frozen and the step is recomputed without them; a step that would carry
        other joints past a limit is shortened to end on it.
        """
        n = q.size
        free = np.ones(n, dtype=bool)
        dq = np.zeros(n)
        for _ in range(3):
            k = int(free.sum())
            if k == 0:
                return np.zeros(n)
            jp = j_pos[:, free]
            p1, null = self._pinv_and_null(jp)
            step = p1 @ e_pos
            if j_axis is not None and e_axis is not None and e_pos @ e_pos <= self.axis_gate ** 2:
                ja = j_axis[:, free] @ null
                p2, null2 = self._pinv_and_null(ja)
                step = step + null @ (p2 @ (self.axis_gain * e_axis - j_axis[:, free] @ step))
                null = null @ null2
            if self.rest_q is not None and self.posture_gain > 0.0:
                step = step + null @ (self.posture_gain * (self.rest_q[free] - q[free]))
            dq = np.zeros(n)
            dq[free] = step
            peak = float(np.max(np.abs(dq)))
            if peak > self.max_step:
                dq *= self.max_step / peak
            at_lower = q <= self.lower + 1e-9
            at_upper = q >= self.upper - 1e-9
            blocked = free & ((at_lower & (dq < 0)) | (at_upper & (dq > 0)))
            if not blocked.any():
                break
            free &= ~blocked
        # Joints not yet on a limit are not frozen: the step is shortened so they land on it.
        q_new = q + dq
        over = ((q_new < self.lower) & (dq < 0)) | ((q_new > self.upper) & (dq > 0))
        if over.any():
            room = np.where(dq[over] < 0, self.lower[over] - q[over], self.upper[over] - q[over])
            dq *= max(0.0, min(1.0, float(np.min(room / dq[over]))))
        return dq

    def solve(self, target: np.ndarray, q_seed: np.ndarray, pad_axis: np.ndarray | None = None,
              max_iterations: int | None = None, tolerance: float | None = None) -> IKResult:
        """Joint positions that put the TCP on ``target`` (arm base frame), warm-started at ``q_seed``.

        ``pad_axis`` (unit vector, arm base frame) additionally asks for the pad normal direction.
        Unreachable targets give the best effort found within the iteration budget, inside the joint
        limits, with ``converged=False``.
        """
        target = np.asarray(target, dtype=float)
        axis = None
        if pad_axis is not None:
            axis = np.asarray(pad_axis, dtype=float)
            axis = axis / max(float(np.linalg.norm(axis)), 1e-12)
        tol = self.tolerance if tolerance is None else float(tolerance)
        budget = self.max_iterations if max_iterations is None else int(max_iterations)
        q = self.clamp(q_seed)
        best_q, best_score, best_errs = q.copy(), np.inf, (np.inf, np.inf)
        iterations, stalls, prev_err = 0, 0, np.inf
        for iterations in range(budget + 1):
            j_pos, e_pos, j_axis, e_axis, pos_err, axis_err = self._task(q, target, axis)
            # A position error that stops shrinking while the pad-axis task is on means the secondary task
            # is pinning joints on their limits: drop it for the rest of this call, position first.
            stalls = stalls + 1 if (axis is not None and pos_err > max(tol, 2e-3) and pos_err > 0.95 * prev_err) else 0
            prev_err = pos_err
            if stalls >= 4:
                axis, j_axis, e_axis, stalls = None, None, None, 0
            score = pos_err + self.axis_weight * axis_err
            if score < best_score:
                best_q, best_score, best_errs = q.copy(), score, (pos_err, axis_err)
            if pos_err <= tol and (axis_err <= self.axis_tolerance or iterations >= self.axis_iterations):
                break
            if iterations == budget:
                break
            q = self.clamp(q + self._step(q, j_pos, e_pos, j_axis, e_axis))
        pos_err, axis_err = best_errs
        limited = tuple(int(i) for i in np.flatnonzero((best_q <= self.lower + 1e-6) | (best_q >= self.upper - 1e-6)))
        return IKResult(
            q=best_q,
            error=pos_err,
            iterations=iterations,
            converged=pos_err <= tol,
            axis_error=axis_err,
            limited=limited,
        )

    def solve_world(self, target_world: np.ndarray, base: Pose2, q_seed: np.ndarray,
                    pad_axis_world: np.ndarray | None = None, **kwargs: object) -> IKResult:
        """:meth:`solve` for a world-frame target with the base at ``base``."""
        target = world_to_arm(base, np.asarray(target_world, dtype=float), self.mount)
        axis = None if pad_axis_world is None else direction_world_to_arm(base, pad_axis_world)
        return self.solve(target, q_seed, axis, **kwargs)  # type: ignore[arg-type]


@lru_cache(maxsize=8)
def _nominal_push_posture(target_arm: tuple[float, float, float]) -> tuple[float, ...]:
    solver = ArmIK(max_iterations=400, tolerance=1e-5, axis_iterations=400)
    seed = np.array([0.0, 2.2, -0.8, 0.0, 0.0, 0.0])
    return tuple(float(v) for v in solver.solve(np.array(target_arm), seed, np.array([1.0, 0.0, 0.0])).q)


def nominal_push_posture(geometry: RobotGeometry = ROBOT) -> np.ndarray:
    """Joint positions with the TCP at the nominal pushing point (``push_tcp_forward`` ahead of the base
    centre, ``push_tcp_height`` up, for the robot ``geometry``) and the pad as level as the joint limits
    allow: a good IK seed and the arm's pose while pushing. (A resized robot keeps the pushing point where
    it is relative to the arm mount, so it gets the same posture.)"""
    mx, my, mz = geometry.arm_mount
    return np.array(_nominal_push_posture((geometry.push_tcp_forward - mx, 0.0 - my, geometry.push_tcp_height - mz)))
