"""Typed Python client of the backend protocol, used by skills and tools.

Every call is bounded: queries take a timeout (default about a second, longer for scene loads) and raise
:class:`BackendError` instead of hanging, puts never block, and ``step_async`` / ``request_image_async``
return a :class:`concurrent.futures.Future` so a behaviour's non-blocking ``update()`` can poll
``future.done()``. Liveliness is watched continuously: ``alive`` turns False within about a second of
the backend dying (immediately for a killed process, one lease of 1 s for a hung one) and callbacks
registered with :meth:`on_liveliness` are called on every change.

Two clients at once: the backend applies the latest accepted command whoever sent it (sequence numbers
are checked per client id, so two clients never reject each other's commands as stale), every lock-step
``step`` query advances the one shared world, and both clients receive every published state. One
executive should command; other clients should only observe (subscribe, request images).
"""

from __future__ import annotations

import collections
import itertools
import logging
import os
import threading
import time
import uuid
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Any

import zenoh

from namo_bt.errors import UserError
from namo_bt.transport import keys
from namo_bt.transport.messages import (
    BackendInfo,
    CameraImage,
    Command,
    EStop,
    LoadRequest,
    ObjectPose,
    ObjectPoses,
    ProtocolError,
    Rejection,
    ResetRequest,
    RobotState,
    StepReply,
    StepRequest,
    decode_error,
)
from namo_bt.transport.session import DEFAULT_ENDPOINT, open_session
from namo_bt.transport.step_codec import STEP_REPLY_MAGIC, decode_step_reply, encode_step_request

log = logging.getLogger(__name__)

LivelinessCallback = Callable[[bool, str], None]


class BackendError(UserError):
    """The backend is unreachable, timed out, or refused a request (the message says which and why)."""


