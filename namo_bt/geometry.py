"""Small planar-geometry helpers shared by the scene model, planners and skills.

Angles are radians everywhere inside the code; only files and printed output use degrees.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from shapely.geometry import Polygon


def wrap_angle(a: float) -> float:
    """Wrap an angle to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@dataclass(frozen=True)
class Pose2:
    """A planar pose: position (m) and heading (rad)."""

    x: float
    y: float
    yaw: float = 0.0

    def as_tuple(self) -> tuple[float, float, float]:
        return (self.x, self.y, self.yaw)

    def as_deg_list(self) -> list[float]:
        """``[x, y, yaw_deg]`` as used in files and JSON output (rounded for readability)."""
        return [round(self.x, 4), round(self.y, 4), round(math.degrees(self.yaw), 3)]

    def distance_to(self, other: Pose2) -> float:
        return math.hypot(other.x - self.x, other.y - self.y)

    def compose(self, dx: float, dy: float, dyaw: float = 0.0) -> Pose2:
        """Pose displaced by (dx, dy) expressed in this pose's frame, rotated by dyaw."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return Pose2(self.x + c * dx - s * dy, self.y + s * dx + c * dy, wrap_angle(self.yaw + dyaw))

    def to_local(self, x: float, y: float) -> tuple[float, float]:
        """World point expressed in this pose's frame."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        dx, dy = x - self.x, y - self.y
        return (c * dx + s * dy, -s * dx + c * dy)

    @staticmethod
    def from_deg(x: float, y: float, yaw_deg: float) -> Pose2:
        return Pose2(float(x), float(y), wrap_angle(math.radians(float(yaw_deg))))


def rectangle_corners(cx: float, cy: float, length: float, width: float, yaw: float) -> np.ndarray:
    """Corners (4x2, counter-clockwise) of a rectangle centred at (cx, cy), length along its heading."""
    hl, hw = length / 2.0, width / 2.0
    local = np.array([[hl, hw], [-hl, hw], [-hl, -hw], [hl, -hw]])
    c, s = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c, -s], [s, c]])
    return local @ rot.T + np.array([cx, cy])


def rectangle_polygon(cx: float, cy: float, length: float, width: float, yaw: float) -> Polygon:
    """Shapely polygon of a rotated rectangle."""
    return Polygon(rectangle_corners(cx, cy, length, width, yaw))


def footprint_polygon(pose: Pose2, footprint: tuple[float, float], margin: float = 0.0) -> Polygon:
    """Robot footprint (length x width, centred on the base frame) at ``pose``, grown by ``margin``."""
    return rectangle_polygon(pose.x, pose.y, footprint[0] + 2 * margin, footprint[1] + 2 * margin, pose.yaw)
