"""The ticking loop: setup with injected services, tick at a period, preemption and shutdown.

``Executive(tree, robot=..., planning=...)`` injects the robot interface, planning service, leaf
script and clock into every behaviour's ``setup``; ``run()`` ticks until the root finishes, a tick
budget or time limit is reached, or :meth:`Executive.preempt` is called (thread-safe; Ctrl-C too).
Preemption and shutdown halt the tree (``stop(INVALID)``), so running skills cancel their goals and
command zero velocity. Exceptions in behaviours are turned into FAILURE by the safety guard; the
loop itself never dies from one.

The tree is ticked as a py_trees :class:`~py_trees.trees.BehaviourTree`: ``visitors`` (py_trees
:class:`~py_trees.visitors.VisitorBase`) see every node as its tick yields it, in the tick (e.g. the
failure reasons of the run report, :class:`namo_bt.bt.failure.FailureVisitor`); ``hooks`` run after each
tick with the executive (a broken one is removed and recorded as a fault, never fatal).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import py_trees
from py_trees.common import Status

from namo_bt.bt.failure import failure_reason
from namo_bt.bt.loader import LoadedTree
from namo_bt.bt.ports import reregister_client
from namo_bt.bt.safety import Fault, SetupFailed
from namo_bt.errors import UserError

Hook = Callable[["Executive"], None]


class ExecutiveError(UserError):
    """The tree could not be set up (the message names the node path)."""


@dataclass
class Outcome:
    """How a run ended: SUCCESS, FAILURE, PREEMPTED or LIMIT (tick/time budget spent)."""

    status: str
    ticks: int
    reason: str = ""
    faults: list[Fault] = field(default_factory=list)

    @property
    def success(self) -> bool:
        return self.status == "SUCCESS"


class Executive:
    """Runs one loaded tree."""

    def __init__(
        self,
        tree: LoadedTree,
        *,
        robot: Any = None,
        planning: Any = None,
        script: Any = None,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
        period_s: float = 0.05,
        blackboard: dict[str, Any] | None = None,
        hooks: list[Hook] | None = None,
        visitors: list[py_trees.visitors.VisitorBase] | None = None,
        clear_blackboard: bool = True,
        **services: Any,
    ):
        self.tree = tree
        self.clock, self.sleep, self.period_s = clock, sleep, period_s
        self.hooks: list[Hook] = list(hooks or [])
        self.behaviour_tree = py_trees.trees.BehaviourTree(tree.root)
        for visitor in visitors or []:
            self.behaviour_tree.add_visitor(visitor)
        self.services = dict(services, robot=robot, planning=planning, script=script, clock=clock)
        self.ticks = 0
        self.status = Status.INVALID
        self._preempt = threading.Event()
        self._preempt_reason = ""
        if clear_blackboard:
            py_trees.blackboard.Blackboard.clear()
            for node in tree.root.iterate():          # the tree's port clients stay visible to py_trees
                for client in node.blackboards:
                    reregister_client(client)
        for key, value in (blackboard or {}).items():
            py_trees.blackboard.Blackboard.set(key, value)
        self._setup_done = False

    @property
    def root(self) -> py_trees.behaviour.Behaviour:
        return self.tree.root

    # --- reading the blackboard from outside the tree (hooks, reports, debug views) -------------------
    @staticmethod
    def blackboard_value(key: str, default: Any = None) -> Any:
        """The value of blackboard ``key`` (no leading '/'), ``default`` when unset: the one way code
        outside the tree's leaves reads it (leaves use their ports)."""
        return py_trees.blackboard.Blackboard.storage.get("/" + key.lstrip("/"), default)

    @staticmethod
    def blackboard_copy() -> dict[str, Any]:
        """A shallow copy of the whole blackboard, keys without the leading '/' (safe to read from another
        thread while the tree ticks: the copy is made in one C-level call)."""
        return {k.lstrip("/"): v for k, v in dict(py_trees.blackboard.Blackboard.storage).items()}

    def add_visitor(self, visitor: py_trees.visitors.VisitorBase) -> None:
        """Run ``visitor`` on every node ticked from the next tick on."""
        self.behaviour_tree.add_visitor(visitor)

    @property
    def faults(self) -> list[Fault]:
        return self.tree.guard.faults

    def setup(self) -> None:
        """Call every behaviour's setup with the injected services (raises ExecutiveError)."""
        try:
            for node in self.root.iterate():
                node.setup(**self.services)
        except SetupFailed as exc:
            raise ExecutiveError(str(exc)) from None
        self._setup_done = True

    def tick(self) -> Status:
        """One tick of the whole tree, then the hooks."""
        if not self._setup_done:
            self.setup()
        try:
            self.behaviour_tree.tick()
            self.status = self.root.status
        except Exception as exc:  # noqa: BLE001 - the guard should have caught it; never die
            self.tree.guard.record(self.tree.main_tree, "tick", exc)
            self.halt()
            self.status = Status.FAILURE
        self.ticks += 1
        for hook in self.hooks:
            try:
                hook(self)
            except Exception as exc:  # noqa: BLE001 - a broken viewer must not stop the robot
                self.tree.guard.record("<hook>", "tick", exc)
                self.hooks.remove(hook)
        return self.status

    def preempt(self, reason: str = "preempted") -> None:
        """Ask the run loop to halt the tree before its next tick (callable from any thread)."""
        self._preempt_reason = reason
        self._preempt.set()

    def halt(self) -> None:
        """Stop every running behaviour now (skills cancel goals, command zero velocity)."""
        if self.root.status != Status.INVALID:
            self.root.stop(Status.INVALID)

    def run(self, max_ticks: int | None = None, timeout_s: float | None = None) -> Outcome:
        """Tick until the root finishes, a budget is spent or a preemption arrives."""
        start = self.clock()
        try:
            while True:
                if self._preempt.is_set():
                    self.halt()
                    return Outcome("PREEMPTED", self.ticks, self._preempt_reason, list(self.faults))
                status = self.tick()
                if status in (Status.SUCCESS, Status.FAILURE):
                    reason = "" if status == Status.SUCCESS else self._failure_reason()
                    return Outcome(status.value, self.ticks, reason, list(self.faults))
                if max_ticks is not None and self.ticks >= max_ticks:
                    self.halt()
                    return Outcome("LIMIT", self.ticks, f"tick budget {max_ticks} spent", list(self.faults))
                if timeout_s is not None and self.clock() - start >= timeout_s:
                    self.halt()
                    return Outcome("LIMIT", self.ticks, f"time limit {timeout_s:g} s reached", list(self.faults))
                if self.period_s > 0:
                    self.sleep(self.period_s)
        except KeyboardInterrupt:
            self.halt()
            return Outcome("PREEMPTED", self.ticks, "interrupted", list(self.faults))

    def _failure_reason(self) -> str:
        """The deepest failed node's reason (its ``error_msg`` port where bound, else its feedback), or the
        root's feedback."""
        for info in reversed(self.tree.nodes):
            b = info.behaviour
            if b.status == Status.FAILURE and b.feedback_message:
                return f"{info.path}: {failure_reason(b)}"
        return self.root.feedback_message or "mission failed"

    def shutdown(self) -> None:
        """Halt and call every behaviour's shutdown()."""
        self.halt()
        for node in self.root.iterate():
            try:
                node.shutdown()
            except Exception as exc:  # noqa: BLE001
                self.tree.guard.record(node.name, "shutdown", exc)

    def __enter__(self) -> Executive:
        return self

    def __exit__(self, *exc: object) -> None:
        self.shutdown()

