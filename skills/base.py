"""Base class for long-running robot skills (navigate, approach, contact, push, retreat, ...).

A skill starts a goal on the robot backend in :meth:`SkillBehaviour.start_goal` (non-blocking), then
polls it once per tick in :meth:`SkillBehaviour.poll_goal`; ``update()`` never blocks. When the skill
is preempted (a higher-priority branch, a halted parallel, the executive's preempt/shutdown) py_trees
calls ``terminate(INVALID)``: the base class then cancels the active goal and commands zero velocity
through the injected robot interface. A failed skill also commands zero velocity.

The robot interface is injected with ``tree.setup(robot=...)``; it must provide at least the
:class:`RobotInterface` methods.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import py_trees
from py_trees.common import Status

from namo_bt.bt.ports import PortBinding


@runtime_checkable
class RobotInterface(Protocol):
    """What every skill needs from the robot side for safe halting."""

    def cancel_goal(self, goal: Any) -> None:
        """Cancel a goal started by a skill (no-op when it already finished)."""

    def command_zero_velocity(self) -> None:
        """Command zero base (track) and arm velocity now."""


class SkillSetupError(RuntimeError):
    """The tree was set up without a robot interface."""


class SkillBehaviour(py_trees.behaviour.Behaviour):
    """Long-running skill leaf.

    Subclasses implement :meth:`start_goal` (return a goal handle, never block) and :meth:`poll_goal`
    (return RUNNING / SUCCESS / FAILURE, never block). Ports are read through ``self.ports``.
    RUNNING: the goal is active. SUCCESS: the goal was reached. FAILURE: the goal failed or was
    rejected (``feedback_message`` says why; zero velocity was commanded).
    """

    def __init__(self, name: str, ports: PortBinding):
        super().__init__(name)
        self.ports = ports
        self.robot: RobotInterface | None = None
        self.goal: Any = None
        self.goal_active = False

    # -- subclass hooks -------------------------------------------------------------------------
    def start_goal(self) -> Any:
        """Send the goal to the backend and return its handle (non-blocking)."""
        raise NotImplementedError

    def poll_goal(self, goal: Any) -> Status:
        """Check the goal once (non-blocking)."""
        raise NotImplementedError

    def on_setup(self, **kwargs: Any) -> None:
        """Extra setup for subclasses (e.g. a backend client from ``kwargs``)."""

    # -- py_trees lifecycle -----------------------------------------------------------------------
    def setup(self, **kwargs: Any) -> None:
        robot = kwargs.get("robot")
        if robot is None or not isinstance(robot, RobotInterface):
            raise SkillSetupError(f"skill {self.name} needs tree.setup(robot=<RobotInterface>)")
        self.robot = robot
        self.on_setup(**kwargs)

    def initialise(self) -> None:
        self.goal = None
        self.goal_active = False
        self.goal = self.start_goal()
        self.goal_active = True

    def update(self) -> Status:
        status = self.poll_goal(self.goal)
        if status != Status.RUNNING:
            self.goal_active = False
        return status

    def terminate(self, new_status: Status) -> None:
        if self.robot is None:
            return
        if new_status == Status.INVALID and self.goal_active:
            self.goal_active = False
            try:
                self.robot.cancel_goal(self.goal)
            finally:
                self.robot.command_zero_velocity()
            self.feedback_message = "preempted: goal cancelled, zero velocity commanded"
        elif new_status == Status.FAILURE:
            self.goal_active = False
            self.robot.command_zero_velocity()
