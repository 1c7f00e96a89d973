"""The phases around a push: approach a pre-contact pose, make contact, back off, retreat, switch face.

Each phase is a small state machine with ``tick(obs) -> PhaseTick``: it reads one
:class:`~namo_bt.skills.link.Observation` and returns one command for the next control period with a
:class:`py_trees.common.Status`. Nothing here talks to a backend, sleeps or blocks: navigation planning
runs in a worker thread unless ``PushConfig.async_planning`` is off (reproducible lock-step runs).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import replace
from enum import StrEnum

from namo_bt.skills.drive import PathFollower
from namo_bt.skills.link import Observation, observed_scene
from namo_bt.skills.push_geometry import (
    box_clearance,
    free_backing_distance,
    pre_contact_pose,
    pusher_depth,
    pusher_lateral_error,
)
from namo_bt.skills.push_task import PhaseTick, PushTask, failed, ready_posture, stow_command, succeeded
from namo_bt.skills.push_tracker import PusherTracker
from py_trees.common import Status

from namo_bt.contact import ContactMode
from namo_bt.geometry import Pose2
from namo_bt.planning.grid import OccupancyGrid, densify_poses
from namo_bt.planning.navigation import NavResult, plan_path
from namo_bt.robot_model import ARM_STOW
from namo_bt.scene import Scene
from namo_bt.transport.messages import Command

PLANNER_POOL = ThreadPoolExecutor(max_workers=1, thread_name_prefix="namo-skill-planner")


def _planned(fn, *args) -> Future:
    """``fn(*args)`` run inline, as an already completed future (lock-step runs plan synchronously)."""
    done: Future = Future()
    done.set_result(fn(*args))
    return done


class ApproachPhase:
    """Drive collision-free (box as an obstacle) to the pre-contact pose of ``mode`` and stop there.

    When no path reaches that pose at any stand-off variant (``PushConfig.standoff_steps``), the
    ``alternatives`` are tried in turn; ``mode`` ends as the one used.
    """

    def __init__(self, task: PushTask, mode: ContactMode, standoff: float | None = None,
                 position_tolerance: float = 0.05, alternatives: Sequence[ContactMode] = ()) -> None:
        self.task = task
        self.mode = mode
        self.fallbacks = [m for m in dict.fromkeys(alternatives) if m != mode]
        self.standoff = task.config.standoff if standoff is None else standoff
        self.tolerance = position_tolerance
        self.goal: Pose2 | None = None
        self.follower: PathFollower | None = None
        self._future: Future | None = None

    def cancel(self) -> None:
        if self._future is not None:
            self._future.cancel()

    def _plan(self, world: Scene, start: Pose2) -> tuple[NavResult, Pose2]:
        """Plan to the pre-contact pose; a robot that starts touching an obstacle first reverses straight
        back (the way it came in) to the nearest free pose, and the reverse leg is prepended to the path."""
        grid = OccupancyGrid.from_scene(world)
        res, goal = self._plan_from(world, grid, start)
        if res.status != "invalid_start":
            return res, goal
        for d in self.task.config.start_backoff_steps:
            backed = start.compose(-d, 0.0)
            if not grid.footprint_free(backed, world.robot.footprint, 0.0):
                continue  # (the leg itself starts in contact, so only its end is checked)
            res_b, goal_b = self._plan_from(world, grid, backed)
            if res_b.ok:
                reverse_leg = [Pose2(*row) for row in densify_poses([start, backed], self.task.config.reverse_leg_step,
                                                                    self.task.config.reverse_leg_yaw_step)]
                return replace(res_b, path=[*reverse_leg[:-1], *res_b.path], length=res_b.length + d), goal_b
        return res, goal

    def _plan_from(self, world: Scene, grid: OccupancyGrid, start: Pose2) -> tuple[NavResult, Pose2]:
        cfg = self.task.config
        box = world.movable_by_id(self.task.box_id).pose
        last: NavResult | None = None
        goal = pre_contact_pose(self.task, box, self.mode, self.standoff)
        for extra in cfg.standoff_steps:
            goal = pre_contact_pose(self.task, box, self.mode, self.standoff + extra)
            for margin in (cfg.nav_margin, cfg.nav_margin_fallback, 0.0):
                res = plan_path(grid, start, goal, world.robot.footprint, margin, planner=cfg.planner,
                                time_limit=cfg.plan_time_limit, search=cfg.search or None)
                if res.ok:
                    return res, goal
                last = res
        assert last is not None
        return last, goal

    def _start_planning(self, obs: Observation) -> None:
        world = observed_scene(self.task.scene, obs)
        if self.task.config.async_planning:
            self._future = PLANNER_POOL.submit(self._plan, world, obs.base)
        else:
            self._future = _planned(self._plan, world, obs.base)

    def _take_plan(self, obs: Observation) -> PhaseTick | None:
        """Use a finished plan: start following it (None), try the next fallback mode, or fail."""
        task = self.task
        res, goal = self._future.result()
        if not res.ok and self.fallbacks:
            failed_mode, self.mode = self.mode, self.fallbacks.pop(0)
            task.note(obs, f"approach {failed_mode}: no path to its pre-contact pose ({res.status}); trying {self.mode}")
            self._future = None
            return PhaseTick(stow_command())
        if not res.ok:
            return failed(f"no collision-free path to the {self.mode} pre-contact pose: {res.status} "
                          f"{res.reason}".strip())
        self.goal = goal
        task.note(obs, f"approach {self.mode}: path of {res.length:.2f} m")
        follow = replace(task.config.follow, position_tolerance=self.tolerance)
        self.follower = PathFollower(res.path, follow, task.geometry)
        return None

    def tick(self, obs: Observation) -> PhaseTick:
        task = self.task
        if self.follower is None:
            if self._future is None:
                self._start_planning(obs)
            if not self._future.done():
                return PhaseTick(stow_command())
            refusal = self._take_plan(obs)
            if refusal is not None:
                return refusal
        step = self.follower.command(obs.base)
        # unfold the arm into the pushing posture on the last stretch (the pad stays clear of the face)
        ready = task.pusher.uses_arm and step.distance_to_end < task.config.ready_distance
        arm = ready_posture(task.geometry) if ready else tuple(ARM_STOW)
        if step.done:
            return succeeded(Command(0.0, 0.0, arm), f"at the pre-contact pose of {self.mode}")
        if self.follower.stalled(obs.time, obs.base):
            return failed("approach stalled (blocked?)")
        return PhaseTick(Command(step.left, step.right, arm))


class ContactPhase:
    """Bring the pusher onto the anchor of ``mode`` and confirm contact (touch reported or the box moved,
    the pusher's surface at the face and on the anchor; thresholds ``PushConfig.contact_*``)."""

    def __init__(self, task: PushTask, mode: ContactMode, tracker: PusherTracker | None = None) -> None:
        self.task = task
        self.mode = mode
        self.tracker = tracker or PusherTracker(task)
        self._t0: float | None = None
        self._depth0 = 0.0
        self._box0: Pose2 | None = None

    def _in_contact(self, obs: Observation, box: Pose2, depth: float, lateral: float) -> bool:
        cfg = self.task.config
        touching = self.task.box_id in obs.state.contacts
        moved = self._box0 is not None and box.distance_to(self._box0) > cfg.contact_box_moved
        return depth > cfg.contact_depth and (touching or moved) and lateral < cfg.contact_lateral

    def tick(self, obs: Observation) -> PhaseTick:
        task, cfg = self.task, self.task.config
        box = task.box_pose(obs)
        depth = pusher_depth(task, obs, box, self.mode)
        if self._t0 is None:
            self._t0 = obs.time
            self._depth0 = max(cfg.contact_start_depth, min(depth, 0.0))
            self._box0 = box
            self.tracker.reset()
        t = obs.time - self._t0
        lateral = pusher_lateral_error(task, obs, box, self.mode)
        if self._in_contact(obs, box, depth, lateral):
            return succeeded(self.tracker.command(obs, box, self.mode, cfg.press_depth, 0.0), f"contact on {self.mode}")
        if t > cfg.contact_timeout:
            return failed(f"no contact on {self.mode} within {cfg.contact_timeout:g} s (depth {depth:+.3f} m)")
        ref = min(cfg.press_depth, self._depth0 + cfg.contact_speed * t)
        # hold the pusher in front of the face until it sits on the anchor laterally
        if lateral > cfg.contact_align_lateral:
            ref = min(ref, cfg.contact_align_depth)
        return PhaseTick(self.tracker.command(obs, box, self.mode, ref, 0.0))


class BackOffPhase:
    """Drive straight backward with the arm stowed: ``clearance`` m from the box, or ``distance`` m travelled,
    but never nearer anything behind than the safety margin (:func:`free_backing_distance`, decided when
    the phase starts): with no room behind it stops short and succeeds, and the next plan starts there."""

    #: how far beyond ``clearance`` a back-off by clearance may need to travel (m): the room looked for
    CLEARANCE_TRAVEL = 0.5

    def __init__(self, task: PushTask, clearance: float | None = None, distance: float | None = None,
                 timeout: float | None = None) -> None:
        self.task = task
        self.clearance = clearance
        self.distance = distance
        self.timeout = task.config.backoff_timeout if timeout is None else timeout
        self._start: Pose2 | None = None
        self._t0 = 0.0
        self._room = math.inf          # how far it may back (m), from the world when it starts

    def _done(self, obs: Observation, travelled: float) -> bool:
        if self.distance is not None and travelled >= self.distance:
            return True
        return self.clearance is not None and self.task.box_id in obs.boxes and \
            box_clearance(self.task, obs, self.task.box_pose(obs)) >= self.clearance

    def tick(self, obs: Observation) -> PhaseTick:
        if self._start is None:
            self._start, self._t0 = obs.base, obs.time
            wanted = self.distance if self.distance is not None else (self.clearance or 0.0) + self.CLEARANCE_TRAVEL
            self._room = free_backing_distance(self.task, obs, wanted)
        travelled = obs.base.distance_to(self._start)
        if self._done(obs, travelled):
            return succeeded(stow_command(), f"backed off {travelled:.2f} m")
        if travelled >= self._room:
            return succeeded(stow_command(), f"backed off {travelled:.2f} m (no more room behind)")
        if obs.time - self._t0 > self.timeout:
            return failed(f"could not back off (travelled {travelled:.2f} m)")
        v = -self.task.config.backoff_speed
        return PhaseTick(stow_command(v, v))


class RetreatPhase(BackOffPhase):
    """Back away ``distance`` m from the pushed object with the arm stowed."""

    def __init__(self, task: PushTask, distance: float = 0.4, timeout: float | None = None) -> None:
        super().__init__(task, distance=distance,
                         timeout=task.config.retreat_timeout if timeout is None else timeout)


class SwitchStage(StrEnum):
    """The steps of a contact switch, in order."""

    BACKOFF = "backoff"
    REPOSITION = "reposition"
    CONTACT = "contact"


class SwitchPhase:
    """Contact switch: disengage, back off, drive around the box to ``new_mode``'s face, re-contact.

    When no collision-free path reaches ``new_mode``'s pre-contact pose (at any stand-off variant), the
    ``alternatives`` are tried in order (e.g. the other anchors of the face, ranked by the Eq. 14 cost)
    before the switch fails; ``mode`` is the one finally used.
    """

    def __init__(self, task: PushTask, new_mode: ContactMode, tracker: PusherTracker | None = None,
                 alternatives: Sequence[ContactMode] = ()) -> None:
        self.task = task
        self.mode = new_mode
        self.fallbacks = [m for m in dict.fromkeys(alternatives) if m != new_mode]
        self.unreachable: list[ContactMode] = []    # modes given up for want of a path to their pre-contact
        self.tracker = tracker or PusherTracker(task)
        self.stage = SwitchStage.BACKOFF
        self.current: BackOffPhase | ApproachPhase | ContactPhase = BackOffPhase(task, clearance=task.config.backoff)
        self.start_box: Pose2 | None = None         # the box pose when the switch began (a segment's start)

    def cancel(self) -> None:
        if isinstance(self.current, ApproachPhase):
            self.current.cancel()

    def tick(self, obs: Observation) -> PhaseTick:
        if self.start_box is None:
            self.start_box = obs.boxes.get(self.task.box_id)
        out = self.current.tick(obs)
        if out.status == Status.FAILURE and self.stage == SwitchStage.REPOSITION and self.fallbacks:
            failed_mode, self.mode = self.mode, self.fallbacks.pop(0)
            self.unreachable.append(failed_mode)
            self.task.note(obs, f"switch to {failed_mode} impossible ({out.reason}); trying {self.mode}")
            self.current = ApproachPhase(self.task, self.mode)
            return PhaseTick(out.command)
        if out.status == Status.FAILURE:
            return PhaseTick(out.command, Status.FAILURE, f"switch to {self.mode}: {self.stage.value}: {out.reason}")
        if out.status == Status.RUNNING:
            return out
        if self.stage == SwitchStage.BACKOFF:
            self.stage, self.current = SwitchStage.REPOSITION, ApproachPhase(self.task, self.mode)
        elif self.stage == SwitchStage.REPOSITION:
            self.stage, self.current = SwitchStage.CONTACT, ContactPhase(self.task, self.mode, self.tracker)
        else:
            return succeeded(out.command, f"switched to {self.mode}")
        return PhaseTick(out.command)


class Refusal:
    """A phase that fails at once (a goal that cannot start, e.g. the switch budget is spent)."""

    def __init__(self, reason: str) -> None:
        self.reason = reason
        self.mode: ContactMode | None = None

    def tick(self, obs: Observation) -> PhaseTick:
        return failed(self.reason)
