"""The executive's side of the ROS 2 link: :class:`Ros2Client` speaks to a ROS 2 robot like
:class:`~namo_bt.transport.client.BackendClient` speaks to our own backends (the real-time subset the
skills use: state, box poses, commands, e-stop, camera images, liveliness).

The robot state is assembled from the robot's topics: base pose and velocity from odometry, arm joints from
joint states, the pusher pad and camera poses from TF. Safety: commands stop (zero twist) when the client
closes; a robot whose odometry is older than ``odom_timeout`` makes :meth:`wait_for_state` raise, so the
running skill fails; the robot counts as gone when its odometry publisher's liveliness token is deleted.
"""

from __future__ import annotations

import itertools
import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import zenoh

from namo_bt.geometry import Pose2
from namo_bt.transport.client import BackendError
from namo_bt.transport.messages import BackendInfo, CameraImage, Command, ObjectPose, RobotState
from namo_bt.transport.ros2 import convert, msgtypes
from namo_bt.transport.ros2.camera import CameraFeed
from namo_bt.transport.ros2.graph import Graph
from namo_bt.transport.ros2.names import (
    STATIC_TF_QOS,
    EntityKind,
    Flavour,
    Token,
    fully_qualified,
)
from namo_bt.transport.ros2.node import Refusal, Ros2Node, session_config
from namo_bt.transport.ros2.robot_file import RobotFile
from namo_bt.transport.ros2.tf import TfBuffer

log = logging.getLogger(__name__)
LivelinessCallback = Callable[[bool, str], None]


@dataclass(frozen=True)
class _Odom:
    t: float
    base: Pose2
    v: float
    omega: float
    arrived: float          # time.monotonic() of arrival


