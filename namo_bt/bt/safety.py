"""Safety guard around every behaviour of a loaded tree.

An exception raised while a node ticks (``initialise``/``update``/a composite's own logic) becomes
FAILURE of that node, tagged with its path, logged, recorded in :attr:`Guard.faults` and written to
the ``last_error`` blackboard key; running children of a failed composite are halted first. An
exception in ``terminate`` (e.g. while halting) is logged and swallowed so halting always completes.
A required input port whose key is unset (:class:`~namo_bt.bt.ports.PortUnset`) makes the leaf fail with
that message (error code ``MISSING_INPUT``); it is a FAILURE, not a fault. When a leaf's tick ends, its
``error_code``/``error_msg`` ports are written (:mod:`namo_bt.bt.failure`). The guard also records leaf
activations (a tick that finds the leaf not RUNNING), which tests use to assert the exact sequence of
leaves visited.

How: every registered implementation builds its behaviour from the guarded subclass of its class,
:func:`guarded` (``add_leaf_impl`` does it for a leaf class; factories call it): the :class:`Guarded`
mixin comes first in the method resolution order, so its ``tick``/``terminate``/``setup`` wrap the
class's own through ``super()``. The loader only hands each behaviour its :class:`GuardState` (guard,
path, ports) and refuses a behaviour that is not guarded. No method is replaced on an instance.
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
from namo_bt.bt.failure import ErrorCode, write_error_ports
from namo_bt.bt.ports import PortBinding, PortUnset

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

    def protect(self, node: py_trees.behaviour.Behaviour, path: str, is_leaf: bool,
                ports: PortBinding | None = None) -> None:
        """Put ``node`` (an instance of a :func:`guarded` class) under this guard."""
        if not isinstance(node, Guarded):
            raise TypeError(f"{path}: {type(node).__name__} is not guarded: build it from "
                            f"namo_bt.bt.safety.guarded({type(node).__name__}) (Registry.add_leaf_impl does)")
        node.guard_state = GuardState(self, path, is_leaf, ports)


@dataclass
class GuardState:
    """What a guarded behaviour needs: its guard, node path, whether it is a leaf, its port binding."""

    guard: Guard
    path: str
    is_leaf: bool
    ports: PortBinding | None = None


class Guarded(py_trees.behaviour.Behaviour):
    """Mixin (first in the MRO of a guarded class) wrapping the class's tick, terminate and setup."""

    guard_state: GuardState | None = None      # set by the loader (Guard.protect); None: unguarded use
    error_code: ErrorCode = ErrorCode.FAILED

    def tick(self) -> Iterator[py_trees.behaviour.Behaviour]:
        state = self.guard_state
        if state is None:                               # built outside a loaded tree: no guard
            yield from super().tick()
            return
        if self.status != Status.RUNNING:
            self.error_code = ErrorCode.FAILED          # the default until this activation says otherwise
            if state.is_leaf:
                state.guard.activations.append(self.name)
                state.guard.activation_paths.append(state.path)
        try:
            for node in super().tick():
                if node is self and state.is_leaf:
                    write_error_ports(self, state.ports)
                yield node
        except PortUnset as exc:
            LOG.warning("%s", exc)          # names the node path, port and key
            yield self._fail(state, str(exc), ErrorCode.MISSING_INPUT)
        except Exception as exc:  # noqa: BLE001 - the point of the guard
            fault = state.guard.record(state.path, "tick", exc)
            yield self._fail(state, str(fault), ErrorCode.EXCEPTION)

    def _fail(self, state: GuardState, message: str, code: ErrorCode) -> Guarded:
        """Halt running children, then end this node's tick in FAILURE with ``message``."""
        for child in self.children:
            if child.status == Status.RUNNING:
                child.stop(Status.INVALID)
        self.stop(Status.FAILURE)
        self.feedback_message = message
        self.error_code = code
        self.status = Status.FAILURE
        if state.is_leaf:
            write_error_ports(self, state.ports)
        return self

    def terminate(self, new_status: Status) -> None:
        try:
            super().terminate(new_status)
        except Exception as exc:  # noqa: BLE001
            if self.guard_state is None:
                raise
            self.guard_state.guard.record(self.guard_state.path, "terminate", exc)

    def setup(self, **kwargs: Any) -> None:
        try:
            super().setup(**kwargs)
        except Exception as exc:
            if self.guard_state is None:
                raise
            path = self.guard_state.path
            self.guard_state.guard.record(path, "setup", exc)
            raise SetupFailed(f"{path}: setup failed: {type(exc).__name__}: {exc}") from exc


_GUARDED: dict[type, type] = {}


def guarded(cls: type) -> type:
    """The subclass of behaviour class ``cls`` with :class:`Guarded` first in its MRO (made once per class).

    Build tree behaviours from it: ``guarded(Sequence)(name, memory=True, children=...)``.
    """
    if cls.__dict__.get("_guard_of") is not None:
        return cls
    if cls not in _GUARDED:
        _GUARDED[cls] = type(f"Guarded{cls.__name__}", (Guarded, cls),
                             {"__module__": cls.__module__, "__doc__": cls.__doc__, "_guard_of": cls})
    return _GUARDED[cls]
