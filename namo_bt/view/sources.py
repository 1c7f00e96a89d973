"""Where the viewer's records come from: a recorded run (``tree.jsonl`` or its run directory) or a live
mission on Zenoh (its ``tree/snapshot`` stream, caught up through the ``tree/latest`` query).

Every source fills a :class:`~namo_bt.view.store.SnapshotStore`. Bad input (a missing or garbled log,
nothing answering at an endpoint) raises :class:`~namo_bt.errors.UserError`.
"""

from __future__ import annotations

import json
import threading
import time
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path
from typing import Any

from namo_bt.bt.snapshot import read_log
from namo_bt.errors import UserError
from namo_bt.view.store import SnapshotStore


class SourceKind(StrEnum):
    LOG = "log"            # a tree.jsonl file
    RUN_DIR = "run-dir"    # a `namo-bt run` output directory
    ZENOH = "zenoh"        # a Zenoh endpoint of a running mission


def classify(source: str) -> SourceKind:
    """Which kind of source ``source`` names (UserError when it is none of them)."""
    path = Path(source)
    if path.is_dir():
        return SourceKind.RUN_DIR
    if path.is_file():
        return SourceKind.LOG
    from namo_bt.transport.session import check_endpoint

    try:
        check_endpoint(source)
    except ValueError:
        raise UserError(f"{source}: not a tree.jsonl, a run directory or a Zenoh endpoint "
                        f"(e.g. tcp/192.168.1.20:7447)") from None
    return SourceKind.ZENOH


def _report_summary(run_dir: Path) -> dict[str, Any] | None:
    try:
        report = json.loads((run_dir / "report.json").read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return None
    keys = ("scene", "status", "success", "reason", "sim_time_s", "wall_time_s", "replans", "llm_calls",
            "contact_switches", "plan_history")
    return {k: report.get(k) for k in keys if k in report}


def load_recorded(store: SnapshotStore, source: str) -> None:
    """Fill ``store`` from a tree.jsonl or a run directory holding one."""
    path = Path(source)
    log_path = path / "tree.jsonl" if path.is_dir() else path
    if path.is_dir() and not log_path.is_file():
        raise UserError(f"{path}: no tree.jsonl in this run directory")
    header, ticks = read_log(log_path)
    if not ticks:
        raise UserError(f"{log_path}: no ticks recorded")
    store.meta.update(source=str(log_path), live=False, report=_report_summary(log_path.parent))
    store.add(header)
    for rec in ticks:
        store.add(rec)


@dataclass
class ZenohSource:
    """Follow a live mission: subscribe to its snapshots, then catch up with one ``tree/latest`` query.

    Ticks that arrive before the catch-up reply are held back and replayed after it (those the reply
    already covers are dropped), so the store always starts with a header.
    """

    store: SnapshotStore
    endpoint: str
    robot: str = "namo"
    listen: bool = False

    def start(self, timeout_s: float = 5.0) -> None:
        from namo_bt.transport import keys
        from namo_bt.transport.session import open_session

        try:
            keys.check_robot_name(self.robot)
            self.session = open_session(listen=[self.endpoint]) if self.listen else open_session(connect=[self.endpoint])
        except Exception as exc:  # noqa: BLE001 - zenoh raises its own error type for a bad endpoint
            raise UserError(f"{self.endpoint}: cannot open a Zenoh session ({exc})") from None
        self._lock = threading.Lock()
        self._held: list[dict[str, Any]] | None = []
        self.store.meta.update(source=f"{self.endpoint} (robot {self.robot})", live=True, report=None)
        self.subscriber = self.session.declare_subscriber(keys.tree_snapshot_key(self.robot), self._on_sample)
        if not self._catch_up(keys.tree_latest_key(self.robot), timeout_s):
            self.close()
            raise UserError(f"{self.endpoint}: no mission answered on {keys.tree_latest_key(self.robot)} within "
                            f"{timeout_s:g} s (is `namo-bt run` running there, with --robot {self.robot}?)")

    def _catch_up(self, key: str, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for reply in self.session.get(key, timeout=min(1.0, max(0.1, deadline - time.monotonic()))):
                if reply.ok is None:
                    continue
                latest = json.loads(reply.ok.payload.to_bytes())
                self._replay_held(latest.get("header"), latest.get("state"))
                return True
            time.sleep(0.1)
        return False

    def _replay_held(self, header: dict[str, Any] | None, state: dict[str, Any] | None) -> None:
        with self._lock:
            held, self._held = self._held or [], None
            if header is not None:
                self.store.add(header)
                if state is not None:
                    self.store.add(state)
            newest = state.get("tick", -1) if state else -1
            for rec in held:
                if rec.get("type") == "header" or rec.get("tick", 0) > newest:
                    self.store.add(rec)

    def _on_sample(self, sample: Any) -> None:
        try:
            record = json.loads(sample.payload.to_bytes())
        except (ValueError, UnicodeDecodeError):
            return
        if not isinstance(record, dict):
            return
        with self._lock:
            if self._held is not None:
                self._held.append(record)
                return
        self.store.add(record)

    def close(self) -> None:
        session = getattr(self, "session", None)
        if session is not None:
            session.close()
            self.session = None
