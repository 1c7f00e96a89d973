"""The viewer's store, events, HTTP API and sources, without a browser (see test_view_browser.py for the page).

Records come from the real mission tree ticked by the executive with scripted leaves and the real
SnapshotLogger; live sources use real Zenoh sessions on loopback; the server is a real HTTP server.
"""

from __future__ import annotations

import json
import socket
import threading
import time
import urllib.error
import urllib.request

import pytest
from mission_helpers import namo_bt
from view_helpers import namo_mission, recorded_mission_log

from namo_bt.bt.publish import ZenohSnapshotPublisher
from namo_bt.bt.snapshot import SnapshotLogger, merge_tick, read_log, replay_states
from namo_bt.errors import UserError
from namo_bt.view.server import ViewServer
from namo_bt.view.sources import SourceKind, ZenohSource, classify, load_recorded
from namo_bt.view.store import SnapshotStore


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def recorded(tmp_path):
    return recorded_mission_log(tmp_path)


def _get(url: str) -> dict:
    with urllib.request.urlopen(url, timeout=10) as r:
        return json.loads(r.read())


def test_snapshot_records_carry_messages_and_replay_keeps_them(recorded):
    header, ticks = read_log(recorded)
    assert any(rec.get("msg") for rec in ticks)
    states = list(replay_states(header, ticks))
    assert states[-1].root == "SUCCESS"
    assert isinstance(states[-1].messages, dict)


def test_store_serves_everything_then_only_news(recorded):
    store = SnapshotStore()
    load_recorded(store, str(recorded))
    header, ticks = read_log(recorded)
    first = store.read(0, 0)
    assert first.reset and first.header["nodes"] == header["nodes"]
    assert len(first.records) == len(ticks) and first.next == len(ticks) and first.ended
    kinds = [e["kind"] for e in first.events]
    assert "relocate" in kinds and "contact" in kinds and kinds[-1] == "end"   # scripted planning: no "plan" key
    again = store.read(first.gen, first.next, events_since=len(first.events))
    assert not again.reset and again.records == [] and again.events == [] and again.header is None


def test_store_folds_old_records_into_a_base_and_stale_readers_reset(recorded):
    header, ticks = read_log(recorded)
    store = SnapshotStore(max_records=4, fold_chunk=2)
    store.add(header)
    for rec in ticks:
        store.add(rec)
    assert len(store.records) <= 4 and store.offset > 0 and store.offset == len(ticks) - len(store.records)
    res = store.read(store.gen, 0)
    assert res.reset and res.offset == store.offset and res.base is not None
    # base + kept records == every record merged
    full = None
    for rec in ticks:
        full = merge_tick(full, rec)
    rebuilt = res.base
    for rec in res.records:
        rebuilt = merge_tick(rebuilt, rec)
    assert rebuilt["status"] == full["status"] and rebuilt["bb"].keys() == full["bb"].keys()
    assert [e["kind"] for e in res.events][-1] == "end"          # events of folded records survive


def test_many_waiting_readers_never_block_the_producer():
    """More long-polling readers than ``max_waiters``: the extra ones answer at once, and the producer's
    adds go through while all of them are connected (it takes the lock only to append)."""
    store = SnapshotStore(max_waiters=4)
    store.add({"type": "header", "nodes": []})
    gen, answers = store.gen, []
    lock = threading.Lock()

    def reader() -> None:
        res = store.read(gen, 0, wait_s=5.0)
        with lock:
            answers.append(res)

    readers = [threading.Thread(target=reader) for _ in range(20)]
    for t in readers:
        t.start()
    deadline = time.monotonic() + 10
    while len(answers) < 16 and time.monotonic() < deadline:      # 16 could not wait: answered empty
        time.sleep(0.01)
    assert len(answers) == 16 and all(a.records == [] for a in answers)
    for i in range(1000):
        store.add({"type": "tick", "tick": i, "root": "RUNNING", "status": {}, "bb": {}})
    for t in readers:
        t.join(timeout=10)
    assert len(answers) == 20 and all(a.records for a in answers[16:])   # the 4 waiters woke with news
    assert store.adds == 1001


