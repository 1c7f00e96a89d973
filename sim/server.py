"""The simulator backend process: serves a :class:`SimWorld` over the Zenoh protocol of ``namo_bt.transport``.

Lock-step mode (default): the world advances only on ``step`` queries, as fast as it can. Real-time mode:
a loop advances one control period of physics per control period of wall time, publishes the state and
applies the latest command. Either way the tracks stop when no command has arrived for
``command_timeout`` seconds of backend (simulated) time, commands are validated (version, structure,
sequence number per client, range) and a rejected one leaves the robot unchanged, is logged and is
published on the diagnostics key. All world access is serialised by one lock.
"""

from __future__ import annotations

import logging
import os
import threading
import time
import uuid
from dataclasses import dataclass

import zenoh
from namo_bt.sim.physics import preset_name
from namo_bt.sim.world import PhysicsSettings, SimWorld

from namo_bt.robot_model import ARM_JOINTS
from namo_bt.scene import Scene, SceneError, parse_scene, scene_from_dict
from namo_bt.transport import keys
from namo_bt.transport.messages import (
    PROTOCOL_VERSION,
    BackendInfo,
    Command,
    EStop,
    Limits,
    LoadRequest,
    ProtocolError,
    Rejection,
    ResetRequest,
    StepRequest,
    command_problem,
    encode_error,
)
from namo_bt.transport.session import open_session
from namo_bt.transport.step_codec import decode_step_request, is_binary_step

log = logging.getLogger("namo_bt.sim.server")


@dataclass(frozen=True)
class ServerOptions:
    robot: str = "namo"
    listen: str = "tcp/127.0.0.1:7447"
    realtime: bool = False
    control_period: float = 0.02          # s (50 Hz)
    command_timeout: float = 0.5          # s of backend time without a command -> tracks stop
    poll_s: float = 0.002                 # lock-step: keep the CPU awake this long after a step reply
    seed: int = 0
    gui: bool = False
    physics: PhysicsSettings = PhysicsSettings()


