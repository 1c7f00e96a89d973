"""Navigation queries for the tracked base: one entry point over the Hybrid A* and OMPL backends.

``plan_path`` returns a typed :class:`NavResult`; its ``length`` (xy path length) is J_nav. Paths are dense
(consecutive poses differ by <= 0.25 m and <= 15 deg), end exactly at the goal pose and are collision-free
for the footprint + margin as checked by :meth:`OccupancyGrid.path_free`.

Statuses: ``ok``; ``no_path`` (proven: the footprint centre cannot reach the goal, no sequence of footprint
poses connects them (:mod:`namo_bt.planning.pose_space`), or the lattice search was exhausted); ``timeout``
(the search's expansion budget, or the wall-clock safety net ``time_limit``, ran out before a path or a
proof was found; with the budget this is reproducible); ``invalid_start`` /
``invalid_goal`` (footprint in collision or out of bounds). Per-grid caches (distance field, heuristic)
make repeated queries on one grid cheaper; build a new grid (or :meth:`OccupancyGrid.with_polygons`)
when the world changes.
"""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from namo_bt.geometry import Pose2, wrap_angle
from namo_bt.planning.cancel import CancelChecker
from namo_bt.planning.grid import OccupancyGrid

if TYPE_CHECKING:
    from namo_bt.planning.hybrid_astar import SearchConfig

PLANNERS = ("hybrid-astar", "ompl")
STATUSES = ("ok", "no_path", "timeout", "invalid_start", "invalid_goal")
#: Check budget of the seeded OMPL fallback after Hybrid A* used up its expansion budget.
FALLBACK_CHECKS = 3000
#: Density contract of returned paths.
MAX_PATH_STEP = 0.25
MAX_PATH_ROT = math.radians(15.0)


@dataclass
class NavResult:
    """Outcome of one navigation query."""

    status: str
    path: list[Pose2] = field(default_factory=list)
    length: float = math.inf
    time_s: float = 0.0
    planner: str = ""
    expansions: int = 0
    reason: str = ""

    @property
    def ok(self) -> bool:
        return self.status == "ok"


def path_length(path: Sequence[Pose2]) -> float:
    """xy length of a pose sequence."""
    return float(sum(a.distance_to(b) for a, b in zip(path[:-1], path[1:], strict=True)))


def poses_from_array(arr: np.ndarray) -> list[Pose2]:
    """(N, 3) x, y, yaw rows as poses, yaw wrapped to [-pi, pi)."""
    yaw = np.mod(arr[:, 2] + np.pi, 2.0 * np.pi) - np.pi
    return [Pose2(x, y, t) for x, y, t in zip(arr[:, 0].tolist(), arr[:, 1].tolist(), yaw.tolist(), strict=True)]


def plan_path(grid: OccupancyGrid, start: Pose2, goal: Pose2, footprint: tuple[float, float], margin: float, *,
              planner: str = "hybrid-astar", time_limit: float = 2.0, seed: int = 0,
              max_expansions: int | None = None, cancel: CancelChecker | None = None,
              search: Sequence[SearchConfig] | None = None) -> NavResult:
    """Plan a collision-free path from ``start`` to exactly ``goal`` (see :func:`plan_between`).

    A start or goal that is collision-free but inside the margin is left (entered) along the short
    margin-relaxed motion of :func:`~namo_bt.planning.escape.escape_path`; the rest keeps the margin.
    """
    if planner not in PLANNERS:
        raise ValueError(f"unknown planner '{planner}' (choose from {', '.join(PLANNERS)})")
    from namo_bt.planning.escape import STUCK_TOLERANCE

    lead, start_used = _relaxed_end(grid, start, footprint, margin, STUCK_TOLERANCE)
    tail, goal_used = _relaxed_end(grid, goal, footprint, margin, 0.0)
    if lead is None:
        return NavResult("invalid_start", planner=planner, reason=_no_way_out("start", start, margin))
    if tail is None:
        return NavResult("invalid_goal", planner=planner, reason=_no_way_out("goal", goal, margin))
    res = plan_between(grid, start_used, goal_used, footprint, margin, planner=planner, time_limit=time_limit,
                       seed=seed, max_expansions=max_expansions, cancel=cancel, search=search)
    if not res.ok or (len(lead) == 1 and len(tail) == 1):
        return res
    path = lead[:-1] + res.path + tail[::-1][1:]
    return NavResult("ok", path, path_length(path), res.time_s, planner, res.expansions, res.reason)


def _relaxed_end(grid: OccupancyGrid, pose: Pose2, footprint: tuple[float, float], margin: float,
                 tolerance: float) -> tuple[list[Pose2] | None, Pose2]:
    """([pose], pose) when ``pose`` keeps the margin (or is in collision: the planner reports that);
    (escape motion, its end) when it is inside the margin or overlaps by at most ``tolerance`` m;
    (None, pose) when no motion leads out."""
    from namo_bt.planning.escape import escape_path, inside_margin

    if not inside_margin(grid, pose, footprint, margin, tolerance):
        return [pose], pose
    way = escape_path(grid, pose, footprint, margin, tolerance)
    return (None, pose) if way is None else (way, way[-1])


