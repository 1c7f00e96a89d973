"""``Approach`` leaf: drive collision-free to the pre-contact pose of the first contact mode.

The mode is the relocation's first planned mode (``relocation.modes[0]``) or, without one, the mode the
online selection picks toward the first push target. The pre-contact pose is computed from the box's
*observed* pose (``contact_base_pose`` with the standoff of ``PushConfig``), and the path is planned
with the observed boxes as obstacles.
SUCCESS: at the pose within ``position_tolerance_m``. FAILURE: no path, or the base stalled.
"""

from __future__ import annotations

from namo_bt.skills.common import RobotSkill
from namo_bt.skills.link import Observation
from namo_bt.skills.push_executor import ApproachPhase, PushPhase, first_mode

from namo_bt.contact import ContactMode


def object_path(relocation) -> list:
    """The object poses to push through: the planned push path after its start (or just the target)."""
    path = list(getattr(relocation, "push_path", []) or [])[1:]
    return path or [relocation.target]


def planned_or_online_mode(skill: RobotSkill, relocation, obs: Observation) -> ContactMode:
    ctx = skill.context(relocation.obstacle)
    modes = list(getattr(relocation, "modes", []) or [])
    if modes:
        mode = modes[0]
        return mode if ctx.task.config.contact == "lcr" else ContactMode(mode.face, "C")
    box = ctx.task.box_pose(obs)
    path = object_path(relocation)
    return first_mode(ctx.task, box, PushPhase(ctx.task, path, ContactMode("back", "C")).target(box))


class ApproachSkill(RobotSkill):
    """Drive to the pre-contact pose of the first contact face."""

    def make_phase(self, obs: Observation) -> ApproachPhase:
        relocation = self.ports.get("relocation")
        if relocation is None:
            raise ValueError(f"{self.name}: no relocation on the blackboard")
        ctx = self.context(relocation.obstacle)
        ctx.mode = planned_or_online_mode(self, relocation, obs)
        tol = float(self.ports.get("position_tolerance_m", 0.05) or 0.05)
        return ApproachPhase(ctx.task, ctx.mode, position_tolerance=tol)
