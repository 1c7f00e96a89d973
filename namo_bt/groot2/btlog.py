"""Groot2 replay files (``.btlog``, BehaviorTree.CPP's FileLogger2 format): written from a snapshot log,
read back for `namo-bt replay`.

Format, from BT.CPP's ``bt_file_logger_v2.h`` (MIT): a little-endian int32 N, N bytes of tree XML (with
``_uid`` and ``_fullpath``), an int64 first timestamp (µs since the epoch), then one uint64 per
transition with the bit fields (lowest bits first) ``timestamp_usec:45`` (since the first timestamp),
``node_uid:16`` and ``status:3`` (0 IDLE, 1 RUNNING, 2 SUCCESS, 3 FAILURE, 4 SKIPPED).

The snapshot log's tick times are mission seconds; the first timestamp is the log file's modification
time minus the mission's duration (the snapshot log carries no wall-clock time).
"""

from __future__ import annotations

import struct
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace
from typing import Any

from namo_bt.bt.snapshot import read_log
from namo_bt.errors import UserError
from namo_bt.groot2.model import GrootTree, groot_tree
from namo_bt.groot2.protocol import PY_TREES_STATUS, NodeStatus

_TS_BITS, _UID_BITS, _STATUS_BITS = 45, 16, 3


def pack_transition(usec: int, uid: int, status: int) -> bytes:
    value = (usec & ((1 << _TS_BITS) - 1)) | (uid << _TS_BITS) | ((status & 0b111) << (_TS_BITS + _UID_BITS))
    return struct.pack("<Q", value)


def unpack_transition(data: bytes) -> tuple[int, int, int]:
    (value,) = struct.unpack("<Q", data)
    return (value & ((1 << _TS_BITS) - 1), (value >> _TS_BITS) & 0xFFFF,
            (value >> (_TS_BITS + _UID_BITS)) & 0b111)


def _model_from_header(header: dict[str, Any]) -> GrootTree:
    """The Groot2 model of the logged tree (its file must still be there and match the node table)."""
    nodes = [SimpleNamespace(path=n["path"], node_id=n["id"], name=n["name"], behaviour=None) for n in header["nodes"]]
    return groot_tree(SimpleNamespace(file=header.get("file", ""), main_tree=header.get("main_tree", "MainTree"),
                                      nodes=nodes))


def write_btlog(snapshot_log: str | Path, out: str | Path) -> int:
    """Convert a snapshot log into a ``.btlog``; returns the number of transitions written."""
    header, ticks = read_log(snapshot_log)
    model = _model_from_header(header)
    uids_of: dict[str, list[int]] = {}
    for node in model.nodes:                  # a SubTree node follows its subtree's root
        uids_of.setdefault(node.path, []).append(node.uid)
    duration = float(ticks[-1].get("t", 0.0)) if ticks else 0.0
    first_usec = int((Path(snapshot_log).stat().st_mtime - duration) * 1e6)
    xml = model.to_xml().encode("utf-8")
    body = bytearray(struct.pack("<i", len(xml)) + xml + struct.pack("<q", first_usec))
    count = 0
    for rec in ticks:
        usec = int(float(rec.get("t", 0.0)) * 1e6)
        for path, status in (rec.get("status") or {}).items():
            code = PY_TREES_STATUS.get(status, NodeStatus.IDLE).value
            for uid in uids_of.get(path, []):
                body += pack_transition(usec, uid, code)
                count += 1
    try:
        Path(out).write_bytes(bytes(body))
    except OSError as exc:
        raise UserError(f"{out}: cannot write the Groot2 log ({exc.strerror})") from None
    return count


@dataclass
class BtLog:
    xml: str
    first_usec: int
    transitions: list[tuple[int, int, int]]        # (usec since first, uid, status)

    def nodes(self) -> list[dict[str, Any]]:
        """The node table (path, parent, id, name, kind, uid) read from the XML, subtrees expanded."""
        root = ET.fromstring(self.xml)
        trees = {bt.attrib.get("_fullpath", ""): bt for bt in root.findall("BehaviorTree")}
        main = trees.get("")
        if main is None:
            raise ValueError("no main BehaviorTree (_fullpath=\"\")")
        out: list[dict[str, Any]] = []

        def walk(el: ET.Element, parent: str) -> None:
            label = el.attrib.get("name") or el.attrib.get("ID", el.tag)
            path = f"{parent}/{label}"
            out.append({"path": path, "parent": parent, "id": el.attrib.get("ID", el.tag), "name": label,
                        "kind": "SubTree" if el.tag == "SubTree" else el.tag, "uid": int(el.attrib["_uid"])})
            if el.tag == "SubTree":
                sub = trees.get(el.attrib.get("_fullpath", ""))
                children = list(sub) if sub is not None else []
            else:
                children = list(el)
            for child in children:
                walk(child, path)

        for child in main:
            walk(child, main.attrib.get("ID", "MainTree"))
        return out


def read_btlog(path: str | Path) -> BtLog:
    """Parse a ``.btlog`` (UserError on a missing, truncated or garbled file)."""
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise UserError(f"{path}: cannot read the Groot2 log ({exc.strerror})") from None
    if len(data) < 12:
        raise UserError(f"{path}: not a Groot2 log (too short)")
    (size,) = struct.unpack_from("<i", data, 0)
    if size <= 0 or 4 + size + 8 > len(data) or (len(data) - 12 - size) % 8:
        raise UserError(f"{path}: not a Groot2 log (bad XML size or truncated transitions)")
    xml = data[4:4 + size].decode("utf-8", "replace")
    if "<!DOCTYPE" in xml or "<!ENTITY" in xml:
        raise UserError(f"{path}: the Groot2 log's tree XML declares a DOCTYPE/entities (refused)")
    try:
        ET.fromstring(xml)
    except ET.ParseError as exc:
        raise UserError(f"{path}: the Groot2 log's tree XML is not valid ({exc})") from None
    (first,) = struct.unpack_from("<q", data, 4 + size)
    start = 12 + size
    transitions = [unpack_transition(data[i:i + 8]) for i in range(start, len(data), 8)]
    return BtLog(xml, first, transitions)


BT_STATUS_NAMES = {0: "INVALID", 1: "RUNNING", 2: "SUCCESS", 3: "FAILURE", 4: "SKIPPED"}


def replay_text(log: BtLog, ascii_only: bool = False) -> str:
    """What `namo-bt replay FILE.btlog` prints: one line per timestamp with its transitions, then the
    final tree (statuses as our INVALID/RUNNING/SUCCESS/FAILURE; SKIPPED shows as INVALID)."""
    from namo_bt.bt.render import text_tree

    try:
        nodes = log.nodes()
    except (ValueError, KeyError) as exc:
        raise UserError(f"the Groot2 log's tree XML has no usable node table ({exc})") from None
    by_uid = {n["uid"]: n for n in nodes}
    lines: list[str] = []
    status: dict[str, str] = {}
    groups: dict[int, list[str]] = {}
    for usec, uid, code in log.transitions:
        node = by_uid.get(uid)
        if node is None:
            continue
        name = BT_STATUS_NAMES.get(code, "INVALID")
        status[node["path"]] = name if name != "SKIPPED" else "INVALID"
        groups.setdefault(usec, []).append(f"{node['name']}={name}")
    for usec, changes in groups.items():
        lines.append(f"t={usec / 1e6:9.3f}  " + ", ".join(changes))
    lines.append("")
    lines.append(text_tree(nodes, status, ascii_only))
    return "\n".join(lines)