class Ros2Client:
    """One ROS 2 node (``executive_node`` of the robot file) commanding one robot."""

    def __init__(self, session: zenoh.Session, rf: RobotFile, box_ids: tuple[str, ...] = (), endpoint: str = "",
                 owns_session: bool = True):
        self.session, self.rf, self.endpoint = session, rf, endpoint
        self.robot = rf.name
        self.box_ids = rf.box_ids if rf.box_ids is not None else tuple(box_ids)
        self.client_id = f"ros2-{rf.executive_node}"
        self._lock = threading.Condition()
        self._seq = itertools.count(1)
        self._state_seq = 0
        self._odom: _Odom | None = None
        self._arm: tuple[tuple[float, ...], tuple[float, ...]] | None = None
        self._boxes: dict[str, ObjectPose] = {}
        self._tracks_cmd = (0.0, 0.0)
        self._arm_target: tuple[float, ...] | None = None
        self._estop = False
        self._closed = False
        self._callbacks: list[LivelinessCallback] = []
        self._robot_ids: set[str] = set()
        self.tf = TfBuffer()
        self.node = Ros2Node(session, rf.executive_node, rf.namespace, rf.domain_id, rf.flavour, owns_session)
        self.camera = CameraFeed(self.node, rf, self.tf)
        self._declare(rf)
        self.graph: Graph | None = None
        if rf.flavour is Flavour.RMW_ZENOH:
            self.graph = Graph(session, rf.domain_id)
            self.graph.on_change(self._on_graph)

    @classmethod
    def connect(cls, endpoint: str, rf: RobotFile, box_ids: tuple[str, ...] = (), mode: str | None = None) -> Ros2Client:
        """Open a Zenoh session to ``endpoint`` (the robot's router, as a client, unless ``mode`` says peer)."""
        mode = mode or rf.zenoh_mode
        try:
            session = zenoh.open(session_config(mode, connect=[endpoint]))
        except (ValueError, zenoh.ZError) as exc:
            why = str(exc).split(" at /")[0]             # Zenoh appends its source location
            raise BackendError(f"cannot reach {endpoint} as a Zenoh {mode} ({why}); is the robot's rmw_zenohd "
                               f"router or `namo-bt sim --ros2` listening there?") from None
        return cls(session, rf, box_ids, endpoint)

    # -- declarations ------------------------------------------------------------------------------
    def _declare(self, rf: RobotFile) -> None:
        n = self.node
        self.pub_cmd = n.publisher(rf.cmd_vel.name, rf.cmd_vel.type)
        self.pub_arm = n.publisher(rf.arm_command.name, rf.arm_command.type)
        self.pub_estop = n.publisher(rf.estop.name, rf.estop.type) if rf.estop is not None else None
        n.subscription(rf.odom.name, rf.odom.type, self._on_odom)
        n.subscription(rf.joint_states.name, rf.joint_states.type, self._on_joints)
        n.subscription(rf.tf.name, rf.tf.type, lambda m, _a: self._on_tf(m, False))
        n.subscription(rf.tf_static.name, rf.tf_static.type, lambda m, _a: self._on_tf(m, True), STATIC_TF_QOS)
        if rf.boxes is not None:
            n.subscription(rf.boxes.name, rf.boxes.type, self._on_boxes)
        self.odom_topic = fully_qualified(rf.namespace, rf.odom.name)
        self._subscribed = {fully_qualified(rf.namespace, t.name): t.type for t in
                            (rf.odom, rf.joint_states, rf.tf, rf.tf_static, rf.boxes, rf.image, rf.camera_info) if t}

    # -- subscriptions -----------------------------------------------------------------------------
    def _on_odom(self, msg: Any, _att: Any) -> None:
        p = msg.pose.pose
        v, omega = convert.twist_of(msg.twist)
        t = convert.seconds(msg.header.stamp)
        odom = _Odom(t, Pose2(p.position.x, p.position.y, convert.quat_yaw(p.orientation)), v, omega,
                     time.monotonic())
        self.tf.add(msg.header.frame_id, msg.child_frame_id, t, (p.position.x, p.position.y, p.position.z,
                    p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w))
        with self._lock:
            self._odom = odom
            self._state_seq += 1
            self._lock.notify_all()

    def _on_joints(self, msg: Any, _att: Any) -> None:
        arm = convert.arm_of(self.rf, msg)
        if arm is not None:
            with self._lock:
                self._arm = arm

    def _on_tf(self, msg: Any, static: bool) -> None:
        for parent, child, t, pose in convert.tf_entries(msg):
            self.tf.add(parent, child, t, pose, static)

    def _on_boxes(self, msg: Any, _att: Any) -> None:
        if msg.header.frame_id.lstrip("/") != self.rf.world_frame:
            log.warning("box poses in frame %r, expected %r: ignored", msg.header.frame_id, self.rf.world_frame)
            return
        if len(msg.poses) != len(self.box_ids):
            log.warning("box poses: %d poses for %d box ids: ignored", len(msg.poses), len(self.box_ids))
            return
        poses = {}
        for box_id, pose in zip(self.box_ids, msg.poses, strict=True):
            p7 = convert.pose7(pose)
            poses[box_id] = ObjectPose(p7[:3], p7[3:])
        with self._lock:
            self._boxes = poses

    # -- liveliness ----------------------------------------------------------------------------------
    def _on_graph(self, up: bool, tok: Token) -> None:
        if tok.kind is EntityKind.PUBLISHER and tok.topic in self._subscribed:
            want = msgtypes.type_hash(self._subscribed[tok.topic])
            if up and tok.type_hash != want:
                reason = (f"topic {tok.topic}: node {tok.node} publishes hash {tok.type_hash}; this link expects "
                          f"{self._subscribed[tok.topic]} with hash {want}")
                log.error("%s", reason)
                self.node.refusals.append(Refusal(tok.topic, reason))
                return
        if tok.kind is not EntityKind.PUBLISHER or tok.topic != self.odom_topic or tok.zid == self.node.name.zid:
            return
        robot_id = f"{tok.node}@{tok.zid}"
        with self._lock:
            (self._robot_ids.add if up else self._robot_ids.discard)(robot_id)
        if not up:
            log.warning("robot %s (odometry publisher) is gone", robot_id)
        for cb in list(self._callbacks):
            try:
                cb(up, robot_id)
            except Exception:  # noqa: BLE001
                log.exception("liveliness callback failed")

    @property
    def alive(self) -> bool:
        if self.rf.flavour is Flavour.BRIDGE:      # no tokens through the bridge: fresh odometry means alive
            odom = self._odom
            return odom is not None and time.monotonic() - odom.arrived <= max(1.0, self.rf.odom_timeout)
        return bool(self._robot_ids)

    @property
    def backend_ids(self) -> set[str]:
        return set(self._robot_ids)

    def on_liveliness(self, callback: LivelinessCallback) -> None:
        self._callbacks.append(callback)

    def refusals(self) -> list[Refusal]:
        return list(self.node.refusals)

    def rejections(self) -> list:
        return []

    # -- backend interface -----------------------------------------------------------------------------
    def info(self, timeout: float = 1.0) -> BackendInfo:
        rf = self.rf
        period = 1.0 / rf.control_hz
        return BackendInfo(backend_id=next(iter(self._robot_ids), rf.robot_node), kind="robot", mode="realtime",
                           control_period=period, physics_dt=period, command_timeout=rf.command_timeout,
                           max_track_speed=rf.max_track_speed, track_width=rf.track_width,
                           arm_joints=rf.arm_joints, arm_lower=rf.arm_lower, arm_upper=rf.arm_upper,
                           scene="", objects=self.box_ids, state_seq=self._state_seq)

    def _missing(self) -> list[str]:
        """What the link still lacks before the skills can run (empty when ready)."""
        rf, missing = self.rf, []
        if not self.alive:
            missing.append(f"an odometry publisher on {self.odom_topic}")
        if self._odom is None:
            missing.append(f"odometry on {self.odom_topic}")
        if self._arm is None:
            missing.append(f"joint states with {', '.join(rf.arm_joints)}")
        if self.tf.lookup(rf.world_frame, rf.tcp_frame) is None:
            missing.append(f"TF from {rf.world_frame} to {rf.tcp_frame}")
        if self.box_ids and not self._boxes:
            # the skills read every box's pose from the first tick: a mission must not start before them
            missing.append(f"box poses on {rf.boxes.name} for {', '.join(self.box_ids)}")
        return missing

    def require_backend(self, timeout: float = 5.0) -> BackendInfo:
        """Wait for the robot: its odometry publisher, odometry, joint states, the pusher pad's TF and the
        box poses."""
        deadline = time.monotonic() + timeout
        while self._missing() and time.monotonic() < deadline:
            with self._lock:
                self._lock.wait(0.02)
        missing = self._missing()
        if missing:
            where = f" at {self.endpoint}" if self.endpoint else ""
            raise BackendError(f"no ROS 2 robot ready{where} within {timeout:g} s (domain {self.rf.domain_id}); "
                               f"missing: {'; '.join(missing)} (is the robot or `namo-bt sim --ros2` up?)")
        return self.info()

    def wait_for_backend(self, timeout: float = 5.0) -> bool:
        try:
            self.require_backend(timeout)
            return True
        except BackendError:
            return False

    def watch_state(self, on: bool = True) -> None:
        """The ROS 2 link always subscribes (a real robot is real time)."""

    def latest_state(self) -> RobotState | None:
        with self._lock:
            odom, arm, seq = self._odom, self._arm, self._state_seq
        if odom is None:
            return None
        return self._state(odom, arm, seq)

    def _state(self, odom: _Odom, arm: Any, seq: int) -> RobotState:
        rf = self.rf
        q, dq = arm if arm is not None else ((0.0,) * 6, (0.0,) * 6)
        tcp = self.tf.lookup(rf.world_frame, rf.tcp_frame)
        if tcp is None:
            tcp = (odom.base.x, odom.base.y, 0.0, *convert.yaw_quat(odom.base.yaw))
        half = 0.5 * odom.omega * rf.track_width
        return RobotState(seq=seq, time=odom.t, base=odom.base, velocity=(odom.v, odom.omega),
                          tracks=(odom.v - half, odom.v + half), tracks_cmd=self._tracks_cmd, arm_q=q, arm_dq=dq,
                          arm_target=self._arm_target or q, tcp=tuple(tcp), estop=self._estop)

    def wait_for_state(self, timeout: float = 1.0) -> RobotState | None:
        """The newest state; raises BackendError when odometry is older than ``odom_timeout``."""
        with self._lock:
            self._lock.wait_for(lambda: self._odom is not None, timeout)
            odom = self._odom
        if odom is None:
            return None
        age = time.monotonic() - odom.arrived
        if age > self.rf.odom_timeout:
            raise BackendError(f"odometry on {self.odom_topic} silent for {age:.2f} s "
                               f"(limit {self.rf.odom_timeout:g} s): robot stopped reporting")
        return self.latest_state()

    def latest_snapshot(self) -> tuple[RobotState, dict[str, ObjectPose]] | None:
        state = self.latest_state()
        return None if state is None else (state, self.object_poses())

    def object_poses(self) -> dict[str, ObjectPose]:
        with self._lock:
            return dict(self._boxes)

    # -- commands --------------------------------------------------------------------------------------
    def send_command(self, cmd: Command) -> Command:
        """Publish the twist of the track speeds (and the arm targets if given); zero while e-stopped."""
        left, right = (0.0, 0.0) if self._estop else (cmd.left, cmd.right)
        now = self._now()
        self.pub_cmd.publish(convert.twist_msg(self.rf, left, right, now))
        self._tracks_cmd = (left, right)
        if cmd.arm is not None and not self._estop:
            self.pub_arm.publish(convert.arm_command_msg(self.rf, cmd.arm, now))
            self._arm_target = tuple(cmd.arm)
        return Command(left, right, cmd.arm, next(self._seq), self.client_id)

    def stop(self) -> None:
        self.send_command(Command(0.0, 0.0))

    def estop(self, engage: bool = True) -> None:
        """Engage / release: a std_msgs/Bool on the e-stop topic, or (``zero_twist``) latched zero twists."""
        if engage:
            self._estop = True
        if self.pub_estop is not None:
            self.pub_estop.publish(msgtypes.make(self.rf.estop.type, data=bool(engage)))  # type: ignore[union-attr]
        if engage:
            self.pub_cmd.publish(convert.twist_msg(self.rf, 0.0, 0.0, self._now()))
            self._tracks_cmd = (0.0, 0.0)
        else:
            self._estop = False

    def _now(self) -> float:
        odom = self._odom
        return odom.t if odom is not None else 0.0

    def step_full(self, *_args: Any, **_kw: Any) -> Any:
        raise BackendError("a ROS 2 robot runs in real time: there is no lock-step 'step'")

    def load_scene(self, *_args: Any, **_kw: Any) -> Any:
        raise BackendError("a ROS 2 robot has no scene to load")

    # -- camera ----------------------------------------------------------------------------------------
    def request_image(self, timeout: float = 3.0) -> CameraImage:
        """The next camera image after this call, with CameraInfo intrinsics and the TF camera pose."""
        return self.camera.request(timeout)

    def request_image_async(self, timeout: float = 3.0) -> Any:
        from concurrent.futures import ThreadPoolExecutor

        pool = ThreadPoolExecutor(max_workers=1)
        fut = pool.submit(self.request_image, timeout)
        pool.shutdown(wait=False)
        return fut

    # -- lifecycle -----------------------------------------------------------------------------------
    def close(self) -> None:
        """Command a zero twist, undeclare everything (tokens vanish) and close the session."""
        if self._closed:
            return
        self._closed = True
        try:
            self.pub_cmd.publish(convert.twist_msg(self.rf, 0.0, 0.0, self._now()))
        except zenoh.ZError:
            pass
        if self.graph is not None:
            self.graph.undeclare()
        self.node.close()

    def __enter__(self) -> Ros2Client:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
