"""Vectorised kinematic model of the tracked base + Z1 arm for training the whole-body policy (Eq. 15-16).

Everything is batched over ``n`` environments in numpy so thousands of env-steps per second fit on one core:

* :class:`Z1Kinematics` -- forward kinematics of the Unitree Z1 written from its URDF joint origins (all joint
  origins have zero rpy, so each joint is a translation followed by a rotation about one axis), the pad-centre
  (TCP) Jacobian, and a batched damped-least-squares (DLS) position IK. A test checks it against Pinocchio.
* :func:`generate_references` -- moving TCP targets that look like real pushing references: random boxes are
  pushed toward random relocation goals by an ideal quasi-static pusher (sticking contact, the Lynch limit
  surface of ``namo_bt.contact``), with the within-face anchor (L/C/R) re-selected online, so the target
  jumps at anchor switches, speeds up, slows down and pauses.
* :class:`KinematicWBCModel` -- the robot: a unicycle base driven by left/right track speeds with randomised
  command latency, track lag, slip and effective track width; an arm whose joints follow their targets with a
  first-order lag and a velocity limit; a fixed obstacle beside the push path; a local occupancy grid.

One contact segment per episode: face switches are carried out by the skills (disengage, reposition,
re-contact) and start a new segment, i.e. a new episode from a perturbed contact pose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from namo_bt.contact import FACES, ContactMode, anchor_point, inward_normal, limit_surface_c
from namo_bt.control.observation import OCC_CELLS, OCC_RESOLUTION
from namo_bt.robot_model import ARM_STOW, ROBOT

# --------------------------------------------------------------------------------------------- Z1 arm
#: (origin xyz in the parent frame, rotation axis index 0=x 1=y 2=z) for joint1..joint6 of z1.urdf.
Z1_JOINTS: tuple[tuple[tuple[float, float, float], int], ...] = (
    ((0.0, 0.0, 0.0585), 2),
    ((0.0, 0.0, 0.045), 1),
    ((-0.35, 0.0, 0.0), 1),
    ((0.218, 0.0, 0.057), 1),
    ((0.07, 0.0, 0.0), 2),
    ((0.0492, 0.0, 0.0), 0),
)
#: Fixed joint link06 -> gripperStator (the tip frame of ``namo_bt.robot_model.ARM_TIP_FRAME``).
Z1_TIP_OFFSET = (0.051, 0.0, 0.0)
Z1_LOWER = np.array([-2.6179938779914944, 0.0, -2.8797932657906435, -1.5184364492350666,
                     -1.3439035240356338, -2.792526803190927])
Z1_UPPER = np.array([2.6179938779914944, 2.9670597283903604, 0.0, 1.5184364492350666,
                     1.3439035240356338, 2.792526803190927])
Z1_MAX_VEL = 3.1415


def _axis_rotation(angle: np.ndarray, axis: int) -> np.ndarray:
    """Batched rotation matrices (n, 3, 3) about a principal axis."""
    c, s = np.cos(angle), np.sin(angle)
    n = angle.shape[0]
    r = np.zeros((n, 3, 3))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    r[:, axis, axis] = 1.0
    r[:, i, i] = c
    r[:, j, j] = c
    r[:, i, j] = -s
    r[:, j, i] = s
    return r


@dataclass
class Z1Kinematics:
    """Batched FK, TCP Jacobian and DLS IK of the Z1 in its base frame (``link00``).

    The TCP is the pusher-pad centre: ``pad_offset`` along the tip frame's x axis.
    """

    pad_offset: float = ROBOT.pad_offset
    damping: float = 0.05
    max_step: float = 0.35           # rad: per-iteration joint step bound (keeps DLS stable far from target)

    def fk(self, q: np.ndarray, with_jacobian: bool = False) -> tuple[np.ndarray, np.ndarray | None]:
        """TCP position (n, 3) and optionally its position Jacobian (n, 3, 6) for joint angles (n, 6)."""
        q = np.atleast_2d(q)
        n = q.shape[0]
        rot = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
        pos = np.zeros((n, 3))
        origins, axes = [], []
        for k, (offset, axis) in enumerate(Z1_JOINTS):
            pos = pos + rot @ np.asarray(offset)
            axes.append(rot[:, :, axis].copy())
            origins.append(pos.copy())
            rot = rot @ _axis_rotation(q[:, k], axis)
        pos = pos + rot @ np.asarray(Z1_TIP_OFFSET)
        tcp = pos + rot[:, :, 0] * self.pad_offset
        if not with_jacobian:
            return tcp, None
        jac = np.empty((n, 3, 6))
        for k in range(6):
            jac[:, :, k] = np.cross(axes[k], tcp - origins[k])
        return tcp, jac

    def tip_rotation(self, q: np.ndarray) -> np.ndarray:
        """Orientation (n, 3, 3) of the tip frame."""
        q = np.atleast_2d(q)
        rot = np.broadcast_to(np.eye(3), (q.shape[0], 3, 3)).copy()
        for k, (_offset, axis) in enumerate(Z1_JOINTS):
            rot = rot @ _axis_rotation(q[:, k], axis)
        return rot

    def solve(self, q0: np.ndarray, target: np.ndarray, iterations: int = 3) -> tuple[np.ndarray, np.ndarray]:
        """Position DLS IK from seed ``q0`` (n, 6) toward ``target`` (n, 3); returns (q, residual (n,))."""
        q = np.array(np.atleast_2d(q0), dtype=float)
        target = np.atleast_2d(target)
        eye = np.eye(3) * self.damping**2
        for _ in range(iterations):
            tcp, jac = self.fk(q, with_jacobian=True)
            err = target - tcp
            jjt = jac @ np.swapaxes(jac, 1, 2) + eye
            dq = np.einsum("nji,nj->ni", jac, np.linalg.solve(jjt, err[..., None])[..., 0])
            scale = np.minimum(1.0, self.max_step / (np.abs(dq).max(axis=1, keepdims=True) + 1e-12))
            q = np.clip(q + dq * scale, Z1_LOWER, Z1_UPPER)
        tcp, _ = self.fk(q)
        return q, np.linalg.norm(target - tcp, axis=1)


ARM_MOUNT = np.asarray(ROBOT.arm_mount)
#: Nominal pushing TCP in the base frame and in the arm frame (the comfortable workspace centre).
NOMINAL_TCP_BASE = np.array([ROBOT.push_tcp_forward, 0.0, ROBOT.push_tcp_height])
NOMINAL_TCP_ARM = NOMINAL_TCP_BASE - ARM_MOUNT


def world_to_base(base: np.ndarray, p: np.ndarray) -> np.ndarray:
    """World points p (n, ..., 3) into base frames base (n, 3) = (x, y, yaw)."""
    c, s = np.cos(base[:, 2]), np.sin(base[:, 2])
    extra = (slice(None),) + (None,) * (p.ndim - 2)
    dx = p[..., 0] - base[:, 0][extra]
    dy = p[..., 1] - base[:, 1][extra]
    out = np.empty_like(p)
    out[..., 0] = c[extra] * dx + s[extra] * dy
    out[..., 1] = -s[extra] * dx + c[extra] * dy
    out[..., 2] = p[..., 2]
    return out


def base_to_world(base: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Base-frame points p (n, ..., 3) into the world."""
    c, s = np.cos(base[:, 2]), np.sin(base[:, 2])
    extra = (slice(None),) + (None,) * (p.ndim - 2)
    out = np.empty_like(p)
    out[..., 0] = base[:, 0][extra] + c[extra] * p[..., 0] - s[extra] * p[..., 1]
    out[..., 1] = base[:, 1][extra] + s[extra] * p[..., 0] + c[extra] * p[..., 1]
    out[..., 2] = p[..., 2]
    return out


