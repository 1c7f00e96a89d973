"""Ctrl-C while the mission is still planning: the planning leaf is halted, its search is cancelled and
`namo-bt run` exits by itself (no forced exit) with the partial report."""

from __future__ import annotations

import json
import signal
import subprocess
import time

from mission_helpers import namo_bt, wait_gone

#: planning this scene's decision takes far longer than the test waits after Ctrl-C (three full
#: plan_namo calls: nothing is feasible without dependency expansion, so the backed-off starts are tried)
SLOW_SCENE = "paper-scene-5"


def test_ctrl_c_during_planning_exits_cleanly_with_partial_report(tmp_path):
    proc = namo_bt("run", SLOW_SCENE, "--out", str(tmp_path), "--no-pictures")
    seen = []
    deadline = time.monotonic() + 120
    try:
        for line in proc.stderr:                  # the status line names the running node
            seen.append(line)
            if "node DecideDetourOrInteract" in line:
                break
            assert time.monotonic() < deadline, "".join(seen)
        time.sleep(1.0)                           # the search is well under way
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)   # planning alone would take minutes: no wait on it
    except subprocess.TimeoutExpired:
        proc.kill()
        raise
    assert proc.returncode == 130, "".join(seen) + err
    assert "Traceback" not in err
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["status"] == "PREEMPTED" and report["success"] is False
    assert "SIGINT" in report["reason"]
    assert report["plans"] == 0                   # stopped inside the first decision
    assert wait_gone(report["settings"]["backend_pid"], 5.0)
