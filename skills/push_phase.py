"""Pushing one face segment: follow the planned segment, or select modes online (Eq. 12-14).

:class:`PushPhase` starts in contact with ``mode`` and pushes the box through a
:class:`~namo_bt.segments.FaceSegment`'s object poses. Each tick it picks the pursuit target on the
segment, re-runs the mode selection toward it and tracks the anchor with the pad pressed into the face
(a feed-forward push speed that slows down near the target).

* A **planned** segment keeps its face (the planner checked the room for every switch); only the anchor
  is re-selected (a new anchor slides the pad along the face). An intermediate segment ends (SUCCESS) when
  its end is reached within ``segment_*_tolerance``, once the box has passed it, or when it stalls (the
  next segment takes over); the contact switch to the next segment is not done here but by the
  ``SwitchContact`` behaviour. A box farther than ``max_path_deviation`` from the planned path fails.
* The **final** segment ends at the relocation target. A box pushed past it is accepted within the
  planner's tolerance; otherwise the phase goes **online**: the :class:`OnlineSelector` may change face,
  and a face change runs a :class:`~namo_bt.skills.push_phases.SwitchPhase` inside this phase (logged in
  the task log and, by the push leaf, as a new ``contact_mode``). A segment without planned modes is
  online from the start.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from namo_bt.skills.link import Observation
from namo_bt.skills.push_geometry import (
    densify_object_path,
    forced_face_params,
    passed_segment_end,
    path_deviation,
    pursuit_index,
    push_target,
    pusher_lateral_error,
    switch_alternatives,
)
from namo_bt.skills.push_phases import SwitchPhase
from namo_bt.skills.push_task import PhaseTick, PushTask, failed, stow_command, succeeded
from namo_bt.skills.push_tracker import PusherTracker
from py_trees.common import Status

from namo_bt.contact import (
    ContactMode,
    ModeDecision,
    ModeSelectionParams,
    face_alignment_angle,
    mode_changed,
    select_mode,
)
from namo_bt.geometry import Pose2, wrap_angle
from namo_bt.segments import FaceSegment


@dataclass
class Progress:
    """Stall detection: the best score (distance to the target, heading weighted) and since when."""

    best: float = math.inf
    since: float | None = None

    def update(self, task: PushTask, t: float, score: float) -> bool:
        """False once the score has not improved by ``stall_progress`` for ``stall_time``."""
        cfg = task.config
        if self.since is None or score < self.best - cfg.stall_progress:
            self.best, self.since = min(score, self.best), t
            return True
        return t - self.since <= cfg.stall_time


class OnlineSelector:
    """The online face choice: Eq. 12 with a hold after each switch and memory of faces without room."""

    def __init__(self, task: PushTask) -> None:
        self.task = task
        self.switched_at: Pose2 | None = None
        self.unreachable: dict[str, Pose2] = {}    # face -> box pose where no path led to it

    def switched(self, box: Pose2, switch: SwitchPhase) -> None:
        """A switch ended at ``box``: hold its face a while; remember the faces it found no room at."""
        for m in switch.unreachable:
            if m.face != switch.mode.face:
                self.unreachable[m.face] = box
        self.switched_at = box

    def holding(self, box: Pose2, target: Pose2, face: str) -> bool:
        """Right after a switch, keep the new face until the box has moved a little, unless the target
        lies more than ``switch_hold_angle`` off its normal: online re-evaluation otherwise chatters between
        two faces whose costs are close (each switch costs seconds of driving around the box)."""
        ref, cfg = self.switched_at, self.task.config
        if ref is None:
            return False
        if box.distance_to(ref) >= cfg.switch_hold_distance or \
                abs(wrap_angle(box.yaw - ref.yaw)) >= cfg.switch_hold_yaw:
            self.switched_at = None
            return False
        e = np.array(box.to_local(target.x, target.y))
        return float(np.linalg.norm(e)) < 1e-6 or face_alignment_angle(e, face) < cfg.switch_hold_angle

    def face_unreachable(self, face: str, box: Pose2) -> bool:
        """True when a switch to ``face`` found no path and the box has hardly moved since."""
        where, cfg = self.unreachable.get(face), self.task.config
        if where is None:
            return False
        if box.distance_to(where) > cfg.unreachable_forget_distance or \
                abs(wrap_angle(box.yaw - where.yaw)) > cfg.unreachable_forget_yaw:
            del self.unreachable[face]
            return False
        return True

    def choose(self, box: Pose2, target: Pose2, dec: ModeDecision, current: ContactMode,
               keep: ModeSelectionParams, ref: Pose2) -> tuple[str, ContactMode]:
        """The change (``"none"`` / ``"slide"`` / ``"switch"``) and mode to push with for ``dec``; a face
        held after a switch, or one without room, is kept (its best anchor by ``keep``)."""
        pusher = self.task.pusher
        new_mode = pusher.restrict(dec.mode)
        change = mode_changed(replace(dec, mode=new_mode, face=new_mode.face), current)
        if change == "switch" and self.holding(box, target, current.face):
            return "none", current
        if change == "switch" and self.face_unreachable(new_mode.face, box):
            kept = select_mode(box, self.task.box_size, ref, current.face, forced_face_params(keep), current.anchor)
            new_mode = pusher.restrict(kept.mode)
            change = mode_changed(replace(kept, mode=new_mode, face=new_mode.face), current)
        return change, new_mode


class PushPhase:
    """Push the box through one face segment (see the module docstring)."""

    def __init__(self, task: PushTask, segment: FaceSegment, mode: ContactMode,
                 tracker: PusherTracker | None = None, start: Pose2 | None = None) -> None:
        if not segment.poses:
            raise ValueError("PushPhase needs a non-empty object path")
        self.task = task
        self.segment = segment
        self.path = list(segment.poses)
        self.mode = mode
        self.tracker = tracker or PusherTracker(task)
        self.planned = segment.planned
        self.online = OnlineSelector(task)
        self.switch: SwitchPhase | None = None        # an online switch in progress
        self.index = 0
        self.sliding = False
        self._slide_start = 0.0
        self.progress = Progress()
        #: where the box began the segment: given (the box when the switch onto it began) or the box at the
        #: first tick; the start of the planned polyline for the deviation check and of the densified path
        self._start: Pose2 | None = start
        self._densified = False
        cfg = task.config
        self.params = replace(cfg.mode_params, position_tolerance=cfg.position_tolerance,
                              yaw_tolerance=cfg.yaw_tolerance)
        if self.planned:
            self.params = forced_face_params(self.params)

    def cancel(self) -> None:
        if self.switch is not None:
            self.switch.cancel()

    def _end_params(self) -> ModeSelectionParams:
        """Selection parameters toward the segment end: its own tolerances unless it is the final one."""
        if self.segment.final:
            return self.params
        cfg = self.task.config
        return replace(self.params, position_tolerance=cfg.segment_position_tolerance,
                       yaw_tolerance=cfg.segment_yaw_tolerance)

    def _go_online(self) -> None:
        """Leave the plan: Eq. 12 chooses faces from here (the plan no longer fits the box)."""
        self.planned = False
        cfg = self.task.config
        self.params = replace(cfg.mode_params, position_tolerance=cfg.position_tolerance,
                              yaw_tolerance=cfg.yaw_tolerance)

    def _select(self, box: Pose2, target: Pose2, params: ModeSelectionParams) -> ModeDecision:
        return select_mode(box, self.task.box_size, target, self.mode.face, params, self.mode.anchor)

    def tick(self, obs: Observation) -> PhaseTick:
        box = self.task.box_pose(obs)
        if not self._densified:
            self._densified = True
            self._start = self._start or box
            if len(self.path) > 1:
                self.path = densify_object_path([self._start, *self.path], self.task.config.path_step)[1:]
        if self.switch is not None:
            return self._tick_switch(obs, box)
        near = self.task.bystanders.breach(self.task.scene, self.task.box_id, box, obs.boxes,
                                           self.task.config.bystander_guard)
        if near is not None:
            return failed(f"push stopped: the box came {100 * near[1]:.1f} cm from {near[0]}, a box that stays put")
        final_dec = self._select(box, self.path[-1], self._end_params())
        was_planned = self.planned
        outcome = self._segment_outcome(obs, box, final_dec)
        if outcome is not None:
            return outcome
        if was_planned and not self.planned:      # just went online: the final tolerances, any face
            final_dec = self._select(box, self.path[-1], self.params)
        if not self.progress.update(self.task, obs.time, self.task.config.progress_score(
                final_dec.distance, final_dec.yaw_error)):
            return failed(f"push stalled: object {final_dec.distance:.2f} m / "
                          f"{math.degrees(final_dec.yaw_error):+.0f} deg from its target")
        return self._steer(obs, box, final_dec)

    def _tick_switch(self, obs: Observation, box: Pose2) -> PhaseTick:
        """One tick of the online switch in progress."""
        out = self.switch.tick(obs)
        if out.status == Status.SUCCESS:
            self.task.note(obs, out.reason)
            self.mode = self.switch.mode        # a fallback mode when the chosen one was unreachable
            self.online.switched(box, self.switch)
            self.switch = None
            self.progress.since = obs.time      # the switch itself is not a stall
        return out if out.status == Status.FAILURE else PhaseTick(out.command)

    def _segment_outcome(self, obs: Observation, box: Pose2, final_dec: ModeDecision) -> PhaseTick | None:
        """The end of the segment (SUCCESS), a box off its plan (FAILURE), or None to push on."""
        cfg, seg = self.task.config, self.segment
        if self.planned:
            deviation = path_deviation(box, [self._start, *self.path])
            if deviation > cfg.max_path_deviation:
                return failed(f"box left the planned push path ({deviation:.2f} m off, {seg.label} on the "
                              f"{self.mode.face} face)")
        passed = self.planned and passed_segment_end(self.task, self.path, self._start, box)
        if self.planned and not seg.final:
            if final_dec.reached or passed:
                return succeeded(stow_command(), f"{seg.label} reached")
            score = cfg.progress_score(final_dec.distance, final_dec.yaw_error)
            if not self.progress.update(self.task, obs.time, score):
                return succeeded(stow_command(), f"{seg.label} stalled {final_dec.distance:.2f} m from its end")
            return None
        if final_dec.reached:
            return succeeded(stow_command(), f"object at target ({final_dec.distance:.3f} m, "
                                             f"{math.degrees(final_dec.yaw_error):+.1f} deg)")
        if passed:
            if final_dec.distance <= cfg.accept_position_tolerance and \
                    abs(final_dec.yaw_error) <= cfg.accept_yaw_tolerance:
                return succeeded(stow_command(), f"object past its target, within the planner's tolerance "
                                                 f"({final_dec.distance:.3f} m, {math.degrees(final_dec.yaw_error):+.1f} deg)")
            self.task.note(obs, f"object past its target ({final_dec.distance:.2f} m, "
                                f"{math.degrees(final_dec.yaw_error):+.0f} deg off): online face selection from here")
            self._go_online()
        return None

    def _local_heading(self, box: Pose2) -> float:
        """Planned heading at the path pose nearest the box (among those up to the pursuit point)."""
        return min(self.path[:self.index + 1], key=lambda q: box.distance_to(q)).yaw

    def _reference(self, box: Pose2, target: Pose2) -> tuple[Pose2, ModeSelectionParams]:
        """The pose and parameters to select the mode toward an intermediate ``target``.

        Eq. 14 stage 1 (d_s = 0) steers the pushing direction onto the pursuit point. On a planned segment,
        once the box heading is more than ``segment_yaw_tolerance`` off the planned heading where the box
        is now (not the pursuit point's, which on a tight turn lies far ahead), stage 2 (d_s = inf) turns
        it back onto the plan's heading profile: stage 1 alone circles round a pursuit point beside a
        tight planned turn."""
        if self._off_heading(box):
            return Pose2(target.x, target.y, self._local_heading(box)), replace(self.params, d_s=math.inf)
        return target, replace(self.params, d_s=0.0)

    def _off_heading(self, box: Pose2) -> bool:
        """On a planned segment: is the box heading more than ``segment_yaw_tolerance`` off the planned
        heading where the box is now?"""
        return self.planned and abs(wrap_angle(self._local_heading(box) - box.yaw)) > \
            self.task.config.segment_yaw_tolerance

    def _steer(self, obs: Observation, box: Pose2, final_dec: ModeDecision) -> PhaseTick:
        """Choose the mode toward the pursuit target (switch, slide or keep) and push on."""
        task, cfg = self.task, self.task.config
        self.index = pursuit_index(task, self.path, box, self.index)
        target = push_target(task, self.path, box, self.index)
        if target is self.path[-1]:
            ref, params, dec = target, self._end_params(), final_dec
            if self._off_heading(box):
                # the heading profile bounds the last leg too: aiming stage 1 at the final point from a
                # box pushed a few cm sideways turns it ever further (d_s = inf: regulate the final yaw)
                params = replace(params, d_s=math.inf)
                dec = self._select(box, ref, params)
        else:
            ref, params = self._reference(box, target)
            dec = self._select(box, ref, params)
        change, new_mode = self.online.choose(box, target, dec, self.mode, params, ref)
        if change == "switch":
            return self._start_switch(obs, box, target, new_mode, dec.distance)
        if change == "slide":
            self.mode = new_mode
            self.sliding, self._slide_start = True, obs.time
        if self.sliding and (pusher_lateral_error(task, obs, box, self.mode) < cfg.slide_tolerance
                             or obs.time - self._slide_start > cfg.slide_timeout):
            self.sliding = False
        if self.sliding:
            return PhaseTick(self.tracker.command(obs, box, self.mode, cfg.slide_depth, 0.0))
        remaining = cfg.progress_score(final_dec.distance, final_dec.yaw_error)
        speed = max(cfg.min_push_speed, min(cfg.push_speed, cfg.slow_gain * remaining))
        return PhaseTick(self.tracker.command(obs, box, self.mode, cfg.press_depth, speed))

    def _start_switch(self, obs: Observation, box: Pose2, target: Pose2, new_mode: ContactMode,
                      distance: float) -> PhaseTick:
        """An online face change: a switch inside this phase (planned segments never get here)."""
        task = self.task
        if task.switches >= task.config.max_switches:
            return failed(f"more than {task.config.max_switches} contact switches")
        task.switches += 1
        task.note(obs, f"switch {self.mode} -> {new_mode} (target {distance:.2f} m away)")
        alternatives = switch_alternatives(task, box, target, new_mode, self.mode.face, other_faces=True)
        self.mode = new_mode
        self.sliding = False
        self.switch = SwitchPhase(task, new_mode, self.tracker, alternatives)
        return self.switch.tick(obs)
