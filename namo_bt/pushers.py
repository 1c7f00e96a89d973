"""What a pusher can do, shared by the planner and the pushing skills.

The relocation planner must only plan pushes the executing pusher can perform (Phi_man of Eq. 9 is a
statement about the real executor): which contact modes exist and where the robot base stands for each.

* ``lcr`` — the paper's arm pusher: every face x L/C/R anchor, the arm TCP on the anchor
  (:func:`namo_bt.contact.contact_base_pose`);
* ``center`` — the arm pusher restricted to the centre anchor (the L/C/R ablation);
* ``body`` — no arm: the stowed robot pushes the face centre with the middle of its base's front edge
  (:func:`body_contact_pose`), which puts the base ``push_tcp_forward - front_x`` closer.

A pusher belongs to one robot (``Pusher.geometry``, the scene's ``Scene.robot.geometry``; default the
built-in robot): its contact poses come from that robot's front edge and arm. An arm pusher exists only on
a robot that can carry the arm (:attr:`namo_bt.robot_model.RobotGeometry.can_carry_arm`); asking for one
on a smaller robot raises :class:`PusherUnavailable`.

A centre-only pusher cannot turn a box in the sticking-contact model (the centre anchor's push passes
through the box centre), so its plans keep the box heading.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

from namo_bt.contact import ALL_MODES, FACES, ContactMode, anchor_world, contact_base_pose, push_heading
from namo_bt.errors import UserError
from namo_bt.geometry import Pose2
from namo_bt.robot_model import ROBOT, RobotGeometry

if TYPE_CHECKING:
    from namo_bt.scene import Scene

PUSHERS = ("lcr", "center", "body")
#: Every face with its centre anchor only (face order as in ``ALL_MODES``).
CENTRE_MODES: tuple[ContactMode, ...] = tuple(ContactMode(f, "C") for f in FACES)


class PusherUnavailable(UserError, ValueError):
    """The robot cannot push this way: an arm pusher on a base too small to carry the Z1 arm."""


def body_contact_pose(box: Pose2, size: tuple[float, ...], mode: ContactMode, standoff: float = 0.0,
                      geometry: RobotGeometry = ROBOT) -> Pose2:
    """Base pose with the centre of the base's front edge on the mode's anchor (``standoff`` m back), for
    the robot ``geometry`` (default the built-in one)."""
    ax, ay = anchor_world(box, size, mode)
    heading = push_heading(box, mode.face)
    back = geometry.front_x + standoff
    return Pose2(ax - back * math.cos(heading), ay - back * math.sin(heading), heading)


@dataclass(frozen=True)
class Pusher:
    """A pusher's capability on one robot: its contact modes and its contact / pre-contact base poses."""

    kind: str = "lcr"
    geometry: RobotGeometry = ROBOT

    def __post_init__(self) -> None:
        if self.kind not in PUSHERS:
            raise ValueError(f"unknown pusher {self.kind!r} (expected one of {', '.join(PUSHERS)})")
        if self.uses_arm and not self.geometry.can_carry_arm:
            raise PusherUnavailable(f"the {self.kind} pusher needs the Z1 arm, but {_no_arm(self.geometry)}; "
                                    f"use the body pusher (the base front pushes)")

    @property
    def modes(self) -> tuple[ContactMode, ...]:
        """The contact modes this pusher can push with."""
        return ALL_MODES if self.kind == "lcr" else CENTRE_MODES

    @property
    def uses_arm(self) -> bool:
        return self.kind != "body"

    @property
    def selects_anchor(self) -> bool:
        """True when the pusher chooses among the L/C/R anchors of a face (else always the centre)."""
        return self.kind == "lcr"

    @property
    def reach(self) -> float:
        """Distance (m) from the base centre, straight ahead, to the pushing point."""
        return self.geometry.push_tcp_forward if self.uses_arm else self.geometry.front_x

    def contact_pose(self, box: Pose2, size: tuple[float, ...], mode: ContactMode, standoff: float = 0.0) -> Pose2:
        """Base pose that puts the pushing point on ``mode``'s anchor (``standoff`` m further back)."""
        if self.uses_arm:
            return contact_base_pose(box, size, mode, standoff, self.geometry)
        return body_contact_pose(box, size, mode, standoff, self.geometry)

    def pushing_point(self, base: Pose2, tcp: Sequence[float]) -> tuple[float, float]:
        """World position of the point that pushes: the arm's pad centre (the TCP) or, without an arm, the
        middle of the base's front edge."""
        if self.uses_arm:
            return float(tcp[0]), float(tcp[1])
        f = self.geometry.front_x
        return base.x + f * math.cos(base.yaw), base.y + f * math.sin(base.yaw)

    def lead(self, tcp: Sequence[float], direction: Sequence[float]) -> float:
        """How far the pushing surface extends past :meth:`pushing_point` along the horizontal unit
        ``direction``: the disc pad's extent for the arm (``tcp[3:]`` its orientation quaternion), 0 for
        the flat base front."""
        if not self.uses_arm:
            return 0.0
        return pad_extent(self.geometry, tuple(tcp[3:7]), direction)

    def restrict(self, mode: ContactMode) -> ContactMode:
        """The mode this pusher uses for ``mode``: itself with L/C/R, else the centre anchor of its face."""
        return mode if self.kind == "lcr" else ContactMode(mode.face, "C")

    def on(self, geometry: RobotGeometry) -> Pusher:
        """The same kind of pusher on the robot ``geometry`` (raises :class:`PusherUnavailable` for an arm
        pusher on a robot that cannot carry the arm)."""
        return self if geometry == self.geometry else replace(self, geometry=geometry)


