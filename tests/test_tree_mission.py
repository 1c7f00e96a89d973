"""The real mission tree (trees/mission.xml) with scripted leaves: exact leaf visit order per scenario."""

from __future__ import annotations

import py_trees
import pytest
from tree_helpers import mission, relocation

from namo_bt.bt.service import ScriptedPlanningService
from namo_bt.bt.substitution import Rule, Substitution

PLAN_NAMO = ["ObserveWorld", "DecideDetourOrInteract", "IsNavigationOnly", "InferBlockers", "PlanRelocation"]
#: a relocation of two face segments (tree_helpers.relocation): push the first, switch contact, push the
#: second; ForEachSegment moves to the next segment on the next tick, so the monitor re-checks in between
FIRST_SEGMENT = ["Approach", "MakeContact", "OnSegmentFace", "Push"]
SECOND_SEGMENT = ["OnSegmentFace", "SwitchContact", "Push", "Retreat"]
RELOCATE = FIRST_SEGMENT + ["WorldConsistent"] + SECOND_SEGMENT


def namo_service(*plans, llm=()) -> ScriptedPlanningService:
    return ScriptedPlanningService(strategies=["namo"], blockers=["o1"], relocations=list(plans), llm=list(llm))


def test_navigation_only_chosen():
    m = mission(ScriptedPlanningService(strategies=["navigation-only"]))
    out = m.run()
    assert out.status == "SUCCESS"
    assert m.visited == ["ObserveWorld", "DecideDetourOrInteract", "IsNavigationOnly",
                         "WorldConsistent", "ExecuteNavigationOnly", "NavigateDetour"]
    assert m.planning.calls == ["decide"]
    assert m.robot.calls == []


def test_single_relocation():
    m = mission(namo_service([relocation("o1")]))
    out = m.run()
    assert out.status == "SUCCESS", out.reason
    assert m.visited == PLAN_NAMO + ["WorldConsistent", "ExecuteNavigationOnly"] + RELOCATE + ["NavigateToGoal"]
    assert py_trees.blackboard.Blackboard.get("contact_mode") is None  # Retreat cleared it
    assert py_trees.blackboard.Blackboard.get("relocation").obstacle == "o1"


def test_two_relocations_in_order_with_running_push():
    m = mission(namo_service([relocation("o1"), relocation("o2")]), script={"Push": ["RS", "S"]})
    out = m.run()
    assert out.status == "SUCCESS", out.reason
    assert m.visited == (
        PLAN_NAMO + ["WorldConsistent", "ExecuteNavigationOnly", *FIRST_SEGMENT,
                     "WorldConsistent",                      # push RUNNING one tick: the monitor re-checks
                     "WorldConsistent", *SECOND_SEGMENT]
        + ["WorldConsistent"] + RELOCATE + ["NavigateToGoal"]
    )
    assert py_trees.blackboard.Blackboard.get("relocation").obstacle == "o2"
    assert py_trees.blackboard.Blackboard.get("relocation_index") == 1


def test_failed_push_triggers_replan_from_observed_world():
    m = mission(namo_service([relocation("o1")], [relocation("o1")]), script={"Push": ["RF", "S"]})
    out = m.run()
    assert out.status == "SUCCESS", out.reason
    first = PLAN_NAMO + ["WorldConsistent", "ExecuteNavigationOnly", *FIRST_SEGMENT, "WorldConsistent"]
    second = PLAN_NAMO + ["WorldConsistent", "ExecuteNavigationOnly"] + RELOCATE + ["NavigateToGoal"]
    assert m.visited == first + second
    assert py_trees.blackboard.Blackboard.get("replans") == 1
    assert m.planning.calls == ["decide", "infer_blockers", "plan_relocations"] * 2
    # the failed push stopped the robot
    assert m.robot.calls == [("zero_velocity", "")]


def test_replans_are_bounded_then_clean_failure():
    m = mission(namo_service([relocation("o1")]), script={"Push": ["F"] * 10})
    out = m.run()
    assert out.status == "FAILURE"
    assert "giving up after 3 replan(s)" in out.reason
    assert m.visited.count("Push") == 4
    assert m.visited.count("ObserveWorld") == 4
    assert py_trees.blackboard.Blackboard.get("replans") == 3
    # rate limit: restarts are at least min_interval_ms (200 ms) apart on the executive clock
    assert m.clock.now >= 3 * 0.2


