"""``SwitchContact`` leaf: disengage, back off, drive around the box to the next face and re-contact.

The new mode is the next planned mode on another face after ``contact_mode`` in ``relocation.modes``,
or, without one, the mode the online selection picks toward the relocation target. The reposition path
is planned around the box at its observed pose (the box is an obstacle), so the robot never touches it;
when no path reaches the chosen pre-contact pose, the other anchors of the face (ranked by Eq. 14) and,
for an online choice, the other faces are tried. SUCCESS writes the new ``contact_mode``.
"""

from __future__ import annotations

from namo_bt.skills.approach import object_path
from namo_bt.skills.common import PhaseGoal, RobotSkill
from namo_bt.skills.link import Observation
from namo_bt.skills.push_executor import PusherTracker, PushPhase, SwitchPhase, switch_alternatives

from namo_bt.contact import ContactMode, select_mode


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
    """Move the pusher from ``contact_mode`` to the next face."""

    def make_phase(self, obs: Observation) -> SwitchPhase:
        relocation = self.ports.get("relocation")
        ctx = self.context(relocation.obstacle)
        current = self.ports.get("contact_mode") or ctx.mode
        mode = planned = next_mode(relocation, current)
        if mode is None:
            box = ctx.task.box_pose(obs)
            path = object_path(relocation)
            target = PushPhase(ctx.task, path, current or ContactMode("back", "C")).target(box)
            mode = select_mode(box, ctx.task.box_size, target, None, ctx.task.config.mode_params).mode
        if ctx.task.config.contact != "lcr":
            mode = ContactMode(mode.face, "C")
        box = ctx.task.box_pose(obs)
        toward = PushPhase(ctx.task, object_path(relocation), mode).target(box)
        # fallbacks when the chosen pre-contact pose has no path: the face's other anchors; without a
        # planned mode also the other faces (never the one being left)
        alternatives = switch_alternatives(ctx.task, box, toward, mode, current.face if current else None,
                                           other_faces=planned is None)
        ctx.task.switches += 1
        return SwitchPhase(ctx.task, mode, PusherTracker(ctx.task), alternatives)

    def on_success(self, goal: PhaseGoal) -> None:
        relocation = self.ports.get("relocation")
        self.context(relocation.obstacle).mode = goal.phase.mode
        self.ports.set("contact_mode", goal.phase.mode)
