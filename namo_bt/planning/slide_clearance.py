"""The clearance a box keeps now, and may keep while it slides along what it stands against.

A box pressed against a wall (or standing in a doorway a few millimetres below the wall line) may be
relocated only by sliding it along that wall, never farther from it than it starts. The relocation planner
therefore lets a box end as near the obstacles as it starts; this module measures how near that is.

The box is also stretched along each of its axes: a slide that way passes an obstacle (or side of the map)
at the stretched strip's distance. That distance counts for an obstacle nearer than the search clearance
now, and for one the strip passes nearer than that (the wall beside a doorway the box stands in, a few
millimetres below the wall line). A strip that runs into the obstacle is no slide past it, and says nothing.

The strips are aligned with the obstacle's nearest edge when the box is within :data:`ALIGN_TOLERANCE` of
being parallel to it. A box reported 0.05 deg off a wall it stands 2 mm from would otherwise run its
strip into the wall ten metres on (20 m x 0.05 deg = 17 mm): the 2 mm slide would vanish from the measure,
and so would every target along the wall.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from shapely.geometry import LineString, Point, Polygon
from shapely.geometry.base import BaseGeometry
from shapely.ops import nearest_points

from namo_bt.geometry import Pose2, footprint_polygon, wrap_angle
from namo_bt.planning.cancel import CancelChecker, check_cancel

#: A box whose axis is within this of an obstacle edge's direction (mod 90 deg) slides along that edge.
ALIGN_TOLERANCE = math.radians(0.5)
#: Clearance (m) reported when nothing is near (the box keeps any clearance the search asks for).
FAR = 1.0
#: Obstacles measured between two polls of the cancel checker.
OBSTACLES_PER_POLL = 32


def map_sides(bounds: tuple[float, float, float, float]) -> list[LineString]:
    """The four sides of the map, one by one: a box stands against one of them."""
    x0, y0, x1, y1 = bounds
    corners = ((x0, y0), (x1, y0), (x1, y1), (x0, y1))
    return [LineString((corners[k], corners[(k + 1) % 4])) for k in range(4)]


def edge_direction(geom: BaseGeometry, point: Point) -> float | None:
    """Direction (rad) of the boundary segment of ``geom`` nearest to ``point``; None for a point geometry."""
    ring = geom.exterior if isinstance(geom, Polygon) else geom
    coords = list(ring.coords)
    best, direction = math.inf, None
    for (ax, ay), (bx, by) in zip(coords, coords[1:], strict=False):
        if (ax, ay) == (bx, by):
            continue
        d = LineString(((ax, ay), (bx, by))).distance(point)
        if d < best:
            best, direction = d, math.atan2(by - ay, bx - ax)
    return direction


def strip_yaw(box_yaw: float, box: Polygon, obstacle: BaseGeometry) -> float:
    """The heading of the slide strips against ``obstacle``: its nearest edge's direction (mod 90 deg) when
    the box is nearly parallel to it, else the box's own heading."""
    _, on_obstacle = nearest_points(box, obstacle)
    direction = edge_direction(obstacle, on_obstacle)
    if direction is None:
        return box_yaw
    offset = wrap_angle(direction - box_yaw)
    offset -= (math.pi / 2.0) * round(offset / (math.pi / 2.0))
    return box_yaw + offset if abs(offset) <= ALIGN_TOLERANCE else box_yaw


def slide_clearance(pose: Pose2, size: tuple[float, float], obstacles: Sequence[BaseGeometry],
                    bounds: tuple[float, float, float, float], near: float,
                    cancel: CancelChecker | None = None) -> float:
    """The least clearance (m) the box at ``pose`` (``size``: length, width) keeps to ``obstacles`` and the
    map's sides, now and while sliding along any of them nearer than ``near``; 0 when touching. ``cancel``
    is polled every :data:`OBSTACLES_PER_POLL` obstacles (a room of 200 boxes takes ~50 ms)."""
    box = footprint_polygon(pose, size, 0.0)
    x0, y0, x1, y1 = bounds
    others = [*obstacles, *map_sides(bounds)]
    gaps = [box.distance(p) for p in others]
    reach = 2.0 * max(x1 - x0, y1 - y0)
    length, width = size
    for k, (p, gap) in enumerate(zip(others, list(gaps), strict=True)):
        if k % OBSTACLES_PER_POLL == 0:
            check_cancel(cancel, "box clearance")
        aligned = Pose2(pose.x, pose.y, strip_yaw(pose.yaw, box, p))
        strips = (footprint_polygon(aligned, (length + reach, width), 0.0),
                  footprint_polygon(aligned, (length, width + reach), 0.0))
        slide = min((s.distance(p) for s in strips if not s.intersects(p)), default=FAR)
        # an obstacle near now, or one the box passes nearer than ``near`` when slid along its line (a box
        # in a doorway 2 mm below the wall line slides under the wall beside it keeping those 2 mm)
        if gap < near or slide < near:
            gaps.append(slide)
    return max(0.0, min(gaps, default=FAR) - 1e-6)
