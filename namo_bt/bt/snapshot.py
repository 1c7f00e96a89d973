"""Snapshot log: every tick's status changes and blackboard changes, as JSON lines; replay.

The first line is a header (``{"type": "header", "file", "main_tree", "nodes": [...]}``) with the
node table (path, parent, id, name, kind). Each tick adds ``{"type": "tick", "tick", "t", "root",
"status": {path: STATUS}, "bb": {key: value}}`` holding only what changed since the previous tick
(``faults`` when the safety guard caught something, ``msg`` with the nodes' changed feedback messages,
``world`` with the robot and box poses ``{"robot": [x, y, yaw_deg], "boxes": {id: pose}}`` when the
robot service's last observation changed; live viewers draw the map from it). :class:`SnapshotLogger` is an executive hook;
the same records go to every sink (the file, a Zenoh publisher, a list in tests).
:func:`replay_states` rebuilds the full state at every tick from a log.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any

import py_trees

from namo_bt.errors import UserError

Sink = Callable[[dict[str, Any]], None]
_SCALARS = (int, float, str, bool, type(None))
_MISSING = object()


def to_jsonable(value: Any, depth: int = 0) -> Any:
    """A JSON-friendly view of a blackboard value (Pose2 → [x, y, yaw_deg]; unknown → repr)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else repr(value)
    if isinstance(value, _SCALARS):
        return value
    if depth > 4:
        return repr(value)[:200]
    if hasattr(value, "as_deg_list"):
        return [round(v, 4) for v in value.as_deg_list()]
    if callable(getattr(value, "to_json", None)):  # planner objects have their own JSON contract
        try:
            return to_jsonable(value.to_json(), depth + 1)
        except Exception:  # noqa: BLE001 - logging must never break a tick
            return repr(value)[:200]
    if isinstance(value, dict):
        return {str(k): to_jsonable(v, depth + 1) for k, v in list(value.items())[:200]}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v, depth + 1) for v in value[:200]]
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: to_jsonable(getattr(value, f.name), depth + 1) for f in dataclasses.fields(value)}
    if hasattr(value, "tolist"):
        return to_jsonable(value.tolist(), depth + 1)
    return repr(value)[:200]


def header_record(tree: Any) -> dict[str, Any]:
    return {
        "type": "header",
        "file": tree.file,
        "main_tree": tree.main_tree,
        "nodes": [
            {"path": n.path, "parent": n.parent, "id": n.node_id, "name": n.name, "kind": n.kind,
             "category": n.category, "impl": n.impl, "line": n.line}
            for n in tree.nodes
        ],
    }


class JsonlSink:
    """Writes records to a file, one JSON object per line (flushed every ``flush_every`` lines)."""

    def __init__(self, path: str | Path, flush_every: int = 20):
        self.path = Path(path)
        try:
            self.stream: IO[str] = self.path.open("w", encoding="utf-8")
        except OSError as exc:
            raise UserError(f"{self.path}: cannot write snapshot log: {exc.strerror}") from None
        self.flush_every, self.count = flush_every, 0

    def __call__(self, record: dict[str, Any]) -> None:
        self.stream.write(json.dumps(record, separators=(",", ":")) + "\n")
        self.count += 1
        if self.count % self.flush_every == 0:
            self.stream.flush()

    def close(self) -> None:
        self.stream.close()


