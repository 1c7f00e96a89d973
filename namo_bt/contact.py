"""Discrete contact modes on box faces (paper Sec. III-C-1, Eq. 11-13).

A contact mode is m = (face, anchor): one of the four vertical faces and one of three fixed anchors on it,
``L``/``C``/``R`` as seen by a pusher standing outside the face looking at it. Faces in the object frame:
``front`` is the +x face, ``back`` -x, ``left`` +y, ``right`` -y. The inward normal n_f points from the face
centre to the object centre and is the nominal pushing direction.

The rotational effect of an off-centre push comes from a quasi-static ellipsoidal limit surface (Lynch):
with c = tau_max / f_max (for uniform pressure, the mean distance of the footprint from its centre), a
normal push of length s at anchor r turns the box by s (r x n)_z / (c^2 + |r|^2), i.e.
kappa_m = 1 / (c^2 + |r_m|^2) (see shared/notes/pushing-and-rl-references.md, from force_push's motion.py).

Everything here is a pure function of box size, box pose and mode; angles in radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from namo_bt.geometry import Pose2, wrap_angle
from namo_bt.robot_model import ROBOT, RobotGeometry

FACES = ("front", "back", "left", "right")
ANCHORS = ("L", "C", "R")
#: Anchor offset from the face centre as a fraction of the half face length (keeps the pad on the face).
ANCHOR_FRACTION = 0.6

_INWARD_NORMALS = {
    "front": (-1.0, 0.0),
    "back": (1.0, 0.0),
    "left": (0.0, -1.0),
    "right": (0.0, 1.0),
}
_ANCHOR_SIDE = {"L": 1.0, "C": 0.0, "R": -1.0}


@dataclass(frozen=True, order=True)
class ContactMode:
    """m = (face, anchor)."""

    face: str
    anchor: str

    def __post_init__(self) -> None:
        if self.face not in FACES:
            raise ValueError(f"unknown face {self.face!r} (expected one of {FACES})")
        if self.anchor not in ANCHORS:
            raise ValueError(f"unknown anchor {self.anchor!r} (expected one of {ANCHORS})")

    def as_list(self) -> list[str]:
        return [self.face, self.anchor]

    def __str__(self) -> str:
        return f"{self.face}/{self.anchor}"


ALL_MODES: tuple[ContactMode, ...] = tuple(ContactMode(f, a) for f in FACES for a in ANCHORS)


def inward_normal(face: str) -> np.ndarray:
    """Unit inward normal of a face in the object frame."""
    return np.array(_INWARD_NORMALS[face])


def pusher_left(face: str) -> np.ndarray:
    """The left-hand direction of a pusher looking along the inward normal (object frame)."""
    n = inward_normal(face)
    return np.array([-n[1], n[0]])


def face_center(size: tuple[float, ...], face: str) -> np.ndarray:
    """Centre of a face in the object frame (size = length along x, width along y, ...)."""
    n = inward_normal(face)
    return -n * np.array([size[0] / 2.0, size[1] / 2.0])


def face_length(size: tuple[float, ...], face: str) -> float:
    """Extent of a face along its own horizontal direction."""
    return size[1] if face in ("front", "back") else size[0]


def anchor_point(size: tuple[float, ...], mode: ContactMode, fraction: float = ANCHOR_FRACTION) -> np.ndarray:
    """Anchor r_m in the object frame (vector from object centre to the contact point)."""
    offset = _ANCHOR_SIDE[mode.anchor] * fraction * face_length(size, mode.face) / 2.0
    return face_center(size, mode.face) + offset * pusher_left(mode.face)


@lru_cache(maxsize=256)
def limit_surface_c(length: float, width: float, samples: int = 64) -> float:
    """c = tau_max / f_max for a uniformly loaded rectangle: the mean distance of its area from the centre."""
    xs = (np.arange(samples) + 0.5) / samples - 0.5
    gx, gy = np.meshgrid(xs * length, xs * width)
    return float(np.mean(np.hypot(gx, gy)))


def kappa(size: tuple[float, ...], mode: ContactMode) -> float:
    """Rotational gain kappa_m = 1 / (c^2 + |r_m|^2) of Eq. 13."""
    c = limit_surface_c(float(size[0]), float(size[1]))
    r = anchor_point(size, mode)
    return 1.0 / (c * c + float(r @ r))


def _cross_z(a: np.ndarray, b: np.ndarray) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def nominal_effect(size: tuple[float, ...], mode: ContactMode, s: float) -> tuple[np.ndarray, float]:
    """Eq. 13: nominal short-push effect (dp in the object frame, dtheta) for a push of length ``s``."""
    n = inward_normal(mode.face)
    r = anchor_point(size, mode)
    return s * n, s * kappa(size, mode) * _cross_z(r, n)


def sticking_motion(size: tuple[float, ...], mode: ContactMode, s: float) -> tuple[float, float, float]:
    """Quasi-static sticking-contact motion (dx, dy in the object frame, dtheta) for a normal push of
    pusher travel ``s``; unlike Eq. 13 it includes the lateral drift of an off-centre push."""
    c = limit_surface_c(float(size[0]), float(size[1]))
    xc, yc = anchor_point(size, mode)
    vp = s * inward_normal(mode.face)
    d = c * c + xc * xc + yc * yc
    vx = ((c * c + xc * xc) * vp[0] + xc * yc * vp[1]) / d
    vy = (xc * yc * vp[0] + (c * c + yc * yc) * vp[1]) / d
    w = (xc * vy - yc * vx) / (c * c)
    return float(vx), float(vy), float(w)


def apply_object_motion(pose: Pose2, dx: float, dy: float, dtheta: float) -> Pose2:
    """Pose after a motion given in the object frame (the rotation applied at the end of the step)."""
    return pose.compose(dx, dy, dtheta)


def target_error_object_frame(pose: Pose2, target: Pose2) -> np.ndarray:
    """e_i^o of Eq. 12: target displacement expressed in the object frame."""
    return np.array(pose.to_local(target.x, target.y))


def select_face(pose: Pose2, target: Pose2) -> str:
    """Eq. 12: the face whose inward normal best aligns with the target displacement."""
    e = target_error_object_frame(pose, target)
    norm = float(np.linalg.norm(e))
    if norm < 1e-9:
        return "back"
    return max(FACES, key=lambda f: float(inward_normal(f) @ e) / norm)


def anchor_world(pose: Pose2, size: tuple[float, ...], mode: ContactMode) -> tuple[float, float]:
    """World position of a mode's anchor for a box at ``pose``."""
    r = anchor_point(size, mode)
    p = pose.compose(float(r[0]), float(r[1]))
    return (p.x, p.y)


