"""Each decision leaf of the mission tree runs its own planning stage with its ports' values (real planner).

Swapping one stage changes what the next leaves plan: another blocker set from InferBlockers is what
PlanRelocation relocates, a decision forced to NAMO is executed as NAMO, and the LLM branch gets the
failure PlanRelocation wrote. A halted planning leaf stops its search (worker thread CPU after the halt).
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from typing import Any

import py_trees
from namo_bt.skills.scripted import LeafScript, RecordingRobot

from namo_bt.bt.executive import Executive
from namo_bt.bt.loader import load_tree
from namo_bt.bt.service import BlockerSet, Decision, PlanNamoService
from namo_bt.bt.substitution import Rule, Substitution
from namo_bt.llm.reasoner import ReasonerReply
from namo_bt.nodes import default_registry
from namo_bt.planning.cancel import PlanningCancelled
from namo_bt.planning.dependencies import DependencyExpander
from namo_bt.planning.sequence import RelocationFailure
from namo_bt.scene import load_scene, parse_scene

#: mission-tiny's L corridor (the box 'door' blocks its corner) with a second way round on the west, a
#: bystander box o2 in the top-left corner, off every route, and o3 wedged into the bottom-left corner
#: (it cannot be pushed anywhere). ``w_man`` decides whether pushing the door beats the detour.
SCENE = """
name: tiny-two-ways
bounds: [0.0, 0.0, 6.5, 6.0]
planner: {{w_man: {w_man}}}
robot: {{footprint: [0.9, 0.6], start: [1.0, 1.8, 0], goal: [3.8, 5.0, 90]}}
fixed:
  - {{id: wall_below, center: [3.25, 0.5], size: [6.5, 1.0], yaw: 0}}
  - {{id: block_left, center: [2.3, 3.6], size: [1.4, 2.0], yaw: 0}}
  - {{id: block_right, center: [5.55, 4.3], size: [1.9, 3.4], yaw: 0}}
  - {{id: niche_end, center: [6.25, 1.8], size: [0.5, 1.6], yaw: 0}}
movable:
  - {{id: door, center: [3.8, 1.8], size: [0.6, 0.8, 0.5], yaw: 0}}
  - {{id: o2, center: [0.5, 5.4], size: [0.4, 0.5, 0.4], yaw: 0}}
  - {{id: o3, center: [0.25, 1.25], size: [0.4, 0.4, 0.4], yaw: 0}}
"""
INTERACT = ["ObserveWorld", "DecideDetourOrInteract", "IsNavigationOnly", "InferBlockers", "PlanRelocation"]
RELOCATE = ["Approach", "MakeContact", "OnSegmentFace", "Push", "Retreat"]     # one face segment per push


def scene(w_man: float = 1.0):
    return parse_scene(SCENE.format(w_man=w_man))


def executive(sc, service, **kw) -> Executive:
    tree = load_tree("mission", default_registry(), substitution=Substitution([Rule(impl="scripted", category="skill")]))
    world = {"robot": sc.robot.start, "objects": {m.id: m.pose for m in sc.movable}}
    return Executive(tree, robot=RecordingRobot(world=world), planning=service, script=LeafScript(), period_s=0.01,
                     blackboard={"scene": sc, "goal": sc.robot.goal}, **kw)


@dataclass
class ScriptedBlockers(PlanNamoService):
    """The real service with InferBlockers' stage replaced by a fixed answer."""

    answer: list[str] = field(default_factory=list)
    relocation_calls: list[list[str]] = field(default_factory=list)

    def infer_blockers(self, scene: Any, world: Any, plan: Any, **kw: Any) -> BlockerSet:
        return BlockerSet(list(self.answer))

    def plan_relocations(self, scene: Any, world: Any, blockers: list[str], reference: Any = None, **kw: Any):
        self.relocation_calls.append(list(blockers))
        return super().plan_relocations(scene, world, blockers, reference, **kw)


def test_scripted_infer_blockers_makes_plan_relocation_plan_exactly_those():
    sc = scene(w_man=0.2)                 # pushing the door is cheaper than the detour
    service = ScriptedBlockers(answer=["o2"])
    ex = executive(sc, service)
    out = ex.run(max_ticks=5000)
    assert out.status == "SUCCESS", out.reason
    bb = py_trees.blackboard.Blackboard
    decided = bb.get("plan")                                            # DecideDetourOrInteract's table
    assert decided.selected_hypothesis.blockers == ["door"]             # what the decision chose ...
    assert service.relocation_calls == [["o2"]]                         # ... is not what was relocated
    assert service.plans[0].selected_hypothesis.relocations[0].obstacle == "o2"   # the report's record
    assert [r.obstacle for r in bb.get("relocations")] == ["o2"]
    assert bb.get("relocation").obstacle == "o2"
    assert ex.tree.guard.activations == INTERACT + ["WorldConsistent", "ExecuteNavigationOnly"] + RELOCATE + [
        "NavigateToGoal"]
    # the route after moving o2 only goes round the west (the door still closes the corner)
    assert max(p.y for p in bb.get("route")) > 4.6 and min(p.x for p in bb.get("route")) < 1.6


