"""Faults on the ROS 2 link, from a hand-made robot (a bare Zenoh peer putting raw samples on the keys):
wrong type hash, garbage CDR, bad attachments, duplicate and reordered samples, silenced odometry.

The fake robot builds its keys and attachments by hand from the rmw_zenoh design document's layout and
its payloads with ``rosbags`` directly.
"""

from __future__ import annotations

import struct
import time

import pytest
import zenoh
from rosbags.typesys import Stores, get_typestore

from namo_bt.transport.client import BackendError
from namo_bt.transport.ros2.client import Ros2Client
from namo_bt.transport.ros2.node import session_config
from namo_bt.transport.ros2.robot_file import load_robot_file
from namo_bt.transport.spawn import free_port

ROS = get_typestore(Stores.ROS2_JAZZY)
ODOM_HASH = "RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0"
ODOM_KEY = f"0/odom/nav_msgs::msg::dds_::Odometry_/{ODOM_HASH}"
WRONG = "RIHS01_" + "ab" * 32
GID = bytes(range(16))


def odom_cdr(x: float, t: float = 1.0) -> bytes:
    T = ROS.types
    sec = int(t)
    header = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=int((t - sec) * 1e9)),
                                      frame_id="odom")
    import numpy as np

    pose = T["geometry_msgs/msg/PoseWithCovariance"](
        pose=T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=x, y=0.0, z=0.0),
                                         orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)),
        covariance=np.zeros(36))
    V = T["geometry_msgs/msg/Vector3"]
    twist = T["geometry_msgs/msg/TwistWithCovariance"](
        twist=T["geometry_msgs/msg/Twist"](linear=V(x=0.0, y=0.0, z=0.0), angular=V(x=0.0, y=0.0, z=0.0)),
        covariance=np.zeros(36))
    msg = T["nav_msgs/msg/Odometry"](header=header, child_frame_id="base_link", pose=pose, twist=twist)
    return bytes(ROS.serialize_cdr(msg, "nav_msgs/msg/Odometry"))


def attachment(seq: int, stamp_ns: int, gid: bytes = GID) -> bytes:
    return struct.pack("<qqB", seq, stamp_ns, 16) + gid


@pytest.fixture
def robot_and_client():
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    robot = zenoh.open(session_config("peer", listen=[endpoint]))
    client = Ros2Client.connect(endpoint, load_robot_file(), ("o1",), mode="client")
    time.sleep(0.3)                                   # both sessions up and the subscriptions declared
    yield robot, client
    client.close()
    robot.close()


