"""What the ROS 2 link puts on the wire, checked field by field against the documented layouts.

Expected values come from the rmw_zenoh design document (docs/design.md: the key-expression and
liveliness-token examples of demo_nodes_cpp's talker / listener, the attachment layout) and from type
hashes that ``ros2 topic info -v`` printed on ROS 2 Jazzy systems (quoted in public repositories); they are
written here as literals, never produced by our own encoder. Real Zenoh sessions on loopback.
"""

from __future__ import annotations

import struct
import threading
import time

import pytest
import zenoh
import zenoh.ext as zext
from rosbags.typesys import Stores, get_typestore

from namo_bt.transport.messages import Command
from namo_bt.transport.ros2 import msgtypes
from namo_bt.transport.ros2.client import Ros2Client
from namo_bt.transport.ros2.names import (
    SENSOR_QOS,
    Durability,
    EntityKind,
    History,
    NodeName,
    QoS,
    Reliability,
    endpoint_token,
    fully_qualified,
    node_token,
    qos_string,
    topic_key,
)
from namo_bt.transport.ros2.node import session_config
from namo_bt.transport.ros2.robot_file import load_robot_file
from namo_bt.transport.spawn import free_port

STRING_HASH = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"   # design doc examples

# (type, hash) as printed by `ros2 topic info -v` / rmw_zenoh keys on ROS 2 Jazzy
KNOWN_HASHES = [
    ("std_msgs/msg/String", STRING_HASH),
    ("geometry_msgs/msg/Twist", "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a"),
    ("nav_msgs/msg/Odometry", "RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0"),
    ("sensor_msgs/msg/JointState", "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e"),
    ("sensor_msgs/msg/Image", "RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47"),
    ("tf2_msgs/msg/TFMessage", "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087"),
    ("std_msgs/msg/Bool", "RIHS01_feb91e995ff9ebd09c0cb3d2aed18b11077585839fb5db80193b62d74528f6c9"),
    ("std_msgs/msg/Float64MultiArray", "RIHS01_1025ddc6b9552d191f89ef1a8d2f60f3d373e28b283d8891ddcc974e8c55397f"),
]


@pytest.mark.parametrize(("ros_type", "expected"), KNOWN_HASHES)
def test_rihs01_hashes_match_ros2(ros_type, expected):
    assert msgtypes.type_hash(ros_type) == expected


@pytest.mark.parametrize(("domain", "namespace", "topic", "expected"), [
    (0, "", "chatter", f"0/chatter/std_msgs::msg::dds_::String_/{STRING_HASH}"),
    (0, "/robot1", "chatter", f"0/robot1/chatter/std_msgs::msg::dds_::String_/{STRING_HASH}"),
    (2, "/robot1", "/chatter", f"2/chatter/std_msgs::msg::dds_::String_/{STRING_HASH}"),   # absolute name
])
def test_topic_keys_match_design_doc(domain, namespace, topic, expected):
    fq = fully_qualified(namespace, topic)
    assert topic_key(domain, fq, "std_msgs/msg/String", msgtypes.type_hash("std_msgs/msg/String")) == expected


def test_liveliness_tokens_match_design_doc_examples():
    listener = NodeName(2, "aac3178e146ba6f1fc6e6a4085e77f21", 0, "", "listener")
    assert node_token(listener) == "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%/listener"
    assert endpoint_token(listener, 10, EntityKind.SUBSCRIPTION, "/chatter", "std_msgs/msg/String", STRING_HASH,
                          QoS(depth=10)) == (
        "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/10/MS/%/%/listener/%chatter/std_msgs::msg::dds_::String_/"
        "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18/::,10:,:,:,,")
    talker = NodeName(2, "8b20917502ee955ac4476e0266340d5c", 0, "", "talker")
    assert endpoint_token(talker, 10, EntityKind.PUBLISHER, "/chatter", "std_msgs/msg/String", STRING_HASH,
                          QoS(depth=7)) == (
        "@ros2_lv/2/8b20917502ee955ac4476e0266340d5c/0/10/MP/%/%/talker/%chatter/std_msgs::msg::dds_::String_/"
        "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18/::,7:,:,:,,")


@pytest.mark.parametrize(("qos", "expected"), [
    # each field is empty when it equals rmw_zenoh's default (reliable, volatile, keep last, depth 42)
    (QoS(Reliability.RELIABLE, Durability.VOLATILE, History.KEEP_LAST, 42), "::,:,:,:,,"),
    (SENSOR_QOS, "2::,5:,:,:,,"),                                     # best effort, depth 5
    (QoS(Reliability.RELIABLE, Durability.TRANSIENT_LOCAL, History.KEEP_LAST, 1), ":1:,1:,:,:,,"),
    (QoS(Reliability.RELIABLE, Durability.VOLATILE, History.KEEP_ALL, 42), "::2,:,:,:,,"),
])
def test_qos_string_layout(qos, expected):
    assert qos_string(qos) == expected


