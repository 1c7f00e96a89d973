"""Loader: registry-only node resolution, typed ports, errors naming file/line/node; fuzzing."""

from __future__ import annotations

import re

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from namo_bt.trees import tree_path

from namo_bt.bt.loader import LoadError, load_tree, load_tree_bytes
from namo_bt.bt.substitution import Rule, Substitution
from namo_bt.nodes import default_registry

REGISTRY = default_registry()
MISSION = tree_path("mission").read_bytes()

NAV_MODEL = """<TreeNodesModel><Action ID="Navigate"><input_port name="route"/><input_port name="goal"/>
<input_port name="position_tolerance_m"/><input_port name="yaw_tolerance_deg"/></Action></TreeNodesModel>"""


def load(body: str, model: str = NAV_MODEL, **kw):
    xml = f'<root BTCPP_format="4">\n<BehaviorTree ID="T">\n{body}\n</BehaviorTree>\n{model}\n</root>'
    return load_tree_bytes(xml.encode(), "t.xml", REGISTRY, **kw)


def test_mission_tree_loads_from_trees_dir():
    tree = load_tree("mission", REGISTRY)
    assert tree.main_tree == "MainTree"
    assert tree.file.endswith("trees/mission.xml")
    ids = {n.node_id for n in tree.nodes}
    assert {"DecideDetourOrInteract", "ExpandDependenciesLLM", "ForEachRelocation", "PushWithSwitching",
            "RateLimitedReplan", "ReactiveSequence", "Timeout", "RetryUntilSuccessful", "IfThenElse"} <= ids
    assert len({n.path for n in tree.nodes}) == len(tree.nodes)


@pytest.mark.parametrize(("body", "line", "node", "message"), [
    ('<Navigate name="N" speed="3"/>', 3, "<Navigate> 'N'", "unknown port(s) speed"),
    ('<Navigate position_tolerance_m="fast"/>', 3, "<Navigate>", "expects a float"),
    ('<Navigate route="{no_such_key}"/>', 3, "<Navigate>", "reads blackboard key 'no_such_key', which no node writes"),
    ('<Navigate route="{goal}"/>', 3, "<Navigate>", "has type list[Pose2] but key 'goal' holds Pose2"),
    ('<Navigate route="a,b"/>', 3, "<Navigate>", "must be a blackboard reference"),
    ('<Sequence>\n<Teleport/>\n</Sequence>', 4, "<Teleport>", "unknown node type 'Teleport'"),
    ('<Retry num_attempts="0"><Navigate/></Retry>', 3, "<Retry>", "must be >= 1"),
    ('<Retry><Navigate/></Retry>', 3, "<Retry>", "missing required port 'num_attempts'"),
    ('<Inverter/>', 3, "<Inverter>", "needs exactly 1 child, has 0"),
    ('<Navigate><Navigate/></Navigate>', 3, "<Navigate>", "needs no children"),
    ('<Navigate _skipIf="x &gt; 1"/>', 3, "<Navigate>", "_skipIf is BT.CPP scripting"),
    ('<Action ID="Sequence"/>', 3, "<Sequence>", "written as <Action> but registered as Control"),
    ('<SubTree ID="T"/>', 3, "<SubTree> 'T'", "recursive subtree: T -> T"),
    ('<SubTree ID="Nope"/>', 3, "<SubTree> 'Nope'", "no BehaviorTree with ID 'Nope'"),
    ('<IsStrategy expected="teleport"/>', 3, "<IsStrategy>", "must be one of"),
])
def test_errors_name_file_line_and_node(body, line, node, message):
    model = NAV_MODEL.replace("</TreeNodesModel>", '<Condition ID="IsStrategy"><input_port name="strategy"/>'
                              '<input_port name="expected"/></Condition></TreeNodesModel>')
    with pytest.raises(LoadError) as err:
        load(body, model)
    text = str(err.value)
    assert text.startswith(f"t.xml:{line}: {node}: "), text
    assert message in text


def test_the_model_is_optional_but_must_agree_with_the_registry():
    tree = load("<Navigate/>", model="")          # BT.CPP does not require a <TreeNodesModel>
    assert tree.nodes[0].node_id == "Navigate"
    bad = '<TreeNodesModel><Action ID="Navigate"><input_port name="route"/></Action></TreeNodesModel>'
    with pytest.raises(LoadError, match=r"t\.xml:5: <Navigate>: the model's ports \[route\(input\)\] differ "
                                        r"from the registered ports \[goal\(input\), position_tolerance_m"):
        load("<Navigate/>", model=bad)
    with pytest.raises(LoadError, match="declared in TreeNodesModel but unknown node type 'Laser'"):
        load("<Navigate/>", model=NAV_MODEL.replace("</TreeNodesModel>", '<Action ID="Laser"/></TreeNodesModel>'))
    typed = NAV_MODEL.replace('<input_port name="position_tolerance_m"/>',
                              '<input_port name="position_tolerance_m" type="int"/>')
    with pytest.raises(LoadError, match="port 'position_tolerance_m' is type int in the model but float in the "
                                        "registry"):
        load("<Navigate/>", model=typed)
    bt_cpp = NAV_MODEL.replace('<input_port name="position_tolerance_m"/>',
                               '<input_port name="position_tolerance_m" type="double"/>')
    assert load("<Navigate/>", model=bt_cpp).nodes[0].node_id == "Navigate"    # BT.CPP's spelling of float
    kind = NAV_MODEL.replace('<Action ID="Navigate">', '<Condition ID="Navigate">').replace("</Action>", "</Condition>")
    with pytest.raises(LoadError, match="the model declares a Condition, the registry has a Action"):
        load("<Navigate/>", model=kind)


