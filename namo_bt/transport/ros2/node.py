"""A ROS 2 node over Zenoh without ROS: liveliness tokens, typed publishers and checked subscriptions.

One :class:`Ros2Node` is one Zenoh session holding a node token (``NN``); each publisher and subscription
declares its own token (``MP`` / ``MS``) so ``ros2 node list`` / ``ros2 topic list`` on the robot see it.
Every published sample carries rmw_zenoh's attachment (sequence number, source timestamp, GID).

A subscription listens on every type of its topic, so that a publisher with a different type hash is
refused with a message naming the topic and both hashes instead of being silently unmatched. Samples that
do not decode (garbage CDR) are refused and logged; duplicate, reordered or older samples of one
publisher (by GID, sequence number and source timestamp) are ignored and logged.
"""

from __future__ import annotations

import itertools
import json
import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import zenoh
import zenoh.ext as zext

from namo_bt.transport.ros2 import msgtypes
from namo_bt.transport.ros2.attachment import Attachment, AttachmentError, gid_for
from namo_bt.transport.ros2.names import (
    DEFAULT_QOS,
    Durability,
    EntityKind,
    Flavour,
    NodeName,
    QoS,
    dds_type_name,
    endpoint_token,
    fully_qualified,
    node_token,
    topic_any_type_key,
    topic_key,
)
from namo_bt.transport.session import LEASE_MS, check_endpoint

log = logging.getLogger(__name__)

#: rmw_zenoh numbers the nodes and entities of one context from one counter; so do we (per node object).
_FIRST_ENTITY_ID = 10


def session_config(mode: str = "client", connect: list[str] | None = None,
                   listen: list[str] | None = None) -> zenoh.Config:
    """Zenoh config for the link: ``client`` of an rmw_zenohd router (deployment) or ``peer`` (loopback)."""
    if mode not in ("client", "peer"):
        raise ValueError(f"Zenoh mode {mode!r}: expected client or peer")
    cfg = zenoh.Config()
    cfg.insert_json5("mode", json.dumps(mode))
    cfg.insert_json5("connect/endpoints", json.dumps([check_endpoint(e) for e in (connect or [])]))
    cfg.insert_json5("listen/endpoints", json.dumps([check_endpoint(e) for e in (listen or [])]))
    cfg.insert_json5("scouting/multicast/enabled", "false")
    if mode == "peer":
        cfg.insert_json5("scouting/gossip/enabled", "false")
        cfg.insert_json5("connect/timeout_ms", "-1")
        cfg.insert_json5("connect/exit_on_failure", "false")
    else:
        cfg.insert_json5("connect/timeout_ms", "5000")
    cfg.insert_json5("transport/link/tx/lease", str(LEASE_MS))
    cfg.insert_json5("timestamping/enabled", "true")    # as rmw_zenoh: advanced (transient-local) pub/sub need it
    return cfg


@dataclass
class Refusal:
    """One sample (or publisher) the link refused, with the reason (kept for tests and diagnostics)."""

    topic: str
    reason: str
    time: float = field(default_factory=time.time)


class Publisher:
    """A typed publisher: CDR payload plus rmw_zenoh's attachment on every sample."""

    def __init__(self, node: Ros2Node, topic: str, ros_type: str, qos: QoS):
        self.node, self.ros_type, self.qos = node, ros_type, qos
        self.topic = fully_qualified(node.namespace, topic)
        self.type_hash = msgtypes.type_hash(ros_type)
        self.key = topic_key(node.domain_id, self.topic, ros_type, self.type_hash, node.flavour)
        self.entity_id = node.next_entity_id()
        self.token = endpoint_token(node.name, self.entity_id, EntityKind.PUBLISHER, self.topic, ros_type,
                                    self.type_hash, qos)
        self.gid = gid_for(self.token)
        self._seq = itertools.count(1)
        self._put_lock = threading.Lock()      # numbering and putting in one step: receivers drop reordered
        self._pub = node.session.declare_publisher(self.key)
        self._token = node.declare_token(self.token)
        self.last_attachment: Attachment | None = None

    def publish(self, msg: Any) -> None:
        self.publish_raw(msgtypes.encode(self.ros_type, msg))

    def publish_raw(self, payload: bytes) -> None:
        """Publish already-serialised CDR (tests use it to send garbage)."""
        if self.node.flavour is Flavour.BRIDGE:
            self._pub.put(payload)
            return
        with self._put_lock:                   # several threads may publish on one topic (state and camera TF)
            att = Attachment(next(self._seq), time.time_ns(), self.gid)
            self.last_attachment = att
            self._pub.put(payload, attachment=att.encode())

    def undeclare(self) -> None:
        for d in (self._pub, self._token):
            try:
                d.undeclare()
            except zenoh.ZError:
                pass