def test_namespaced_tokens_mangle_slashes():
    node = NodeName(0, "abc", 0, "/robot1", "exec")
    tok = endpoint_token(node, 11, EntityKind.PUBLISHER, "/robot1/cmd_vel", "geometry_msgs/msg/Twist",
                         msgtypes.type_hash("geometry_msgs/msg/Twist"), QoS())
    assert tok.split("/")[6:10] == ["%", "%robot1", "exec", "%robot1%cmd_vel"]


class _Tap:
    """A bare Zenoh peer standing in for the robot: records data samples and liveliness tokens."""

    def __init__(self, endpoint: str):
        self.session = zenoh.open(session_config("peer", listen=[endpoint]))
        self.samples: list[tuple[str, bytes, bytes | None]] = []
        self.tokens: set[str] = set()
        self.lock = threading.Lock()
        self.subs = [
            self.session.declare_subscriber("0/**", self._on_sample),
            self.session.liveliness().declare_subscriber("@ros2_lv/0/**", self._on_token, history=True),
        ]

    def _on_sample(self, s: zenoh.Sample) -> None:
        with self.lock:
            self.samples.append((str(s.key_expr), s.payload.to_bytes(),
                                 s.attachment.to_bytes() if s.attachment is not None else None))

    def _on_token(self, s: zenoh.Sample) -> None:
        with self.lock:
            (self.tokens.add if s.kind == zenoh.SampleKind.PUT else self.tokens.discard)(str(s.key_expr))

    def wait(self, probe, timeout: float = 3.0):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            with self.lock:
                out = probe()
            if out:
                return out
            time.sleep(0.01)
        return probe()

    def close(self) -> None:
        for s in self.subs:
            s.undeclare()
        self.session.close()


@pytest.fixture
def tap_and_client():
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    tap = _Tap(endpoint)
    client = Ros2Client.connect(endpoint, load_robot_file(), ("o1",), mode="client")
    yield tap, client
    client.close()
    tap.close()


def test_commands_decode_as_a_ros2_node_would(tap_and_client):
    tap, client = tap_and_client
    twist_key = ("0/cmd_vel/geometry_msgs::msg::dds_::Twist_/"
                 "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a")
    # wait until the tap sees the executive's publisher token, so the first put is not lost
    assert tap.wait(lambda: any("/MP/" in t and "%cmd_vel/" in t for t in tap.tokens))
    arm = (0.1, 0.3, -0.3, 0.0, 0.2, 0.0)
    t0 = time.time_ns()
    client.send_command(Command(0.2, 0.4, arm=arm))
    client.send_command(Command(0.1, 0.1))
    twists = tap.wait(lambda: [s for s in tap.samples if s[0] == twist_key] if
                      len([s for s in tap.samples if s[0] == twist_key]) >= 2 else None)
    assert twists and len(twists) == 2
    ros = get_typestore(Stores.ROS2_JAZZY)
    first = ros.deserialize_cdr(twists[0][1], "geometry_msgs/msg/Twist")
    assert twists[0][1][:4] == b"\x00\x01\x00\x00"                  # CDR little-endian encapsulation
    assert first.linear.x == pytest.approx(0.3) and first.angular.z == pytest.approx((0.4 - 0.2) / 0.5)
    assert (first.linear.y, first.linear.z, first.angular.x, first.angular.y) == (0, 0, 0, 0)
    # attachment: int64 LE sequence number, int64 LE ns timestamp, 1 byte GID length (16), 16 GID bytes
    gids = []
    for i, (_key, _payload, att) in enumerate(twists):
        assert att is not None and len(att) == 33
        seq, stamp = struct.unpack_from("<qq", att)
        assert seq == i + 1
        assert t0 - 1e9 < stamp < time.time_ns() + 1e9
        assert att[16] == 16
        gids.append(att[17:])
        # zenoh's own deserializer reads the same fields (what rmw_zenoh's C++ side does)
        zseq, zstamp, zgid = zext.z_deserialize(tuple[zext.Int64, zext.Int64, list[zext.UInt8]], zenoh.ZBytes(att))
        assert (zseq, zstamp, bytes(zgid)) == (seq, stamp, att[17:])
    assert gids[0] == gids[1]
    arm_samples = [s for s in tap.samples if s[0].startswith("0/arm_controller/commands/")]
    assert arm_samples[0][0] == ("0/arm_controller/commands/std_msgs::msg::dds_::Float64MultiArray_/"
                                 "RIHS01_1025ddc6b9552d191f89ef1a8d2f60f3d373e28b283d8891ddcc974e8c55397f")
    data = ros.deserialize_cdr(arm_samples[0][1], "std_msgs/msg/Float64MultiArray").data
    assert tuple(data) == pytest.approx(arm)
    # e-stop: std_msgs/Bool true, then only zero twists while engaged
    client.estop(True)
    client.send_command(Command(0.3, 0.3))
    estop_key = ("0/estop/std_msgs::msg::dds_::Bool_/"
                 "RIHS01_feb91e995ff9ebd09c0cb3d2aed18b11077585839fb5db80193b62d74528f6c9")
    engaged = tap.wait(lambda: [s for s in tap.samples if s[0] == estop_key])
    assert ros.deserialize_cdr(engaged[0][1], "std_msgs/msg/Bool").data is True
    after = tap.wait(lambda: [s for s in tap.samples if s[0] == twist_key][2:] if
                     len([s for s in tap.samples if s[0] == twist_key]) >= 4 else None)
    assert all(ros.deserialize_cdr(p, "geometry_msgs/msg/Twist").linear.x == 0.0 for _k, p, _a in after)


