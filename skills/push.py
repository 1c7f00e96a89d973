"""``PushWithSwitching`` leaf: push the box through one face segment of the relocation.

With ``segment`` (written by ``ForEachSegment``) the leaf pushes that segment: a planned segment on its
planned face, the anchor re-selected every tick by Eq. 14 (a new anchor slides the pad along the face);
an intermediate segment succeeds at its end, and the mission tree's ``SwitchContact`` moves the pusher to
the next segment's face. The final segment succeeds at the relocation target within the port tolerances;
when the plan no longer fits the box there (or there is no plan), the online selection (Eq. 12) may change
face and the switch runs inside this leaf: each online switch is noted in the task log and written to
``contact_mode`` as soon as it is done, so the tree log shows it.

Without ``segment`` (a tree with no ``ForEachSegment``) the leaf pushes the whole relocation, segment by
segment with the planned switches in between (:class:`~namo_bt.skills.push_executor.SegmentedPush`).
SUCCESS writes ``contact_mode``; FAILURE when the push stalls, leaves its plan or a switch fails.
"""

from __future__ import annotations

import math
from dataclasses import replace

from namo_bt.skills.common import PhaseGoal, RobotSkill, SkillContext
from namo_bt.skills.link import Observation
from namo_bt.skills.push_executor import SegmentedPush
from namo_bt.skills.push_phase import PushPhase
from namo_bt.skills.push_tracker import PusherTracker

from namo_bt.bt.ports import PortBinding
from namo_bt.contact import ContactMode
from namo_bt.segments import relocation_segments


class PushWithSwitchingSkill(RobotSkill):
    """Push through ``segment`` (or every segment of ``relocation``) toward ``relocation.target``."""

    def __init__(self, name: str, ports: PortBinding):
        super().__init__(name, ports)
        self._published: ContactMode | None = None     # the contact mode last written to the port

    def _configured(self, ctx: SkillContext) -> None:
        """The port tolerances for the relocation target."""
        pos_tol = float(self.ports.get("position_tolerance_m", 0.05))
        yaw_tol = math.radians(float(self.ports.get("yaw_tolerance_deg", 5.0)))
        ctx.task.config = replace(ctx.task.config, position_tolerance=pos_tol, yaw_tolerance=yaw_tol)

    def make_phase(self, obs: Observation) -> PushPhase | SegmentedPush:
        relocation = self.ports.get("relocation")
        ctx = self.context(relocation.obstacle)
        mode = self.ports.get("contact_mode", None) or ctx.mode
        if mode is None:
            raise ValueError(f"{self.name}: no contact mode (run MakeContact first)")
        self._configured(ctx)
        ctx.task.bystanders.restart((relocation.obstacle, relocation.start.as_tuple(), relocation.target.as_tuple()))
        self._published = mode
        segment = self.ports.get("segment", None)
        handover, ctx.handover = ctx.handover, None
        tracker = handover.tracker if handover is not None else PusherTracker(ctx.task)
        if segment is None:
            return SegmentedPush(ctx.task, relocation_segments(relocation), mode, tracker)
        return PushPhase(ctx.task, segment, mode, tracker, handover.segment_start if handover else None)

    def on_running(self, goal: PhaseGoal) -> None:
        """Publish a face reached by an online switch (or a planned one inside a whole-relocation push)."""
        phase = goal.phase
        mode = phase.mode
        if phase.switch is None and mode is not None and (self._published is None or
                                                          mode.face != self._published.face):
            self._published = mode
            self.context(self.ports.get("relocation").obstacle).mode = mode
            self.ports.set("contact_mode", mode)

    def on_success(self, goal: PhaseGoal) -> None:
        relocation = self.ports.get("relocation")
        ctx = self.context(relocation.obstacle)
        ctx.mode = goal.phase.mode
        self.ports.set("contact_mode", goal.phase.mode)
