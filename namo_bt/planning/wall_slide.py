"""Pushes that slide a box along a wall instead of turning it.

Pushed off its centre, a box turns away from the pusher's line (the sticking model of
:func:`namo_bt.contact.sticking_motion`): its front swings to one side. When the box stands flush against a
wall on that side, the wall stops the turn and the box slides along it; a box pressed against a wall is
moved that way when the robot cannot reach the centre of its face (measured in PyBullet on
against_wall-21000: pushed 0.26 m off its centre along the wall that held it, the box slid 1.2 m and turned
5.6 deg; across the doorway, where nothing held it, it turned 90 deg in 1.4 m).

A push of an off-centre mode counts as held at a box pose when a probe just outside the box, beside its
leading corner on the side the front swings to, lies in a fixed obstacle (or outside the map) before and
after the step. Its step is then a pure translation along the face's inward normal.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import Polygon

from namo_bt.contact import inward_normal
from namo_bt.geometry import Pose2

#: How far (m) outside the box side, and back from its front, the holding probe lies (a box pressed
#: against a wall stands a few millimetres from it).
HOLD_PROBE = 0.02


@dataclass(frozen=True)
class SlideTable:
    """Per mode of a :class:`~namo_bt.planning.push_search.ModeTable`: whether it turns the box, its step
    as a slide (object frame), the contact pose after that step, and the probe (object frame)."""

    turns: np.ndarray          # (M,) bool
    motion: np.ndarray         # (M, 3)
    after_contact: np.ndarray  # (M, 3)
    probe: np.ndarray          # (M, 2)


def slide_table(size: Sequence[float], faces: Sequence[str], motion: np.ndarray, contact: np.ndarray,
                step: float) -> SlideTable:
    """The slides of the modes with faces ``faces``, sticking motions ``motion`` and contact poses
    ``contact`` (object frame, one row per mode) for pusher travel ``step``."""
    half = np.array([size[0] / 2.0, size[1] / 2.0])
    m = len(faces)
    slide = np.zeros((m, 3))
    after = np.zeros((m, 3))
    probe = np.zeros((m, 2))
    turns = np.abs(motion[:, 2]) > 1e-9
    for k, face in enumerate(faces):
        n = inward_normal(face)
        slide[k, :2] = step * n
        after[k] = Pose2(slide[k, 0], slide[k, 1], 0.0).compose(*contact[k]).as_tuple()
        side = np.array([-n[1], n[0]]) * (1.0 if motion[k, 2] > 0 else -1.0)   # where the front swings
        front = float(np.abs(n) @ half)
        lateral = float(np.abs(side) @ half)
        probe[k] = n * (front - HOLD_PROBE) + side * (lateral + HOLD_PROBE)
    return SlideTable(turns, slide, after, probe)


class WallHold:
    """Which off-centre pushes the fixed obstacles hold at a box pose."""

    def __init__(self, fixed: Sequence[Polygon], bounds: Sequence[float]):
        self.union = shapely.union_all(list(fixed)) if fixed else Polygon()
        shapely.prepare(self.union)
        self.bounds = tuple(float(b) for b in bounds)

    def _holds(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        x0, y0, x1, y1 = self.bounds
        outside = (x < x0) | (x > x1) | (y < y0) | (y > y1)
        return outside | shapely.contains_xy(self.union, x, y)

    def held(self, q: tuple[float, float, float], table: SlideTable) -> np.ndarray:
        """(M,) bool: the modes that turn the box and whose turn a wall stops at box pose ``q``, before and
        after one slide step."""
        out = np.zeros(len(table.turns), dtype=bool)
        rows = np.flatnonzero(table.turns)
        if not len(rows) or self.union.is_empty:
            return out
        c, s = np.cos(q[2]), np.sin(q[2])
        px, py = table.probe[rows, 0], table.probe[rows, 1]
        xs = q[0] + c * px - s * py
        ys = q[1] + s * px + c * py
        dx = c * table.motion[rows, 0] - s * table.motion[rows, 1]
        dy = s * table.motion[rows, 0] + c * table.motion[rows, 1]
        out[rows] = self._holds(xs, ys) & self._holds(xs + dx, ys + dy)
        return out
