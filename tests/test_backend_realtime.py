"""The backend in real-time mode, and process-level faults: command stream stopping, backend killed, SIGTERM."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import threading
import time

import pytest
from namo_bt.sim import demo_scenes

from namo_bt.transport.client import BackendClient, BackendError
from namo_bt.transport.conformance import run_conformance
from namo_bt.transport.messages import Command
from namo_bt.transport.spawn import free_port, spawn_backend


@pytest.fixture(scope="module")
def rt_backend():
    with spawn_backend(demo_scenes.open_floor(), realtime=True, robot="rt1", timeout=60) as proc:
        yield proc


def test_realtime_backend_passes_the_conformance_suite(rt_backend):
    results = run_conformance(rt_backend.endpoint, robot="rt1")   # a non-default robot namespace
    failed = [r for r in results if r.status == "FAIL"]
    assert not failed, failed
    skipped = {r.name for r in results if r.status == "SKIP"}
    assert skipped == {"lockstep_step", "reset", "bad_scene"}


def test_robot_stops_when_the_command_stream_stops(rt_backend):
    with BackendClient.connect(rt_backend.endpoint, robot="namo") as wrong:
        assert not wrong.wait_for_backend(0.5)                 # nothing answers outside namo/rt1/...
    with rt_backend.client() as c:
        info = c.require_backend(10)
        assert info.mode == "realtime"
        with pytest.raises(BackendError, match="real time"):
            c.step(Command(0.1, 0.1), 1)
        for _ in range(25):                                   # 0.5 s of commands at 50 Hz
            c.send_command(Command(0.2, 0.2))
            time.sleep(info.control_period)
        moving = c.latest_state()
        assert moving.tracks_cmd == (0.2, 0.2) and moving.velocity[0] > 0.1
        time.sleep(info.command_timeout + 0.5)                # the executive goes silent
        s = c.latest_state()
        assert s.tracks_cmd == (0.0, 0.0) and s.stopped
        assert abs(s.velocity[0]) < 0.02
        assert s.seq > moving.seq


def test_killed_backend_is_reported_within_two_seconds():
    with spawn_backend(demo_scenes.open_floor(), timeout=60) as proc, proc.client() as c:
        assert c.wait_for_backend(10)
        gone = threading.Event()
        c.on_liveliness(lambda up, _id: None if up else gone.set())
        proc.kill()
        t0 = time.monotonic()
        assert gone.wait(2.0), "liveliness did not report the dead backend"
        assert not c.alive
        with pytest.raises(BackendError):
            c.step(Command(0.0, 0.0), 1)
        assert not c.wait_for_backend(0.5)
        assert time.monotonic() - t0 < 3.0                    # nothing hung


def test_client_reports_an_unreachable_backend_quickly():
    with BackendClient.connect(f"tcp/127.0.0.1:{free_port()}") as c:
        t0 = time.monotonic()
        with pytest.raises(BackendError, match="no backend for robot 'namo'"):
            c.require_backend(1.0)
        assert time.monotonic() - t0 < 2.5


def test_cli_exits_cleanly_on_sigterm(tmp_path):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    scene = tmp_path / "scene.yaml"
    import yaml

    scene.write_text(yaml.safe_dump(demo_scenes.open_floor()))
    proc = subprocess.Popen([sys.executable, "-m", "namo_bt.cli.main", "sim", str(scene), "--listen", endpoint,
                             "--realtime"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        with BackendClient.connect(endpoint) as c:
            assert c.wait_for_backend(30)
            proc.send_signal(signal.SIGTERM)
            assert proc.wait(10) == 143                  # stopped cleanly, and says it was by SIGTERM
        assert b"stopped" in proc.stdout.read()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_cli_reports_a_bad_scene_in_one_line(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\n")
    proc = subprocess.run([sys.executable, "-m", "namo_bt.cli.main", "sim", str(bad)], capture_output=True,
                          timeout=60)
    assert proc.returncode == 2
    err = proc.stderr.decode().strip()
    assert err.startswith("namo-bt sim: error:") and "bad.yaml" in err and "Traceback" not in err


def test_cli_refuses_a_bad_poll_time():
    proc = subprocess.run([sys.executable, "-m", "namo_bt.cli.main", "sim", "paper-scene-1", "--poll-ms", "-1"],
                          capture_output=True, timeout=60)
    assert proc.returncode == 2 and "--poll-ms" in proc.stderr.decode()


def test_lockstep_backend_without_polling_still_steps():
    """``--poll-ms 0``: the idle loop sleeps at once after each reply; stepping is unchanged."""
    with spawn_backend(demo_scenes.open_floor(), timeout=60, extra_args=("--poll-ms", "0")) as proc, \
            proc.client() as c:
        info = c.require_backend(10)
        c.step_spin_s = 0.0                     # and the client blocks at once too
        s0 = c.reset(0)
        s = c.step(Command(0.3, 0.3), 50)
        assert s.steps == s0.steps + 50 and s.base.x > s0.base.x + 0.1
        assert math.isclose(s.time - s0.time, 50 * info.physics_dt, rel_tol=1e-9)


def test_hung_backend_is_reported_and_queries_stay_bounded():
    with spawn_backend(demo_scenes.open_floor(), timeout=60) as proc, proc.client() as c:
        assert c.wait_for_backend(10)
        proc.proc.send_signal(signal.SIGSTOP)
        try:
            t0 = time.monotonic()
            with pytest.raises(BackendError, match="no reply|no backend"):
                c.step(Command(0.0, 0.0), 1, timeout=0.5)
            assert time.monotonic() - t0 < 1.5
            deadline = time.monotonic() + 4.0
            while c.alive and time.monotonic() < deadline:
                time.sleep(0.05)
            assert not c.alive, "a hung backend was not reported within the 1 s lease (+ margin)"
        finally:
            proc.proc.send_signal(signal.SIGCONT)


def test_client_started_before_the_backend_connects_when_it_comes_up():
    port = free_port()
    with BackendClient.connect(f"tcp/127.0.0.1:{port}") as c:
        assert not c.wait_for_backend(0.3)
        with spawn_backend(demo_scenes.open_floor(), port=port, timeout=60):
            assert c.wait_for_backend(15)
            assert c.step(Command(0.1, 0.1), 3).tracks_cmd == (0.1, 0.1)


def test_spawned_backend_stops_when_its_parent_dies_and_removes_the_parents_temporary_files(tmp_path):
    pidfile = tmp_path / "pid"
    temp = tmp_path / "temp"            # the killed parent's temporary directory
    temp.mkdir()
    script = (
        "import os, signal\n"
        "from namo_bt.sim import demo_scenes\n"
        "from namo_bt.transport.spawn import spawn_backend\n"
        "b = spawn_backend(demo_scenes.open_floor(), timeout=60)\n"
        f"open({str(pidfile)!r}, 'w').write(str(b.pid))\n"
        "os.kill(os.getpid(), signal.SIGKILL)\n"
    )
    subprocess.run([sys.executable, "-c", script], timeout=90, env={**os.environ, "TMPDIR": str(temp)})
    child = int(pidfile.read_text())
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        try:
            os.kill(child, 0)
        except ProcessLookupError:
            break
        if _is_zombie(child):
            break
        time.sleep(0.1)
    else:
        os.kill(child, signal.SIGKILL)
        raise AssertionError("the orphaned backend kept running")
    left = [f.name for f in temp.iterdir() if not f.name.startswith(("namo_bt_robot_", "namo_bt_tags_"))]
    assert left == [], f"the orphaned backend left the parent's temporary files: {left}"


def _is_zombie(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split(")")[-1].split()[0] == "Z"
    except OSError:
        return False
