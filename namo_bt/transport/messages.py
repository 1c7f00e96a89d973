"""Message types and codecs of the backend protocol (see PROTOCOL.md).

Small messages are JSON objects that all carry ``"v"`` (the protocol version) and most carry ``"seq"``
(a per-sender sequence number) and ``"client"`` (the sender's id). Camera images are binary: a magic,
a length-prefixed JSON header and raw RGB bytes. Decoders check structure and types and raise
:class:`ProtocolError` with a reason; range checks against the robot's limits live in
:func:`command_problem`, so a backend can reject a well-formed but out-of-range command with a reason.
"""

from __future__ import annotations

import json
import math
import struct
from dataclasses import asdict, dataclass, field
from typing import Any

from namo_bt.geometry import Pose2

PROTOCOL_VERSION = 1
IMAGE_MAGIC = b"NAMOIMG1"
MAX_STEPS_PER_QUERY = 100_000


class ProtocolError(ValueError):
    """A message that cannot be accepted: malformed, wrong version, stale or out of range."""


# ======================================================================================================
# helpers
# ======================================================================================================

def encode(obj: dict[str, Any]) -> bytes:
    """JSON-encode a message dict, adding the protocol version."""
    return json.dumps({"v": PROTOCOL_VERSION, **obj}, separators=(",", ":"), allow_nan=False).encode()


def _numbers(values: Any, what: str) -> str:
    """Comma-joined JSON numbers with 9 significant digits (1e-7 m at 100 m, 1e-9 rad on angles).

    Used by the messages sent after every physics step: ``%.9g`` formats about three times faster than
    ``repr`` and the shorter text parses about three times faster, which matters at lock-step rates.
    """
    vals = tuple(values)
    if not all(map(math.isfinite, vals)):
        raise ValueError(f"{what}: non-finite value in {vals}")
    return ",".join(["%.9g"] * len(vals)) % vals


_STATE_VECTORS = ("base", "velocity", "tracks", "tracks_cmd", "arm_q", "arm_dq", "arm_target", "tcp")
_state_templates: dict[tuple[int, ...], str] = {}


def _state_template(lengths: tuple[int, ...]) -> str:
    """The ``%``-template of a state message whose vectors have ``lengths`` (cached: built once)."""
    t = _state_templates.get(lengths)
    if t is None:
        vectors = ",".join(f'"{name}":[{",".join(["%.9g"] * n)}]'
                           for name, n in zip(_STATE_VECTORS, lengths, strict=True))
        t = _state_templates[lengths] = ('{"v":' + str(PROTOCOL_VERSION) + ',"seq":%d,"time":%r,' + vectors
                                         + ',"estop":%s,"stopped":%s,"contacts":%s,"steps":%d}')
    return t


def encode_state(seq: int, time: float, base: tuple[float, float, float], velocity: Any, tracks: Any,
                 tracks_cmd: Any, arm_q: Any, arm_dq: Any, arm_target: Any, tcp: Any, estop: bool, stopped: bool,
                 contacts: Any, steps: int) -> bytes:
    """A ``RobotState`` message from its fields, without building the dataclass (the per-step fast path)."""
    groups = (base, velocity, tracks, tracks_cmd, arm_q, arm_dq, arm_target, tcp)
    numbers = (*base, *velocity, *tracks, *tracks_cmd, *arm_q, *arm_dq, *arm_target, *tcp)
    if not math.isfinite(time) or not all(map(math.isfinite, numbers)):
        bad = [name for name, g in zip(_STATE_VECTORS, groups, strict=True) if not all(map(math.isfinite, g))] or ["time"]
        raise ValueError(f"state.{bad[0]}: non-finite value")
    template = _state_template(tuple(map(len, groups)))
    return (template % (seq, float(time), *numbers, "true" if estop else "false", "true" if stopped else "false",
                        json.dumps(list(contacts)), steps)).encode()