def rotate_vectors(yaw: np.ndarray, v: np.ndarray, inverse: bool = False) -> np.ndarray:
    """Rotate vectors v (n, ..., 3) about z by yaw (n,) (or by -yaw)."""
    c, s = np.cos(yaw), np.sin(yaw)
    if inverse:
        s = -s
    extra = (slice(None),) + (None,) * (v.ndim - 2)
    out = np.empty_like(v)
    out[..., 0] = c[extra] * v[..., 0] - s[extra] * v[..., 1]
    out[..., 1] = s[extra] * v[..., 0] + c[extra] * v[..., 1]
    out[..., 2] = v[..., 2]
    return out


# --------------------------------------------------------------------------------------------- geometry
def points_in_rectangles(points: np.ndarray, rects: np.ndarray) -> np.ndarray:
    """Whether points (n, m, 2) lie inside rectangles rects (n, 5) = (cx, cy, length, width, yaw)."""
    c, s = np.cos(rects[:, 4])[:, None], np.sin(rects[:, 4])[:, None]
    dx = points[..., 0] - rects[:, 0:1]
    dy = points[..., 1] - rects[:, 1:2]
    lx = c * dx + s * dy
    ly = -s * dx + c * dy
    return (np.abs(lx) <= rects[:, 2:3] / 2.0) & (np.abs(ly) <= rects[:, 3:4] / 2.0)


