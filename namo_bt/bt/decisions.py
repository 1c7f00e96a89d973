"""Decision behaviours: detour-or-interact, infer blockers, plan relocation, LLM fallback.

Each calls the :class:`~namo_bt.bt.service.PlanningService` given to ``tree.setup(planning=...)``.
Planning can take seconds, so unless the service says ``run_inline`` the call runs in a worker
thread and the behaviour stays RUNNING until it returns: ``update()`` never blocks. A halted
decision cancels its pending call: the searches stop at their next cancel poll and the result is dropped.
"""

from __future__ import annotations

import concurrent.futures
from collections.abc import Callable
from typing import Any

import py_trees
from py_trees.common import Status

from namo_bt.bt.failure import ErrorCode
from namo_bt.bt.ports import PortBinding
from namo_bt.bt.registry import Factory, NodeType
from namo_bt.bt.safety import guarded
from namo_bt.bt.service import CancelChecker, PlanningFailed
from namo_bt.planning.cancel import CancelFlag

_POOL: concurrent.futures.ThreadPoolExecutor | None = None


def _pool() -> concurrent.futures.ThreadPoolExecutor:
    global _POOL
    if _POOL is None:
        _POOL = concurrent.futures.ThreadPoolExecutor(max_workers=1, thread_name_prefix="namo-bt-planning")
    return _POOL


class PlanningSetupError(RuntimeError):
    """The tree was set up without a planning service."""


class PlannerCall(py_trees.behaviour.Behaviour):
    """Base for decisions: ``request()`` reads the ports (in the tick) and returns the job, a function of
    a cancel checker that runs the service's stage (inline or in the worker); ``apply(result)`` writes
    outputs and returns the final status. PlanningFailed → FAILURE with the reason (``on_failure``).

    Halting the leaf (``terminate`` while its job runs) sets the job's cancel flag: the planner's searches
    poll it and stop within a few milliseconds of CPU (:mod:`namo_bt.planning.cancel`); the result of an
    abandoned job is dropped."""

    def __init__(self, name: str, ports: PortBinding):
        super().__init__(name)
        self.ports = ports
        self.service: Any = None
        self.future: concurrent.futures.Future | None = None
        self.cancel_flag = CancelFlag()
        self._job: Callable[[CancelChecker], Any] | None = None

    def setup(self, **kwargs: Any) -> None:
        self.service = kwargs.get("planning")
        if self.service is None:
            raise PlanningSetupError(f"decision {self.name} needs tree.setup(planning=<PlanningService>)")

    def request(self) -> Callable[[CancelChecker], Any]:
        raise NotImplementedError

    def apply(self, result: Any) -> Status:
        raise NotImplementedError

    def on_failure(self, failure: PlanningFailed) -> None:
        """Hook: record why planning failed."""

    def initialise(self) -> None:
        self.future = None
        self.cancel_flag = CancelFlag()
        self._job = self.request()
        if not getattr(self.service, "run_inline", False):
            self.future = _pool().submit(self._job, self.cancel_flag)

    def _finish(self, compute: Callable[[], Any]) -> Status:
        try:
            result = compute()
        except PlanningFailed as exc:
            self.feedback_message = str(exc)
            self.error_code = ErrorCode.PLANNING
            self.on_failure(exc)
            return Status.FAILURE
        return self.apply(result)

    def update(self) -> Status:
        if self.future is None:
            job, flag = self._job, self.cancel_flag
            assert job is not None
            return self._finish(lambda: job(flag))
        if not self.future.done():
            self.feedback_message = "planning..."
            return Status.RUNNING
        future, self.future = self.future, None
        return self._finish(future.result)

    def terminate(self, new_status: Status) -> None:
        if self.future is not None:
            self.cancel_flag.set()        # a running search stops at its next poll
            self.future.cancel()          # a queued one never starts
            self.future = None


class DecideDetourOrInteract(PlannerCall):
    """Compare navigation-only with interaction (Eq. 1-3).

    Blackboard in: ``scene``, ``world``. Out: ``plan``, ``strategy`` (navigation-only | namo |
    blocked), ``hypothesis``, ``route`` (the detour, for navigation-only).
    SUCCESS: a strategy was decided. FAILURE: the planner failed outright. RUNNING: planning.
    """

    def request(self) -> Callable[[CancelChecker], Any]:
        scene, world = self.ports.get("scene"), self.ports.get("world")
        return lambda cancel: self.service.decide(scene, world, cancel=cancel)

    def apply(self, decision: Any) -> Status:
        self.ports.set("plan", decision.plan)
        self.ports.set("strategy", decision.strategy)
        self.ports.set("hypothesis", decision.hypothesis)
        self.ports.set("route", list(decision.route))
        self.feedback_message = decision.strategy
        return Status.SUCCESS


