"""Cooperative cancellation of planning searches (like the ``cancel_checker`` Nav2 planners take).

Every search of the planning layer (Hybrid A*, OMPL, push search, relocation, the NAMO sequencer and the
dependency expansion) accepts an optional ``cancel`` callable returning True once the caller wants it to
stop. The searches poll it cheaply (every few expansions, see the ``*_CHECK_EVERY`` constants) and then
raise :class:`PlanningCancelled`, which unwinds the whole planning call: nothing half-done is returned or
cached. A caller that halts a planning call (a behaviour-tree leaf's ``terminate``) sets the flag and
drops the call; the worker thread is free again within a few milliseconds of CPU.

:class:`PlanningCancelled` derives from ``BaseException`` (as ``asyncio.CancelledError`` does) so that the
``except Exception`` guards around reasoners and sub-planners, which turn a failure into "no answer",
never swallow a cancellation.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

#: ``cancel()`` -> True when the caller wants the search to stop.
CancelChecker = Callable[[], bool]


class PlanningCancelled(BaseException):
    """A planning search stopped because its ``cancel`` checker returned True."""


def check_cancel(cancel: CancelChecker | None, where: str = "planning") -> None:
    """Raise :class:`PlanningCancelled` when ``cancel`` says so (a no-op without a checker)."""
    if cancel is not None and cancel():
        raise PlanningCancelled(f"{where} cancelled")


class CancelFlag:
    """A thread-safe flag whose :meth:`is_set` is the ``cancel`` checker of one planning call."""

    def __init__(self) -> None:
        self._event = threading.Event()

    def set(self) -> None:
        """Ask the search to stop (idempotent, callable from any thread)."""
        self._event.set()

    def is_set(self) -> bool:
        return self._event.is_set()

    __call__ = is_set
