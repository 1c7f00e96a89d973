"""Rectangle-vs-polygon intersection, compiled: the exact test of :class:`~namo_bt.planning.exact.ExactObstacles`.

The planners ask the exact test about a few poses at a time, tens of thousands of times per plan. Through
shapely each call built the rectangles as GEOS objects and queried an STRtree, ~0.5 ms of overhead for a
handful of poses (a third of a plan's CPU on the generated scenes). Here the polygons are flattened once
into vertex arrays and each rectangle is tested against the polygons whose bounding boxes it overlaps.

A rectangle and a polygon (any shape, holes allowed) intersect exactly when
1. a vertex of the polygon lies in the rectangle (covers the polygon inside the rectangle), or
2. a corner of the rectangle lies in the polygon (even-odd rule over all its rings, so a hole is outside), or
3. an edge of the polygon meets an edge of the rectangle (touching counts, as in shapely's ``intersects``).
If the boundaries never meet, one shape lies inside the other or they are apart, and 1-2 decide which.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from shapely.geometry import Polygon


class FlatPolygons:
    """Polygons as arrays: vertex coordinates by ring, rings by polygon, and each polygon's bounding box."""

    def __init__(self, polygons: tuple[Polygon, ...]):
        xs: list[np.ndarray] = []
        ys: list[np.ndarray] = []
        ring_start = [0]
        poly_start = [0]
        boxes = []
        for poly in polygons:
            for ring in (poly.exterior, *poly.interiors):
                xy = np.asarray(ring.coords, dtype=float)[:-1]       # a closed ring repeats its first vertex
                xs.append(xy[:, 0])
                ys.append(xy[:, 1])
                ring_start.append(ring_start[-1] + len(xy))
            poly_start.append(len(ring_start) - 1)
            boxes.append(poly.bounds)
        self.x = np.concatenate(xs) if xs else np.zeros(0)
        self.y = np.concatenate(ys) if ys else np.zeros(0)
        self.ring_start = np.array(ring_start, dtype=np.int64)
        self.poly_start = np.array(poly_start, dtype=np.int64)
        self.boxes = np.array(boxes, dtype=float).reshape(-1, 4)

    def free(self, poses: np.ndarray, half_length: float, half_width: float,
             bounds: tuple[float, float, float, float]) -> np.ndarray:
        """(N,) bool: the rectangle (half extents along / across the heading) at each pose (N, 3) lies inside
        ``bounds`` and meets no polygon."""
        out = np.zeros(len(poses), dtype=bool)
        if len(poses):
            _rects_free(np.ascontiguousarray(poses, dtype=float), float(half_length), float(half_width),
                        np.asarray(bounds, dtype=float), self.x, self.y, self.ring_start, self.poly_start,
                        self.boxes, out)
        return out

    def hit(self, corners: np.ndarray) -> np.ndarray:
        """(N,) bool: the rectangle of each (4, 2) corner set (in order round it) meets some polygon."""
        out = np.zeros(len(corners), dtype=bool)
        if len(corners) and len(self.boxes):
            _rects_hit(np.ascontiguousarray(corners, dtype=float), self.x, self.y, self.ring_start,
                       self.poly_start, self.boxes, out)
        return out


@njit(cache=True, nogil=True)
def _cross(ax, ay, bx, by, cx, cy):
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


@njit(cache=True, nogil=True)
def _segments_meet(ax, ay, bx, by, cx, cy, dx, dy):
    """Whether segments ab and cd share a point (touching and collinear overlap included)."""
    d1 = _cross(cx, cy, dx, dy, ax, ay)
    d2 = _cross(cx, cy, dx, dy, bx, by)
    d3 = _cross(ax, ay, bx, by, cx, cy)
    d4 = _cross(ax, ay, bx, by, dx, dy)
    if ((d1 > 0 and d2 < 0) or (d1 < 0 and d2 > 0)) and ((d3 > 0 and d4 < 0) or (d3 < 0 and d4 > 0)):
        return True
    if d1 == 0 and _on_segment(cx, cy, dx, dy, ax, ay):
        return True
    if d2 == 0 and _on_segment(cx, cy, dx, dy, bx, by):
        return True
    if d3 == 0 and _on_segment(ax, ay, bx, by, cx, cy):
        return True
    return d4 == 0 and _on_segment(ax, ay, bx, by, dx, dy)


