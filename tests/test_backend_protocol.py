"""Codec and validation tests of the backend protocol (no processes)."""

from __future__ import annotations

import json
import math

import pytest

from namo_bt.geometry import Pose2
from namo_bt.robot_model import ROBOT
from namo_bt.transport import keys
from namo_bt.transport.messages import (
    PROTOCOL_VERSION,
    BackendInfo,
    CameraImage,
    Command,
    EStop,
    Limits,
    LoadRequest,
    ObjectPose,
    ObjectPoses,
    ProtocolError,
    RobotState,
    StepReply,
    StepRequest,
    command_problem,
)
from namo_bt.transport.session import check_endpoint, make_config

LIMITS = Limits(0.6, (-1.0,) * 6, (1.0,) * 6)


def _state(seq: int = 3) -> RobotState:
    return RobotState(seq=seq, time=1.5, base=Pose2(1.0, 2.0, 0.5), velocity=(0.1, 0.2), tracks=(0.05, 0.15),
                      tracks_cmd=(0.1, 0.1), arm_q=(0.1,) * 6, arm_dq=(0.0,) * 6, arm_target=(0.2,) * 6,
                      tcp=(1, 2, 3, 0, 0, 0, 1), estop=True, stopped=False, contacts=("o1",), steps=225)


def test_keys_live_under_the_robot_namespace():
    assert keys.state_key("namo") == "namo/namo/state"
    assert keys.step_key("r1") == "namo/r1/sim/step"
    assert keys.alive_key("r1", "sim-1") == "namo/r1/alive/sim-1"
    assert keys.tree_snapshot_key("r1") == "namo/r1/tree/snapshot"
    assert keys.key("r1", "a", "b") == "namo/r1/a/b"
    for bad in ("a/b", "*", "", "x?y"):
        with pytest.raises(ValueError):
            keys.state_key(bad)


def test_command_round_trip_and_twist():
    c = Command(0.1, -0.2, (0.0, 0.1, -0.1, 0.0, 0.0, 0.0), seq=7, client="c1")
    assert Command.decode(c.encode()) == c
    t = Command.from_twist(0.3, 0.4, ROBOT.track_width)
    assert math.isclose((t.left + t.right) / 2, 0.3)
    assert math.isclose((t.right - t.left) / ROBOT.track_width, 0.4)


@pytest.mark.parametrize("payload, words", [
    (b"not json", "not valid JSON"),
    (b"[1, 2]", "expected a JSON object"),
    (json.dumps({"v": 99, "tracks": [0, 0]}).encode(), "protocol version 99"),
    (json.dumps({"tracks": [0, 0]}).encode(), "protocol version None"),
    (json.dumps({"v": PROTOCOL_VERSION}).encode(), "missing field 'tracks'"),
    (json.dumps({"v": PROTOCOL_VERSION, "tracks": [0, "x"]}).encode(), "tracks[1]: expected a number"),
    (json.dumps({"v": PROTOCOL_VERSION, "tracks": [0, True]}).encode(), "tracks[1]: expected a number"),
    (json.dumps({"v": PROTOCOL_VERSION, "tracks": [0, 0], "arm": [0, 0]}).encode(), "arm: expected a list of 6"),
    (json.dumps({"v": PROTOCOL_VERSION, "tracks": [0, 0], "speed": 1}).encode(), "unknown field(s) speed"),
    (json.dumps({"v": PROTOCOL_VERSION, "tracks": [0, 0], "seq": -1}).encode(), "seq"),
    (b'{"v": 1, "tracks": [NaN, 0]}', "must be finite"),
])
def test_malformed_commands_are_rejected_with_a_reason(payload, words):
    with pytest.raises(ProtocolError, match=None) as info:
        Command.decode(payload)
    assert words in str(info.value)


def test_out_of_range_commands_are_named():
    assert command_problem(Command(0.6, -0.6), LIMITS) is None
    assert "left track speed 0.700" in command_problem(Command(0.7, 0.0), LIMITS)
    assert "right track speed" in command_problem(Command(0.0, -0.61), LIMITS)
    assert "arm joint 3" in command_problem(Command(0, 0, (0, 0, 1.5, 0, 0, 0)), LIMITS)