def push_heading(pose: Pose2, face: str) -> float:
    """World heading of the inward normal of ``face`` (the robot faces this way while pushing it)."""
    n = inward_normal(face)
    return wrap_angle(pose.yaw + math.atan2(n[1], n[0]))


def contact_base_pose(pose: Pose2, size: tuple[float, ...], mode: ContactMode, standoff: float = 0.0,
                      geometry: RobotGeometry = ROBOT) -> Pose2:
    """Robot base pose that puts the nominal pushing TCP on the anchor (``standoff`` m further back).

    The base faces along the face's inward normal, centred behind the anchor, with the anchor at the
    robot's ``push_tcp_forward`` (+ standoff) ahead of the base centre (``geometry``: the scene's robot,
    ``Scene.robot.geometry``; default the built-in one).
    """
    ax, ay = anchor_world(pose, size, mode)
    heading = push_heading(pose, mode.face)
    back = geometry.push_tcp_forward + standoff
    return Pose2(ax - back * math.cos(heading), ay - back * math.sin(heading), heading)


# --------------------------------------------------------------------------------------------------
# Online contact-mode selection (Sec. III-C-1, stage 1 / stage 2, Eq. 14) and the TCP reference.
# --------------------------------------------------------------------------------------------------

#: The two stages of Eq. 14 (stage 0 marks "target reached", nothing to push).
STAGE_FAR = 1
STAGE_NEAR = 2


@dataclass(frozen=True)
class ModeSelectionParams:
    """Tunables of the two-stage mode selection (lengths m, angles rad).

    ``lambda_p``/``lambda_theta`` hold the Eq. 14 weights of (stage 1, stage 2). In stage 1 the rule of the
    paper switches the terms on and off (position term only when aligned, orientation term only otherwise),
    so only the stage-2 weights trade the two terms against each other.
    """

    d_s: float = 0.5                       # stage switch distance ||e|| (Eq. 14 stage 1 above, 2 below)
    eps_s: float = math.radians(8.0)       # |eps_d| at or below which stage 1 pushes straight from C
    push_step: float = 0.05                # s_m: nominal short-push length of Eq. 13
    lambda_p: tuple[float, float] = (1.0, 1.0)
    lambda_theta: tuple[float, float] = (1.0, 1.0)
    negligible_translation: float = 0.05   # ||e|| below this: keep the current face, regulate yaw only
    position_tolerance: float = 0.05       # target reached when ||e|| and |yaw error| are both within
    yaw_tolerance: float = math.radians(5.0)
    face_hysteresis: float = math.radians(10.0)  # keep the current face up to 45 deg + this off target
    near_face_hysteresis: float = math.radians(45.0)  # the same in stage 2 (switches are costly there)
    effect: str = "nominal"                # "nominal" (Eq. 13) or "sticking" (adds the lateral drift)
    anchor_hysteresis: float = 0.002       # Eq. 14 cost margin before leaving ``current_anchor``

    def __post_init__(self) -> None:
        if self.effect not in ("nominal", "sticking"):
            raise ValueError(f"unknown effect model {self.effect!r} (expected 'nominal' or 'sticking')")


