"""``PushWithSwitching`` leaf: push the box along the relocation's push path with online mode selection.

The push follows the planned face segments of ``relocation.modes`` (a new face only where the plan has
one, so every executed contact switch is one the planner checked for room); within a segment the target
is re-chosen along ``relocation.push_path`` as the box moves and Eq. 14 re-selects the anchor every tick
(a new anchor slides the pad along the face). At a segment end a contact switch (disengage, drive around
the box, re-contact) runs inside this leaf. Without planned modes, Eq. 12 picks the face online.
SUCCESS when the box is within the port tolerances of the relocation target (writes ``contact_mode``);
FAILURE when it stalls or a switch fails.
"""

from __future__ import annotations

import math
from dataclasses import replace

from namo_bt.skills.approach import object_path, planned_modes
from namo_bt.skills.common import PhaseGoal, RobotSkill
from namo_bt.skills.link import Observation
from namo_bt.skills.push_executor import PusherTracker, PushPhase, PushTask


class PushWithSwitchingSkill(RobotSkill):
    """Push to ``relocation.target`` through its push path."""

    def make_phase(self, obs: Observation) -> PushPhase:
        relocation = self.ports.get("relocation")
        ctx = self.context(relocation.obstacle)
        mode = self.ports.get("contact_mode") or ctx.mode
        if mode is None:
            raise ValueError(f"{self.name}: no contact mode (run MakeContact first)")
        pos_tol = float(self.ports.get("position_tolerance_m", 0.05))
        yaw_tol = math.radians(float(self.ports.get("yaw_tolerance_deg", 5.0)))
        cfg = replace(ctx.task.config, position_tolerance=pos_tol, yaw_tolerance=yaw_tol)
        task: PushTask = ctx.task
        task.config = cfg
        return PushPhase(task, object_path(relocation), mode, PusherTracker(task), planned_modes(relocation))

    def on_success(self, goal: PhaseGoal) -> None:
        relocation = self.ports.get("relocation")
        ctx = self.context(relocation.obstacle)
        ctx.mode = goal.phase.mode
        self.ports.set("contact_mode", goal.phase.mode)
