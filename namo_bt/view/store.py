"""The viewer's copy of one mission's snapshot log: filled by a source, read by many HTTP clients.

A producer (an executive hook, a Zenoh subscriber, a file) calls :meth:`SnapshotStore.add` with the
snapshot records (header, then ticks; see ``namo_bt.bt.snapshot``). Readers call :meth:`read` with how
many records they already hold and get the rest, waiting a bounded time for news (long polling). The
producer never waits for a reader: ``add`` only appends under a lock and wakes the waiters; at most
``max_waiters`` readers wait at once (the others get an immediate answer), and memory is bounded by
folding the oldest records into a merged ``base`` record once more than ``max_records`` are held.
Timeline events are derived by the readers, not the producer (see :mod:`namo_bt.view.events`).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from typing import Any

from namo_bt.bt.snapshot import merge_tick
from namo_bt.view.events import EventDeriver


@dataclass
class ReadResult:
    """What a reader gets: records ``offset + len(...)`` onwards of generation ``gen``."""

    gen: int
    header: dict[str, Any] | None
    base: dict[str, Any] | None          # merged records before ``offset`` (None when none were dropped)
    offset: int                          # global index of records[0]
    records: list[dict[str, Any]]
    events: list[dict[str, Any]]
    next: int                            # the index to ask for next time
    reset: bool                          # the reader's copy is stale: replace it
    ended: bool                          # the root finished (SUCCESS/FAILURE) in the last record

    def to_json(self) -> dict[str, Any]:
        return {"gen": self.gen, "header": self.header, "base": self.base, "offset": self.offset,
                "records": self.records, "events": self.events, "next": self.next, "reset": self.reset,
                "ended": self.ended}


@dataclass
class SnapshotStore:
    """Thread-safe, bounded header + tick records of the mission on view."""

    max_records: int = 100_000
    fold_chunk: int = 2_000
    max_waiters: int = 32
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self._cond = threading.Condition()
        self._waiters = threading.BoundedSemaphore(self.max_waiters)
        self.gen = 0
        self.header: dict[str, Any] | None = None
        self.records: list[dict[str, Any]] = []
        self.offset = 0
        self.base: dict[str, Any] | None = None
        self._events = EventDeriver()
        self.adds = 0

    # -- producer side -----------------------------------------------------------------------------
    def add(self, record: dict[str, Any]) -> None:
        """Append one snapshot record (a header starts a new generation). Never blocks on readers."""
        with self._cond:
            self.adds += 1
            if record.get("type") == "header":
                self.gen += 1
                self.header, self.records, self.offset, self.base = record, [], 0, None
                self._events = EventDeriver({n.get("path", ""): n.get("kind", "") for n in record.get("nodes", [])})
            elif self.header is not None:
                self.records.append(record)
                if len(self.records) > self.max_records:
                    self._fold(self.fold_chunk)
            self._cond.notify_all()

    __call__ = add          # a SnapshotLogger sink

    def _fold(self, n: int) -> None:
        self._events.advance(self.records, self.offset, self.offset + n)   # keep the dropped ticks' events
        for rec in self.records[:n]:
            self.base = merge_tick(self.base, rec)
        del self.records[:n]
        self.offset += n

    # -- reader side -------------------------------------------------------------------------------
    @property
    def size(self) -> int:
        """Global index after the last record."""
        return self.offset + len(self.records)

    def read(self, gen: int, since: int, wait_s: float = 0.0, limit: int = 5_000, events_since: int = 0) -> ReadResult:
        """Records from index ``since`` of generation ``gen`` (a stale ``gen``: everything, ``reset``).
        Waits up to ``wait_s`` when there is nothing new, unless ``max_waiters`` readers already wait."""
        with self._cond:
            stale = gen != self.gen or since > self.size
            if not stale and since >= self.size and wait_s > 0 and self._waiters.acquire(blocking=False):
                try:
                    self._cond.wait_for(lambda: self.gen != gen or self.size > since, timeout=wait_s)
                finally:
                    self._waiters.release()
                stale = gen != self.gen
            reset = stale or since < self.offset
            start = self.offset if reset else since
            records = self.records[start - self.offset:start - self.offset + limit]
            nxt = start + len(records)
            self._events.advance(self.records, self.offset, nxt)
            events = self._events.since(0 if stale else events_since)
            last = self.records[-1] if self.records else self.base
            ended = bool(last) and last.get("root") in ("SUCCESS", "FAILURE") and nxt == self.size
            return ReadResult(self.gen, self.header if reset or since == 0 else None,
                              self.base if reset else None, start, records, events, nxt, reset, ended)
