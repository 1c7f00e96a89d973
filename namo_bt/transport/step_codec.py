"""Binary form of the simulator's lock-step ``sim/step`` query and its reply (see PROTOCOL.md).

A lock-step executive exchanges one step request and one reply per control period, so formatting and
parsing their JSON was a visible share of each period. A request that starts with
:data:`STEP_REQUEST_MAGIC` is binary and is answered in binary (full float64 precision); a JSON request
still gets the JSON reply. Only this simulator query has a binary form: a real-robot bridge never sees it.

Layouts (little-endian):

- request: magic (6 bytes), version (u8), flags (u8: 1 = has command, 2 = command has arm targets),
  n_steps (u32); with a command: seq (u64), left, right (f64); with arm targets: 6 x f64; with a command:
  client id length (u16) and UTF-8 bytes. Nothing may follow.
- reply: magic, version (u8), flags (u8: 1 = e-stop engaged, 2 = stopped by the command timeout),
  seq (u64), time (f64), steps (u64), the 34 state numbers (base 3, velocity 2, tracks 2, tracks_cmd 2,
  arm_q 6, arm_dq 6, arm_target 6, tcp 7) as f64, then the object count (u16) and per object an id
  (u16 length + UTF-8) and 7 x f64 (x, y, z, qx, qy, qz, qw), then the contact count (u16) and per
  contact an id (u16 length + UTF-8). The object poses carry the state's seq and time.
"""

from __future__ import annotations

import math
import struct
from functools import lru_cache
from typing import Any

from namo_bt.geometry import Pose2
from namo_bt.transport.messages import (
    MAX_STEPS_PER_QUERY,
    PROTOCOL_VERSION,
    Command,
    ObjectPose,
    ObjectPoses,
    ProtocolError,
    RobotState,
    StepReply,
    StepRequest,
)

STEP_REQUEST_MAGIC = b"NBSTPQ"
STEP_REPLY_MAGIC = b"NBSTPR"
HAS_COMMAND, HAS_ARM = 1, 2
ESTOP_FLAG, STOPPED_FLAG = 1, 2

_REQ_HEAD = struct.Struct("<6sBBI")
_REQ_CMD = struct.Struct("<Qdd")
_ARM = struct.Struct("<6d")
_LEN = struct.Struct("<H")
_REPLY_HEAD = struct.Struct("<6sBBQdQ")
_STATE_NUMBERS = struct.Struct("<34d")
_POSE = struct.Struct("<7d")


def is_binary_step(payload: bytes) -> bool:
    """True if a ``sim/step`` payload is the binary request form (else it is parsed as JSON)."""
    return payload[:6] == STEP_REQUEST_MAGIC


@lru_cache(maxsize=4096)
def _text_field(text: str) -> bytes:
    """A length-prefixed UTF-8 string (cached: the same ids go out after every step)."""
    raw = text.encode()
    if len(raw) > 0xFFFF:
        raise ValueError(f"id too long for the step codec: {text[:40]!r}...")
    return _LEN.pack(len(raw)) + raw


def _read_text(payload: bytes, offset: int, what: str) -> tuple[str, int]:
    if offset + 2 > len(payload):
        raise ProtocolError(f"{what}: truncated")
    (n,) = _LEN.unpack_from(payload, offset)
    end = offset + 2 + n
    if end > len(payload):
        raise ProtocolError(f"{what}: truncated")
    try:
        return payload[offset + 2:end].decode(), end
    except UnicodeDecodeError:
        raise ProtocolError(f"{what}: not UTF-8") from None


def _check_version(magic: bytes, version: int, expected_magic: bytes, what: str) -> None:
    if magic != expected_magic:
        raise ProtocolError(f"{what}: not a binary step message")
    if version != PROTOCOL_VERSION:
        raise ProtocolError(f"{what}: protocol version {version} is not supported (expected {PROTOCOL_VERSION})")


def _finite(values: tuple[float, ...], what: str) -> None:
    if not all(map(math.isfinite, values)):
        raise ProtocolError(f"{what}: non-finite value")


# ------------------------------------------------------------------------------------------------------
# request
# ------------------------------------------------------------------------------------------------------

def encode_step_request(request: StepRequest) -> bytes:
    """The binary form of ``request``."""
    cmd = request.cmd
    if not 1 <= request.n_steps <= MAX_STEPS_PER_QUERY:
        raise ValueError(f"n_steps {request.n_steps} is outside [1, {MAX_STEPS_PER_QUERY}]")
    if cmd is None:
        return _REQ_HEAD.pack(STEP_REQUEST_MAGIC, PROTOCOL_VERSION, 0, request.n_steps)
    flags = HAS_COMMAND | (HAS_ARM if cmd.arm is not None else 0)
    parts = [_REQ_HEAD.pack(STEP_REQUEST_MAGIC, PROTOCOL_VERSION, flags, request.n_steps),
             _REQ_CMD.pack(cmd.seq, cmd.left, cmd.right)]
    if cmd.arm is not None:
        parts.append(_ARM.pack(*cmd.arm))
    parts.append(_text_field(cmd.client))
    return b"".join(parts)


