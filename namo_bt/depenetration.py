"""Observed boxes moved out of what they cannot be inside: a few millimetres into a wall, another box or
past the map's edge.

A physics engine lets resting and sliding contacts sink a little, and a sensor's pose is noisy, so a box
pushed along a wall and stopped there is reported a millimetre or two inside the wall. Planned from that
pose, every push starts in collision and the box "cannot be relocated" (a stalled push of a heavy box
along a wall ended missions this way). A box that overlaps something by at most
:data:`MAX_DEPENETRATION_M` is put back just outside it, along the shortest way out, keeping its heading;
a deeper overlap is not a measurement error to paper over and is left as observed.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterable, Mapping

import shapely
from shapely.affinity import translate
from shapely.geometry import LineString, Polygon, box

from namo_bt.geometry import Pose2
from namo_bt.scene import Scene

log = logging.getLogger(__name__)

#: The deepest overlap (m) that is taken for contact sinking or pose noise and undone.
MAX_DEPENETRATION_M = 0.01
#: The gap (m) left between a box moved out and what it overlapped.
SEPARATION_GAP_M = 0.001
#: Directions tried besides the faces' normals (evenly spaced).
EXTRA_DIRECTIONS = 16
#: Halvings of the distance along one direction (1 cm / 2^14: below a micrometre).
BISECTIONS = 14


def separated(scene: Scene, objects: Mapping[str, Pose2], as_given: Iterable[str] = ()) -> dict[str, Pose2]:
    """``objects`` (box id -> observed pose) with each box that overlaps a fixed obstacle, another box or
    the outside of the scene's bounds by at most MAX_DEPENETRATION_M moved out of it (in the scene's box
    order, each against the others' poses so far). Boxes the scene does not know, and those in
    ``as_given``, stay where they are, and two of those are not checked against each other: called on
    every observation with the boxes still at their (valid) scene poses given, it looks only at the few
    that moved."""
    boxes = {m.id: m for m in scene.movable if m.id in objects}
    given = set(as_given)
    todo = [i for i in boxes if i not in given]
    out = dict(objects)
    if not todo:
        return out
    fixed = [f.polygon for f in scene.fixed] + _outside(scene.bounds)
    reach = {i: math.hypot(m.size[0], m.size[1]) / 2.0 for i, m in boxes.items()}
    for box_id in todo:
        pose = out[box_id]
        others = [boxes[i].polygon_at(out[i]) for i in boxes if i != box_id and
                  out[i].distance_to(pose) <= reach[i] + reach[box_id] + MAX_DEPENETRATION_M]
        moved = _moved_out(pose, boxes[box_id].polygon_at(pose), fixed + others)
        if moved is not None and moved != pose:
            log.info("box %s observed %.1f mm inside an obstacle: moved out to (%.4f, %.4f)", box_id,
                     1000.0 * pose.distance_to(moved), moved.x, moved.y)
            out[box_id] = moved
    return out


def _outside(bounds: tuple[float, float, float, float], thickness: float = 1.0) -> list[Polygon]:
    """Four slabs around ``bounds``: the outside of the map as obstacles."""
    x0, y0, x1, y1 = bounds
    t = thickness
    return [box(x0 - t, y0 - t, x1 + t, y0), box(x0 - t, y1, x1 + t, y1 + t),
            box(x0 - t, y0, x0, y1), box(x1, y0, x1 + t, y1)]


def _moved_out(pose: Pose2, poly: Polygon, obstacles: Iterable[Polygon]) -> Pose2 | None:
    """The nearest pose out of every obstacle by a translation of at most MAX_DEPENETRATION_M of the box
    at ``pose`` (``poly``): ``pose`` itself when nothing overlaps it, None when no such translation exists."""
    near = [o for o in obstacles if o.distance(poly) <= MAX_DEPENETRATION_M + SEPARATION_GAP_M]
    hit = [o for o in near if _overlaps(poly, o)]
    if not hit:
        return pose
    best: float | None = None
    way = (0.0, 0.0)
    for ux, uy in _directions(poly, hit, pose.yaw):
        d = _exit_distance(poly, near, ux, uy)
        if d is not None and (best is None or d < best - 1e-9):
            best, way = d, (ux, uy)
    if best is None:
        return None
    ux, uy = way
    gap = best + SEPARATION_GAP_M
    if not _free(poly, near, ux * gap, uy * gap):
        gap = best
    return Pose2(pose.x + ux * gap, pose.y + uy * gap, pose.yaw)


def _overlaps(a: Polygon, b: Polygon) -> bool:
    """More than touching: a shared area."""
    return a.intersects(b) and a.intersection(b).area > 0.0


def _free(poly: Polygon, obstacles: list[Polygon], dx: float, dy: float) -> bool:
    moved = translate(poly, dx, dy)
    return not any(_overlaps(moved, o) for o in obstacles)


def _exit_distance(poly: Polygon, obstacles: list[Polygon], ux: float, uy: float) -> float | None:
    """The least distance along (ux, uy), to below a micrometre, at which ``poly`` overlaps none of
    ``obstacles`` (None beyond MAX_DEPENETRATION_M)."""
    hi = MAX_DEPENETRATION_M
    if not _free(poly, obstacles, ux * hi, uy * hi):
        return None
    lo = 0.0
    for _ in range(BISECTIONS):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if _free(poly, obstacles, ux * mid, uy * mid) else (mid, hi)
    return hi


def _directions(poly: Polygon, hit: list[Polygon], yaw: float) -> list[tuple[float, float]]:
    """Unit directions to try: the box's face normals, the edge normals of what it overlaps, and
    EXTRA_DIRECTIONS evenly spaced ones."""
    angles = [yaw + k * math.pi / 2.0 for k in range(4)]
    angles += [2.0 * math.pi * k / EXTRA_DIRECTIONS for k in range(EXTRA_DIRECTIONS)]
    for o in hit:
        for ring in [o.exterior, *o.interiors] if isinstance(o, Polygon) else []:
            xy = shapely.get_coordinates(ring)
            for (x0, y0), (x1, y1) in zip(xy[:-1], xy[1:], strict=True):
                if math.hypot(x1 - x0, y1 - y0) > 1e-9 and poly.distance(LineString([(x0, y0), (x1, y1)])) \
                        <= MAX_DEPENETRATION_M:       # only the edges it is inside of or next to
                    edge = math.atan2(y1 - y0, x1 - x0)
                    angles += [edge + math.pi / 2.0, edge - math.pi / 2.0]
    return [(math.cos(a), math.sin(a)) for a in angles]
