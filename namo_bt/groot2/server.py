"""Serve the Groot2 monitoring protocol for a running tree: ZeroMQ REP on PORT, PUB on PORT + 1.

The executive hook (:meth:`Groot2Server.__call__`, after every tick) writes each node's status into the
status buffer (uint16 uid + uint8 status per node, in subtree-instance order; a node that went back to
IDLE reads 10 + its previous status) and, while Groot2 records, appends the transitions. A server thread
answers the requests (see :mod:`namo_bt.groot2.protocol`):

* ``T``: the tree XML (``_uid`` per node, ``_fullpath`` on subtrees; :mod:`namo_bt.groot2.model`);
* ``S``: the status buffer;
* ``B`` (second part ``name;name``): msgpack ``{name: {key: value}}`` of the blackboard (ours is global,
  so every instance shows the same keys);
* ``r`` (``start``/``stop``) and ``t``: transition recording, 9 bytes per transition (uint48 µs since
  ``start``, uint16 uid, uint8 status), as BT.CPP does;
* ``D`` answers ``[]`` and ``A``/``X`` succeed: there are no hooks. Breakpoints and hooks (``I``, ``R``,
  ``U``) are not supported and get the protocol's error reply, as do unknown types and bad headers.

Every request counts as Groot2's heartbeat (:attr:`last_heartbeat`). The PUB socket is bound as Groot2
expects; with no breakpoints it publishes nothing. The server never commands the robot.
"""

from __future__ import annotations

import collections
import struct
import threading
import time
from typing import Any

from namo_bt.bt.snapshot import to_jsonable
from namo_bt.errors import UserError
from namo_bt.groot2.model import GrootTree, groot_tree
from namo_bt.groot2.protocol import (
    IDLE_FROM_OFFSET,
    PY_TREES_STATUS,
    REQUEST_SIZE,
    STATUS_ENTRY,
    NodeStatus,
    RequestHeader,
    RequestType,
    random_tree_uuid,
    reply_header,
)

MAX_TRANSITIONS = 1000
_NO_HOOKS = (RequestType.HOOK_INSERT, RequestType.HOOK_REMOVE, RequestType.BREAKPOINT_UNLOCK)


class StatusBuffer:
    """The STATUS payload, kept current by the executive thread and copied by the server thread."""

    def __init__(self, model: GrootTree):
        self.nodes = model.nodes
        self.buffer = bytearray(b"".join(STATUS_ENTRY.pack(n.uid, NodeStatus.IDLE) for n in self.nodes))
        self.last = [NodeStatus.IDLE.value] * len(self.nodes)
        self.lock = threading.Lock()
        self.recording_since: float | None = None
        self.transitions: collections.deque[tuple[int, int, int]] = collections.deque(maxlen=MAX_TRANSITIONS)

    def update(self) -> None:
        now = time.time()
        with self.lock:
            for i, node in enumerate(self.nodes):
                status = PY_TREES_STATUS[node.behaviour.status.value].value if node.behaviour is not None else 0
                prev = self.last[i]
                if status == prev:
                    continue
                self.last[i] = status
                shown = IDLE_FROM_OFFSET + prev if status == NodeStatus.IDLE and prev else status
                self.buffer[3 * i + 2] = shown
                if self.recording_since is not None:
                    usec = int((now - self.recording_since) * 1e6)
                    self.transitions.append((usec, node.uid, status))

    def snapshot(self) -> bytes:
        with self.lock:
            return bytes(self.buffer)

    def start_recording(self) -> int:
        with self.lock:
            self.recording_since = time.time()
            self.transitions.clear()
            return int(self.recording_since * 1e6)

    def stop_recording(self) -> None:
        with self.lock:
            self.recording_since = None

    def take_transitions(self) -> bytes:
        with self.lock:
            out = b"".join(struct.pack("<Q", usec)[:6] + struct.pack("<HB", uid, status)
                           for usec, uid, status in self.transitions)
            self.transitions.clear()
            return out


def blackboard_dump(names: list[str], known: set[str], blackboard: dict[str, Any]) -> bytes:
    """msgpack ``{name: {key: value}}`` for each requested instance name we have (``blackboard``: the
    executive's copy, :meth:`~namo_bt.bt.executive.Executive.blackboard_copy`)."""
    import msgpack

    values = {key: to_jsonable(value) for key, value in blackboard.items()}
    return msgpack.packb({name: values for name in names if name in known}, use_bin_type=True)


