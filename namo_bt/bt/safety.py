"""Safety guard around every behaviour of a loaded tree.

An exception raised while a node ticks (``initialise``/``update``/a composite's own logic) becomes
FAILURE of that node, tagged with its path, logged, recorded in :attr:`Guard.faults` and written to
the ``last_error`` blackboard key; running children of a failed composite are halted first. An
exception in ``terminate`` (e.g. while halting) is logged and swallowed so halting always completes.
The guard also records leaf activations (a tick that finds the leaf not RUNNING), which tests use to
assert the exact sequence of leaves visited.
"""

from __future__ import annotations

import logging
import traceback
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import py_trees
from py_trees.common import Status

from namo_bt.bt import keys

LOG = logging.getLogger("namo_bt.bt")


@dataclass(frozen=True)
class Fault:
    """An exception caught in a behaviour."""

    path: str
    phase: str  # tick | terminate | setup
    error: str
    traceback: str

    def __str__(self) -> str:
        return f"{self.path}: {self.error}"


class SetupFailed(RuntimeError):
    """A behaviour's setup() raised; the message names the node path."""


@dataclass
class Guard:
    """Collects faults and leaf activations of one loaded tree."""

    faults: list[Fault] = field(default_factory=list)
    activations: list[str] = field(default_factory=list)  # leaf names in activation order
    activation_paths: list[str] = field(default_factory=list)

    def record(self, path: str, phase: str, exc: BaseException) -> Fault:
        fault = Fault(path, phase, f"{type(exc).__name__}: {exc}", traceback.format_exc())
        self.faults.append(fault)
        LOG.error("behaviour %s raised in %s: %s", path, phase, fault.error)
        try:
            py_trees.blackboard.Blackboard.set(keys.LAST_ERROR, str(fault))
        except Exception:  # noqa: BLE001 - never let reporting break the tick
            pass
        return fault

    def protect(self, node: py_trees.behaviour.Behaviour, path: str, is_leaf: bool) -> None:
        """Wrap ``node``'s tick, terminate and setup (instance attributes shadow the class methods)."""
        orig_tick, orig_terminate, orig_setup = node.tick, node.terminate, node.setup
        guard = self

        def tick() -> Iterator[py_trees.behaviour.Behaviour]:
            if is_leaf and node.status != Status.RUNNING:
                guard.activations.append(node.name)
                guard.activation_paths.append(path)
            try:
                yield from orig_tick()
            except Exception as exc:  # noqa: BLE001 - the point of the guard
                fault = guard.record(path, "tick", exc)
                for child in node.children:
                    if child.status == Status.RUNNING:
                        child.stop(Status.INVALID)
                node.stop(Status.FAILURE)
                node.feedback_message = str(fault)
                node.status = Status.FAILURE
                yield node

        def terminate(new_status: Status) -> None:
            try:
                orig_terminate(new_status)
            except Exception as exc:  # noqa: BLE001
                guard.record(path, "terminate", exc)

        def setup(**kwargs: Any) -> None:
            try:
                orig_setup(**kwargs)
            except Exception as exc:
                guard.record(path, "setup", exc)
                raise SetupFailed(f"{path}: setup failed: {type(exc).__name__}: {exc}") from exc

        node.tick = tick  # type: ignore[method-assign]
        node.terminate = terminate  # type: ignore[method-assign]
        node.setup = setup  # type: ignore[method-assign]
        node.iterator = node.tick()