@dataclass(frozen=True)
class ModeDecision:
    """Result of :func:`select_mode`: the mode to push with and the quantities that chose it.

    ``stage`` is 1 (far), 2 (near) or 0 (target reached within tolerance; ``mode`` is then the mode one
    would keep pushing with). ``orientation_only`` marks the negligible-translation case.
    """

    mode: ContactMode
    stage: int
    face: str
    error_object: tuple[float, float]      # e_i^o of Eq. 12
    distance: float                        # ||e_i^o||
    eps_d: float                           # signed angle from n_f to e_i^o (0 when ||e|| ~ 0)
    yaw_error: float                       # wrap(theta_g - theta)
    dtheta_ref: float                      # the Delta theta_ref used in Eq. 14
    orientation_only: bool = False
    costs: tuple[tuple[str, float], ...] = ()  # (anchor, Eq. 14 cost) for the candidates on the face

    @property
    def reached(self) -> bool:
        return self.stage == 0


def signed_angle(a: np.ndarray, b: np.ndarray) -> float:
    """Signed angle (rad, counter-clockwise positive) that turns vector ``a`` onto vector ``b``."""
    return math.atan2(_cross_z(a, b), float(a @ b))


def face_alignment_angle(e_object: np.ndarray, face: str) -> float:
    """Unsigned angle between a face's inward normal and the object-frame target displacement."""
    return abs(signed_angle(inward_normal(face), e_object))


def mode_effect(size: tuple[float, ...], mode: ContactMode, s: float, effect: str = "nominal"
                ) -> tuple[np.ndarray, float]:
    """Short-push effect (dp object frame, dtheta) under the chosen model: Eq. 13 or sticking contact."""
    if effect == "sticking":
        dx, dy, dth = sticking_motion(size, mode, s)
        return np.array([dx, dy]), dth
    return nominal_effect(size, mode, s)


def mode_cost(e_object: np.ndarray, dtheta_ref: float, size: tuple[float, ...], mode: ContactMode,
              s: float, lambda_p: float, lambda_theta: float, effect: str = "nominal") -> float:
    """Eq. 14 cost of one candidate mode."""
    dp, dth = mode_effect(size, mode, s, effect)
    diff = e_object - dp
    return lambda_p * float(diff @ diff) + lambda_theta * wrap_angle(dtheta_ref - dth) ** 2


def _choose_face(e: np.ndarray, distance: float, current_face: str | None, params: ModeSelectionParams,
                 pose: Pose2, target: Pose2) -> str:
    if current_face is not None and distance < params.negligible_translation:
        return current_face
    best = select_face(pose, target)
    if current_face is not None and current_face != best:
        # Hysteresis: keep pushing the current face while it still points within 45 deg + margin. Near
        # the target the margin is wider: yaw regulation drifts the box around the target, and a switch
        # (disengage, drive around, re-contact) costs more than finishing from the current face.
        margin = params.face_hysteresis if distance > params.d_s else params.near_face_hysteresis
        if face_alignment_angle(e, current_face) <= math.pi / 4.0 + margin:
            return current_face
    return best