class IsStrategy(py_trees.behaviour.Behaviour):
    """Condition. Blackboard in: ``strategy``. SUCCESS when it equals the ``expected`` port, else FAILURE."""

    def __init__(self, name: str, ports: PortBinding):
        super().__init__(name)
        self.ports = ports

    def update(self) -> Status:
        return Status.SUCCESS if self.ports.get("strategy") == self.ports.get("expected") else Status.FAILURE


class InferBlockers(PlannerCall):
    """Key blockers of the decided hypothesis on its reference path (Eq. 4-5).

    Blackboard in: ``scene``, ``world``, ``plan``. Out: ``blockers`` (object ids, in the order the path
    meets them), ``reference`` (the reference path; its corridor is kept clear by the relocations).
    SUCCESS: at least one blocker. FAILURE: none found (interaction cannot help). RUNNING: planning.
    """

    def request(self) -> Callable[[CancelChecker], Any]:
        scene, world, plan = self.ports.get("scene"), self.ports.get("world"), self.ports.get("plan")
        return lambda cancel: self.service.infer_blockers(scene, world, plan, cancel=cancel)

    def apply(self, found: Any) -> Status:
        blockers = list(found.blockers)
        self.ports.set("blockers", blockers)
        self.ports.set("reference", found.reference)
        self.feedback_message = ", ".join(blockers) or "no blockers"
        return Status.SUCCESS if blockers else Status.FAILURE


class PlanRelocation(PlannerCall):
    """Direct relocation planning for exactly the given blockers (Eq. 6-9), no LLM.

    Blackboard in: ``scene``, ``world``, ``blockers``, ``reference`` (whose corridor the boxes keep
    clear). Out: ``relocations`` (execution order), ``route``, ``hypothesis``; on failure ``failure``
    (the relocation failure: its text is the reason; the LLM branch resumes from it).
    SUCCESS: a feasible relocation plan. FAILURE: none. RUNNING: planning.
    """

    def request(self) -> Callable[[CancelChecker], Any]:
        scene, world = self.ports.get("scene"), self.ports.get("world")
        blockers, reference = list(self.ports.get("blockers", None) or []), self.ports.get("reference", None)
        return lambda cancel: self.service.plan_relocations(scene, world, blockers, reference, cancel=cancel)

    def apply(self, plan: Any) -> Status:
        self.ports.set("relocations", list(plan.relocations))
        self.ports.set("route", list(plan.route))
        self.ports.set("hypothesis", plan.hypothesis)
        self.feedback_message = f"{len(plan.relocations)} relocation(s)"
        return Status.SUCCESS

    def on_failure(self, failure: PlanningFailed) -> None:
        self.ports.set("failure", failure.failure)


class ExpandDependenciesLLM(PlanRelocation):
    """LLM fallback (Eq. 10): only reached when direct relocation failed; the proposal of auxiliary
    obstacles and order is verified by the planner inside the service.

    Blackboard in: ``scene``, ``world``, ``blockers``, ``failure`` (what PlanRelocation wrote: the
    expansion resumes from its blocker, world and robot pose). Out: ``relocations``, ``route``,
    ``hypothesis``; ``llm_calls`` incremented per call. SUCCESS: a verified plan. FAILURE: rejected
    or no proposal. RUNNING: waiting for the LLM/planner.
    """

    def initialise(self) -> None:
        self.ports.set("llm_calls", int(self.ports.get("llm_calls", 0) or 0) + 1)
        super().initialise()

    def request(self) -> Callable[[CancelChecker], Any]:
        scene, world = self.ports.get("scene"), self.ports.get("world")
        blockers, failure = list(self.ports.get("blockers", None) or []), self.ports.get("failure", None)
        return lambda cancel: self.service.expand_dependencies(scene, world, blockers, failure, cancel=cancel)

    def on_failure(self, failure: PlanningFailed) -> None:
        """The LLM branch has no further fallback; the reason stays in feedback_message."""


_CLASSES: dict[str, type] = {
    "DecideDetourOrInteract": DecideDetourOrInteract,
    "IsStrategy": IsStrategy,
    "InferBlockers": InferBlockers,
    "PlanRelocation": PlanRelocation,
    "ExpandDependenciesLLM": ExpandDependenciesLLM,
}


def factory_for(node_id: str) -> Factory:
    cls = guarded(_CLASSES[node_id])

    def build(node_type: NodeType, name: str, ports: PortBinding, children: list) -> py_trees.behaviour.Behaviour:
        return cls(name, ports)

    return build
