"""Exact rectangle-vs-polygon collision tests: the final word where a raster is too coarse.

The planners' rasters (:mod:`namo_bt.planning.grid` for the robot, :mod:`namo_bt.planning.box_raster` for
the push search) decide most queries with array lookups, but a cell that an obstacle merely touches counts
as occupied, so a raster is conservative by up to a cell (5 cm) plus its own rounding. A box that fits a
doorway with 2 cm to spare, or a goal 8 cm from a wall with a 5 cm margin, is then "in collision". The
rasters keep pruning what is certainly free or certainly blocked; the poses in between are decided here,
against the real polygons (:mod:`namo_bt.planning.rect_polygon`, compiled; it agrees with shapely's
``intersects``, tested): a rectangle is free when it lies inside the bounds and overlaps no polygon by more
than touching.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
from shapely.geometry import Polygon, box
from shapely.geometry.base import BaseGeometry

from namo_bt.planning.rect_polygon import FlatPolygons

#: Rectangles are shrunk by this much (m) so that touching an obstacle is not a collision.
TOUCH = 1e-6
#: A footprint grown by a margin keeps it when it keeps all but this much of it (m; never more than the
#: margin itself, so the footprint proper never overlaps anything): a route that grazes a box with its
#: margin (0.1 mm of clearance) then stays free when the box is reported 0.5 mm / 0.05 deg off, instead
#: of being blocked and replaced by another route (and another plan).
MARGIN_TOUCH = 2e-3


def touch_for(margin: float) -> float:
    """The overlap (m) of a footprint grown by ``margin`` that still counts as touching."""
    return max(TOUCH, min(MARGIN_TOUCH, margin))


def _flatten(geoms: Iterable[BaseGeometry]) -> list[Polygon]:
    """Non-empty polygons of ``geoms`` (multi-polygons and collections split into their parts)."""
    out: list[Polygon] = []
    for g in geoms:
        if g is None or g.is_empty:
            continue
        if g.geom_type == "Polygon":
            out.append(g)
        elif hasattr(g, "geoms"):
            out.extend(_flatten(g.geoms))
    return out


def rectangle_corners(poses: np.ndarray, half_length: float, half_width: float) -> np.ndarray:
    """(N, 4, 2) corners of rectangles (half extents along / across the heading) at poses (N, 3)."""
    poses = np.atleast_2d(np.asarray(poses, dtype=float))
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    local = np.array([[half_length, half_width], [-half_length, half_width],
                      [-half_length, -half_width], [half_length, -half_width]])
    x = poses[:, 0:1] + c[:, None] * local[None, :, 0] - s[:, None] * local[None, :, 1]
    y = poses[:, 1:2] + s[:, None] * local[None, :, 0] + c[:, None] * local[None, :, 1]
    return np.stack([x, y], axis=2)


@dataclass(eq=False)
class ExactObstacles:
    """The obstacle polygons of a world (with optional ids) and its bounds, for exact rectangle tests."""

    bounds: tuple[float, float, float, float]
    polygons: tuple[Polygon, ...] = ()
    ids: tuple[str, ...] = ()
    flat: FlatPolygons = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.polygons = tuple(_flatten(self.polygons))
        if len(self.ids) != len(self.polygons):
            self.ids = tuple(f"obstacle {k}" for k in range(len(self.polygons)))
        self.flat = FlatPolygons(self.polygons)

    @classmethod
    def of(cls, bounds: Sequence[float], polygons: Iterable[BaseGeometry]) -> ExactObstacles:
        return cls(tuple(float(v) for v in bounds), tuple(polygons))

    def with_polygons(self, polygons: Iterable[BaseGeometry]) -> ExactObstacles:
        """These obstacles plus ``polygons``."""
        extra = _flatten(polygons)
        if not extra:
            return self
        ids = self.ids + tuple(f"obstacle {len(self.ids) + k}" for k in range(len(extra)))
        return ExactObstacles(self.bounds, self.polygons + tuple(extra), ids)

    def restricted_to(self, allowed: Polygon | None) -> ExactObstacles:
        """These obstacles plus everything inside the bounds that lies outside ``allowed``."""
        if allowed is None:
            return self
        return self.with_polygons([box(*self.bounds).difference(allowed)])

    def rects_free(self, poses: np.ndarray, half_length: float, half_width: float,
                   touch: float = TOUCH) -> np.ndarray:
        """(N,) bool: rectangle at each pose inside the bounds and overlapping no polygon (touching, an
        overlap up to ``touch`` m, is free)."""
        poses = np.atleast_2d(np.asarray(poses, dtype=float))
        return self.flat.free(poses, half_length - touch, half_width - touch, self.bounds)
