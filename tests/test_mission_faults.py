"""Faults of `namo-bt run`: backend killed mid-mission, backend unreachable, SIGTERM / Ctrl-C, a box too heavy."""

from __future__ import annotations

import json
import signal
import time

import pytest
from mission_helpers import HEAVY, TINY, namo_bt, wait_gone

from namo_bt.mission import Mission, MissionConfig
from namo_bt.transport.spawn import free_port


def test_backend_killed_mid_mission_stops_and_reports(tmp_path):
    holder: dict = {}

    def kill_when_moving(executive):
        mission = holder["mission"]
        if mission.sim_time() > 2.0 and mission.session.backend.running():
            holder["killed_at"] = time.monotonic()
            mission.session.backend.kill()

    mission = Mission(MissionConfig(scene=TINY, out_dir=tmp_path, quiet=True, animation=False,
                                    timeout_s=120, hooks=[kill_when_moving]))
    holder["mission"] = mission
    report = mission.run()
    assert "killed_at" in holder
    assert time.monotonic() - holder["killed_at"] < 20.0            # no hang
    assert not report.success and report.exit_code == 1
    assert report.status == "FAILURE"
    assert "backend lost" in report.reason
    data = json.loads((tmp_path / "report.json").read_text())
    assert data["success"] is False and data["final_robot"] is not None
    assert (tmp_path / "run.png").exists()


def test_connect_to_nothing_is_a_clear_error_within_seconds(tmp_path):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    t0 = time.monotonic()
    proc = namo_bt("run", str(TINY), "--connect", endpoint, "--out", str(tmp_path), "--quiet")
    out, err = proc.communicate(timeout=60)
    elapsed = time.monotonic() - t0
    assert proc.returncode == 2, err
    assert endpoint in err and "no backend" in err
    assert "Traceback" not in err
    assert elapsed < 20.0


@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_signal_during_run_stops_robot_backend_and_writes_partial_report(tmp_path, sig, code):
    proc = namo_bt("run", str(TINY), "--out", str(tmp_path), "--no-gif")
    deadline = time.monotonic() + 120
    seen = []
    for line in proc.stderr:                      # the status line names the running node
        seen.append(line)
        if "node Approach" in line or "node MakeContact" in line or "node Push" in line:
            break
        assert time.monotonic() < deadline, "".join(seen)
    time.sleep(0.5)
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == code, "".join(seen) + err
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["success"] is False and report["status"] == "PREEMPTED"
    assert signal.Signals(sig).name in report["reason"]
    assert report["robot_stopped"] is True
    assert report["final_robot"] is not None
    assert wait_gone(report["settings"]["backend_pid"], 5.0)
    assert "Traceback" not in err


def test_box_too_heavy_replans_then_fails_cleanly(tmp_path):
    report = Mission(MissionConfig(scene=HEAVY, out_dir=tmp_path, quiet=True, animation=False, timeout_s=300,
                                   dependency_expansion=False)).run()
    assert not report.success and report.exit_code == 1
    assert report.status == "FAILURE"
    assert report.replans >= 1
    assert any("Push" in f and "stalled" in f for f in report.execution_failures), report.execution_failures
    assert report.reason.startswith("MainTree/")    # names the failed node ...
    assert "stalled" in report.reason               # ... and the push that did not move the box
    door = {o.id: o for o in report.obstacles}["door"]
    assert door.moved_m < 0.1                      # it really did not move