def encode_objects(seq: int, time: float, poses: Any) -> bytes:
    """An ``ObjectPoses`` message from ``(id, (x, y, z, qx, qy, qz, qw))`` pairs (the per-step fast path)."""
    if not math.isfinite(time):
        raise ValueError(f"objects.time: non-finite value {time}")
    body = ",".join(f"{json.dumps(k)}:[{_numbers(v, f'objects.{k}')}]" for k, v in poses)
    return f'{{"v":{PROTOCOL_VERSION},"seq":{seq:d},"time":{float(time)!r},"objects":{{{body}}}}}'.encode()


def decode(payload: bytes | str, what: str) -> dict[str, Any]:
    """Parse a JSON message and check its protocol version; raise ProtocolError naming ``what``."""
    try:
        data = json.loads(payload)
    except (ValueError, UnicodeDecodeError) as exc:
        raise ProtocolError(f"{what}: not valid JSON ({exc})") from None
    if not isinstance(data, dict):
        raise ProtocolError(f"{what}: expected a JSON object, got {type(data).__name__}")
    version = data.get("v")
    if version != PROTOCOL_VERSION:
        raise ProtocolError(f"{what}: protocol version {version!r} is not supported (expected {PROTOCOL_VERSION})")
    return data


def _number(value: Any, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ProtocolError(f"{what}: expected a number, got {type(value).__name__}")
    v = float(value)
    if not math.isfinite(v):
        raise ProtocolError(f"{what}: must be finite, got {v}")
    return v


_NUMBER_TYPES = frozenset((float, int))


def _vector(value: Any, n: int, what: str) -> tuple[float, ...]:
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise ProtocolError(f"{what}: expected a list of {n} numbers")
    # fast path, all in C (every state message goes through here); the slow path names the bad entry
    if _NUMBER_TYPES.issuperset(map(type, value)):
        out = tuple(map(float, value))
        if all(map(math.isfinite, out)):
            return out
    return tuple(_number(x, f"{what}[{i}]") for i, x in enumerate(value))


def _int(value: Any, what: str, lo: int | None = None, hi: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ProtocolError(f"{what}: expected an integer, got {type(value).__name__}")
    if lo is not None and value < lo or hi is not None and value > hi:
        raise ProtocolError(f"{what}: {value} is outside [{lo}, {hi}]")
    return value


def _text(value: Any, what: str) -> str:
    if not isinstance(value, str):
        raise ProtocolError(f"{what}: expected a string, got {type(value).__name__}")
    return value


def _quat_yaw(q: tuple[float, ...]) -> float:
    x, y, z, w = q
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


# ======================================================================================================
# client -> backend
# ======================================================================================================

@dataclass(frozen=True)
class Command:
    """Left/right track speeds (m/s) and optional arm joint targets (rad, order ``ARM_JOINTS``).

    ``arm=None`` keeps the previous arm targets. ``seq`` must increase per ``client``; the transport
    client fills both in.
    """

    left: float = 0.0
    right: float = 0.0
    arm: tuple[float, ...] | None = None
    seq: int = 0
    client: str = ""

    @staticmethod
    def from_twist(v: float, omega: float, track_width: float) -> Command:
        """Track speeds for a forward speed v (m/s) and yaw rate omega (rad/s): v=(l+r)/2, w=(r-l)/B."""
        half = 0.5 * omega * track_width
        return Command(left=v - half, right=v + half)

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"seq": self.seq, "client": self.client, "tracks": [self.left, self.right]}
        if self.arm is not None:
            d["arm"] = list(self.arm)
        return d

    def encode(self) -> bytes:
        return encode(self.to_dict())

    @staticmethod
    def from_dict(d: Any, what: str = "command") -> Command:
        if not isinstance(d, dict):
            raise ProtocolError(f"{what}: expected a JSON object")
        unknown = set(d) - {"v", "seq", "client", "tracks", "arm"}
        if unknown:
            raise ProtocolError(f"{what}: unknown field(s) {', '.join(sorted(unknown))}")
        if "tracks" not in d:
            raise ProtocolError(f"{what}: missing field 'tracks'")
        left, right = _vector(d["tracks"], 2, f"{what}.tracks")
        arm = d.get("arm")
        arm_t = _vector(arm, 6, f"{what}.arm") if arm is not None else None
        return Command(left, right, arm_t, _int(d.get("seq", 0), f"{what}.seq", 0),
                       _text(d.get("client", ""), f"{what}.client"))

    @staticmethod
    def decode(payload: bytes | str) -> Command:
        return Command.from_dict(decode(payload, "command"))


@dataclass(frozen=True)
class Limits:
    """What a backend accepts: track speed bound and arm joint limits (rad)."""

    max_track_speed: float
    arm_lower: tuple[float, ...]
    arm_upper: tuple[float, ...]


def command_problem(cmd: Command, limits: Limits) -> str | None:
    """Reason why a well-formed command is out of range, or None if it is acceptable."""
    for name, value in (("left", cmd.left), ("right", cmd.right)):
        if abs(value) > limits.max_track_speed + 1e-9:
            return f"{name} track speed {value:.3f} m/s exceeds the limit {limits.max_track_speed:.3f} m/s"
    if cmd.arm is not None:
        for i, (q, lo, hi) in enumerate(zip(cmd.arm, limits.arm_lower, limits.arm_upper, strict=True)):
            if q < lo - 1e-9 or q > hi + 1e-9:
                return f"arm joint {i + 1} target {q:.3f} rad is outside [{lo:.3f}, {hi:.3f}]"
    return None


@dataclass(frozen=True)
class EStop:
    """Emergency stop: ``engage=True`` latches zero track speed and holds the arm; False releases it."""

    engage: bool = True
    seq: int = 0
    client: str = ""

    def encode(self) -> bytes:
        return encode({"seq": self.seq, "client": self.client, "engage": self.engage})

    @staticmethod
    def decode(payload: bytes | str) -> EStop:
        d = decode(payload, "estop")
        engage = d.get("engage", True)
        if not isinstance(engage, bool):
            raise ProtocolError("estop.engage: expected true or false")
        return EStop(engage, _int(d.get("seq", 0), "estop.seq", 0), _text(d.get("client", ""), "estop.client"))


@dataclass(frozen=True)
class StepRequest:
    """Lock-step query: apply ``cmd`` (None: keep the latest), then advance ``n_steps`` physics steps."""

    n_steps: int = 1
    cmd: Command | None = None

    def encode(self) -> bytes:
        d: dict[str, Any] = {"n_steps": self.n_steps}
        if self.cmd is not None:
            d["cmd"] = self.cmd.to_dict()
        return encode(d)

    @staticmethod
    def decode(payload: bytes | str) -> StepRequest:
        d = decode(payload, "step")
        n = _int(d.get("n_steps", 1), "step.n_steps", 1, MAX_STEPS_PER_QUERY)
        cmd = d.get("cmd")
        return StepRequest(n, Command.from_dict(cmd, "step.cmd") if cmd is not None else None)


@dataclass(frozen=True)
class ResetRequest:
    seed: int = 0

    def encode(self) -> bytes:
        return encode({"seed": self.seed})

    @staticmethod
    def decode(payload: bytes | str) -> ResetRequest:
        if not payload:
            return ResetRequest()
        d = decode(payload, "reset")
        return ResetRequest(_int(d.get("seed", 0), "reset.seed", 0, 2**31 - 1))


@dataclass(frozen=True)
class LoadRequest:
    """Load a scene: YAML text (``scene_yaml``) or a dict in the scene-file schema (``scene``)."""

    scene_yaml: str | None = None
    scene: dict[str, Any] | None = None
    seed: int = 0

    def encode(self) -> bytes:
        d: dict[str, Any] = {"seed": self.seed}
        if self.scene_yaml is not None:
            d["scene_yaml"] = self.scene_yaml
        if self.scene is not None:
            d["scene"] = self.scene
        return encode(d)

    @staticmethod
    def decode(payload: bytes | str) -> LoadRequest:
        d = decode(payload, "load")
        text, scene = d.get("scene_yaml"), d.get("scene")
        if (text is None) == (scene is None):
            raise ProtocolError("load: give exactly one of 'scene_yaml' (text) or 'scene' (object)")
        if text is not None:
            _text(text, "load.scene_yaml")
        if scene is not None and not isinstance(scene, dict):
            raise ProtocolError("load.scene: expected a JSON object")
        return LoadRequest(text, scene, _int(d.get("seed", 0), "load.seed", 0, 2**31 - 1))


# ======================================================================================================
# backend -> client
# ======================================================================================================

@dataclass(frozen=True)
class RobotState:
    """Everything the executive needs about the robot, at one instant of backend time."""

    seq: int
    time: float                              # backend time (s): sim time, or robot clock for a bridge
    base: Pose2                              # base frame (footprint centre on the ground), world frame
    velocity: tuple[float, float]            # measured forward speed v (m/s) and yaw rate omega (rad/s)
    tracks: tuple[float, float]              # measured track speeds (from v, omega): left, right (m/s)
    tracks_cmd: tuple[float, float]          # track speeds being applied (0 while stopped / e-stopped)
    arm_q: tuple[float, ...]                 # arm joint positions (rad)
    arm_dq: tuple[float, ...]                # arm joint velocities (rad/s)
    arm_target: tuple[float, ...]            # arm joint targets being tracked (rad)
    tcp: tuple[float, ...]                   # pusher pad centre, world: x, y, z, qx, qy, qz, qw
    estop: bool = False
    stopped: bool = False                    # True while the command timeout has zeroed the tracks
    contacts: tuple[str, ...] = ()           # ids of movable boxes touching the robot
    steps: int = 0                           # physics steps since reset (simulator)

    def to_dict(self) -> dict[str, Any]:
        return {"seq": self.seq, "time": self.time, "base": [self.base.x, self.base.y, self.base.yaw],
                "velocity": self.velocity, "tracks": self.tracks, "tracks_cmd": self.tracks_cmd,
                "arm_q": self.arm_q, "arm_dq": self.arm_dq, "arm_target": self.arm_target, "tcp": self.tcp,
                "estop": self.estop, "stopped": self.stopped, "contacts": self.contacts, "steps": self.steps}

    def encode(self) -> bytes:
        """The JSON of :meth:`to_dict`, written directly (this message goes out after every step)."""
        b = self.base
        return encode_state(self.seq, self.time, (b.x, b.y, b.yaw), self.velocity, self.tracks, self.tracks_cmd,
                            self.arm_q, self.arm_dq, self.arm_target, self.tcp, self.estop, self.stopped,
                            self.contacts, self.steps)

    @staticmethod
    def from_dict(d: dict[str, Any]) -> RobotState:
        try:
            bx, by, byaw = _vector(d["base"], 3, "state.base")
            return RobotState(
                seq=_int(d["seq"], "state.seq"), time=_number(d["time"], "state.time"),
                base=Pose2(bx, by, byaw),
                velocity=_vector(d["velocity"], 2, "state.velocity"),  # type: ignore[arg-type]
                tracks=_vector(d["tracks"], 2, "state.tracks"),  # type: ignore[arg-type]
                tracks_cmd=_vector(d["tracks_cmd"], 2, "state.tracks_cmd"),  # type: ignore[arg-type]
                arm_q=_vector(d["arm_q"], 6, "state.arm_q"),
                arm_dq=_vector(d["arm_dq"], 6, "state.arm_dq"),
                arm_target=_vector(d["arm_target"], 6, "state.arm_target"),
                tcp=_vector(d["tcp"], 7, "state.tcp"),
                estop=bool(d.get("estop", False)), stopped=bool(d.get("stopped", False)),
                contacts=tuple(str(c) for c in d.get("contacts", ())), steps=int(d.get("steps", 0)),
            )
        except KeyError as exc:
            raise ProtocolError(f"state: missing field {exc}") from None

    @staticmethod
    def decode(payload: bytes | str) -> RobotState:
        return RobotState.from_dict(decode(payload, "state"))


@dataclass(frozen=True)
class ObjectPose:
    """A movable box's pose: position of its centre and orientation quaternion (x, y, z, w)."""

    position: tuple[float, float, float]
    orientation: tuple[float, float, float, float]

    @property
    def yaw(self) -> float:
        return _quat_yaw(self.orientation)

    @property
    def pose2(self) -> Pose2:
        return Pose2(self.position[0], self.position[1], self.yaw)


@dataclass(frozen=True)
class ObjectPoses:
    seq: int
    time: float
    poses: dict[str, ObjectPose] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"seq": self.seq, "time": self.time,
                "objects": {k: [*p.position, *p.orientation] for k, p in self.poses.items()}}

    def encode(self) -> bytes:
        """The JSON of :meth:`to_dict`, written directly (this message goes out after every step)."""
        return encode_objects(self.seq, self.time,
                              [(k, (*p.position, *p.orientation)) for k, p in self.poses.items()])

    @staticmethod
    def from_dict(d: dict[str, Any]) -> ObjectPoses:
        objs = d.get("objects")
        if not isinstance(objs, dict):
            raise ProtocolError("objects: missing field 'objects'")
        poses = {}
        for k, v in objs.items():
            vals = _vector(v, 7, f"objects.{k}")
            poses[str(k)] = ObjectPose(vals[:3], vals[3:])  # type: ignore[arg-type]
        return ObjectPoses(_int(d.get("seq", 0), "objects.seq"), _number(d.get("time", 0.0), "objects.time"), poses)

    @staticmethod
    def decode(payload: bytes | str) -> ObjectPoses:
        return ObjectPoses.from_dict(decode(payload, "objects"))


