"""The whole-body controller interface: one control step from robot state and TCP target to commands.

Both the analytic controller (damped least-squares IK + base tracking) and the learned recurrent policy
implement :class:`WholeBodyController`, so skills and benchmarks can swap them with ``--controller``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from namo_bt.geometry import Pose2


@dataclass
class ControlInput:
    """What a controller sees each control period (world frame unless stated)."""

    base: Pose2                                   # base pose on the ground
    base_twist: tuple[float, float]               # (v forward m/s, omega rad/s)
    track_speeds: tuple[float, float]             # measured (left, right) m/s
    arm_q: np.ndarray                             # (6,) joint positions (rad)
    arm_qd: np.ndarray                            # (6,) joint velocities (rad/s)
    tcp: np.ndarray                               # (3,) measured TCP position
    tcp_target: np.ndarray                        # (3,) reference TCP position
    tcp_target_vel: np.ndarray                    # (3,) reference TCP velocity
    preview: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (K, 3) future TCP targets
    occupancy: np.ndarray | None = None           # local occupancy grid around the base (robot frame)
    dt: float = 0.02                              # control period (s)


@dataclass
class ControlOutput:
    """Commands for one control period."""

    v_left: float                                 # left track speed (m/s)
    v_right: float                                # right track speed (m/s)
    arm_q_target: np.ndarray                      # (6,) joint position targets (rad)
    tcp_goal: np.ndarray | None = None            # the (corrected) TCP target the IK was solved for


class WholeBodyController(Protocol):
    """Tracks a moving TCP target with the tracked base and the arm."""

    def reset(self) -> None:
        """Forget internal state (recurrent memory, integrators) before a new push."""

    def compute(self, inp: ControlInput) -> ControlOutput:
        """One control step; must be fast (well under the control period) and never block."""
