"""OMPL 2.0 backend for navigation queries (SE(2) space, RRTConnect or BIT*, path simplification).

Used as a second, independent planner: states are checked with the same occupancy grid footprint test, and
motions with the same densification as :meth:`OccupancyGrid.path_free`, so an OMPL path that OMPL accepts
also passes ``path_free``. A sampling planner cannot prove that no path exists; when it finds none within
its effort budget (``max_checks`` state + motion checks; seeded, so reproducible) or the wall-clock safety
net the status is ``timeout``. Uniform sampling rarely threads a door only ~10 cm wider than
the footprint within a second or two; Hybrid A* is the planner for such queries, OMPL the cross-check. Optionally (default on) a cheap necessary condition (the
footprint centre must have clearance of at least half the short side along the way) proves ``no_path``.
"""

from __future__ import annotations

import time

import numpy as np

from namo_bt.geometry import Pose2
from namo_bt.planning.cancel import CancelChecker, check_cancel
from namo_bt.planning.grid import MAX_ROT_STEP, OccupancyGrid, centre_connected, densify_poses

_OMPL = None


def _ompl():
    """Import OMPL lazily (it is slow to import) and silence its info logging."""
    global _OMPL
    if _OMPL is None:
        from ompl import base as ob
        from ompl import geometric as og
        from ompl import util as ou

        ou.setLogLevel(ou.LOG_NONE)
        _OMPL = (ob, og, ou)
    return _OMPL


def _make_motion_validator(ob, si, grid: OccupancyGrid, footprint, margin, step: float, rot: float,
                           checks: list[int]):
    class GridMotionValidator(ob.MotionValidator):
        """Checks a straight SE(2) motion with the grid's densified footprint test."""

        def checkMotion(self, s1, s2) -> bool:  # noqa: N802 (OMPL's name)
            checks[0] += 1
            a = Pose2(s1.getX(), s1.getY(), s1.getYaw())
            b = Pose2(s2.getX(), s2.getY(), s2.getYaw())
            dense = densify_poses([a, b], step, rot)
            return grid.all_free(dense, footprint, margin)

    return GridMotionValidator(si)


def plan_ompl(grid: OccupancyGrid, start: Pose2, goal: Pose2, footprint: tuple[float, float], margin: float,
              time_limit: float, seed: int = 0, planner: str = "rrtconnect", precheck: bool = True,
              max_checks: int = 40000, cancel: CancelChecker | None = None) -> tuple[str, np.ndarray, str]:
    """Solve one query with OMPL; returns (status, dense (N, 3) poses, reason). ``cancel`` ends the solve
    through its termination condition and then raises :class:`~namo_bt.planning.cancel.PlanningCancelled`."""
    check_cancel(cancel, "OMPL")
    ob, og, ou = _ompl()          # the first import is one ~30-50 ms call
    check_cancel(cancel, "OMPL")
    if not grid.footprint_free(start, footprint, margin):
        return "invalid_start", np.zeros((0, 3)), f"start pose {start.as_deg_list()} is in collision or out of bounds"
    if not grid.footprint_free(goal, footprint, margin):
        return "invalid_goal", np.zeros((0, 3)), f"goal pose {goal.as_deg_list()} is in collision or out of bounds"
    shp = grid.shape_for(footprint, margin)
    if precheck and not centre_connected(grid, start, goal, shp.minor):
        return "no_path", np.zeros((0, 3)), ("the goal is not reachable: no free corridor wide enough for "
                                             "the footprint connects start and goal")
    check_cancel(cancel, "OMPL")
    ou.RNG.setSeed(int(seed) + 1)   # OMPL rejects seed 0
    step = grid.resolution
    rot = min(MAX_ROT_STEP, grid.resolution / shp.corner_radius)

    space = ob.SE2StateSpace()
    bounds = ob.RealVectorBounds(2)
    xmin, ymin, xmax, ymax = grid.bounds
    bounds.setLow(0, xmin)
    bounds.setLow(1, ymin)
    bounds.setHigh(0, xmax)
    bounds.setHigh(1, ymax)
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)
    si = ss.getSpaceInformation()

    checks = [0]      # state and motion checks so far: the effort budget

    def valid(s) -> bool:
        checks[0] += 1
        return grid.footprint_free(Pose2(s.getX(), s.getY(), s.getYaw()), footprint, margin)

    ss.setStateValidityChecker(valid)
    validator = _make_motion_validator(ob, si, grid, footprint, margin, step, rot, checks)
    si.setMotionValidator(validator)
    s0 = space.allocState()
    s0.setXY(start.x, start.y)
    s0.setYaw(start.yaw)
    s1 = space.allocState()
    s1.setXY(goal.x, goal.y)
    s1.setYaw(goal.yaw)
    ss.setStartAndGoalStates(s0, s1)
    if planner == "bitstar":
        pl = og.BITstar(si)
        pl.setStopOnSolnImprovement(True)
    elif planner == "rrtconnect":
        pl = og.RRTConnect(si)
        pl.setRange(2.0)
    else:
        raise ValueError(f"unknown OMPL planner '{planner}' (rrtconnect, bitstar)")
    ss.setPlanner(pl)
    objective = ob.PathLengthOptimizationObjective(si)
    objective.setCostThreshold(ob.Cost(1e12))   # any path satisfies it: stop at the first solution
    ss.setOptimizationObjective(objective)
    # effort-bounded: the seeded planner stops after the same number of checks on any machine; the
    # wall clock is only a safety net
    deadline = time.perf_counter() + float(time_limit)
    budget = int(max_checks)
    stop = cancel or (lambda: False)
    ptc = ob.PlannerTerminationCondition(lambda: checks[0] >= budget or time.perf_counter() > deadline or stop())
    result = ss.solve(ptc)
    check_cancel(cancel, "OMPL")
    if result != ob.PlannerStatus.EXACT_SOLUTION:
        why = f"its budget of {budget} checks" if checks[0] >= budget else f"the time limit of {time_limit:g} s"
        return "timeout", np.zeros((0, 3)), (f"OMPL {planner} found no path within {why} "
                                             f"({result.asString()})")
    path = og.PathGeometric(ss.getSolutionPath())
    simplifier = og.PathSimplifier(si)
    simplifier.simplifyMax(path)
    states = [Pose2(s.getX(), s.getY(), s.getYaw()) for s in path.getStates()]
    states[0], states[-1] = start, goal
    dense = densify_poses(states, step, rot)
    if not grid.all_free(dense, footprint, margin):
        return "no_path", np.zeros((0, 3)), "OMPL returned a path that fails the grid check"
    return "ok", dense, ""
