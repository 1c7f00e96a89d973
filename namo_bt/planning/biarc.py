"""Two circular arcs joining two poses: the gentle curve a tracked base drives between them.

A tracked (differential) base moves along its heading, so between two poses whose headings differ it drives
a curve whose tangent is its heading all the way. The pair of circular arcs with equal tangent lengths (a
*biarc*) is the simplest such curve for any two end headings: one arc for a bend whose chord bisects the
headings, an S of two for a lane change. The OMPL fallback's gentle motions are this curve (its SE(2)
interpolation would slide the base sideways, which no tracked base can follow), and it is the curve that is
collision-checked, so the path the follower tracks is the path that was checked.

Equal tangent lengths d: the control points q0 = p0 + d t0 and q1 = p1 - d t1 lie 2 d apart, the joint is
their midpoint, and ``|p1 - p0 - d (t0 + t1)| = 2 d`` gives d (the positive root).
"""

from __future__ import annotations

import math

from namo_bt.geometry import Pose2, wrap_angle

#: Largest angle (rad) between an arc's start tangent and its chord: beyond a quarter turn the arc would
#: bend back on itself, which is no gentle motion.
MAX_CHORD_ANGLE = math.pi / 2.0 - 1e-6


def biarc_poses(a: Pose2, b: Pose2, step: float, backward: bool = False) -> list[Pose2] | None:
    """Poses every ``step`` (m, or less) along the biarc from ``a`` to ``b`` (``b`` last, ``a`` left out),
    headings along the tangent (reversed when driving ``backward``), or None when no gentle biarc joins them
    (an arc would bend back on itself, or the poses coincide)."""
    sign = -1.0 if backward else 1.0
    t0 = (sign * math.cos(a.yaw), sign * math.sin(a.yaw))
    t1 = (sign * math.cos(b.yaw), sign * math.sin(b.yaw))
    vx, vy = b.x - a.x, b.y - a.y
    vv = vx * vx + vy * vy
    if vv < 1e-12:
        return None
    tx, ty = t0[0] + t1[0], t0[1] + t1[1]
    vt = vx * tx + vy * ty
    quad = 2.0 * (t0[0] * t1[0] + t0[1] * t1[1] - 1.0)        # <= 0
    if abs(quad) < 1e-12:
        if vt <= 1e-12:
            return None
        d = vv / (2.0 * vt)
    else:
        d = (vt - math.sqrt(vt * vt - quad * vv)) / quad
    q0 = (a.x + d * t0[0], a.y + d * t0[1])
    q1 = (b.x - d * t1[0], b.y - d * t1[1])
    jx, jy = q1[0] - q0[0], q1[1] - q0[1]
    norm = math.hypot(jx, jy)
    tj = (jx / norm, jy / norm) if norm > 1e-12 else t0
    joint = ((q0[0] + q1[0]) / 2.0, (q0[1] + q1[1]) / 2.0)
    first = _arc((a.x, a.y), t0, joint, step)
    second = _arc(joint, tj, (b.x, b.y), step)
    if first is None or second is None:
        return None
    turn = 0.0 if not backward else math.pi
    out = [Pose2(x, y, wrap_angle(h + turn)) for x, y, h in first + second]
    out[-1] = b
    return out


def _arc(p: tuple[float, float], t: tuple[float, float], q: tuple[float, float], step: float
         ) -> list[tuple[float, float, float]] | None:
    """(x, y, tangent angle) every ``step`` along the circular arc from ``p`` (tangent ``t``) to ``q``, ``q``
    last and ``p`` left out; [] when they coincide, None when the arc would bend back."""
    cx, cy = q[0] - p[0], q[1] - p[1]
    chord = math.hypot(cx, cy)
    if chord < 1e-9:
        return []
    cross = t[0] * cy - t[1] * cx
    alpha = math.atan2(cross, t[0] * cx + t[1] * cy)       # tangent to chord
    if abs(alpha) > MAX_CHORD_ANGLE:
        return None
    curvature = 2.0 * cross / (chord * chord)
    length = chord if abs(alpha) < 1e-9 else 2.0 * alpha / curvature
    n = max(1, math.ceil(length / step - 1e-9))
    heading0 = math.atan2(t[1], t[0])
    nx, ny = -t[1], t[0]
    out = []
    for k in range(1, n + 1):
        s = length * k / n
        if abs(curvature) < 1e-9:
            along, side = s, 0.0
        else:
            along, side = math.sin(curvature * s) / curvature, (1.0 - math.cos(curvature * s)) / curvature
        out.append((p[0] + t[0] * along + nx * side, p[1] + t[1] * along + ny * side, heading0 + curvature * s))
    out[-1] = (q[0], q[1], heading0 + 2.0 * alpha)
    return out
