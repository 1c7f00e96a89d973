"""Tick-based discrete-contact pushing of one box: approach, make contact, push segment by segment with
contact switches between the planned face segments, usable without a behaviour tree (benchmarks) and
composed of the same phases the skill leaves run.

The modules it is split into, each with one job:

* :mod:`~namo_bt.skills.push_config` — :class:`PushConfig`, every tunable and threshold;
* :mod:`~namo_bt.skills.push_task` — :class:`PushTask` (box, world, controller, switch count, log) and
  :class:`PhaseTick` (command + :class:`py_trees.common.Status`);
* :mod:`~namo_bt.skills.push_geometry` — pure functions: pusher depth and lateral error at a face, the
  pursuit target on an object path, plan deviation, fallback modes, the first mode;
* :mod:`~namo_bt.skills.push_tracker` — :class:`PusherTracker`, one controller step toward a face reference;
* :mod:`~namo_bt.skills.push_phases` — approach, contact, back-off, retreat and contact-switch phases;
* :mod:`~namo_bt.skills.push_phase` — :class:`PushPhase`, one face segment (planned, or online Eq. 12-14).

Straight, side and corner pushing are not separate behaviours. Given the relocation planner's modes the
push follows the plan's face segments (:func:`namo_bt.segments.face_segments`): the face changes only
where the plan changes it, so every executed switch is one whose room the planner checked; the anchor is
still chosen online. A switch whose pre-contact pose turns out blocked falls back to the other anchors of
the face, ranked by the same Eq. 14 cost, and the approach tries several stand-offs; a box that leaves its
planned path by more than ``PushConfig.max_path_deviation`` fails the push, so the tree replans. Without
planned modes the whole path is one online segment, where :class:`PushPhase` re-evaluates
:func:`namo_bt.contact.select_mode` every tick and switches face itself.

Pusher variants (``PushConfig.contact``, :class:`namo_bt.pushers.Pusher`): ``lcr`` (the paper's L/C/R
anchors), ``center`` (the ablation: always the centre anchor of the selected face) and ``body`` (no arm:
the stowed robot pushes the face centre with the front of its base).
"""

from __future__ import annotations

from collections.abc import Sequence
from enum import StrEnum

from namo_bt.skills.link import Observation
from namo_bt.skills.push_config import PushConfig
from namo_bt.skills.push_geometry import (
    base_front,
    densify_object_path,
    first_mode,
    forced_face_params,
    path_deviation,
    pre_contact_pose,
    push_target,
    switch_alternatives,
)
from namo_bt.skills.push_phase import PushPhase
from namo_bt.skills.push_phases import (
    ApproachPhase,
    BackOffPhase,
    ContactPhase,
    Refusal,
    RetreatPhase,
    SwitchPhase,
    SwitchStage,
)
from namo_bt.skills.push_task import PhaseTick, PushTask, stow_command
from namo_bt.skills.push_tracker import PusherTracker
from py_trees.common import Status

from namo_bt.contact import ContactMode, select_mode
from namo_bt.geometry import Pose2
from namo_bt.pushers import PUSHERS
from namo_bt.segments import FaceSegment, face_segments, online_segment
from namo_bt.transport.messages import Command

__all__ = [
    "PUSHERS", "ApproachPhase", "BackOffPhase", "ContactPhase", "FaceSegment", "PhaseTick", "PushConfig",
    "PushExecutor", "PushPhase", "PushTask", "PusherTracker", "RetreatPhase", "SegmentedPush", "Stage",
    "SwitchPhase", "SwitchStage", "base_front", "face_segments", "first_mode", "forced_face_params",
    "online_switch", "path_deviation", "pre_contact_pose", "segment_switch", "stow_command", "switch_alternatives",
]


def segment_switch(task: PushTask, obs: Observation, segment: FaceSegment, current: ContactMode | None,
                   tracker: PusherTracker | None = None) -> SwitchPhase | Refusal:
    """The contact switch onto a planned ``segment``'s mode, with the face's other anchors (ranked by
    Eq. 14 toward the segment's first pursuit pose) as fallbacks; a refusal once ``max_switches`` is spent.
    Counts the switch and notes it in the task log."""
    cfg = task.config
    if task.switches >= cfg.max_switches:
        return Refusal(f"more than {cfg.max_switches} contact switches")
    box = task.box_pose(obs)
    mode = task.pusher.restrict(segment.mode)
    target = densify_object_path([box, *segment.poses], cfg.path_step)[1]
    alternatives = switch_alternatives(task, box, target, mode, current.face if current else None,
                                       other_faces=False)
    task.switches += 1
    task.note(obs, f"{segment.label}: {current} -> {mode}")
    return SwitchPhase(task, mode, tracker or PusherTracker(task), alternatives)


