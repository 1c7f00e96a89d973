"""Key expressions and liveliness tokens of rmw_zenoh (its design document, "Topic and Service name
mapping to Zenoh key expressions" and "Graph Cache"), and the plain keys of zenoh-bridge-ros2dds.

Data key: ``<domain_id>/<fully qualified name without the leading slash>/<DDS type name>/<RIHS01 hash>``.
Liveliness token of a node: ``@ros2_lv/<domain>/<zid>/<node_id>/<node_id>/NN/<enclave>/<namespace>/<node>``;
of a publisher or subscription: the same with ``<entity_id>/MP|MS`` and then
``/<topic>/<type name>/<type hash>/<qos>``. Mangled names have every ``/`` replaced by ``%``; an empty
enclave or namespace is ``%``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from enum import IntEnum, StrEnum

ADMIN_SPACE = "@ros2_lv"
_NAME = re.compile(r"^/?[A-Za-z_~][A-Za-z0-9_/]*$")


class EntityKind(StrEnum):
    """Entity kinds of a liveliness token."""

    NODE = "NN"
    PUBLISHER = "MP"
    SUBSCRIPTION = "MS"
    SERVICE = "SS"
    CLIENT = "SC"


class Flavour(StrEnum):
    """How topics map to Zenoh keys: rmw_zenoh (typed keys, tokens, attachments) or zenoh-bridge-ros2dds."""

    RMW_ZENOH = "rmw_zenoh"
    BRIDGE = "ros2dds_bridge"


class Reliability(IntEnum):   # rmw_qos_reliability_policy_e
    SYSTEM_DEFAULT = 0
    RELIABLE = 1
    BEST_EFFORT = 2


class Durability(IntEnum):    # rmw_qos_durability_policy_e
    SYSTEM_DEFAULT = 0
    TRANSIENT_LOCAL = 1
    VOLATILE = 2


class History(IntEnum):       # rmw_qos_history_policy_e
    SYSTEM_DEFAULT = 0
    KEEP_LAST = 1
    KEEP_ALL = 2


@dataclass(frozen=True)
class QoS:
    """The QoS fields that rmw_zenoh encodes in a token (deadline, lifespan, lease: left at their defaults)."""

    reliability: Reliability = Reliability.RELIABLE
    durability: Durability = Durability.VOLATILE
    history: History = History.KEEP_LAST
    depth: int = 10


#: rmw_zenoh's default profile: a field equal to it is written as an empty string in the token.
RMW_ZENOH_DEFAULT_QOS = QoS(Reliability.RELIABLE, Durability.VOLATILE, History.KEEP_LAST, 42)
DEFAULT_QOS = QoS()                                   # reliable, volatile, keep last 10 (rclcpp's default)
STATIC_TF_QOS = QoS(Reliability.RELIABLE, Durability.TRANSIENT_LOCAL, History.KEEP_LAST, 100)   # tf2's static listener
SENSOR_QOS = QoS(Reliability.BEST_EFFORT, Durability.VOLATILE, History.KEEP_LAST, 5)


def qos_string(qos: QoS) -> str:
    """``<rel>:<dur>:<hist>,<depth>:<deadline s>,<ns>:<lifespan s>,<ns>:<liveliness>,<lease s>,<ns>``,
    each field empty when it equals rmw_zenoh's default (so a depth-10 reliable profile is ``::,10:,:,:,,``)."""
    d = RMW_ZENOH_DEFAULT_QOS

    def field(value: int, default: int) -> str:
        return "" if value == default else str(int(value))

    return (f"{field(qos.reliability, d.reliability)}:{field(qos.durability, d.durability)}:"
            f"{field(qos.history, d.history)},{field(qos.depth, d.depth)}:,:,:,,")


def check_name(name: str, what: str) -> str:
    """A ROS name (topic, namespace, node): letters, digits, ``_`` and ``/`` separators."""
    if not isinstance(name, str) or (name and not _NAME.match(name)) or "//" in name:
        raise ValueError(f"invalid ROS {what} {name!r}: use letters, digits, '_' and '/'")
    return name


def fully_qualified(namespace: str, topic: str) -> str:
    """The fully qualified name ``/<namespace>/<topic>`` (an absolute topic ignores the namespace)."""
    check_name(namespace, "namespace")
    check_name(topic, "topic")
    if topic.startswith("/"):
        return topic.rstrip("/")
    ns = namespace.strip("/")
    return "/" + "/".join(p for p in (ns, topic.strip("/")) if p)


