"""Instant and scripted leaves for tests and substitution, and a recording robot interface.

* :class:`ScriptedSkill` — the default implementation of every skill node type until the real
  robot skills are registered. It is a real :class:`~namo_bt.skills.base.SkillBehaviour` (goal,
  cancel, zero velocity on preemption) whose goal outcome is played from a :class:`LeafScript`
  given to ``tree.setup(script=...)``: per node name (or node type id), one outcome string per
  activation, one letter per tick — ``S`` success, ``F`` failure, ``R`` running, ``E`` raise.
  No script entry (or an exhausted one) means instant success.
* generic implementations ``instant`` (SUCCESS), ``failure`` (FAILURE) and ``scripted`` usable for
  any leaf through substitution.
* :class:`RecordingRobot` — a robot interface that records cancel / zero-velocity commands.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import py_trees
from namo_bt.skills.base import SkillBehaviour
from py_trees.common import Status

from namo_bt.bt.ports import PortBinding
from namo_bt.bt.registry import NodeType, Registry
from namo_bt.bt.safety import guarded

_LETTERS = {"S": Status.SUCCESS, "F": Status.FAILURE, "R": Status.RUNNING}


class ScriptError(RuntimeError):
    """Raised by a scripted leaf whose script says ``E`` (tests of the safety guard)."""


@dataclass
class LeafScript:
    """Outcome strings per node name or type id, consumed one per activation."""

    outcomes: dict[str, list[str]] = field(default_factory=dict)
    used: dict[str, int] = field(default_factory=dict)

    def next_outcome(self, name: str, node_id: str) -> str:
        key = name if name in self.outcomes else node_id
        queue = self.outcomes.get(key, [])
        i = self.used.get(key, 0)
        self.used[key] = i + 1
        return queue[i] if i < len(queue) else "S"


@dataclass
class ScriptedGoal:
    """A goal of a scripted skill: the outcome letters and how far they were played."""

    node: str
    outcome: str
    step: int = 0
    cancelled: bool = False


@dataclass
class RecordingRobot:
    """Robot interface that records safety commands; ``world`` is what ObserveWorld reports."""

    world: dict[str, Any] = field(default_factory=lambda: {"robot": None, "objects": {}})
    calls: list[tuple[str, str]] = field(default_factory=list)

    def cancel_goal(self, goal: Any) -> None:
        if isinstance(goal, ScriptedGoal):
            goal.cancelled = True
        self.calls.append(("cancel_goal", getattr(goal, "node", str(goal))))

    def command_zero_velocity(self) -> None:
        self.calls.append(("zero_velocity", ""))

    def observe(self) -> dict[str, Any]:
        return self.world


def _first_mode(ports: PortBinding) -> Any:
    modes = getattr(ports.get("relocation", None), "modes", None) or [None]
    return modes[0]


def _last_mode(ports: PortBinding) -> Any:
    """The mode the pusher ends on: the segment's planned one, else the relocation's last."""
    segment = ports.get("segment", None) if "segment" in ports.values else None
    if getattr(segment, "mode", None) is not None:
        return segment.mode
    modes = getattr(ports.get("relocation", None), "modes", None) or [None]
    return modes[-1]


#: outputs a scripted skill writes on success, so downstream ports see plausible values
EFFECTS: dict[str, Callable[[PortBinding, Any], None]] = {
    "ObserveWorld": lambda p, robot: p.set("world", robot.observe() if hasattr(robot, "observe") else {}),
    "MakeContact": lambda p, robot: p.set("contact_mode", _first_mode(p)),
    "PushWithSwitching": lambda p, robot: p.set("contact_mode", _last_mode(p)),
    "SwitchContact": lambda p, robot: p.set("contact_mode", _last_mode(p)),
    "Retreat": lambda p, robot: p.set("contact_mode", None),
}


class ScriptedSkill(SkillBehaviour):
    """Skill leaf whose outcome comes from the :class:`LeafScript` (default: instant SUCCESS).

    Blackboard: the node type's ports (outputs written on SUCCESS, see ``EFFECTS``).
    SUCCESS/FAILURE/RUNNING: as scripted. Preemption cancels the scripted goal and commands zero
    velocity like every :class:`SkillBehaviour`.
    """

    def __init__(self, name: str, ports: PortBinding, node_id: str):
        super().__init__(name, ports)
        self.node_id = node_id
        self.script = LeafScript()

    @staticmethod
    def factory(node_type: NodeType, name: str, ports: PortBinding, children: list) -> ScriptedSkill:
        return guarded(ScriptedSkill)(name, ports, node_type.id)

    def on_setup(self, **kwargs: Any) -> None:
        self.script = kwargs.get("script") or LeafScript()

    def start_goal(self) -> ScriptedGoal:
        return ScriptedGoal(self.name, self.script.next_outcome(self.name, self.node_id))

    def poll_goal(self, goal: ScriptedGoal) -> Status:
        letter = goal.outcome[min(goal.step, len(goal.outcome) - 1)] if goal.outcome else "S"
        goal.step += 1
        if letter == "E":
            raise ScriptError(f"scripted exception in {self.name}")
        status = _LETTERS.get(letter, Status.SUCCESS)
        if status == Status.SUCCESS:
            if self.node_id in EFFECTS:
                EFFECTS[self.node_id](self.ports, self.robot)
            apply = getattr(self.robot, "apply_scripted", None)    # a dry-run world moves as the skill would
            if apply is not None:
                apply(self.node_id, self.ports)
        return status


class FixedLeaf(py_trees.behaviour.Behaviour):
    """Leaf that always returns the same status (generic ``instant`` / ``failure``)."""

    def __init__(self, name: str, status: Status):
        super().__init__(name)
        self.fixed = status

    def update(self) -> Status:
        return self.fixed


def register(registry: Registry) -> None:
    """Generic implementations usable for any leaf via substitution."""
    registry.add_generic("instant", lambda t, name, ports, children: guarded(FixedLeaf)(name, Status.SUCCESS))
    registry.add_generic("failure", lambda t, name, ports, children: guarded(FixedLeaf)(name, Status.FAILURE))
    registry.add_generic("scripted", ScriptedSkill.factory)
