"""TCP tracking statistics of any whole-body controller, recorded by wrapping it (benchmarks, evaluation).

:class:`TrackingRecorder` is itself a :class:`~namo_bt.control.interface.WholeBodyController`: it passes every
call to the wrapped controller unchanged and logs, per control step, the error between the TCP reference the
controller was given and the measured TCP. The error is split along the pushing direction (the pad direction a
skill sets with ``set_pad_direction``, else the base heading):

* ``normal``: signed error along the pushing direction. While pushing, the reference is deliberately pressed
  into the face (plus the skill's lag integral), so this part measures the commanded press, not tracking;
* ``cross``: the error across it (along the face and vertical): where the pad sits on the face relative to
  the commanded anchor, the part of the error the controller can actually remove;
* ``norm``: the full 3-D error.

The recorder always accepts ``set_pad_direction`` (so every controller's error is split along the same face
normal) but passes it on only to a wrapped controller that has the method, so wrapping changes nothing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from namo_bt.control.interface import ControlInput, ControlOutput, WholeBodyController


@dataclass
class TrackingStats:
    """Summary of one recording (metres); zeros when nothing was recorded."""

    steps: int = 0
    norm_median: float = 0.0
    norm_p95: float = 0.0
    cross_median: float = 0.0
    cross_p95: float = 0.0
    normal_median: float = 0.0

    def as_dict(self) -> dict[str, float]:
        return dict(self.__dict__)


@dataclass
class TrackingLog:
    """Per-step errors (m) of one recording."""

    norm: list[float] = field(default_factory=list)
    cross: list[float] = field(default_factory=list)
    normal: list[float] = field(default_factory=list)

    def summary(self) -> TrackingStats:
        if not self.norm:
            return TrackingStats()
        norm, cross, normal = (np.asarray(v, dtype=float) for v in (self.norm, self.cross, self.normal))
        return TrackingStats(steps=int(norm.size), norm_median=float(np.median(norm)),
                             norm_p95=float(np.percentile(norm, 95)), cross_median=float(np.median(cross)),
                             cross_p95=float(np.percentile(cross, 95)), normal_median=float(np.median(normal)))


def split_error(error: np.ndarray, direction: np.ndarray) -> tuple[float, float]:
    """(signed component along the horizontal unit ``direction``, magnitude of the rest) of a 3-D error."""
    d = np.array([direction[0], direction[1], 0.0], dtype=float)
    d /= max(float(np.linalg.norm(d)), 1e-12)
    along = float(error @ d)
    return along, float(np.linalg.norm(error - along * d))


class TrackingRecorder:
    """Wraps a controller and records its TCP tracking error at every :meth:`compute`."""

    def __init__(self, inner: WholeBodyController) -> None:
        self.inner = inner
        self.log = TrackingLog()
        self._direction: np.ndarray | None = None

    def __getattr__(self, name: str) -> Any:
        if name.startswith("_"):
            raise AttributeError(name)
        return getattr(self.inner, name)

    def set_pad_direction(self, direction_world: np.ndarray | None) -> None:
        """Remember the pushing direction (to split the error); passed on only to a controller that has
        ``set_pad_direction`` itself, so the wrapped controller behaves exactly as unwrapped."""
        self._direction = None if direction_world is None else np.asarray(direction_world, dtype=float).copy()
        inner_set = getattr(self.inner, "set_pad_direction", None)
        if callable(inner_set):
            inner_set(direction_world)

    def reset(self) -> None:
        self.inner.reset()

    def compute(self, inp: ControlInput) -> ControlOutput:
        error = np.asarray(inp.tcp_target, dtype=float) - np.asarray(inp.tcp, dtype=float)
        direction = self._direction
        if direction is None:
            direction = np.array([math.cos(inp.base.yaw), math.sin(inp.base.yaw), 0.0])
        along, cross = split_error(error, direction)
        self.log.norm.append(float(np.linalg.norm(error)))
        self.log.cross.append(cross)
        self.log.normal.append(along)
        return self.inner.compute(inp)

    def summary(self) -> TrackingStats:
        return self.log.summary()