def test_state_objects_and_step_reply_round_trip():
    s = _state()
    assert RobotState.decode(s.encode()) == s
    objs = ObjectPoses(3, 1.5, {"o1": ObjectPose((1.0, 2.0, 0.25), (0.0, 0.0, 0.5, 0.75))})
    back = ObjectPoses.decode(objs.encode())
    assert back == objs
    assert back.poses["o1"].pose2 == Pose2(1.0, 2.0, back.poses["o1"].yaw)
    reply = StepReply(s, objs)
    assert StepReply.decode(reply.encode()) == reply
    with pytest.raises(ProtocolError, match="missing field"):
        RobotState.from_dict({"seq": 1})


def test_state_numbers_keep_nine_significant_digits():
    """The per-step messages are written with 9 significant digits (PROTOCOL.md): 1e-7 m at 100 m."""
    q = (0.0, 0.0, math.sin(0.3), math.cos(0.3))
    objs = ObjectPoses(3, 1234.56, {"o1": ObjectPose((98.7654321987, -2.0 / 3.0, 0.25), q)})
    back = ObjectPoses.decode(objs.encode()).poses["o1"]
    assert back.position == pytest.approx(objs.poses["o1"].position, rel=1e-8, abs=1e-12)
    assert back.orientation == pytest.approx(q, rel=1e-8)
    assert math.isclose(back.yaw, 0.6, abs_tol=1e-8)
    assert ObjectPoses.decode(objs.encode()).time == 1234.56          # time keeps full precision
    s = _state()
    bad = RobotState(**{**s.__dict__, "tcp": (math.nan, *s.tcp[1:])})
    with pytest.raises(ValueError, match="non-finite"):
        bad.encode()


def test_requests_round_trip_and_validate():
    req = StepRequest(12, Command(0.1, 0.1, None, 4, "c"))
    assert StepRequest.decode(req.encode()) == req
    with pytest.raises(ProtocolError, match="n_steps"):
        StepRequest.decode(StepRequest(0).encode())
    assert EStop.decode(EStop(False, 2, "c").encode()) == EStop(False, 2, "c")
    with pytest.raises(ProtocolError, match="exactly one"):
        LoadRequest.decode(LoadRequest().encode())
    assert LoadRequest.decode(LoadRequest(scene={"name": "x"}).encode()).scene == {"name": "x"}


def test_backend_info_round_trip():
    info = BackendInfo("sim-1", "sim", "lockstep", 0.02, 1 / 100, 0.5, 0.6, 0.5, ("j",) * 6, (-1.0,) * 6, (1.0,) * 6,
                       "s", ("o1",), 3)
    assert BackendInfo.decode(info.encode()) == info
    assert info.steps_per_control == 2
    assert info.limits.max_track_speed == 0.6


def test_camera_image_round_trip_and_checks():
    img = CameraImage(4, 2, (10.0, 10.0, 2.0, 1.0), tuple(tuple(float(i == j) for j in range(4)) for i in range(4)),
                      2.5, bytes(range(24)), seq=9)
    back = CameraImage.decode(img.encode())
    assert back == img and back.array().shape == (2, 4, 3)
    with pytest.raises(ProtocolError, match="magic"):
        CameraImage.decode(b"JUNKJUNK" + img.encode()[8:])
    with pytest.raises(ProtocolError, match="bytes of RGB"):
        CameraImage.decode(img.encode()[:-1])


def test_session_config_is_loopback_peer_without_scouting():
    cfg = json.loads(str(make_config(listen=["tcp/127.0.0.1:7999"])))
    assert cfg["mode"] == "peer"
    assert cfg["listen"]["endpoints"] == ["tcp/127.0.0.1:7999"]
    assert cfg["scouting"]["multicast"]["enabled"] is False
    assert cfg["scouting"]["gossip"]["enabled"] is False
    assert cfg["transport"]["link"]["tx"]["lease"] == 1000
    with pytest.raises(ValueError):
        check_endpoint("127.0.0.1:7447")
