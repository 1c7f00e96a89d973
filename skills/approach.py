"""``Approach`` leaf: drive collision-free to the pre-contact pose of the first contact mode.

The mode is the relocation's first planned mode (``relocation.modes[0]``) or, without one, the mode the
online selection picks toward the first push target. The pre-contact pose is computed from the box's
*observed* pose (``contact_base_pose`` with the standoff of ``PushConfig``), and the path is planned
with the observed boxes as obstacles.
When no path reaches that pre-contact pose, the face's other anchors (ranked by Eq. 14; without planned
modes also the other faces) are tried; the mode reached is the one MakeContact uses.
SUCCESS: at the pose within ``position_tolerance_m``. FAILURE: no path, or the base stalled.
"""

from __future__ import annotations

from namo_bt.skills.common import PhaseGoal, RobotSkill
from namo_bt.skills.link import Observation
from namo_bt.skills.push_geometry import first_mode, push_target, switch_alternatives
from namo_bt.skills.push_phases import ApproachPhase

from namo_bt.contact import ContactMode
from namo_bt.segments import object_path, planned_modes


def planned_or_online_mode(skill: RobotSkill, relocation, obs: Observation) -> ContactMode:
    """The relocation's first planned mode (for the configured pusher), else the online first mode."""
    task = skill.context(relocation.obstacle).task
    modes = list(getattr(relocation, "modes", []) or [])
    if modes:
        return task.pusher.restrict(modes[0])
    box = task.box_pose(obs)
    return first_mode(task, box, push_target(task, object_path(relocation), box))


class ApproachSkill(RobotSkill):
    """Drive to the pre-contact pose of the first contact face."""

    def make_phase(self, obs: Observation) -> ApproachPhase:
        relocation = self.ports.get("relocation")
        if relocation is None:
            raise ValueError(f"{self.name}: no relocation on the blackboard")
        ctx = self.context(relocation.obstacle)
        ctx.mode = planned_or_online_mode(self, relocation, obs)
        tol = float(self.ports.get("position_tolerance_m", 0.05) or 0.05)
        box = ctx.task.box_pose(obs)
        toward = push_target(ctx.task, object_path(relocation), box)
        alternatives = switch_alternatives(ctx.task, box, toward, ctx.mode, None,
                                           other_faces=not planned_modes(relocation))
        return ApproachPhase(ctx.task, ctx.mode, position_tolerance=tol, alternatives=alternatives)

    def on_success(self, goal: PhaseGoal) -> None:
        # the mode actually approached (a fallback when the first choice had no path)
        self.context(self.ports.get("relocation").obstacle).mode = goal.phase.mode
