"""Path smoothing: the shortcut never gives up, sees past hidden vertices and pulls a route taut."""

from __future__ import annotations

import math

import numpy as np
import pytest
from shapely.geometry import LineString, box

from namo_bt.geometry import Pose2
from namo_bt.planning.navigation import plan_path
from namo_bt.planning.path_smoothing import Linker, path_length, shortcut, tighten
from namo_bt.planning.world_nav import NavContext
from namo_bt.scene import scene_from_dict


def straight(a, b, yaw: float) -> np.ndarray:
    n = max(1, math.ceil(math.dist(a[:2], b[:2]) / 0.1))
    t = np.arange(1, n + 1) / n
    return np.column_stack([a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t, np.full(n, yaw)])


def polyline(points: list[tuple[float, float]]) -> tuple[np.ndarray, list[tuple[float, float, float]]]:
    """A raw path through ``points`` (drive, no turns sampled) and its vertices with arrival headings."""
    verts = [(points[0][0], points[0][1], 0.0)]
    parts = [np.array([verts[0]])]
    for a, b in zip(points, points[1:], strict=False):
        yaw = math.atan2(b[1] - a[1], b[0] - a[0])
        parts.append(straight(a, b, yaw))
        verts.append((b[0], b[1], yaw))
    return np.concatenate(parts), verts


def segment_linker(obstacles, stuck: tuple[float, float] | None = None, goal_turn: bool = True) -> Linker:
    """Links are straight segments that miss ``obstacles``; none leaves ``stuck``; turns are always free,
    except the final one at the goal when ``goal_turn`` is False."""
    def link(cur, target, final):
        if stuck is not None and math.dist(cur[:2], stuck) < 1e-9:
            return None
        if final and not goal_turn:
            return None
        if math.dist(cur[:2], target[:2]) > 1e-9 and any(
                LineString([cur[:2], target[:2]]).intersects(o) for o in obstacles):
            return None
        yaw = math.atan2(target[1] - cur[1], target[0] - cur[0])
        seg = straight(cur, target, yaw)
        if final:
            seg[-1, 2] = target[2]
        return seg

    return Linker(link, lambda cur, yaw: np.array([[cur[0], cur[1], yaw]]))


def test_a_vertex_no_link_leaves_is_left_along_the_lattice_motion_instead_of_dropping_the_shortcut():
    """From the start only the first vertex is in sight (a post hides the rest), and no link leaves that
    vertex (a robot that cannot turn there): the path follows the lattice motion on to the next vertex,
    and is shortcut again from there. Before, the whole shortcut was dropped for the raw zig-zag."""
    raw, verts = polyline([(0, 0), (1, 1), (2, 0), (3, 1), (4, 0)])
    post = box(0.95, -0.5, 1.05, 0.45)
    out = shortcut(raw, verts, segment_linker([post], stuck=(1.0, 1.0)))
    assert out is not None
    at = [k for k, p in enumerate(out) if math.dist(p[:2], (1.0, 1.0)) < 1e-9]
    nxt = out[at[-1] + 1]
    assert at and nxt[0] > 1.0 and nxt[0] + nxt[1] == pytest.approx(2.0)   # on along the raw motion
    assert path_length(out) == pytest.approx(2 * math.sqrt(2) + 2.0)     # then straight (2, 0) -> (4, 0)


def test_a_visible_vertex_beyond_a_hidden_one_is_linked_to():
    """From the start, the middle vertex (a bump) is hidden behind a post, the far end of the path is not."""
    points = [(float(x), 0.0) for x in range(5)] + [(5.0, 1.0)] + [(float(x), 0.0) for x in range(6, 11)]
    raw, verts = polyline(points)
    post = box(2.45, 0.4, 2.55, 0.6)
    out = shortcut(raw, verts, segment_linker([post], goal_turn=False))
    assert out is not None
    assert max(out[:, 1]) < 0.5                              # the bump is cut; halving steps kept it
    assert path_length(out) == pytest.approx(10.0, abs=1e-6)


def test_tightening_repeats_until_the_path_stops_shortening():
    raw, verts = polyline([(0, 0), (1, 2), (2, 0), (3, 2), (4, 0)])
    wall = box(0.9, -1.0, 3.1, 0.5)                          # the straight line is blocked
    out = tighten(raw, verts, segment_linker([wall]))
    once = shortcut(raw, verts, segment_linker([wall]))
    assert path_length(out) <= path_length(once) + 1e-9
    assert path_length(out) < path_length(raw)


ROTATED = {   # a generated "rotated" scene's walls (tools/gen_scenes.py, seed 7000), its boxes removed
    "name": "reversing-start",
    "bounds": [0.0, 0.0, 11.0143, 7.2654],
    "robot": {"footprint": [0.9, 0.6], "start": [1.2484, 2.8344, 157.3363], "goal": [10.3305, 5.3838, -170.1491]},
    "fixed": [{"id": "wall_0", "center": [5.8445, 5.9122], "size": [0.1771, 2.7063], "yaw": 0.0},
              {"id": "wall_1", "center": [5.8445, 1.7666], "size": [0.1771, 3.5331], "yaw": 0.0}],
    "movable": [],
}


def test_a_reversing_route_comes_out_the_same_for_a_start_moved_by_half_a_millimetre():
    """The start faces away from the goal: the lattice path reverses, and the robot cannot turn to face
    every next vertex. The old shortcut then gave up on some starts and kept the lattice path: the route
    was 10.79, 9.98 or 9.43 m as the start moved by 0.5 mm / 0.05 deg."""
    scene = scene_from_dict(ROTATED)
    grid = NavContext().grid(scene)
    fp, margin = scene.robot.footprint, scene.planner.safety_margin
    s = scene.robot.start
    lengths = []
    for dx, dy, dyaw in [(0, 0, 0), (4e-4, -2e-4, 0.03), (-5e-4, 3e-4, -0.05), (1e-4, 5e-4, 0.04),
                         (-3e-4, -5e-4, 0.02), (5e-4, 1e-4, -0.01)]:
        start = Pose2(s.x + dx, s.y + dy, s.yaw + math.radians(dyaw))
        res = plan_path(grid, start, scene.robot.goal, fp, margin)
        assert res.ok, res.reason
        assert grid.path_free(res.path, fp, margin)
        lengths.append(res.length)
    assert max(lengths) - min(lengths) < 0.005, lengths
    assert max(lengths) < 9.5, lengths
