"""A backend of our own protocol played as a ROS 2 robot: ``namo-bt sim SCENE --ros2 [FILE]``.

:class:`Ros2RobotAdapter` shares the simulator's Zenoh session. It turns every native state into
odometry, joint states and TF (``world -> base``, ``base -> tcp``), the native box poses into a PoseArray,
and camera images (rendered only while some subscription token for the image topic exists) into
Image + CameraInfo + the camera's TF; it turns ROS 2 twists, arm commands and e-stop messages into native
commands, so validation, command timeout and e-stop stay the simulator's own.
"""

from __future__ import annotations

import itertools
import logging
import threading
import time
from typing import Any

import zenoh

from namo_bt.transport import keys
from namo_bt.transport.messages import BackendInfo, CameraImage, Command, EStop, ObjectPoses, RobotState
from namo_bt.transport.ros2 import convert
from namo_bt.transport.ros2.graph import Graph
from namo_bt.transport.ros2.names import SENSOR_QOS, EntityKind, Flavour, fully_qualified
from namo_bt.transport.ros2.node import Ros2Node
from namo_bt.transport.ros2.robot_file import RobotFile
from namo_bt.transport.ros2.tf import compose, inverse

log = logging.getLogger(__name__)


class Ros2RobotAdapter:
    def __init__(self, session: zenoh.Session, rf: RobotFile, robot: str, info: BackendInfo):
        self.session, self.rf, self.robot, self.info = session, rf, robot, info
        self.box_ids = rf.box_ids if rf.box_ids is not None else tuple(info.objects)
        self.client_id = f"ros2-adapter-{rf.robot_node}"
        self._seq = itertools.count(1)
        self._lock = threading.Lock()
        self._tracks = (0.0, 0.0)
        self._last_time = 0.0
        self._stop = threading.Event()
        n = self.node = Ros2Node(session, rf.robot_node, rf.namespace, rf.domain_id, rf.flavour, owns_session=False)
        self.pub_odom = n.publisher(rf.odom.name, rf.odom.type)
        self.pub_tf = n.publisher(rf.tf.name, rf.tf.type)
        self.pub_joints = n.publisher(rf.joint_states.name, rf.joint_states.type)
        self.pub_boxes = n.publisher(rf.boxes.name, rf.boxes.type) if rf.boxes is not None else None
        self.pub_image = self.pub_info = None
        if rf.image is not None and rf.camera_info is not None:
            self.pub_image = n.publisher(rf.image.name, rf.image.type, SENSOR_QOS)
            self.pub_info = n.publisher(rf.camera_info.name, rf.camera_info.type, SENSOR_QOS)
        n.subscription(rf.cmd_vel.name, rf.cmd_vel.type, self._on_twist)
        n.subscription(rf.arm_command.name, rf.arm_command.type, self._on_arm)
        if rf.estop_mode == "topic" and rf.estop is not None:
            n.subscription(rf.estop.name, rf.estop.type, self._on_estop)
        self.graph = Graph(session, rf.domain_id) if rf.flavour is Flavour.RMW_ZENOH else None
        self._native = [session.declare_subscriber(keys.state_key(robot), self._on_state),
                        session.declare_subscriber(keys.objects_key(robot), self._on_objects)]
        self._camera = threading.Thread(target=self._camera_loop, name="ros2-camera", daemon=True)
        if self.pub_image is not None and rf.camera_hz > 0:
            self._camera.start()
        log.info("serving robot %r as ROS 2 node %s (domain %d, namespace %r, %s)", robot, rf.robot_node,
                 rf.domain_id, rf.namespace or "/", rf.flavour.value)

    # -- native -> ROS 2 ---------------------------------------------------------------------------
    def _on_state(self, sample: zenoh.Sample) -> None:
        s = RobotState.decode(sample.payload.to_bytes())
        rf, b = self.rf, s.base
        self._last_time = s.time
        base7 = (b.x, b.y, 0.0, *convert.yaw_quat(b.yaw))
        self.pub_odom.publish(convert.odom_msg(rf, s.time, b.x, b.y, b.yaw, *s.velocity))
        self.pub_joints.publish(convert.joint_state_msg(rf, s.time, s.arm_q, s.arm_dq))
        tcp_in_base = compose(inverse(base7), tuple(s.tcp))  # type: ignore[arg-type]
        self.pub_tf.publish(convert.tf_msg([(rf.world_frame, rf.base_frame, s.time, base7),
                                            (rf.base_frame, rf.tcp_frame, s.time, tcp_in_base)]))

    def _on_objects(self, sample: zenoh.Sample) -> None:
        if self.pub_boxes is None:
            return
        objs = ObjectPoses.decode(sample.payload.to_bytes())
        if any(i not in objs.poses for i in self.box_ids):
            return
        poses = [(*objs.poses[i].position, *objs.poses[i].orientation) for i in self.box_ids]
        self.pub_boxes.publish(convert.pose_array_msg(self.rf, objs.time, poses))  # type: ignore[arg-type]

    def _image_wanted(self) -> bool:
        if self.graph is None:
            return True
        topic = fully_qualified(self.rf.namespace, self.rf.image.name)  # type: ignore[union-attr]
        return any(t.zid != self.node.name.zid for t in self.graph.endpoints(topic, EntityKind.SUBSCRIPTION))

    def _camera_loop(self) -> None:
        """Render at most ``camera_hz`` frames per second, and only while someone subscribes to the image
        (checked every 20 ms, so a new subscriber gets its first frame without waiting a whole period)."""
        period = 1.0 / self.rf.camera_hz
        last = -period
        while not self._stop.wait(0.02):
            if time.monotonic() - last < period or not self._image_wanted():
                continue
            last = time.monotonic()
            try:
                replies = list(self.session.get(keys.camera_key(self.robot), timeout=3.0))
            except zenoh.ZError:
                return
            raw = next((r.ok.payload.to_bytes() for r in replies if r.ok is not None), None)
            if raw is None or self._stop.is_set():
                continue
            img = CameraImage.decode(raw)
            image, info = convert.image_msgs(self.rf, img)
            T = img.T_wc
            from scipy.spatial.transform import Rotation

            q = Rotation.from_matrix([row[:3] for row in T[:3]]).as_quat()
            cam = (T[0][3], T[1][3], T[2][3], *map(float, q))
            self.pub_tf.publish(convert.tf_msg([(self.rf.world_frame, self.rf.camera_frame, img.time, cam)]))  # type: ignore[arg-type]
            self.pub_info.publish(info)  # type: ignore[union-attr]
            self.pub_image.publish(image)  # type: ignore[union-attr]

    # -- ROS 2 -> native ---------------------------------------------------------------------------
    def _put_command(self, left: float, right: float, arm: tuple[float, ...] | None) -> None:
        cmd = Command(left, right, arm, next(self._seq), self.client_id)
        self.session.put(keys.command_key(self.robot), cmd.encode())

    def _on_twist(self, msg: Any, _att: Any) -> None:
        v, omega = convert.twist_of(msg)
        half = 0.5 * omega * self.rf.track_width
        with self._lock:
            self._tracks = (v - half, v + half)
            self._put_command(*self._tracks, None)

    def _on_arm(self, msg: Any, _att: Any) -> None:
        targets = convert.arm_targets_of(self.rf, msg)
        if targets is None:
            log.warning("arm command on %s without the 6 joints %s: ignored", self.rf.arm_command.name,
                        ", ".join(self.rf.arm_joints))
            return
        with self._lock:
            self._put_command(*self._tracks, targets)

    def _on_estop(self, msg: Any, _att: Any) -> None:
        with self._lock:
            if msg.data:
                self._tracks = (0.0, 0.0)
            self.session.put(keys.estop_key(self.robot), EStop(bool(msg.data), next(self._seq), self.client_id).encode())

    def close(self) -> None:
        self._stop.set()
        if self._camera.is_alive():
            self._camera.join(timeout=5.0)
        for d in self._native:
            try:
                d.undeclare()
            except zenoh.ZError:
                pass
        if self.graph is not None:
            self.graph.undeclare()
        self.node.close()
