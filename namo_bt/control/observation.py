"""Observation z_t of the learned whole-body policy (paper Eq. 15), shared by training and the runtime.

Everything is expressed in the base frame (x forward, y left, z up, origin on the ground at the footprint
centre), so the policy is invariant to where the push happens:

* base planar motion (v, omega) and measured track speeds,
* arm joint positions (relative to the stow posture) and velocities,
* TCP tracking error and target velocity,
* the target's offset from the nominal pushing TCP (where the arm is comfortable) and the base orientation
  relative to the direction the target is moving (unit-ish vector of the preview displacement),
* short-horizon previews of the TCP target at :data:`PREVIEW_TIMES` (relative to the current target),
* the local occupancy grid (``OCC_CELLS`` x ``OCC_CELLS`` cells of ``OCC_RESOLUTION`` m, centred on the
  base, rows along +x, columns along +y),
* the previous action (the policy's own output one period ago).

Actions: ``[a_L, a_R, dx, dy, dz]`` in [-1, 1], scaled by :data:`TRACK_SCALE` (m/s per track) and
:data:`RESIDUAL_SCALE` (m, Cartesian TCP residual in the base frame). :func:`bound_action` maps a raw network
output into that range: the residual is clipped per axis, the two track commands are scaled down together
(like the analytic controller's ``tracks_from_twist``), so a policy asking for more than full speed keeps its
turn instead of driving straight. :func:`mirror_observation` / :func:`mirror_action` map both to the robot's
mirror image (y -> -y in the base frame), for the runtime's left/right symmetrisation.
"""

from __future__ import annotations

import math

import numpy as np

from namo_bt.control.interface import ControlInput
from namo_bt.robot_model import ARM_STOW, ROBOT

#: Control period of the policy (s); the runtime holds the policy's action between policy steps.
POLICY_DT = 0.1
#: Look-ahead times of the TCP target previews (s); ControlInput.preview rows are expected at these times.
PREVIEW_TIMES = (0.3, 0.6, 1.0)
OCC_CELLS = 8
OCC_RESOLUTION = 0.25
TRACK_SCALE = ROBOT.max_track_speed
RESIDUAL_SCALE = 0.10
ACTION_DIM = 5
#: Action groups for the grouped log-probabilities: 0 = base (v_L, v_R), 1 = end effector (dx, dy, dz).
ACTION_GROUPS = ((0, 2), (2, 5))
NOMINAL_TCP_BASE = np.array([ROBOT.push_tcp_forward, 0.0, ROBOT.push_tcp_height])
_STOW = np.asarray(ARM_STOW)

OBS_DIM = 2 + 2 + 6 + 6 + 3 + 3 + 3 + 2 + 3 * len(PREVIEW_TIMES) + OCC_CELLS * OCC_CELLS + ACTION_DIM


def bound_action(action: np.ndarray) -> np.ndarray:
    """Raw actions (..., ACTION_DIM) -> applied actions in [-1, 1].

    Track commands over the limit are scaled by a common factor (the curvature of the commanded arc is kept:
    clipping each track alone turns "full speed, turning left" into "full speed, straight on", which is how
    a push that has to swing the base with a turning box lost its heading); the residual is clipped per axis.
    """
    a = np.array(action, dtype=float, copy=True)
    tracks = a[..., :2]
    peak = np.maximum(1.0, np.abs(tracks).max(axis=-1, keepdims=True))
    a[..., :2] = tracks / peak
    a[..., 2:] = np.clip(a[..., 2:], -1.0, 1.0)
    return a


#: Sign of each arm joint under the mirror y -> -y of the base frame (joints about z and x flip, about y not).
MIRROR_JOINT_SIGN = np.array([-1.0, 1.0, 1.0, 1.0, -1.0, -1.0])


def mirror_action(action: np.ndarray) -> np.ndarray:
    """Actions (..., ACTION_DIM) for the robot's mirror image (y -> -y): tracks swapped, dy negated."""
    a = np.array(action, dtype=float, copy=True)
    a[..., [0, 1]] = a[..., [1, 0]]
    a[..., 3] = -a[..., 3]
    return a


def mirror_observation(obs: np.ndarray) -> np.ndarray:
    """Observations (n, OBS_DIM) of the mirror image (y -> -y in the base frame) of each situation.

    The pushing task is symmetric about the base's x-z plane (the base, the Z1 mounted on its centre line
    and its stow posture are), so a policy should act as the mirror image of itself on a mirrored input;
    :class:`~namo_bt.control.policy.LearnedController` can average both to remove a learned left/right bias.
    """
    o = np.array(obs, dtype=np.float32, copy=True)
    k = len(PREVIEW_TIMES)
    o[:, 1] = -o[:, 1]                                     # omega
    o[:, [2, 3]] = o[:, [3, 2]]                            # track speeds
    o[:, 4:10] *= MIRROR_JOINT_SIGN
    o[:, 10:16] *= MIRROR_JOINT_SIGN
    for start in (16, 19, 22):                             # error, target velocity, offset from nominal
        o[:, start + 1] = -o[:, start + 1]
    o[:, 26] = -o[:, 26]                                   # heading y
    o[:, 28:28 + 3 * k:3] = -o[:, 28:28 + 3 * k:3]         # previews y
    occ_start = 27 + 3 * k
    cells = OCC_CELLS * OCC_CELLS
    grid = o[:, occ_start:occ_start + cells].reshape(-1, OCC_CELLS, OCC_CELLS)
    o[:, occ_start:occ_start + cells] = grid[:, :, ::-1].reshape(-1, cells)   # columns run along +y
    o[:, occ_start + cells:] = mirror_action(o[:, occ_start + cells:])
    return o


