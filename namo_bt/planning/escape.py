"""Leaving a start, or entering a goal, that is collision-free but inside the safety margin.

The safety margin keeps planned routes away from obstacles, but a robot may legally stand closer: it was
parked there, a push ended there, or the goal is a docking pose by a wall. Like Nav2, which lets a robot
start inside its inflated zone, such a pose is plannable: the robot first leaves it along a short
margin-relaxed motion (turn in place, then drive straight forward or backward) whose every pose is
collision-free without the margin and whose end has the full margin; the route is planned from there. A
goal inside the margin is entered the same way, backwards. Only a footprint that really overlaps an
obstacle is in collision.

A *start* that overlaps an obstacle by at most ``STUCK_TOLERANCE`` (a robot pressed against a box or a
wall after a push, as a simulator or a real contact leaves it) is left the same way, with the footprint
shrunk by that much: backing out of a contact is how it gets free again, so it must be plannable.
"""

from __future__ import annotations

import math

import numpy as np

from namo_bt.geometry import Pose2, wrap_angle
from namo_bt.planning.grid import OccupancyGrid, densify_poses

#: Straight distances (m) tried for the way out, and headings (deg, relative) to turn to first.
#: Small turns matter: beside a wall, turning in place swings a corner towards it, so the way out is a
#: slight turn and a longer drive.
ESCAPE_DISTANCES = tuple(round(0.05 * k, 2) for k in range(1, 41))
ESCAPE_TURNS_DEG = (0.0, 5.0, -5.0, 10.0, -10.0, 20.0, -20.0, 30.0, -30.0, 45.0, -45.0, 60.0, -60.0, 90.0, -90.0)
#: Cost of turning in place, in metres of straight driving per radian.
TURN_COST = 0.3
#: Penetration (m) of a start pose into an obstacle that a way out may still leave from.
STUCK_TOLERANCE = 0.02
#: Extra clearance (m) the way out ends with when it can: a robot that backs off a box to exactly the
#: margin and then turns would graze it with the first tracking error (else it ends with the margin).
ESCAPE_SLACK = 0.15


def inside_margin(grid: OccupancyGrid, pose: Pose2, footprint: tuple[float, float], margin: float,
                  tolerance: float = 0.0) -> bool:
    """True when the footprint at ``pose`` does not keep the margin but is collision-free, or overlaps
    obstacles by at most ``tolerance`` (m)."""
    return (not grid.footprint_free(pose, footprint, margin)
            and grid.footprint_free(pose, footprint, -min(tolerance, min(footprint) / 4.0)))


def _candidates() -> list[tuple[float, float, float]]:
    """(cost, turn rad, signed distance m) of every way out, cheapest first."""
    out = []
    for turn_deg in ESCAPE_TURNS_DEG:
        turn = math.radians(turn_deg)
        for d in ESCAPE_DISTANCES:
            for sign in (1.0, -1.0):
                out.append((d + TURN_COST * abs(turn), turn, sign * d))
    out.sort(key=lambda c: (c[0], -c[2]))
    return out


_CANDIDATES = _candidates()


def escape_path(grid: OccupancyGrid, pose: Pose2, footprint: tuple[float, float], margin: float,
                tolerance: float = 0.0) -> list[Pose2] | None:
    """The cheapest turn-then-straight motion from ``pose`` to a pose with the full margin, collision-free
    all the way for the footprint shrunk by the penetration ``tolerance`` (0: the bare footprint; dense
    poses, ``pose`` first); None when there is none. Cached per grid."""
    key = ("_escape", pose.as_tuple(), tuple(footprint), margin, tolerance)
    if key not in grid.cache:
        grid.cache[key] = _search_escape(grid, pose, footprint, margin, -min(tolerance, min(footprint) / 4.0))
    return grid.cache[key]


def _search_escape(grid: OccupancyGrid, pose: Pose2, footprint: tuple[float, float], margin: float,
                   relaxed: float) -> list[Pose2] | None:
    turns = np.array([c[1] for c in _CANDIDATES])
    dists = np.array([c[2] for c in _CANDIDATES])
    yaws = pose.yaw + turns
    ends = np.stack([pose.x + dists * np.cos(yaws), pose.y + dists * np.sin(yaws), yaws], axis=1)
    for end_margin in (margin + ESCAPE_SLACK, margin):
        way = _first_way_out(grid, pose, ends, footprint, end_margin, relaxed)
        if way is not None:
            return way
    return None


def _first_way_out(grid: OccupancyGrid, pose: Pose2, ends: np.ndarray, footprint: tuple[float, float],
                   end_margin: float, relaxed: float) -> list[Pose2] | None:
    """The first candidate (cheapest first) whose end keeps ``end_margin`` and whose motion is free."""
    step = grid.resolution
    for k in np.flatnonzero(grid.poses_free(ends, footprint, end_margin)).tolist():
        end = Pose2(float(ends[k, 0]), float(ends[k, 1]), wrap_angle(float(ends[k, 2])))
        corner = Pose2(pose.x, pose.y, end.yaw)
        dense = densify_poses([pose, corner, end], step, min(math.radians(5.0), step))
        if grid.all_free(dense, footprint, relaxed):
            return _as_poses(dense, pose, end)
    return None


def _as_poses(dense: np.ndarray, first: Pose2, last: Pose2) -> list[Pose2]:
    """Dense poses without repeats (a straight way out has no turn), exactly ``first`` ... ``last``."""
    keep = np.concatenate([[True], np.any(np.abs(np.diff(dense, axis=0)) > 1e-12, axis=1)])
    out = [Pose2(float(x), float(y), wrap_angle(float(t))) for x, y, t in dense[keep]]
    out[0], out[-1] = first, last
    return out