def test_liveliness_tokens_of_the_executive(tap_and_client):
    tap, client = tap_and_client
    zid = str(client.session.info.zid())
    # tokens arrive one by one: wait for the node and every endpoint checked below (waiting for a count of
    # 7 once raced the last subscription's token)
    expected = {"%cmd_vel", "%arm_controller%commands", "%estop", "%odom", "%joint_states", "%tf", "%tf_static",
                "%boxes%poses"}

    def all_announced():
        mine = [t for t in tap.tokens if f"/{zid}/" in t]
        named = {t.split("/")[9] for t in mine if len(t.split("/")) > 9}
        return mine if expected <= named and any(t.split("/")[5] == "NN" for t in mine) else None

    tokens = tap.wait(all_announced)
    by_kind = {}
    for tok in tokens:
        parts = tok.split("/")
        assert parts[0] == "@ros2_lv" and parts[1] == "0" and parts[2] == zid
        assert parts[6] == "%" and parts[7] == "%" and parts[8] == "namo_bt_executive"
        by_kind.setdefault(parts[5], []).append(parts)
    (node,) = by_kind["NN"]
    assert len(node) == 9 and node[3] == node[4] == "0"
    pubs = {p[9]: p for p in by_kind["MP"]}
    subs = {p[9]: p for p in by_kind["MS"]}
    assert set(pubs) == {"%cmd_vel", "%arm_controller%commands", "%estop"}
    assert {"%odom", "%joint_states", "%tf", "%tf_static", "%boxes%poses"} <= set(subs)
    cmd = pubs["%cmd_vel"]
    assert len(cmd) == 13 and cmd[10] == "geometry_msgs::msg::dds_::Twist_"
    assert cmd[11] == "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a"
    assert cmd[12] == "::,10:,:,:,,"
    assert subs["%odom"][10] == "nav_msgs::msg::dds_::Odometry_"
    assert subs["%tf_static"][12] == ":1:,100:,:,:,,"          # transient local, depth 100 (tf2's static listener)
    entity_ids = [p[4] for p in by_kind["MP"] + by_kind["MS"]]
    assert len(set(entity_ids)) == len(entity_ids) and all(p[3] == "0" for p in by_kind["MP"] + by_kind["MS"])


def _robot_file(tmp_path, **changes):
    import yaml

    from namo_bt.transport.ros2.robot_file import DEFAULT_ROBOT

    data = yaml.safe_load(DEFAULT_ROBOT.read_text())
    for path, value in changes.items():
        node = data
        *parents, leaf = path.split("__")
        for p in parents:
            node = node[p]
        node[leaf] = value
    p = tmp_path / "robot.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


def test_bridge_flavour_uses_plain_topic_keys_without_attachments(tmp_path):
    rf = load_robot_file(_robot_file(tmp_path, flavour="ros2dds_bridge", namespace="/robot1"))
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    tap = _Tap(endpoint)
    got: list[tuple[str, bytes, bytes | None]] = []
    bridge_sub = tap.session.declare_subscriber("robot1/**", lambda s: got.append(
        (str(s.key_expr), s.payload.to_bytes(), s.attachment.to_bytes() if s.attachment is not None else None)))
    client = Ros2Client.connect(endpoint, rf, ("o1",), mode="client")
    try:
        time.sleep(0.3)
        assert not client.alive
        ros = get_typestore(Stores.ROS2_JAZZY)
        odom = msgtypes.make("nav_msgs/msg/Odometry", header={"frame_id": "odom"},
                             pose={"pose": {"position": {"x": 1.5}, "orientation": {"w": 1.0}}})
        tap.session.put("robot1/odom", bytes(ros.serialize_cdr(odom, "nav_msgs/msg/Odometry")))
        assert tap.wait(lambda: client.latest_state() is not None)
        assert client.latest_state().base.x == pytest.approx(1.5) and client.alive
        client.send_command(Command(0.1, 0.1))
        assert tap.wait(lambda: [g for g in got if g[0] == "robot1/cmd_vel"])
        key, payload, att = next(g for g in got if g[0] == "robot1/cmd_vel")
        assert att is None
        assert ros.deserialize_cdr(payload, "geometry_msgs/msg/Twist").linear.x == pytest.approx(0.1)
        assert not [t for t in tap.tokens if str(client.session.info.zid()) in t]    # no rmw_zenoh tokens
    finally:
        client.close()
        bridge_sub.undeclare()
        tap.close()


