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
from namo_bt.skills.push_executor import ApproachPhase, PushPhase, first_mode, switch_alternatives

from namo_bt.contact import ContactMode


def object_path(relocation) -> list:
    """The object poses to push through: the planned push path after its start (or just the target)."""
    path = list(getattr(relocation, "push_path", []) or [])[1:]
    return path or [relocation.target]


def planned_modes(relocation) -> list[ContactMode]:
    """The planner's mode for each pose of :func:`object_path` (empty when it has none or they disagree)."""
    modes = list(getattr(relocation, "modes", []) or [])
    path = list(getattr(relocation, "push_path", []) or [])[1:]
    return modes if path and len(modes) == len(path) else []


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
        box = ctx.task.box_pose(obs)
        toward = PushPhase(ctx.task, object_path(relocation), ctx.mode).target(box)
        alternatives = switch_alternatives(ctx.task, box, toward, ctx.mode, None,
                                           other_faces=not planned_modes(relocation))
        return ApproachPhase(ctx.task, ctx.mode, position_tolerance=tol, alternatives=alternatives)

    def on_success(self, goal: PhaseGoal) -> None:
        # the mode actually approached (a fallback when the first choice had no path)
        self.context(self.ports.get("relocation").obstacle).mode = goal.phase.mode
