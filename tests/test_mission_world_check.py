"""What the mission's WorldConsistent leaf expects of each box, phase by phase of the executed plan."""

from __future__ import annotations

from types import SimpleNamespace

import py_trees

from namo_bt.bt.loader import load_tree
from namo_bt.geometry import Pose2
from namo_bt.nodes import default_registry
from namo_bt.world_source import WorldConsistent, register

A0, A1, B0, B1, C0 = Pose2(1, 1, 0), Pose2(1, 2, 0), Pose2(3, 1, 0), Pose2(3, 2, 0), Pose2(5, 1, 0)


def world_leaf() -> WorldConsistent:
    registry = default_registry()
    register(registry, consistent_default=True)
    tree = load_tree("mission", registry=registry)
    (leaf,) = [n.behaviour for n in tree.nodes if n.node_id == "WorldConsistent"]
    assert isinstance(leaf, WorldConsistent)
    return leaf


def set_bb(**values) -> None:
    for key, value in values.items():
        py_trees.blackboard.Blackboard.set(key, value)


def test_expectations_follow_the_relocation_phases():
    py_trees.blackboard.Blackboard.clear()
    leaf = world_leaf()
    rels = [SimpleNamespace(obstacle="a", start=A0, target=A1), SimpleNamespace(obstacle="b", start=B0, target=B1)]
    # a "blocked" strategy executes the LLM branch's relocations: they count like a "namo" plan's
    set_bb(strategy="blocked", relocations=rels, relocation_index=5, contact_mode=None,
           world={"robot": None, "objects": {"a": A0, "b": B0, "c": C0}})
    assert leaf.expected_poses() == {"a": A0, "b": B0, "c": C0}     # fresh plan: the stale index 5 is ignored
    assert leaf.loose == {"a"}
    set_bb(relocation_index=0, contact_mode=("back", "C"))          # ForEachRelocation started; contact made
    assert leaf.expected_poses() == {"b": B0, "c": C0}              # a is being pushed: not checked
    set_bb(contact_mode=None)
    assert leaf.expected_poses()["a"] == A1                         # retreated from a: a is at its target
    set_bb(relocation_index=1)
    assert leaf.expected_poses() == {"a": A1, "b": B0, "c": C0}
    assert leaf.loose == {"a", "b"}


def test_navigation_only_ignores_left_over_relocations():
    py_trees.blackboard.Blackboard.clear()
    leaf = world_leaf()
    rels = [SimpleNamespace(obstacle="a", start=A0, target=A1)]
    set_bb(strategy="navigation-only", relocations=rels, relocation_index=0, contact_mode=None,
           world={"robot": None, "objects": {"a": A1, "c": C0}})
    assert leaf.expected_poses() == {"a": A1, "c": C0}
    assert leaf.loose == frozenset()
