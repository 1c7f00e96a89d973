"""The part of a ROS 2 graph cache the link needs: who publishes and subscribes what, from liveliness tokens.

Subscribes to ``@ros2_lv/<domain>/**`` with history, keeps the endpoint tokens by key, and tells listeners
when publishers of a topic appear or vanish (a killed robot process loses its tokens at once, a hung one
after the Zenoh lease).
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable

import zenoh

from namo_bt.transport.ros2.names import ADMIN_SPACE, EntityKind, Token, parse_token

log = logging.getLogger(__name__)
GraphCallback = Callable[[bool, Token], None]


class Graph:
    def __init__(self, session: zenoh.Session, domain_id: int):
        self._lock = threading.Lock()
        self._tokens: dict[str, Token] = {}
        self._callbacks: list[GraphCallback] = []
        self._sub = session.liveliness().declare_subscriber(f"{ADMIN_SPACE}/{domain_id}/**", self._on_token,
                                                            history=True)

    def on_change(self, callback: GraphCallback) -> None:
        """Call ``callback(up, token)`` on every change, first for every token already known (the history
        may arrive before a callback is registered)."""
        with self._lock:
            self._callbacks.append(callback)
            known = list(self._tokens.values())
        for tok in known:
            callback(True, tok)

    def _on_token(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        try:
            tok = parse_token(key)
        except ValueError:
            log.debug("ignored liveliness token %s", key)
            return
        up = sample.kind == zenoh.SampleKind.PUT
        with self._lock:
            if up:
                self._tokens[key] = tok
            else:
                self._tokens.pop(key, None)
            callbacks = list(self._callbacks)
        for cb in callbacks:
            try:
                cb(up, tok)
            except Exception:  # noqa: BLE001 - never kill the liveliness thread
                log.exception("graph callback failed")

    def endpoints(self, topic: str, kind: EntityKind) -> list[Token]:
        with self._lock:
            return [t for t in self._tokens.values() if t.kind is kind and t.topic == topic]

    def nodes(self) -> list[Token]:
        with self._lock:
            return [t for t in self._tokens.values() if t.kind is EntityKind.NODE]

    def undeclare(self) -> None:
        try:
            self._sub.undeclare()
        except zenoh.ZError:
            pass
