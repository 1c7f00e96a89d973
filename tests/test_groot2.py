"""The Groot2 monitoring server, checked by a ZeroMQ client written from BT.CPP's groot2_protocol.h.

The client below packs and unpacks the headers itself (protocol 2, type letter, uint32 unique id; reply:
the same 6 bytes and a 16-byte tree UUID) rather than using namo_bt.groot2.protocol, so the server is
checked against the protocol, not against its own helpers. The tree is the real mission tree, ticked by
the executive with scripted leaves.
"""

from __future__ import annotations

import socket
import struct
import threading
import time
import xml.etree.ElementTree as ET

import msgpack
import pytest
import zmq
from mission_helpers import namo_bt
from view_helpers import namo_mission

from namo_bt.errors import UserError
from namo_bt.groot2.server import Groot2Server

BT_CODES = {"INVALID": 0, "RUNNING": 1, "SUCCESS": 2, "FAILURE": 3}


def _free_pair() -> int:
    """A port P with P and P + 1 both free."""
    for _ in range(50):
        with socket.socket() as a:
            a.bind(("127.0.0.1", 0))
            port = a.getsockname()[1]
            with socket.socket() as b:
                try:
                    b.bind(("127.0.0.1", port + 1))
                except OSError:
                    continue
        return port
    raise RuntimeError("no free port pair")


class Client:
    """A Groot2-like REQ client: one request at a time, ``request(letter, extra) -> (header fields, payload)``."""

    def __init__(self, ctx: zmq.Context, port: int):
        self.sock = ctx.socket(zmq.REQ)
        self.sock.setsockopt(zmq.RCVTIMEO, 5000)
        self.sock.setsockopt(zmq.LINGER, 0)
        self.sock.connect(f"tcp://127.0.0.1:{port}")
        self.next_id = 1000

    def raw(self, parts: list[bytes]) -> list[bytes]:
        self.sock.send_multipart(parts)
        return self.sock.recv_multipart()

    def request(self, letter: str, *extra: bytes) -> tuple[tuple[int, int, int, bytes], list[bytes]]:
        self.next_id += 7
        reply = self.raw([struct.pack("<BBI", 2, ord(letter), self.next_id), *extra])
        assert reply[0] != b"error", reply
        assert len(reply[0]) == 22
        protocol, kind, unique_id = struct.unpack("<BBI", reply[0][:6])
        assert (protocol, chr(kind), unique_id) == (2, letter, self.next_id)
        return (protocol, kind, unique_id, reply[0][6:]), reply[1:]


@pytest.fixture
def served():
    port = _free_pair()
    server = Groot2Server(port)
    m = namo_mission([server], push_ticks=30)
    ctx = zmq.Context()
    yield server, m, ctx, port
    ctx.destroy(linger=0)
    server.close()


def _uid_table(xml: str) -> tuple[dict[int, tuple[str, str]], ET.Element]:
    """uid -> (tag, name or subtree fullpath) from the FULLTREE XML."""
    root = ET.fromstring(xml)
    table = {}
    for bt in root.findall("BehaviorTree"):
        for el in bt.iter():
            if "_uid" in el.attrib:
                table[int(el.attrib["_uid"])] = (el.tag, el.attrib.get("_fullpath") or el.attrib["name"])
    return table, root


def _expected_codes(m, table: dict[int, tuple[str, str]], root: ET.Element) -> dict[int, int]:
    by_name = {n.name: n for n in m.tree.nodes}
    roots = {bt.attrib["_fullpath"]: next(iter(bt)).attrib["name"] for bt in root.findall("BehaviorTree")}
    out = {}
    for uid, (tag, label) in table.items():
        name = roots[label] if tag == "SubTree" else label
        out[uid] = BT_CODES[by_name[name].behaviour.status.value]
    return out


def _statuses(payload: bytes) -> dict[int, int]:
    assert len(payload) % 3 == 0
    return {struct.unpack_from("<H", payload, i)[0]: payload[i + 2] for i in range(0, len(payload), 3)}


