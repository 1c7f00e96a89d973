"""The robot's fixed geometry, shared by the simulator, the IK, the planners and the skills.

One tracked base (a rectangle, differential track drive) with a Unitree Z1 arm mounted on top and a flat
pusher pad at the tool centre point (TCP). The simulator (``sim/``) builds its bodies from these numbers and
Pinocchio loads the same Z1 URDF, so planning, control and physics agree.

:data:`ROBOT` is the built-in robot. A scene's ``robot.footprint`` resizes it (:func:`robot_geometry_for`,
``Scene.robot.geometry``): the planning footprint, the pushers' contact poses, the body pusher's front and
the simulator's base all come from that one description.

Frames: the *base frame* sits on the ground at the footprint centre, x forward, z up. Distances in metres.
"""

from __future__ import annotations

import site
import sys
from dataclasses import dataclass, replace
from functools import lru_cache
from pathlib import Path

#: Joint names of the Z1 arm, in order (the gripper joint is locked and not part of the arm model).
ARM_JOINTS = ("joint1", "joint2", "joint3", "joint4", "joint5", "joint6")
#: Link/frame at the end of the arm; the pusher pad is attached to it.
ARM_TIP_FRAME = "gripperStator"


#: How far the folded Z1 (``ARM_STOW``) reaches behind its base ``link00``: the elbow (joint3) sits 0.338 m
#: behind it, and the upper arm's collision cylinder has a radius of 0.0325 m (from the Z1 URDF).
ARM_FOLD_BEHIND_MOUNT = 0.37
#: Bound on the pad's friction against a box face (the simulator's pad friction): the sideways share of the
#: push force.
PAD_FRICTION_BOUND = 0.5
GRAVITY = 9.81


@dataclass(frozen=True)
class RobotGeometry:
    """Dimensions of the tracked base, arm mount and pusher pad.

    The defaults are the built-in robot (:data:`ROBOT`); a scene's robot is the same robot resized to the
    scene's footprint (:func:`robot_geometry_for`). Whether the base can carry the Z1 arm follows from its
    size (:attr:`can_carry_arm`).
    """

    footprint: tuple[float, float] = (0.9, 0.6)   # base length x width (m)
    base_height: float = 0.30                      # body box height (m), body bottom at ground clearance
    ground_clearance: float = 0.02
    base_mass: float = 60.0                        # kg
    track_width: float = 0.50                      # distance between track centres B (m): w = (vr - vl) / B
    max_track_speed: float = 0.6                   # m/s per track
    traction_force: float = 400.0                  # N: force limit of the velocity source (stalls above it)
    arm_mount: tuple[float, float, float] = (0.20, 0.0, 0.32)  # Z1 base (link00) in the base frame
    pad_offset: float = 0.10                       # pad centre along the tip frame's x axis (m)
    pad_radius: float = 0.05                       # disc pad radius (m)
    pad_thickness: float = 0.02
    push_tcp_forward: float = 0.62                 # nominal TCP x in the base frame while pushing
    push_tcp_height: float = 0.28                  # nominal TCP height above the ground while pushing

    @property
    def front_x(self) -> float:
        """x of the base's front edge in the base frame."""
        return self.footprint[0] / 2.0

    @property
    def min_arm_footprint(self) -> tuple[float, float]:
        """The smallest base (length, width) that can carry the Z1 arm as this robot mounts it.

        Length: the larger of two bounds.

        * The folded arm must lie over the deck: the planners plan for the footprint rectangle only, so a
          stowed arm that overhangs it would hit walls and boxes unplanned. The arm base sits
          ``front_x - arm_mount[0]`` behind the front (0.25 m) and folds :data:`ARM_FOLD_BEHIND_MOUNT`
          (0.37 m) further back: at least 0.62 m.
        * Pushing must not tip the base backwards: the box pushes back on the pad with at most the tracks'
          ``traction_force`` (400 N) at ``push_tcp_height`` (0.28 m), which the base's weight (60 kg) must
          hold about its rear edge: L/2 * m g >= F h, at least 0.38 m.

        Width: the pad's sideways friction force (at most :data:`PAD_FRICTION_BOUND` of the push force) must
        not tip the base over a side edge: W/2 * m g >= 0.5 F h, at least 0.19 m.
        """
        fold, tip_length, tip_width = self._arm_bounds()
        return (max(fold, tip_length), tip_width)

    def _arm_bounds(self) -> tuple[float, float, float]:
        """(folded-arm length, tipping length, tipping width) bounds of :attr:`min_arm_footprint`."""
        lever = 2.0 * self.traction_force * self.push_tcp_height / (self.base_mass * GRAVITY)
        fold = self.front_x - self.arm_mount[0] + ARM_FOLD_BEHIND_MOUNT
        return fold, lever, PAD_FRICTION_BOUND * lever

    @property
    def arm_problem(self) -> str:
        """Why this base cannot carry the Z1 arm ("" when it can); see :attr:`min_arm_footprint`."""
        (length, width), (fold, tip_length, tip_width) = self.footprint, self._arm_bounds()
        problems = []
        if length < fold:
            problems.append(f"the folded arm needs a base at least {fold:.2f} m long, this one is {length:g} m")
        if length < tip_length:
            problems.append(f"pushing would tip a base shorter than {tip_length:.2f} m, this one is {length:g} m")
        if width < tip_width:
            problems.append(f"pushing would tip a base narrower than {tip_width:.2f} m, this one is {width:g} m")
        return "; ".join(problems)

    @property
    def can_carry_arm(self) -> bool:
        """Whether the base is large enough for the Z1 arm (:attr:`min_arm_footprint`)."""
        return not self.arm_problem


