"""``ObserveWorld`` leaf: read the robot and box poses from the backend and write the ``world`` key.

NOTE (mission engineer, 06:01 UTC): this file was accidentally overwritten by the mission engineer
(issue 9) and is a reconstruction from ``skills/robot.py``'s use of :class:`ObserveWorldSkill`; the
skills engineer should check it against their original.

SUCCESS once ``world`` = ``{"robot": Pose2, "objects": {id: Pose2}}`` is written (the newest observation
of the robot link, a lock-step backend is stepped once if nothing was observed yet); FAILURE when the
backend cannot be read.
"""

from __future__ import annotations

from typing import Any

import py_trees
from py_trees.common import Status

from namo_bt.bt.ports import PortBinding
from namo_bt.transport.client import BackendError


class ObserveWorldSkill(py_trees.behaviour.Behaviour):
    """Observe robot and object poses once (instant)."""

    def __init__(self, name: str, ports: PortBinding):
        super().__init__(name)
        self.ports = ports
        self.robot: Any = None

    def setup(self, **kwargs: Any) -> None:
        robot = kwargs.get("robot")
        if robot is None or not hasattr(robot, "sense"):
            raise TypeError(f"skill {self.name} needs a BackendLink as the robot")
        self.robot = robot

    def update(self) -> Status:
        try:
            obs = self.robot.sense()
        except BackendError as exc:
            self.feedback_message = f"cannot observe the world: {exc}"
            return Status.FAILURE
        self.ports.set("world", {"robot": obs.base, "objects": dict(obs.boxes)})
        self.feedback_message = f"{len(obs.boxes)} object(s)"
        return Status.SUCCESS
