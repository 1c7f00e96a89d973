"""Control and decorator semantics as loaded from XML (memory vs reactive, thresholds, timeouts...)."""

from __future__ import annotations

import py_trees
import pytest
from namo_bt.skills.scripted import LeafScript, RecordingRobot
from tree_helpers import ALL_SKILLS_SCRIPTED, ManualClock

from namo_bt.bt.executive import Executive
from namo_bt.bt.loader import load_tree_bytes
from namo_bt.nodes import default_registry

MODEL = b"""<TreeNodesModel>
  <Action ID="Navigate"><input_port name="route"/><input_port name="goal"/>
    <input_port name="position_tolerance_m"/><input_port name="yaw_tolerance_deg"/></Action>
  <Condition ID="WorldConsistent"><input_port name="relocations"/><input_port name="index"/>
    <input_port name="tolerance_m"/><input_port name="strategy"/><input_port name="world"/>
    <input_port name="contact_mode"/><output_port name="deviation"/></Condition>
</TreeNodesModel>"""


def run_xml(body: str, script: dict, max_ticks: int = 50, bb: dict | None = None, model: bytes = MODEL):
    xml = b'<root BTCPP_format="4"><BehaviorTree ID="T">' + body.encode() + b"</BehaviorTree>" + model + b"</root>"
    tree = load_tree_bytes(xml, "t.xml", default_registry(), substitution=ALL_SKILLS_SCRIPTED)
    clock = ManualClock()
    ex = Executive(tree, robot=RecordingRobot(), script=LeafScript(script), clock=clock, sleep=clock.sleep,
                   period_s=0.1, blackboard=bb)
    out = ex.run(max_ticks=max_ticks)
    return out, tree.guard.activations, ex


def nav(name: str) -> str:
    return f'<Navigate name="{name}"/>'


def test_sequence_memory_does_not_retick_finished_children():
    out, visited, _ = run_xml(f"<Sequence>{nav('A')}{nav('B')}</Sequence>", {"B": ["RRS"]})
    assert out.status == "SUCCESS" and visited == ["A", "B"]


def test_reactive_sequence_reticks_earlier_children_and_halts_running_one():
    body = f'<ReactiveSequence><WorldConsistent name="C"/>{nav("B")}</ReactiveSequence>'
    out, visited, ex = run_xml(body, {"C": ["S", "S", "F"], "B": ["RRRR"]})
    assert out.status == "FAILURE" and visited == ["C", "B", "C", "C"]
    assert ("cancel_goal", "B") in ex.services["robot"].calls


def test_fallback_and_reactive_fallback():
    out, visited, _ = run_xml(f"<Fallback>{nav('A')}{nav('B')}</Fallback>", {"A": ["F"], "B": ["RS"]})
    assert out.status == "SUCCESS" and visited == ["A", "B"]
    out, visited, _ = run_xml(f"<ReactiveFallback>{nav('A')}{nav('B')}</ReactiveFallback>", {"A": ["F", "F"], "B": ["RS"]})
    assert out.status == "SUCCESS" and visited == ["A", "B", "A"]


@pytest.mark.parametrize(("s", "f", "script", "expected"), [
    (-1, 1, {"A": ["RS"], "B": ["S"]}, "SUCCESS"),
    (1, -1, {"A": ["F"], "B": ["RRS"]}, "SUCCESS"),
    (-1, 1, {"A": ["RF"], "B": ["R" * 9]}, "FAILURE"),
    (2, 2, {"A": ["F"], "B": ["S"]}, "FAILURE"),  # success unreachable
])
def test_parallel_thresholds(s, f, script, expected):
    out, _, _ = run_xml(f'<Parallel success_count="{s}" failure_count="{f}">{nav("A")}{nav("B")}</Parallel>', script)
    assert out.status == expected


def test_timeout_fails_a_long_child():
    out, _, ex = run_xml(f'<Timeout msec="250">{nav("A")}</Timeout>', {"A": ["R" * 20]})
    assert out.status == "FAILURE" and ex.ticks == 4
    assert ("cancel_goal", "A") in ex.services["robot"].calls


def test_retry_counts_attempts():
    out, visited, _ = run_xml(f'<Retry num_attempts="3">{nav("A")}</Retry>', {"A": ["F", "F", "S"]})
    assert out.status == "SUCCESS" and visited == ["A", "A", "A"]
    out, visited, _ = run_xml(f'<Retry num_attempts="2">{nav("A")}</Retry>', {"A": ["F", "F", "S"]})
    assert out.status == "FAILURE" and visited == ["A", "A"]


def test_rate_limited_replan_waits_between_restarts():
    body = f'<RateLimitedReplan max_replans="2" min_interval_ms="250">{nav("A")}</RateLimitedReplan>'
    out, visited, ex = run_xml(body, {"A": ["F", "F", "F"]})
    assert out.status == "FAILURE" and visited == ["A", "A", "A"]
    assert py_trees.blackboard.Blackboard.get("replans") == 2
    assert ex.ticks == 7  # restarts at ticks 4 and 7 (t = 0.3, 0.6 s with 0.1 s ticks)


