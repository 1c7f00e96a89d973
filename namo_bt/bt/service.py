"""The planning service the decision behaviours call, and a scripted one for tests.

Decision leaves never call the planner directly: they get a :class:`PlanningService` from
``tree.setup(planning=...)``. The real service wraps ``namo_bt.planning.namo.plan_namo``
(:class:`PlanNamoService`); :class:`ScriptedPlanningService` plays scripted answers for tests.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol


class PlanningFailed(Exception):
    """The planner found no feasible answer; the message is the reason."""


@dataclass
class Decision:
    """Outcome of detour-or-interact: ``strategy`` is navigation-only, namo or blocked."""

    strategy: str
    route: list = field(default_factory=list)
    plan: Any = None
    hypothesis: Any = None


@dataclass
class RelocationPlan:
    """Relocations in execution order and the route valid after them."""

    relocations: list
    route: list
    hypothesis: Any = None


class PlanningService(Protocol):
    """What the decision behaviours need from the planner (``world`` = observed poses)."""

    run_inline: bool  # True: calls are fast, run them inside update(); False: in a worker thread

    def decide(self, scene: Any, world: Any) -> Decision: ...

    def infer_blockers(self, scene: Any, world: Any, plan: Any) -> list[str]: ...

    def plan_relocations(self, scene: Any, world: Any, blockers: list[str]) -> RelocationPlan: ...

    def expand_dependencies(self, scene: Any, world: Any, blockers: list[str], failure: str) -> RelocationPlan: ...


@dataclass
class ScriptedPlanningService:
    """Scripted answers, consumed one per call (the last one repeats).

    ``strategies``: strategy per ``decide`` call. ``relocations``: per ``plan_relocations`` call a list
    of relocations or a string (= PlanningFailed reason). ``llm``: the same for ``expand_dependencies``.
    ``calls`` records every call by method name.
    """

    strategies: list[str] = field(default_factory=lambda: ["navigation-only"])
    blockers: list[str] = field(default_factory=list)
    relocations: list[Any] = field(default_factory=list)
    llm: list[Any] = field(default_factory=list)
    route: list = field(default_factory=list)
    run_inline: bool = True
    calls: list[str] = field(default_factory=list)

    def _next(self, items: list, method: str) -> Any:
        n = self.calls.count(method)
        self.calls.append(method)
        if not items:
            return None
        return items[min(n, len(items) - 1)]

    def decide(self, scene: Any, world: Any) -> Decision:
        strategy = self._next(self.strategies, "decide")
        return Decision(strategy, list(self.route) if strategy == "navigation-only" else [])

    def infer_blockers(self, scene: Any, world: Any, plan: Any) -> list[str]:
        self.calls.append("infer_blockers")
        return list(self.blockers)

    def _relocation(self, answer: Any) -> RelocationPlan:
        if answer is None or isinstance(answer, str):
            raise PlanningFailed(answer or "no relocation scripted")
        return RelocationPlan(list(answer), list(self.route))

    def plan_relocations(self, scene: Any, world: Any, blockers: list[str]) -> RelocationPlan:
        return self._relocation(self._next(self.relocations, "plan_relocations"))

    def expand_dependencies(self, scene: Any, world: Any, blockers: list[str], failure: str) -> RelocationPlan:
        return self._relocation(self._next(self.llm, "expand_dependencies"))


def scene_with_world(scene: Any, world: Any) -> Any:
    """The scene with the observed robot pose as start and the observed object poses (replanning)."""
    import dataclasses

    if not world:
        return scene
    objects = dict(world.get("objects") or {})
    movable = tuple(dataclasses.replace(m, pose=objects[m.id]) if m.id in objects else m for m in scene.movable)
    robot = scene.robot
    if world.get("robot") is not None:
        robot = dataclasses.replace(robot, start=world["robot"])
    return dataclasses.replace(scene, movable=movable, robot=robot)


@dataclass
class PlanNamoService:
    """The real planning service: ``namo_bt.planning.namo.plan_namo`` on the observed world.

    ``decide`` runs the full planner without dependency expansion and caches the plan; the later
    calls of the same planning round read that plan. ``expand_dependencies`` re-plans with the
    configured ``expander`` (the LLM branch); without one it fails with a clear reason.
    """

    planner: str = "hybrid-astar"
    seed: int = 0
    expander: Any = None
    run_inline: bool = False
    plans: list[Any] = field(default_factory=list)
    pusher: str = "lcr"          # plan relocations for this pusher's contact modes (namo_bt.pushers)
    prune: bool = True           # skip hypotheses that cannot beat the best plan (off to force one)

    def _plan(self, scene: Any, world: Any, expander: Any = None) -> Any:
        from namo_bt.planning.namo import plan_namo

        plan = plan_namo(scene_with_world(scene, world), planner=self.planner, seed=self.seed, expander=expander,
                         pusher=self.pusher, prune=self.prune)
        self.plans.append(plan)
        return plan

    @staticmethod
    def _reasons(plan: Any) -> str:
        return "; ".join(f"{h.label}: {h.reason}" for h in plan.hypotheses if h.strategy == "namo" and not h.feasible) \
            or "no feasible NAMO hypothesis"

    def decide(self, scene: Any, world: Any) -> Decision:
        plan = self._plan(scene, world)
        hyp = plan.selected_hypothesis
        if hyp is None:
            return Decision("blocked", [], plan, None)
        return Decision(hyp.strategy, list(hyp.route) if hyp.strategy == "navigation-only" else [], plan, hyp)

    def infer_blockers(self, scene: Any, world: Any, plan: Any) -> list[str]:
        hyps = sorted((h for h in plan.hypotheses if h.strategy == "namo"), key=lambda h: not h.feasible)
        out: list[str] = []
        for h in hyps:
            out += [b for b in h.blockers if b not in out]
        return out

    def plan_relocations(self, scene: Any, world: Any, blockers: list[str]) -> RelocationPlan:
        plan = self.plans[-1] if self.plans else self._plan(scene, world)
        hyp = plan.selected_hypothesis
        if hyp is None or hyp.strategy != "namo":
            raise PlanningFailed(self._reasons(plan))
        return RelocationPlan(list(hyp.relocations), list(hyp.route), hyp)

    def expand_dependencies(self, scene: Any, world: Any, blockers: list[str], failure: str) -> RelocationPlan:
        if self.expander is None:
            raise PlanningFailed("no LLM dependency expander configured")
        plan = self._plan(scene, world, self.expander)
        hyp = plan.selected_hypothesis
        if hyp is None or hyp.strategy != "namo":
            raise PlanningFailed(self._reasons(plan))
        return RelocationPlan(list(hyp.relocations), list(hyp.route), hyp)