def build_observation(
    twist: np.ndarray,
    tracks: np.ndarray,
    q: np.ndarray,
    qd: np.ndarray,
    tcp_base: np.ndarray,
    target_base: np.ndarray,
    target_vel_base: np.ndarray,
    preview_base: np.ndarray,
    occupancy: np.ndarray,
    prev_action: np.ndarray,
) -> np.ndarray:
    """Batched observation (n, OBS_DIM) float32 from base-frame quantities (all arrays have leading n)."""
    n = twist.shape[0]
    rel_preview = preview_base - target_base[:, None, :]
    motion = rel_preview[:, -1, :2]
    heading = motion / (np.linalg.norm(motion, axis=1, keepdims=True) + 0.05)
    parts = [
        twist / np.array([TRACK_SCALE, 1.5]),
        tracks / TRACK_SCALE,
        (q - _STOW) / 1.5,
        qd / 3.0,
        (target_base - tcp_base) * 5.0,
        target_vel_base * 4.0,
        (target_base - NOMINAL_TCP_BASE) * 3.0,
        heading,
        rel_preview.reshape(n, -1) * 3.0,
        occupancy.reshape(n, -1),
        prev_action,
    ]
    return np.concatenate(parts, axis=1).astype(np.float32)


def _to_base(inp: ControlInput, p: np.ndarray) -> np.ndarray:
    c, s = math.cos(inp.base.yaw), math.sin(inp.base.yaw)
    d = np.atleast_2d(p).astype(float)
    dx, dy = d[:, 0] - inp.base.x, d[:, 1] - inp.base.y
    return np.stack([c * dx + s * dy, -s * dx + c * dy, d[:, 2]], axis=1)


def _vec_to_base(inp: ControlInput, v: np.ndarray) -> np.ndarray:
    c, s = math.cos(inp.base.yaw), math.sin(inp.base.yaw)
    return np.array([c * v[0] + s * v[1], -s * v[0] + c * v[1], v[2]])


def preview_from_input(inp: ControlInput) -> np.ndarray:
    """World previews (K, 3) at PREVIEW_TIMES: the given rows, or constant-velocity extrapolation."""
    prev = np.asarray(inp.preview, dtype=float)
    if prev.shape == (len(PREVIEW_TIMES), 3):
        return prev
    if prev.size:
        raise ValueError(f"preview must have shape ({len(PREVIEW_TIMES)}, 3) at times {PREVIEW_TIMES} s, "
                         f"got {prev.shape}")
    times = np.asarray(PREVIEW_TIMES)[:, None]
    return np.asarray(inp.tcp_target, float)[None, :] + times * np.asarray(inp.tcp_target_vel, float)[None, :]


def occupancy_from_input(inp: ControlInput) -> np.ndarray:
    """The (OCC_CELLS, OCC_CELLS) grid of the input, or an empty grid when none is given."""
    if inp.occupancy is None:
        return np.zeros((OCC_CELLS, OCC_CELLS), dtype=np.float32)
    occ = np.asarray(inp.occupancy, dtype=np.float32)
    if occ.shape != (OCC_CELLS, OCC_CELLS):
        raise ValueError(f"occupancy must be a ({OCC_CELLS}, {OCC_CELLS}) grid of {OCC_RESOLUTION} m cells, "
                         f"got {occ.shape}")
    return occ


def observation_from_input(inp: ControlInput, prev_action: np.ndarray) -> np.ndarray:
    """Observation (1, OBS_DIM) of one runtime control input (world-frame fields turned into the base frame)."""
    return build_observation(
        twist=np.array([inp.base_twist], dtype=float),
        tracks=np.array([inp.track_speeds], dtype=float),
        q=np.asarray(inp.arm_q, float)[None, :],
        qd=np.asarray(inp.arm_qd, float)[None, :],
        tcp_base=_to_base(inp, inp.tcp),
        target_base=_to_base(inp, inp.tcp_target),
        target_vel_base=_vec_to_base(inp, np.asarray(inp.tcp_target_vel, float))[None, :],
        preview_base=_to_base(inp, preview_from_input(inp))[None, :, :],
        occupancy=occupancy_from_input(inp)[None],
        prev_action=np.asarray(prev_action, float)[None, :],
    )


def local_occupancy(base_xy_yaw: tuple[float, float, float], rectangles: list[tuple[float, float, float, float, float]]
                    ) -> np.ndarray:
    """Build the policy's occupancy grid around a base pose from world rectangles (cx, cy, length, width, yaw)."""
    x, y, yaw = base_xy_yaw
    centres = (np.arange(OCC_CELLS) + 0.5 - OCC_CELLS / 2.0) * OCC_RESOLUTION
    gx, gy = np.meshgrid(centres, centres, indexing="ij")
    c, s = math.cos(yaw), math.sin(yaw)
    wx, wy = x + c * gx - s * gy, y + s * gx + c * gy
    occ = np.zeros_like(gx, dtype=bool)
    for cx, cy, length, width, ryaw in rectangles:
        rc, rs = math.cos(ryaw), math.sin(ryaw)
        lx = rc * (wx - cx) + rs * (wy - cy)
        ly = -rs * (wx - cx) + rc * (wy - cy)
        occ |= (np.abs(lx) <= length / 2.0) & (np.abs(ly) <= width / 2.0)
    return occ.astype(np.float32)
