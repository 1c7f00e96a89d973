"""Pure geometry and selection functions of pushing: where the pusher is relative to a face, where to
push next along an object path, how far the box left its plan, and which modes to fall back to.

Nothing here keeps state: each function reads a task (box size, pusher, config), an observation or a pose,
and returns a number or a mode, so the skills and benchmarks can ask "what target would a push aim at
now" without building a phase.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace

import numpy as np
from namo_bt.skills.link import Observation, observed_scene
from namo_bt.skills.push_task import PushTask
from shapely.ops import unary_union

from namo_bt.contact import (
    FACES,
    ContactMode,
    ModeSelectionParams,
    anchor_world,
    face_alignment_angle,
    push_heading,
    select_mode,
    target_error_object_frame,
)
from namo_bt.geometry import Pose2, footprint_polygon, rectangle_polygon, wrap_angle

# --------------------------------------------------------------------------------------------------
# the pusher relative to a face
# --------------------------------------------------------------------------------------------------


def pre_contact_pose(task: PushTask, box: Pose2, mode: ContactMode, standoff: float) -> Pose2:
    """Base pose ``standoff`` m behind the contact pose of the task's pusher (as the planner computes it)."""
    return task.pusher.contact_pose(box, task.box_size, mode, standoff)


def base_front(task: PushTask, base: Pose2) -> np.ndarray:
    """World position of the middle of the base's front edge (the body pusher's pushing point)."""
    f = task.geometry.front_x
    return np.array([base.x + f * math.cos(base.yaw), base.y + f * math.sin(base.yaw)])


def normal_world(box: Pose2, face: str) -> np.ndarray:
    """Unit push direction of ``face`` in the world (3-vector, z = 0)."""
    h = push_heading(box, face)
    return np.array([math.cos(h), math.sin(h), 0.0])


def pusher_depth(task: PushTask, obs: Observation, box: Pose2, mode: ContactMode) -> float:
    """Signed depth of the pusher's front surface past the face plane (negative: in front of the face)."""
    n = normal_world(box, mode.face)[:2]
    anchor = np.array(anchor_world(box, task.box_size, mode))
    point = np.array(task.pusher.pushing_point(obs.base, obs.state.tcp))
    return float((point - anchor) @ n) + task.pusher.lead(obs.state.tcp, n)


def pusher_lateral_error(task: PushTask, obs: Observation, box: Pose2, mode: ContactMode) -> float:
    """Distance of the pusher from the anchor along the face."""
    n = normal_world(box, mode.face)[:2]
    t = np.array([-n[1], n[0]])
    anchor = np.array(anchor_world(box, task.box_size, mode))
    point = np.array(task.pusher.pushing_point(obs.base, obs.state.tcp))
    return abs(float((point - anchor) @ t))


def box_clearance(task: PushTask, obs: Observation, box: Pose2) -> float:
    """Distance between the robot footprint and the box."""
    size = task.box_size
    return float(footprint_polygon(obs.base, task.scene.robot.footprint).distance(
        rectangle_polygon(box.x, box.y, size[0], size[1], box.yaw)))


# --------------------------------------------------------------------------------------------------
# object paths
# --------------------------------------------------------------------------------------------------


def path_deviation(pose: Pose2, path: Sequence[Pose2]) -> float:
    """Distance of ``pose``'s position from the polyline through ``path``."""
    best = math.inf
    for a, b in zip(path[:-1], path[1:], strict=True):
        dx, dy = b.x - a.x, b.y - a.y
        n2 = dx * dx + dy * dy
        f = 0.0 if n2 < 1e-12 else max(0.0, min(1.0, ((pose.x - a.x) * dx + (pose.y - a.y) * dy) / n2))
        best = min(best, math.hypot(pose.x - a.x - f * dx, pose.y - a.y - f * dy))
    return best if len(path) > 1 else pose.distance_to(path[0])


def densify_object_path(path: list[Pose2], step: float) -> list[Pose2]:
    """Object poses every ``step`` m along ``path`` (position and heading interpolated linearly, the given
    poses kept), so a sparse list of successive targets (a corner) becomes a path to pursue."""
    out = [path[0]]
    for a, b in zip(path[:-1], path[1:], strict=True):
        n = max(1, math.ceil(a.distance_to(b) / step))
        dyaw = wrap_angle(b.yaw - a.yaw)
        for k in range(1, n + 1):
            f = k / n
            out.append(Pose2(a.x + f * (b.x - a.x), a.y + f * (b.y - a.y), wrap_angle(a.yaw + f * dyaw)))
    return out


def pursuit_index(task: PushTask, path: Sequence[Pose2], box: Pose2, index: int = 0) -> int:
    """Index of the next unpassed path pose from ``index`` on: an intermediate pose counts as passed
    within ``waypoint_tolerance``; on a dense path, poses closer than ``lookahead`` to the box are skipped
    when the next one is also close (pursuit along the path)."""
    cfg = task.config
    last = len(path) - 1
    while index < last:
        here, nxt = path[index], path[index + 1]
        passed = box.distance_to(here) < cfg.waypoint_tolerance
        dense = box.distance_to(here) < cfg.lookahead and here.distance_to(nxt) < cfg.lookahead
        if not (passed or dense):
            break
        index += 1
    return index