def rectangle_corners(rects: np.ndarray) -> np.ndarray:
    """Corners (n, 4, 2) of rectangles (n, 5)."""
    hl, hw = rects[:, 2] / 2.0, rects[:, 3] / 2.0
    local = np.stack([np.stack([hl, hw], -1), np.stack([-hl, hw], -1),
                      np.stack([-hl, -hw], -1), np.stack([hl, -hw], -1)], axis=1)
    c, s = np.cos(rects[:, 4])[:, None], np.sin(rects[:, 4])[:, None]
    x = rects[:, 0:1] + c * local[..., 0] - s * local[..., 1]
    y = rects[:, 1:2] + s * local[..., 0] + c * local[..., 1]
    return np.stack([x, y], axis=-1)


def _footprint_samples(per_side: int = 5) -> np.ndarray:
    """Points on the base footprint boundary (base frame, (m, 2))."""
    hl, hw = ROBOT.footprint[0] / 2.0, ROBOT.footprint[1] / 2.0
    t = np.linspace(-1.0, 1.0, per_side)
    pts = [np.stack([t * hl, np.full_like(t, hw)], 1), np.stack([t * hl, np.full_like(t, -hw)], 1),
           np.stack([np.full_like(t, hl), t * hw], 1), np.stack([np.full_like(t, -hl), t * hw], 1)]
    return np.concatenate(pts, 0)


_FOOTPRINT_SAMPLES = _footprint_samples()


def footprint_collides(base: np.ndarray, rects: np.ndarray) -> np.ndarray:
    """Whether the base footprint at poses (n, 3) overlaps rectangles (n, 5) (sampled boundary test)."""
    pts = np.zeros((base.shape[0], _FOOTPRINT_SAMPLES.shape[0], 3))
    pts[..., :2] = _FOOTPRINT_SAMPLES
    world = base_to_world(base, pts)[..., :2]
    hit = points_in_rectangles(world, rects).any(axis=1)
    foot = np.concatenate([base[:, :2], np.tile(ROBOT.footprint, (base.shape[0], 1)), base[:, 2:3]], axis=1)
    return hit | points_in_rectangles(rectangle_corners(rects), foot).any(axis=1)


@dataclass(frozen=True)
class OccupancySpec:
    """Local occupancy grid around the base, in the base frame: ``cells`` x ``cells`` of ``resolution`` m,
    centred on the base, row index along +x (forward), column index along +y (left)."""

    cells: int = 8
    resolution: float = 0.25

    def cell_centres(self) -> np.ndarray:
        """(cells*cells, 2) cell centres in the base frame, row-major (x outer, y inner)."""
        c = (np.arange(self.cells) + 0.5 - self.cells / 2.0) * self.resolution
        gx, gy = np.meshgrid(c, c, indexing="ij")
        return np.stack([gx.ravel(), gy.ravel()], axis=1)


