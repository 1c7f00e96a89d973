"""The simulated world: a PyBullet scene built from a :class:`~namo_bt.scene.Scene`, plus the robot.

One :class:`SimWorld` owns one PyBullet client. It builds the floor (plane, optional friction patches),
static obstacles, boundary walls and boxes, loads the scene's robot (``scene.robot.geometry``: the base box
has the scene's footprint) and drives it: the tracked base is a force-limited velocity source (a fixed
constraint whose target pose integrates the unicycle kinematics of the commanded track speeds, capped at
the traction force so the base stalls against heavy boxes), the arm joints are position controlled.
Everything runs at a fixed dt with fixed solver settings, and rebuilding resets the PyBullet world, so the
same scene, seed and commands give bit-identical results.
"""

from __future__ import annotations

import inspect
import logging
import math

import numpy as np
import pybullet as p
import shapely
from namo_bt.sim.physics import DEFAULT_PHYSICS, PhysicsSettings
from namo_bt.sim.robot import RobotIndices, com_height, load_robot

from namo_bt.robot_model import ARM_STOW, CAMERA, CameraMount, RobotGeometry
from namo_bt.scene import Scene
from namo_bt.transport.messages import (
    CameraImage,
    ObjectPose,
    ObjectPoses,
    RobotState,
    encode_objects,
    encode_state,
)
from namo_bt.transport.step_codec import encode_step_reply

log = logging.getLogger(__name__)

FIXED_HEIGHT = 1.0          # m, height of static obstacles and boundary walls
WALL_THICKNESS = 0.2
PATCH_TOP = 0.0005          # floor friction tiles: top 0.5 mm above the plane ...
PATCH_DEPTH = 0.005         # ... bottom below it ...
PATCH_BEVEL = 0.05          # ... and bevelled edges, so a sliding box rides onto a patch instead of jamming
PLANE_FRICTION = 1.0        # so a box's own coefficient is the effective one (friction multiplies)
PAD_FRICTION = 0.5
MAX_LEAD = 0.05             # m: anti-windup of the base target pose ahead of the measured pose
MAX_YAW_LEAD = 0.15         # rad
CONSTRAINT_ERP = 0.8
ESTOP_BRAKE_FACTOR = 4.0    # e-stop brakes with this multiple of the traction force


def _tags_module():
    """``namo_bt.sim.tags`` (AprilTag plates and camera rendering) if it is available, else None."""
    try:
        from namo_bt.sim import tags
    except ImportError:
        return None
    return tags


