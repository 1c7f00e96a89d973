"""User tree files: SubTree remapping (keys, literals, _autoremap, private keys), SubTree model defaults,
keys declared by the tree, <include>, an optional model, Groot2's file layout, and the shipped examples."""

from __future__ import annotations

from pathlib import Path

import py_trees
import pytest
from namo_bt.trees import tree_path

from namo_bt.bt.loader import LoadError, load_tree, load_tree_bytes
from namo_bt.nodes import default_registry

REGISTRY = default_registry()


def load(xml: str, file: str = "user.xml", **kw):
    return load_tree_bytes(xml.encode(), file, REGISTRY, **kw)


def binding(tree, name: str):
    """The port binding of the (first) node called ``name``."""
    return tree.find(name)[0].behaviour.ports


def test_subtree_ports_remap_to_caller_keys_literals_and_private_keys():
    tree = load("""<root BTCPP_format="4" main_tree_to_execute="Main">
      <BehaviorTree ID="Main">
        <Sequence>
          <SubTree ID="Go" name="GoFast" target="{goal}" route="{=}" tol="0.3"/>
          <SubTree ID="Go" name="GoAuto" target="{goal}" tol="0.05" _autoremap="true"/>
        </Sequence>
      </BehaviorTree>
      <BehaviorTree ID="Go">
        <Navigate name="Nav" route="{route}" goal="{target}" position_tolerance_m="{tol}"/>
      </BehaviorTree>
    </root>""")
    fast, auto = [n.behaviour.ports for n in tree.nodes if n.node_id == "Navigate"]
    assert fast.key("goal") == "goal" and fast.key("route") == "route"      # {=}: the caller's key, same name
    assert fast.get("position_tolerance_m") == pytest.approx(0.3)          # a literal remap is parsed by type
    assert auto.get("position_tolerance_m") == pytest.approx(0.05)
    assert auto.key("goal") == "goal" and auto.key("route") == "route"      # _autoremap for unmapped keys
    paths = [n.path for n in tree.nodes]
    assert paths == ["Main/Sequence", "Main/Sequence/GoFast", "Main/Sequence/GoAuto"]
    # without _autoremap an unmapped key is private to the instance; nothing writes it here
    with pytest.raises(LoadError, match=r"reads blackboard key 'Go@1\.route', which no node writes"):
        load("""<root BTCPP_format="4" main_tree_to_execute="Main">
          <BehaviorTree ID="Main"><SubTree ID="Go" target="{goal}" tol="0.3"/></BehaviorTree>
          <BehaviorTree ID="Go"><Navigate route="{route}" goal="{target}" position_tolerance_m="{tol}"/>
          </BehaviorTree></root>""")


def test_without_autoremap_unmapped_keys_are_private_to_the_instance():
    tree = load("""<root BTCPP_format="4" main_tree_to_execute="Main">
      <BehaviorTree ID="Main">
        <Sequence>
          <SubTree ID="Observe" name="First"/>
          <SubTree ID="Observe" name="Second"/>
        </Sequence>
      </BehaviorTree>
      <BehaviorTree ID="Observe">
        <ObserveWorld world="{world}"/>
      </BehaviorTree>
    </root>""")
    first, second = [n.behaviour.ports.key("world") for n in tree.nodes if n.node_id == "ObserveWorld"]
    assert first != second and first != "world" and first.endswith("world")


def test_keys_declared_by_the_tree_are_typed_on_first_use():
    xml = """<root BTCPP_format="4" main_tree_to_execute="Main">
      <BehaviorTree ID="Main">
        <Sequence>
          <ObserveWorld world="{my_world}"/>
          <DecideDetourOrInteract scene="{scene}" world="{my_world}" plan="{my_plan}" strategy="{strategy}"
                                  hypothesis="{hypothesis}" route="{route}"/>
          {extra}
        </Sequence>
      </BehaviorTree>
    </root>"""
    tree = load(xml.replace("{extra}", ""))
    declared = tree.keys.declared()
    assert declared["my_world"].type == "World" and declared["my_plan"].type == "NamoPlan"
    # a later port of another type on the same key is an error naming where the key got its type
    bad = xml.replace("{extra}", '<Navigate route="{my_world}" goal="{goal}"/>')
    with pytest.raises(LoadError, match=r"has type list\[Pose2\] but key 'my_world' holds World "
                                        r"\(typed World by <ObserveWorld> at user\.xml:4"):
        load(bad)


def test_subtree_model_gives_defaults_and_types_and_catches_unknown_remaps():
    xml = """<root BTCPP_format="4" main_tree_to_execute="Main">
      <BehaviorTree ID="Main"><SubTree ID="Go" {attrs} _autoremap="true"/></BehaviorTree>
      <BehaviorTree ID="Go"><Navigate route="{route}" goal="{goal}" position_tolerance_m="{tol}"/></BehaviorTree>
      <TreeNodesModel><SubTree ID="Go"><input_port name="tol" type="double" default="0.25"/></SubTree></TreeNodesModel>
    </root>"""
    assert binding(load(xml.replace("{attrs}", "")), "Navigate").get("position_tolerance_m") == pytest.approx(0.25)
    assert binding(load(xml.replace("{attrs}", 'tol="0.5"')), "Navigate").get("position_tolerance_m") == 0.5
    with pytest.raises(LoadError, match="remaps speed, which the SubTree model of 'Go' does not declare"):
        load(xml.replace("{attrs}", 'speed="1"'))
    with pytest.raises(LoadError, match="port 'position_tolerance_m' expects a float, got 'fast'"):
        load(xml.replace("{attrs}", 'tol="fast"'))