class BackendServer:
    """Owns the world and the Zenoh session; ``serve()`` blocks until ``stop()``."""

    def __init__(self, scene: Scene, options: ServerOptions = ServerOptions()):
        self.opts = options
        self.robot = keys.check_robot_name(options.robot)
        self.backend_id = f"sim-{os.getpid()}-{uuid.uuid4().hex[:6]}"
        self.lock = threading.RLock()
        self.world = SimWorld(scene, options.seed, options.physics, gui=options.gui)
        self.seq = 0
        self.last_seq: dict[tuple[str, str], int] = {}
        self.last_command_time = 0.0
        self.stopped = False
        self._stop = threading.Event()
        self._stepped = threading.Event()
        self._warm_until = 0.0
        self.session: zenoh.Session | None = None
        self._decls: list = []

    # ----------------------------------------------------------------------------------------------
    # lifecycle
    # ----------------------------------------------------------------------------------------------
    def start(self) -> None:
        s = self.session = open_session(listen=[self.opts.listen])
        r = self.robot
        self.pub_state = s.declare_publisher(keys.state_key(r))
        self.pub_objects = s.declare_publisher(keys.objects_key(r))
        self.pub_rejected = s.declare_publisher(keys.rejected_key(r))
        self._step_key = zenoh.KeyExpr(keys.step_key(r))    # parsed once: step replies go out at ~kHz
        self._decls = [
            s.declare_subscriber(keys.command_key(r), self._on_command),
            s.declare_subscriber(keys.estop_key(r), self._on_estop),
            s.declare_queryable(keys.info_key(r), self._guard(self._on_info)),
            s.declare_queryable(keys.step_key(r), self._guard(self._on_step)),
            s.declare_queryable(keys.reset_key(r), self._guard(self._on_reset)),
            s.declare_queryable(keys.load_key(r), self._guard(self._on_load)),
            s.declare_queryable(keys.camera_key(r), self._guard(self._on_camera)),
        ]
        self.token = s.liveliness().declare_token(keys.alive_key(r, self.backend_id))
        log.info("backend %s serving robot '%s' on %s (%s, scene '%s')", self.backend_id, r, self.opts.listen,
                 "real time" if self.opts.realtime else "lock-step", self.world.scene.name)

    def stop(self) -> None:
        self._stop.set()

    def serve(self) -> None:
        """Run until :meth:`stop` (real-time loop, or idle while queries drive the world)."""
        if self.opts.realtime:
            self._realtime_loop()
        else:
            self._lockstep_idle()

    def _lockstep_idle(self) -> None:
        """Wait while step queries drive the world; for ``poll_s`` after each step reply, yield instead.

        A lock-step client sends its next step a fraction of a millisecond after our reply. If this CPU
        went idle in between, waking it (on a virtual machine) would cost more than that; a thread that
        only yields keeps it awake and gives way to Zenoh's threads and the query handler at once.
        """
        while not self._stop.is_set():
            if time.perf_counter() < self._warm_until:
                os.sched_yield()
            else:
                self._stepped.wait(0.1)
                self._stepped.clear()

    def close(self) -> None:
        if self.session is not None:
            try:
                self.token.undeclare()
                for d in self._decls:
                    d.undeclare()
            except zenoh.ZError:
                pass
            self.session.close()
            self.session = None
        with self.lock:
            self.world.close()

    # ----------------------------------------------------------------------------------------------
    # real time
    # ----------------------------------------------------------------------------------------------
    def _realtime_loop(self) -> None:
        period = self.opts.control_period
        n = max(1, round(period / self.opts.physics.dt))
        next_t = time.monotonic()
        while not self._stop.is_set():
            with self.lock:
                self._advance(n)
                self._publish()
                if self.opts.gui:
                    self.world.sync_visuals()
            next_t += period
            delay = next_t - time.monotonic()
            if delay > 0:
                self._stop.wait(delay)
            elif delay < -5 * period:            # fell far behind (e.g. a long render): do not race
                next_t = time.monotonic()

    def _advance(self, n: int) -> None:
        """Step the world ``n`` physics steps, stopping the tracks once the command timeout expires."""
        w = self.world
        dt = self.opts.physics.dt
        # fast path: the timeout cannot expire within these n steps (the checks below see these times)
        if w.tracks_cmd == (0.0, 0.0) or (w.steps + n - 1) * dt - self.last_command_time <= self.opts.command_timeout:
            w.step(n)
            return
        for _ in range(n):
            if w.tracks_cmd != (0.0, 0.0) and w.time - self.last_command_time > self.opts.command_timeout:
                log.warning("no command for %.2f s: stopping the tracks", w.time - self.last_command_time)
                w.set_tracks(0.0, 0.0)
                self.stopped = True
            w.step(1)

    def _next_seq(self) -> int:
        """The sequence number of the next state or image this backend produces (lock held)."""
        self.seq += 1
        return self.seq

    def _snapshot(self) -> tuple[bytes, bytes]:
        """Encode the current state and object poses under the next sequence number (lock held)."""
        return self.world.encoded_snapshot(self._next_seq(), self.stopped)

    def _put(self, state: bytes, objects: bytes) -> None:
        """Publish an encoded snapshot to the subscribers (observers, real-time clients)."""
        self.pub_state.put(state)
        self.pub_objects.put(objects)

    @staticmethod
    def _step_reply(state: bytes, objects: bytes) -> bytes:
        return b'{"v":%d,"state":%s,"objects":%s}' % (PROTOCOL_VERSION, state, objects)

    def _publish(self) -> bytes:
        """Publish state and object poses; return the encoded step reply holding both (one encode each)."""
        state, objects = self._snapshot()
        self._put(state, objects)
        return self._step_reply(state, objects)

    # ----------------------------------------------------------------------------------------------
    # commands
    # ----------------------------------------------------------------------------------------------
    def _reject(self, what: str, reason: str, client: str = "", seq: int = 0) -> None:
        log.warning("rejected %s from %s (seq %d): %s", what, client or "?", seq, reason)
        try:
            self.pub_rejected.put(Rejection(what, reason, client, seq, self.world.time).encode())
        except zenoh.ZError:
            pass

    def _check_seq(self, kind: str, client: str, seq: int) -> str | None:
        last = self.last_seq.get((kind, client))
        if last is not None and seq <= last:
            return f"stale {kind}: seq {seq} <= last accepted {last} from client '{client}'"
        return None

    def _accept_command(self, cmd: Command, what: str, channel: str = "command") -> str | None:
        """Apply a decoded command (lock held); return a rejection reason or None.

        Puts and step queries travel on different Zenoh channels whose relative order is not guaranteed,
        so their sequence numbers are checked separately (``channel``).
        """
        problem = (self._check_seq(channel, cmd.client, cmd.seq)
                   or command_problem(cmd, self.limits())
                   or ("e-stop is engaged (release it or reset)" if self.world.estopped else None))
        if problem:
            self._reject(what, problem, cmd.client, cmd.seq)
            return problem
        self.last_seq[(channel, cmd.client)] = cmd.seq
        self.world.set_tracks(cmd.left, cmd.right)
        if cmd.arm is not None:
            self.world.set_arm_target(cmd.arm)
        self.last_command_time = self.world.time
        self.stopped = False
        return None

    def _on_command(self, sample: zenoh.Sample) -> None:
        try:
            cmd = Command.decode(sample.payload.to_bytes())
        except ProtocolError as exc:
            self._reject("command", str(exc))
            return
        with self.lock:
            self._accept_command(cmd, "command")

    def _on_estop(self, sample: zenoh.Sample) -> None:
        try:
            msg = EStop.decode(sample.payload.to_bytes())
        except ProtocolError as exc:
            self._reject("estop", str(exc))
            return
        with self.lock:
            if not msg.engage:   # engaging is never refused (safety); a stale release is
                problem = self._check_seq("estop", msg.client, msg.seq)
                if problem:
                    self._reject("estop", problem, msg.client, msg.seq)
                    return
            self.last_seq[("estop", msg.client)] = max(msg.seq, self.last_seq.get(("estop", msg.client), -1))
            self.world.set_estop(msg.engage)
            log.warning("e-stop %s by %s", "ENGAGED" if msg.engage else "released", msg.client or "?")
            if self.opts.realtime:
                self._publish()

    # ----------------------------------------------------------------------------------------------
    # queries
    # ----------------------------------------------------------------------------------------------
    def _guard(self, handler):
        """Wrap a query handler: any exception becomes an error reply instead of a silent drop."""
        def wrapped(query: zenoh.Query) -> None:
            try:
                handler(query)
            except Exception as exc:  # noqa: BLE001 - reported to the caller, backend keeps serving
                log.exception("query %s failed", query.key_expr)
                query.reply_err(encode_error(f"{exc.__class__.__name__}: {exc}"))
        return wrapped

    @staticmethod
    def _payload(query: zenoh.Query) -> bytes:
        return query.payload.to_bytes() if query.payload is not None else b""

    def limits(self):
        w = self.world
        return Limits(w.geom.max_track_speed, w.robot.arm_lower, w.robot.arm_upper)

    def info(self) -> BackendInfo:
        w = self.world
        return BackendInfo(
            backend_id=self.backend_id, kind="sim", mode="realtime" if self.opts.realtime else "lockstep",
            control_period=self.opts.control_period, physics_dt=self.opts.physics.dt,
            command_timeout=self.opts.command_timeout, max_track_speed=w.geom.max_track_speed,
            track_width=w.geom.track_width, arm_joints=ARM_JOINTS, arm_lower=w.robot.arm_lower,
            arm_upper=w.robot.arm_upper, scene=w.scene.name, objects=tuple(w.box_ids), seed=w.seed,
            state_seq=self.seq, physics=preset_name(self.opts.physics),
        )

    def _on_info(self, query: zenoh.Query) -> None:
        with self.lock:
            query.reply(query.key_expr, self.info().encode())

    def _on_step(self, query: zenoh.Query) -> None:
        if self.opts.realtime:
            query.reply_err(encode_error("step is not available: this backend runs in real time"))
            return
        self._warm_until = 0.0                  # busy stepping now: no need to keep the CPU awake
        payload = self._payload(query)
        binary = is_binary_step(payload)
        try:
            req = decode_step_request(payload) if binary else StepRequest.decode(payload)
        except ProtocolError as exc:
            self._reject("step", str(exc))
            query.reply_err(encode_error(str(exc)))
            return
        with self.lock:
            if req.cmd is not None:
                problem = self._accept_command(req.cmd, "step.cmd", channel="step")
                if problem:
                    query.reply_err(encode_error(problem))
                    return
                # the command of a step query holds for the whole query
                self.last_command_time = self.world.time + req.n_steps * self.opts.physics.dt
            self._advance(req.n_steps)
            if binary:
                seq = self._next_seq()
                # Reply first: the stepping client waits on it. The JSON puts are only formatted when
                # someone (a viewer, a second client) subscribes.
                query.reply(self._step_key, self.world.binary_step_reply(seq, self.stopped))
                if self.pub_state.matching_status.matching or self.pub_objects.matching_status.matching:
                    self._put(*self.world.encoded_snapshot(seq, self.stopped))
            else:
                state, objects = self._snapshot()
                query.reply(self._step_key, self._step_reply(state, objects))
                self._put(state, objects)
            if self.opts.gui:
                self.world.sync_visuals()
        if self.opts.poll_s > 0:
            self._warm_until = time.perf_counter() + self.opts.poll_s
            self._stepped.set()

    def _on_reset(self, query: zenoh.Query) -> None:
        try:
            req = ResetRequest.decode(self._payload(query))
        except ProtocolError as exc:
            query.reply_err(encode_error(str(exc)))
            return
        with self.lock:
            self.world.build(self.world.scene, req.seed)
            self.last_command_time = 0.0
            self.stopped = False
            reply = self._publish()
        log.info("reset scene '%s' with seed %d", self.world.scene.name, req.seed)
        query.reply(query.key_expr, reply)

    def _on_load(self, query: zenoh.Query) -> None:
        try:
            req = LoadRequest.decode(self._payload(query))
            if req.scene_yaml is not None:
                scene = parse_scene(req.scene_yaml, source="<load query>")
            else:
                scene = scene_from_dict(req.scene, source="<load query>")
        except (ProtocolError, SceneError) as exc:
            log.warning("scene not loaded: %s", exc)
            query.reply_err(encode_error(f"scene not loaded: {exc}"))
            return
        with self.lock:
            previous, previous_seed = self.world.scene, self.world.seed
            try:
                self.world.build(scene, req.seed)
            except Exception as exc:  # noqa: BLE001 - restore the previous scene, report the failure
                log.warning("scene '%s' failed to build (%s): restoring '%s'", scene.name, exc, previous.name)
                self.world.build(previous, previous_seed)
                query.reply_err(encode_error(f"scene not loaded: {scene.name}: {exc}"))
                return
            self.last_command_time = 0.0
            self.stopped = False
            self._publish()
            info = self.info()
        log.info("loaded scene '%s'", scene.name)
        query.reply(query.key_expr, info.encode())

    def _on_camera(self, query: zenoh.Query) -> None:
        with self.lock:
            image = self.world.render(self._next_seq())
        query.reply(query.key_expr, image.encode())