def decode_step_request(payload: bytes) -> StepRequest:
    """Parse a binary step request; raise :class:`ProtocolError` with the reason if it is malformed."""
    what = "step"
    if len(payload) < _REQ_HEAD.size:
        raise ProtocolError(f"{what}: truncated binary request ({len(payload)} bytes)")
    magic, version, flags, n_steps = _REQ_HEAD.unpack_from(payload)
    _check_version(magic, version, STEP_REQUEST_MAGIC, what)
    if flags & ~(HAS_COMMAND | HAS_ARM) or (flags & HAS_ARM and not flags & HAS_COMMAND):
        raise ProtocolError(f"{what}: unknown flags {flags:#x}")
    if not 1 <= n_steps <= MAX_STEPS_PER_QUERY:
        raise ProtocolError(f"{what}.n_steps: {n_steps} is outside [1, {MAX_STEPS_PER_QUERY}]")
    offset = _REQ_HEAD.size
    cmd = None
    if flags & HAS_COMMAND:
        if len(payload) < offset + _REQ_CMD.size:
            raise ProtocolError(f"{what}.cmd: truncated")
        seq, left, right = _REQ_CMD.unpack_from(payload, offset)
        offset += _REQ_CMD.size
        _finite((left, right), f"{what}.cmd.tracks")
        arm = None
        if flags & HAS_ARM:
            if len(payload) < offset + _ARM.size:
                raise ProtocolError(f"{what}.cmd.arm: truncated")
            arm = _ARM.unpack_from(payload, offset)
            offset += _ARM.size
            _finite(arm, f"{what}.cmd.arm")
        client, offset = _read_text(payload, offset, f"{what}.cmd.client")
        cmd = Command(left, right, arm, seq, client)
    if offset != len(payload):
        raise ProtocolError(f"{what}: {len(payload) - offset} unexpected trailing bytes")
    return StepRequest(n_steps, cmd)


# ------------------------------------------------------------------------------------------------------
# reply
# ------------------------------------------------------------------------------------------------------

def encode_step_reply(seq: int, time: float, steps: int, numbers: tuple[float, ...], estop: bool,
                      stopped: bool, objects: list[tuple[str, tuple[float, ...]]], contacts: Any) -> bytes:
    """A binary step reply from the 34 state numbers (order of the module docstring) and the poses."""
    if not math.isfinite(time) or not all(map(math.isfinite, numbers)):
        raise ValueError("step reply: non-finite state value")
    flags = (ESTOP_FLAG if estop else 0) | (STOPPED_FLAG if stopped else 0)
    parts = [_REPLY_HEAD.pack(STEP_REPLY_MAGIC, PROTOCOL_VERSION, flags, seq, time, steps),
             _STATE_NUMBERS.pack(*numbers), _LEN.pack(len(objects))]
    for oid, pose in objects:
        if not all(map(math.isfinite, pose)):
            raise ValueError(f"step reply: non-finite pose of '{oid}'")
        parts.append(_text_field(oid))
        parts.append(_POSE.pack(*pose))
    parts.append(_LEN.pack(len(contacts)))
    parts.extend(map(_text_field, contacts))
    return b"".join(parts)


def state_numbers(state: RobotState) -> tuple[float, ...]:
    """The 34 numbers of ``state`` in the reply's order."""
    b = state.base
    return (b.x, b.y, b.yaw, *state.velocity, *state.tracks, *state.tracks_cmd, *state.arm_q, *state.arm_dq,
            *state.arm_target, *state.tcp)


def encode_reply(reply: StepReply) -> bytes:
    """The binary form of a :class:`StepReply` (tests, other simulators)."""
    s = reply.state
    objects = [(k, (*p.position, *p.orientation)) for k, p in reply.objects.poses.items()]
    return encode_step_reply(s.seq, s.time, s.steps, state_numbers(s), s.estop, s.stopped, objects, s.contacts)


def decode_step_reply(payload: bytes) -> StepReply:
    """Parse a binary step reply; raise :class:`ProtocolError` if it is malformed."""
    what = "step reply"
    fixed = _REPLY_HEAD.size + _STATE_NUMBERS.size + _LEN.size
    if len(payload) < fixed:
        raise ProtocolError(f"{what}: truncated ({len(payload)} bytes)")
    magic, version, flags, seq, time, steps = _REPLY_HEAD.unpack_from(payload)
    _check_version(magic, version, STEP_REPLY_MAGIC, what)
    n = _STATE_NUMBERS.unpack_from(payload, _REPLY_HEAD.size)
    _finite((time, *n), f"{what}.state")
    offset = fixed - _LEN.size
    (count,) = _LEN.unpack_from(payload, offset)
    offset += _LEN.size
    poses: dict[str, ObjectPose] = {}
    for _ in range(count):
        oid, offset = _read_text(payload, offset, f"{what}.objects")
        if offset + _POSE.size > len(payload):
            raise ProtocolError(f"{what}.objects.{oid}: truncated")
        v = _POSE.unpack_from(payload, offset)
        offset += _POSE.size
        _finite(v, f"{what}.objects.{oid}")
        poses[oid] = ObjectPose(v[:3], v[3:])
    if offset + _LEN.size > len(payload):
        raise ProtocolError(f"{what}.contacts: truncated")
    (count,) = _LEN.unpack_from(payload, offset)
    offset += _LEN.size
    contacts = []
    for _ in range(count):
        cid, offset = _read_text(payload, offset, f"{what}.contacts")
        contacts.append(cid)
    if offset != len(payload):
        raise ProtocolError(f"{what}: {len(payload) - offset} unexpected trailing bytes")
    state = RobotState(seq=seq, time=time, base=Pose2(n[0], n[1], n[2]), velocity=n[3:5], tracks=n[5:7],
                       tracks_cmd=n[7:9], arm_q=n[9:15], arm_dq=n[15:21], arm_target=n[21:27], tcp=n[27:34],
                       estop=bool(flags & ESTOP_FLAG), stopped=bool(flags & STOPPED_FLAG),
                       contacts=tuple(contacts), steps=steps)
    return StepReply(state, ObjectPoses(seq, time, poses))