def _no_way_out(label: str, pose: Pose2, margin: float) -> str:
    return (f"{label} pose {pose.as_deg_list()} is collision-free but inside the {margin:g} m safety margin, "
            "and no short turn-and-drive motion leads out of it")


def plan_between(grid: OccupancyGrid, start: Pose2, goal: Pose2, footprint: tuple[float, float], margin: float,
                 *, planner: str = "hybrid-astar", time_limit: float = 2.0, seed: int = 0,
                 max_expansions: int | None = None, cancel: CancelChecker | None = None,
                 search: Sequence[SearchConfig] | None = None) -> NavResult:
    """Plan a collision-free path from ``start`` to exactly ``goal`` for the footprint grown by ``margin``.

    Hybrid A* is bounded by expansion budgets (default: its passes' own; ``max_expansions`` caps them all),
    so the same call gives the same result on a busy or an idle machine; ``time_limit`` is a safety net.
    With the default budgets, a Hybrid A* query that runs out of budget falls back to OMPL seeded with
    ``seed`` and bounded by a check budget (also reproducible). ``cancel`` (see
    :mod:`namo_bt.planning.cancel`) stops either planner with :class:`~namo_bt.planning.cancel.PlanningCancelled`.
    ``search``: the Hybrid A* passes (default: its coarse and fine ones, ``namo_bt.planning.settings``).
    """
    if planner not in PLANNERS:
        raise ValueError(f"unknown planner '{planner}' (choose from {', '.join(PLANNERS)})")
    t0 = time.perf_counter()
    if planner == "hybrid-astar":
        from namo_bt.planning.hybrid_astar import plan_hybrid_astar

        passes = {"configs": tuple(search)} if search else {}
        out = plan_hybrid_astar(grid, start, goal, footprint, margin, time_limit, max_expansions=max_expansions,
                                cancel=cancel, **passes)
        status, poses, expansions, reason = out.status, out.poses, out.expansions, out.reason
        if status == "timeout" and max_expansions is None and "budget" in reason:
            # the lattices missed a passage (or a long detour): a seeded, check-bounded OMPL run as the
            # complete-in-the-limit fallback; still a function of the inputs only
            from namo_bt.planning.ompl_planner import plan_ompl

            left = max(0.0, time_limit - (time.perf_counter() - t0))
            st2, poses2, _ = plan_ompl(grid, start, goal, footprint, margin, left, seed, max_checks=FALLBACK_CHECKS,
                                       cancel=cancel)
            if st2 == "ok":
                status, poses, reason = st2, poses2, ""
            else:
                reason += f"; sampling fallback found none within {FALLBACK_CHECKS} checks"
    else:
        from namo_bt.planning.ompl_planner import plan_ompl

        status, poses, reason = plan_ompl(grid, start, goal, footprint, margin, time_limit, seed, cancel=cancel)
        expansions = 0
    elapsed = time.perf_counter() - t0
    if status != "ok":
        return NavResult(status, [], math.inf, elapsed, planner, expansions, reason)
    path = poses_from_array(poses)
    path[0] = start
    path[-1] = goal
    return NavResult("ok", path, path_length(path), elapsed, planner, expansions, "")


def check_density(path: Sequence[Pose2], max_step: float = MAX_PATH_STEP, max_rot: float = MAX_PATH_ROT) -> bool:
    """True when consecutive poses differ by at most ``max_step`` (m) and ``max_rot`` (rad)."""
    for a, b in zip(path[:-1], path[1:], strict=True):
        if a.distance_to(b) > max_step + 1e-9 or abs(wrap_angle(b.yaw - a.yaw)) > max_rot + 1e-9:
            return False
    return True


@dataclass
class QueryTiming:
    """Repeated-query timing of one planner on one query (for the benchmarks)."""

    planner: str
    status: str
    median_s: float
    min_s: float
    max_s: float
    length: float
    repeats: int
    expansions: int = 0
    cpu_median_s: float = 0.0     # process CPU time: less sensitive than wall time to a shared machine


def time_queries(grid: OccupancyGrid, start: Pose2, goal: Pose2, footprint: tuple[float, float], margin: float,
                 *, planner: str = "hybrid-astar", repeats: int = 5, time_limit: float = 2.0, seed: int = 0,
                 fresh_grid: bool = True) -> QueryTiming:
    """Run the same query ``repeats`` times and report median/min/max wall time and the path length.

    With ``fresh_grid`` every repeat runs on a copy of the grid, so per-grid caches (distance transform,
    heuristic) are rebuilt and counted, as for a query in a newly changed world.
    """
    times: list[float] = []
    cpu: list[float] = []
    res = None
    for _ in range(max(1, repeats)):
        g = grid.fresh_copy() if fresh_grid else grid
        t0, c0 = time.perf_counter(), time.process_time()
        res = plan_path(g, start, goal, footprint, margin, planner=planner, time_limit=time_limit, seed=seed)
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    assert res is not None
    return QueryTiming(planner, res.status, statistics.median(times), min(times), max(times), res.length,
                       len(times), res.expansions, statistics.median(cpu))
