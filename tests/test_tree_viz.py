"""Visualisation: `namo-bt tree` text/SVG/PNG, snapshot log + `namo-bt replay`, live view, Zenoh snapshots."""

from __future__ import annotations

import io
import json
import socket
import time
import xml.etree.ElementTree as ET

import pytest
from tree_helpers import mission, relocation

from namo_bt.bt.live import LiveView
from namo_bt.bt.publish import ZenohSnapshotPublisher
from namo_bt.bt.service import ScriptedPlanningService
from namo_bt.bt.snapshot import JsonlSink, SnapshotLogger, read_log, replay_states
from namo_bt.cli.main import main
from namo_bt.nodes import default_registry


def test_tree_cli_prints_and_renders(tmp_path, capsys):
    svg, png = tmp_path / "m.svg", tmp_path / "m.png"
    assert main(["tree", "mission", "--svg", str(svg), "--png", str(png), "--keys"]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[0] == "ReplanGuard <RateLimitedReplan>"
    assert "│       │           └── Push <PushWithSwitching>" in out
    assert "│       │       │       └── SwitchContact" in out    # a contact switch between face segments
    assert "relocation_index" in out  # --keys
    root = ET.parse(svg).getroot()
    texts = [t.text for t in root.iter("{http://www.w3.org/2000/svg}text")]
    assert "LLMDependencyExpansion" in texts and "Push" in texts
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


def test_tree_cli_ascii_and_swap(capsys):
    assert main(["tree", "mission", "--ascii", "--swap", "Push=failure"]) == 0
    out = capsys.readouterr().out
    assert "`-- Push <PushWithSwitching>  [failure]" in out
    assert all(ord(ch) < 128 for ch in out)


def test_tree_cli_errors_are_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.xml"
    bad.write_text('<root BTCPP_format="4">\n<BehaviorTree ID="T">\n<Teleport/>\n</BehaviorTree></root>')
    assert main(["tree", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"namo-bt tree: error: {bad}:3: <Teleport>: unknown node type 'Teleport' (not in the registry)"
    rules = tmp_path / "rules.yaml"
    rules.write_text("swap: [1, 2]\n")
    assert main(["tree", "mission", "--substitute", str(rules)]) == 2
    assert "swap[0]: expected keys" in capsys.readouterr().err


@pytest.fixture
def logged_run(tmp_path):
    log = tmp_path / "run.jsonl"
    sink = JsonlSink(log)
    m = mission(ScriptedPlanningService(strategies=["namo"], blockers=["o1"], relocations=[[relocation("o1")]]),
                script={"Push": ["RRS"]}, hooks=[SnapshotLogger([sink])])
    out = m.run()
    sink.close()
    assert out.status == "SUCCESS"
    return log, m


def test_snapshot_log_records_every_tick_and_replays(logged_run):
    log, m = logged_run
    header, ticks = read_log(log)
    assert [n["path"] for n in header["nodes"]] == [n.path for n in m.tree.nodes]
    assert [t["tick"] for t in ticks] == list(range(1, m.executive.ticks + 1))
    push = next(n.path for n in m.tree.nodes if n.name == "Push")
    # two face segments: the first push runs two ticks, the second succeeds in one (SUCCESS again)
    assert [t["status"].get(push) for t in ticks] == ["RUNNING", None, "SUCCESS", None]
    switch = next(n.path for n in m.tree.nodes if n.name == "SwitchContact")
    assert [t["status"].get(switch) for t in ticks] == ["INVALID", None, None, "SUCCESS"]   # the switch is a visit
    assert [t["bb"].get("segment_index") for t in ticks] == [0, None, 1, None]
    assert ticks[0]["bb"]["strategy"] == "namo" and ticks[0]["bb"]["blockers"] == ["o1"]
    states = list(replay_states(header, ticks))
    assert states[1].status[push] == "RUNNING" and states[-1].root == "SUCCESS"


def test_replay_cli(logged_run, capsys, tmp_path):
    log, _ = logged_run
    assert main(["replay", str(log)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("legend: tick = executive tick; t = backend (simulated) time")
    lines = [line for line in out.splitlines() if line.startswith("tick ") and "root=" in line]
    assert [line.split()[1] for line in lines] == ["1", "3", "4"]   # tick 2 changed nothing: not shown
    assert "Push=S" in lines[1] and "SwitchContact=S" in lines[2] and "(3 of 4 ticks changed something" in out
    assert "+strategy" in lines[0] and "[plan]" not in lines[0]     # the scripted service writes no plan
    assert main(["replay", str(log), "--all"]) == 0
    assert [ln.split()[1] for ln in capsys.readouterr().out.splitlines() if ln.startswith("tick ")][:3] == \
        ["1", "2", "3"]
    assert main(["replay", str(log), "--at", "2", "--svg", str(tmp_path / "t2.svg")]) == 0
    out = capsys.readouterr().out
    assert "tick 2  t=" in out and "root RUNNING" in out and "* Push <PushWithSwitching>" in out
    assert 'stroke="#1565c0"' in (tmp_path / "t2.svg").read_text()  # the running push is drawn blue
    assert main(["replay", str(log), "--step"]) == 0                 # no terminal: every change, in order
    assert capsys.readouterr().out.count("blackboard (* = written this tick):") == 3
    assert main(["replay", str(log), "--at", "99"]) == 2


def test_replay_step_jumps_to_changes_and_events():
    from namo_bt.bt.snapshot import ReplayState
    from namo_bt.cli.replay import walk

    def state(tick, changed=None, bb=None, before=None):
        return ReplayState(tick, float(tick), "RUNNING", {}, {}, changed or {}, [], float(tick) / 10, bb or {},
                           before or {})

    states = [state(1, bb={"plan": {}}), state(2), state(3, changed={"a/Push": "RUNNING"}),
              state(4, bb={"contact_mode": ["front", "C"]}, before={"contact_mode": None}),          # contact
              state(5, changed={"a/IsStrategy": "FAILURE"}),                                         # a "no"
              state(6, bb={"contact_mode": ["front", "L"]}, before={"contact_mode": ["front", "C"]}),  # a switch
              state(7, changed={"a/Push": "FAILURE"})]
    acting = frozenset({"a/Push"})
    assert [s.tick for s in walk(states, iter(["", "", "", "", "", "", "q"]), acting)] == [1, 3, 4, 5, 6, 7]
    assert [s.tick for s in walk(states, iter(["e", "e", "q"]), acting)] == [1, 6, 7]    # switch, then failure


def test_live_view_draws_each_frame():
    stream = io.StringIO()
    m = mission(ScriptedPlanningService(strategies=["navigation-only"]), hooks=[LiveView(stream)])
    assert m.run().status == "SUCCESS"
    text = stream.getvalue()
    assert "tick 1  root SUCCESS" in text
    assert "✔ NavigateDetour <Navigate>" in text and "strategy: navigation-only" in text


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_snapshots_published_on_zenoh():
    from namo_bt.transport.keys import tree_snapshot_key
    from namo_bt.transport.session import open_session

    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    viewer = open_session(listen=[endpoint])
    executive_session = open_session(connect=[endpoint])
    try:
        subscriber = viewer.declare_subscriber(tree_snapshot_key("namo"))
        publisher = ZenohSnapshotPublisher(executive_session, robot="namo")
        deadline = time.monotonic() + 5
        received = []
        while not received and time.monotonic() < deadline:  # wait until the peers are connected
            publisher({"type": "header", "probe": True})
            time.sleep(0.05)
            while (sample := subscriber.try_recv()) is not None:
                received.append(json.loads(sample.payload.to_bytes()))
        assert received, "no snapshot arrived over zenoh"
        m = mission(ScriptedPlanningService(strategies=["navigation-only"]), hooks=[SnapshotLogger([publisher])])
        assert m.run().status == "SUCCESS"
        records = []
        deadline = time.monotonic() + 5
        while len(records) < 2 and time.monotonic() < deadline:
            sample = subscriber.try_recv()
            if sample is None:
                time.sleep(0.02)
                continue
            rec = json.loads(sample.payload.to_bytes())
            if not rec.get("probe"):
                records.append(rec)
        assert [r["type"] for r in records] == ["header", "tick"]
        assert records[1]["root"] == "SUCCESS"
        publisher.close()
        subscriber.undeclare()
    finally:
        executive_session.close()
        viewer.close()


def test_generated_model_round_trips_into_the_mission_file(capsys):
    import re

    from namo_bt.trees import tree_path

    from namo_bt.bt.loader import load_tree_bytes

    assert main(["tree", "mission", "--model"]) == 0
    model = capsys.readouterr().out.split("\n\n")[-1].strip()
    assert model.startswith("<TreeNodesModel>") and '<Action ID="PushWithSwitching">' in model
    text = tree_path("mission").read_text()
    regenerated = re.sub(r"<TreeNodesModel>.*</TreeNodesModel>", model, text, flags=re.S)
    assert regenerated == text                      # the file carries exactly the generated model
    tree = load_tree_bytes(regenerated.encode(), "regenerated.xml", default_registry())
    assert len(tree.nodes) == 34


def _model_entries(model: ET.Element) -> dict:
    """(kind, ID) -> {port: (direction tag, type, default)} of a <TreeNodesModel> element."""
    return {(decl.tag, decl.get("ID")): {p.get("name"): (p.tag, p.get("type"), p.get("default"))
                                         for p in decl if p.tag.endswith("_port")}
            for decl in model}


def test_the_mission_files_model_is_the_one_the_registry_generates(capsys):
    from namo_bt.trees import tree_path

    assert main(["tree", "mission", "--model"]) == 0
    generated = ET.fromstring(capsys.readouterr().out.split("\n\n")[-1].strip())
    in_file = ET.parse(tree_path("mission")).getroot().find("TreeNodesModel")
    assert _model_entries(in_file) == _model_entries(generated)
