"""`--foxglove`: the live Foxglove WebSocket server (foxglove-sdk), checked by a client speaking the
Foxglove WebSocket protocol (subprotocol foxglove.sdk.v1, the SDK's successor of foxglove.websocket.v1):
JSON serverInfo/advertise, a JSON subscribe, then binary frames (opcode 1, uint32 subscription id,
uint64 log time, payload)."""

from __future__ import annotations

import json
import struct

import websocket
from view_helpers import namo_mission

from namo_bt.bt.snapshot import SnapshotLogger
from namo_bt.view.mcap_log import FoxgloveLiveOutput, FoxgloveStream


def test_live_foxglove_server_advertises_and_streams_the_mission():
    live = FoxgloveLiveOutput(0)
    stream = FoxgloveStream([live])
    try:
        ws = websocket.create_connection(f"ws://127.0.0.1:{live.port}", subprotocols=["foxglove.sdk.v1"], suppress_origin=True,
                                         timeout=10)
        channels: dict[str, dict] = {}
        while len(channels) < 4:
            msg = json.loads(ws.recv())
            if msg.get("op") == "advertise":
                channels.update({c["topic"]: c for c in msg["channels"]})
        assert {c["schemaName"] for c in channels.values()} == {
            "foxglove.SceneUpdate", "foxglove.FrameTransforms", "foxglove.Log", "namo_bt.TreeSnapshot"}
        assert all(c["encoding"] == "json" for c in channels.values())
        ws.send(json.dumps({"op": "subscribe", "subscriptions": [
            {"id": 1, "channelId": channels["/tree"]["id"]}, {"id": 2, "channelId": channels["/log"]["id"]}]}))
        m = namo_mission([SnapshotLogger([stream])], push_ticks=3)
        ticks = 0
        tree, logs = [], []
        while True:                                    # tick until the subscription surely is in place
            if m.executive.status.value != "SUCCESS":
                m.executive.tick()
                ticks += 1
            frame = ws.recv()
            if isinstance(frame, str):
                continue
            opcode, sub, log_time = struct.unpack_from("<BIQ", frame)
            assert opcode == 1
            payload = json.loads(frame[13:])
            (tree if sub == 1 else logs).append(payload)
            if logs and logs[-1]["message"] == "end: mission tree SUCCESS":
                break
        assert tree and tree[-1]["root"] == "SUCCESS"
        assert [entry["level"] for entry in logs]
        ws.close()
    finally:
        stream.close()