class Subscription:
    """A typed subscription; ``callback(msg, attachment_or_None)`` runs on Zenoh's thread (keep it short)."""

    def __init__(self, node: Ros2Node, topic: str, ros_type: str, qos: QoS,
                 callback: Callable[[Any, Attachment | None], None]):
        self.node, self.ros_type, self.qos, self.callback = node, ros_type, qos, callback
        self.topic = fully_qualified(node.namespace, topic)
        self.type_hash = msgtypes.type_hash(ros_type)
        self.key = topic_key(node.domain_id, self.topic, ros_type, self.type_hash, node.flavour)
        self.entity_id = node.next_entity_id()
        self.token = endpoint_token(node.name, self.entity_id, EntityKind.SUBSCRIPTION, self.topic, ros_type,
                                    self.type_hash, qos)
        self._last: dict[bytes, tuple[int, int]] = {}      # GID -> (sequence number, source timestamp)
        self.received = 0
        self.ignored = 0
        self._warned: set[str] = set()
        any_type = topic_any_type_key(node.domain_id, self.topic, node.flavour)
        if qos.durability is Durability.TRANSIENT_LOCAL:
            # as rmw_zenoh: an advanced subscriber that queries the publishers' caches for what they
            # published before we joined (e.g. /tf_static), then follows live samples
            self._sub = zext.declare_advanced_subscriber(
                node.session, any_type, self._on_sample,
                history=zext.HistoryConfig(detect_late_publishers=True, max_samples=qos.depth))
        else:
            self._sub = node.session.declare_subscriber(any_type, self._on_sample)
        self._token = node.declare_token(self.token)

    def _refuse(self, reason: str, once_key: str | None = None) -> None:
        self.node.refusals.append(Refusal(self.topic, reason))
        if once_key is None or once_key not in self._warned:
            log.warning("%s", reason)
            if once_key is not None:
                self._warned.add(once_key)

    def _type_ok(self, key: str) -> bool:
        if self.node.flavour is Flavour.BRIDGE:
            return True
        parts = key.rsplit("/", 2)
        type_name, type_hash = parts[-2], parts[-1]
        if type_name != dds_type_name(self.ros_type) or type_hash != self.type_hash:
            self._refuse(f"topic {self.topic}: refused a publisher of type {type_name} with hash {type_hash}; "
                         f"this link expects {dds_type_name(self.ros_type)} with hash {self.type_hash}",
                         once_key=key)
            return False
        return True

    def _in_order(self, att: Attachment) -> bool:
        """False (and logged) for a duplicate, reordered or older sample of the same publisher."""
        last = self._last.get(att.gid)
        if last is not None and (att.sequence_number <= last[0] or att.source_timestamp_ns < last[1]):
            self.ignored += 1
            why = "duplicate" if att.sequence_number == last[0] else "out of order or stale"
            log.info("topic %s: ignored a %s sample (seq %d, stamp %d; last seq %d, stamp %d)", self.topic, why,
                     att.sequence_number, att.source_timestamp_ns, last[0], last[1])
            return False
        self._last[att.gid] = (att.sequence_number, att.source_timestamp_ns)
        return True

    def _on_sample(self, sample: zenoh.Sample) -> None:
        if not self._type_ok(str(sample.key_expr)):
            return
        att = None
        if self.node.flavour is Flavour.RMW_ZENOH:
            try:
                att = Attachment.decode(sample.attachment.to_bytes() if sample.attachment is not None else b"")
            except AttachmentError as exc:
                self._refuse(f"topic {self.topic}: refused a sample with a bad attachment ({exc})")
                return
        try:
            msg = msgtypes.decode(self.ros_type, sample.payload.to_bytes())
        except msgtypes.CdrError as exc:
            self._refuse(f"topic {self.topic}: refused a sample: {exc}")
            return
        if att is not None and not self._in_order(att):
            return
        self.received += 1
        try:
            self.callback(msg, att)
        except Exception:  # noqa: BLE001 - a handler error must not kill Zenoh's callback thread
            log.exception("topic %s: handler failed", self.topic)

    def undeclare(self) -> None:
        for d in (self._sub, self._token):
            try:
                d.undeclare()
            except zenoh.ZError:
                pass


class Ros2Node:
    """One ROS 2 node on one Zenoh session (the session is owned: :meth:`close` closes it)."""

    def __init__(self, session: zenoh.Session, name: str, namespace: str = "", domain_id: int = 0,
                 flavour: Flavour = Flavour.RMW_ZENOH, owns_session: bool = True):
        self.session, self.namespace, self.domain_id, self.flavour = session, namespace, domain_id, flavour
        self._owns = owns_session
        self._ids = itertools.count(_FIRST_ENTITY_ID)
        self.name = NodeName(domain_id, str(session.info.zid()), 0, namespace, name)
        self.refusals: list[Refusal] = []
        self._decls: list[Any] = []
        self._lock = threading.Lock()
        self.node_token = node_token(self.name)
        self.declare_token(self.node_token)

    def next_entity_id(self) -> int:
        with self._lock:
            return next(self._ids)

    def declare_token(self, key: str) -> Any:
        """Declare a liveliness token (none in the bridge flavour: the bridge announces DDS entities itself)."""
        if self.flavour is Flavour.BRIDGE:
            return _NoToken()
        tok = self.session.liveliness().declare_token(key)
        self._decls.append(tok)
        return tok

    def publisher(self, topic: str, ros_type: str, qos: QoS = DEFAULT_QOS) -> Publisher:
        pub = Publisher(self, topic, ros_type, qos)
        self._decls.append(pub)
        return pub

    def subscription(self, topic: str, ros_type: str, callback: Callable[[Any, Attachment | None], None],
                     qos: QoS = DEFAULT_QOS) -> Subscription:
        sub = Subscription(self, topic, ros_type, qos, callback)
        self._decls.append(sub)
        return sub

    def undeclare(self, entity: Publisher | Subscription) -> None:
        """Remove one publisher or subscription (its token goes with it)."""
        if entity in self._decls:
            self._decls.remove(entity)
        entity.undeclare()

    def close(self) -> None:
        for d in reversed(self._decls):
            try:
                d.undeclare()
            except zenoh.ZError:
                pass
        self._decls.clear()
        if self._owns:
            self.session.close()


class _NoToken:
    def undeclare(self) -> None:
        pass
