"""OMPL 2.0 backend for navigation queries (SE(2) space, RRTConnect or BIT*, path simplification).

Used as a second, independent planner: states are checked with the same occupancy grid footprint test, and
motions with the same densification as :meth:`OccupancyGrid.path_free`, so an OMPL path that OMPL accepts
also passes ``path_free``. A sampling planner cannot prove that no path exists; when it finds none within
its effort budget (``max_checks`` state + motion checks; seeded, so reproducible) or the wall-clock safety
net the status is ``timeout``. Uniform sampling rarely threads a door only ~10 cm wider than
the footprint within a second or two; Hybrid A* is the planner for such queries, OMPL the cross-check. Optionally (default on) a cheap necessary condition (the
footprint centre must have clearance of at least half the short side along the way) proves ``no_path``.

Motions are what a tracked (differential) base drives (``drivable``, the default): between two states
whose joining line stays within SHALLOW of the heading at both ends, the robot drives a gentle curve, the
biarc of :mod:`~namo_bt.planning.biarc` (a bend, or the S of a lane change), with its heading along the
curve; between any other two, it turns on the spot to the line (facing along it, or away from it when it
backs up, whichever turns less), drives straight, and turns on the spot to the second state's heading.
The curve is what is collision-checked: before, the heading was interpolated along the straight line, and
the base, which cannot slide sideways, drove another curve and arrived with another heading (12 degrees
off, facing a wall it then could not turn beside: against_wall-23001's approach). OMPL's own SE(2)
interpolation slides x, y and yaw together (2 m sideways while turning 117 degrees, say), which a tracked
base cannot follow; ``drivable=False`` keeps it (a cross-check of feasibility only).
"""

from __future__ import annotations

import math
import time

import numpy as np

from namo_bt.geometry import Pose2, wrap_angle
from namo_bt.planning.biarc import biarc_poses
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


#: A motion whose direction stays within this angle (rad) of the robot's heading (forward or backward) at
#: both ends is driven as it is, a gentle curve such as a lane change that the path follower tracks;
#: any other is made a turn on the spot, a straight drive and a turn on the spot.
SHALLOW = math.radians(20.0)


def _shallow(a: Pose2, b: Pose2, direction: float) -> bool:
    """Whether the travel ``direction`` a -> b is within SHALLOW of the heading axis at both ends."""
    return all(min(abs(wrap_angle(direction - t)), abs(wrap_angle(direction - t + math.pi))) <= SHALLOW
               for t in (a.yaw, b.yaw))


def drivable_poses(path: list[Pose2], step: float = 0.05) -> list[Pose2]:
    """``path`` with each motion between two poses made drivable by a tracked base: a shallow one (see
    SHALLOW) as the biarc between them, sampled every ``step`` m, else a turn on the spot, a straight drive
    (forward or backward, whichever needs less turning) and a turn on the spot (the corner poses inserted)."""
    out = [path[0]]
    for a, b in zip(path[:-1], path[1:], strict=True):
        if math.hypot(b.x - a.x, b.y - a.y) > 1e-9:
            ahead = math.atan2(b.y - a.y, b.x - a.x)
            curve = (biarc_poses(a, b, step, backward=math.cos(ahead - a.yaw) < 0.0)
                     if _shallow(a, b, ahead) else None)
            if curve is not None:
                out += curve
                continue
            behind = wrap_angle(ahead + math.pi)
            cost = {h: abs(wrap_angle(h - a.yaw)) + abs(wrap_angle(b.yaw - h)) for h in (ahead, behind)}
            heading = min(cost, key=cost.get)
            out += [Pose2(a.x, a.y, heading), Pose2(b.x, b.y, heading)]
        out.append(b)
    return out


def _make_motion_validator(ob, si, grid: OccupancyGrid, footprint, margin, step: float, rot: float,
                           checks: list[int], drivable: bool):
    class GridMotionValidator(ob.MotionValidator):
        """Checks a motion (drivable or straight SE(2)) with the grid's densified footprint test."""

        def checkMotion(self, s1, s2) -> bool:  # noqa: N802 (OMPL's name)
            checks[0] += 1
            way = [Pose2(s1.getX(), s1.getY(), s1.getYaw()), Pose2(s2.getX(), s2.getY(), s2.getYaw())]
            dense = densify_poses(drivable_poses(way, step) if drivable else way, step, rot)
            return grid.all_free(dense, footprint, margin)

    return GridMotionValidator(si)


