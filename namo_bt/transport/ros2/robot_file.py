"""Robot description files: how our interface maps onto one robot's ROS 2 topics (robots/*.yaml).

A file names the domain, namespace, Zenoh mode and key flavour, the frames, the rates and limits, and per
interface a topic with its message type (see robots/default.yaml, documented in README.md here).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from namo_bt.errors import UserError
from namo_bt.transport.ros2 import msgtypes
from namo_bt.transport.ros2.names import Flavour, check_name
from namo_bt.yaml_file import read_yaml_file

ROBOTS_DIR = Path(__file__).with_name("robots")
DEFAULT_ROBOT = ROBOTS_DIR / "default.yaml"

#: Message types each interface accepts (first = the usual one).
ALLOWED_TYPES = {
    "cmd_vel": ("geometry_msgs/msg/Twist", "geometry_msgs/msg/TwistStamped"),
    "odom": ("nav_msgs/msg/Odometry",),
    "joint_states": ("sensor_msgs/msg/JointState",),
    "arm_command": ("std_msgs/msg/Float64MultiArray", "trajectory_msgs/msg/JointTrajectory"),
    "image": ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage"),
    "camera_info": ("sensor_msgs/msg/CameraInfo",),
    "boxes": ("geometry_msgs/msg/PoseArray",),
    "estop": ("std_msgs/msg/Bool",),
    "tf": ("tf2_msgs/msg/TFMessage",),
}


class RobotFileError(UserError):
    """A robot description file that cannot be used (the message names the file and the entry)."""


@dataclass(frozen=True)
class Topic:
    name: str
    type: str


@dataclass(frozen=True)
class RobotFile:
    """One robot's mapping (all topics relative to ``namespace`` unless they start with ``/``)."""

    name: str
    path: str
    domain_id: int
    namespace: str
    flavour: Flavour
    zenoh_mode: str
    executive_node: str
    robot_node: str
    world_frame: str
    base_frame: str
    tcp_frame: str
    camera_frame: str
    control_hz: float
    camera_hz: float
    track_width: float
    max_track_speed: float
    odom_timeout: float
    command_timeout: float
    cmd_vel: Topic
    odom: Topic
    tf: Topic
    tf_static: Topic
    arm_joints: tuple[str, ...]
    arm_lower: tuple[float, ...]
    arm_upper: tuple[float, ...]
    joint_states: Topic
    arm_command: Topic
    trajectory_time: float
    image: Topic | None
    camera_info: Topic | None
    boxes: Topic | None
    box_ids: tuple[str, ...] | None          # None: the scene's ids in scene order
    estop_mode: str                          # "topic" or "zero_twist"
    estop: Topic | None
    extra: dict[str, Any] = field(default_factory=dict)


def load_robot_file(path: str | Path | None = None) -> RobotFile:
    """Load and check a robot file (None: the default robot; a bare name: robots/<name>.yaml)."""
    p = _resolve(path)
    data = read_yaml_file(p, RobotFileError, "robot file")
    if not isinstance(data, dict):
        raise RobotFileError(f"{p}: expected a mapping at the top level")
    try:
        return _parse(data, str(p))
    except (KeyError, TypeError, ValueError) as exc:
        raise RobotFileError(f"{p}: {exc}") from None


def _resolve(path: str | Path | None) -> Path:
    if path is None or str(path) == "":
        return DEFAULT_ROBOT
    p = Path(path)
    if not p.exists() and (ROBOTS_DIR / f"{p.name}.yaml").exists():
        return ROBOTS_DIR / f"{p.name}.yaml"
    return p


def _topic(section: dict[str, Any], key: str, what: str, required: bool = True) -> Topic | None:
    entry = section.get(key) if isinstance(section, dict) else None
    if entry is None:
        if required:
            raise KeyError(f"missing '{what}' (a mapping with 'topic' and 'type')")
        return None
    name, typ = str(entry["topic"]), str(entry["type"])
    check_name(name, f"topic of '{what}'")
    allowed = ALLOWED_TYPES[what.split(".")[-1]]
    if typ not in allowed:
        raise ValueError(f"'{what}': type {typ} is not supported (use {' or '.join(allowed)})")
    if not msgtypes.known(typ):
        raise ValueError(f"'{what}': unknown message type {typ}")
    return Topic(name, typ)


