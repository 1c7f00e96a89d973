"""What one push manoeuvre works on, and what each tick of a pushing phase returns.

:class:`PushTask` is the box being pushed in a static world with a whole-body controller and the
:class:`~namo_bt.skills.push_config.PushConfig`; it also keeps the contact-switch count and a time-stamped
log. A phase returns a :class:`PhaseTick` per control period: the command to send and a
:class:`py_trees.common.Status` (RUNNING, SUCCESS or FAILURE) with the reason.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from namo_bt.skills.bystanders import BystanderWatch
from namo_bt.skills.link import Observation
from namo_bt.skills.push_config import PushConfig
from py_trees.common import Status

from namo_bt.control.ik import nominal_push_posture
from namo_bt.control.interface import WholeBodyController
from namo_bt.geometry import Pose2
from namo_bt.pushers import Pusher
from namo_bt.robot_model import ARM_STOW, ROBOT, RobotGeometry
from namo_bt.scene import Scene
from namo_bt.transport.messages import Command


@dataclass
class PhaseTick:
    """One tick of a phase: the command for the next control period and the phase status."""

    command: Command
    status: Status = Status.RUNNING
    reason: str = ""


@dataclass
class PushTask:
    """What is being pushed, in which world, with which controller."""

    scene: Scene                           # static world (fixed obstacles, box sizes, robot footprint)
    box_id: str
    controller: WholeBodyController
    config: PushConfig = field(default_factory=PushConfig)
    switches: int = 0
    log: list[str] = field(default_factory=list)
    #: the gaps to the boxes that stay put, from the start of the current relocation's push
    bystanders: BystanderWatch = field(default_factory=BystanderWatch)

    @property
    def box_size(self) -> tuple[float, ...]:
        return tuple(self.scene.movable_by_id(self.box_id).size)

    @property
    def geometry(self) -> RobotGeometry:
        """The robot that pushes: the scene's (its front edge, arm mount and tracks)."""
        return self.scene.robot.geometry

    @property
    def pusher(self) -> Pusher:
        """The configured pusher (``config.contact``) on the scene's robot."""
        return Pusher(self.config.contact, self.geometry)

    def box_pose(self, obs: Observation) -> Pose2:
        pose = obs.boxes.get(self.box_id)
        if pose is None:
            raise KeyError(f"box '{self.box_id}' is not reported by the backend")
        return pose

    def note(self, obs: Observation, text: str) -> None:
        self.log.append(f"{obs.time:7.2f}s {text}")


def stow_command(left: float = 0.0, right: float = 0.0) -> Command:
    return Command(left, right, tuple(ARM_STOW))


def ready_posture(geometry: RobotGeometry = ROBOT) -> tuple[float, ...]:
    """Arm joints with the pad at the nominal pushing point of ``geometry`` (unfolded before contact)."""
    return tuple(float(q) for q in nominal_push_posture(geometry))


def failed(reason: str) -> PhaseTick:
    """A FAILURE tick with the arm stowed and the tracks stopped."""
    return PhaseTick(stow_command(), Status.FAILURE, reason)


def succeeded(command: Command, reason: str) -> PhaseTick:
    return PhaseTick(command, Status.SUCCESS, reason)
