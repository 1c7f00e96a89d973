"""Shared helpers for the tree tests: a manual clock and a scripted mission runner."""

from __future__ import annotations

from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Any

from namo_bt.skills.scripted import LeafScript, RecordingRobot

from namo_bt.bt.executive import Executive, Outcome
from namo_bt.bt.loader import LoadedTree, load_tree
from namo_bt.bt.service import ScriptedPlanningService
from namo_bt.bt.substitution import Rule, Substitution
from namo_bt.contact import ContactMode
from namo_bt.geometry import Pose2
from namo_bt.nodes import default_registry


@dataclass
class ManualClock:
    """Time that only moves when the executive sleeps between ticks."""

    now: float = 0.0

    def __call__(self) -> float:
        return self.now

    def sleep(self, dt: float) -> None:
        self.now += dt


def relocation(obstacle: str) -> Any:
    """A relocation planned in two face segments (back, then left): one contact switch between them."""
    path = [Pose2(1.0, 1.0, 0.0), Pose2(1.5, 1.0, 0.0), Pose2(1.5, 0.5, 0.0)]
    return SimpleNamespace(obstacle=obstacle, modes=[ContactMode("back", "C"), ContactMode("left", "L")],
                           push_path=path, target=path[-1], approach_pose=None)


#: every skill leaf scripted, whatever implementation is the registry default
ALL_SKILLS_SCRIPTED = Substitution([Rule(impl="scripted", category="skill", origin="tests: all skills")])


@dataclass
class Mission:
    tree: LoadedTree
    executive: Executive
    robot: RecordingRobot
    planning: ScriptedPlanningService
    clock: ManualClock
    hooks: list = field(default_factory=list)

    @property
    def visited(self) -> list[str]:
        return self.tree.guard.activations

    def run(self, max_ticks: int = 200) -> Outcome:
        return self.executive.run(max_ticks=max_ticks)


def mission(planning: ScriptedPlanningService, script: dict[str, list[str]] | None = None,
            substitution: Substitution | None = None, hooks: list | None = None, tree: str = "mission") -> Mission:
    # specific rules first so they win over the catch-all
    subst = substitution.extend(ALL_SKILLS_SCRIPTED) if substitution else ALL_SKILLS_SCRIPTED
    loaded = load_tree(tree, default_registry(), substitution=subst)
    robot = RecordingRobot()
    clock = ManualClock()
    # the decisions' `scene` input must be set (an unset required input fails the leaf); the scripted
    # planning service does not look at it
    ex = Executive(loaded, robot=robot, planning=planning, script=LeafScript(script or {}), clock=clock,
                   sleep=clock.sleep, period_s=0.05, hooks=hooks, blackboard={"scene": None})
    return Mission(loaded, ex, robot, planning, clock)
