"""Endings of `namo-bt run` that must keep their promise: a report on a double Ctrl-C, an --out directory
that is never mixed with an earlier run, and no files left outside the run directory."""

from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path

import pytest
from mission_helpers import TINY, namo_bt

from namo_bt.errors import UserError
from namo_bt.mission import MissionConfig, run_mission


def wait_for_line(proc, needles: tuple[str, ...], timeout: float = 120.0) -> list[str]:
    seen, deadline = [], time.monotonic() + timeout
    for line in proc.stderr:
        seen.append(line)
        if any(n in line for n in needles):
            return seen
        assert time.monotonic() < deadline, "".join(seen)
    raise AssertionError("".join(seen))


def test_a_double_ctrl_c_still_leaves_a_report(tmp_path: Path):
    proc = namo_bt("run", str(TINY), "--out", str(tmp_path), "--no-gif")
    seen = wait_for_line(proc, ("node Approach", "node MakeContact", "node Push"))
    proc.send_signal(signal.SIGINT)
    time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    time.sleep(0.05)
    proc.send_signal(signal.SIGINT)              # a third one while the report is being written
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, "".join(seen) + err
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["status"] in ("PREEMPTED", "ERROR") and report["success"] is False
    assert "SIGINT" in report["reason"]
    assert "Traceback" not in err


def test_a_killed_run_leaves_an_early_report_and_no_temporary_files(tmp_path: Path):
    tmp = tmp_path / "tmp"                              # the run's own temporary directory
    tmp.mkdir()
    proc = namo_bt("run", str(TINY), "--out", str(tmp_path / "run"), "--no-gif", env={**os.environ, "TMPDIR": str(tmp)})
    wait_for_line(proc, ("node Approach", "node MakeContact", "node Push"))
    report = json.loads((tmp_path / "run" / "report.json").read_text())      # written before execution
    assert report["status"] == "RUNNING"
    proc.kill()
    proc.communicate(timeout=30)
    pid = report["settings"]["backend_pid"]
    deadline = time.monotonic() + 15                  # the orphaned backend notices its parent is gone
    while time.monotonic() < deadline:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.2)
    # content-addressed caches shared by all runs (the robot's URDF, tag textures) may stay; nothing per run
    left = [f.name for f in tmp.iterdir() if not f.name.startswith(("namo_bt_robot_", "namo_bt_tags_"))]
    assert left == []
    assert (tmp_path / "run" / "backend_scene.yaml").exists() and (tmp_path / "run" / "backend.log").exists()


def test_out_refuses_a_non_empty_directory_unless_forced(tmp_path: Path):
    (tmp_path / "old.png").write_text("an earlier run's picture")
    config = dict(scene=TINY, out_dir=tmp_path, dry_run=True, quiet=True, pictures=False, handle_signals=False)
    with pytest.raises(UserError, match="the directory is not empty .* or --force to clear it"):
        run_mission(MissionConfig(**config))
    assert (tmp_path / "old.png").exists()
    report = run_mission(MissionConfig(**config, force=True))
    assert report.success and not (tmp_path / "old.png").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dry_run.log", "report.json", "trajectory.json",
                                                         "tree.jsonl"]