class BackendClient:
    """One connection to the backend of one robot (``namo/<robot>/...``)."""

    def __init__(self, session: zenoh.Session, robot: str = "namo", endpoint: str = "", owns_session: bool = True):
        self.session = session
        self.robot = keys.check_robot_name(robot)
        self.endpoint = endpoint
        self.client_id = f"cli-{os.getpid()}-{uuid.uuid4().hex[:8]}"
        self._owns_session = owns_session
        self._lock = threading.Lock()
        self._seq = itertools.count(1)
        self._state: RobotState | None = None
        self._objects: ObjectPoses | None = None
        self._raw_state: bytes | None = None
        self._raw_objects: bytes | None = None
        #: States and object poses with a lower ``seq`` are from before the last load or reset: ignored.
        self._seq_floor = 0
        self._rejections: collections.deque[Rejection] = collections.deque(maxlen=100)
        self._alive_ids: set[str] = set()
        self._alive_event = threading.Event()
        self._callbacks: list[LivelinessCallback] = []
        self._executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="namo-backend-client")
        self._closed = False
        #: Lock-step queries in the binary form of ``step_codec`` (full float64, cheaper per step) instead of
        #: JSON. Off by default: the executive's figures are measured on the JSON numbers (9 significant
        #: digits), and the planner's choice among near-equal plans can depend on the last digits.
        self.binary_steps = False
        #: Poll for a step reply this long (s) before blocking (see :meth:`_poll`); 0 blocks at once.
        self.step_spin_s = 0.005
        r = self.robot
        self._step_key = zenoh.KeyExpr(keys.step_key(r))
        self._decls = [
            session.declare_subscriber(keys.rejected_key(r), self._on_rejected),
            session.liveliness().declare_subscriber(keys.alive_pattern(r), self._on_alive, history=True),
        ]
        self._state_subs: list = []
        self.watch_state(True)

    @classmethod
    def connect(cls, endpoint: str = DEFAULT_ENDPOINT, robot: str = "namo") -> BackendClient:
        """Open a session that connects to ``endpoint`` (it keeps retrying until the backend is up)."""
        try:
            session = open_session(connect=[endpoint])
        except (ValueError, zenoh.ZError) as exc:
            raise BackendError(f"cannot open a Zenoh session to {endpoint}: {exc}") from None
        return cls(session, robot, endpoint)

    # ----------------------------------------------------------------------------------------------
    # liveliness
    # ----------------------------------------------------------------------------------------------
    @property
    def alive(self) -> bool:
        """True while at least one backend for this robot holds its liveliness token."""
        return bool(self._alive_ids)

    @property
    def backend_ids(self) -> set[str]:
        return set(self._alive_ids)

    def on_liveliness(self, callback: LivelinessCallback) -> None:
        """Call ``callback(alive, backend_id)`` on every token change (from Zenoh's thread: keep it short)."""
        self._callbacks.append(callback)

    def _on_alive(self, sample: zenoh.Sample) -> None:
        backend_id = str(sample.key_expr).rsplit("/", 1)[-1]
        up = sample.kind == zenoh.SampleKind.PUT
        with self._lock:
            if up:
                if backend_id not in self._alive_ids:   # a new backend restarts its sequence numbers
                    self._state = self._objects = None
                    self._seq_floor = 0
                self._alive_ids.add(backend_id)
                self._alive_event.set()
            else:
                self._alive_ids.discard(backend_id)
                if not self._alive_ids:
                    self._alive_event.clear()
        if not up:
            log.warning("backend %s for robot '%s' is gone", backend_id, self.robot)
        for cb in list(self._callbacks):
            try:
                cb(up, backend_id)
            except Exception:  # noqa: BLE001 - a user callback must not kill the subscriber
                log.exception("liveliness callback failed")

    def wait_for_backend(self, timeout: float = 5.0) -> bool:
        """Wait until a backend holds its token and answers ``info``; False if not within ``timeout``."""
        deadline = time.monotonic() + timeout
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0 or not self._alive_event.wait(remaining):
                return False
            try:
                self.info(timeout=max(0.05, min(1.0, deadline - time.monotonic())))
                return True
            except BackendError:
                if time.monotonic() >= deadline:
                    return False
                time.sleep(0.05)

    def require_backend(self, timeout: float = 5.0) -> BackendInfo:
        """Like :meth:`wait_for_backend` but raises a clear :class:`BackendError`; returns the backend info."""
        if not self.wait_for_backend(timeout):
            where = f" at {self.endpoint}" if self.endpoint else ""
            raise BackendError(f"no backend for robot '{self.robot}'{where} answered within {timeout:g} s "
                               f"(is `namo-bt sim` running there?)")
        return self.info()

    # ----------------------------------------------------------------------------------------------
    # subscriptions
    # ----------------------------------------------------------------------------------------------
    def _keep_state(self, state: RobotState) -> None:
        with self._lock:
            if state.seq < self._seq_floor:
                log.debug("ignored state seq %d from before the last load/reset (%d)", state.seq, self._seq_floor)
            elif self._state is None or state.seq >= self._state.seq:
                self._state = state

    def _keep_objects(self, objects: ObjectPoses) -> None:
        with self._lock:
            if objects.seq < self._seq_floor:
                log.debug("ignored objects seq %d from before the last load/reset (%d)", objects.seq,
                          self._seq_floor)
            elif self._objects is None or objects.seq >= self._objects.seq:
                self._objects = objects

    def _start_over(self, seq_floor: int, state: RobotState | None = None,
                    objects: ObjectPoses | None = None) -> None:
        """Forget what was received of the previous world (after a load or reset): nothing older than
        ``seq_floor`` is kept from now on, even if it is still in flight. (What is as new or newer stays:
        the backend's put of the new world may arrive before the query's reply.)"""
        self._decode_pending()
        with self._lock:
            self._seq_floor = max(self._seq_floor, seq_floor)
            if self._state is not None and self._state.seq < self._seq_floor:
                self._state = None
            if self._objects is not None and self._objects.seq < self._seq_floor:
                self._objects = None
        if state is not None:
            self._keep_state(state)
        if objects is not None:
            self._keep_objects(objects)

    def watch_state(self, on: bool) -> None:
        """Subscribe to (default) or drop the published state and object poses.

        A client that drives a lock-step backend gets both in every step reply; dropping the subscription
        spares its process two callbacks per step. Observers and real-time clients keep it.
        """
        if on and not self._state_subs:
            r = self.robot
            self._state_subs = [self.session.declare_subscriber(keys.state_key(r), self._on_state),
                                self.session.declare_subscriber(keys.objects_key(r), self._on_objects)]
        elif not on:
            subs, self._state_subs = self._state_subs, []
            for d in subs:
                try:
                    d.undeclare()
                except zenoh.ZError:
                    pass

    # Published messages are kept raw and decoded only when asked for (cheap at high step rates).
    def _on_state(self, sample: zenoh.Sample) -> None:
        self._raw_state = sample.payload.to_bytes()

    def _on_objects(self, sample: zenoh.Sample) -> None:
        self._raw_objects = sample.payload.to_bytes()

    def _decode_pending(self) -> None:
        raw, self._raw_state = self._raw_state, None
        if raw is not None:
            try:
                self._keep_state(RobotState.decode(raw))
            except ProtocolError as exc:
                log.warning("ignored a state message: %s", exc)
        raw, self._raw_objects = self._raw_objects, None
        if raw is not None:
            try:
                self._keep_objects(ObjectPoses.decode(raw))
            except ProtocolError as exc:
                log.warning("ignored an objects message: %s", exc)

    def _on_rejected(self, sample: zenoh.Sample) -> None:
        try:
            self._rejections.append(Rejection.decode(sample.payload.to_bytes()))
        except ProtocolError:
            pass

    def latest_state(self) -> RobotState | None:
        """The newest robot state received (subscription or step reply), or None yet."""
        self._decode_pending()
        return self._state

    def wait_for_state(self, timeout: float = 1.0) -> RobotState | None:
        """The newest published state, waiting up to ``timeout`` s for one (None if none came)."""
        return _wait_until(self.latest_state, timeout)

    def latest_snapshot(self) -> tuple[RobotState, dict[str, ObjectPose]] | None:
        """The newest state with the object poses of the same instant (same ``seq``), or None while the
        two messages of the newest snapshot have not both arrived (they are published one after the other)."""
        self._decode_pending()
        with self._lock:
            state, objs = self._state, self._objects
        if state is None or objs is None or objs.seq != state.seq:
            return None
        return state, dict(objs.poses)

    def object_poses(self) -> dict[str, ObjectPose]:
        """The newest poses of the movable boxes by id (empty until the first message)."""
        self._decode_pending()
        objs = self._objects
        return dict(objs.poses) if objs is not None else {}

    def rejections(self) -> list[Rejection]:
        """Recent rejections published by the backend (all clients' commands), oldest first."""
        return list(self._rejections)

    # ----------------------------------------------------------------------------------------------
    # commands (puts: never block)
    # ----------------------------------------------------------------------------------------------
    def _stamp(self, cmd: Command) -> Command:
        return Command(cmd.left, cmd.right, cmd.arm, next(self._seq), self.client_id)

    def send_command(self, cmd: Command) -> Command:
        """Publish a command (sequence number and client id filled in); returns what was sent."""
        stamped = self._stamp(cmd)
        self.session.put(keys.command_key(self.robot), stamped.encode())
        return stamped

    def stop(self) -> None:
        """Command zero track speed (keeps the arm targets)."""
        self.send_command(Command(0.0, 0.0))

    def estop(self, engage: bool = True) -> None:
        """Engage (or release) the emergency stop."""
        msg = EStop(engage, next(self._seq), self.client_id)
        self.session.put(keys.estop_key(self.robot), msg.encode())

    # ----------------------------------------------------------------------------------------------
    # queries (bounded by timeouts)
    # ----------------------------------------------------------------------------------------------
    @staticmethod
    def _poll(replies: Any, spin_s: float) -> Any:
        """The first reply if it comes within ``spin_s``, polled with yields in between (else None).

        Blocking in ``recv`` lets this CPU go idle while the backend steps; on a virtual machine waking an
        idle CPU again costs a good part of a millisecond, more than the step itself. Yielding between
        polls keeps the CPU awake but gives it (and the GIL) to any other thread that wants it.
        """
        end = time.perf_counter() + spin_s
        while time.perf_counter() < end:
            try:
                reply = replies.try_recv()
            except zenoh.ZError:          # closed without a reply: the caller's loop reports it
                return None
            if reply is not None:
                return reply
            os.sched_yield()
        return None

    def _query(self, key: str | zenoh.KeyExpr, payload: bytes | None, timeout: float, what: str,
               spin_s: float = 0.0) -> bytes:
        if self._closed:
            raise BackendError(f"{what}: client is closed")
        if not self.alive:
            raise BackendError(f"{what}: no backend alive for robot '{self.robot}'")
        replies = self.session.get(key, payload=payload, timeout=timeout)
        first = self._poll(replies, spin_s) if spin_s > 0 else None
        for reply in itertools.chain((first,) if first is not None else (), replies):
            if reply.ok is not None:
                return reply.ok.payload.to_bytes()
            raw = reply.err.payload.to_bytes()
            if raw.startswith(b"{"):                      # the backend's own error reply
                raise BackendError(f"{what} refused: {decode_error(raw)}")
            # Zenoh's own error (e.g. "Timeout"): the backend did not answer in time
            raise BackendError(f"{what}: no reply from the backend within {timeout:g} s ({decode_error(raw)})")
        raise BackendError(f"{what}: no reply from the backend within {timeout:g} s")

    def info(self, timeout: float = 1.0) -> BackendInfo:
        return BackendInfo.decode(self._query(keys.info_key(self.robot), None, timeout, "info"))

    def step(self, cmd: Command | None = None, n_steps: int = 1, timeout: float = 2.0) -> RobotState:
        """Lock-step: apply ``cmd`` (None: keep the current one), advance ``n_steps`` physics steps."""
        return self.step_full(cmd, n_steps, timeout).state

    def step_full(self, cmd: Command | None = None, n_steps: int = 1, timeout: float = 2.0) -> StepReply:
        """:meth:`step` that also returns the object poses after the step."""
        req = StepRequest(n_steps, self._stamp(cmd) if cmd is not None else None)
        if self.binary_steps:
            try:
                raw = self._query(self._step_key, encode_step_request(req), timeout, "step", self.step_spin_s)
            except BackendError as exc:
                if "not valid JSON" not in str(exc):
                    raise
                # a simulator that only speaks the JSON form: use it from now on
                log.warning("backend does not take binary step queries (%s): using JSON", exc)
                self.binary_steps = False
                return self.step_full(cmd, n_steps, timeout)
            reply = decode_step_reply(raw) if raw[:6] == STEP_REPLY_MAGIC else StepReply.decode(raw)
        else:
            reply = StepReply.decode(self._query(self._step_key, req.encode(), timeout, "step", self.step_spin_s))
        self._keep_state(reply.state)
        self._keep_objects(reply.objects)
        return reply

    def step_async(self, cmd: Command | None = None, n_steps: int = 1, timeout: float = 2.0) -> Future:
        """Non-blocking :meth:`step`: a Future resolving to the RobotState (or raising BackendError)."""
        return self._executor.submit(self.step, cmd, n_steps, timeout)

    def reset(self, seed: int = 0, timeout: float = 10.0) -> RobotState:
        """Rebuild the loaded scene from its initial state (clears the e-stop)."""
        payload = ResetRequest(seed).encode()
        reply = StepReply.decode(self._query(keys.reset_key(self.robot), payload, timeout, "reset"))
        self._start_over(reply.state.seq, reply.state, reply.objects)
        return reply.state

    def load_scene(self, scene: Any, seed: int = 0, timeout: float = 15.0) -> BackendInfo:
        """Load a scene: a ``Scene``, a scene dict, YAML text, or a path / built-in name.

        Raises :class:`BackendError` with the backend's reason if it refuses; its previous scene stays.
        On success the states and poses received of the previous scene are dropped (also any still in
        flight, by the reply's ``state_seq``): :meth:`latest_state` and :meth:`object_poses` only ever
        show the new scene from here on (None / empty until its first state arrives).
        """
        req = _load_request(scene, seed)
        info = BackendInfo.decode(self._query(keys.load_key(self.robot), req.encode(), timeout, "load scene"))
        self._start_over(info.state_seq)
        if self._state_subs and info.state_seq:   # the new scene's first state and poses, both published
            def first_snapshot():
                snap = self.latest_snapshot()
                return snap if snap is not None and snap[0].seq >= info.state_seq else None

            _wait_until(first_snapshot, min(timeout, 1.0))
        return info

    def request_image(self, timeout: float = 3.0) -> CameraImage:
        """Render / capture one camera image with its intrinsics and camera pose T_wc."""
        return CameraImage.decode(self._query(keys.camera_key(self.robot), None, timeout, "camera image"))

    def request_image_async(self, timeout: float = 3.0) -> Future:
        return self._executor.submit(self.request_image, timeout)

    # ----------------------------------------------------------------------------------------------
    def close(self) -> None:
        """Undeclare everything and close the session (idempotent)."""
        if self._closed:
            return
        self._closed = True
        self._executor.shutdown(wait=False, cancel_futures=True)
        for d in [*self._decls, *self._state_subs]:
            try:
                d.undeclare()
            except zenoh.ZError:
                pass
        if self._owns_session:
            self.session.close()

    def __enter__(self) -> BackendClient:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _wait_until(probe: Callable[[], Any], timeout: float, interval: float = 0.002) -> Any:
    """Call ``probe`` until it returns something other than None or ``timeout`` s pass; its last result."""
    deadline = time.monotonic() + timeout
    result = probe()
    while result is None and time.monotonic() < deadline:
        time.sleep(interval)
        result = probe()
    return result


def _load_request(scene: Any, seed: int) -> LoadRequest:
    from namo_bt.scene import Scene, resolve_scene_path

    if isinstance(scene, Scene):
        return LoadRequest(scene=scene.to_dict(), seed=seed)
    if isinstance(scene, dict):
        return LoadRequest(scene=scene, seed=seed)
    if isinstance(scene, str) and "\n" in scene:
        return LoadRequest(scene_yaml=scene, seed=seed)
    if isinstance(scene, (str, Path)):
        path = resolve_scene_path(scene)
        try:
            return LoadRequest(scene_yaml=Path(path).read_text(encoding="utf-8"), seed=seed)
        except OSError as exc:
            raise BackendError(f"{path}: cannot read scene file ({exc})") from None
    raise TypeError(f"load_scene: unsupported scene type {type(scene).__name__}")
