"""The compiled expansion arithmetic of the push search gives bit for bit the values of the numpy forms it
replaced: the same states are expanded in the same order, so the same plans come out."""

from __future__ import annotations

import math

import numpy as np

from namo_bt.geometry import Pose2
from namo_bt.planning.box_raster import ObstacleRaster
from namo_bt.planning.push_expansion import box_heuristic, compose_pose
from namo_bt.planning.push_search import PushSearch
from namo_bt.planning.ties import cell_index
from namo_bt.scene import scene_from_dict


def compose_many(q: tuple[float, float, float], local: np.ndarray) -> np.ndarray:
    """The numpy composition the compiled one replaced (the reference)."""
    x, y, t = q
    c, s = math.cos(t), math.sin(t)
    out = np.empty_like(local)
    out[:, 0] = x + c * local[:, 0] - s * local[:, 1]
    out[:, 1] = y + s * local[:, 0] + c * local[:, 1]
    out[:, 2] = (t + local[:, 2] + math.pi) % (2 * math.pi) - math.pi
    return out


def numpy_heuristic(search: PushSearch, qs: np.ndarray, goal: Pose2) -> np.ndarray:
    """The numpy heuristic the compiled one replaced (the reference)."""
    d = np.hypot(goal.x - qs[:, 0], goal.y - qs[:, 1])
    lower, penalty = search._geo_terms()
    rs = search.raster
    i = np.clip(cell_index(qs[:, 1], rs.bounds[1], rs.res), 0, rs.ny - 1)
    j = np.clip(cell_index(qs[:, 0], rs.bounds[0], rs.res), 0, rs.nx - 1)
    k = i * rs.nx + j
    d = np.maximum(d, lower[k]) + penalty[k]
    turn = np.abs(np.mod(goal.yaw - qs[:, 2] + math.pi, 2.0 * math.pi) - math.pi)
    return search.alpha * np.maximum(d, turn * (search.min_travel / search.max_dtheta))


def test_compose_pose_equals_the_numpy_composition_bit_for_bit():
    rng = np.random.default_rng(3)
    local = np.ascontiguousarray(rng.uniform(-1.5, 1.5, size=(48, 3)))
    local[:, 2] = rng.uniform(-math.pi, math.pi, size=48)
    for _ in range(500):
        q = (float(rng.uniform(-30, 30)), float(rng.uniform(-30, 30)), float(rng.uniform(-4, 4)))
        assert np.array_equal(compose_pose(*q, local), compose_many(q, local))
    # headings on the wrap-round (pi, -pi, 0) and a zero offset
    for t in (math.pi, -math.pi, 0.0, -0.0, 2 * math.pi, 1e-17):
        assert np.array_equal(compose_pose(1.0, 2.0, t, local), compose_many((1.0, 2.0, t), local))


def _search_on_a_walled_map() -> PushSearch:
    world = scene_from_dict({
        "name": "walls", "bounds": [0, 0, 8, 6],
        "robot": {"footprint": [0.9, 0.6], "start": [1.0, 1.0, 0.0], "goal": [7.0, 5.0, 0.0]},
        "fixed": [{"id": "wall", "center": [4.0, 2.5], "size": [0.3, 3.0]}], "movable": []})
    raster = ObstacleRaster(world.bounds, [f.polygon for f in world.fixed], resolution=0.05)
    return PushSearch((0.8, 0.6, 0.5), raster, world.robot.footprint, world.planner.safety_margin, 1.0, 1.0, 1.0)


def test_box_heuristic_equals_the_numpy_heuristic_bit_for_bit():
    search = _search_on_a_walled_map()
    rng = np.random.default_rng(5)
    rs = search.raster
    for goal in (Pose2(6.5, 1.0, 0.3), Pose2(2.0, 5.0, -2.9), Pose2(4.0, 4.6, math.pi)):
        search._geo = search.geodesic_to(goal, limit=6.0)         # as a search sets it (inf beyond the limit)
        lower, penalty = search._geo_terms()
        # box poses all over the map (and past its edges), some on lattice points and cell borders
        poses = np.column_stack([rng.uniform(-0.5, 8.5, 400), rng.uniform(-0.5, 6.5, 400),
                                 rng.uniform(-4.0, 4.0, 400)])
        poses[:100, :2] = np.round(poses[:100, :2] / 0.05) * 0.05
        poses = np.ascontiguousarray(poses)
        want = numpy_heuristic(search, poses, goal)
        got = box_heuristic(poses, len(poses), goal.x, goal.y, goal.yaw, search.alpha,
                            search.min_travel / search.max_dtheta, True, lower, penalty, float(rs.bounds[0]),
                            float(rs.bounds[1]), float(rs.res), rs.nx, rs.ny)
        assert np.array_equal(got, want)
        assert np.isfinite(want).all() and (want > 0).any()
