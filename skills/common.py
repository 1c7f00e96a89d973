"""Shared machinery of the real robot skill leaves: the per-tick goal, the pushing context, the controller.

A skill leaf's goal is a :class:`PhaseGoal`: it holds one phase of the pushing modules
(:mod:`namo_bt.skills.push_phases`, :mod:`namo_bt.skills.push_phase`) or a path follower and, on each
``poll``, feeds the newest observation to it and sends the command it returns for one control period (a
lock-step ``step`` or a real-time command), so ``update()`` never blocks. The leaves of one relocation
(Approach, MakeContact, SwitchContact, PushWithSwitching, Retreat) share a :class:`SkillContext` (a
:class:`~namo_bt.skills.push_task.PushTask` and the contact mode) through their ``context`` port, the
``push_context`` blackboard key, so the controller state and the switch count carry over from leaf to
leaf; a finished contact switch hands its tracker and the box pose where the next face segment begins to
the push that follows (:class:`SwitchHandover`).

Set-up: ``tree.setup(robot=BackendLink(client, scene), controller="analytic"|"learned",
push_config=PushConfig(...))``; ``controller`` and ``push_config`` are optional. The scene may instead come
from the ``scene`` blackboard key.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any, Protocol

from namo_bt.skills.base import SkillBehaviour
from namo_bt.skills.link import Observation
from namo_bt.skills.push_config import PushConfig
from namo_bt.skills.push_task import PhaseTick, PushTask
from namo_bt.skills.push_tracker import PusherTracker
from py_trees.common import Status

from namo_bt.bt.failure import ErrorCode
from namo_bt.contact import ContactMode
from namo_bt.control.factory import make_controller
from namo_bt.control.interface import WholeBodyController
from namo_bt.geometry import Pose2
from namo_bt.scene import Scene
from namo_bt.transport.client import BackendError
from namo_bt.transport.messages import Command


class Phase(Protocol):
    def tick(self, obs: Observation) -> PhaseTick: ...


@dataclass
class PhaseGoal:
    """A running skill goal: one phase driven tick by tick; ``cancel`` stops it (zero command follows)."""

    node: str
    phase: Phase
    cancelled: bool = False
    last: PhaseTick | None = None

    def cancel(self) -> None:
        self.cancelled = True
        cancel = getattr(self.phase, "cancel", None)
        if callable(cancel):
            cancel()


@dataclass
class SkillContext:
    """Pushing state shared by the leaves of the current relocation: the value of their ``context`` port
    (blackboard key ``push_context``), so the tree, not the robot link, carries it from leaf to leaf."""

    task: PushTask
    mode: ContactMode | None = None
    history: list[str] = field(default_factory=list)
    #: handed from a finished contact switch to the push of the next segment: the tracker that made the
    #: contact (its controller state and lag integral carry on) and the box pose where the segment began
    handover: SwitchHandover | None = None

    def to_json(self) -> dict[str, Any]:
        """A short view for the tree log and viewers (the task itself holds controllers and the scene)."""
        return {"box": self.task.box_id, "mode": str(self.mode) if self.mode is not None else None,
                "switches": int(getattr(self.task, "switches", 0))}


@dataclass(frozen=True)
class SwitchHandover:
    """What a contact switch hands to the push that follows it."""

    tracker: PusherTracker
    segment_start: Pose2 | None


class RobotSkill(SkillBehaviour):
    """Base of the real skill leaves: a phase per activation, one command per tick."""

    def on_setup(self, **kwargs: Any) -> None:
        robot = self.robot
        if not hasattr(robot, "exchange") or not hasattr(robot, "sense"):
            raise TypeError(f"skill {self.name} needs a BackendLink as the robot (got {type(robot).__name__})")
        self.controller_spec = kwargs.get("controller") or getattr(robot, "controller_name", None) or "analytic"
        self.push_config: PushConfig = kwargs.get("push_config") or getattr(robot, "push_config", None) \
            or PushConfig()

    # -- shared context --------------------------------------------------------------------------
    def scene(self) -> Scene:
        scene = getattr(self.robot, "scene", None)     # the link carries it: leaves read no undeclared key
        if scene is None:
            raise BackendError(f"{self.name}: no scene (the robot link needs one: BackendLink(client, scene))")
        return scene

    def make_controller(self) -> WholeBodyController:
        spec = self.controller_spec
        return make_controller(spec) if isinstance(spec, str) else spec

    def context(self, box_id: str) -> SkillContext:
        """The pushing context of ``box_id`` from the ``context`` port (the ``push_context`` key): created
        on first use, replaced when the box changes, and written back to the port then."""
        ctx: SkillContext | None = self.ports.get("context", None)
        if ctx is None or ctx.task.box_id != box_id:
            config = replace(self.push_config, control_dt=float(getattr(self.robot, "control_period", 0.02)))
            task = PushTask(self.scene(), box_id, self.make_controller(), config)
            ctx = SkillContext(task)
            self.ports.set("context", ctx)
        return ctx

    def observation(self) -> Observation:
        return self.robot.last or self.robot.sense()  # type: ignore[union-attr]

    # -- SkillBehaviour hooks --------------------------------------------------------------------
    def make_phase(self, obs: Observation) -> Phase:
        raise NotImplementedError

    def on_success(self, goal: PhaseGoal) -> None:
        """Write output ports (subclasses)."""

    def on_running(self, goal: PhaseGoal) -> None:
        """Called after every RUNNING tick (subclasses: e.g. publish a mode changed on the way)."""

    def start_goal(self) -> PhaseGoal:
        return PhaseGoal(self.name, self.make_phase(self.observation()))

    def poll_goal(self, goal: PhaseGoal) -> Status:
        if goal.cancelled:
            return Status.FAILURE
        try:
            obs = self.observation()
            out = goal.phase.tick(obs)
            goal.last = out
            command = out.command if out.status == Status.RUNNING else Command(0.0, 0.0, out.command.arm)
            self.robot.exchange(command)  # type: ignore[union-attr]
        except BackendError as exc:       # the robot link failed (lost, stale odometry): say so, then fail
            self.feedback_message = f"backend: {exc}"
            self.error_code = ErrorCode.BACKEND
            return Status.FAILURE
        self.feedback_message = out.reason
        if out.status == Status.SUCCESS:
            self.on_success(goal)
        elif out.status == Status.RUNNING:
            self.on_running(goal)
        return out.status