def plan_ompl(grid: OccupancyGrid, start: Pose2, goal: Pose2, footprint: tuple[float, float], margin: float,
              time_limit: float, seed: int = 0, planner: str = "rrtconnect", precheck: bool = True,
              max_checks: int = 40000, cancel: CancelChecker | None = None, drivable: bool = True
              ) -> tuple[str, np.ndarray, str]:
    """Solve one query with OMPL; returns (status, dense (N, 3) poses, reason). ``cancel`` ends the solve
    through its termination condition and then raises :class:`~namo_bt.planning.cancel.PlanningCancelled`.
    ``drivable``: motions are turn, drive straight, turn (see the module's docstring)."""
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
    validator = _make_motion_validator(ob, si, grid, footprint, margin, step, rot, checks, drivable)
    si.setMotionValidator(validator)
    starts = _lead_ins(grid, start, footprint, margin, step, rot) if drivable else [start]
    goals = _lead_ins(grid, goal, footprint, margin, step, rot) if drivable else [goal]
    for p in starts:
        ss.addStartState(_state(space, p))
    targets = ob.GoalStates(si)
    for p in goals:
        targets.addState(_state(space, p))
    ss.setGoal(targets)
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
    found = og.PathGeometric(ss.getSolutionPath())
    raw = _poses_of(found, start, goal, starts, goals)
    path = og.PathGeometric(found)
    og.PathSimplifier(si).simplifyMax(path)
    # the simplifier may split a motion at an interpolated state, whose drivable pieces were never checked:
    # the simplified path is taken only when all of it passes the grid test, else the one the planner built
    for states in (_poses_of(path, start, goal, starts, goals), raw):
        dense = densify_poses(drivable_poses(states, step) if drivable else states, step, rot)
        if grid.all_free(dense, footprint, margin):
            return "ok", dense, ""
    return "no_path", np.zeros((0, 3)), "OMPL returned a path that fails the grid check"


#: Distances (m) along a start's or goal's heading at which a drivable search may also begin or end: a pose
#: beside a wall, where the robot cannot turn, is left and entered by a straight drive (Hybrid A* finds
#: those with its analytic shots; sampled states almost never lie on that line).
LEAD_DISTANCES = (0.25, 0.5, 0.75, 1.0, 1.5, 2.0)


def _lead_ins(grid: OccupancyGrid, pose: Pose2, footprint, margin: float, step: float, rot: float) -> list[Pose2]:
    """``pose`` and the poses LEAD_DISTANCES ahead of and behind it whose straight drive to it is free."""
    out = [pose]
    for sign in (1.0, -1.0):
        for d in LEAD_DISTANCES:
            p = pose.compose(sign * d, 0.0)
            if not grid.all_free(densify_poses([pose, p], step, rot), footprint, margin):
                break
            out.append(p)
    return out


def _state(space, pose: Pose2):
    s = space.allocState()
    s.setXY(pose.x, pose.y)
    s.setYaw(pose.yaw)
    return s


def _poses_of(path, start: Pose2, goal: Pose2, starts: list[Pose2], goals: list[Pose2]) -> list[Pose2]:
    """The states of an OMPL path as poses from exactly ``start`` to exactly ``goal``: the path begins at one
    of ``starts`` and ends at one of ``goals`` (the straight leads of :func:`_lead_ins`), which are joined."""
    states = [Pose2(s.getX(), s.getY(), s.getYaw()) for s in path.getStates()]
    first = min(starts, key=lambda p: p.distance_to(states[0]) + abs(wrap_angle(p.yaw - states[0].yaw)))
    last = min(goals, key=lambda p: p.distance_to(states[-1]) + abs(wrap_angle(p.yaw - states[-1].yaw)))
    states[0], states[-1] = first, last
    return ([start] if first is not start else []) + states + ([goal] if last is not goal else [])