OCCUPANCY = OccupancySpec(OCC_CELLS, OCC_RESOLUTION)


def occupancy_grids(base: np.ndarray, rect_sets: list[np.ndarray], spec: OccupancySpec = OCCUPANCY) -> np.ndarray:
    """Occupancy (n, cells, cells) in {0, 1} of rectangles (each (n, 5)) around base poses (n, 3)."""
    centres = spec.cell_centres()
    pts = np.zeros((base.shape[0], centres.shape[0], 3))
    pts[..., :2] = centres
    world = base_to_world(base, pts)[..., :2]
    occ = np.zeros(world.shape[:2], dtype=bool)
    for rects in rect_sets:
        occ |= points_in_rectangles(world, rects)
    return occ.reshape(base.shape[0], spec.cells, spec.cells).astype(np.float32)


# --------------------------------------------------------------------------------------------- references
@dataclass
class ReferenceSet:
    """Pre-computed pushing references for n episodes of ``steps`` control periods (+ preview margin)."""

    tcp: np.ndarray          # (n, steps + margin, 3) world TCP targets
    box: np.ndarray          # (n, steps + margin, 3) box poses (x, y, yaw)
    size: np.ndarray         # (n, 2) box length, width
    goal: np.ndarray         # (n, 3) relocation goal
    face: list[str]          # pushed face per episode
    anchor: np.ndarray       # (n, steps + margin) anchor index 0=L 1=C 2=R
    obstacle: np.ndarray     # (n, 5) fixed obstacle rectangle beside the push path
    start: np.ndarray        # (n, 3) initial base pose


_ANCHORS = ("L", "C", "R")


def _sticking_unit(size: tuple[float, float], face: str) -> np.ndarray:
    """(3 anchors, 3) object-frame motion (dx, dy, dtheta) per metre of normal pusher travel."""
    c = limit_surface_c(float(size[0]), float(size[1]))
    out = np.zeros((3, 3))
    n = inward_normal(face)
    for k, a in enumerate(_ANCHORS):
        xc, yc = anchor_point(size, ContactMode(face, a))
        d = c * c + xc * xc + yc * yc
        vx = ((c * c + xc * xc) * n[0] + xc * yc * n[1]) / d
        vy = (xc * yc * n[0] + (c * c + yc * yc) * n[1]) / d
        out[k] = (vx, vy, (xc * vy - yc * vx) / (c * c))
    return out


