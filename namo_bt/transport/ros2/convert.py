"""Pure conversions between our interface's values and ROS 2 messages (built with ``msgtypes.make``)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from namo_bt.transport.messages import CameraImage
from namo_bt.transport.ros2 import msgtypes
from namo_bt.transport.ros2.robot_file import RobotFile
from namo_bt.transport.ros2.tf import Pose7


def stamp(t: float) -> dict[str, int]:
    """builtin_interfaces/Time of ``t`` seconds."""
    sec = math.floor(t)
    return {"sec": int(sec), "nanosec": min(999_999_999, int(round((t - sec) * 1e9)))}


def seconds(stamp_msg: Any) -> float:
    return stamp_msg.sec + stamp_msg.nanosec * 1e-9


def yaw_quat(yaw: float) -> tuple[float, float, float, float]:
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


def quat_yaw(q: Any) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def _pose(p: Pose7) -> dict[str, Any]:
    return {"position": {"x": p[0], "y": p[1], "z": p[2]},
            "orientation": {"x": p[3], "y": p[4], "z": p[5], "w": p[6]}}


def pose7(pose_msg: Any) -> Pose7:
    p, q = pose_msg.position, pose_msg.orientation
    return (p.x, p.y, p.z, q.x, q.y, q.z, q.w)


# -- base ----------------------------------------------------------------------------------------------
def twist_msg(rf: RobotFile, left: float, right: float, t: float) -> Any:
    """Track speeds -> (v, omega) with the robot's track width, as Twist or TwistStamped."""
    v, omega = 0.5 * (left + right), (right - left) / rf.track_width
    twist = {"linear": {"x": v}, "angular": {"z": omega}}
    if rf.cmd_vel.type.endswith("TwistStamped"):
        return msgtypes.make(rf.cmd_vel.type, header={"stamp": stamp(t), "frame_id": rf.base_frame}, twist=twist)
    return msgtypes.make(rf.cmd_vel.type, **twist)


def twist_of(msg: Any) -> tuple[float, float]:
    """(v, omega) of a Twist or TwistStamped."""
    tw = msg.twist if hasattr(msg, "twist") else msg
    return float(tw.linear.x), float(tw.angular.z)


def odom_msg(rf: RobotFile, t: float, x: float, y: float, yaw: float, v: float, omega: float) -> Any:
    return msgtypes.make(rf.odom.type, header={"stamp": stamp(t), "frame_id": rf.world_frame},
                         child_frame_id=rf.base_frame, pose={"pose": _pose((x, y, 0.0, *yaw_quat(yaw)))},
                         twist={"twist": {"linear": {"x": v}, "angular": {"z": omega}}})


def tf_msg(transforms: list[tuple[str, str, float, Pose7]]) -> Any:
    """A TFMessage of (parent, child, stamp, pose) entries."""
    return msgtypes.make("tf2_msgs/msg/TFMessage", transforms=[
        {"header": {"stamp": stamp(t), "frame_id": parent}, "child_frame_id": child,
         "transform": {"translation": {"x": p[0], "y": p[1], "z": p[2]},
                       "rotation": {"x": p[3], "y": p[4], "z": p[5], "w": p[6]}}}
        for parent, child, t, p in transforms])


def tf_entries(msg: Any) -> list[tuple[str, str, float, Pose7]]:
    out = []
    for tr in msg.transforms:
        a, r = tr.transform.translation, tr.transform.rotation
        out.append((tr.header.frame_id, tr.child_frame_id, seconds(tr.header.stamp), (a.x, a.y, a.z, r.x, r.y, r.z, r.w)))
    return out


# -- arm -----------------------------------------------------------------------------------------------
def joint_state_msg(rf: RobotFile, t: float, q: Any, dq: Any) -> Any:
    return msgtypes.make(rf.joint_states.type, header={"stamp": stamp(t)}, name=list(rf.arm_joints),
                         position=list(q), velocity=list(dq))


def arm_of(rf: RobotFile, msg: Any) -> tuple[tuple[float, ...], tuple[float, ...]] | None:
    """(q, dq) of the arm joints in the robot file's order; None if a joint is missing."""
    index = {n: i for i, n in enumerate(msg.name)}
    if any(j not in index for j in rf.arm_joints):
        return None
    q = tuple(float(msg.position[index[j]]) for j in rf.arm_joints)
    dq = tuple(float(msg.velocity[index[j]]) if len(msg.velocity) == len(msg.name) else 0.0 for j in rf.arm_joints)
    return q, dq


