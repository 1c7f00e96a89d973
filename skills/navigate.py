"""``Navigate`` leaf: drive the base to the end of the route (or to ``goal``) collision-free.

The route in the blackboard was planned from the robot's start in the world after all relocations; the
robot is elsewhere by the time it navigates, so the leaf plans afresh from the measured base pose to the
route's last pose in the *observed* world (every box at its observed pose) and follows that path. If the
planner finds nothing, it follows the given route from its nearest pose instead, if that part of it is
still collision-free in the observed world (else FAILURE, and the tree replans).
SUCCESS: within the port tolerances of the goal. FAILURE: no route at all, the base stalled, or it kept
moving without getting closer to the goal for 30 s. The follower's and these thresholds are the
configuration's ``path_following`` and ``navigate`` namespaces (``--config``; PushConfig.follow / .navigate).
"""

from __future__ import annotations

import math
from concurrent.futures import Future
from dataclasses import replace

from namo_bt.skills.common import RobotSkill
from namo_bt.skills.drive import FollowParams, NavigateParams, PathFollower
from namo_bt.skills.link import Observation, observed_scene
from namo_bt.skills.push_phases import PLANNER_POOL
from namo_bt.skills.push_task import PhaseTick, stow_command
from py_trees.common import Status

from namo_bt.geometry import Pose2
from namo_bt.planning.cancel import CancelFlag
from namo_bt.planning.grid import OccupancyGrid
from namo_bt.planning.navigation import plan_path
from namo_bt.scene import Scene


class NavigatePhase:
    """Plan (in a worker thread) and follow a path to ``goal``."""

    def __init__(self, scene: Scene, goal: Pose2, route: list[Pose2], position_tolerance: float,
                 yaw_tolerance: float, search: tuple = (), follow: FollowParams | None = None,
                 settings: NavigateParams | None = None) -> None:
        self.scene, self.goal, self.route = scene, goal, list(route)
        self.params = replace(follow or FollowParams(), position_tolerance=position_tolerance,
                              yaw_tolerance=yaw_tolerance)
        self.settings = settings or NavigateParams()
        self.search = search                  # Hybrid A* passes (empty: the defaults; PushConfig.search)
        self.follower: PathFollower | None = None
        self._future: Future | None = None
        self._cancel = CancelFlag()           # set by cancel(): stops the planner call in the worker
        self._best = math.inf                 # shortest remaining path length seen so far ...
        self._best_time: float | None = None  # ... and when

    def cancel(self) -> None:
        self._cancel.set()
        if self._future is not None:
            self._future.cancel()

    def _plan(self, world: Scene, start: Pose2) -> list[Pose2]:
        grid = OccupancyGrid.from_scene(world)
        for margin in (self.settings.plan_margin, 0.0):
            res = plan_path(grid, start, self.goal, world.robot.footprint, margin,
                            time_limit=self.settings.plan_time_limit,
                            search=self.search or None,
                            cancel=self._cancel)
            if res.ok:
                return res.path
        if self.route:
            # the planned route from its nearest pose, but only where it is still free: following a stale
            # route into a box or a corner strands the robot, a FAILURE lets the tree replan
            nearest = min(range(len(self.route)), key=lambda i: self.route[i].distance_to(start))
            rest = self.route[nearest:]
            if grid.path_free(rest, world.robot.footprint, 0.0):
                return [start, *rest]
        return []

    def tick(self, obs: Observation) -> PhaseTick:
        if self.follower is None:
            if self._future is None:
                self._future = PLANNER_POOL.submit(self._plan, observed_scene(self.scene, obs), obs.base)
            if not self._future.done():
                return PhaseTick(stow_command())
            path = self._future.result()
            if not path:
                return PhaseTick(stow_command(), Status.FAILURE, "no path to the navigation goal")
            self.follower = PathFollower(path, self.params, self.scene.robot.geometry)
        step = self.follower.command(obs.base)
        if step.done:
            return PhaseTick(stow_command(), Status.SUCCESS, "at the goal")
        if self.follower.stalled(obs.time, obs.base):
            return PhaseTick(stow_command(), Status.FAILURE, "navigation stalled (blocked?)")
        watch = self.settings
        if self._best_time is None or step.distance_to_end < self._best - watch.progress_distance:
            self._best, self._best_time = min(self._best, step.distance_to_end), obs.time
        elif obs.time - self._best_time > watch.progress_time:
            # moving but getting nowhere (e.g. shuffling against a box): fail so that the tree replans
            return PhaseTick(stow_command(), Status.FAILURE,
                             f"navigation made no progress for {watch.progress_time:.0f} s "
                             f"({step.distance_to_end:.2f} m from the goal)")
        return PhaseTick(stow_command(step.left, step.right))


class NavigateSkill(RobotSkill):
    """Follow the route to its end."""

    def make_phase(self, obs: Observation) -> NavigatePhase:
        route = list(self.ports.get("route", None) or [])
        goal = route[-1] if route else self.ports.get("goal")
        if goal is None:
            raise ValueError(f"{self.name}: neither a route nor a goal on the blackboard")
        scene = self.scene()
        return NavigatePhase(scene, goal, route, float(self.ports.get("position_tolerance_m", 0.10)),
                             math.radians(float(self.ports.get("yaw_tolerance_deg", 10.0))),
                             search=self.push_config.search, follow=self.push_config.follow,
                             settings=self.push_config.navigate)
