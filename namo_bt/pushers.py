"""What a pusher can do, shared by the planner and the pushing skills.

The relocation planner must only plan pushes the executing pusher can perform (Phi_man of Eq. 9 is a
statement about the real executor): which contact modes exist and where the robot base stands for each.

* ``lcr`` — the paper's arm pusher: every face x L/C/R anchor, the arm TCP on the anchor
  (:func:`namo_bt.contact.contact_base_pose`);
* ``center`` — the arm pusher restricted to the centre anchor (the L/C/R ablation);
* ``body`` — no arm: the stowed robot pushes the face centre with the middle of its base's front edge
  (:func:`body_contact_pose`), which puts the base ``ROBOT.push_tcp_forward - ROBOT.front_x`` closer.

A centre-only pusher cannot turn a box in the sticking-contact model (the centre anchor's push passes
through the box centre), so its plans keep the box heading.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from namo_bt.contact import ALL_MODES, FACES, ContactMode, anchor_world, contact_base_pose, push_heading
from namo_bt.geometry import Pose2
from namo_bt.robot_model import ROBOT

PUSHERS = ("lcr", "center", "body")
#: Every face with its centre anchor only (face order as in ``ALL_MODES``).
CENTRE_MODES: tuple[ContactMode, ...] = tuple(ContactMode(f, "C") for f in FACES)


def body_contact_pose(box: Pose2, size: tuple[float, ...], mode: ContactMode, standoff: float = 0.0) -> Pose2:
    """Base pose with the centre of the base's front edge on the mode's anchor (``standoff`` m back)."""
    ax, ay = anchor_world(box, size, mode)
    heading = push_heading(box, mode.face)
    back = ROBOT.front_x + standoff
    return Pose2(ax - back * math.cos(heading), ay - back * math.sin(heading), heading)


@dataclass(frozen=True)
class Pusher:
    """A pusher's capability: its contact modes and its contact / pre-contact base poses."""

    kind: str = "lcr"

    def __post_init__(self) -> None:
        if self.kind not in PUSHERS:
            raise ValueError(f"unknown pusher {self.kind!r} (expected one of {', '.join(PUSHERS)})")

    @property
    def modes(self) -> tuple[ContactMode, ...]:
        """The contact modes this pusher can push with."""
        return ALL_MODES if self.kind == "lcr" else CENTRE_MODES

    @property
    def uses_arm(self) -> bool:
        return self.kind != "body"

    @property
    def reach(self) -> float:
        """Distance (m) from the base centre, straight ahead, to the pushing point."""
        return ROBOT.push_tcp_forward if self.uses_arm else ROBOT.front_x

    def contact_pose(self, box: Pose2, size: tuple[float, ...], mode: ContactMode, standoff: float = 0.0) -> Pose2:
        """Base pose that puts the pushing point on ``mode``'s anchor (``standoff`` m further back)."""
        if self.uses_arm:
            return contact_base_pose(box, size, mode, standoff)
        return body_contact_pose(box, size, mode, standoff)

    def restrict(self, mode: ContactMode) -> ContactMode:
        """The mode this pusher uses for ``mode``: itself with L/C/R, else the centre anchor of its face."""
        return mode if self.kind == "lcr" else ContactMode(mode.face, "C")


LCR = Pusher("lcr")


def pusher_capability(kind: str | Pusher | None) -> Pusher:
    """The capability for a pusher name (``None``: the default L/C/R arm pusher)."""
    if kind is None:
        return LCR
    if isinstance(kind, Pusher):
        return kind
    return Pusher(kind)
