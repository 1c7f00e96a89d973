"""The compiled rectangle-vs-polygon test agrees with shapely's ``intersects`` on random shapes."""

from __future__ import annotations

import numpy as np
import shapely
from shapely import affinity
from shapely.geometry import Point, Polygon, box

from namo_bt.planning.exact import ExactObstacles, rectangle_corners
from namo_bt.planning.rect_polygon import FlatPolygons


def random_polygons(rng: np.random.Generator, n: int) -> list[Polygon]:
    """Rotated boxes, star-shaped (non-convex) polygons and rings (a disc with a hole)."""
    out: list[Polygon] = []
    for k in range(n):
        cx, cy = rng.uniform(0, 10, 2)
        if k % 3 == 0:
            out.append(affinity.rotate(box(cx - 0.5, cy - 0.3, cx + 0.5, cy + 0.3), rng.uniform(0, 90), origin=(cx, cy)))
        elif k % 3 == 1:
            angles = np.sort(rng.uniform(0, 2 * np.pi, 9))
            radii = rng.uniform(0.2, 1.0, 9)
            star = Polygon([(cx + r * np.cos(a), cy + r * np.sin(a)) for a, r in zip(angles, radii, strict=True)])
            out.extend(getattr(star.buffer(0), "geoms", [star.buffer(0)]))
        else:
            out.append(Point(cx, cy).buffer(1.0).difference(Point(cx, cy).buffer(0.6)))
    return out


def shapely_hits(polygons: list[Polygon], corners: np.ndarray) -> np.ndarray:
    hits = shapely.STRtree(polygons).query(shapely.polygons(corners), predicate="intersects")
    out = np.zeros(len(corners), dtype=bool)
    out[np.unique(hits[0])] = True
    return out


def test_rectangles_meet_the_polygons_exactly_where_shapely_says():
    rng = np.random.default_rng(3)
    polygons = random_polygons(rng, 24)
    flat = FlatPolygons(tuple(polygons))
    poses = np.column_stack([rng.uniform(-1, 11, 4000), rng.uniform(-1, 11, 4000), rng.uniform(-np.pi, np.pi, 4000)])
    for hl, hw in [(0.45, 0.3), (0.05, 0.02), (2.0, 0.1)]:     # robot-sized, smaller than a hole's wall, long
        corners = rectangle_corners(poses, hl, hw)
        want = shapely_hits(polygons, corners)
        assert 0.2 < want.mean() < 0.9                          # both kinds of answer are exercised
        assert np.array_equal(flat.hit(corners), want)


def test_a_rectangle_inside_a_hole_is_free_and_one_around_a_polygon_is_not():
    ring = Point(5, 5).buffer(2.0).difference(Point(5, 5).buffer(1.5))
    flat = FlatPolygons((ring, box(0.5, 0.5, 0.6, 0.6)))
    in_hole, round_small, apart = [5, 5, 0.3], [0.55, 0.55, 0.0], [9.0, 1.0, 0.0]
    assert flat.hit(rectangle_corners(np.array([in_hole, round_small, apart]), 0.5, 0.4)).tolist() == [False, True, False]


def test_the_exact_obstacles_keep_the_bounds_and_the_touch_tolerance():
    obstacles = ExactObstacles.of((0, 0, 10, 10), [box(4, 4, 6, 6)])
    poses = np.array([[2.0, 2.0, 0.0],           # free
                      [0.2, 5.0, 0.0],           # pokes out of the bounds
                      [3.5 - 1e-7, 5.0, 0.0],    # touches the box (within the tolerance)
                      [3.6, 5.0, 0.3]])          # overlaps it
    assert obstacles.rects_free(poses, 0.5, 0.3, touch=1e-6).tolist() == [True, False, True, False]