class Groot2Server:
    """Groot2Publisher's protocol for one tree; an executive hook. ``close()`` unbinds.

    The ports are bound at once (so a port in use is a start-up error); the tree is given with
    :meth:`set_tree` or taken from the executive at the first tick. Until then requests get the error
    reply ``tree not loaded yet``.
    """

    def __init__(self, port: int = 1667, host: str = "*", tree: Any = None):
        import zmq

        self.model: GrootTree | None = None
        self.status: StatusBuffer | None = None
        #: the executive this server is hooked into (its blackboard is read through it)
        self.executive: Any = None
        self.uuid = random_tree_uuid()
        self.last_heartbeat = 0.0
        self.requests = 0
        self.context = zmq.Context()
        self.rep, self.pub = self.context.socket(zmq.REP), self.context.socket(zmq.PUB)
        for sock in (self.rep, self.pub):
            sock.setsockopt(zmq.LINGER, 0)
        self.rep.setsockopt(zmq.RCVTIMEO, 100)
        self.rep.setsockopt(zmq.SNDTIMEO, 1000)
        try:
            self.rep.bind(f"tcp://{host}:{port}")
            self.pub.bind(f"tcp://{host}:{port + 1}")
        except zmq.ZMQError as exc:
            self._close_sockets()
            raise UserError(f"--groot2 {port}: cannot bind ports {port} and {port + 1} ({exc})") from None
        self.port = port
        if tree is not None:
            self.set_tree(tree)
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._serve, name="groot2", daemon=True)
        self.thread.start()

    def set_tree(self, tree: Any) -> None:
        model = groot_tree(tree)
        self.xml = model.to_xml()
        self.names = {inst.blackboard_name for inst in model.instances}
        self.status = StatusBuffer(model)
        self.model = model

    def __call__(self, executive: Any = None) -> None:
        if executive is not None:
            self.executive = executive
        if self.model is None and executive is not None:
            self.set_tree(executive.tree)
        if self.status is not None:
            self.status.update()

    # -- the REP loop --------------------------------------------------------------------------------
    def _serve(self) -> None:
        import zmq

        while not self._stop.is_set():
            try:
                parts = self.rep.recv_multipart()
            except zmq.Again:
                continue
            except zmq.ZMQError:
                return                                     # socket closed
            self.last_heartbeat = time.monotonic()
            self.requests += 1
            try:
                self.rep.send_multipart(self.answer(parts))
            except zmq.ZMQError:
                continue

    def answer(self, parts: list[bytes]) -> list[bytes]:
        """The reply parts for one request's parts."""
        if not parts or len(parts[0]) != REQUEST_SIZE:
            return [b"error", b"wrong request header"]
        request = RequestHeader.decode(parts[0])
        if self.status is None:
            return [b"error", b"tree not loaded yet"]
        try:
            kind = RequestType(bytes([request.type]))
        except ValueError:
            return [b"error", b"Request not recognized"]
        head = reply_header(request, self.uuid)
        if kind is RequestType.FULLTREE:
            return [head, self.xml.encode("utf-8")]
        if kind is RequestType.STATUS:
            return [head, self.status.snapshot()]
        if kind in (RequestType.BLACKBOARD, RequestType.TOGGLE_RECORDING) and len(parts) != 2:
            return [b"error", b"must be 2 parts message"]
        if kind is RequestType.BLACKBOARD:
            names = [n for n in parts[1].decode("utf-8", "replace").split(";") if n]
            values = self.executive.blackboard_copy() if self.executive is not None else {}
            return [head, blackboard_dump(names, self.names, values)]
        if kind is RequestType.TOGGLE_RECORDING:
            return self._recording(head, parts[1])
        if kind is RequestType.GET_TRANSITIONS:
            return [head, self.status.take_transitions()]
        if kind is RequestType.HOOKS_DUMP:
            return [head, b"[]"]
        if kind in (RequestType.REMOVE_ALL_HOOKS, RequestType.DISABLE_ALL_HOOKS):
            return [head]
        if kind in _NO_HOOKS:
            return [b"error", b"hooks and breakpoints are not supported by namo-bt"]
        return [b"error", b"Request not recognized"]

    def _recording(self, head: bytes, command: bytes) -> list[bytes]:
        if command == b"start":
            return [head, str(self.status.start_recording()).encode()]
        if command == b"stop":
            self.status.stop_recording()
        return [head]

    def _close_sockets(self) -> None:
        self.rep.close(0)
        self.pub.close(0)
        self.context.term()

    def close(self) -> None:
        self._stop.set()
        self.thread.join(timeout=2)
        self._close_sockets()