def test_a_client_that_never_reads_does_not_block_the_producer(recorded):
    store = SnapshotStore()
    load_recorded(store, str(recorded))
    for i in range(3000):                      # a log of about 1.5 MB: more than the sockets buffer
        store.add({"type": "tick", "tick": 1000 + i, "root": "RUNNING", "status": {}, "bb": {"pad": "x" * 500}})
    server = ViewServer(store, port=0).start()
    try:
        stuck = []
        for _ in range(8):                      # asks for the whole log, never reads the answer
            s = socket.create_connection(server.httpd.server_address[:2])
            s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1024)
            s.sendall(b"GET /api/log?gen=0&since=0 HTTP/1.0\r\nHost: x\r\n\r\n")
            stuck.append(s)
        done = threading.Event()

        def produce() -> None:
            for i in range(2000):
                store.add({"type": "tick", "tick": 10_000 + i, "root": "RUNNING", "status": {}, "bb": {}})
            done.set()

        threading.Thread(target=produce).start()
        assert done.wait(timeout=20), "the producer was blocked by clients that do not read"
        assert _get(server.url + f"api/log?gen={store.gen}&since={store.size - 1}")["records"]
        for s in stuck:
            s.close()
    finally:
        server.stop()


def test_server_routes_static_files_and_is_read_only(recorded):
    store = SnapshotStore()
    load_recorded(store, str(recorded))
    server = ViewServer(store, port=0).start()
    try:
        with urllib.request.urlopen(server.url, timeout=10) as r:
            page = r.read().decode()
        assert '<script src="/static/app.js">' in page and "http" not in page.replace("http-equiv", "")
        for name in ("app.js", "app.css"):
            with urllib.request.urlopen(server.url + "static/" + name, timeout=10) as r:
                assert r.status == 200 and len(r.read()) > 500
        assert _get(server.url + "api/meta")["live"] is False
        log = _get(server.url + "api/log?gen=0&since=0")
        assert log["reset"] and log["records"] and log["header"]["nodes"]
        for bad in ("static/../server.py", "static/missing.js", "nope"):
            with pytest.raises(urllib.error.HTTPError) as err:
                urllib.request.urlopen(server.url + bad, timeout=10)
            assert err.value.code == 404
        with pytest.raises(urllib.error.HTTPError) as err:
            urllib.request.urlopen(urllib.request.Request(server.url + "api/log", data=b"x", method="POST"), timeout=10)
        assert err.value.code == 405
    finally:
        server.stop()


def test_sources_are_classified_and_bad_input_is_one_user_error(tmp_path, recorded):
    assert classify(str(recorded)) is SourceKind.LOG
    assert classify(str(recorded.parent)) is SourceKind.RUN_DIR
    assert classify("tcp/127.0.0.1:7447") is SourceKind.ZENOH
    with pytest.raises(UserError, match="not a tree.jsonl"):
        classify(str(tmp_path / "missing.jsonl"))
    garbled = tmp_path / "garbled.jsonl"
    garbled.write_text('{"type": "header", "nodes": []}\n{not json\n')
    with pytest.raises(UserError, match="not a JSON line"):
        load_recorded(SnapshotStore(), str(garbled))
    empty_dir = tmp_path / "empty"
    empty_dir.mkdir()
    with pytest.raises(UserError, match="no tree.jsonl"):
        load_recorded(SnapshotStore(), str(empty_dir))


def _exit_and_stderr(*args: str) -> tuple[int, str]:
    proc = namo_bt("view", *args)
    out, err = proc.communicate(timeout=60)
    return proc.returncode, err


