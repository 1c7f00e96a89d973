"""The backend side of one mission: start or connect, watch liveliness, stop, observe once more.

:class:`BackendSession` spawns the embedded PyBullet backend on a free loopback port (or connects to
``ENDPOINT``), checks that it serves the scene's boxes, watches its liveliness (a backend that misses its
lease may come back within a grace period; one whose process is gone stops the mission), and on stop
commands zero velocity, keeps the backend's log and shuts the child down. :class:`~namo_bt.dry_run.DryRunSession`
offers the same interface without any backend.
"""

from __future__ import annotations

import logging
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from namo_bt.errors import UserError
from namo_bt.scene import Scene

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class BackendOptions:
    """How to reach the backend (the `namo-bt run` options that concern it)."""

    connect: str | None = None
    realtime: bool = False
    physics: str = "default"
    seed: int = 0
    robot: str = "namo"
    connect_timeout_s: float = 5.0
    grace_s: float = 5.0
    ros2: str | None = None          # a ROS 2 robot file (or "" for the default robot) over rmw_zenoh


class BackendSession:
    """A spawned or connected backend and the link the skills drive it through."""

    def __init__(self, options: BackendOptions, preempt: Callable[[str], None], say: Callable[[str], None]):
        self.options = options
        self.preempt = preempt
        self.say = say
        self.backend: Any = None            # BackendProcess when spawned
        self.client: Any = None
        self.link: Any = None
        self.lost_id = "the backend"
        self.robot_stopped: bool | None = None

    @property
    def session(self) -> Any:
        """The Zenoh session the tree snapshots are published on: the backend's, but not a ROS 2 robot's
        (our own keys do not belong on its network, and there they starved the link's own traffic; a
        viewer of a ROS 2 mission follows it through `run --view`'s own loopback session)."""
        if self.client is None or self.options.ros2 is not None:
            return None
        return self.client.session

    @property
    def pid(self) -> int | None:
        return self.backend.pid if self.backend is not None else None

    def start(self, scene: Scene, workdir: Path | None = None) -> None:
        """Spawn (its scene file and log in ``workdir``) or connect, then check the scene's boxes."""
        from namo_bt.skills.link import BackendLink
        from namo_bt.transport.client import BackendClient, BackendError
        from namo_bt.transport.spawn import spawn_backend

        o = self.options
        if o.ros2 is not None:   # a ROS 2 robot over rmw_zenoh (or a simulator started as one)
            from namo_bt.transport.ros2.launch import start_ros2_backend

            self.backend, self.client, info = start_ros2_backend(o.ros2, o.connect, scene, o.seed, o.robot)
        elif o.connect:
            self.client = BackendClient.connect(o.connect, o.robot)
            info = self.client.require_backend(timeout=o.connect_timeout_s)
            if info.kind == "sim":
                info = self.client.load_scene(scene, seed=o.seed)
        else:
            self.say(f"starting the PyBullet backend ({'real time' if o.realtime else 'lock-step'})")
            extra = ("--physics", o.physics) if o.physics != "default" else ()
            self.backend = spawn_backend(scene, realtime=o.realtime, seed=o.seed, robot=o.robot, extra_args=extra,
                                         workdir=workdir)
            self.client = self.backend.client()
            info = self.client.require_backend(timeout=10.0)
        missing = [b.id for b in scene.movable if b.id not in info.objects]
        if missing:
            raise BackendError(f"the backend's scene '{info.scene}' lacks the box(es) {', '.join(missing)} "
                               f"of {scene.name}")
        self.link = BackendLink(self.client, scene, info=info)
        self.link.sense()
        self.client.on_liveliness(self._on_liveliness)

    def _on_liveliness(self, up: bool, backend_id: str) -> None:
        if not up and not self.client.alive:
            self.lost_id = backend_id
            if self.backend is not None and not self.backend.running():
                self.preempt(f"backend lost: {backend_id} exited (killed or crashed?)")

    def liveliness_hook(self, stopping: Callable[[], bool]) -> Callable[[Any], None]:
        """Executive hook: after a tick without a backend, pause until it is back (a missed lease on a
        loaded machine), or stop the mission when it does not return within the grace period or its
        process is gone."""

        def check(executive: Any) -> None:
            if self.client.alive or stopping():
                return
            deadline = time.monotonic() + self.options.grace_s
            while time.monotonic() < deadline and not stopping():
                if self.backend is not None and not self.backend.running():
                    self.preempt(f"backend lost: {self.lost_id} exited (killed or crashed?)")
                    return
                if self.client.alive:
                    log.warning("backend %s is back after a missed liveliness lease", self.lost_id)
                    return
                time.sleep(0.05)
            self.preempt(f"backend lost: {self.lost_id} stopped answering for {self.options.grace_s:g} s")

        return check

    def final_observation(self) -> None:
        """Command the robot to stop, then observe once more (for the report)."""
        if self.link is None:
            return
        try:
            if self.client.alive:
                self.link.command_zero_velocity()
                deadline = time.monotonic() + (0.0 if self.link.lockstep else 1.0)
                while True:
                    self.link.sense()
                    state = self.client.latest_state()
                    self.robot_stopped = state is not None and max(abs(v) for v in state.tracks_cmd) < 1e-6
                    if self.robot_stopped or time.monotonic() >= deadline:
                        break
                    time.sleep(0.05)
        except UserError as exc:
            log.warning("final observation failed: %s", exc)

    def stop(self, out_dir: Path | None) -> None:
        """Zero velocity, keep the backend's log in ``out_dir``, close the client, stop the child."""
        if self.client is not None:
            try:
                if self.client.alive:
                    self.link.command_zero_velocity()
            except Exception as exc:  # noqa: BLE001 - shutting down: report, never raise
                log.warning("stop command failed: %s", exc)
        if self.backend is not None and out_dir is not None and self.backend.log_path.parent != out_dir:
            try:
                shutil.copyfile(self.backend.log_path, out_dir / "backend.log")
            except OSError:
                pass
        if self.client is not None:
            self.client.close()
            self.client = None
        if self.backend is not None:
            self.backend.stop()