def generate_references(rng: np.random.Generator, n: int, steps: int, dt: float, margin: int = 12) -> ReferenceSet:
    """Random pushing episodes: box, goal, speed profile, online anchor selection, fixed side obstacle."""
    total = steps + margin
    size = rng.uniform(0.4, 1.0, size=(n, 2))
    yaw0 = rng.uniform(-math.pi, math.pi, n)
    box0 = np.stack([np.zeros(n), np.zeros(n), yaw0], 1)
    faces = [FACES[i] for i in rng.integers(0, 4, n)]
    normals_obj = np.array([inward_normal(f) for f in faces])
    c0, s0 = np.cos(yaw0), np.sin(yaw0)
    nw = np.stack([c0 * normals_obj[:, 0] - s0 * normals_obj[:, 1], s0 * normals_obj[:, 0] + c0 * normals_obj[:, 1]], 1)
    # goal: ahead along the pushed face's normal, deviating laterally and in yaw
    dist = rng.uniform(0.4, 2.5, n)
    dev = rng.uniform(-0.45, 0.45, n)
    gdir = np.stack([np.cos(dev) * nw[:, 0] - np.sin(dev) * nw[:, 1], np.sin(dev) * nw[:, 0] + np.cos(dev) * nw[:, 1]], 1)
    goal = np.concatenate([gdir * dist[:, None], (yaw0 + rng.uniform(-0.6, 0.6, n))[:, None]], 1)
    unit = np.stack([_sticking_unit((float(size[i, 0]), float(size[i, 1])), faces[i]) for i in range(n)])
    anchors_obj = np.stack([[anchor_point(tuple(size[i]), ContactMode(faces[i], a)) for a in _ANCHORS]
                            for i in range(n)])                       # (n, 3, 2)
    speed = rng.uniform(0.05, 0.25, n)
    pause_at = rng.uniform(0.3, 1.5, n) * steps * dt                   # some episodes pause once
    pause_len = np.where(rng.random(n) < 0.4, rng.uniform(0.5, 2.0, n), 0.0)
    height = ROBOT.push_tcp_height + rng.uniform(-0.04, 0.04, n)
    noise = rng.normal(0.0, 0.002, (n, total, 3))

    box = np.zeros((n, total, 3))
    anchor = np.zeros((n, total), dtype=int)
    tcp = np.zeros((n, total, 3))
    pose = box0.copy()
    current = np.ones(n, dtype=int)
    hold = np.zeros(n)
    idx = np.arange(n)
    for t in range(total):
        time = t * dt
        # anchor selection (Eq. 14 style): nominal short-push effect of each anchor vs the remaining error
        ex, ey = goal[:, 0] - pose[:, 0], goal[:, 1] - pose[:, 1]
        c, s = np.cos(pose[:, 2]), np.sin(pose[:, 2])
        e_obj = np.stack([c * ex + s * ey, -s * ex + c * ey], 1)
        e_yaw = (goal[:, 2] - pose[:, 2] + math.pi) % (2 * math.pi) - math.pi
        step_len = 0.15
        cost = (((e_obj[:, None, :] - step_len * unit[:, :, :2]) ** 2).sum(-1)
                + 0.3 * (e_yaw[:, None] - step_len * unit[:, :, 2]) ** 2)
        best = cost.argmin(1)
        switch = (best != current) & (hold <= 0.0)
        current = np.where(switch, best, current)
        hold = np.where(switch, 1.0, hold - dt)
        progress = float(np.clip(time / 1.0, 0.0, 1.0))              # ramp up during the first second
        paused = (time >= pause_at) & (time < pause_at + pause_len)
        aligned = (e_obj * normals_obj).sum(1) > 0.02                  # still something to push along n
        done = (np.hypot(ex, ey) < 0.03) & (np.abs(e_yaw) < 0.05)
        u = speed * progress * (~paused) * aligned * (~done)
        mv = unit[idx, current] * (u * dt)[:, None]
        box[:, t] = pose
        anchor[:, t] = current
        a_obj = anchors_obj[idx, current]
        tcp[:, t, 0] = pose[:, 0] + c * a_obj[:, 0] - s * a_obj[:, 1]
        tcp[:, t, 1] = pose[:, 1] + s * a_obj[:, 0] + c * a_obj[:, 1]
        tcp[:, t, 2] = height
        pose = pose.copy()
        pose[:, 0] += c * mv[:, 0] - s * mv[:, 1]
        pose[:, 1] += s * mv[:, 0] + c * mv[:, 1]
        pose[:, 2] += mv[:, 2]
    tcp += noise

    # start pose: behind the first anchor (contact_base_pose), perturbed
    heading = np.arctan2(nw[:, 1], nw[:, 0])
    back = ROBOT.push_tcp_forward + rng.uniform(-0.05, 0.25, n)
    lat = rng.uniform(-0.12, 0.12, n)
    a0 = tcp[:, 0, :2]
    start = np.stack([a0[:, 0] - back * np.cos(heading) - lat * np.sin(heading),
                      a0[:, 1] - back * np.sin(heading) + lat * np.cos(heading),
                      heading + rng.uniform(-0.25, 0.25, n)], 1)
    # a wall beside the push path (left or right), sometimes absent (far away)
    side = np.where(rng.random(n) < 0.5, 1.0, -1.0)
    offset = rng.uniform(0.65, 1.4, n) * side
    far = rng.random(n) < 0.3
    offset = np.where(far, 50.0, offset)
    obstacle = np.stack([-offset * np.sin(heading) + 1.0 * np.cos(heading),
                         offset * np.cos(heading) + 1.0 * np.sin(heading),
                         np.full(n, 4.0), np.full(n, 0.2), heading], 1)
    return ReferenceSet(tcp=tcp, box=box, size=size, goal=goal, face=faces, anchor=anchor,
                        obstacle=obstacle, start=start)


