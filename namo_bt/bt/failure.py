"""Why a leaf failed, as output ports: ``error_code`` and ``error_msg`` (as Nav2's BT action nodes have).

Every action leaf type declares both ports (:data:`ERROR_PORTS`), unbound unless a tree names a key
(``error_msg="{push_error}"``), like BT.CPP output ports. A leaf that fails sets its ``feedback_message``
(the reason) and, where it knows better than :attr:`ErrorCode.FAILED`, its ``error_code`` attribute; the
safety guard of the loaded tree (:mod:`namo_bt.bt.safety`) writes both ports when the leaf's tick ends in
FAILURE and clears them (``NONE``, "") when it succeeds. The run report reads the failures with a
py_trees visitor (:class:`FailureVisitor`) during the tick, before a replan guard resets the branch: a
:class:`LeafError` per failed leaf, taken from its bound ``error_code``/``error_msg`` ports (the shipped
trees bind them, Nav2 style, to one key pair per stage: ``{plan_error_code}``, ``{push_error_msg}``, ...)
and from the leaf itself where a tree leaves them unbound.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from enum import IntEnum
from typing import Any

import py_trees
from py_trees.common import Status

from namo_bt.bt.ports import PortBinding, out_port


class ErrorCode(IntEnum):
    """Failure classes a leaf reports in ``error_code`` (0: no error)."""

    NONE = 0
    FAILED = 1            # the leaf failed; ``error_msg`` says why
    EXCEPTION = 2         # the leaf raised; the safety guard made it fail (a fault)
    MISSING_INPUT = 3     # a required input port's blackboard key was unset
    BACKEND = 4           # the robot backend failed (lost, not answering, stale)
    PLANNING = 5          # the planning stage found nothing (PlanningFailed)
    WORLD_DEVIATED = 6    # the observed world left what the plan expects


ERROR_PORTS = (
    out_port("error_code", "int", None, "why the leaf failed (namo_bt.bt.failure.ErrorCode; 0 on success)"),
    out_port("error_msg", "str", None, "the failure reason ('' on success)"),
)


def write_error_ports(behaviour: py_trees.behaviour.Behaviour, ports: PortBinding | None) -> None:
    """Write ``error_code``/``error_msg`` of a leaf whose tick just ended (no-op while RUNNING or unbound)."""
    if ports is None or behaviour.status == Status.RUNNING:
        return
    if behaviour.status == Status.FAILURE:
        code = int(getattr(behaviour, "error_code", ErrorCode.FAILED) or ErrorCode.FAILED)
        ports.set_if_bound("error_code", code)
        ports.set_if_bound("error_msg", behaviour.feedback_message or "failed")
    elif behaviour.status == Status.SUCCESS:
        ports.set_if_bound("error_code", int(ErrorCode.NONE))
        ports.set_if_bound("error_msg", "")


@dataclass(frozen=True)
class LeafError:
    """One leaf's failure as its error ports say it (``ports``: read from bound ports, else from the leaf)."""

    node: str
    code: ErrorCode
    message: str
    ports: bool = False

    def __str__(self) -> str:
        return f"{self.node}: {self.message}"

    def to_json(self) -> dict[str, Any]:
        return {"node": self.node, "error_code": self.code.name, "error_msg": self.message,
                "from_ports": self.ports}


def _code(value: Any) -> ErrorCode:
    try:
        return ErrorCode(int(value))
    except (TypeError, ValueError):
        return ErrorCode.FAILED


def _binding(behaviour: py_trees.behaviour.Behaviour) -> PortBinding | None:
    """The leaf's port binding: the one its guard writes the error ports with, else its own ``ports``."""
    state = getattr(behaviour, "guard_state", None)
    ports = getattr(state, "ports", None) or getattr(behaviour, "ports", None)
    return ports if isinstance(ports, PortBinding) else None


def leaf_error(behaviour: py_trees.behaviour.Behaviour) -> LeafError:
    """A failed leaf's error: its ``error_msg`` / ``error_code`` ports where bound and written, else the
    feedback message and code the leaf holds."""
    ports = _binding(behaviour)
    msg = ports.get("error_msg", "") if ports is not None and ports.bound("error_msg") else ""
    code = ports.get("error_code", None) if ports is not None and ports.bound("error_code") else None
    own = getattr(behaviour, "error_code", ErrorCode.FAILED) or ErrorCode.FAILED
    return LeafError(behaviour.name, _code(code or own), str(msg or behaviour.feedback_message or "failed"),
                     bool(msg and code))


def failure_reason(behaviour: py_trees.behaviour.Behaviour) -> str:
    """A failed leaf's reason: its ``error_msg`` port when bound and written, else its feedback message."""
    return leaf_error(behaviour).message


class FailureVisitor(py_trees.visitors.VisitorBase):
    """Collects the :class:`LeafError` of every watched leaf seen FAILED during a tick.

    A visitor runs on each node right after its tick yields it (py_trees ``BehaviourTree.tick``), so it
    sees a leaf's FAILURE even when a parent (the replan guard) resets the branch later in the same tick.
    ``watch`` selects the leaves (e.g. every action leaf); ``on_failure`` also receives each error with
    the leaf that failed.
    ``failures`` keeps them as ``"<name>: <reason>"`` strings.
    """

    def __init__(self, watch: Iterable[py_trees.behaviour.Behaviour],
                 on_failure: Callable[[LeafError, py_trees.behaviour.Behaviour], Any] | None = None):
        super().__init__(full=False)
        self.watched = {id(b) for b in watch}
        self.errors: list[LeafError] = []
        self.on_failure = on_failure

    @property
    def failures(self) -> list[str]:
        return [str(e) for e in self.errors]

    def run(self, behaviour: py_trees.behaviour.Behaviour) -> None:
        if id(behaviour) in self.watched and behaviour.status == Status.FAILURE:
            error = leaf_error(behaviour)
            self.errors.append(error)
            if self.on_failure is not None:
                self.on_failure(error, behaviour)
