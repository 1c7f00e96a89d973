"""Shared helpers of the mission tests: test scenes, a `namo-bt run` subprocess, process checks."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

DATA = Path(__file__).parent / "data"
TINY = DATA / "mission_tiny.yaml"
HEAVY = DATA / "mission_tiny_heavy.yaml"
TAGS = DATA / "mission_tiny_tags.yaml"


def namo_bt(*args: str, **popen_kw) -> subprocess.Popen:
    """Start `namo-bt ARGS` in a child process (stdout and stderr piped, text)."""
    return subprocess.Popen([sys.executable, "-m", "namo_bt.cli.main", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **popen_kw)


def process_gone(pid: int) -> bool:
    """True when ``pid`` does not exist any more (or is a zombie nobody reaped yet)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return True
    return state == "Z"


def wait_gone(pid: int, timeout: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if process_gone(pid):
            return True
        time.sleep(0.1)
    return process_gone(pid)