@pytest.mark.parametrize(("change", "message"), [
    ({"base__cmd_vel__type": "geometry_msgs/msg/Pose"}, "'cmd_vel': type geometry_msgs/msg/Pose is not supported"),
    ({"arm__joints": ["a", "b"]}, "expected the 6 arm joint names"),
    ({"limits__track_width": 0}, "'limits.track_width' must be positive"),
    ({"estop__mode": "shout"}, "'estop.mode'"),
    ({"zenoh_mode": "router"}, "'zenoh_mode'"),
])
def test_bad_robot_files_are_refused_with_the_entry(tmp_path, change, message):
    from namo_bt.transport.ros2.robot_file import RobotFileError

    with pytest.raises(RobotFileError, match=message.replace("(", r"\(").replace(".", r"\.")):
        load_robot_file(_robot_file(tmp_path, **change))


def test_twiststamped_and_trajectory_variants(tmp_path):
    from namo_bt.transport.ros2 import convert

    rf = load_robot_file(_robot_file(
        tmp_path, base__cmd_vel__type="geometry_msgs/msg/TwistStamped",
        arm__command={"topic": "arm_controller/joint_trajectory", "type": "trajectory_msgs/msg/JointTrajectory",
                      "time_from_start": 0.25}))
    ros = get_typestore(Stores.ROS2_JAZZY)
    tw = ros.deserialize_cdr(msgtypes.encode(rf.cmd_vel.type, convert.twist_msg(rf, 0.1, 0.3, 12.5)),
                             "geometry_msgs/msg/TwistStamped")
    assert tw.header.stamp.sec == 12 and tw.header.stamp.nanosec == 500_000_000 and tw.header.frame_id == "base_link"
    assert tw.twist.linear.x == pytest.approx(0.2) and tw.twist.angular.z == pytest.approx(0.4)
    q = (0.1, 0.2, -0.3, 0.0, 0.1, 0.0)
    traj = ros.deserialize_cdr(msgtypes.encode(rf.arm_command.type, convert.arm_command_msg(rf, q, 1.0)),
                               "trajectory_msgs/msg/JointTrajectory")
    assert list(traj.joint_names) == ["joint1", "joint2", "joint3", "joint4", "joint5", "joint6"]
    assert tuple(traj.points[0].positions) == pytest.approx(q)
    assert (traj.points[0].time_from_start.sec, traj.points[0].time_from_start.nanosec) == (0, 250_000_000)
    assert convert.arm_targets_of(rf, traj) == pytest.approx(q)


@pytest.mark.parametrize("image_type", ["sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage"])
def test_camera_messages_round_trip_through_cdr(tmp_path, image_type):
    import numpy as np

    from namo_bt.transport.messages import CameraImage
    from namo_bt.transport.ros2 import convert

    rf = load_robot_file(_robot_file(tmp_path, camera__image={"topic": "camera/image", "type": image_type}))
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 255, size=(6, 8, 3), dtype=np.uint8)
    eye = tuple(tuple(float(i == j) for j in range(4)) for i in range(4))
    img = CameraImage(8, 6, (400.0, 401.0, 3.5, 2.5), eye, 7.25, rgb.tobytes())
    image, info = convert.image_msgs(rf, img)
    ros = get_typestore(Stores.ROS2_JAZZY)
    image = ros.deserialize_cdr(msgtypes.encode(image_type, image), image_type)
    info = ros.deserialize_cdr(msgtypes.encode("sensor_msgs/msg/CameraInfo", info), "sensor_msgs/msg/CameraInfo")
    assert image.header.frame_id == "camera_optical" and convert.seconds(image.header.stamp) == pytest.approx(7.25)
    width, height, data = convert.rgb_of(image)
    assert (width, height) == (8, 6) and data == rgb.tobytes()           # lossless (raw or PNG)
    assert convert.intrinsics_of(info) == (400.0, 401.0, 3.5, 2.5)
    assert (info.width, info.height) == (8, 6) and list(info.k[6:]) == [0.0, 0.0, 1.0]