LCR = Pusher("lcr")


def pad_extent(geometry: RobotGeometry, quat: tuple[float, ...], direction: Sequence[float]) -> float:
    """How far the disc pad extends from its centre along the horizontal ``direction`` (it is tilted by
    the wrist: at the nominal pushing point its rim, not its face, leads)."""
    x, y, z, w = quat
    axis = (1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y))    # pad axis = tip x
    c = abs(axis[0] * direction[0] + axis[1] * direction[1])
    return geometry.pad_thickness / 2.0 * c + geometry.pad_radius * math.sqrt(max(0.0, 1.0 - c * c))


def pusher_capability(kind: str | Pusher | None, geometry: RobotGeometry | None = None) -> Pusher:
    """The capability for a pusher name (``None``: the default L/C/R arm pusher) on the robot ``geometry``.

    Without ``geometry`` a name gets the built-in robot and a :class:`Pusher` is returned as it is; with
    it, a given :class:`Pusher` is moved onto that robot (the scene's robot is the one that pushes).
    """
    if isinstance(kind, Pusher):
        return kind if geometry is None else kind.on(geometry)
    if geometry is None:
        return LCR if kind is None else Pusher(kind)
    return Pusher(kind or "lcr", geometry)


def scene_pusher(kind: str, scene: Scene, option: str = "--pusher") -> Pusher:
    """The pusher ``kind`` on the scene's robot, for a command line: a robot too small for the arm is
    refused with a message that names the scene file, the option and the way out (``OPTION body``)."""
    geometry = scene.robot.geometry
    try:
        return pusher_capability(kind, geometry)
    except PusherUnavailable:
        raise PusherUnavailable(f"{scene.source}: {option} {kind} pushes with the Z1 arm, but {_no_arm(geometry)}; "
                                f"use {option} body (the base front pushes)") from None


def _no_arm(geometry: RobotGeometry) -> str:
    """Why ``geometry`` has no arm, as a clause: the footprint and the violated bounds."""
    length, width = geometry.footprint
    return f"the robot's {length:g} x {width:g} m footprint cannot carry it ({geometry.arm_problem})"
