"""OMPL backend: agrees with Hybrid A* on feasibility, returns collision-free dense paths, is seeded."""

from __future__ import annotations

import math

import pytest
from shapely.geometry import box
from shapely.ops import unary_union

from namo_bt.geometry import Pose2
from namo_bt.planning.grid import OccupancyGrid
from namo_bt.planning.navigation import check_density, path_length, plan_path
from namo_bt.planning.ompl_planner import SHALLOW, plan_ompl

FOOTPRINT = (0.9, 0.6)
MARGIN = 0.05


def gap_grid(gap: float) -> OccupancyGrid:
    lo, hi = 2.0 - gap / 2, 2.0 + gap / 2
    return OccupancyGrid.from_polygons((0, 0, 8, 4), [box(3.9, 0, 4.1, lo), box(3.9, hi, 4.1, 4)], 0.05)


def corridor(width: float) -> OccupancyGrid:
    free = unary_union([box(0, 0, 4, width), box(4 - width, 0, 4, 6)])
    return OccupancyGrid.from_polygons((0, 0, 6, 6), [box(0, 0, 6, 6).difference(free)], 0.05)


QUERIES = {
    # (uniform sampling rarely threads the 0.8 m gap used for Hybrid A* within a test's time budget)
    "gap-1.0-fits": (gap_grid(1.0), Pose2(1.0, 1.0, math.pi / 2), Pose2(7.0, 3.0, 0.0), True),
    "gap-0.55-blocked": (gap_grid(0.55), Pose2(1.0, 1.0, 0.0), Pose2(7.0, 3.0, 0.0), False),
    "open-room": (OccupancyGrid.empty((0, 0, 8, 4)), Pose2(1.0, 1.0, 3.0), Pose2(7.0, 3.0, -3.0), True),
    "corner-1.3-fits": (corridor(1.3), Pose2(0.8, 0.65, 0.0), Pose2(3.35, 5.2, math.pi / 2), True),
    "corner-0.8-too-tight": (corridor(0.8), Pose2(0.8, 0.4, 0.0), Pose2(3.6, 5.2, math.pi / 2), False),
}


@pytest.mark.parametrize("name", sorted(QUERIES))
def test_ompl_agrees_with_hybrid_astar_on_feasibility(name):
    grid, start, goal, feasible = QUERIES[name]
    astar = plan_path(grid, start, goal, FOOTPRINT, MARGIN, time_limit=10.0)
    ompl = plan_path(grid, start, goal, FOOTPRINT, MARGIN, planner="ompl", time_limit=5.0 if feasible else 1.0,
                     seed=1)
    assert astar.ok == feasible, astar.reason
    assert ompl.ok == feasible, ompl.reason
    assert ompl.planner == "ompl"
    if feasible:
        assert ompl.path[0] == start and ompl.path[-1] == goal
        assert check_density(ompl.path)
        assert grid.path_free(ompl.path, FOOTPRINT, MARGIN)
        assert ompl.length == pytest.approx(path_length(ompl.path))
        # both are sensible routes: neither wildly longer than the other
        assert ompl.length < 2.0 * astar.length + 1.0 and astar.length < 2.0 * ompl.length + 1.0
    else:
        assert ompl.status in ("no_path", "timeout") and ompl.path == []


def test_ompl_without_the_reachability_precheck_times_out_on_an_infeasible_query():
    grid, start, goal, _ = QUERIES["gap-0.55-blocked"]
    status, poses, reason = plan_ompl(grid, start, goal, FOOTPRINT, MARGIN, time_limit=0.3, seed=0, precheck=False)
    assert status == "timeout" and len(poses) == 0 and "no path" in reason


def test_ompl_is_deterministic_for_a_seed_and_types_invalid_queries():
    grid, start, goal, _ = QUERIES["corner-1.3-fits"]
    a = plan_path(grid, start, goal, FOOTPRINT, MARGIN, planner="ompl", seed=7, time_limit=10.0)
    b = plan_path(grid, start, goal, FOOTPRINT, MARGIN, planner="ompl", seed=7, time_limit=10.0)
    assert a.ok and a.path == b.path
    blocked = Pose2(5.0, 0.5, 0.0)
    assert plan_path(grid, blocked, goal, FOOTPRINT, MARGIN, planner="ompl").status == "invalid_start"
    assert plan_path(grid, start, blocked, FOOTPRINT, MARGIN, planner="ompl").status == "invalid_goal"


def test_ompl_bitstar_variant_finds_a_valid_path():
    grid, start, goal, _ = QUERIES["open-room"]
    status, poses, _ = plan_ompl(grid, start, goal, FOOTPRINT, MARGIN, time_limit=2.0, seed=3, planner="bitstar")
    assert status == "ok"
    path = [Pose2(*p) for p in poses]
    assert grid.path_free(path, FOOTPRINT, MARGIN)


def test_ompl_paths_are_drivable_turns_on_the_spot_and_shallow_drives():
    """A tracked base cannot slide sideways: every step of an OMPL path turns on the spot or moves within
    SHALLOW of its heading (forwards or backwards) at both ends. OMPL's own SE(2) motions slide x, y and
    yaw together (the against_wall-16002 fallback path went 2 m east while turning 117 degrees, and the
    follower stalled against the wall)."""
    def undrivable_steps(poses) -> int:
        bad = 0
        for (x0, y0, t0), (x1, y1, t1) in zip(poses[:-1], poses[1:], strict=True):
            if math.hypot(x1 - x0, y1 - y0) < 1e-9:
                continue                                         # a turn on the spot
            heading = math.atan2(y1 - y0, x1 - x0)
            off = [min(abs(math.remainder(heading - t, 2 * math.pi)),
                       abs(math.remainder(heading - t + math.pi, 2 * math.pi))) for t in (t0, t1)]
            bad += max(off) > SHALLOW + 1e-6
        return bad

    sliding = 0
    for name in ("open-room", "gap-1.0-fits", "corner-1.3-fits"):
        grid, start, goal, _ = QUERIES[name]
        for drivable in (True, False):
            status, poses, reason = plan_ompl(grid, start, goal, FOOTPRINT, MARGIN, time_limit=5.0, seed=1,
                                              drivable=drivable)
            assert status == "ok", reason
            assert grid.all_free(poses, FOOTPRINT, MARGIN)
            if drivable:
                assert undrivable_steps(poses) == 0, name
            else:
                sliding += undrivable_steps(poses)
    assert sliding > 0                                           # the check can fail: SE(2) paths do slide
