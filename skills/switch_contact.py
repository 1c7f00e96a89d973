"""``SwitchContact`` leaf: disengage, back off, drive around the box to the next face and re-contact.

With ``segment`` (written by ``ForEachSegment``) the new mode is that segment's planned mode: the switch
the planner checked for room. Without it, the new mode is the next planned mode on another face after
``contact_mode`` in ``relocation.modes``, or, without one, the mode the online selection picks toward the
relocation target. The reposition path is planned around the box at its observed pose (the box is an
obstacle), so the robot never touches it; when no path reaches the chosen pre-contact pose, the other
anchors of the face (ranked by Eq. 14) and, for an online choice, the other faces are tried. Each switch
counts toward ``PushConfig.max_switches`` (FAILURE once spent). SUCCESS writes the new ``contact_mode``.
"""

from __future__ import annotations

from namo_bt.skills.common import PhaseGoal, RobotSkill, SwitchHandover
from namo_bt.skills.link import Observation
from namo_bt.skills.push_executor import online_switch, segment_switch
from namo_bt.skills.push_phases import Refusal, SwitchPhase
from namo_bt.skills.push_tracker import PusherTracker

from namo_bt.contact import ContactMode
from namo_bt.segments import FaceSegment, object_path


def next_mode(relocation, current: ContactMode | None) -> ContactMode | None:
    """The first planned mode after ``current`` that lies on a different face."""
    modes = list(getattr(relocation, "modes", []) or [])
    if current is None or current not in modes:
        return None
    for mode in modes[modes.index(current):]:
        if mode.face != current.face:
            return mode
    return None


class SwitchContactSkill(RobotSkill):
    """Move the pusher from ``contact_mode`` to the segment's (or the next) face."""

    def make_phase(self, obs: Observation) -> SwitchPhase | Refusal:
        relocation = self.ports.get("relocation")
        ctx = self.context(relocation.obstacle)
        current = self.ports.get("contact_mode", None) or ctx.mode
        segment = self.ports.get("segment", None)
        tracker = PusherTracker(ctx.task)
        if segment is None or not segment.planned:
            planned = next_mode(relocation, current)
            if planned is None:
                return online_switch(ctx.task, obs, object_path(relocation), current, tracker)
            segment = FaceSegment(planned.face, planned, object_path(relocation))
        return segment_switch(ctx.task, obs, segment, current, tracker)

    def on_success(self, goal: PhaseGoal) -> None:
        relocation = self.ports.get("relocation")
        ctx = self.context(relocation.obstacle)
        ctx.mode = goal.phase.mode
        ctx.handover = SwitchHandover(goal.phase.tracker, goal.phase.start_box)
        self.ports.set("contact_mode", goal.phase.mode)