@dataclass
class ForcedNamo(PlanNamoService):
    """The real service whose decision stage says NAMO whatever the plan table selected."""

    def decide(self, scene: Any, world: Any, **kw: Any) -> Decision:
        real = super().decide(scene, world, **kw)
        return Decision("namo", [], real.plan, None)


def test_scripted_decision_forcing_namo_is_executed_as_namo():
    sc = scene()
    service = ForcedNamo()
    ex = executive(sc, service)
    out = ex.run(max_ticks=5000)
    assert out.status == "SUCCESS", out.reason
    table = service.plans[0]
    assert table.hypotheses[0].strategy == "navigation-only" and table.hypotheses[0].feasible
    assert table.hypotheses[0].J_total < min(h.J_total or float("inf") for h in table.hypotheses[1:])
    bb = py_trees.blackboard.Blackboard
    assert bb.get("strategy") == "namo"
    assert bb.get("blockers") == ["door"]
    assert [r.obstacle for r in bb.get("relocations")] == ["door"]
    assert bb.get("hypothesis").strategy == "namo" and bb.get("hypothesis").feasible
    assert ex.tree.guard.activations == INTERACT + ["WorldConsistent", "ExecuteNavigationOnly"] + RELOCATE + [
        "NavigateToGoal"]


class RecordingReasoner:
    """A dependency reasoner that records the failure context it is given and proposes nothing."""

    name = "recording"

    def __init__(self) -> None:
        self.contexts: list = []

    def propose(self, context):
        self.contexts.append(context)
        return ReasonerReply()


@dataclass
class RecordingExpansion(ScriptedBlockers):
    failures: list = field(default_factory=list)
    finished: int = 0

    def expand_dependencies(self, scene: Any, world: Any, blockers: list[str], failure: Any, **kw: Any):
        self.failures.append(failure)
        try:
            return super().expand_dependencies(scene, world, blockers, failure, **kw)
        finally:
            self.finished += 1


def test_llm_branch_gets_the_failure_plan_relocation_wrote():
    sc = scene(w_man=0.2)
    reasoner = RecordingReasoner()
    service = RecordingExpansion(answer=["o3"], expander=DependencyExpander([reasoner]))

    def stop_after_expansion(ex: Executive) -> None:
        if service.finished:
            ex.preempt("the LLM branch ran once")

    ex = executive(sc, service, hooks=[stop_after_expansion])
    out = ex.run(max_ticks=5000)
    assert out.status == "PREEMPTED" and len(service.failures) == 1
    assert service.relocation_calls == [["o3"]]
    written = py_trees.blackboard.Blackboard.get("relocation_failure")
    failure = service.failures[0]
    assert isinstance(failure, RelocationFailure) and failure.blocker == "o3"
    assert str(failure).startswith("key blocker o3 cannot be relocated (")
    assert str(written) == str(failure)
    # the reasoner saw this failure: its blocker and the rejected candidates of that relocation search
    x_fail = reasoner.contexts[0]
    assert x_fail.blocker == "o3" and x_fail.candidates_rejected == len(failure.result.rejected) > 0
    assert "LLMDependencyExpansion" in ex.tree.guard.activations


def _worker_cpu() -> float:
    thread = next(t for t in threading.enumerate() if t.name.startswith("namo-bt-planning"))
    return time.clock_gettime(time.pthread_getcpuclockid(thread.ident))


def test_halting_a_planning_leaf_stops_its_search_within_50_ms_of_cpu():
    sc = load_scene("paper-scene-5")
    # the leaf is halted halfway through its stage: the stage's own CPU time, the least of three runs (a
    # planning call's CPU varies by ~25 %, and the faster planner no longer leaves a fixed 0.5 s to spare)
    costs = []
    for _ in range(3):          # (the first one also warms the caches the leaf's run finds warm)
        t0 = time.thread_time()
        PlanNamoService().decide(sc, None)
        costs.append(time.thread_time() - t0)
    ex = executive(sc, PlanNamoService())
    ex.tick()
    leaf = ex.tree.find("DecideDetourOrInteract")[0].behaviour
    future = leaf.future
    assert future is not None and leaf.status == py_trees.common.Status.RUNNING
    start = _worker_cpu()
    while not future.done() and _worker_cpu() - start < 0.5 * min(costs):
        time.sleep(0.01)
        ex.tick()
    assert not future.done()
    cpu_at_halt = _worker_cpu()
    ex.halt()                                                         # terminate(INVALID) on the leaf
    assert leaf.status == py_trees.common.Status.INVALID and leaf.future is None
    while not future.done():
        time.sleep(0.005)
    assert isinstance(future.exception(), PlanningCancelled)
    assert _worker_cpu() - cpu_at_halt < 0.05


def test_infer_blockers_without_a_namo_hypothesis_in_the_table():
    """A decision table whose NAMO hypotheses were all pruned (or no table at all) still gives blockers:
    the first reference path with key blockers."""
    import dataclasses

    sc = scene()
    service = PlanNamoService()
    table = service.decide(sc, None).plan
    only_detour = dataclasses.replace(table, hypotheses=table.hypotheses[:1], selected=0)
    for plan in (only_detour, None):
        found = service.infer_blockers(sc, None, plan)
        assert found.blockers == ["door"] and found.reference.index == 0
    assert table.reference_paths[0].key_blockers == ["door"]      # the table's own paths are not touched
