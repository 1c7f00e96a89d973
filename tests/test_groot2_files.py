"""Groot2 files: the ``.btlog`` replay log (read by a reader written here from BT.CPP's FileLogger2
format, not by namo_bt.groot2.btlog) and a tree saved by Groot2's editor loading unchanged."""

from __future__ import annotations

import re
import struct
import xml.etree.ElementTree as ET

import pytest
from mission_helpers import namo_bt
from namo_bt.trees import tree_path
from view_helpers import recorded_mission_log

from namo_bt.bt.loader import load_tree
from namo_bt.bt.snapshot import read_log, replay_states
from namo_bt.errors import UserError
from namo_bt.groot2.btlog import read_btlog, write_btlog
from namo_bt.nodes import default_registry

BT_CODES = {"INVALID": 0, "RUNNING": 1, "SUCCESS": 2, "FAILURE": 3}


def _read_filelogger2(data: bytes) -> tuple[str, int, list[tuple[int, int, int]]]:
    """int32 XML size, XML, int64 first timestamp, then uint64 transitions: ts:45 | uid:16 | status:3."""
    (size,) = struct.unpack_from("<i", data, 0)
    xml = data[4:4 + size].decode()
    (first,) = struct.unpack_from("<q", data, 4 + size)
    out = []
    for (word,) in struct.iter_unpack("<Q", data[12 + size:]):
        out.append((word & (2**45 - 1), (word >> 45) & 0xFFFF, word >> 61))
    return xml, first, out


@pytest.fixture
def logged(tmp_path):
    return recorded_mission_log(tmp_path)


def test_btlog_matches_the_snapshot_log(logged, tmp_path):
    out = tmp_path / "tree.btlog"
    count = write_btlog(logged, out)
    xml, first, transitions = _read_filelogger2(out.read_bytes())
    assert len(transitions) == count > 20
    assert first > 1_600_000_000 * 10**6                      # µs since the epoch
    root = ET.fromstring(xml)
    uid_name = {int(el.attrib["_uid"]): el.attrib.get("name") or el.attrib["_fullpath"]
                for el in root.iter() if "_uid" in el.attrib}
    assert {uid for _, uid, _ in transitions} <= set(uid_name)
    stamps = [t for t, _, _ in transitions]
    assert stamps == sorted(stamps)
    # the last transition of every named node is its final status in the snapshot log
    header, ticks = read_log(logged)
    final = list(replay_states(header, ticks))[-1].status
    last: dict[int, int] = {}
    for _, uid, status in transitions:
        last[uid] = status
    name_status = {n["name"]: BT_CODES[final[n["path"]]] for n in header["nodes"]}
    for uid, status in last.items():
        if uid_name[uid] in name_status:
            assert status == name_status[uid_name[uid]], uid_name[uid]
    assert read_btlog(out).transitions == transitions


def test_replay_reads_a_btlog_and_refuses_a_garbled_one(logged, tmp_path):
    out = tmp_path / "tree.btlog"
    write_btlog(logged, out)
    proc = namo_bt("replay", str(out))
    stdout, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert "Push=SUCCESS" in stdout and "✔ NavigateToGoal <Navigate>" in stdout
    bad = tmp_path / "bad.btlog"
    bad.write_bytes(b"\x10\x00\x00\x00<root>")
    proc = namo_bt("replay", str(bad))
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 2 and len(err.strip().splitlines()) == 1 and "not a Groot2 log" in err
    with pytest.raises(UserError):
        read_btlog(tmp_path / "missing.btlog")


def groot2_style(xml: str) -> str:
    """Rewrite a tree file the way Groot2's editor saves it: no comments, one attribute per line with the
    ports first and ``name`` last, ``editable="true"`` on every model, the models after a comment at the
    end, ``main_tree_to_execute`` on its own line, 2-space indentation."""
    root = ET.fromstring(xml)

    def attrs(el: ET.Element) -> list[tuple[str, str]]:
        items = [(k, v) for k, v in el.attrib.items() if k not in ("ID", "name")]
        head = [("ID", el.attrib["ID"])] if "ID" in el.attrib else []
        tail = [("name", el.attrib["name"])] if "name" in el.attrib else []
        return head + sorted(items) + tail

    def write(el: ET.Element, depth: int, lines: list[str]) -> None:
        pad = "  " * depth
        items = attrs(el)
        if el.tag in ("Action", "Condition", "Control", "Decorator", "SubTree") and depth == 2:
            items.append(("editable", "true"))
        text = (el.text or "").strip()
        opening = f"{pad}<{el.tag}"
        if items:
            sep = "\n" + " " * len(opening) + " "
            opening += " " + sep.join(f'{k}="{v}"' for k, v in items)
        if not len(el) and not text:
            lines.append(opening + "/>")
            return
        if not len(el):
            lines.append(f"{opening}>{text}</{el.tag}>")
            return
        lines.append(opening + ">")
        for child in el:
            write(child, depth + 1, lines)
        lines.append(f"{pad}</{el.tag}>")

    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f'<root BTCPP_format="4"\n      main_tree_to_execute="{root.attrib.get("main_tree_to_execute", "MainTree")}">']
    for bt in root.findall("BehaviorTree"):
        write(bt, 1, lines)
        lines.append("")
    lines.append("  <!-- Description of Node Models (used by Groot) -->")
    models = root.find("TreeNodesModel")
    if models is not None:
        write(models, 1, lines)
    lines += ["", "</root>", ""]
    return "\n".join(lines)


def test_a_tree_saved_by_groot2_loads_unchanged(tmp_path):
    original = tree_path("mission")
    saved = tmp_path / "mission_groot2.xml"
    saved.write_text(groot2_style(original.read_text()))
    text = saved.read_text()
    assert "editable=\"true\"" in text and "_uid" not in text and "_fullpath" not in text
    assert re.search(r'\n\s+name="ReplanGuard"/?>', text)          # name after the ports, on its own line
    a, b = load_tree(original, default_registry()), load_tree(saved, default_registry())
    assert [(n.path, n.node_id, n.name, n.kind, n.category) for n in a.nodes] == \
           [(n.path, n.node_id, n.name, n.kind, n.category) for n in b.nodes]
