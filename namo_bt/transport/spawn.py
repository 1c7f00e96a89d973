"""Start a simulator backend (`namo-bt sim`) as a child process on a free loopback port.

Used by tests and by `namo-bt run`. The child is stopped when the context exits or ``stop()`` is called,
and it stops by itself when its parent process dies (``PARENT_PID_ENV``: the backend polls its parent
id), so no backend is ever orphaned; then it also removes the temporary scene file and log it was given
(``ORPHAN_REMOVES_ENV``), which a parent killed by SIGKILL leaves behind.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import yaml

from namo_bt.transport.client import BackendClient, BackendError

#: Environment variable naming the process id whose death makes `namo-bt sim` exit.
PARENT_PID_ENV = "NAMO_BT_PARENT_PID"
#: Environment variable listing (``os.pathsep``-separated) the temporary files that `namo-bt sim` removes
#: when it stops because that parent died: a parent killed by SIGKILL cannot remove them itself.
ORPHAN_REMOVES_ENV = "NAMO_BT_ORPHAN_REMOVES"


def free_port() -> int:
    """A TCP port on 127.0.0.1 that is free right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class BackendProcess:
    """A running backend child process; use as a context manager or call :meth:`stop`."""

    def __init__(self, proc: subprocess.Popen, endpoint: str, robot: str, log_path: Path,
                 scene_file: Path | None, keep_files: bool = False):
        self.proc = proc
        self.endpoint = endpoint
        self.robot = robot
        self.log_path = log_path
        self._scene_file = scene_file
        self.keep_files = keep_files          # files in the caller's work directory stay after stop()

    @property
    def pid(self) -> int:
        return self.proc.pid

    def running(self) -> bool:
        return self.proc.poll() is None

    def client(self) -> BackendClient:
        """A new client connected to this backend (the caller closes it)."""
        return BackendClient.connect(self.endpoint, self.robot)

    def log_tail(self, lines: int = 20) -> str:
        try:
            return "\n".join(self.log_path.read_text(errors="replace").splitlines()[-lines:])
        except OSError:
            return ""

    def kill(self) -> None:
        """SIGKILL the backend (fault injection)."""
        if self.running():
            self.proc.kill()
            self.proc.wait(5)

    def stop(self, timeout: float = 5.0) -> int | None:
        """SIGTERM, wait up to ``timeout``, then SIGKILL; returns the exit code."""
        if self.running():
            self.proc.terminate()
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
        for path in (self._scene_file, self.log_path):
            if path is not None and not self.keep_files:
                try:
                    path.unlink()
                except OSError:
                    pass
        return self.proc.returncode

    def __enter__(self) -> BackendProcess:
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


def spawn_backend(scene: Any, *, realtime: bool = False, seed: int = 0, robot: str = "namo",
                  port: int | None = None, timeout: float = 30.0, extra_args: tuple[str, ...] = (),
                  wait: bool = True, workdir: Path | None = None) -> BackendProcess:
    """Start `namo-bt sim` for ``scene`` (name, path, ``Scene`` or scene dict) and wait for its liveliness.

    The scene file it is given and its log go to ``workdir`` (``backend_scene.yaml``, ``backend.log``,
    kept there, so even a killed run leaves nothing elsewhere), or to temporary files removed on stop.

    Raises :class:`BackendError` (with the tail of the backend's log) if it exits or does not come up
    within ``timeout`` seconds.
    """
    from namo_bt.scene import Scene

    scene_file: Path | None = None
    if isinstance(scene, (Scene, dict)):
        data = scene.to_dict() if isinstance(scene, Scene) else scene
        if workdir is not None:
            name = str(Path(workdir) / "backend_scene.yaml")
            fd = os.open(name, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        else:
            fd, name = tempfile.mkstemp(prefix="namo_scene_", suffix=".yaml")
        with os.fdopen(fd, "w") as fh:
            yaml.safe_dump(data, fh, sort_keys=False)
        scene_file = Path(name)
        scene_arg = name
    else:
        scene_arg = str(scene)
    endpoint = f"tcp/127.0.0.1:{port or free_port()}"
    if workdir is not None:
        log_name = str(Path(workdir) / "backend.log")
        fd = os.open(log_name, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    else:
        fd, log_name = tempfile.mkstemp(prefix="namo_backend_", suffix=".log")
    cmd = [sys.executable, "-m", "namo_bt.cli.main", "sim", scene_arg, "--listen", endpoint, "--robot", robot,
           "--seed", str(seed), *(["--realtime"] if realtime else []), *extra_args]
    env = {**os.environ, PARENT_PID_ENV: str(os.getpid())}
    env.pop(ORPHAN_REMOVES_ENV, None)
    if workdir is None:     # temporary files: removed by stop(), or by the backend if this process is killed
        env[ORPHAN_REMOVES_ENV] = os.pathsep.join(str(f) for f in (scene_file, log_name) if f is not None)
    with os.fdopen(fd, "w") as log_fh:
        proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=log_fh, stderr=subprocess.STDOUT, env=env)
    backend = BackendProcess(proc, endpoint, robot, Path(log_name), scene_file, keep_files=workdir is not None)
    if not wait:
        return backend
    try:
        _wait_up(backend, timeout)
    except BaseException:
        tail = backend.log_tail()
        backend.stop()
        raise BackendError(f"backend for '{scene_arg}' did not come up on {endpoint}: {tail or 'no output'}") \
            from None
    return backend


def _wait_up(backend: BackendProcess, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    with backend.client() as probe:
        while time.monotonic() < deadline:
            if not backend.running():
                raise BackendError("backend exited")
            if probe.wait_for_backend(timeout=min(0.5, max(0.01, deadline - time.monotonic()))):
                return
        raise BackendError("timed out")
