"""The binary form of the lock-step step query and reply (``namo_bt.transport.step_codec``), no processes."""

from __future__ import annotations

import math
import struct
import time

import pytest

from namo_bt.geometry import Pose2
from namo_bt.transport.messages import (
    PROTOCOL_VERSION,
    Command,
    ObjectPose,
    ObjectPoses,
    ProtocolError,
    RobotState,
    StepReply,
    StepRequest,
)
from namo_bt.transport.step_codec import (
    decode_step_reply,
    decode_step_request,
    encode_reply,
    encode_step_request,
    is_binary_step,
)


def _reply() -> StepReply:
    state = RobotState(seq=41, time=12.34, base=Pose2(1.0, -2.0 / 3.0, 0.5), velocity=(0.1, -0.2),
                       tracks=(0.05, 0.15), tracks_cmd=(0.1, 0.1), arm_q=(0.1, 0.2, 0.3, 0.4, 0.5, 0.6),
                       arm_dq=(0.0,) * 6, arm_target=(0.2,) * 6, tcp=(1.0, 2.0, 0.5, 0.0, 0.0, 0.6, 0.8),
                       estop=False, stopped=True, contacts=("o1", "kiste-ä"), steps=617)
    objects = ObjectPoses(41, 12.34, {"o1": ObjectPose((1.0, 2.0, 0.25), (0.0, 0.0, math.sin(0.3), math.cos(0.3))),
                                      "kiste-ä": ObjectPose((98.7654321987654, 0.1, 0.2), (0.0, 0.0, 0.0, 1.0))})
    return StepReply(state, objects)


@pytest.mark.parametrize("request_", [
    StepRequest(1),
    StepRequest(2, Command(0.3, -0.25, None, 17, "cli-1")),
    StepRequest(100_000, Command(0.0, 0.0, (0.1, 0.2, -0.3, 0.0, 1.0, -1.5), 2**40, "")),
])
def test_request_round_trip(request_):
    raw = encode_step_request(request_)
    assert is_binary_step(raw) and not is_binary_step(request_.encode())
    assert decode_step_request(raw) == request_


def test_reply_round_trip_keeps_full_precision():
    reply = _reply()
    back = decode_step_reply(encode_reply(reply))
    assert back == reply                                   # exact: float64, not 9 significant digits
    assert back.objects.poses["kiste-ä"].position[0] == 98.7654321987654
    assert back.state.contacts == ("o1", "kiste-ä") and back.state.stopped and not back.state.estop


def test_reply_agrees_with_the_json_reply():
    reply = _reply()
    via_json = StepReply.decode(reply.encode())
    via_binary = decode_step_reply(encode_reply(reply))
    assert via_binary.state.seq == via_json.state.seq and via_binary.state.contacts == via_json.state.contacts
    assert via_binary.state.tcp == pytest.approx(via_json.state.tcp, rel=1e-8)
    assert via_binary.objects.poses.keys() == via_json.objects.poses.keys()


def _header(flags: int = 1, n_steps: int = 2, version: int = PROTOCOL_VERSION) -> bytes:
    return struct.pack("<6sBBI", b"NBSTPQ", version, flags, n_steps)


GOOD = encode_step_request(StepRequest(2, Command(0.3, 0.3, None, 5, "c")))


@pytest.mark.parametrize("payload, words", [
    (b"NBSTPQ", "truncated"),
    (_header(version=PROTOCOL_VERSION + 1) + GOOD[12:], "protocol version"),
    (_header(flags=8) + GOOD[12:], "unknown flags"),
    (_header(flags=2) + GOOD[12:], "unknown flags"),              # arm targets without a command
    (_header(n_steps=0) + GOOD[12:], "n_steps"),
    (_header(n_steps=100_001) + GOOD[12:], "n_steps"),
    (GOOD[:20], "truncated"),
    (GOOD[:-1], "truncated"),
    (GOOD + b"x", "trailing"),
    (_header() + struct.pack("<Qdd", 5, math.nan, 0.0) + b"\x01\x00c", "non-finite"),
    (_header() + struct.pack("<Qdd", 5, 0.0, math.inf) + b"\x01\x00c", "non-finite"),
    (_header(flags=3) + struct.pack("<Qdd", 5, 0.0, 0.0) + struct.pack("<6d", 0, 0, math.nan, 0, 0, 0)
     + b"\x01\x00c", "non-finite"),
    (_header() + struct.pack("<Qdd", 5, 0.0, 0.0) + b"\x02\x00\xff\xfe", "UTF-8"),
])
def test_malformed_requests_are_refused_with_a_reason(payload, words):
    with pytest.raises(ProtocolError, match=words):
        decode_step_request(payload)


def test_malformed_replies_are_refused():
    raw = encode_reply(_reply())
    for bad, words in ((raw[:40], "truncated"), (raw[:-1], "truncated"), (raw + b"\x00", "trailing"),
                       (b"XXXXXX" + raw[6:], "not a binary step"),
                       (raw[:6] + bytes([PROTOCOL_VERSION + 1]) + raw[7:], "protocol version")):
        with pytest.raises(ProtocolError, match=words):
            decode_step_reply(bad)
    nan_time = raw[:16] + struct.pack("<d", math.nan) + raw[24:]
    with pytest.raises(ProtocolError, match="non-finite"):
        decode_step_reply(nan_time)


def test_encoders_refuse_what_cannot_be_sent():
    with pytest.raises(ValueError, match="n_steps"):
        encode_step_request(StepRequest(0))
    s = _reply().state
    bad = StepReply(RobotState(**{**s.__dict__, "tcp": (math.nan, *s.tcp[1:])}), _reply().objects)
    with pytest.raises(ValueError, match="non-finite"):
        encode_reply(bad)


def test_client_falls_back_to_json_for_a_json_only_simulator():
    """A simulator that only parses JSON step queries refuses the binary one; the client then sends JSON."""
    from namo_bt.transport import keys
    from namo_bt.transport.client import BackendClient
    from namo_bt.transport.messages import encode_error
    from namo_bt.transport.session import open_session
    from namo_bt.transport.spawn import free_port

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    seen: list[str] = []

    def on_step(query):
        try:
            req = StepRequest.decode(query.payload.to_bytes())
        except ProtocolError as exc:
            seen.append("refused")
            query.reply_err(encode_error(str(exc)))
            return
        seen.append("json")
        reply = _reply()
        query.reply(query.key_expr, StepReply(RobotState(**{**reply.state.__dict__, "steps": req.n_steps}),
                                              reply.objects).encode())

    sim = open_session(listen=[endpoint])
    try:
        queryable = sim.declare_queryable(keys.step_key("namo"), on_step)
        token = sim.liveliness().declare_token(keys.alive_key("namo", "json-only-sim"))
        with BackendClient.connect(endpoint, "namo") as c:
            deadline = time.monotonic() + 10
            while not c.alive and time.monotonic() < deadline:
                time.sleep(0.02)
            assert c.alive
            c.binary_steps = True
            assert c.step(Command(0.1, 0.1), 3).steps == 3
            assert not c.binary_steps and seen == ["refused", "json"]
            assert c.step(None, 4).steps == 4 and seen[-1] == "json"
        token.undeclare()
        queryable.undeclare()
    finally:
        sim.close()