def arm_command_msg(rf: RobotFile, q: Any, t: float) -> Any:
    """Joint position targets as Float64MultiArray (forward-position controller) or a one-point trajectory."""
    if rf.arm_command.type == "std_msgs/msg/Float64MultiArray":
        return msgtypes.make(rf.arm_command.type, data=list(q))
    dt = rf.trajectory_time
    return msgtypes.make(rf.arm_command.type, header={"stamp": stamp(t)}, joint_names=list(rf.arm_joints),
                         points=[{"positions": list(q), "time_from_start": {"sec": int(dt), "nanosec": int(round((dt % 1) * 1e9))}}])


def arm_targets_of(rf: RobotFile, msg: Any) -> tuple[float, ...] | None:
    """The joint targets of an arm command message (the last trajectory point), or None if unusable."""
    if rf.arm_command.type == "std_msgs/msg/Float64MultiArray":
        data = tuple(float(v) for v in msg.data)
        return data if len(data) == 6 else None
    if not msg.points:
        return None
    index = {n: i for i, n in enumerate(msg.joint_names)}
    if any(j not in index for j in rf.arm_joints):
        return None
    pos = msg.points[-1].positions
    return tuple(float(pos[index[j]]) for j in rf.arm_joints)


# -- boxes ---------------------------------------------------------------------------------------------
def pose_array_msg(rf: RobotFile, t: float, poses: list[Pose7]) -> Any:
    assert rf.boxes is not None
    return msgtypes.make(rf.boxes.type, header={"stamp": stamp(t), "frame_id": rf.world_frame},
                         poses=[_pose(p) for p in poses])


# -- camera --------------------------------------------------------------------------------------------
def image_msgs(rf: RobotFile, img: CameraImage) -> tuple[Any, Any]:
    """(Image or CompressedImage, CameraInfo) of one camera image; frame = the robot file's camera frame."""
    assert rf.image is not None and rf.camera_info is not None
    header = {"stamp": stamp(img.time), "frame_id": rf.camera_frame}
    if rf.image.type.endswith("CompressedImage"):
        import cv2

        ok, png = cv2.imencode(".png", img.array()[:, :, ::-1])
        image = msgtypes.make(rf.image.type, header=header, format="rgb8; png compressed bgr8",
                              data=np.frombuffer(png.tobytes() if ok else b"", dtype=np.uint8))
    else:
        image = msgtypes.make(rf.image.type, header=header, height=img.height, width=img.width, encoding="rgb8",
                              is_bigendian=0, step=3 * img.width, data=np.frombuffer(img.rgb, dtype=np.uint8))
    fx, fy, cx, cy = img.intrinsics
    k = [fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0]
    p = [fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0]
    info = msgtypes.make(rf.camera_info.type, header=header, height=img.height, width=img.width,
                         distortion_model="plumb_bob", d=[0.0] * 5, k=k,
                         r=[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0], p=p)
    return image, info


def rgb_of(msg: Any) -> tuple[int, int, bytes]:
    """(width, height, RGB bytes) of an Image (rgb8 / bgr8) or CompressedImage; ValueError otherwise."""
    if hasattr(msg, "format"):
        import cv2

        bgr = cv2.imdecode(np.asarray(msg.data, dtype=np.uint8), cv2.IMREAD_COLOR)
        if bgr is None:
            raise ValueError("compressed image does not decode")
        return bgr.shape[1], bgr.shape[0], np.ascontiguousarray(bgr[:, :, ::-1]).tobytes()
    if msg.encoding not in ("rgb8", "bgr8"):
        raise ValueError(f"image encoding {msg.encoding!r} is not supported (rgb8 or bgr8)")
    arr = np.asarray(msg.data, dtype=np.uint8).reshape(msg.height, msg.step)[:, :3 * msg.width]
    arr = arr.reshape(msg.height, msg.width, 3)
    if msg.encoding == "bgr8":
        arr = arr[:, :, ::-1]
    return msg.width, msg.height, np.ascontiguousarray(arr).tobytes()


def intrinsics_of(info: Any) -> tuple[float, float, float, float]:
    k = info.k
    return float(k[0]), float(k[4]), float(k[2]), float(k[5])
