"""``MakeContact`` leaf: bring the pusher pad onto the anchor of the current mode and confirm contact.

Contact is confirmed when the backend reports the box touching the robot (or the box starts to move) with
the pad's leading edge at the face and the pad on the anchor. SUCCESS writes ``contact_mode``.
"""

from __future__ import annotations

from namo_bt.skills.approach import planned_or_online_mode
from namo_bt.skills.common import PhaseGoal, RobotSkill
from namo_bt.skills.link import Observation
from namo_bt.skills.push_phases import ContactPhase
from namo_bt.skills.push_tracker import PusherTracker


class MakeContactSkill(RobotSkill):
    """Bring the pad onto ``relocation``'s first mode (the one Approach drove to)."""

    def make_phase(self, obs: Observation) -> ContactPhase:
        relocation = self.ports.get("relocation")
        ctx = self.context(relocation.obstacle)
        ctx.handover = None                 # a new contact: nothing carries over from an earlier switch
        if ctx.mode is None:
            ctx.mode = planned_or_online_mode(self, relocation, obs)
        return ContactPhase(ctx.task, ctx.mode, PusherTracker(ctx.task))

    def on_success(self, goal: PhaseGoal) -> None:
        self.ports.set("contact_mode", goal.phase.mode)