@dataclass(frozen=True)
class StepReply:
    state: RobotState
    objects: ObjectPoses

    def encode(self) -> bytes:
        return encode({"state": self.state.to_dict(), "objects": self.objects.to_dict()})

    @staticmethod
    def decode(payload: bytes | str) -> StepReply:
        d = decode(payload, "step reply")
        if not isinstance(d.get("state"), dict) or not isinstance(d.get("objects"), dict):
            raise ProtocolError("step reply: expected 'state' and 'objects' objects")
        return StepReply(RobotState.from_dict(d["state"]), ObjectPoses.from_dict(d["objects"]))


@dataclass(frozen=True)
class Rejection:
    """Published on the diagnostics key when a command or e-stop message is refused."""

    what: str
    reason: str
    client: str = ""
    seq: int = 0
    time: float = 0.0

    def encode(self) -> bytes:
        return encode(asdict(self))

    @staticmethod
    def decode(payload: bytes | str) -> Rejection:
        d = decode(payload, "rejection")
        return Rejection(str(d.get("what", "")), str(d.get("reason", "")), str(d.get("client", "")),
                         int(d.get("seq", 0)), float(d.get("time", 0.0)))


@dataclass(frozen=True)
class BackendInfo:
    """What a backend is and accepts; answered on the info query."""

    backend_id: str
    kind: str                       # "sim" (this simulator) or "robot" (a real-robot bridge)
    mode: str                       # "lockstep" (advances only on step queries) or "realtime"
    control_period: float           # s between state publications in real time (and the nominal step)
    physics_dt: float               # s per physics step (simulator; = control_period for a bridge)
    command_timeout: float          # s without commands after which the tracks stop (real time)
    max_track_speed: float
    track_width: float
    arm_joints: tuple[str, ...]
    arm_lower: tuple[float, ...]
    arm_upper: tuple[float, ...]
    scene: str = ""
    objects: tuple[str, ...] = ()
    seed: int = 0
    #: Sequence number of the newest state the backend had produced when it answered. On a ``sim/load``
    #: reply it is the first state of the new scene: any state or object message with a lower ``seq``
    #: still in flight belongs to the previous scene. 0: not reported (older backends, bridges).
    state_seq: int = 0
    #: The simulator's physics preset (``default``, ``faithful`` or ``custom``); "" for a real robot.
    physics: str = ""

    @property
    def limits(self) -> Limits:
        return Limits(self.max_track_speed, self.arm_lower, self.arm_upper)

    @property
    def steps_per_control(self) -> int:
        return max(1, round(self.control_period / self.physics_dt))

    def encode(self) -> bytes:
        return encode(asdict(self))

    @staticmethod
    def decode(payload: bytes | str) -> BackendInfo:
        d = decode(payload, "info")
        try:
            return BackendInfo(
                backend_id=str(d["backend_id"]), kind=str(d["kind"]), mode=str(d["mode"]),
                control_period=_number(d["control_period"], "info.control_period"),
                physics_dt=_number(d["physics_dt"], "info.physics_dt"),
                command_timeout=_number(d["command_timeout"], "info.command_timeout"),
                max_track_speed=_number(d["max_track_speed"], "info.max_track_speed"),
                track_width=_number(d["track_width"], "info.track_width"),
                arm_joints=tuple(str(j) for j in d["arm_joints"]),
                arm_lower=_vector(d["arm_lower"], 6, "info.arm_lower"),
                arm_upper=_vector(d["arm_upper"], 6, "info.arm_upper"),
                scene=str(d.get("scene", "")), objects=tuple(str(o) for o in d.get("objects", ())),
                seed=int(d.get("seed", 0)), state_seq=_int(d.get("state_seq", 0), "info.state_seq", 0),
                physics=_text(d.get("physics", ""), "info.physics"),
            )
        except KeyError as exc:
            raise ProtocolError(f"info: missing field {exc}") from None