def select_mode(box_pose: Pose2, box_size: tuple[float, ...], target: Pose2, current_face: str | None = None,
                params: ModeSelectionParams = ModeSelectionParams(), current_anchor: str | None = None
                ) -> ModeDecision:
    """Two-stage online contact-mode selection of Sec. III-C-1 (call it again whenever the box moves).

    Face: Eq. 12 (with hysteresis toward ``current_face``; the current face is kept outright when the
    translational error is negligible). Anchor on that face: Eq. 14 with

    * stage 1 (||e|| > d_s), |eps_d| <= eps_s: position term only; every anchor of a face has the same
      nominal Delta p, so the tie goes to the centre anchor (straight pushing);
    * stage 1, |eps_d| > eps_s: orientation term only with Delta theta_ref = eps_d, i.e. turn the box so the
      pushing direction swings onto the target direction;
    * stage 2 (||e|| <= d_s): both terms with the stage-2 weights, Delta theta_ref = final yaw error;
    * negligible translation: orientation term only (the face is kept, the anchor turns the box).

    With ``current_anchor`` (on the kept face) and an active orientation term, the anchor only changes
    when another one is cheaper by more than ``anchor_hysteresis``, so the pad does not chatter along the
    face as the online re-evaluation crosses a decision boundary (with the default margin and the 0.6 m
    box, R -> C at a yaw error of 0.4 deg, C -> R at 2.6 deg instead of both at 1.5 deg).
    """
    e = target_error_object_frame(box_pose, target)
    distance = float(np.linalg.norm(e))
    yaw_error = wrap_angle(target.yaw - box_pose.yaw)
    face = _choose_face(e, distance, current_face, params, box_pose, target)
    n = inward_normal(face)
    eps_d = signed_angle(n, e) if distance > 1e-9 else 0.0
    orientation_only = distance < params.negligible_translation

    if orientation_only:
        stage, lam_p, lam_t, dtheta_ref = STAGE_NEAR, 0.0, params.lambda_theta[1], yaw_error
    elif distance > params.d_s:
        stage, dtheta_ref = STAGE_FAR, eps_d
        if abs(eps_d) <= params.eps_s:
            lam_p, lam_t = params.lambda_p[0], 0.0
        else:
            lam_p, lam_t = 0.0, params.lambda_theta[0]
    else:
        stage, lam_p, lam_t, dtheta_ref = STAGE_NEAR, params.lambda_p[1], params.lambda_theta[1], yaw_error

    # Candidates in the order C, L, R: on an exact tie (straight push) the centre contact wins.
    costs = []
    for anchor in ("C", "L", "R"):
        mode = ContactMode(face, anchor)
        costs.append((anchor, mode_cost(e, dtheta_ref, box_size, mode, params.push_step, lam_p, lam_t,
                                        params.effect)))
    best_anchor, best_cost = min(costs, key=lambda item: item[1])
    if current_anchor is not None and face == current_face and lam_t > 0.0:
        current_cost = dict(costs)[current_anchor]
        if current_cost <= best_cost + params.anchor_hysteresis:
            best_anchor = current_anchor
    reached = distance <= params.position_tolerance and abs(yaw_error) <= params.yaw_tolerance
    return ModeDecision(
        mode=ContactMode(face, best_anchor),
        stage=0 if reached else stage,
        face=face,
        error_object=(float(e[0]), float(e[1])),
        distance=distance,
        eps_d=eps_d,
        yaw_error=yaw_error,
        dtheta_ref=dtheta_ref,
        orientation_only=orientation_only,
        costs=tuple(costs),
    )


def needs_switch(box_pose: Pose2, box_size: tuple[float, ...], target: Pose2, current_face: str,
                 params: ModeSelectionParams = ModeSelectionParams()) -> bool:
    """True when the target can no longer be served from ``current_face`` (a contact switch is due).

    Uses the same face rule as :func:`select_mode` (hysteresis, current face kept for yaw-only work);
    an anchor change on the same face is not a switch: the pad slides along the face.
    """
    return select_mode(box_pose, box_size, target, current_face, params).face != current_face


def mode_changed(decision: ModeDecision, current: ContactMode | None) -> str:
    """How the robot must move to adopt ``decision``: ``"none"``, ``"slide"`` (new anchor on the same
    face: reposition the pad along it) or ``"switch"`` (new face: disengage, drive around, re-contact)."""
    if current is None or decision.face != current.face:
        return "switch"
    return "none" if decision.mode.anchor == current.anchor else "slide"


def tcp_reference(box_pose: Pose2, box_size: tuple[float, ...], mode: ContactMode,
                  height: float = ROBOT.push_tcp_height, penetration: float = 0.01) -> np.ndarray:
    """World TCP (pad centre) reference for ``mode``: on the anchor, at ``height`` above the ground.

    ``penetration`` is how far the pad's front surface is commanded past the face along the inward
    normal (positive presses into the box so the controller keeps a contact force; negative gives a
    pre-contact point that far in front of the face). The pad centre sits half a pad thickness behind
    its front surface.
    """
    r = anchor_point(box_size, mode)
    n = inward_normal(mode.face)
    local = r + (penetration - ROBOT.pad_thickness / 2.0) * n
    p = box_pose.compose(float(local[0]), float(local[1]))
    return np.array([p.x, p.y, float(height)])
