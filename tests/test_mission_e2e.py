"""End to end: `namo-bt run` on a tiny scene over a real backend process (PyBullet over loopback Zenoh)."""

from __future__ import annotations

import json

import pytest
from mission_helpers import TINY, namo_bt, wait_gone

from namo_bt.bt.snapshot import read_log, replay_states
from namo_bt.mission import Mission, MissionConfig

REPORT_KEYS = {"success", "goal_error_m", "goal_error_deg", "sim_time_s", "wall_time_s", "hypothesis", "obstacles",
               "contact_switches", "replans", "llm_requests", "llm_fallbacks", "collisions_with_fixed",
               "reason"}


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("tiny")
    mission = Mission(MissionConfig(scene=TINY, out_dir=out, quiet=True))
    report = mission.run()
    return mission, report, out


def test_tiny_mission_pushes_the_box_and_reaches_the_goal(tiny_run):
    mission, report, out = tiny_run
    assert report.success, report.reason
    assert report.exit_code == 0
    assert report.goal_error_m < 0.25 and report.goal_error_deg < 15
    door = {o.id: o for o in report.obstacles}["door"]
    assert door.target is not None and door.error_m < 0.1          # the planned relocation was executed
    assert door.moved_m > 0.5
    assert report.hypothesis["strategy"] == "namo" and report.hypothesis["blockers"] == ["door"]
    assert report.sim_time_s > 5.0 and report.wall_time_s > 0
    assert report.collisions_with_fixed == 0
    assert report.robot_stopped is True
    assert not mission.session.backend.running()                     # backend child shut down
    assert report.settings["physics"] == "default"                   # as the backend reported it


def test_tiny_mission_on_the_faithful_physics_preset(tmp_path):
    report = Mission(MissionConfig(scene=TINY, out_dir=tmp_path, quiet=True, pictures=False, animation=False,
                                   physics="faithful")).run()
    assert report.success, report.reason
    assert report.settings["physics"] == "faithful"                  # the spawned backend really runs it
    door = {o.id: o for o in report.obstacles}["door"]
    assert door.target is not None and door.error_m < 0.1


def test_tiny_mission_writes_report_pictures_and_replayable_log(tiny_run):
    _, report, out = tiny_run
    data = json.loads((out / "report.json").read_text())
    assert REPORT_KEYS <= set(data)
    assert data["obstacles"]["door"]["final"] is not None
    for name in ("plan.png", "run.png", "run.gif", "tree.jsonl", "trajectory.json"):
        assert (out / name).stat().st_size > 1000, name
    assert (out / "run.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (out / "run.gif").read_bytes()[:6] in (b"GIF89a", b"GIF87a")
    header, ticks = read_log(out / "tree.jsonl")
    states = list(replay_states(header, ticks))
    assert states[-1].root == "SUCCESS"
    pushed = [s for s in states if s.status.get("MainTree/ReplanGuard/PlanAndExecute/MonitoredExecution/"
                                                 "DetourOrInteract/RelocateThenNavigate/ForEachRelocation/"
                                                 "Relocate/ForEachSegment/PushSegment/PushTimeout/Push")
              == "RUNNING"]
    assert pushed, "the push leaf never ran"
    traj = json.loads((out / "trajectory.json").read_text())
    assert len(traj["t"]) == len(traj["robot"]) > 10


def test_cli_bad_input_exit_code_2(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nbounds: [0, 0, 1]\n")
    proc = namo_bt("run", str(bad), "--out", str(tmp_path / "o"), "--quiet")
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 2, err
    assert "bad.yaml" in err and "Traceback" not in err
    proc = namo_bt("run", str(TINY), "--perception", "apriltag", "--out", str(tmp_path / "o"), "--quiet")
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 2 and "tags" in err and "Traceback" not in err
    proc = namo_bt("run", str(TINY), "--physics", "faithful", "--connect", "tcp/127.0.0.1:9", "--quiet")
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 2 and "namo-bt sim SCENE --physics faithful" in err and "Traceback" not in err


def test_backend_gone_after_cli_run(tmp_path):
    """The CLI over a spawned backend: exit 0, report written, the backend process does not outlive it."""
    extra = tmp_path / "extra" / "r.json"
    extra.parent.mkdir()
    run_dir = tmp_path / "run"
    proc = namo_bt("run", str(TINY), "--out", str(run_dir), "--report", str(extra), "--no-gif", "--quiet")
    out, err = proc.communicate(timeout=240)
    assert proc.returncode == 0, err[-2000:]
    report = json.loads((run_dir / "report.json").read_text())
    assert json.loads(extra.read_text()) == report
    assert report["success"] is True
    assert wait_gone(report["settings"]["backend_pid"], 5.0)
    assert "mission mission-tiny: SUCCESS" in out