def test_cli_bad_input_exits_2_with_one_line(tmp_path, recorded):
    garbled = tmp_path / "garbled.jsonl"
    garbled.write_text("garbage\n")
    unreachable = f"tcp/127.0.0.1:{_free_port()}"
    busy = socket.socket()
    busy.bind(("127.0.0.1", 0))
    busy.listen()
    try:
        cases = [(str(tmp_path / "missing"), "not a tree.jsonl"), (str(garbled), "not a JSON line"),
                 (unreachable, "no mission answered"),
                 (str(recorded), "cannot serve the viewer")]
        for source, message in cases:
            extra = ["--port", str(busy.getsockname()[1])] if message.startswith("cannot serve") else []
            extra += ["--timeout", "1"] if source == unreachable else []
            code, err = _exit_and_stderr(source, *extra)
            assert code == 2, (source, err)
            lines = err.strip().splitlines()
            assert len(lines) == 1 and message in lines[0], err
    finally:
        busy.close()


def test_zenoh_publisher_rate_limits_and_answers_the_latest_state():
    from namo_bt.transport.session import open_session

    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    session = open_session(listen=[endpoint])
    try:
        now = [0.0]
        publisher = ZenohSnapshotPublisher(session, "namo", min_interval_s=1.0, clock=lambda: now[0])
        m = namo_mission([SnapshotLogger([publisher])], push_ticks=20)
        assert m.run().status == "SUCCESS"
        # the clock never moved: only the header and, when the root finished, every tick merged into one
        assert publisher.puts == 2 and m.executive.ticks > 20
        store = SnapshotStore()
        source = ZenohSource(store, endpoint, "namo")
        source.start(timeout_s=10)
        try:
            res = store.read(0, 0)
            assert res.header["nodes"] and res.records[-1]["root"] == "SUCCESS"
            assert res.records[-1]["tick"] == m.executive.ticks
        finally:
            source.close()
        publisher.close()
    finally:
        session.close()


def test_pending_ticks_are_published_when_the_tree_stops_ticking():
    """A tick merged behind the rate limit goes out by itself (e.g. while a long plan blocks the tree)."""
    from namo_bt.transport.keys import tree_snapshot_key
    from namo_bt.transport.session import open_session

    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    session = open_session(listen=[endpoint])
    viewer = open_session(connect=[endpoint])
    try:
        got: list[dict] = []
        sub = viewer.declare_subscriber(tree_snapshot_key("namo"), lambda s: got.append(json.loads(s.payload.to_bytes())))
        publisher = ZenohSnapshotPublisher(session, "namo", min_interval_s=0.2)
        deadline = time.monotonic() + 10
        while not got and time.monotonic() < deadline:            # until the peers are connected
            publisher({"type": "header", "nodes": []})
            time.sleep(0.05)
        publisher({"type": "tick", "tick": 1, "root": "RUNNING", "status": {"a": "RUNNING"}, "bb": {}})
        publisher({"type": "tick", "tick": 2, "root": "RUNNING", "status": {"a": "SUCCESS"}, "bb": {}})
        while not any(r.get("tick") == 2 for r in got) and time.monotonic() < deadline:
            time.sleep(0.02)
        last = [r for r in got if r.get("type") == "tick"][-1]
        assert last["tick"] == 2 and last["status"]["a"] == "SUCCESS"
        publisher.close()
        sub.undeclare()
    finally:
        viewer.close()
        session.close()


def test_run_view_on_a_port_in_use_exits_2_before_the_mission(tmp_path):
    busy = socket.socket()
    busy.bind(("127.0.0.1", 0))
    busy.listen()
    try:
        proc = namo_bt("run", "tests/data/mission_tiny.yaml", "--view", str(busy.getsockname()[1]),
                       "--out", str(tmp_path / "out"), "-q")
        _, err = proc.communicate(timeout=120)
        assert proc.returncode == 2
        lines = err.strip().splitlines()
        assert len(lines) == 1 and "the viewer did not start" in lines[0] and "cannot serve" in lines[0], err
        assert not (tmp_path / "out").exists()                 # nothing was run
    finally:
        busy.close()
