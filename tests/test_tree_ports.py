"""Leaves talk only through ports: attached blackboard clients, unset required inputs, error ports, the
failure visitor, and the safety guard as a class (no method replaced on an instance)."""

from __future__ import annotations

from types import SimpleNamespace

import py_trees
import pytest
from namo_bt.skills.scripted import LeafScript, RecordingRobot
from py_trees.common import Status
from tree_helpers import ALL_SKILLS_SCRIPTED

from namo_bt.bt.executive import Executive
from namo_bt.bt.failure import ErrorCode, FailureVisitor
from namo_bt.bt.loader import load_tree, load_tree_bytes
from namo_bt.bt.safety import Guarded
from namo_bt.bt.substitution import Rule, Substitution
from namo_bt.geometry import Pose2
from namo_bt.mission_hooks import Recorder
from namo_bt.nodes import default_registry


def tree_of(body: str, substitution: Substitution | None = None):
    xml = f'<root BTCPP_format="4"><BehaviorTree ID="T">{body}</BehaviorTree></root>'.encode()
    return load_tree_bytes(xml, "t.xml", default_registry(), substitution=substitution)


def executive(tree, script: dict | None = None, **kw) -> Executive:
    return Executive(tree, robot=RecordingRobot(), script=LeafScript(script or {}), period_s=0, **kw)


def test_port_clients_are_attached_to_their_behaviours_and_py_trees_sees_their_keys():
    tree = tree_of('<Sequence><ObserveWorld world="{world}"/><Navigate route="{route}" goal="{goal}"/></Sequence>',
                   ALL_SKILLS_SCRIPTED)
    snapshot = py_trees.visitors.SnapshotVisitor()
    ex = executive(tree, visitors=[snapshot], blackboard={"goal": Pose2(1, 0, 0), "route": []})
    nav = tree.find("Navigate")[0]
    (client,) = nav.behaviour.blackboards
    assert client is nav.behaviour.ports.client and client.name == nav.path
    assert {"/route", "/goal"} <= client.read
    ex.tick()
    assert {"/world", "/route", "/goal"} <= snapshot.visited_blackboard_keys
    # key -> its clients (names are node paths, shortened by py_trees) and their access
    lines = {line.split(":")[0].strip(): line for line in
             py_trees.display.unicode_blackboard(display_only_key_metadata=True).splitlines() if ":" in line}
    assert "(r)" in lines["/route"] and "(r)" in lines["/goal"] and "(w)" in lines["/world"]
    shown = py_trees.display.unicode_blackboard(key_filter=snapshot.visited_blackboard_keys)
    assert all(key in shown for key in ("/world", "/route", "/goal"))


def test_an_unset_required_input_fails_the_leaf_naming_port_and_key():
    tree = tree_of('<Approach relocation="{relocation}" error_code="{code}" error_msg="{why}"/>', ALL_SKILLS_SCRIPTED)
    leaf = tree.find("Approach")[0]
    # a real skill reads `relocation` without a fallback: unset -> FAILURE, not None
    assert leaf.behaviour.ports.bound("relocation")
    ex = executive(tree)
    leaf.behaviour.poll_goal = lambda goal: Status.SUCCESS
    leaf.behaviour.start_goal = lambda: leaf.behaviour.ports.get("relocation")
    assert ex.tick() == Status.FAILURE
    text = leaf.behaviour.feedback_message
    assert "input port 'relocation'" in text and "key 'relocation'" in text and "unset" in text
    assert py_trees.blackboard.Blackboard.get("code") == ErrorCode.MISSING_INPUT
    assert py_trees.blackboard.Blackboard.get("why") == text
    assert ex.faults == []                         # a missing input is a FAILURE, not a caught exception


def test_error_ports_are_written_on_failure_and_cleared_on_success():
    body = ('<Sequence><Navigate name="Fail" error_code="{nav_code}" error_msg="{nav_msg}"/>'
            '<Navigate name="Ok" error_code="{ok_code}" error_msg="{ok_msg}"/></Sequence>')
    tree = tree_of(body, ALL_SKILLS_SCRIPTED)
    ex = executive(tree, {"Fail": ["F"]})
    assert ex.tick() == Status.FAILURE
    bb = py_trees.blackboard.Blackboard
    assert bb.get("nav_code") == ErrorCode.FAILED and bb.get("nav_msg") == "failed"
    assert not bb.exists("ok_code")
    tree = tree_of(body, ALL_SKILLS_SCRIPTED)
    ex = executive(tree)
    assert ex.tick() == Status.SUCCESS
    assert bb.get("nav_code") == 0 and bb.get("nav_msg") == ""


