"""Safety: exceptions become FAILURE tagged with the node path; halting cancels goals and stops the robot."""

from __future__ import annotations

import logging

import py_trees
import pytest
from namo_bt.skills.scripted import LeafScript, RecordingRobot
from py_trees.common import Status
from tree_helpers import ALL_SKILLS_SCRIPTED, ManualClock, mission, relocation

from namo_bt.bt.executive import Executive, ExecutiveError
from namo_bt.bt.loader import load_tree_bytes
from namo_bt.bt.service import ScriptedPlanningService
from namo_bt.nodes import default_registry


class ExplodingService(ScriptedPlanningService):
    def decide(self, scene, world, *, cancel=None):
        raise ZeroDivisionError("planner bug")


def test_exception_in_decision_becomes_tagged_failure_and_is_logged(caplog):
    m = mission(ExplodingService())
    with caplog.at_level(logging.ERROR, logger="namo_bt.bt"):
        out = m.run()
    assert out.status == "FAILURE"  # replans exhausted, but the executive returned normally
    path = "MainTree/ReplanGuard/PlanAndExecute/Plan/DecideDetourOrInteract"
    assert [f.path for f in out.faults] == [path] * 4
    assert out.faults[0].error == "ZeroDivisionError: planner bug"
    assert py_trees.blackboard.Blackboard.get("last_error") == f"{path}: ZeroDivisionError: planner bug"
    assert any(path in r.getMessage() and "planner bug" in r.getMessage() for r in caplog.records)


def test_exception_in_running_skill_halts_its_siblings_and_replans():
    m = mission(ScriptedPlanningService(strategies=["namo"], blockers=["o1"], relocations=[[relocation("o1")]]),
                script={"Push": ["RE", "S"]})
    out = m.run()
    assert out.status == "SUCCESS"
    assert len(out.faults) == 1 and out.faults[0].path.endswith("/PushTimeout/Push")
    assert "ScriptError: scripted exception in Push" in out.faults[0].error
    assert py_trees.blackboard.Blackboard.get("replans") == 1
    assert ("zero_velocity", "") in m.robot.calls  # the failed skill stopped the robot


XML = b"""<root BTCPP_format="4"><BehaviorTree ID="T">
  <Parallel success_count="-1" failure_count="1">
    <Navigate name="Drive"/>
    <Approach name="Arm"/>
  </Parallel>
</BehaviorTree>
<TreeNodesModel>
  <Action ID="Navigate"><input_port name="route"/><input_port name="goal"/>
    <input_port name="position_tolerance_m"/><input_port name="yaw_tolerance_deg"/></Action>
  <Action ID="Approach"><input_port name="relocation"/><input_port name="position_tolerance_m"/>
    <inout_port name="context"/></Action>
</TreeNodesModel></root>"""


def _parallel(script):
    tree = load_tree_bytes(XML, "t.xml", default_registry(), substitution=ALL_SKILLS_SCRIPTED)
    robot = RecordingRobot()
    ex = Executive(tree, robot=robot, planning=ScriptedPlanningService(), script=LeafScript(script), period_s=0)
    return tree, robot, ex


def test_shutdown_terminates_every_running_skill():
    tree, robot, ex = _parallel({"Drive": ["R" * 99], "Arm": ["R" * 99]})
    with ex:
        assert ex.tick() == Status.RUNNING
        assert ex.tick() == Status.RUNNING
    assert sorted(robot.calls) == sorted([("cancel_goal", "Drive"), ("zero_velocity", ""),
                                          ("cancel_goal", "Arm"), ("zero_velocity", "")])
    assert tree.root.status == Status.INVALID


def test_failing_branch_of_parallel_halts_the_other_skill():
    tree, robot, ex = _parallel({"Drive": ["R" * 99], "Arm": ["RF"]})
    out = ex.run(max_ticks=10)
    assert out.status == "FAILURE"
    assert robot.calls == [("zero_velocity", ""), ("cancel_goal", "Drive"), ("zero_velocity", "")]


def test_exception_in_terminate_is_swallowed_and_recorded():
    class BadRobot(RecordingRobot):
        def cancel_goal(self, goal):
            raise RuntimeError("link down")

    tree = load_tree_bytes(XML, "t.xml", default_registry(), substitution=ALL_SKILLS_SCRIPTED)
    robot = BadRobot()
    ex = Executive(tree, robot=robot, script=LeafScript({"Drive": ["R" * 9], "Arm": ["R" * 9]}), period_s=0)
    ex.tick()
    ex.preempt()
    out = ex.run()
    assert out.status == "PREEMPTED"
    assert [f.phase for f in out.faults] == ["terminate", "terminate"]
    assert robot.calls == [("zero_velocity", ""), ("zero_velocity", "")]  # zero velocity despite the failure


def test_missing_robot_interface_is_a_setup_error_naming_the_node():
    tree = load_tree_bytes(XML, "t.xml", default_registry(), substitution=ALL_SKILLS_SCRIPTED)
    ex = Executive(tree, robot=None)
    with pytest.raises(ExecutiveError, match=r"T/Parallel/Drive: setup failed: .*robot"):
        ex.setup()


def test_broken_hook_is_removed_not_fatal():
    def hook(executive):
        raise ValueError("viewer crashed")

    clock = ManualClock()
    tree, robot, _ = _parallel({})
    ex = Executive(tree, robot=robot, clock=clock, sleep=clock.sleep, hooks=[hook], period_s=0)
    assert ex.run(max_ticks=5).status == "SUCCESS"
    assert [f.path for f in ex.faults] == ["<hook>"]


def test_ctrl_c_mid_push_halts_tree_and_stops_robot():
    def interrupt(executive):
        if executive.ticks == 2:
            raise KeyboardInterrupt

    m = mission(ScriptedPlanningService(strategies=["namo"], blockers=["o1"], relocations=[[relocation("o1")]]),
                script={"Push": ["R" * 20]}, hooks=[interrupt])
    out = m.run()
    assert out.status == "PREEMPTED" and out.reason == "interrupted"
    assert m.robot.calls == [("cancel_goal", "Push"), ("zero_velocity", "")]
    assert m.tree.root.status == Status.INVALID