def wait(probe, timeout: float = 2.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end and not probe():
        time.sleep(0.01)
    return probe()


def test_wrong_type_hash_is_refused_naming_topic_and_both_hashes(robot_and_client):
    robot, client = robot_and_client
    robot.put(f"0/odom/nav_msgs::msg::dds_::Odometry_/{WRONG}", odom_cdr(1.0), attachment=attachment(1, time.time_ns()))
    assert wait(lambda: client.refusals())
    reason = client.refusals()[0].reason
    assert "/odom" in reason and WRONG in reason and ODOM_HASH in reason
    assert client.latest_state() is None


def test_publisher_token_with_wrong_hash_is_refused(robot_and_client):
    robot, client = robot_and_client
    zid = str(robot.info.zid())
    token = robot.liveliness().declare_token(
        f"@ros2_lv/0/{zid}/0/10/MP/%/%/bad_robot/%odom/nav_msgs::msg::dds_::Odometry_/{WRONG}/::,10:,:,:,,")
    assert wait(lambda: client.refusals())
    reason = client.refusals()[0].reason
    assert "/odom" in reason and WRONG in reason and ODOM_HASH in reason and "bad_robot" in reason
    assert not client.alive                            # a wrongly typed odometry publisher is no robot
    token.undeclare()


def test_garbage_cdr_and_bad_attachments_are_refused(robot_and_client):
    robot, client = robot_and_client
    robot.put(ODOM_KEY, b"\x00\x01\x00\x00garbage!", attachment=attachment(1, time.time_ns()))
    robot.put(ODOM_KEY, odom_cdr(1.0))                                      # no attachment at all
    robot.put(ODOM_KEY, odom_cdr(1.0), attachment=b"\x01\x02\x03")           # truncated attachment
    assert wait(lambda: len(client.refusals()) == 3)
    reasons = [r.reason for r in client.refusals()]
    assert "not a valid CDR nav_msgs/msg/Odometry" in reasons[0]
    assert all("attachment" in r for r in reasons[1:])
    assert client.latest_state() is None
    robot.put(ODOM_KEY, odom_cdr(2.0), attachment=attachment(2, time.time_ns()))   # the link still works
    assert wait(lambda: client.latest_state() is not None)
    assert client.latest_state().base.x == pytest.approx(2.0)


def test_duplicate_and_reordered_samples_are_ignored(robot_and_client):
    robot, client = robot_and_client
    now = time.time_ns()
    for seq, x, stamp in [(1, 1.0, now), (3, 3.0, now + 2000), (3, 99.0, now + 3000),   # duplicate seq
                          (2, 2.0, now + 1000),                                         # reordered
                          (4, 98.0, now - 5000)]:                                       # stale timestamp
        robot.put(ODOM_KEY, odom_cdr(x), attachment=attachment(seq, stamp))
    robot.put(ODOM_KEY, odom_cdr(5.0), attachment=attachment(1, now, gid=b"\xff" * 16))   # another publisher
    sub = next(d for d in client.node._decls if getattr(d, "topic", "") == "/odom" and hasattr(d, "ignored"))
    assert wait(lambda: sub.received + sub.ignored == 6)
    assert sub.ignored == 3 and sub.received == 3
    assert client.latest_state().base.x == pytest.approx(5.0)


def test_silent_odometry_fails_the_state_request(robot_and_client):
    robot, client = robot_and_client
    robot.put(ODOM_KEY, odom_cdr(1.0), attachment=attachment(1, time.time_ns()))
    assert wait(lambda: client.latest_state() is not None)
    assert client.wait_for_state().base.x == pytest.approx(1.0)       # fresh: fine
    time.sleep(0.6)
    with pytest.raises(BackendError, match=r"odometry on /odom silent for 0\.[6-9]\d s \(limit 0\.5 s\)"):
        client.wait_for_state()


def test_no_robot_is_a_clear_error(robot_and_client):
    _robot, client = robot_and_client
    t0 = time.monotonic()
    with pytest.raises(BackendError, match=r"no ROS 2 robot ready .* missing: an odometry publisher on /odom; "
                                           r"odometry on /odom; joint states with joint1.*TF from odom to pusher_pad"):
        client.require_backend(timeout=0.5)
    assert time.monotonic() - t0 < 2.0


def test_nothing_at_the_endpoint_is_a_clear_error():
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with pytest.raises(BackendError, match=rf"cannot reach {endpoint} as a Zenoh client .*rmw_zenohd") as err:
        Ros2Client.connect(endpoint, load_robot_file())
    assert "orchestrator.rs" not in str(err.value)


def test_static_tf_published_before_the_link_joined_is_received():
    """/tf_static is transient-local in ROS 2: rmw_zenoh publishes it through a Zenoh advanced publisher
    with a cache; the link's advanced subscriber fetches what was published before it joined."""
    import zenoh.ext as zext

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    robot = zenoh.open(session_config("peer", listen=[endpoint]))
    T = ROS.types
    tf = T["geometry_msgs/msg/TransformStamped"](
        header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=0, nanosec=0), frame_id="base_link"),
        child_frame_id="camera_mount",
        transform=T["geometry_msgs/msg/Transform"](translation=T["geometry_msgs/msg/Vector3"](x=0.1, y=0.0, z=0.8),
                                                   rotation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)))
    payload = bytes(ROS.serialize_cdr(T["tf2_msgs/msg/TFMessage"](transforms=[tf]), "tf2_msgs/msg/TFMessage"))
    key = "0/tf_static/tf2_msgs::msg::dds_::TFMessage_/" \
          "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087"
    pub = zext.declare_advanced_publisher(robot, key, cache=zext.CacheConfig(1), publisher_detection=True)
    pub.put(payload, attachment=attachment(1, time.time_ns()))
    time.sleep(0.2)
    client = Ros2Client.connect(endpoint, load_robot_file(), mode="client")       # joins afterwards
    try:
        assert wait(lambda: client.tf.lookup("base_link", "camera_mount") is not None, timeout=3.0)
        assert client.tf.lookup("base_link", "camera_mount")[2] == pytest.approx(0.8)
    finally:
        client.close()
        pub.undeclare()
        robot.close()
