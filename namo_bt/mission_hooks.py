"""Executive hooks of a mission: its clock, the status line, and the recorder of trajectory and switches."""

from __future__ import annotations

import signal
import sys
import threading
import time
from collections.abc import Callable
from typing import IO, Any

import py_trees
from py_trees.common import Status

from namo_bt.bt import keys as K
from namo_bt.bt.failure import FailureVisitor, LeafError
from namo_bt.bt.registry import ACTION
from namo_bt.world_source import Trajectory


class MissionClock:
    """Mission time: backend time while the backend advances, wall time while it does not.

    The tree's timeouts and the replan rate limit use it. In lock-step the world only moves while a skill
    steps it, and planning pauses it — then wall time keeps the clock (and rate limits) going.
    """

    def __init__(self, backend_time: Callable[[], float | None]):
        self.backend_time = backend_time
        self.t = 0.0
        self._wall = time.monotonic()
        self._sim: float | None = None
        self._lock = threading.Lock()

    def __call__(self) -> float:
        with self._lock:
            wall, sim = time.monotonic(), self.backend_time()
            if sim is not None and self._sim is not None and sim > self._sim:
                self.t += sim - self._sim
            else:
                self.t += wall - self._wall
            self._wall, self._sim = wall, sim if sim is not None else self._sim
            return self.t


class ProgressLine:
    """Executive hook: one status line on stderr (current node, phase, obstacle, sim time, replans)."""

    def __init__(self, mission: Any, stream: IO[str] | None = None, interval_s: float = 0.25):
        self.mission = mission
        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.interval_s = interval_s if self.tty else 5.0
        self._last_print = 0.0
        self._last_node = ""
        self.width = 0

    def text(self, executive: Any) -> tuple[str, str]:
        running = [n for n in executive.tree.nodes if n.behaviour.status == Status.RUNNING]
        leaves = [n for n in running if not n.behaviour.children]
        node = leaves[-1] if leaves else None
        if node is None:           # nothing but composites running: e.g. the replan guard waiting
            node = running[-1] if running else None
        name = node.name if node else executive.tree.root.status.value
        phase = (node.behaviour.feedback_message or "")[:60] if node else ""
        value = executive.blackboard_value
        parts = [f"t={self.mission.sim_time():6.1f}s", f"node {name}"]
        if phase:
            parts.append(phase)
        rel, rels = value(K.RELOCATION), value(K.RELOCATIONS) or []
        if rel is not None and node is not None and node.node_id not in ("Navigate", "ObserveWorld") \
                and node.category == "skill":
            idx = value(K.RELOCATION_INDEX) or 0
            parts.append(f"pushing {rel.obstacle} ({idx + 1}/{max(len(rels), 1)})")
        replans = value(K.REPLANS) or 0
        if replans:
            parts.append(f"replans {replans}")
        return name, " | ".join(parts)

    def __call__(self, executive: Any) -> None:
        now = time.monotonic()
        name, line = self.text(executive)
        if name == self._last_node and now - self._last_print < self.interval_s:
            return
        self._last_node, self._last_print = name, now
        if self.tty:
            pad = max(0, self.width - len(line))
            self.stream.write("\r[run] " + line + " " * pad)
            self.width = len(line)
        else:
            self.stream.write("[run] " + line + "\n")
        self.stream.flush()

    def finish(self) -> None:
        if self.tty and self.width:
            self.stream.write("\n")
            self.stream.flush()


