"""Publish tree snapshots on Zenoh for live viewers (a :class:`~namo_bt.bt.snapshot.SnapshotLogger` sink).

The key is ``namo_bt.transport.keys.tree_snapshot_key(robot)`` (imported lazily, so the executive
does not need the transport package unless publishing); payloads are the JSON snapshot records.
Publishing is rate-limited: tick records arriving within ``min_interval_s`` of the last put are merged
(statuses, blackboard, messages and poses keep their latest value) and go out together ``min_interval_s``
after the last put (a flusher thread sends them even when the tree stops ticking, e.g. during a long
inline plan), at once when the root leaves RUNNING, and on :meth:`close`. The complete log stays in
``tree.jsonl``; the live stream is for viewers. A queryable on ``tree_latest_key(robot)`` answers
``{"header": ..., "state": ...}`` (the full current state as one tick record), so a viewer started
mid-mission catches up. The session belongs to the caller (open it with
``namo_bt.transport.session.open_session`` and close it); :meth:`close` undeclares both.
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Callable
from typing import Any

from namo_bt.bt.snapshot import merge_tick


def snapshot_key(robot: str) -> str:
    from namo_bt.transport.keys import tree_snapshot_key

    return tree_snapshot_key(robot)


def latest_key(robot: str) -> str:
    from namo_bt.transport.keys import tree_latest_key

    return tree_latest_key(robot)


def _encode(record: dict[str, Any]) -> bytes:
    return json.dumps(record, separators=(",", ":")).encode("utf-8")


class ZenohSnapshotPublisher:
    """Sink that puts snapshot records on the robot's tree-snapshot key, at most one every ``min_interval_s``."""

    def __init__(self, session: Any, robot: str = "namo", key: str | None = None, min_interval_s: float = 0.05,
                 clock: Callable[[], float] = time.monotonic):
        self.key = key or snapshot_key(robot)
        self.min_interval_s, self.clock = min_interval_s, clock
        self.publisher = session.declare_publisher(self.key)
        self.queryable = session.declare_queryable(latest_key(robot), self._on_latest)
        self._lock = threading.Lock()
        self.header: dict[str, Any] | None = None
        self.state: dict[str, Any] | None = None       # every tick so far, merged
        self.pending: dict[str, Any] | None = None     # ticks not yet put, merged
        self._last_put = float("-inf")
        self.puts = 0
        self._put_lock = threading.Lock()             # takes pending and puts it: puts stay in order
        self._wake = threading.Condition(self._lock)
        self._closed = False
        self._flusher = threading.Thread(target=self._flush_loop, name="snapshot-flush", daemon=True)
        self._flusher.start()

    def __call__(self, record: dict[str, Any]) -> None:
        if record.get("type") != "tick":
            with self._put_lock:
                with self._lock:
                    self.header, self.state, self.pending = record, None, None
                self._put(record)
            return
        with self._lock:
            self.state = merge_tick(self.state, record)
            self.pending = merge_tick(self.pending, record)
            due = self.clock() - self._last_put >= self.min_interval_s or record.get("root") != "RUNNING"
            if not due:
                self._wake.notify()
        if due:
            self.flush()

    def _flush_loop(self) -> None:
        """Put pending ticks once ``min_interval_s`` has passed since the last put."""
        with self._lock:
            while not self._closed:
                if self.pending is None:
                    self._wake.wait()
                    continue
                left = self._last_put + self.min_interval_s - self.clock()
                if left > 0:
                    self._wake.wait(timeout=min(left, 1.0))
                    continue
                self._lock.release()
                try:
                    self.flush()
                finally:
                    self._lock.acquire()

    def flush(self) -> None:
        """Put the merged pending ticks now (nothing when none are pending)."""
        with self._put_lock:
            with self._lock:
                pending, self.pending = self.pending, None
            if pending is not None:
                self._put(pending)

    def _put(self, record: dict[str, Any]) -> None:
        self.publisher.put(_encode(record))
        self._last_put = self.clock()
        self.puts += 1

    def _on_latest(self, query: Any) -> None:
        with self._lock:
            payload = _encode({"header": self.header, "state": self.state})
        query.reply(query.key_expr, payload)

    def close(self) -> None:
        self.flush()
        with self._lock:
            self._closed = True
            self._wake.notify()
        self._flusher.join(timeout=2)
        self.queryable.undeclare()
        self.publisher.undeclare()