def push_target(task: PushTask, path: Sequence[Pose2], box: Pose2, index: int = 0) -> Pose2:
    """The pose to push toward now: the pursuit pose (:func:`pursuit_index`), or on the final pose's
    approach line the point ``line_lookahead`` ahead of the box's projection onto it, so a lateral offset
    is taken out while there is room and the box arrives roughly aligned with the target heading."""
    index = pursuit_index(task, path, box, index)
    last = len(path) - 1
    if index < last:
        return path[index]
    final = path[last]
    ahead = task.config.line_lookahead
    if ahead <= 0.0:
        return final
    start = path[last - 1] if last > 0 else None
    ux, uy = math.cos(final.yaw), math.sin(final.yaw)
    if start is not None and start.distance_to(final) > 1e-6:
        ux, uy = (final.x - start.x) / start.distance_to(final), (final.y - start.y) / start.distance_to(final)
    along = (box.x - final.x) * ux + (box.y - final.y) * uy + ahead    # negative: before the target
    if along >= 0.0:
        return final
    return Pose2(final.x + along * ux, final.y + along * uy, final.yaw)


def passed_segment_end(task: PushTask, path: Sequence[Pose2], start: Pose2 | None, box: Pose2) -> bool:
    """True when ``box`` is at or beyond the end of ``path`` along its last leg (the last pose at least
    ``segment_end_leg`` before the end, else ``start``)."""
    cfg = task.config
    end = path[-1]
    first = next((q for q in reversed(path[:-1]) if q.distance_to(end) >= cfg.segment_end_leg), start)
    if first is None or first.distance_to(end) < cfg.segment_min_leg:
        return False
    length = first.distance_to(end)
    ux, uy = (end.x - first.x) / length, (end.y - first.y) / length
    return (box.x - end.x) * ux + (box.y - end.y) * uy >= 0.0


# --------------------------------------------------------------------------------------------------
# mode choice
# --------------------------------------------------------------------------------------------------


def forced_face_params(params: ModeSelectionParams) -> ModeSelectionParams:
    """Mode-selection parameters that always keep the current face (anchors still chosen by Eq. 14):
    within a planned face segment the face is the planner's, only the anchor is selected online."""
    return replace(params, face_hysteresis=math.pi, near_face_hysteresis=math.pi)


def switch_alternatives(task: PushTask, box: Pose2, target: Pose2, mode: ContactMode, leaving: str | None,
                        other_faces: bool) -> list[ContactMode]:
    """Fallback modes for a switch to ``mode`` whose pre-contact pose turns out unreachable, best first.

    The other anchors of ``mode``'s face ranked by their Eq. 14 cost toward ``target`` (only for a pusher
    that selects anchors); with ``other_faces`` then the best anchor of every other face (not the one
    being left), faces ranked by the Eq. 12 alignment with the target displacement.
    """
    params = forced_face_params(task.config.mode_params)
    out: list[ContactMode] = []
    if task.pusher.selects_anchor:
        costs = select_mode(box, task.box_size, target, mode.face, params).costs
        out += [ContactMode(mode.face, a) for a, _ in sorted(costs, key=lambda c: c[1]) if a != mode.anchor]
    if other_faces:
        e = target_error_object_frame(box, target)
        faces = [f for f in FACES if f not in (mode.face, leaving)]
        if float(np.linalg.norm(e)) > 1e-6:
            faces.sort(key=lambda f: face_alignment_angle(e, f))
        for f in faces:
            out.append(task.pusher.restrict(select_mode(box, task.box_size, target, f, params).mode))
    return out


def first_mode(task: PushTask, box: Pose2, target: Pose2, final: Pose2 | None = None) -> ContactMode:
    """The mode to start pushing ``box`` toward ``target`` with.

    Eq. 12 picks the face; when two faces are about equally aligned with the displacement (a box turned
    by ~45 deg), the one that still points along the displacement once the box has the ``final`` heading
    is preferred, so the push does not have to turn the box by a further 90 deg at the end.
    """
    e = target_error_object_frame(box, target)
    preferred = None
    if float(np.linalg.norm(e)) > 1e-6:
        angles = {f: face_alignment_angle(e, f) for f in FACES}
        best = min(angles.values())
        close = [f for f in FACES if angles[f] <= best + task.config.first_face_margin]
        goal = final or target
        direction = math.atan2(target.y - box.y, target.x - box.x)
        preferred = min(close, key=lambda f: abs(wrap_angle(push_heading(goal, f) - direction)))
    dec = select_mode(box, task.box_size, target, preferred, task.config.mode_params)
    return task.pusher.restrict(dec.mode)


# --------------------------------------------------------------------------------------------------
# backing away
# --------------------------------------------------------------------------------------------------

#: Step (m) at which a straight backward motion is checked for room.
BACKING_STEP = 0.02


def free_backing_distance(task: PushTask, obs: Observation, wanted: float) -> float:
    """How far (m, at most ``wanted``) the base can back straight away from where it stands without coming
    nearer anything but the pushed box than the scene's safety margin (or than it already is, when it
    stands closer). A blind back-off sweeps what stands behind: a distractor box beside the pushing pose."""
    world = observed_scene(task.scene, obs)
    others = [f.polygon for f in world.fixed] + [m.polygon for m in world.movable if m.id != task.box_id]
    behind = unary_union(others + [world.bounds_polygon.exterior])
    footprint = world.robot.footprint

    def clearance(d: float) -> float:
        return float(footprint_polygon(obs.base.compose(-d, 0.0), footprint).distance(behind))

    keep = min(world.planner.safety_margin, clearance(0.0))
    free = 0.0
    for k in range(1, math.ceil(wanted / BACKING_STEP) + 1):
        d = min(wanted, k * BACKING_STEP)
        if clearance(d) < keep - 1e-6:
            break
        free = d
    return free