def test_an_exception_sets_error_code_exception_and_the_fault_message():
    tree = tree_of('<Navigate error_code="{c}" error_msg="{m}"/>', ALL_SKILLS_SCRIPTED)
    ex = executive(tree, {"Navigate": ["E"]})
    assert ex.tick() == Status.FAILURE
    assert py_trees.blackboard.Blackboard.get("c") == ErrorCode.EXCEPTION
    assert "ScriptError: scripted exception in Navigate" in py_trees.blackboard.Blackboard.get("m")
    assert len(ex.faults) == 1


def test_the_guard_is_a_class_not_methods_replaced_on_instances():
    tree = load_tree("mission", default_registry())
    for info in tree.nodes:
        b = info.behaviour
        assert isinstance(b, Guarded), info.path
        assert not {"tick", "terminate", "setup"} & set(vars(b)), info.path
        assert type(b).__mro__[1] is Guarded


def test_the_failure_visitor_sees_a_failure_the_replan_guard_resets_in_the_same_tick():
    body = ('<RateLimitedReplan max_replans="1" replans="{replans}"><Sequence>'
            '<Navigate name="Drive"/></Sequence></RateLimitedReplan>')
    tree = tree_of(body, ALL_SKILLS_SCRIPTED)
    link = SimpleNamespace(last=None)
    recorder = Recorder(link)
    ex = executive(tree, {"Drive": ["F", "S"]}, visitors=[recorder.visitor(tree)], hooks=[recorder])
    assert ex.run(max_ticks=10).status == "SUCCESS"
    assert recorder.skill_failures == ["Drive: failed"]
    assert tree.find("Drive")[0].behaviour.status == Status.SUCCESS


def test_failure_visitor_prefers_the_error_msg_port():
    tree = tree_of('<Navigate name="Drive" error_msg="{why}"/>', ALL_SKILLS_SCRIPTED)
    visitor = FailureVisitor([tree.find("Drive")[0].behaviour])
    ex = executive(tree, {"Drive": ["F"]}, visitors=[visitor])
    ex.tick()
    assert visitor.failures == ["Drive: failed"]


def test_world_consistent_reads_its_ports_and_writes_its_deviation():
    registry = default_registry()
    tree = load_tree("mission", registry)
    (info,) = [n for n in tree.nodes if n.node_id == "WorldConsistent"]
    ports = info.behaviour.ports
    assert {ports.key(p) for p in ("strategy", "world", "contact_mode")} == {"strategy", "world", "contact_mode"}
    assert ports.key("deviation") == "last_deviation"
    (client,) = info.behaviour.blackboards
    assert {"/strategy", "/world", "/contact_mode"} <= client.read and "/last_deviation" in client.write

    class Source:
        mode = "test"

        def deviations(self, expected, tol_xy, loose):
            return ["a moved 0.50 m / 0 deg from its planned pose"]

    leaf = info.behaviour
    leaf.source = Source()
    py_trees.blackboard.Blackboard.clear()
    assert leaf.update() == Status.FAILURE
    assert py_trees.blackboard.Blackboard.get("last_deviation") == leaf.feedback_message
    assert leaf.error_code == ErrorCode.WORLD_DEVIATED


def test_the_pushing_context_is_a_port_of_the_relocation_skills():
    tree = load_tree("mission", default_registry(),
                     substitution=Substitution([Rule(impl="scripted", category="skill")]))
    for name in ("Approach", "MakeContact", "SwitchContact", "Push", "Retreat"):
        (info,) = tree.find(name)
        assert info.behaviour.ports.key("context") == "push_context", name


@pytest.mark.parametrize("tree_name", ["mission", "plan_then_execute", "two_attempts"])
def test_every_action_leaf_of_a_shipped_tree_binds_its_error_ports(tree_name):
    """Nav2 style: one key pair per stage, so the report and a user's own nodes can read why a stage failed."""
    tree = load_tree(tree_name, default_registry())
    actions = [n for n in tree.nodes if n.kind == "Action"]
    assert actions
    for node in actions:
        ports = node.behaviour.ports
        assert ports.bound("error_code") and ports.bound("error_msg"), node.path
        stage = ports.key("error_msg").removesuffix("_error_msg")
        assert ports.key("error_code") == f"{stage}_error_code", node.path
