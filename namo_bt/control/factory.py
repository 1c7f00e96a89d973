"""Select a whole-body controller by name (``--controller learned|analytic`` in skills and benchmarks)."""

from __future__ import annotations

from typing import Any

from namo_bt.control.interface import WholeBodyController

CONTROLLERS = ("learned", "analytic")


def make_controller(name: str, **kwargs: Any) -> WholeBodyController:
    """A fresh controller: ``learned`` (GRU policy, kwargs: checkpoint, ik) or ``analytic`` (kwargs: params, ik)."""
    if name == "learned":
        from namo_bt.control.policy import LearnedController

        return LearnedController(**kwargs)
    if name == "analytic":
        from namo_bt.control.analytic import AnalyticWholeBodyController

        return AnalyticWholeBodyController(**kwargs)
    raise ValueError(f"unknown controller {name!r} (expected one of {', '.join(CONTROLLERS)})")