def online_switch(task: PushTask, obs: Observation, path: Sequence[Pose2], current: ContactMode | None,
                  tracker: PusherTracker | None = None) -> SwitchPhase | Refusal:
    """A contact switch chosen online: the mode Eq. 12-14 pick toward the pursuit target on ``path``, with
    that face's other anchors and then the other faces (never the one being left) as fallbacks."""
    cfg = task.config
    if task.switches >= cfg.max_switches:
        return Refusal(f"more than {cfg.max_switches} contact switches")
    box = task.box_pose(obs)
    target = push_target(task, list(path), box)
    mode = task.pusher.restrict(select_mode(box, task.box_size, target, None, cfg.mode_params).mode)
    alternatives = switch_alternatives(task, box, target, mode, current.face if current else None,
                                       other_faces=True)
    task.switches += 1
    task.note(obs, f"online switch: {current} -> {mode}")
    return SwitchPhase(task, mode, tracker or PusherTracker(task), alternatives)


class SegmentedPush:
    """Push through every face segment in turn, with the planned contact switch between two segments:
    the same sequence the mission tree runs as ``ForEachSegment`` → ``SwitchContact`` / push leaf."""

    def __init__(self, task: PushTask, segments: Sequence[FaceSegment], mode: ContactMode,
                 tracker: PusherTracker | None = None) -> None:
        if not segments:
            raise ValueError("SegmentedPush needs at least one segment")
        self.task = task
        self.segments = list(segments)
        self.index = 0
        self._mode = mode                     # the mode the last finished phase ended on
        self.tracker = tracker or PusherTracker(task)
        self.current: PushPhase | SwitchPhase | Refusal = PushPhase(task, self.segments[0], mode, self.tracker)

    @property
    def mode(self) -> ContactMode:
        """The contact mode now: the running phase's (after an online switch inside a push, its new one)."""
        return getattr(self.current, "mode", None) or self._mode

    @property
    def switch(self) -> SwitchPhase | None:
        """The switch running now (planned, or online inside the push), if any."""
        if isinstance(self.current, SwitchPhase):
            return self.current
        return getattr(self.current, "switch", None)

    def cancel(self) -> None:
        cancel = getattr(self.current, "cancel", None)
        if callable(cancel):
            cancel()

    def tick(self, obs: Observation) -> PhaseTick:
        out = self.current.tick(obs)
        if out.status != Status.SUCCESS:
            return out
        self._mode = self.mode
        if isinstance(self.current, SwitchPhase):
            self.task.note(obs, out.reason)
            self.current = PushPhase(self.task, self.segments[self.index], self.mode, self.tracker,
                                     self.current.start_box)
            return PhaseTick(out.command)
        if self.index + 1 >= len(self.segments):
            return out
        self.task.note(obs, out.reason)
        self.index += 1
        self.current = segment_switch(self.task, obs, self.segments[self.index], self.mode, self.tracker)
        return self.current.tick(obs)


class Stage(StrEnum):
    """The stages of a whole push manoeuvre, in order."""

    APPROACH = "approach"
    CONTACT = "contact"
    PUSH = "push"


class PushExecutor:
    """Approach → contact → push (segment by segment, with switching) for one box along an object path,
    tick by tick (``modes``: the planner's mode per path pose)."""

    def __init__(self, task: PushTask, path: list[Pose2], first: ContactMode | None = None,
                 approach: bool = True, modes: Sequence[ContactMode] | None = None) -> None:
        self.task = task
        self.path = list(path)
        self.segments = face_segments(self.path, list(modes or [])) or [online_segment(self.path)]
        if first is None and self.segments[0].mode is not None:
            first = task.pusher.restrict(self.segments[0].mode)
        self.tracker = PusherTracker(task)
        self.stage = Stage.APPROACH if approach else Stage.CONTACT
        self.phase: ApproachPhase | ContactPhase | SegmentedPush | None = None
        self.mode: ContactMode | None = first
        self.status = Status.RUNNING
        self.reason = ""

    @property
    def repositioning(self) -> bool:
        """True while a contact switch drives round the box (the robot must not touch it then)."""
        switch = self.phase.switch if isinstance(self.phase, SegmentedPush) else None
        return switch is not None and switch.stage == SwitchStage.REPOSITION

    def tick(self, obs: Observation) -> Command:
        if self.status != Status.RUNNING:
            return stow_command()
        task = self.task
        if self.phase is None:
            if self.mode is None:
                box = task.box_pose(obs)
                self.mode = first_mode(task, box, push_target(task, self.path, box), self.path[-1])
            self.phase = self._make(self.stage)
        out = self.phase.tick(obs)
        if out.status == Status.FAILURE:
            self.status, self.reason = Status.FAILURE, f"{self.stage.value}: {out.reason}"
            return stow_command()
        if out.status == Status.SUCCESS:
            task.note(obs, f"{self.stage.value}: {out.reason}")
            if self.stage == Stage.PUSH:
                self.status, self.reason = Status.SUCCESS, out.reason
                return stow_command()
            self.stage = Stage.CONTACT if self.stage == Stage.APPROACH else Stage.PUSH
            self.phase = self._make(self.stage)
        return out.command

    def _make(self, stage: Stage) -> ApproachPhase | ContactPhase | SegmentedPush:
        assert self.mode is not None
        if stage == Stage.APPROACH:
            return ApproachPhase(self.task, self.mode)
        if stage == Stage.CONTACT:
            return ContactPhase(self.task, self.mode, self.tracker)
        return SegmentedPush(self.task, self.segments, self.mode, self.tracker)

    def cancel(self) -> None:
        cancel = getattr(self.phase, "cancel", None)
        if callable(cancel):
            cancel()
