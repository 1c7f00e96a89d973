"""Publish tree snapshots on Zenoh for live viewers (a :class:`~namo_bt.bt.snapshot.SnapshotLogger` sink).

The key is ``namo_bt.transport.keys.tree_snapshot_key(robot)`` (imported lazily, so the executive
does not need the transport package unless publishing); payloads are the JSON snapshot records.
The session belongs to the caller (open it with ``namo_bt.transport.session.open_session`` and
close it); :meth:`ZenohSnapshotPublisher.close` undeclares the publisher.
"""

from __future__ import annotations

import json
from typing import Any


def snapshot_key(robot: str) -> str:
    from namo_bt.transport.keys import tree_snapshot_key

    return tree_snapshot_key(robot)


class ZenohSnapshotPublisher:
    """Sink that puts every snapshot record on the robot's tree-snapshot key."""

    def __init__(self, session: Any, robot: str = "namo", key: str | None = None):
        self.key = key or snapshot_key(robot)
        self.publisher = session.declare_publisher(self.key)

    def __call__(self, record: dict[str, Any]) -> None:
        self.publisher.put(json.dumps(record, separators=(",", ":")).encode("utf-8"))

    def close(self) -> None:
        self.publisher.undeclare()