def test_relocation_failure_takes_llm_branch():
    m = mission(namo_service("no collision-free ring pose for o1", llm=[[relocation("o2"), relocation("o1")]]))
    out = m.run()
    assert out.status == "SUCCESS", out.reason
    assert m.visited == (PLAN_NAMO + ["LLMDependencyExpansion", "WorldConsistent", "ExecuteNavigationOnly"]
                         + RELOCATE + ["WorldConsistent"] + RELOCATE + ["NavigateToGoal"])
    bb = py_trees.blackboard.Blackboard
    assert bb.get("relocation_failure") == "no collision-free ring pose for o1"
    assert bb.get("llm_calls") == 1
    assert [r.obstacle for r in bb.get("relocations")] == ["o2", "o1"]


def test_llm_branch_not_taken_when_direct_relocation_works():
    m = mission(namo_service([relocation("o1")], llm=[[relocation("o9")]]))
    assert m.run().status == "SUCCESS"
    assert "LLMDependencyExpansion" not in m.visited
    assert "expand_dependencies" not in m.planning.calls


def test_preemption_mid_push_cancels_goal_and_stops_robot():
    def preempt_during_push(executive):
        if "Push" in executive.tree.guard.activations and executive.ticks == 3:
            executive.preempt("operator stop")

    m = mission(namo_service([relocation("o1")]), script={"Push": ["R" * 50]}, hooks=[preempt_during_push])
    out = m.run()
    assert out.status == "PREEMPTED" and out.reason == "operator stop"
    assert m.visited == PLAN_NAMO + ["WorldConsistent", "ExecuteNavigationOnly", *FIRST_SEGMENT,
                                     "WorldConsistent", "WorldConsistent"]
    assert m.robot.calls == [("cancel_goal", "Push"), ("zero_velocity", "")]
    assert all(n.behaviour.status == py_trees.common.Status.INVALID for n in m.tree.nodes)


def test_world_deviation_halts_push_and_replans():
    # WorldConsistent: ok, ok (push running), then FAILURE -> the running push is halted
    m = mission(namo_service([relocation("o1")], [relocation("o1")]),
                script={"Push": ["RRRR", "S"], "WorldConsistent": ["S", "S", "F"]})
    out = m.run()
    assert out.status == "SUCCESS", out.reason
    assert m.visited == (
        PLAN_NAMO + ["WorldConsistent", "ExecuteNavigationOnly", *FIRST_SEGMENT,
                     "WorldConsistent", "WorldConsistent"]
        + PLAN_NAMO + ["WorldConsistent", "ExecuteNavigationOnly"] + RELOCATE + ["NavigateToGoal"]
    )
    # the failing monitor stops the robot, then the halted push cancels its goal and stops it again
    assert m.robot.calls == [("zero_velocity", ""), ("cancel_goal", "Push"), ("zero_velocity", "")]
    assert py_trees.blackboard.Blackboard.get("replans") == 1


def test_swap_by_name_path_and_type():
    # the detour navigation fails -> replan; swap by instance name
    m = mission(ScriptedPlanningService(strategies=["navigation-only"]),
                substitution=Substitution([Rule(impl="failure", match="NavigateDetour")]))
    out = m.run()
    assert out.status == "FAILURE"
    assert m.visited.count("NavigateDetour") == 4
    # swap a decision leaf by path glob: blockers inference 'instant' writes nothing and succeeds
    m = mission(namo_service([relocation("o1")]),
                substitution=Substitution([Rule(impl="instant", match="*/Interact/InferBlockers")]))
    assert m.run().status == "SUCCESS"
    assert "infer_blockers" not in m.planning.calls
    assert m.tree.find("InferBlockers")[0].impl == "instant"


@pytest.mark.parametrize("rules", ["swap:\n  PlanRelocation: failure\n",
                                   "swap:\n  - match: PlanRelocation\n    impl: failure\n"])
def test_rules_file_forms(tmp_path, rules):
    path = tmp_path / "rules.yaml"
    path.write_text(rules)
    from namo_bt.bt.substitution import load_rules

    m = mission(namo_service([relocation("o1")], llm=[[relocation("o1")]]), substitution=load_rules(path))
    assert m.run().status == "SUCCESS"
    assert "LLMDependencyExpansion" in m.visited