class SimWorld:
    """A scene + robot in one PyBullet client, advanced in fixed steps."""

    def __init__(self, scene: Scene, seed: int = 0, physics: PhysicsSettings = DEFAULT_PHYSICS,
                 gui: bool = False, visuals: bool = False, geom: RobotGeometry | None = None,
                 camera: CameraMount = CAMERA):
        """``geom``: the robot to build; default the scene's own (``scene.robot.geometry``, also after a
        rebuild with another scene)."""
        self.physics = physics
        self._geom_override = geom
        self.camera = camera
        self.gui = gui
        self.visuals = visuals or gui
        self.cid = p.connect(p.GUI if gui else p.DIRECT)
        self.scene = scene
        self.seed = seed
        self.build(scene, seed)

    # ----------------------------------------------------------------------------------------------
    # building
    # ----------------------------------------------------------------------------------------------
    def build(self, scene: Scene, seed: int = 0) -> None:
        """(Re)build the whole world from ``scene``; raises on a PyBullet failure."""
        c = self.cid
        self.geom = self._geom_override if self._geom_override is not None else scene.robot.geometry
        p.resetSimulation(physicsClientId=c)
        tags = _tags_module()
        if tags is not None and hasattr(tags, "forget_tag_plates"):
            tags.forget_tag_plates(c)     # PyBullet reuses body ids after a reset
        p.setPhysicsEngineParameter(fixedTimeStep=self.physics.dt, numSolverIterations=self.physics.solver_iterations,
                                    numSubSteps=0, deterministicOverlappingPairs=1,
                                    numNonContactInnerIterations=self.physics.non_contact_iterations, physicsClientId=c)
        if self.physics.contact_erp is not None:
            p.setPhysicsEngineParameter(contactERP=self.physics.contact_erp, physicsClientId=c)
        p.setGravity(0, 0, -9.81, physicsClientId=c)
        if self.gui:
            p.configureDebugVisualizer(p.COV_ENABLE_RENDERING, 0, physicsClientId=c)
        plane = p.createMultiBody(0, p.createCollisionShape(p.GEOM_PLANE, physicsClientId=c), physicsClientId=c)
        p.changeDynamics(plane, -1, lateralFriction=PLANE_FRICTION, physicsClientId=c)
        self.plane = plane
        self.patch_bodies: list[int] = []
        for patch in scene.floor:
            body = self._friction_patch(patch.center, patch.size, patch.yaw)
            self.patch_bodies.append(body)
            p.changeDynamics(body, -1, lateralFriction=patch.friction, physicsClientId=c)
        self.fixed_bodies: dict[str, list[int]] = {}
        for f in scene.fixed:
            if f.center is not None and f.size is not None:
                self.fixed_bodies[f.id] = [self._static_box(f.center, (*f.size, FIXED_HEIGHT), f.yaw,
                                                            FIXED_HEIGHT / 2, (0.5, 0.5, 0.5, 1))]
            else:
                self.fixed_bodies[f.id] = self._static_polygon(f.polygon)
        self._boundary_walls(scene.bounds)
        self.box_ids: dict[str, int] = {}
        attach = getattr(tags, "attach_tag_plates", None)
        for b in scene.movable:
            half = [s / 2 for s in b.size]
            col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=c)
            vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=(0.8, 0.6, 0.35, 1), physicsClientId=c)
            body = p.createMultiBody(b.mass, col, vis, [b.pose.x, b.pose.y, b.size[2] / 2],
                                     p.getQuaternionFromEuler([0, 0, b.pose.yaw]),
                                     useMaximalCoordinates=self.physics.maximal_coordinate_boxes, physicsClientId=c)
            p.changeDynamics(body, -1, lateralFriction=b.friction, physicsClientId=c)
            self.box_ids[b.id] = body
            if b.tags and attach is not None:
                self._attach_tags(attach, body, b.size, dict(b.tags), b.id)
        self.body_to_box = {v: k for k, v in self.box_ids.items()}

        start = scene.robot.start
        self.robot: RobotIndices = load_robot(p, c, self.geom, self.visuals, (start.x, start.y), start.yaw)
        rb = self.robot.body
        for j in range(-1, p.getNumJoints(rb, physicsClientId=c)):
            p.changeDynamics(rb, j, lateralFriction=0.0, physicsClientId=c)   # traction is the constraint's
        p.changeDynamics(rb, self.robot.pad_link, lateralFriction=PAD_FRICTION, physicsClientId=c)
        # The base's traction is the constraint, not floor contact: let it ignore the friction tiles (their
        # bevelled rim would otherwise catch the z-held base box).
        for patch_body in self.patch_bodies:
            for link in range(-1, p.getNumJoints(rb, physicsClientId=c)):
                p.setCollisionFilterPair(rb, patch_body, link, -1, 0, physicsClientId=c)
        self.z_com = com_height(self.geom)
        self.constraint = p.createConstraint(rb, -1, -1, -1, p.JOINT_FIXED, [0, 0, 0], [0, 0, 0],
                                             [start.x, start.y, self.z_com],
                                             childFrameOrientation=p.getQuaternionFromEuler([0, 0, start.yaw]),
                                             physicsClientId=c)
        self.target = [start.x, start.y, start.yaw]
        self.tracks_cmd = (0.0, 0.0)
        self.arm_target = tuple(ARM_STOW)
        for j, q in zip(self.robot.arm, ARM_STOW, strict=True):
            p.resetJointState(rb, j, q, 0.0, physicsClientId=c)
        self._apply_arm_target()
        self.estopped = False
        self.time = 0.0
        self.steps = 0
        self.scene = scene
        self.seed = seed
        self._apply_constraint(self.geom.traction_force)
        if self.gui:
            p.configureDebugVisualizer(p.COV_ENABLE_RENDERING, 1, physicsClientId=c)

    def _attach_tags(self, attach, body: int, size, tags: dict, box_id: str) -> None:
        kwargs = {}
        params = inspect.signature(attach).parameters
        if "box_id" in params:
            kwargs["box_id"] = box_id
        try:
            attach(self.cid, body, tuple(size), tags, **kwargs)
        except Exception as exc:  # a perception add-on must not take the backend down
            log.warning("tag plates for body %d not attached: %s", body, exc)

    def _static_box(self, center, size, yaw: float, z: float, rgba) -> int:
        c = self.cid
        half = [s / 2 for s in size]
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=c)
        vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=rgba, physicsClientId=c)
        return p.createMultiBody(0, col, vis, [center[0], center[1], z], p.getQuaternionFromEuler([0, 0, yaw]),
                                 physicsClientId=c)

    def _friction_patch(self, center, size, yaw: float) -> int:
        """A static floor tile: a flat frustum whose top face is the patch, with shallow bevelled edges."""
        c = self.cid
        hx, hy = size[0] / 2, size[1] / 2
        b = PATCH_BEVEL
        verts = [[sx * hx, sy * hy, PATCH_TOP] for sx in (-1, 1) for sy in (-1, 1)]
        verts += [[sx * (hx + b), sy * (hy + b), -PATCH_DEPTH] for sx in (-1, 1) for sy in (-1, 1)]
        col = p.createCollisionShape(p.GEOM_MESH, vertices=verts, physicsClientId=c)
        vis = p.createVisualShape(p.GEOM_BOX, halfExtents=[hx, hy, PATCH_TOP], rgbaColor=(0.6, 0.75, 0.6, 1),
                                  physicsClientId=c)
        return p.createMultiBody(0, col, vis, [center[0], center[1], 0.0], p.getQuaternionFromEuler([0, 0, yaw]),
                                 physicsClientId=c)

    def _static_polygon(self, polygon) -> list[int]:
        """An extruded polygon as static convex prisms (constrained Delaunay triangles)."""
        c = self.cid
        bodies = []
        for tri in shapely.get_parts(shapely.constrained_delaunay_triangles(polygon)):
            pts = list(tri.exterior.coords)[:3]
            verts = [[x, y, z] for z in (0.0, FIXED_HEIGHT) for x, y in pts]
            col = p.createCollisionShape(p.GEOM_MESH, vertices=verts, physicsClientId=c)
            vis = p.createVisualShape(p.GEOM_MESH, vertices=verts,
                                      indices=[0, 1, 2, 3, 5, 4, 0, 3, 1, 1, 3, 4, 1, 4, 2, 2, 4, 5, 2, 5, 0, 0, 5, 3],
                                      rgbaColor=(0.5, 0.5, 0.5, 1), physicsClientId=c)
            bodies.append(p.createMultiBody(0, col, vis, [0, 0, 0], physicsClientId=c))
        return bodies

    def _boundary_walls(self, bounds) -> None:
        xmin, ymin, xmax, ymax = bounds
        t = WALL_THICKNESS
        w, h = xmax - xmin, ymax - ymin
        rgba = (0.4, 0.4, 0.45, 1)
        for center, size in ((((xmin + xmax) / 2, ymin - t / 2), (w + 2 * t, t)),
                             (((xmin + xmax) / 2, ymax + t / 2), (w + 2 * t, t)),
                             ((xmin - t / 2, (ymin + ymax) / 2), (t, h)),
                             ((xmax + t / 2, (ymin + ymax) / 2), (t, h))):
            self._static_box(center, (*size, FIXED_HEIGHT), 0.0, FIXED_HEIGHT / 2, rgba)

    def close(self) -> None:
        try:
            p.disconnect(physicsClientId=self.cid)
        except p.error:
            pass

    # ----------------------------------------------------------------------------------------------
    # commands
    # ----------------------------------------------------------------------------------------------
    def set_tracks(self, left: float, right: float) -> None:
        """Apply track speeds (already validated). A change to zero re-anchors the base where it is."""
        if self.estopped:
            left = right = 0.0
        if (left, right) == (0.0, 0.0) and self.tracks_cmd != (0.0, 0.0):
            self._anchor_target()
        self.tracks_cmd = (float(left), float(right))

    def set_arm_target(self, q) -> None:
        self.arm_target = tuple(float(x) for x in q)
        self._apply_arm_target()

    def set_estop(self, engage: bool) -> None:
        """Engage: zero the tracks and hold the arm where it is; release: accept commands again."""
        if engage:
            self.tracks_cmd = (0.0, 0.0)
            self._anchor_target()
            self.set_arm_target(self.arm_positions())
        self.estopped = engage
        self._apply_constraint(self.geom.traction_force * (ESTOP_BRAKE_FACTOR if engage else 1.0))

    def _anchor_target(self) -> None:
        x, y, yaw = self.base_pose_tuple()
        self.target = [x, y, yaw]

    def _apply_arm_target(self) -> None:
        c, rb = self.cid, self.robot.body
        for j, q, f, vmax in zip(self.robot.arm, self.arm_target, self.robot.arm_effort,
                                 self.robot.arm_max_velocity, strict=True):
            p.setJointMotorControl2(rb, j, p.POSITION_CONTROL, targetPosition=q, force=f, maxVelocity=vmax,
                                    positionGain=0.2, velocityGain=1.0, physicsClientId=c)

    def _apply_constraint(self, max_force: float) -> None:
        x, y, yaw = self.target
        p.changeConstraint(self.constraint, [x, y, self.z_com], p.getQuaternionFromEuler([0, 0, yaw]),
                           maxForce=max_force, erp=CONSTRAINT_ERP, physicsClientId=self.cid)

    # ----------------------------------------------------------------------------------------------
    # stepping
    # ----------------------------------------------------------------------------------------------
    def step(self, n: int = 1) -> None:
        """Advance ``n`` physics steps with the current commands.

        This runs twice per control period, so it calls PyBullet directly instead of through the helpers
        (bit-identical results; PyBullet's own yaw/quaternion conversions are kept for that reason).
        """
        dt = self.physics.dt
        force = self.geom.traction_force * (ESTOP_BRAKE_FACTOR if self.estopped else 1.0)
        B = self.geom.track_width
        c, rb, constraint, z = self.cid, self.robot.body, self.constraint, self.z_com
        cos, sin, atan2 = math.cos, math.sin, math.atan2
        for _ in range(n):
            left, right = self.tracks_cmd
            if left != 0.0 or right != 0.0:
                v = 0.5 * (left + right)
                w = (right - left) / B
                tx, ty, tyaw = self.target
                tx += v * cos(tyaw + 0.5 * w * dt) * dt
                ty += v * sin(tyaw + 0.5 * w * dt) * dt
                tyaw += w * dt
                (mx, my, _), orn = p.getBasePositionAndOrientation(rb, physicsClientId=c)
                myaw = p.getEulerFromQuaternion(orn)[2]
                ex, ey = tx - mx, ty - my
                dist = math.hypot(ex, ey)
                if dist > MAX_LEAD:
                    tx, ty = mx + ex * MAX_LEAD / dist, my + ey * MAX_LEAD / dist
                eyaw = atan2(sin(tyaw - myaw), cos(tyaw - myaw))
                if abs(eyaw) > MAX_YAW_LEAD:
                    tyaw = myaw + math.copysign(MAX_YAW_LEAD, eyaw)
                self.target = [tx, ty, tyaw]
                p.changeConstraint(constraint, [tx, ty, z], p.getQuaternionFromEuler([0, 0, tyaw]),
                                   maxForce=force, erp=CONSTRAINT_ERP, physicsClientId=c)
            p.stepSimulation(physicsClientId=c)
        self.steps += n
        self.time = self.steps * dt

    # ----------------------------------------------------------------------------------------------
    # reading
    # ----------------------------------------------------------------------------------------------
    def base_pose_tuple(self) -> tuple[float, float, float]:
        pos, orn = p.getBasePositionAndOrientation(self.robot.body, physicsClientId=self.cid)
        yaw = p.getEulerFromQuaternion(orn)[2]
        return (pos[0], pos[1], yaw)

    def arm_positions(self) -> tuple[float, ...]:
        states = p.getJointStates(self.robot.body, self.robot.arm, physicsClientId=self.cid)
        return tuple(s[0] for s in states)

    def _state_fields(self) -> tuple:
        """The robot's state read from PyBullet, in the field order of ``RobotState`` after ``seq, time``."""
        c, rb = self.cid, self.robot.body
        x, y, yaw = self.base_pose_tuple()
        lin, ang = p.getBaseVelocity(rb, physicsClientId=c)
        v = lin[0] * math.cos(yaw) + lin[1] * math.sin(yaw)
        w = ang[2]
        half = 0.5 * w * self.geom.track_width
        joints = p.getJointStates(rb, self.robot.arm, physicsClientId=c)
        pad = p.getLinkState(rb, self.robot.pad_link, physicsClientId=c)
        boxes = self.body_to_box
        contacts = tuple(sorted({boxes[cp[2]] for cp in p.getContactPoints(bodyA=rb, physicsClientId=c)
                                 if cp[2] in boxes}))
        return ((x, y, yaw), (v, w), (v - half, v + half), self.tracks_cmd, tuple(j[0] for j in joints),
                tuple(j[1] for j in joints), self.arm_target, (*pad[4], *pad[5]), self.estopped, contacts)

    def state(self, seq: int, stopped: bool = False) -> RobotState:
        from namo_bt.geometry import Pose2

        base, vel, tracks, cmd, q, dq, target, tcp, estop, contacts = self._state_fields()
        return RobotState(seq=seq, time=self.time, base=Pose2(*base), velocity=vel, tracks=tracks, tracks_cmd=cmd,
                          arm_q=q, arm_dq=dq, arm_target=target, tcp=tcp, estop=estop, stopped=stopped,
                          contacts=contacts, steps=self.steps)

    def _object_fields(self) -> list[tuple[str, tuple[float, ...]]]:
        out = []
        for oid, body in self.box_ids.items():
            pos, orn = p.getBasePositionAndOrientation(body, physicsClientId=self.cid)
            out.append((oid, (*pos, *orn)))
        return out

    def objects(self, seq: int) -> ObjectPoses:
        return ObjectPoses(seq, self.time, {oid: ObjectPose(v[:3], v[3:]) for oid, v in self._object_fields()})

    def encoded_snapshot(self, seq: int, stopped: bool = False) -> tuple[bytes, bytes]:
        """``state(seq).encode(), objects(seq).encode()`` without the dataclasses: the backend's per-step path."""
        base, vel, tracks, cmd, q, dq, target, tcp, estop, contacts = self._state_fields()
        state = encode_state(seq, self.time, base, vel, tracks, cmd, q, dq, target, tcp, estop, stopped,
                             contacts, self.steps)
        return state, encode_objects(seq, self.time, self._object_fields())

    def binary_step_reply(self, seq: int, stopped: bool = False) -> bytes:
        """The binary ``sim/step`` reply (``namo_bt.transport.step_codec``) for the current state."""
        base, vel, tracks, cmd, q, dq, target, tcp, estop, contacts = self._state_fields()
        numbers = (*base, *vel, *tracks, *cmd, *q, *dq, *target, *tcp)
        return encode_step_reply(seq, self.time, self.steps, numbers, estop, stopped, self._object_fields(),
                                 contacts)

    def camera_pose(self) -> np.ndarray:
        """4x4 camera-to-world transform (OpenCV convention: x right, y down, z forward)."""
        x, y, yaw = self.base_pose_tuple()
        try:
            from namo_bt.perception.camera import camera_pose_from_base

            from namo_bt.geometry import Pose2
        except ImportError:
            pass
        else:   # perception's own camera model, so images and pose estimation agree exactly
            return np.asarray(camera_pose_from_base(Pose2(x, y, yaw), self.camera), dtype=float)
        cam = self.camera
        cy, sy = math.cos(yaw), math.sin(yaw)
        R_base = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
        eye = np.array([x, y, 0.0]) + R_base @ np.array(cam.position)
        fwd = R_base @ np.array([math.cos(cam.pitch), 0.0, -math.sin(cam.pitch)])
        up = R_base @ np.array([math.sin(cam.pitch), 0.0, math.cos(cam.pitch)])
        right = np.cross(fwd, up)
        T = np.eye(4)
        T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = right, -up, fwd, eye
        return T

    def sync_visuals(self) -> None:
        """Move tag plates onto their boxes (needed before drawing: GUI frames, renders)."""
        tags = _tags_module()
        if tags is not None and hasattr(tags, "sync_tag_plates"):
            tags.sync_tag_plates(self.cid)

    def render(self, seq: int = 0) -> CameraImage:
        cam = self.camera
        T = self.camera_pose()
        tags = _tags_module()
        if tags is not None and hasattr(tags, "render_camera") and hasattr(tags, "intrinsics_for"):
            rgb, _depth = tags.render_camera(self.cid, T, cam)
            return CameraImage(cam.width, cam.height, tuple(tags.intrinsics_for(cam)),
                               tuple(tuple(r) for r in T.tolist()), self.time,
                               np.ascontiguousarray(rgb, dtype=np.uint8).tobytes(), seq)
        self.sync_visuals()
        eye, fwd, up = T[:3, 3], T[:3, 2], -T[:3, 1]
        view = p.computeViewMatrix(eye.tolist(), (eye + fwd).tolist(), up.tolist(), physicsClientId=self.cid)
        proj = p.computeProjectionMatrixFOV(cam.fov_deg, cam.width / cam.height, cam.near, cam.far,
                                            physicsClientId=self.cid)
        _, _, rgba, _, _ = p.getCameraImage(cam.width, cam.height, view, proj, renderer=p.ER_TINY_RENDERER,
                                            flags=p.ER_NO_SEGMENTATION_MASK, physicsClientId=self.cid)
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(cam.height, cam.width, 4)[:, :, :3]
        return CameraImage(cam.width, cam.height, cam.intrinsics, tuple(tuple(r) for r in T.tolist()),
                           self.time, np.ascontiguousarray(rgb).tobytes(), seq)
