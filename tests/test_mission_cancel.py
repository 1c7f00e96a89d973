"""Ctrl-C while the mission is still planning: the planning leaf is halted, its search is cancelled and
`namo-bt run` exits by itself (no forced exit) with the partial report.

Without the cancellation the interpreter would wait at exit for the abandoned planner call, which keeps
computing for tens of CPU seconds on this scene; the test measures the process's own CPU time from the
signal to its exit (read from /proc while it is a zombie), not wall-clock time.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from mission_helpers import wait_gone

#: planning this scene's decision takes ~20 s of CPU or more (three full plan_namo calls: nothing is
#: feasible without dependency expansion, so the backed-off starts are tried too)
SLOW_SCENE = "paper-scene-5"


def _state_and_cpu(pid: int) -> tuple[str, float]:
    """Process state letter and its own user + system CPU seconds (its threads, not its children)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return fields[0], (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _wait_for(path: Path, text: str, proc: subprocess.Popen, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while text not in path.read_text(errors="replace"):
        assert proc.poll() is None, path.read_text(errors="replace")
        assert time.monotonic() < deadline, path.read_text(errors="replace")
        time.sleep(0.1)


def test_ctrl_c_during_planning_exits_cleanly_with_partial_report(tmp_path):
    out_dir, err_path = tmp_path / "run", tmp_path / "stderr.txt"
    with open(err_path, "w") as err, open(tmp_path / "stdout.txt", "w") as out:
        proc = subprocess.Popen([sys.executable, "-m", "namo_bt.cli.main", "run", SLOW_SCENE, "--out",
                                 str(out_dir), "--no-pictures"], stdout=out, stderr=err, text=True)
    try:
        _wait_for(err_path, "node DecideDetourOrInteract", proc, 180)   # the status line names the node
        time.sleep(1.0)                                                 # the search is well under way
        _, cpu_at_signal = _state_and_cpu(proc.pid)
        proc.send_signal(signal.SIGINT)
        deadline = time.monotonic() + 120
        while _state_and_cpu(proc.pid)[0] != "Z":                      # exited, not yet reaped
            assert time.monotonic() < deadline, "no exit after Ctrl-C"
            time.sleep(0.05)
        _, cpu_at_exit = _state_and_cpu(proc.pid)
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait()
    err = err_path.read_text()
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    # halting the tree, writing the report and exiting: a second or so, not the rest of the planning
    assert cpu_at_exit - cpu_at_signal < 3.0, err
    report = json.loads((out_dir / "report.json").read_text())
    assert report["status"] == "PREEMPTED" and report["success"] is False
    assert "SIGINT" in report["reason"]
    assert report["plans"] == 0                   # stopped inside the first decision
    assert wait_gone(report["settings"]["backend_pid"], 5.0)
