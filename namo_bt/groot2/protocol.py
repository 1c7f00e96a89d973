"""The Groot2 monitoring protocol's wire formats, as BehaviorTree.CPP 4.x defines them.

Written from ``include/behaviortree_cpp/loggers/groot2_protocol.h`` and ``src/loggers/groot2_publisher.cpp``
of BehaviorTree.CPP (MIT). Every request is a multipart ZeroMQ message whose first part is a 6-byte
header: ``protocol`` (uint8, always 2), ``type`` (uint8, an ASCII letter) and ``unique_id`` (uint32,
little-endian). The reply's first part repeats it and appends the tree's 16-byte UUID (22 bytes); the
payload follows as a second part. Errors are the two parts ``b"error"`` and a reason.
"""

from __future__ import annotations

import os
import struct
from dataclasses import dataclass
from enum import Enum

PROTOCOL_ID = 2
REQUEST_HEADER = struct.Struct("<BBI")     # protocol, type, unique_id
REQUEST_SIZE = REQUEST_HEADER.size          # 6
UUID_SIZE = 16
REPLY_SIZE = REQUEST_SIZE + UUID_SIZE       # 22
DEFAULT_PORT = 1667                         # Groot2's default; the publisher uses PORT + 1


class RequestType(bytes, Enum):
    FULLTREE = b"T"
    STATUS = b"S"
    BLACKBOARD = b"B"
    HOOK_INSERT = b"I"
    HOOK_REMOVE = b"R"
    BREAKPOINT_REACHED = b"N"
    BREAKPOINT_UNLOCK = b"U"
    HOOKS_DUMP = b"D"
    REMOVE_ALL_HOOKS = b"A"
    DISABLE_ALL_HOOKS = b"X"
    TOGGLE_RECORDING = b"r"
    GET_TRANSITIONS = b"t"


class NodeStatus(int, Enum):
    """BehaviorTree.CPP's ``NodeStatus`` codes; 10 + X marks "IDLE again, after X"."""

    IDLE = 0
    RUNNING = 1
    SUCCESS = 2
    FAILURE = 3
    SKIPPED = 4


#: py_trees status value -> BT.CPP code (INVALID is IDLE)
PY_TREES_STATUS = {"INVALID": NodeStatus.IDLE, "RUNNING": NodeStatus.RUNNING,
                   "SUCCESS": NodeStatus.SUCCESS, "FAILURE": NodeStatus.FAILURE}
IDLE_FROM_OFFSET = 10


@dataclass(frozen=True)
class RequestHeader:
    type: int             # the letter's byte value (unknown letters are kept, to be refused)
    unique_id: int
    protocol: int = PROTOCOL_ID

    def encode(self) -> bytes:
        return REQUEST_HEADER.pack(self.protocol, self.type, self.unique_id)

    @classmethod
    def decode(cls, data: bytes) -> RequestHeader:
        if len(data) != REQUEST_SIZE:
            raise ValueError(f"request header must be {REQUEST_SIZE} bytes, got {len(data)}")
        protocol, kind, unique_id = REQUEST_HEADER.unpack(data)
        return cls(kind, unique_id, protocol)


def reply_header(request: RequestHeader, tree_uuid: bytes) -> bytes:
    """The 22-byte reply header: the request's header (protocol set to 2) and the tree UUID."""
    return RequestHeader(request.type, request.unique_id).encode() + tree_uuid


def decode_reply_header(data: bytes) -> tuple[RequestHeader, bytes]:
    if len(data) != REPLY_SIZE:
        raise ValueError(f"reply header must be {REPLY_SIZE} bytes, got {len(data)}")
    return RequestHeader.decode(data[:REQUEST_SIZE]), data[REQUEST_SIZE:]


def random_tree_uuid() -> bytes:
    """A random version-4 UUID's 16 bytes (byte 6: version 0100xxxx, byte 8: variant 10xxxxxx)."""
    raw = bytearray(os.urandom(UUID_SIZE))
    raw[6] = (raw[6] & 0x0F) | 0x40
    raw[8] = (raw[8] & 0x3F) | 0x80
    return bytes(raw)


STATUS_ENTRY = struct.Struct("<HB")          # node uid, status: one entry of the STATUS reply


def decode_status_buffer(data: bytes) -> dict[int, int]:
    """``{uid: status code}`` from a STATUS reply's payload (3 bytes per node)."""
    if len(data) % STATUS_ENTRY.size:
        raise ValueError(f"status buffer of {len(data)} bytes is not a multiple of 3")
    return {uid: status for uid, status in STATUS_ENTRY.iter_unpack(data)}