def mangle(name: str) -> str:
    """rmw_zenoh's name mangling: every ``/`` becomes ``%``; an empty name becomes ``%``."""
    return name.replace("/", "%") if name else "%"


def dds_type_name(ros_type: str) -> str:
    """``pkg/msg/Name`` -> ``pkg::msg::dds_::Name_`` (the type name DDS uses for CDR-encoded ROS types)."""
    pkg, kind, name = ros_type.split("/")
    return f"{pkg}::{kind}::dds_::{name}_"


def ros_type_name(dds_name: str) -> str:
    """Inverse of :func:`dds_type_name`."""
    parts = dds_name.split("::")
    if len(parts) != 4 or parts[2] != "dds_" or not parts[3].endswith("_"):
        raise ValueError(f"not a DDS-mangled ROS type name: {dds_name!r}")
    return f"{parts[0]}/{parts[1]}/{parts[3][:-1]}"


def topic_key(domain_id: int, fq_topic: str, ros_type: str, type_hash: str,
              flavour: Flavour = Flavour.RMW_ZENOH) -> str:
    """The data key expression of a topic (rmw_zenoh) or its plain key (bridge: the name, no leading /)."""
    name = fq_topic.strip("/")
    if flavour is Flavour.BRIDGE:
        return name
    return f"{domain_id}/{name}/{dds_type_name(ros_type)}/{type_hash}"


def topic_any_type_key(domain_id: int, fq_topic: str, flavour: Flavour = Flavour.RMW_ZENOH) -> str:
    """Every type and hash on one topic: to notice a publisher whose type hash differs from ours."""
    name = fq_topic.strip("/")
    return name if flavour is Flavour.BRIDGE else f"{domain_id}/{name}/*/*"


@dataclass(frozen=True)
class NodeName:
    domain_id: int
    zid: str
    node_id: int
    namespace: str       # "" or "/robot1"
    name: str
    enclave: str = ""


def node_token(node: NodeName) -> str:
    """Liveliness token of a node (entity kind NN, node id repeated as the entity id)."""
    return "/".join((ADMIN_SPACE, str(node.domain_id), node.zid, str(node.node_id), str(node.node_id),
                     EntityKind.NODE.value, mangle(node.enclave), mangle(node.namespace), node.name))


def endpoint_token(node: NodeName, entity_id: int, kind: EntityKind, fq_topic: str, ros_type: str,
                   type_hash: str, qos: QoS) -> str:
    """Liveliness token of a publisher (MP) or subscription (MS) of ``node``."""
    return "/".join((ADMIN_SPACE, str(node.domain_id), node.zid, str(node.node_id), str(entity_id), kind.value,
                     mangle(node.enclave), mangle(node.namespace), node.name, mangle(fq_topic),
                     dds_type_name(ros_type), type_hash, qos_string(qos)))


@dataclass(frozen=True)
class Token:
    """A parsed liveliness token (what a ROS 2 graph cache keeps of an entity)."""

    domain_id: int
    zid: str
    node_id: str
    entity_id: str
    kind: EntityKind
    enclave: str
    namespace: str
    node: str
    topic: str = ""
    type_name: str = ""
    type_hash: str = ""
    qos: str = ""


def parse_token(key: str) -> Token:
    """Split a token into its fields (names demangled); raise ValueError if it is not one."""
    parts = key.split("/")
    if len(parts) < 9 or parts[0] != ADMIN_SPACE:
        raise ValueError(f"not an rmw_zenoh liveliness token: {key!r}")
    kind = EntityKind(parts[5])

    def demangle(s: str) -> str:
        return "" if s == "%" else s.replace("%", "/")

    base = dict(domain_id=int(parts[1]), zid=parts[2], node_id=parts[3], entity_id=parts[4], kind=kind,
                enclave=demangle(parts[6]), namespace=demangle(parts[7]), node=parts[8])
    if kind is EntityKind.NODE:
        return Token(**base)
    if len(parts) != 13:
        raise ValueError(f"endpoint token without topic, type, hash and QoS: {key!r}")
    return Token(**base, topic=demangle(parts[9]), type_name=parts[10], type_hash=parts[11], qos=parts[12])