# --------------------------------------------------------------------------------------------- robot
@dataclass
class Randomisation:
    """Ranges of the per-episode dynamics randomisation."""

    latency_steps: tuple[int, int] = (0, 2)        # command latency in control periods (inclusive)
    track_tau: tuple[float, float] = (0.05, 0.3)   # s: first-order lag of track speeds
    slip: tuple[float, float] = (0.0, 0.15)        # fraction of track speed lost, per track
    width_scale: tuple[float, float] = (1.0, 1.8)  # effective track width / nominal (skid steering)
    arm_tau: tuple[float, float] = (0.04, 0.15)    # s: joint-position tracking lag


class KinematicWBCModel:
    """n tracked mobile manipulators following pre-computed pushing references (see module docstring)."""

    def __init__(self, n: int, dt: float = 0.1, horizon: int = 150, seed: int = 0,
                 randomisation: Randomisation | None = None, preview_steps: tuple[int, ...] = (3, 6, 10)) -> None:
        self.n, self.dt, self.horizon = n, dt, horizon
        self.rng = np.random.default_rng(seed)
        self.rand = randomisation or Randomisation()
        self.preview_steps = preview_steps
        self.kin = Z1Kinematics()
        self.max_latency = self.rand.latency_steps[1]
        self.refs: ReferenceSet | None = None
        self.base = np.zeros((n, 3))
        self.twist = np.zeros((n, 2))
        self.tracks = np.zeros((n, 2))
        self.queue = np.zeros((n, self.max_latency + 1, 2))
        self.q = np.tile(ARM_STOW, (n, 1)).astype(float)
        self.qd = np.zeros((n, 6))
        self.t = np.zeros(n, dtype=int)
        self.latency = np.zeros(n, dtype=int)
        self.track_tau = np.ones(n)
        self.slip = np.zeros((n, 2))
        self.width = np.full(n, ROBOT.track_width)
        self.arm_tau = np.ones(n)
        self.reset(np.ones(n, dtype=bool))

    # ------------------------------------------------------------------ episodes
    def reset(self, mask: np.ndarray) -> None:
        """Start new episodes in the environments selected by ``mask``."""
        idx = np.flatnonzero(mask)
        if idx.size == 0:
            return
        refs = generate_references(self.rng, idx.size, self.horizon, self.dt, margin=max(self.preview_steps) + 2)
        if self.refs is None:
            self.refs = refs
        else:
            for name in ("tcp", "box", "size", "goal", "anchor", "obstacle", "start"):
                getattr(self.refs, name)[idx] = getattr(refs, name)
            for j, i in enumerate(idx):
                self.refs.face[i] = refs.face[j]
        r, m = self.rand, idx.size
        self.base[idx] = refs.start
        self.twist[idx] = 0.0
        self.tracks[idx] = 0.0
        self.queue[idx] = 0.0
        self.t[idx] = 0
        self.latency[idx] = self.rng.integers(r.latency_steps[0], r.latency_steps[1] + 1, m)
        self.track_tau[idx] = self.rng.uniform(*r.track_tau, m)
        self.slip[idx] = self.rng.uniform(*r.slip, (m, 2))
        self.width[idx] = ROBOT.track_width * self.rng.uniform(*r.width_scale, m)
        self.arm_tau[idx] = self.rng.uniform(*r.arm_tau, m)
        # half of the episodes start with the pad already near the first target, half stowed
        q = np.tile(ARM_STOW, (m, 1)).astype(float)
        near = self.rng.random(m) < 0.5
        if near.any():
            tgt = world_to_base(refs.start[near], refs.tcp[near, 0][:, None, :])[:, 0] - ARM_MOUNT
            tgt += self.rng.normal(0.0, 0.03, tgt.shape)
            q[near], _ = self.kin.solve(q[near], tgt, iterations=12)
        self.q[idx] = q
        self.qd[idx] = 0.0

    # ------------------------------------------------------------------ state views
    def reference(self, offset: int = 0) -> np.ndarray:
        """World TCP reference (n, 3) ``offset`` control periods ahead of the current step."""
        return self.refs.tcp[np.arange(self.n), np.minimum(self.t + offset, self.refs.tcp.shape[1] - 1)]

    def reference_velocity(self) -> np.ndarray:
        """Finite-difference velocity (n, 3) of the reference."""
        return (self.reference(1) - self.reference(0)) / self.dt

    def previews(self) -> np.ndarray:
        """Future references (n, K, 3) at ``preview_steps``."""
        return np.stack([self.reference(k) for k in self.preview_steps], axis=1)

    def tcp_world(self, q: np.ndarray | None = None) -> np.ndarray:
        """World TCP (n, 3) for the current (or given) joint angles."""
        tcp_arm, _ = self.kin.fk(self.q if q is None else q)
        return base_to_world(self.base, (tcp_arm + ARM_MOUNT)[:, None, :])[:, 0]

    def box_rects(self) -> np.ndarray:
        """Current box rectangles (n, 5)."""
        b = self.refs.box[np.arange(self.n), np.minimum(self.t, self.refs.box.shape[1] - 1)]
        return np.concatenate([b[:, :2], self.refs.size, b[:, 2:3]], axis=1)

    def occupancy(self) -> np.ndarray:
        """Local occupancy (n, cells, cells) of the box and the side obstacle."""
        return occupancy_grids(self.base, [self.box_rects(), self.refs.obstacle])

    def collisions(self) -> np.ndarray:
        """Whether the base footprint overlaps the box or the obstacle (n,)."""
        return footprint_collides(self.base, self.box_rects()) | footprint_collides(self.base, self.refs.obstacle)

    def target_in_arm_frame(self, target_world: np.ndarray) -> np.ndarray:
        """World points (n, 3) into the arm base frame."""
        return world_to_base(self.base, target_world[:, None, :])[:, 0] - ARM_MOUNT

    # ------------------------------------------------------------------ dynamics
    def step(self, track_cmd: np.ndarray, q_target: np.ndarray) -> None:
        """Advance one control period with left/right track commands (n, 2) and joint targets (n, 6)."""
        vmax = ROBOT.max_track_speed
        cmd = np.clip(track_cmd, -vmax, vmax)
        self.queue = np.roll(self.queue, 1, axis=1)
        self.queue[:, 0] = cmd
        delayed = self.queue[np.arange(self.n), self.latency]
        alpha = 1.0 - np.exp(-self.dt / self.track_tau)
        self.tracks = self.tracks + alpha[:, None] * (delayed - self.tracks)
        eff = self.tracks * (1.0 - self.slip)
        v = eff.mean(axis=1)
        w = (eff[:, 1] - eff[:, 0]) / self.width
        yaw_mid = self.base[:, 2] + 0.5 * w * self.dt
        self.base[:, 0] += v * np.cos(yaw_mid) * self.dt
        self.base[:, 1] += v * np.sin(yaw_mid) * self.dt
        self.base[:, 2] = (self.base[:, 2] + w * self.dt + math.pi) % (2 * math.pi) - math.pi
        self.twist = np.stack([v, w], axis=1)
        beta = 1.0 - np.exp(-self.dt / self.arm_tau)
        dq = beta[:, None] * (np.clip(q_target, Z1_LOWER, Z1_UPPER) - self.q)
        dq = np.clip(dq, -Z1_MAX_VEL * self.dt, Z1_MAX_VEL * self.dt)
        self.q = self.q + dq
        self.qd = dq / self.dt
        self.t += 1