def test_fulltree_has_a_uid_per_node_and_fullpath_per_subtree(served):
    server, m, ctx, port = served
    m.executive.tick()
    client = Client(ctx, port)
    (_, _, _, uuid), (xml,) = client.request("T")
    table, root = _uid_table(xml.decode())
    subtrees = [el for bt in root.findall("BehaviorTree") for el in bt.iter("SubTree")]   # not model entries
    assert subtrees and len(table) == len(m.tree.nodes) + len(subtrees)   # 28 + 3 for trees/mission.xml
    assert sorted(table) == list(range(1, len(table) + 1))
    assert all("_fullpath" in bt.attrib for bt in root.findall("BehaviorTree"))
    assert [bt.attrib["_fullpath"] for bt in root.findall("BehaviorTree")][0] == ""
    assert {el.attrib["ID"] for el in subtrees} <= {bt.attrib["ID"] for bt in root.findall("BehaviorTree")}
    assert "Relocate" in {el.attrib["ID"] for el in subtrees}
    assert root.find("TreeNodesModel") is not None and len(root.find("TreeNodesModel")) > 5
    assert len(uuid) == 16 and uuid[6] >> 4 == 4 and uuid[8] >> 6 == 0b10
    (_, _, _, uuid2), _ = client.request("S")
    assert uuid2 == uuid                                       # one tree, one UUID


def test_status_buffer_matches_the_tree_at_that_tick(served):
    server, m, ctx, port = served
    client = Client(ctx, port)
    for _ in range(12):                                        # into the push
        m.executive.tick()
    _, (xml,) = client.request("T")
    table, root = _uid_table(xml.decode())
    _, (payload,) = client.request("S")
    shown = _statuses(payload)
    assert set(shown) == set(table)
    expected = _expected_codes(m, table, root)
    # nodes that went back to INVALID after finishing read 10 + their last status
    assert {uid: (s if s < 10 else 0) for uid, s in shown.items()} == expected
    assert 1 in shown.values() and 2 in shown.values()         # something is RUNNING, something succeeded
    push_uid = next(uid for uid, (tag, name) in table.items() if name == "Push")
    assert shown[push_uid] == 1


def test_a_node_back_to_idle_reads_ten_plus_its_last_status(served):
    from py_trees.common import Status

    server, m, ctx, port = served
    m.executive.tick()
    client = Client(ctx, port)
    _, (xml,) = client.request("T")
    table, _ = _uid_table(xml.decode())
    observe = next(n for n in m.tree.nodes if n.name == "ObserveWorld")
    uid = next(u for u, (tag, name) in table.items() if name == "ObserveWorld")
    assert _statuses(client.request("S")[1][0])[uid] == 2
    observe.behaviour.stop(Status.INVALID)                     # what a parent's reset does to it
    server()
    assert _statuses(client.request("S")[1][0])[uid] == 12     # IDLE_FROM_SUCCESS


def test_blackboard_is_msgpack_per_instance(served):
    server, m, ctx, port = served
    for _ in range(12):
        m.executive.tick()
    client = Client(ctx, port)
    _, (xml,) = client.request("T")
    sub = next(bt.attrib["_fullpath"] for bt in ET.fromstring(xml).findall("BehaviorTree") if bt.attrib["_fullpath"])
    _, (payload,) = client.request("B", f"MainTree;{sub};nonexistent".encode())
    dump = msgpack.unpackb(payload, raw=False)
    assert set(dump) == {"MainTree", sub} and "::" in sub    # instance names as BT.CPP gives them
    assert dump["MainTree"]["strategy"] == "namo" and dump["MainTree"]["relocation_index"] == 0