@pytest.mark.parametrize(("deco", "child", "expected"), [
    ("Inverter", "S", "FAILURE"), ("Inverter", "F", "SUCCESS"),
    ("ForceSuccess", "F", "SUCCESS"), ("ForceFailure", "S", "FAILURE"),
])
def test_simple_decorators(deco, child, expected):
    out, _, _ = run_xml(f"<{deco}>{nav('A')}</{deco}>", {"A": ["R" + child]})
    assert out.status == expected


def test_if_then_else():
    body = f'<IfThenElse><WorldConsistent name="C"/>{nav("Then")}{nav("Else")}</IfThenElse>'
    out, visited, _ = run_xml(body, {"C": ["F"]})
    assert out.status == "SUCCESS" and visited == ["C", "Else"]
    out, visited, _ = run_xml(body, {"C": ["RS"], "Then": ["F"]})
    assert out.status == "FAILURE" and visited == ["C", "Then"]


def test_for_each_relocation_iterates_in_order():
    body = f"<ForEachRelocation>{nav('Do')}</ForEachRelocation>"
    out, visited, _ = run_xml(body, {}, bb={"relocations": ["a", "b", "c"]})
    assert out.status == "SUCCESS" and visited == ["Do", "Do", "Do"]
    assert py_trees.blackboard.Blackboard.get("relocation") == "c"
    out, visited, _ = run_xml(body, {}, bb={"relocations": []})
    assert out.status == "SUCCESS" and visited == []
    out, visited, _ = run_xml(body, {"Do": ["S", "F"]}, bb={"relocations": ["a", "b", "c"]})
    assert out.status == "FAILURE" and visited == ["Do", "Do"]
    assert py_trees.blackboard.Blackboard.get("relocation_index") == 1


SEGMENT_MODEL = b"""
  <Action ID="SwitchContact"><input_port name="relocation"/><input_port name="segment"/>
    <inout_port name="contact_mode"/><inout_port name="context"/></Action>
  <Action ID="PushWithSwitching"><input_port name="relocation"/><input_port name="segment"/>
    <inout_port name="contact_mode"/><input_port name="position_tolerance_m"/><input_port name="yaw_tolerance_deg"/>
    <inout_port name="context"/></Action>
  <Condition ID="IsOnSegmentFace"><input_port name="segment"/><input_port name="contact_mode"/></Condition>
  <Decorator ID="ForEachSegment"><input_port name="relocation"/><output_port name="segment"/>
    <output_port name="index"/></Decorator>
</TreeNodesModel>"""

SEGMENTS = """<ForEachSegment><Sequence>
  <Fallback><IsOnSegmentFace name="OnFace"/><SwitchContact name="Switch"/></Fallback>
  <PushWithSwitching name="Push"/>
</Sequence></ForEachSegment>"""


def run_segments(relocation, script: dict | None = None, contact_mode=None):
    return run_xml(SEGMENTS, script or {}, bb={"relocation": relocation, "contact_mode": contact_mode},
                   model=MODEL.replace(b"</TreeNodesModel>", SEGMENT_MODEL))


def test_for_each_segment_switches_contact_between_planned_face_segments():
    from types import SimpleNamespace

    from namo_bt.contact import ContactMode
    from namo_bt.geometry import Pose2

    back, right = ContactMode("back", "C"), ContactMode("right", "L")
    path = [Pose2(0.2 * k, 0.0, 0.0) for k in range(6)]
    reloc = SimpleNamespace(push_path=path, target=path[-1], modes=[back, back, right, right, back])
    out, visited, _ = run_segments(reloc, contact_mode=back)
    assert out.status == "SUCCESS"
    # three face segments: no switch before the first (the pusher is on its face), one before each other
    assert visited == ["OnFace", "Push", "OnFace", "Switch", "Push", "OnFace", "Switch", "Push"]
    segment = py_trees.blackboard.Blackboard.get("segment")
    assert (segment.index, segment.count, segment.mode) == (2, 3, back)
    assert py_trees.blackboard.Blackboard.get("segment_index") == 2
    # a failed switch fails the relocation before its segment is pushed
    out, visited, _ = run_segments(reloc, {"Switch": ["F"]}, contact_mode=back)
    assert out.status == "FAILURE" and visited == ["OnFace", "Push", "OnFace", "Switch"]


def test_for_each_segment_without_planned_modes_is_one_online_segment():
    from types import SimpleNamespace

    from namo_bt.contact import ContactMode
    from namo_bt.geometry import Pose2

    reloc = SimpleNamespace(push_path=[], target=Pose2(1.0, 0.0, 0.0), modes=[])
    out, visited, _ = run_segments(reloc, contact_mode=ContactMode("left", "C"))
    assert out.status == "SUCCESS" and visited == ["OnFace", "Push"]
    segment = py_trees.blackboard.Blackboard.get("segment")
    assert segment.mode is None and segment.poses == [Pose2(1.0, 0.0, 0.0)] and segment.final
    # without contact an online segment is not "on its face": the switch runs
    out, visited, _ = run_segments(reloc, contact_mode=None)
    assert visited == ["OnFace", "Switch", "Push"]
