"""Protocol conformance checks for any backend (this simulator or a real-robot bridge).

Each check returns PASS/FAIL/SKIP with a detail line. Checks that need the lock-step ``step`` query are
skipped when the backend says it runs in real time. Motions are short and slow (0.1-0.2 m/s for under a
second) so the suite is safe to run against a real robot with some free space in front of it.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

from namo_bt.transport import keys
from namo_bt.transport.client import BackendClient, BackendError
from namo_bt.transport.messages import PROTOCOL_VERSION, BackendInfo, Command, RobotState


@dataclass(frozen=True)
class CheckResult:
    name: str
    status: str        # PASS, FAIL or SKIP
    detail: str = ""


class Skip(Exception):
    pass


class Conformance:
    """Runs the checks against one backend through a :class:`BackendClient`."""

    def __init__(self, client: BackendClient):
        self.c = client
        self.info: BackendInfo | None = None

    # --- helpers -------------------------------------------------------------------------------------
    @property
    def realtime(self) -> bool:
        return self.info is not None and self.info.mode == "realtime"

    def _lockstep_only(self) -> None:
        if self.realtime:
            raise Skip("backend runs in real time")

    def _state(self) -> RobotState:
        """A fresh state: a zero-step query in lock-step, the next published one in real time."""
        if not self.realtime:
            return self.c.step(None, 1)
        before = self.c.latest_state()
        deadline = time.monotonic() + 1.0
        while time.monotonic() < deadline:
            s = self.c.latest_state()
            if s is not None and (before is None or s.seq > before.seq):
                return s
            time.sleep(0.002)
        raise AssertionError("no new state message within 1 s")

    def _run_for(self, seconds: float, cmd: Command | None = None) -> RobotState:
        """Let ``seconds`` of backend time pass, re-sending ``cmd`` every control period if given."""
        assert self.info is not None
        period = self.info.control_period
        n = max(1, round(seconds / period))
        state = None
        for _ in range(n):
            if self.realtime:
                if cmd is not None:
                    self.c.send_command(cmd)
                time.sleep(period)
                state = self.c.latest_state()
            else:
                state = self.c.step(cmd, self.info.steps_per_control)
        return state if state is not None else self._state()

    def _expect_rejection(self, send: Callable[[], None], what: str) -> str:
        n0 = len(self.c.rejections())
        send()
        deadline = time.monotonic() + 1.0
        while time.monotonic() < deadline:
            rej = self.c.rejections()
            if len(rej) > n0:
                return rej[-1].reason
            time.sleep(0.005)
        raise AssertionError(f"{what}: no rejection published on {keys.rejected_key(self.c.robot)} within 1 s")

    def _put_raw(self, payload: bytes) -> None:
        self.c.session.put(keys.command_key(self.c.robot), payload)

    def _settle(self) -> None:
        self.c.stop()
        self._run_for(0.6, Command(0.0, 0.0))

    # --- checks ----------------------------------------------------------------------------------------
    def check_info(self) -> str:
        self.info = self.c.info()
        assert self.info.kind in ("sim", "robot"), f"unknown kind {self.info.kind!r}"
        assert self.info.mode in ("lockstep", "realtime"), f"unknown mode {self.info.mode!r}"
        assert self.info.control_period > 0 and self.info.command_timeout > 0
        return (f"v{PROTOCOL_VERSION}, {self.info.kind}, {self.info.mode}, control {1 / self.info.control_period:g} Hz, "
                f"timeout {self.info.command_timeout:g} s")

    def check_liveliness(self) -> str:
        assert self.c.alive, "no liveliness token"
        assert self.info is not None
        assert self.info.backend_id in self.c.backend_ids, \
            f"info names backend {self.info.backend_id!r} but tokens are {sorted(self.c.backend_ids)}"
        return f"token {keys.alive_key(self.c.robot, self.info.backend_id)}"

    def check_state_stream(self) -> str:
        s1 = self._state()
        s2 = self._state()
        assert s2.seq > s1.seq, f"state seq did not increase ({s1.seq} -> {s2.seq})"
        assert len(s1.arm_q) == 6 and len(s1.tcp) == 7
        if not self.realtime:
            return f"step replies carry states (seq {s1.seq} -> {s2.seq})"
        n0 = self.c.latest_state().seq  # type: ignore[union-attr]
        time.sleep(0.5)
        rate = (self.c.latest_state().seq - n0) / 0.5  # type: ignore[union-attr]
        expected = 1.0 / self.info.control_period  # type: ignore[union-attr]
        assert rate >= 0.5 * expected, f"state rate {rate:.1f} Hz < half the control rate {expected:g} Hz"
        return f"{rate:.0f} Hz"

    def check_version_rejected(self) -> str:
        before = self._state()
        bad = json.dumps({"v": PROTOCOL_VERSION + 99, "seq": 1, "client": "conformance", "tracks": [0.1, 0.1]})
        reason = self._expect_rejection(lambda: self._put_raw(bad.encode()), "wrong version")
        after = self._state()
        assert after.tracks_cmd == before.tracks_cmd, "robot changed after a wrong-version command"
        return reason

    def check_malformed_rejected(self) -> str:
        reasons = []
        for payload in (b"\x00\xffnot json", b'{"v": %d, "tracks": ["fast", 1]}' % PROTOCOL_VERSION,
                        b'{"v": %d, "tracks": [0.1]}' % PROTOCOL_VERSION,
                        b'{"v": %d, "tracks": [0.1, 0.1], "arm": [1, 2]}' % PROTOCOL_VERSION):
            reasons.append(self._expect_rejection(lambda p=payload: self._put_raw(p), f"payload {payload[:30]!r}"))
        s = self._state()
        assert s.tracks_cmd == (0.0, 0.0), f"robot moving after malformed commands: {s.tracks_cmd}"
        return "; ".join(reasons)

    def check_out_of_range_rejected(self) -> str:
        assert self.info is not None
        before = self._state()
        vmax = self.info.max_track_speed
        r1 = self._expect_rejection(lambda: self.c.send_command(Command(2 * vmax, 2 * vmax)), "track speed")
        arm = list(before.arm_target)
        arm[0] = self.info.arm_upper[0] + 0.5
        r2 = self._expect_rejection(lambda: self.c.send_command(Command(0.0, 0.0, tuple(arm))), "arm target")
        after = self._state()
        assert after.tracks_cmd == (0.0, 0.0) and after.arm_target == before.arm_target, "robot changed"
        if not self.realtime:
            try:
                self.c.step(Command(2 * vmax, 0.0), 1)
            except BackendError:
                pass
            else:
                raise AssertionError("step query with an out-of-range command was accepted")
        return f"{r1}; {r2}"

    def check_stale_rejected(self) -> str:
        cid = "conformance-stale"
        self._put_raw(Command(0.0, 0.0, None, 1000, cid).encode())
        reason = self._expect_rejection(lambda: self._put_raw(Command(0.1, 0.1, None, 999, cid).encode()), "stale")
        s = self._state()
        assert s.tracks_cmd == (0.0, 0.0), "a stale command was applied"
        return reason

    def check_estop(self) -> str:
        assert self.info is not None
        drive = Command(0.2, 0.2)
        moving = self._run_for(0.5, drive)
        assert moving.velocity[0] > 0.05, f"robot did not start moving (v={moving.velocity[0]:.3f})"
        self.c.estop(True)
        if self.realtime:
            time.sleep(self.info.control_period)
            s = self._state()
        else:
            time.sleep(0.05)
            s = self.c.step(None, self.info.steps_per_control)
        assert s.estop, "state does not report the e-stop"
        assert s.tracks_cmd == (0.0, 0.0), f"tracks still commanded {s.tracks_cmd} one control period after e-stop"
        v_after = abs(self._run_for(0.5).velocity[0])
        assert v_after < 0.02, f"base still moving at {v_after:.3f} m/s 0.5 s after e-stop"
        reason = self._expect_rejection(lambda: self.c.send_command(drive), "command during e-stop")
        self.c.estop(False)
        time.sleep(0.05)
        self._run_for(0.1)
        self._settle()
        s = self._state()
        assert not s.estop, "e-stop not released"
        return f"tracks zero within one period, v={v_after:.3f} m/s after 0.5 s; while engaged: {reason}"

    def check_command_timeout(self) -> str:
        assert self.info is not None
        self.c.send_command(Command(0.1, 0.1))
        # no further commands: after the timeout the tracks must be stopped
        state = self._run_for(self.info.command_timeout + 0.3)
        assert state.tracks_cmd == (0.0, 0.0), \
            f"tracks still {state.tracks_cmd} {self.info.command_timeout + 0.3:.1f} s after the last command"
        return f"stopped after {self.info.command_timeout:g} s without commands"

    def check_lockstep_step(self) -> str:
        self._lockstep_only()
        assert self.info is not None
        binary = self.c.binary_steps
        try:
            self.c.binary_steps = False                  # the JSON form every simulator must take
            s1 = self.c.step(None, 1)
            s2 = self.c.step(None, 10)
            self.c.binary_steps = True                   # the binary form (optional: the client falls back)
            s3 = self.c.step(None, 10)
            forms = "JSON and binary" if self.c.binary_steps else "JSON only (binary refused)"
        finally:
            self.c.binary_steps = binary
        dt, dt3 = s2.time - s1.time, s3.time - s2.time
        assert math.isclose(dt, 10 * self.info.physics_dt, rel_tol=1e-6), f"10 steps advanced {dt} s"
        assert math.isclose(dt3, 10 * self.info.physics_dt, rel_tol=1e-6), f"10 binary steps advanced {dt3} s"
        assert s3.seq > s2.seq > s1.seq, f"step reply seq did not increase ({s1.seq}, {s2.seq}, {s3.seq})"
        return f"10 steps = {dt:.4f} s; {forms} step queries"

    def check_reset(self) -> str:
        self._lockstep_only()
        s = self.c.reset(0)
        s2 = self.c.reset(0)
        assert (s.base.x, s.base.y, s.base.yaw) == (s2.base.x, s2.base.y, s2.base.yaw), "reset is not repeatable"
        return f"start pose {s.base.as_deg_list()}"

    def check_bad_scene(self) -> str:
        self._lockstep_only()
        assert self.info is not None
        try:
            self.c.load_scene({"name": "broken", "bounds": [0, 0, 1]})
        except BackendError as exc:
            reason = str(exc)
        else:
            raise AssertionError("an invalid scene was accepted")
        assert self.c.info().scene == self.info.scene, "the previous scene was not kept"
        return reason

    CHECKS = ("info", "liveliness", "state_stream", "version_rejected", "malformed_rejected",
              "out_of_range_rejected", "stale_rejected", "estop", "command_timeout", "lockstep_step", "reset",
              "bad_scene")

    def run(self) -> list[CheckResult]:
        results = []
        for name in self.CHECKS:
            try:
                detail = getattr(self, f"check_{name}")() or ""
                results.append(CheckResult(name, "PASS", detail))
            except Skip as exc:
                results.append(CheckResult(name, "SKIP", str(exc)))
            except (AssertionError, BackendError) as exc:
                results.append(CheckResult(name, "FAIL", str(exc)))
                if name == "info":
                    break
            try:
                self.c.stop()
            except Exception:  # noqa: BLE001 - never leave the robot moving
                pass
        return results


def run_conformance(endpoint: str, robot: str = "namo", timeout: float = 5.0) -> list[CheckResult]:
    """Connect to ``endpoint`` and run every check; an unreachable backend is one FAIL."""
    with BackendClient.connect(endpoint, robot) as client:
        if not client.wait_for_backend(timeout):
            return [CheckResult("reachable", "FAIL", f"no backend for robot '{robot}' at {endpoint} within {timeout:g} s")]
        return Conformance(client).run()