def encode_error(message: str) -> bytes:
    """Payload of an error reply to a query."""
    return encode({"error": message})


def decode_error(payload: bytes) -> str:
    try:
        d = json.loads(payload)
        return str(d.get("error", payload[:200])) if isinstance(d, dict) else str(d)
    except (ValueError, UnicodeDecodeError):
        return payload[:200].decode(errors="replace")


# ======================================================================================================
# camera image (binary)
# ======================================================================================================

@dataclass(frozen=True)
class CameraImage:
    """An RGB image with the camera model and pose at the instant it was rendered / captured.

    ``rgb`` holds ``height*width*3`` bytes, row-major, top row first. ``T_wc`` is the 4x4 camera-to-world
    transform (row-major) in the OpenCV camera convention (x right, y down, z forward).
    """

    width: int
    height: int
    intrinsics: tuple[float, float, float, float]   # fx, fy, cx, cy (px)
    T_wc: tuple[tuple[float, ...], ...]
    time: float
    rgb: bytes
    seq: int = 0

    def array(self):  # -> numpy.ndarray (H, W, 3) uint8
        import numpy as np

        return np.frombuffer(self.rgb, dtype=np.uint8).reshape(self.height, self.width, 3)

    def encode(self) -> bytes:
        header = json.dumps({"v": PROTOCOL_VERSION, "seq": self.seq, "width": self.width, "height": self.height,
                             "encoding": "rgb8", "intrinsics": list(self.intrinsics),
                             "T_wc": [list(r) for r in self.T_wc], "time": self.time}).encode()
        return IMAGE_MAGIC + struct.pack("<I", len(header)) + header + self.rgb

    @staticmethod
    def decode(payload: bytes) -> CameraImage:
        if payload[:8] != IMAGE_MAGIC or len(payload) < 12:
            raise ProtocolError("image: bad magic (expected NAMOIMG1)")
        (n,) = struct.unpack("<I", payload[8:12])
        h = decode(payload[12:12 + n], "image header")
        if h.get("encoding") != "rgb8":
            raise ProtocolError(f"image: unsupported encoding {h.get('encoding')!r}")
        w, ht = _int(h["width"], "image.width", 1), _int(h["height"], "image.height", 1)
        rgb = payload[12 + n:]
        if len(rgb) != w * ht * 3:
            raise ProtocolError(f"image: expected {w * ht * 3} bytes of RGB, got {len(rgb)}")
        T = tuple(tuple(_vector(r, 4, "image.T_wc")) for r in h["T_wc"])
        return CameraImage(w, ht, _vector(h["intrinsics"], 4, "image.intrinsics"),  # type: ignore[arg-type]
                           T, _number(h["time"], "image.time"), rgb, int(h.get("seq", 0)))
