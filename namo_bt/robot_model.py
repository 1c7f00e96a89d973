"""The robot's fixed geometry, shared by the simulator, the IK, the planners and the skills.

One tracked base (a rectangle, differential track drive) with a Unitree Z1 arm mounted on top and a flat
pusher pad at the tool centre point (TCP). The simulator (``sim/``) builds its bodies from these numbers and
Pinocchio loads the same Z1 URDF, so planning, control and physics agree.

Frames: the *base frame* sits on the ground at the footprint centre, x forward, z up. Distances in metres.
"""

from __future__ import annotations

import site
import sys
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

#: Joint names of the Z1 arm, in order (the gripper joint is locked and not part of the arm model).
ARM_JOINTS = ("joint1", "joint2", "joint3", "joint4", "joint5", "joint6")
#: Link/frame at the end of the arm; the pusher pad is attached to it.
ARM_TIP_FRAME = "gripperStator"


@dataclass(frozen=True)
class RobotGeometry:
    """Dimensions of the tracked base, arm mount and pusher pad."""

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

#: The default robot. Code that needs a dimension should read it from here, never retype it.
ROBOT = RobotGeometry()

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
