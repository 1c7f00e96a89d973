"""Robot assembly for PyBullet: tracked base box + Unitree Z1 arm + pusher pad, as one generated URDF.

The base is a box (footprint x (clearance + body height)) whose link frame sits at its centre, so the
PyBullet base pose is the centre of mass. The Z1 (from ``example-robot-data``) hangs off it at the robot's
``arm_mount`` with primitive collision only; the gripper's moving jaw is dropped (it is locked in the arm
model) and the pad, a disc of ``pad_radius``, is fixed at ``pad_offset`` along the tip frame's x axis.
Visual meshes are kept (with absolute paths) only when asked for, since they slow loading.

The base box has the robot's footprint (the scene's: ``Scene.robot.geometry``). A robot whose base cannot
carry the arm (:attr:`~namo_bt.robot_model.RobotGeometry.can_carry_arm`) gets the arm without collision
shapes: the backend still reports arm joints and a TCP, but nothing of it touches the world (only the base
front pushes).
"""

from __future__ import annotations

import hashlib
import math
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from namo_bt.robot_model import (
    ARM_JOINTS,
    ARM_TIP_FRAME,
    ROBOT,
    RobotGeometry,
    example_robot_data_dir,
    z1_urdf_path,
)

BASE_LINK = "base"
PAD_LINK = "pusher_pad"


def base_box_height(geom: RobotGeometry = ROBOT) -> float:
    """Height of the base collision box: tracks (ground clearance) plus body."""
    return geom.ground_clearance + geom.base_height


def com_height(geom: RobotGeometry = ROBOT) -> float:
    """Height of the base link frame (box centre) above the ground when the robot rests on it."""
    return base_box_height(geom) / 2.0


def _rewrite_mesh_uris(root: ET.Element) -> None:
    share = str(example_robot_data_dir())
    for mesh in root.iter("mesh"):
        fn = mesh.get("filename", "")
        if fn.startswith("package://example-robot-data/"):
            mesh.set("filename", share + "/" + fn[len("package://example-robot-data/"):])


def build_urdf_text(geom: RobotGeometry = ROBOT, visuals: bool = False) -> str:
    """URDF text of the whole robot (base + Z1 + pad)."""
    z1 = ET.parse(z1_urdf_path()).getroot()
    robot = ET.Element("robot", name="namo_tracked_z1")
    L, W = geom.footprint
    H = base_box_height(geom)
    base = ET.SubElement(robot, "link", name=BASE_LINK)
    inertial = ET.SubElement(base, "inertial")
    ET.SubElement(inertial, "origin", xyz="0 0 0", rpy="0 0 0")
    ET.SubElement(inertial, "mass", value=f"{geom.base_mass}")
    m = geom.base_mass
    ET.SubElement(inertial, "inertia", ixx=f"{m * (W * W + H * H) / 12}", iyy=f"{m * (L * L + H * H) / 12}",
                  izz=f"{m * (L * L + W * W) / 12}", ixy="0", ixz="0", iyz="0")
    for tag in ("visual", "collision"):
        el = ET.SubElement(base, tag)
        ET.SubElement(el, "origin", xyz="0 0 0", rpy="0 0 0")
        g = ET.SubElement(el, "geometry")
        ET.SubElement(g, "box", size=f"{L} {W} {H}")
        if tag == "visual":
            mat = ET.SubElement(el, "material", name="base_grey")
            ET.SubElement(mat, "color", rgba="0.35 0.35 0.38 1")

    drop_links = {"world", "gripperMover"}
    drop_joints = {"base_static_joint", "jointGripper"}
    carried = geom.can_carry_arm
    for child in z1:
        if child.tag == "link" and child.get("name") not in drop_links:
            if not visuals:
                for v in child.findall("visual"):
                    child.remove(v)
            if child.get("name") == ARM_TIP_FRAME or not carried:  # tip: mesh collision -> none, the pad pushes
                for c in child.findall("collision"):
                    child.remove(c)
            robot.append(child)
        elif child.tag == "joint" and child.get("name") not in drop_joints:
            robot.append(child)
        elif child.tag == "material":
            robot.append(child)
    if visuals:
        _rewrite_mesh_uris(robot)

    mx, my, mz = geom.arm_mount
    mount = ET.SubElement(robot, "joint", name="arm_mount", type="fixed")
    ET.SubElement(mount, "origin", xyz=f"{mx} {my} {mz - com_height(geom)}", rpy="0 0 0")
    ET.SubElement(mount, "parent", link=BASE_LINK)
    ET.SubElement(mount, "child", link="link00")

    pad = ET.SubElement(robot, "link", name=PAD_LINK)
    pin = ET.SubElement(pad, "inertial")
    ET.SubElement(pin, "origin", xyz="0 0 0", rpy="0 0 0")
    ET.SubElement(pin, "mass", value="0.1")
    ET.SubElement(pin, "inertia", ixx="1e-4", iyy="1e-4", izz="1e-4", ixy="0", ixz="0", iyz="0")
    for tag in ("visual", "collision") if carried else ("visual",):
        el = ET.SubElement(pad, tag)
        ET.SubElement(el, "origin", xyz="0 0 0", rpy=f"0 {math.pi / 2} 0")  # disc axis along tip x
        g = ET.SubElement(el, "geometry")
        ET.SubElement(g, "cylinder", radius=f"{geom.pad_radius}", length=f"{geom.pad_thickness}")
        if tag == "visual":
            mat = ET.SubElement(el, "material", name="pad_orange")
            ET.SubElement(mat, "color", rgba="0.95 0.5 0.1 1")
    pj = ET.SubElement(robot, "joint", name="pad_mount", type="fixed")
    ET.SubElement(pj, "origin", xyz=f"{geom.pad_offset} 0 0", rpy="0 0 0")
    ET.SubElement(pj, "parent", link=ARM_TIP_FRAME)
    ET.SubElement(pj, "child", link=PAD_LINK)
    return ET.tostring(robot, encoding="unicode")