class SnapshotLogger:
    """Executive hook: diff statuses and blackboard after each tick and send a record to the sinks."""

    def __init__(self, sinks: list[Sink], sim_time: Callable[[], float | None] | None = None):
        self.sinks = sinks
        self.sim_time = sim_time          # backend (simulated) time, recorded as "sim_t" when given
        self.prev_status: dict[str, str] = {}
        self.prev_bb: dict[str, Any] = {}
        self.prev_msg: dict[str, str] = {}
        self.prev_obs: Any = None
        self.faults_seen = 0
        self.started = False

    def _emit(self, record: dict[str, Any]) -> None:
        for sink in self.sinks:
            sink(record)

    def __call__(self, executive: Any) -> None:
        tree = executive.tree
        if not self.started:
            self._emit(header_record(tree))
            self.started = True
        status: dict[str, str] = {}
        prev = self.prev_status
        for info in tree.nodes:
            s = info.behaviour.status.value
            if prev.get(info.path) != s:
                status[info.path] = s
                prev[info.path] = s
        bb: dict[str, Any] = {}
        prev_bb = self.prev_bb
        for key, value in py_trees.blackboard.Blackboard.storage.items():
            old = prev_bb.get(key, _MISSING)
            # values are replaced, not mutated in place, by ports.set(): identity is the change test
            if old is value or (type(old) is type(value) and isinstance(value, _SCALARS) and old == value):
                continue
            prev_bb[key] = value
            bb[key.lstrip("/")] = to_jsonable(value)
        record: dict[str, Any] = {"type": "tick", "tick": executive.ticks, "t": round(executive.clock(), 6),
                                  "root": tree.root.status.value, "status": status, "bb": bb}
        sim_t = self.sim_time() if self.sim_time is not None else None
        if sim_t is not None:
            record["sim_t"] = round(float(sim_t), 6)
        self._add_messages(tree, record)
        self._add_world(executive, record)
        faults = tree.guard.faults
        if len(faults) > self.faults_seen:
            record["faults"] = [str(f) for f in faults[self.faults_seen:]]
            self.faults_seen = len(faults)
        self._emit(record)

    def _add_messages(self, tree: Any, record: dict[str, Any]) -> None:
        msg: dict[str, str] = {}
        for info in tree.nodes:
            text = info.behaviour.feedback_message or ""
            if self.prev_msg.get(info.path, "") != text:
                msg[info.path] = text[:200]
                self.prev_msg[info.path] = text
        if msg:
            record["msg"] = msg

    def _add_world(self, executive: Any, record: dict[str, Any]) -> None:
        """Robot and box poses of the robot service's latest observation (duck-typed: ``.last`` with
        ``.base`` and ``.boxes``), only when a new observation arrived."""
        robot = getattr(executive, "services", {}).get("robot")
        obs = getattr(robot, "last", None)
        if obs is None or obs is self.prev_obs or not hasattr(obs, "base"):
            return
        self.prev_obs = obs
        record["world"] = {"robot": to_jsonable(obs.base),
                           "boxes": to_jsonable(dict(getattr(obs, "boxes", {}) or {}))}


def merge_tick(into: dict[str, Any] | None, record: dict[str, Any]) -> dict[str, Any]:
    """``into`` followed by tick ``record`` as one tick record (the later value of every key wins; faults
    add up). ``into`` is not modified; None starts from ``record``."""
    if into is None:
        merged = dict(record)
        for part in ("status", "bb", "msg"):
            merged[part] = dict(record.get(part, {}))
        merged["faults"] = list(record.get("faults", []))
        return merged
    merged = dict(into)
    for field_name in ("type", "tick", "t", "root"):
        if field_name in record:
            merged[field_name] = record[field_name]
    for part in ("status", "bb", "msg"):
        merged[part] = {**into.get(part, {}), **record.get(part, {})}
    merged["faults"] = list(into.get("faults", [])) + list(record.get("faults", []))
    if "world" in record:
        merged["world"] = record["world"]
    return merged


def read_log(path: str | Path) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """Header and tick records of a snapshot log (UserError on a bad file)."""
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except OSError as exc:
        raise UserError(f"{path}: cannot read snapshot log: {exc.strerror}") from None
    records = []
    for i, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
        except json.JSONDecodeError as exc:
            raise UserError(f"{path}:{i}: not a JSON line ({exc.msg})") from None
        if not isinstance(rec, dict) or rec.get("type") not in ("header", "tick"):
            raise UserError(f"{path}:{i}: not a snapshot record")
        records.append(rec)
    if not records or records[0]["type"] != "header":
        raise UserError(f"{path}: snapshot log has no header line")
    return records[0], [r for r in records[1:] if r["type"] == "tick"]


@dataclasses.dataclass
class ReplayState:
    """Full state after one tick."""

    tick: int
    t: float
    root: str
    status: dict[str, str]
    blackboard: dict[str, Any]
    changed: dict[str, str]
    faults: list[str]
    sim_t: float | None = None                          # backend time (logs written since it was recorded)
    bb_changed: dict[str, Any] = dataclasses.field(default_factory=dict)
    bb_before: dict[str, Any] = dataclasses.field(default_factory=dict)   # changed keys' previous values
    messages: dict[str, str] = dataclasses.field(default_factory=dict)


def replay_states(header: dict[str, Any], ticks: list[dict[str, Any]]) -> Iterator[ReplayState]:
    """Apply the per-tick diffs in order."""
    status = {n["path"]: "INVALID" for n in header["nodes"]}
    bb: dict[str, Any] = {}
    msg: dict[str, str] = {}
    for rec in ticks:
        status.update(rec.get("status", {}))
        before = {k: bb.get(k) for k in rec.get("bb", {})}
        bb.update(rec.get("bb", {}))
        msg.update(rec.get("msg", {}))
        sim_t = rec.get("sim_t")
        yield ReplayState(int(rec.get("tick", 0)), float(rec.get("t", 0.0)), str(rec.get("root", "")),
                          dict(status), dict(bb), dict(rec.get("status", {})), list(rec.get("faults", [])),
                          float(sim_t) if sim_t is not None else None, dict(rec.get("bb", {})), before,
                          {k: v for k, v in msg.items() if v})
