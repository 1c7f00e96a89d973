"""`--mcap`: the mission as MCAP, read back with the official ``mcap`` reader (schemas, channels,
message counts, time order). The mission is the tiny scene on the real PyBullet backend."""

from __future__ import annotations

import json

import pytest
from mcap.reader import make_reader
from mission_helpers import TINY

from namo_bt.bt.snapshot import read_log
from namo_bt.mission import Mission, MissionConfig
from namo_bt.view.attach import LiveViewOptions, attach_live_views


@pytest.fixture(scope="module")
def mcap_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("mcap")
    views = attach_live_views(LiveViewOptions(mcap=str(out / "mission.mcap")))
    try:
        report = Mission(MissionConfig(scene=TINY, out_dir=out / "run", quiet=True, pictures=False, animation=False,
                                       hooks=list(views.hooks))).run()
    finally:
        views.close()
    return report, out


def test_mcap_has_foxglove_schemas_channels_and_ordered_messages(mcap_run):
    report, out = mcap_run
    assert report.success, report.reason
    with open(out / "mission.mcap", "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        schemas = {s.name: s for s in summary.schemas.values()}
        channels = {c.topic: c for c in summary.channels.values()}
        messages = [(channels_by_id.topic, m) for channels_by_id, m in
                    ((summary.channels[m.channel_id], m) for _, _, m in reader.iter_messages(log_time_order=False))]
    assert set(schemas) == {"foxglove.SceneUpdate", "foxglove.FrameTransforms", "foxglove.Log", "namo_bt.TreeSnapshot"}
    assert all(s.encoding == "jsonschema" and json.loads(s.data)["title"] == s.name for s in schemas.values())
    assert set(channels) == {"/scene", "/tf", "/tree", "/log"}
    assert all(c.message_encoding == "json" for c in channels.values())
    counts = {topic: sum(1 for t, _ in messages if t == topic) for topic in channels}
    assert summary.statistics.channel_message_counts == {channels[t].id: n for t, n in counts.items()}
    header, ticks = read_log(out / "run" / "tree.jsonl")
    assert counts["/tree"] == len(ticks) + 1                   # every snapshot record, as in tree.jsonl
    assert counts["/scene"] == counts["/tf"] + 1 > 20          # walls once, then poses with transforms
    times = [m.log_time for _, m in messages]
    assert times == sorted(times)
    scene = [json.loads(m.data) for t, m in messages if t == "/scene"]
    assert len(scene[0]["entities"][0]["cubes"]) == 4          # the tiny scene's walls
    last = {e["id"]: e for e in scene[-1]["entities"]}
    door = last["door"]["cubes"][0]["pose"]["position"]
    final = report.obstacles[0].final
    assert (door["x"], door["y"]) == pytest.approx((final.x, final.y), abs=0.05)
    logs = [json.loads(m.data)["message"] for t, m in messages if t == "/log"]
    assert any(line.startswith("plan:") for line in logs) and logs[-1] == "end: mission tree SUCCESS"
    tfs = json.loads([m for t, m in messages if t == "/tf"][-1].data)["transforms"]
    assert {tf["child_frame_id"] for tf in tfs} == {"door", "robot"}