def urdf_file(geom: RobotGeometry = ROBOT, visuals: bool = False) -> Path:
    """Write the generated URDF once to a cache file (content-addressed) and return its path."""
    text = build_urdf_text(geom, visuals)
    digest = hashlib.sha1(text.encode()).hexdigest()[:12]
    path = Path(tempfile.gettempdir()) / f"namo_bt_robot_{digest}.urdf"
    if not path.exists():
        tmp = path.with_suffix(f".tmp{id(text)}")
        tmp.write_text(text)
        tmp.replace(path)
    return path


@dataclass(frozen=True)
class RobotIndices:
    """PyBullet ids of the loaded robot: body, arm joint indices (order ``ARM_JOINTS``), tip and pad links."""

    body: int
    arm: tuple[int, ...]
    tip_link: int
    pad_link: int
    arm_lower: tuple[float, ...]
    arm_upper: tuple[float, ...]
    arm_effort: tuple[float, ...]
    arm_max_velocity: tuple[float, ...]


def load_robot(p, client: int, geom: RobotGeometry = ROBOT, visuals: bool = False,
               position=(0.0, 0.0), yaw: float = 0.0) -> RobotIndices:
    """Load the robot into PyBullet client ``client`` (``p`` is the pybullet module) at a planar pose."""
    body = p.loadURDF(str(urdf_file(geom, visuals)), [position[0], position[1], com_height(geom)],
                      p.getQuaternionFromEuler([0, 0, yaw]), useFixedBase=False,
                      flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=client)
    by_name: dict[str, int] = {}
    links: dict[str, int] = {}
    lower, upper, effort, vmax = {}, {}, {}, {}
    for j in range(p.getNumJoints(body, physicsClientId=client)):
        info = p.getJointInfo(body, j, physicsClientId=client)
        name = info[1].decode()
        by_name[name] = j
        links[info[12].decode()] = j
        lower[name], upper[name], effort[name], vmax[name] = info[8], info[9], info[10], info[11]
    arm = tuple(by_name[n] for n in ARM_JOINTS)
    return RobotIndices(body, arm, links[ARM_TIP_FRAME], links[PAD_LINK],
                        tuple(lower[n] for n in ARM_JOINTS), tuple(upper[n] for n in ARM_JOINTS),
                        tuple(effort[n] for n in ARM_JOINTS), tuple(vmax[n] for n in ARM_JOINTS))
