"""The planning service the decision behaviours call, and a scripted one for tests.

Decision leaves never call the planner directly: they get a :class:`PlanningService` from
``tree.setup(planning=...)``. Each service method is one stage of the planner, called with the values
of the leaf's ports and a ``cancel`` checker (set when the leaf is halted):

* ``decide`` — hypotheses and the detour-or-interact decision (the whole plan table, for the report);
* ``infer_blockers`` — key blockers of the hypothesis the decision chose (and its reference path);
* ``plan_relocations`` — direct relocation of exactly the given blockers in the given world;
* ``expand_dependencies`` — dependency expansion for the blocker and failure ``plan_relocations`` gave.

The real service (:class:`PlanNamoService`) runs the stages of :mod:`namo_bt.planning.stages`; it keeps
no plan between calls (``plans`` is a record for the report, never read back by a stage).
:class:`ScriptedPlanningService` plays scripted answers for tests.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any, Protocol

CancelChecker = Callable[[], bool]


class PlanningFailed(Exception):
    """The planner found no feasible answer; the message is the reason, ``failure`` the detail (e.g. the
    relocation failure the dependency expansion resumes from; default: the reason)."""

    def __init__(self, reason: str, failure: Any = None):
        super().__init__(reason)
        self.failure = reason if failure is None else failure


@dataclass
class Decision:
    """Outcome of detour-or-interact: ``strategy`` is navigation-only, namo or blocked."""

    strategy: str
    route: list = field(default_factory=list)
    plan: Any = None
    hypothesis: Any = None


@dataclass
class BlockerSet:
    """Key blockers (ids, in the order the reference path meets them) and the reference path they block."""

    blockers: list[str]
    reference: Any = None


@dataclass
class RelocationPlan:
    """Relocations in execution order and the route valid after them."""

    relocations: list
    route: list
    hypothesis: Any = None


class PlanningService(Protocol):
    """What the decision behaviours need from the planner (``world`` = observed poses)."""

    run_inline: bool  # True: calls are fast, run them inside update(); False: in a worker thread

    def decide(self, scene: Any, world: Any, *, cancel: CancelChecker | None = None) -> Decision: ...

    def infer_blockers(self, scene: Any, world: Any, plan: Any, *,
                       cancel: CancelChecker | None = None) -> BlockerSet: ...

    def plan_relocations(self, scene: Any, world: Any, blockers: list[str], reference: Any = None, *,
                         cancel: CancelChecker | None = None) -> RelocationPlan: ...

    def expand_dependencies(self, scene: Any, world: Any, blockers: list[str], failure: Any, *,
                            cancel: CancelChecker | None = None) -> RelocationPlan: ...


@dataclass
class ScriptedPlanningService:
    """Scripted answers, consumed one per call (the last one repeats).

    ``strategies``: strategy per ``decide`` call. ``relocations``: per ``plan_relocations`` call a list
    of relocations or a string (= PlanningFailed reason). ``llm``: the same for ``expand_dependencies``.
    ``calls`` records every call by method name, ``arguments`` the port values each call got.
    """

    strategies: list[str] = field(default_factory=lambda: ["navigation-only"])
    blockers: list[str] = field(default_factory=list)
    relocations: list[Any] = field(default_factory=list)
    llm: list[Any] = field(default_factory=list)
    route: list = field(default_factory=list)
    run_inline: bool = True
    calls: list[str] = field(default_factory=list)
    arguments: list[tuple[str, dict[str, Any]]] = field(default_factory=list)

    def _next(self, items: list, method: str, **args: Any) -> Any:
        n = self.calls.count(method)
        self.calls.append(method)
        self.arguments.append((method, args))
        if not items:
            return None
        return items[min(n, len(items) - 1)]

    def decide(self, scene: Any, world: Any, *, cancel: CancelChecker | None = None) -> Decision:
        strategy = self._next(self.strategies, "decide")
        return Decision(strategy, list(self.route) if strategy == "navigation-only" else [])

    def infer_blockers(self, scene: Any, world: Any, plan: Any, *,
                       cancel: CancelChecker | None = None) -> BlockerSet:
        self._next([], "infer_blockers", plan=plan)
        return BlockerSet(list(self.blockers))

    def _relocation(self, answer: Any) -> RelocationPlan:
        if answer is None or isinstance(answer, str):
            raise PlanningFailed(answer or "no relocation scripted")
        return RelocationPlan(list(answer), list(self.route))

    def plan_relocations(self, scene: Any, world: Any, blockers: list[str], reference: Any = None, *,
                         cancel: CancelChecker | None = None) -> RelocationPlan:
        return self._relocation(self._next(self.relocations, "plan_relocations", blockers=list(blockers),
                                           reference=reference))

    def expand_dependencies(self, scene: Any, world: Any, blockers: list[str], failure: Any, *,
                            cancel: CancelChecker | None = None) -> RelocationPlan:
        return self._relocation(self._next(self.llm, "expand_dependencies", blockers=list(blockers),
                                           failure=failure))


def scene_with_world(scene: Any, world: Any) -> Any:
    """The scene with the observed robot pose as start and the observed object poses (replanning)."""
    if not world:
        return scene
    objects = dict(world.get("objects") or {})
    movable = tuple(dataclasses.replace(m, pose=objects[m.id]) if m.id in objects else m for m in scene.movable)
    robot = scene.robot
    if world.get("robot") is not None:
        robot = dataclasses.replace(robot, start=world["robot"])
    return dataclasses.replace(scene, movable=movable, robot=robot)


def candidate_hypothesis(plan: Any) -> Any:
    """The NAMO hypothesis a decision points the interaction branch to: the selected one when it is a NAMO
    hypothesis, else (nothing feasible) the first NAMO hypothesis that has a reference path and blockers
    (the one dependency expansion is tried on). None when there is none."""
    if plan is None:
        return None
    hyp = plan.selected_hypothesis
    if hyp is not None and hyp.strategy == "namo":
        return hyp
    for h in plan.hypotheses:
        if h.strategy == "namo" and h.reference is not None and h.blockers:
            return h
    return None


@dataclass
class PlanNamoService:
    """The real planning service: the stages of :mod:`namo_bt.planning.stages` on the observed world.

    ``decide`` plans all hypotheses (no dependency expansion) and records the plan table in ``plans``;
    ``plan_relocations`` relocates exactly the blockers it is given; ``expand_dependencies`` resumes the
    failure it is given with the configured ``expander`` (the LLM branch; without one it fails with a
    clear reason). A relocation plan replaces its hypothesis in the recorded table (for the report).
    """

    planner: str = "hybrid-astar"
    seed: int = 0
    expander: Any = None
    run_inline: bool = False
    plans: list[Any] = field(default_factory=list)
    pusher: str = "lcr"          # plan relocations for this pusher's contact modes (namo_bt.pushers)
    prune: bool = True           # skip hypotheses that cannot beat the best plan (off to force one)
    settings: Any = None         # PlanningSettings (relocation, navigation, search passes); None: defaults
    #: the safety margin the last decision relaxed to (None: the scene's); the stages after it plan with it
    relaxed_margin: float | None = None

    # --- hooks for a mission-level service ------------------------------------------------------------
    def _plan(self, scene: Any, world: Any, expander: Any = None, cancel: CancelChecker | None = None,
              relax_cornered: bool = True) -> Any:
        """The plan table (all hypotheses and the selection) for ``scene`` as observed in ``world``
        (``relax_cornered``: see :func:`~namo_bt.planning.namo.plan_namo`)."""
        from namo_bt.planning.namo import plan_namo

        return plan_namo(scene_with_world(scene, world), planner=self.planner, seed=self.seed, expander=expander,
                         pusher=self.pusher, prune=self.prune, cancel=cancel, settings=self.settings,
                         relax_cornered=relax_cornered)

    def starts(self, scene: Any, world: Any) -> Iterator[Any]:
        """The worlds a relocation is planned from, in order, until one works (here: the observed one)."""
        yield world

    def _context(self, world_scene: Any, expander: Any = None, cancel: CancelChecker | None = None) -> Any:
        from namo_bt.planning.stages import planning_context

        return planning_context(world_scene, planner=self.planner, seed=self.seed, pusher=self.pusher,
                                expander=expander, cancel=cancel, settings=self.settings)

    @staticmethod
    def _reasons(plan: Any) -> str:
        return "; ".join(f"{h.label}: {h.reason}" for h in plan.hypotheses if h.strategy == "namo" and not h.feasible) \
            or "no feasible NAMO hypothesis"

    # --- the stages -------------------------------------------------------------------------------------
    def _here(self, scene: Any, world: Any) -> Any:
        """The scene as observed in ``world``, with the margin the last decision planned with."""
        here = scene_with_world(scene, world)
        if self.relaxed_margin is None:
            return here
        return dataclasses.replace(here, planner=dataclasses.replace(here.planner, safety_margin=self.relaxed_margin))

    def decide(self, scene: Any, world: Any, *, cancel: CancelChecker | None = None) -> Decision:
        plan = self._plan(scene, world, cancel=cancel)
        relaxed = getattr(plan, "margin_relaxed_from", None) is not None
        self.relaxed_margin = plan.scene.planner.safety_margin if relaxed else None
        self.plans.append(plan)
        hyp = plan.selected_hypothesis
        if hyp is None:
            return Decision("blocked", [], plan, None)
        return Decision(hyp.strategy, list(hyp.route) if hyp.strategy == "navigation-only" else [], plan, hyp)

    def infer_blockers(self, scene: Any, world: Any, plan: Any, *,
                       cancel: CancelChecker | None = None) -> BlockerSet:
        """Key blockers of :func:`candidate_hypothesis` of ``plan``, recomputed on its reference path in
        ``world`` (with the robot where the decision planned from). Without such a hypothesis (a decision
        that says NAMO although its table has none, e.g. all were pruned), the first reference path of
        the plan (or of ``world`` when there is no plan) that has key blockers."""
        from namo_bt.planning.blockers import reference_paths
        from namo_bt.planning.stages import key_blockers_of

        here = self._here(scene, world)
        if getattr(plan, "scene", None) is not None:
            here = dataclasses.replace(here, robot=dataclasses.replace(here.robot, start=plan.scene.robot.start))
        ctx = self._context(here, cancel=cancel)
        hyp = candidate_hypothesis(plan)
        if hyp is not None and hyp.reference is not None:
            refs = [hyp.reference]
        elif plan is not None:
            refs = list(plan.reference_paths)
        else:
            refs = reference_paths(here, ctx.nav)
        for ref in refs:
            filled = key_blockers_of(here, ref, ctx)
            if filled.key_blockers:
                return BlockerSet(list(filled.key_blockers), filled)
        return BlockerSet([])

    def plan_relocations(self, scene: Any, world: Any, blockers: list[str], reference: Any = None, *,
                         cancel: CancelChecker | None = None) -> RelocationPlan:
        """Relocate exactly ``blockers`` in ``world`` (keeping ``reference``'s corridor clear); the failure
        of the first start tried is raised when no start works."""
        from namo_bt.planning.sequence import RelocationFailure
        from namo_bt.planning.stages import namo_hypothesis, relocate_blockers

        if not blockers:
            raise PlanningFailed("no blockers to relocate")
        first: Any = None
        for start_world in self.starts(scene, world):
            here = self._here(scene, start_world)
            out = relocate_blockers(here, list(blockers), self._context(here, cancel=cancel), reference=reference)
            if not isinstance(out, RelocationFailure):
                return self._accept(namo_hypothesis(here, reference, list(blockers), out))
            first = first or out
        raise PlanningFailed(first.reason, first)

    def expand_dependencies(self, scene: Any, world: Any, blockers: list[str], failure: Any, *,
                            cancel: CancelChecker | None = None) -> RelocationPlan:
        """Expand dependencies for ``failure`` (a RelocationFailure of ``plan_relocations``): its blocker, in
        the world and from the robot pose where the direct relocation stopped, then its remaining blockers."""
        from namo_bt.planning.sequence import RelocationFailure
        from namo_bt.planning.stages import expand_dependencies, namo_hypothesis

        if self.expander is None:
            raise PlanningFailed("no LLM dependency expander configured")
        if not isinstance(failure, RelocationFailure) or failure.world is None:
            raise PlanningFailed(f"nothing to expand: the relocation failure carries no planner state ({failure})")
        out = expand_dependencies(failure, self._context(failure.world, self.expander, cancel))
        if isinstance(out, RelocationFailure):
            raise PlanningFailed(out.reason, out)
        here = self._here(scene, world)
        return self._accept(namo_hypothesis(here, failure.reference, list(failure.blockers), out))

    def _accept(self, hyp: Any) -> RelocationPlan:
        self._record(hyp)
        return RelocationPlan(list(hyp.relocations), list(hyp.route), hyp)

    def _record(self, hyp: Any) -> None:
        """Put the hypothesis a relocation stage planned into the last recorded plan table, in place of the
        decision's hypothesis on the same reference path (else appended), and select it."""
        if not self.plans:
            return
        plan = self.plans[-1]
        hyps = list(plan.hypotheses)
        ref = getattr(hyp.reference, "index", None)
        at = next((i for i, h in enumerate(hyps) if h.strategy == "namo" and h.reference is not None
                   and ref is not None and h.reference.index == ref), None)
        if at is None:
            hyps.append(hyp)
            at = len(hyps) - 1
        else:
            hyp.label = hyps[at].label
            hyps[at] = hyp
        self.plans[-1] = dataclasses.replace(plan, hypotheses=hyps, selected=at)