@dataclass(frozen=True)
class CameraMount:
    """Monocular camera rigidly mounted on the base (for AprilTag box perception).

    Pose in the base frame: position plus pitch (rad, positive looks down); it looks along base +x.
    Pinhole intrinsics follow from the image size and vertical field of view: f = (H/2)/tan(fov/2).
    """

    position: tuple[float, float, float] = (0.30, 0.0, 0.95)
    pitch: float = 0.35
    width: int = 640
    height: int = 480
    fov_deg: float = 60.0          # vertical field of view
    near: float = 0.05
    far: float = 12.0

    @property
    def focal_px(self) -> float:
        import math

        return (self.height / 2.0) / math.tan(math.radians(self.fov_deg) / 2.0)

    @property
    def intrinsics(self) -> tuple[float, float, float, float]:
        """Nominal (fx, fy, cx, cy) in pixels. PyBullet's tiny renderer puts the principal point half a
        pixel off, at (W/2 + 0.5, H/2 - 0.5): use ``namo_bt.sim.tags.intrinsics_for`` for simulated images."""
        f = self.focal_px
        return (f, f, self.width / 2.0, self.height / 2.0)


CAMERA = CameraMount()

#: The built-in robot. Code that needs a dimension reads it from the scene's robot (``Scene.robot.geometry``)
#: or, for the built-in robot, from here; never retype it.
ROBOT = RobotGeometry()


def robot_geometry_for(footprint: tuple[float, float], base: RobotGeometry | None = None) -> RobotGeometry:
    """The robot ``base`` (default :data:`ROBOT`) resized to ``footprint`` (length, width).

    What is fixed relative to the base's front edge stays there, so contact poses scale with the base: the
    arm mount and the nominal pushing TCP keep their distances behind and ahead of the front (0.25 m and
    0.17 m for the built-in robot), hence the arm reaches the box face as on the default robot. The track
    width keeps its share of the base width (0.5 of 0.6 m). Heights, mass, traction and pad are unchanged.
    The built-in footprint gives back exactly :data:`ROBOT` (every derived number is bit-identical).
    """
    base = ROBOT if base is None else base
    length, width = float(footprint[0]), float(footprint[1])
    if length <= 0.0 or width <= 0.0:
        raise ValueError(f"footprint {footprint} must have a positive length and width")
    shift = length / 2.0 - base.front_x            # how far the front edge moves forward
    mx, my, mz = base.arm_mount
    return replace(base, footprint=(length, width), arm_mount=(mx + shift, my, mz),
                   push_tcp_forward=base.push_tcp_forward + shift,
                   track_width=base.track_width * (width / base.footprint[1]))


#: Arm joint positions used when driving (folded, pad above the base front): also the IK seed.
ARM_STOW = (0.0, 0.26178, -0.26178, 0.0, 0.0, 0.0)


def _search_roots() -> list[Path]:
    roots = [Path(p) for p in site.getsitepackages()]
    user = site.getusersitepackages()
    if user:
        roots.append(Path(user))
    roots += [Path(p) for p in sys.path if p.endswith("site-packages")]
    return roots


@lru_cache(maxsize=1)
def example_robot_data_dir() -> Path:
    """Root of the ``example-robot-data`` share directory installed by the PyPI package (cmeel prefix)."""
    for root in _search_roots():
        candidate = root / "cmeel.prefix" / "share" / "example-robot-data"
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError(
        "example-robot-data is not installed (pip install example-robot-data): the Z1 URDF is missing"
    )


def z1_urdf_path() -> Path:
    """Absolute path of the Unitree Z1 URDF shipped with ``example-robot-data``."""
    return example_robot_data_dir() / "robots" / "z1_description" / "urdf" / "z1.urdf"