def test_an_output_port_cannot_be_remapped_to_a_literal():
    with pytest.raises(LoadError, match="output port 'world' is remapped to the literal 'x'"):
        load("""<root BTCPP_format="4" main_tree_to_execute="Main">
          <BehaviorTree ID="Main"><SubTree ID="O" w="x"/></BehaviorTree>
          <BehaviorTree ID="O"><ObserveWorld world="{w}"/></BehaviorTree></root>""")


def test_include_brings_the_other_files_trees_and_reports_errors_there(tmp_path: Path):
    (tmp_path / "lib").mkdir()
    (tmp_path / "lib" / "common.xml").write_text("""<root BTCPP_format="4" main_tree_to_execute="Ignored">
      <BehaviorTree ID="Ignored"><AlwaysFailure/></BehaviorTree>
      <BehaviorTree ID="Look"><ObserveWorld world="{world}"/></BehaviorTree>
    </root>""")
    main = tmp_path / "main.xml"
    main.write_text("""<root BTCPP_format="4" main_tree_to_execute="Main">
      <include path="lib/common.xml"/>
      <BehaviorTree ID="Main"><SubTree ID="Look" _autoremap="true"/></BehaviorTree>
    </root>""")
    tree = load_tree(main, REGISTRY)
    assert tree.main_tree == "Main" and [n.node_id for n in tree.nodes] == ["ObserveWorld"]
    assert str((tmp_path / "lib" / "common.xml").resolve()) in tree.files
    (tmp_path / "lib" / "common.xml").write_text("""<root BTCPP_format="4">
      <BehaviorTree ID="Look"><ObserveWorld wrld="{world}"/></BehaviorTree></root>""")
    with pytest.raises(LoadError, match=r"common\.xml:2: <ObserveWorld>: unknown port\(s\) wrld"):
        load_tree(main, REGISTRY)
    (tmp_path / "lib" / "common.xml").write_text("""<root BTCPP_format="4"><include path="../main.xml"/>
      </root>""")
    with pytest.raises(LoadError, match="is included twice"):
        load_tree(main, REGISTRY)


def test_main_tree_can_be_chosen():
    xml = """<root BTCPP_format="4">
      <BehaviorTree ID="A"><AlwaysSuccess/></BehaviorTree>
      <BehaviorTree ID="B"><AlwaysFailure/></BehaviorTree></root>"""
    with pytest.raises(LoadError, match=r"several trees \(A, B\): set main_tree_to_execute or --main-tree"):
        load(xml)
    assert load(xml, main_tree="B").nodes[0].node_id == "AlwaysFailure"
    with pytest.raises(LoadError, match=r"main tree 'C' is not defined \(defined: A, B\)"):
        load(xml, main_tree="C")


GROOT2_FILE = """<?xml version="1.0" encoding="UTF-8"?>
<root BTCPP_format="4">
  <BehaviorTree ID="GrootEdited">
    <Sequence>
      <ObserveWorld world="{world}"/>
      <Navigate goal="{goal}"
                position_tolerance_m="0.10"
                route="{route}"
                yaw_tolerance_deg="10.0"/>
    </Sequence>
  </BehaviorTree>

  <!-- Description of Node Models (used by Groot) -->
  <TreeNodesModel>
    <Action ID="Navigate"
            editable="true">
      <input_port name="route"/>
      <input_port name="goal"/>
      <input_port name="position_tolerance_m"
                  default="0.10"/>
      <input_port name="yaw_tolerance_deg"
                  default="10.0"/>
    </Action>
    <Action ID="ObserveWorld"
            editable="true">
      <output_port name="world"/>
    </Action>
  </TreeNodesModel>

</root>
"""


def test_a_groot2_style_file_loads_and_ticks_unchanged():
    """Groot2 writes one attribute per line, untyped model ports with defaults, ``editable`` models after the
    trees and no main_tree_to_execute for a single tree."""
    from namo_bt.bt.substitution import Rule, Substitution

    tree = load(GROOT2_FILE, "groot2.xml", substitution=Substitution([Rule("instant", category="skill")]))
    assert tree.main_tree == "GrootEdited"
    tree.root.tick_once()
    assert tree.root.status == py_trees.common.Status.SUCCESS


@pytest.mark.parametrize("name", ["mission", "plan_then_execute", "two_attempts"])
def test_shipped_trees_load(name: str):
    tree = load_tree(name, REGISTRY)
    assert {"ObserveWorld", "DecideDetourOrInteract", "Navigate"} <= {n.node_id for n in tree.nodes}


def test_two_attempts_remaps_the_deviation_per_instance():
    tree = load_tree("two_attempts", REGISTRY)
    strict, lenient = [n.behaviour.ports.get("tolerance_m") for n in tree.nodes if n.node_id == "WorldConsistent"]
    assert (strict, lenient) == (pytest.approx(0.15), pytest.approx(0.30))
    assert not tree.keys.declared()                       # only literals were remapped
    mission = load_tree(tree_path("mission"), REGISTRY)
    assert binding(mission, "WorldConsistent").get("tolerance_m") == pytest.approx(0.15)   # the model's default