@njit(cache=True, nogil=True)
def _on_segment(ax, ay, bx, by, px, py):
    """For p collinear with ab: whether p lies within ab's extent."""
    return min(ax, bx) <= px <= max(ax, bx) and min(ay, by) <= py <= max(ay, by)


@njit(cache=True, nogil=True)
def _in_rect(r, px, py):
    """Whether p lies in the convex quadrilateral r (4, 2), boundary included, either orientation."""
    pos = False
    neg = False
    for k in range(4):
        c = _cross(r[k, 0], r[k, 1], r[(k + 1) % 4, 0], r[(k + 1) % 4, 1], px, py)
        pos = pos or c > 0
        neg = neg or c < 0
    return not (pos and neg)


@njit(cache=True, nogil=True)
def _in_polygon(px, py, x, y, ring_start, r0, r1):
    """Even-odd rule over rings r0..r1-1: whether p lies inside the polygon (holes excluded)."""
    inside = False
    for r in range(r0, r1):
        a, b = ring_start[r], ring_start[r + 1]
        j = b - 1
        for i in range(a, b):
            if (y[i] > py) != (y[j] > py):
                xc = x[j] + (py - y[j]) * (x[i] - x[j]) / (y[i] - y[j])
                if px < xc:
                    inside = not inside
            j = i
    return inside


@njit(cache=True, nogil=True)
def _rect_meets_polygon(r, x, y, ring_start, r0, r1):
    for q in range(ring_start[r0], ring_start[r1]):
        if _in_rect(r, x[q], y[q]):
            return True
    for k in range(4):
        if _in_polygon(r[k, 0], r[k, 1], x, y, ring_start, r0, r1):
            return True
    for ring in range(r0, r1):
        a, b = ring_start[ring], ring_start[ring + 1]
        j = b - 1
        for i in range(a, b):
            for k in range(4):
                if _segments_meet(x[j], y[j], x[i], y[i], r[k, 0], r[k, 1], r[(k + 1) % 4, 0], r[(k + 1) % 4, 1]):
                    return True
            j = i
    return False


@njit(cache=True, nogil=True)
def rect_hits(r, x, y, ring_start, poly_start, boxes):
    """Whether the rectangle of corners ``r`` (4, 2) meets some polygon."""
    rx0, rx1 = r[:, 0].min(), r[:, 0].max()
    ry0, ry1 = r[:, 1].min(), r[:, 1].max()
    for p in range(boxes.shape[0]):
        if rx1 < boxes[p, 0] or rx0 > boxes[p, 2] or ry1 < boxes[p, 1] or ry0 > boxes[p, 3]:
            continue
        if _rect_meets_polygon(r, x, y, ring_start, poly_start[p], poly_start[p + 1]):
            return True
    return False


@njit(cache=True, nogil=True)
def _rects_hit(corners, x, y, ring_start, poly_start, boxes, out):
    for n in range(corners.shape[0]):
        out[n] = rect_hits(corners[n], x, y, ring_start, poly_start, boxes)


@njit(cache=True, nogil=True)
def rect_free_at(px, py, yaw, hl, hw, bounds, x, y, ring_start, poly_start, boxes, r):
    """Whether the rectangle (half extents ``hl`` along / ``hw`` across the heading) at (px, py, yaw) lies
    inside ``bounds`` and meets no polygon; ``r`` (4, 2) is scratch space for its corners."""
    c, s = np.cos(yaw), np.sin(yaw)
    inside = True
    for k in range(4):
        lx = hl if k == 0 or k == 3 else -hl
        ly = hw if k < 2 else -hw
        r[k, 0] = px + c * lx - s * ly
        r[k, 1] = py + s * lx + c * ly
        inside = inside and bounds[0] <= r[k, 0] <= bounds[2] and bounds[1] <= r[k, 1] <= bounds[3]
    if not inside:
        return False
    return not rect_hits(r, x, y, ring_start, poly_start, boxes)


@njit(cache=True, nogil=True)
def _rects_free(poses, hl, hw, bounds, x, y, ring_start, poly_start, boxes, out):
    r = np.empty((4, 2))
    for n in range(poses.shape[0]):
        out[n] = rect_free_at(poses[n, 0], poses[n, 1], poses[n, 2], hl, hw, bounds, x, y, ring_start,
                              poly_start, boxes, r)