@pytest.mark.parametrize(("xml", "message"), [
    (b"", "malformed XML"),
    (b"<root", "malformed XML"),
    (b'<!DOCTYPE r [<!ENTITY a "aaaa">]><root BTCPP_format="4"/>', "DOCTYPE"),
    (b'<root BTCPP_format="3"><BehaviorTree ID="T"><Navigate/></BehaviorTree></root>', 'BTCPP_format="4"'),
    (b'<tree BTCPP_format="4"/>', "top element must be <root>"),
    (b'<root BTCPP_format="4"/>', "no <BehaviorTree>"),
    (b'<root BTCPP_format="4"><include path="x.xml"/></root>', "cannot read included file"),
    (b'<root BTCPP_format="4"><include ros_pkg="p" path="x.xml"/></root>', "ros_pkg includes need ROS"),
    (b'<root BTCPP_format="4"><BehaviorTree ID="A"><AlwaysSuccess/></BehaviorTree>'
     b'<BehaviorTree ID="B"><AlwaysSuccess/></BehaviorTree></root>', "set main_tree_to_execute"),
    (b'<root BTCPP_format="4">' + b"<Sequence>" * 80 + b"</Sequence>" * 80 + b"</root>", "nested deeper than"),
])
def test_document_level_errors(xml, message):
    with pytest.raises(LoadError, match=re.escape(message)):
        load_tree_bytes(xml, "t.xml", REGISTRY)


def test_missing_file_is_a_clean_error(tmp_path):
    with pytest.raises(LoadError, match="cannot read tree file"):
        load_tree(tmp_path / "nope.xml", REGISTRY)


def test_substitution_errors():
    with pytest.raises(LoadError, match="no implementation 'laser'"):
        load("<Navigate/>", substitution=Substitution([Rule(impl="laser", match="Navigate")]))
    with pytest.raises(LoadError, match="rule matched no leaf: typo"):
        load("<Navigate/>", substitution=Substitution([Rule(impl="instant", match="Navgate", origin="typo")]))


def test_node_types_only_from_the_registry():
    # a python-looking node name is just an unknown node type: nothing is imported or evaluated
    with pytest.raises(LoadError, match="unknown node type 'os.system'"):
        load('<Action ID="os.system"/>')


def _check(data: bytes) -> None:
    try:
        load_tree_bytes(data, "fuzz.xml", REGISTRY)
    except LoadError as exc:
        assert str(exc).startswith("fuzz.xml")


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.binary(max_size=300) | st.text(alphabet="<>/=\"' {}abcdeRSTquxBTCPP_format4root", max_size=200).map(str.encode))
def test_fuzz_random_input_only_raises_load_errors(data):
    _check(data)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.integers(0, len(MISSION) - 1), st.integers(0, 40),
                          st.sampled_from([b"", b"<", b">", b'"', b"/", b"{", b"}", b"x", b"Sequence", b"="])),
                min_size=1, max_size=4))
def test_fuzz_mutated_mission_only_raises_load_errors(edits):
    data = MISSION
    for pos, cut, insert in edits:
        pos = min(pos, len(data))
        data = data[:pos] + insert + data[pos + cut:]
    _check(data)


def test_an_unknown_declared_encoding_is_a_load_error():
    # found by the fuzz test above: expat raised LookupError for encoding="xUTF-8"
    data = b'<?xml version="1.0" encoding="xUTF-8"?>\n<root BTCPP_format="4"/>'
    with pytest.raises(LoadError, match="malformed XML: unknown encoding"):
        load_tree_bytes(data, "fuzz.xml", REGISTRY)


NAMES = ["Sequence", "Fallback", "ReactiveSequence", "Parallel", "Inverter", "Retry", "Timeout", "Navigate",
         "AlwaysSuccess", "ForEachRelocation", "IfThenElse", "SubTree", "Bogus"]
ATTRS = st.dictionaries(st.sampled_from(["name", "num_attempts", "msec", "ID", "route", "success_count", "_x"]),
                        st.sampled_from(["1", "-1", "0", "abc", "{route}", "{goal}", "T", "", "1e9"]), max_size=2)


@st.composite
def trees(draw, depth=0):
    tag = draw(st.sampled_from(NAMES))
    attrs = draw(ATTRS)
    kids = draw(st.lists(trees(depth + 1), max_size=3)) if depth < 3 else []
    attr_text = "".join(f' {k}="{v}"' for k, v in attrs.items())
    return f"<{tag}{attr_text}>{''.join(kids)}</{tag}>"


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(trees())
def test_fuzz_structured_trees_load_or_fail_cleanly(body):
    xml = f'<root BTCPP_format="4"><BehaviorTree ID="T">{body}</BehaviorTree>{NAV_MODEL}</root>'
    _check(xml.encode())