class Recorder:
    """Executive hook: the trajectory and the contact switches of the skills' pushing contexts; its
    :meth:`visitor` collects every action leaf's error, read from its error ports, in the tick (``errors``;
    the skill leaves' ones also as ``"<leaf>: <reason>"`` in ``skill_failures``)."""

    def __init__(self, link: Any):
        self.link = link
        self.trajectory = Trajectory()
        self._switches: dict[int, int] = {}
        self.skill_failures: list[str] = []
        self.errors: list[LeafError] = []
        self._skills: set[int] = set()        # ids of the skill leaves (names need not be unique)
        self._blackboard = py_trees.blackboard.Client(name="Recorder")
        self._blackboard.register_key(K.PUSH_CONTEXT, access=py_trees.common.Access.READ)

    def __call__(self, executive: Any = None) -> None:
        self.trajectory.record(self.link.last)
        if executive is None:      # the first pose, before the tree's blackboard exists: a push context
            return                 # still there would be an earlier mission's (missions run in one process)
        ctx = self._blackboard.get(K.PUSH_CONTEXT) if self._blackboard.exists(K.PUSH_CONTEXT) else None
        task = getattr(ctx, "task", None)
        if task is not None:
            self._switches[id(task)] = max(self._switches.get(id(task), 0), int(getattr(task, "switches", 0)))

    def visitor(self, tree: Any) -> FailureVisitor:
        """A py_trees visitor keeping the error of every action leaf that fails (it runs as the leaf's tick
        yields, so it sees the FAILURE before the replan guard resets the branch)."""
        leaves = [info for info in tree.nodes   # skills, and the planning actions (not the strategy checks)
                  if info.category == "skill" or (info.category == "decision" and info.kind == ACTION)]
        self._skills = {id(info.behaviour) for info in leaves if info.category == "skill"}
        return FailureVisitor([info.behaviour for info in leaves], on_failure=self._failed)

    def _failed(self, error: LeafError, behaviour: py_trees.behaviour.Behaviour) -> None:
        self.errors.append(error)
        if id(behaviour) in self._skills:
            self.skill_failures.append(str(error))

    @property
    def contact_switches(self) -> int:
        return sum(self._switches.values())


class WallTimeLimit:
    """Executive hook: stop the mission after ``limit`` seconds of wall-clock time (``--timeout``)."""

    def __init__(self, limit: float, preempt: Callable[..., None]):
        from namo_bt.mission_report import StopKind

        self.limit, self.preempt, self.kind = limit, preempt, StopKind.TIME_LIMIT
        self.start = time.monotonic()

    def __call__(self, executive: Any) -> None:
        if time.monotonic() - self.start >= self.limit:
            self.preempt(f"time limit {self.limit:g} s reached", self.kind)


class SimTimeLimit:
    """Executive hook: stop the mission after ``limit`` seconds of backend time (``--sim-timeout``)."""

    def __init__(self, limit: float, sim_time: Callable[[], float], start: float, preempt: Callable[..., None]):
        from namo_bt.mission_report import StopKind

        self.limit, self.sim_time, self.start, self.preempt = limit, sim_time, start, preempt
        self.kind = StopKind.TIME_LIMIT

    def __call__(self, executive: Any) -> None:
        if self.sim_time() - self.start >= self.limit:
            self.preempt(f"time limit {self.limit:g} s of simulated time reached", self.kind)


class LockstepSleep:
    """The executive's sleep in lock-step: tick as fast as the backend steps; idle a little while nothing
    steps it (planning)."""

    def __init__(self, link: Any):
        self.link = link
        self.slept_on: Any = None

    def __call__(self, _dt: float) -> None:
        last = self.link.last
        if last is self.slept_on:
            time.sleep(0.01)
        self.slept_on = last


class DryRunSleep:
    """The executive's sleep in a dry run: the world's clock moves one period per tick while a skill acts;
    while only planning runs, the world waits (as in lock-step) and the executive idles."""

    def __init__(self, world: Any, tree: Any):
        self.world, self.tree = world, tree

    def __call__(self, dt: float) -> None:
        if any(n.category == "skill" and n.behaviour.status == Status.RUNNING for n in self.tree.nodes):
            self.world.advance(dt)
        else:
            time.sleep(0.01)


def install_signal_handlers(handler: Callable[[int, Any], None]) -> dict[int, Any]:
    """``handler`` for SIGINT and SIGTERM; returns the previous handlers (for :func:`restore_signal_handlers`)."""
    return {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}


def restore_signal_handlers(previous: dict[int, Any]) -> None:
    for sig, handler in previous.items():
        signal.signal(sig, handler)