def test_bad_requests_get_the_error_reply(served):
    server, m, ctx, port = served
    m.executive.tick()
    client = Client(ctx, port)
    assert client.raw([b"\x02T\x00\x00\x00"]) == [b"error", b"wrong request header"]          # 5 bytes
    assert client.raw([struct.pack("<BBI", 2, ord("Z"), 1)])[0] == b"error"                  # unknown type
    assert client.raw([struct.pack("<BBI", 2, ord("B"), 1)]) == [b"error", b"must be 2 parts message"]
    insert = client.raw([struct.pack("<BBI", 2, ord("I"), 1), b'{"uid": 3, "position": 0}'])
    assert insert[0] == b"error"                                                              # no hooks
    _, parts = client.request("D")
    assert parts == [b"[]"]
    client.request("T")                                        # still answering after the errors


def test_two_clients_at_once_and_transitions_while_recording(served):
    server, m, ctx, port = served
    m.executive.tick()
    a, b = Client(ctx, port), Client(ctx, port)
    (_, _, _, _), (start,) = a.request("r", b"start")
    assert int(start) > 0
    errors: list[BaseException] = []

    def hammer(client: Client) -> None:
        try:
            for _ in range(40):
                _, (payload,) = client.request("S")
                assert len(payload) == 3 * len(server.model.nodes)
        except BaseException as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    threads = [threading.Thread(target=hammer, args=(c,)) for c in (a, b)]
    for t in threads:
        t.start()
    while m.executive.tick().value == "RUNNING":             # to the end: the push finishes, nodes change
        pass
    for t in threads:
        t.join(timeout=30)
    assert not errors
    _, (trans,) = b.request("t")
    assert trans and len(trans) % 9 == 0
    stamps = [int.from_bytes(trans[i:i + 6], "little") for i in range(0, len(trans), 9)]
    assert stamps == sorted(stamps)
    uids = {struct.unpack_from("<H", trans, i + 6)[0] for i in range(0, len(trans), 9)}
    assert uids <= {n.uid for n in server.model.nodes}
    assert server.requests == 82 and server.last_heartbeat > 0


def test_port_in_use_is_a_user_error_and_exit_2(tmp_path):
    busy = socket.socket()
    busy.bind(("0.0.0.0", 0))
    busy.listen()
    port = busy.getsockname()[1]
    try:
        with pytest.raises(UserError, match="cannot bind"):
            Groot2Server(port)
        proc = namo_bt("run", "tests/data/mission_tiny.yaml", "--groot2", str(port), "--out", str(tmp_path / "o"))
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == 2
        assert len(err.strip().splitlines()) == 1 and "cannot bind" in err
    finally:
        busy.close()


def test_groot2_follows_a_real_mission_run(tmp_path):
    """`namo-bt run TINY --groot2 PORT` (PyBullet backend): a client sees the push RUNNING, then SUCCESS."""
    port = _free_pair()
    proc = namo_bt("run", "tests/data/mission_tiny.yaml", "--groot2", str(port), "--out", str(tmp_path / "o"),
                   "--no-pictures", "-q")
    ctx = zmq.Context()
    try:
        client = Client(ctx, port)
        xml = None
        while xml is None and proc.poll() is None:             # the tree is there from the first tick on
            reply = client.raw([struct.pack("<BBI", 2, ord("T"), 1)])
            if reply[0] != b"error":
                xml = reply[1].decode()
        assert xml is not None
        table, _ = _uid_table(xml)
        push = next(uid for uid, (tag, name) in table.items() if name == "Push")
        seen = []
        while proc.poll() is None:
            try:
                _, (payload,) = client.request("S")
            except zmq.Again:                                  # the run ended and closed the server
                break
            seen.append(_statuses(payload)[push])
            time.sleep(0.02)                                   # about Groot2's polling rate
        assert proc.wait(timeout=120) == 0
        assert 1 in seen and seen[seen.index(1):].count(2) > 0    # RUNNING, later SUCCESS
        assert (tmp_path / "o" / "tree.btlog").stat().st_size > 1000
    finally:
        ctx.destroy(linger=0)
        if proc.poll() is None:
            proc.kill()
            proc.wait()
