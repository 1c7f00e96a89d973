"""``Retreat`` leaf: stow the arm and back straight away from the pushed box by ``distance_m``.

SUCCESS clears ``contact_mode`` (None). FAILURE when the base cannot back off (blocked behind).
"""

from __future__ import annotations

from namo_bt.skills.common import PhaseGoal, RobotSkill
from namo_bt.skills.link import Observation
from namo_bt.skills.push_phases import RetreatPhase


class RetreatSkill(RobotSkill):
    """Back away from the box."""

    def make_phase(self, obs: Observation) -> RetreatPhase:
        relocation = self.ports.get("relocation")
        ctx = self.context(relocation.obstacle)
        return RetreatPhase(ctx.task, float(self.ports.get("distance_m", 0.4)))

    def on_success(self, goal: PhaseGoal) -> None:
        relocation = self.ports.get("relocation")
        self.context(relocation.obstacle).mode = None
        self.ports.set("contact_mode", None)