def _floats(values: Any, n: int, what: str) -> tuple[float, ...]:
    out = tuple(float(v) for v in values)
    if len(out) != n:
        raise ValueError(f"'{what}': expected {n} numbers, got {len(out)}")
    return out


def _parse(d: dict[str, Any], path: str) -> RobotFile:
    frames, rates, limits = d.get("frames", {}), d.get("rates", {}), d.get("limits", {})
    odo, arm, cam, boxes, estop = (d.get(k) or {} for k in ("odometry", "arm", "camera", "boxes", "estop"))
    joints = tuple(str(j) for j in arm.get("joints", ()))
    if len(joints) != 6:
        raise ValueError(f"'arm.joints': expected the 6 arm joint names, got {len(joints)}")
    tf = odo.get("tf") or {"topic": "/tf", "static_topic": "/tf_static"}
    ids = boxes.get("ids", "auto")
    estop_mode = str(estop.get("mode", "topic"))
    if estop_mode not in ("topic", "zero_twist"):
        raise ValueError(f"'estop.mode': {estop_mode!r} (use topic or zero_twist)")
    mode = str(d.get("zenoh_mode", "client"))
    if mode not in ("client", "peer"):
        raise ValueError(f"'zenoh_mode': {mode!r} (use client or peer)")
    rf = RobotFile(
        name=str(d.get("name", Path(path).stem)), path=path, domain_id=int(d.get("domain_id", 0)),
        namespace=check_name(str(d.get("namespace") or ""), "namespace"), flavour=Flavour(d.get("flavour", "rmw_zenoh")),
        zenoh_mode=mode, executive_node=str(d.get("executive_node", "namo_bt_executive")),
        robot_node=str(d.get("robot_node", "namo_sim_robot")),
        world_frame=str(frames.get("world", "odom")), base_frame=str(frames.get("base", "base_link")),
        tcp_frame=str(frames.get("tcp", "pusher_pad")), camera_frame=str(frames.get("camera", "camera_optical")),
        control_hz=float(rates.get("control_hz", 50.0)), camera_hz=float(rates.get("camera_hz", 2.0)),
        track_width=float(limits.get("track_width", 0.5)), max_track_speed=float(limits.get("max_track_speed", 0.6)),
        odom_timeout=float(limits.get("odom_timeout", 0.5)), command_timeout=float(limits.get("command_timeout", 0.5)),
        cmd_vel=_topic(d.get("base", {}), "cmd_vel", "cmd_vel"),  # type: ignore[arg-type]
        odom=_topic(odo, "odom", "odom"),  # type: ignore[arg-type]
        tf=Topic(check_name(str(tf.get("topic", "/tf")), "tf topic"), "tf2_msgs/msg/TFMessage"),
        tf_static=Topic(check_name(str(tf.get("static_topic", "/tf_static")), "tf topic"), "tf2_msgs/msg/TFMessage"),
        arm_joints=joints, arm_lower=_floats(arm["lower"], 6, "arm.lower"), arm_upper=_floats(arm["upper"], 6, "arm.upper"),
        joint_states=_topic(arm, "joint_states", "joint_states"),  # type: ignore[arg-type]
        arm_command=_topic({"c": arm.get("command")}, "c", "arm_command"),  # type: ignore[arg-type]
        trajectory_time=float((arm.get("command") or {}).get("time_from_start", 0.1)),
        image=_topic(cam, "image", "image", required=False), camera_info=_topic(cam, "info", "camera_info", required=False),
        boxes=_topic(boxes, "poses", "boxes", required=False),
        box_ids=None if ids in ("auto", None) else tuple(str(i) for i in ids),
        estop_mode=estop_mode, estop=_topic(estop, "topic", "estop", required=estop_mode == "topic"),
    )
    for what, value in (("rates.control_hz", rf.control_hz), ("limits.track_width", rf.track_width),
                        ("limits.max_track_speed", rf.max_track_speed), ("limits.odom_timeout", rf.odom_timeout),
                        ("limits.command_timeout", rf.command_timeout)):
        if not value > 0:
            raise ValueError(f"'{what}' must be positive, got {value}")
    return rf
