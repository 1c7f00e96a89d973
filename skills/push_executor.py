"""Tick-based discrete-contact pushing: approach, make contact, push with online mode selection, switch
contact, retreat — usable without a behaviour tree (benchmarks) and wrapped by the skill leaves.

Every phase is a small state machine with ``tick(obs) -> PhaseTick``: it reads one
:class:`~namo_bt.skills.link.Observation` and returns one :class:`~namo_bt.transport.messages.Command` for
the next control period plus RUNNING / SUCCESS / FAILURE. Nothing here talks to a backend, sleeps or
blocks (navigation planning runs in a worker thread unless ``PushConfig.async_planning`` is off, e.g. for
reproducible lock-step benchmarks).

Straight, side and corner pushing are not separate behaviours: :class:`PushPhase` re-evaluates
:func:`namo_bt.contact.select_mode` toward the current target on the object path every tick. A new
anchor on the same face moves the pad along the face (``slide``); a new face runs :class:`SwitchPhase`
(disengage, plan around the box at its observed pose with the box as an obstacle, drive to the new face,
re-contact) and then pushing resumes. A corner is just successive targets.

Given the relocation planner's modes, :class:`PushPhase` instead follows the plan's face segments: the
face changes only where the plan changes it (so every executed switch is one whose room the planner
checked), the anchor is still chosen online. A switch whose pre-contact pose turns out blocked (the box
drifted, the world changed) falls back to the other anchors of the face, ranked by the same Eq. 14 cost,
and the approach tries several stand-offs; a box that leaves its planned path by more than
``PushConfig.max_path_deviation`` fails the push, so the tree replans from the observed world.

Pusher variants (``PushConfig.contact``): ``lcr`` (the paper's L/C/R anchors), ``center`` (the ablation:
always the centre anchor of the selected face) and ``body`` (no arm: the stowed robot pushes the face
centre with the front of its base).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field, replace

import numpy as np
from namo_bt.skills.drive import FollowParams, PathFollower
from namo_bt.skills.link import Observation, observed_scene

from namo_bt.contact import (
    FACES,
    ContactMode,
    ModeSelectionParams,
    anchor_world,
    face_alignment_angle,
    mode_changed,
    push_heading,
    select_mode,
    target_error_object_frame,
    tcp_reference,
)
from namo_bt.control.analytic import AnalyticControllerParams, AnalyticWholeBodyController
from namo_bt.control.ik import nominal_push_posture
from namo_bt.control.interface import ControlInput, WholeBodyController
from namo_bt.geometry import Pose2, footprint_polygon, rectangle_polygon, wrap_angle
from namo_bt.planning.grid import OccupancyGrid, densify_poses
from namo_bt.planning.navigation import NavResult, plan_path
from namo_bt.pushers import Pusher  # shared with the planner
from namo_bt.robot_model import ARM_STOW, ROBOT, RobotGeometry
from namo_bt.scene import Scene
from namo_bt.transport.messages import Command

RUNNING, SUCCESS, FAILURE = "RUNNING", "SUCCESS", "FAILURE"
CONTACT_KINDS = ("lcr", "center", "body")

_PLANNER_POOL = ThreadPoolExecutor(max_workers=1, thread_name_prefix="namo-skill-planner")


@dataclass(frozen=True)
class PushConfig:
    """Tunables of the pushing skills (SI units, radians)."""

    contact: str = "lcr"                   # lcr | center | body
    push_speed: float = 0.35               # nominal pad speed along the face normal while pushing
    min_push_speed: float = 0.05
    slow_gain: float = 0.5                 # 1/s: push speed = slow_gain * remaining distance (capped)
    press_depth: float = 0.03              # pad commanded this far into the face while pushing
    contact_speed: float = 0.25            # pad speed toward the face while making contact
    contact_timeout: float = 6.0
    ready_distance: float = 0.35           # unfold the arm this close to the pre-contact pose
    standoff: float = 0.30                 # base distance behind the contact pose before contact
    backoff: float = 0.30                  # clearance (base footprint to box) reached when disengaging
    backoff_speed: float = 0.25
    position_tolerance: float = 0.05       # final object pose tolerance
    yaw_tolerance: float = math.radians(5.0)
    waypoint_tolerance: float = 0.15       # intermediate object poses count as passed within this
    line_lookahead: float = 0.6            # pursuit distance along the final approach line (0: aim at the pose)
    path_step: float = 0.10                # multi-pose object paths are interpolated at this spacing
    switch_hold_distance: float = 0.20     # after a switch keep the face until the box moved this far ...
    switch_hold_yaw: float = math.radians(20.0)  # ... or turned this much
    lookahead: float = 0.7                 # next target: first path pose at least this far from the box
    stall_time: float = 5.0                # s without the box getting closer to its target -> failure
    # a planned face segment's end counts as reached within these (or once the box has passed it); tight in
    # position: the error along this segment is lateral to the next one, where pushing cannot remove it
    segment_position_tolerance: float = 0.03
    segment_yaw_tolerance: float = math.radians(12.0)
    # a box pushed past the final target (pushing on only moves it away) is accepted within the planner's
    # own goal tolerance (PushSearchParams.pos_tol / yaw_tol); otherwise the push goes on with online faces
    accept_position_tolerance: float = 0.08
    accept_yaw_tolerance: float = math.radians(8.0)
    # a box this far from its planned push path has left the plan (the planner's checks of room for the
    # robot no longer hold there): the push fails so that the tree replans from the observed world
    max_path_deviation: float = 0.30
    # repositioning keeps this margin (then the fallback): with exact geometry a path may run right at
    # its margin, and tracking errors of a few cm must not touch the box
    nav_margin: float = 0.10
    nav_margin_fallback: float = 0.05
    plan_time_limit: float = 2.0
    planner: str = "hybrid-astar"
    async_planning: bool = True
    max_switches: int = 8
    control_dt: float = 0.02               # s per tick (the link's control period)
    lag_gain: float = 2.0                  # 1/s: integral gain on the pusher's lag behind its reference
    max_lag_offset: float = 0.08
    slide_tolerance: float = 0.03          # lateral pad error below which a within-face slide is done
    slide_timeout: float = 1.0             # s: a slide that has not converged by then ends (pushing resumes)
    # stage switch of Eq. 14 at 0.35 m instead of 0.5 m: measured on the Table II benchmark, the far-stage
    # direction alignment then has room to take out the drift of large heading corrections
    mode_params: ModeSelectionParams = ModeSelectionParams(d_s=0.35)

    def __post_init__(self) -> None:
        if self.contact not in CONTACT_KINDS:
            raise ValueError(f"unknown contact kind {self.contact!r} (expected one of {', '.join(CONTACT_KINDS)})")


@dataclass
class PhaseTick:
    """One tick of a phase: the command for the next control period and the phase status."""

    command: Command
    status: str = RUNNING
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


def _clamp_tracks(left: float, right: float, v: float = ROBOT.max_track_speed) -> tuple[float, float]:
    return max(-v, min(v, left)), max(-v, min(v, right))


# --------------------------------------------------------------------------------------------------
# geometry of the pusher
# --------------------------------------------------------------------------------------------------

def pre_contact_pose(task: PushTask, box: Pose2, mode: ContactMode, standoff: float) -> Pose2:
    """Base pose ``standoff`` m behind the contact pose of the task's pusher (as the planner computes it)."""
    return task.pusher.contact_pose(box, task.box_size, mode, standoff)


def base_front(task: PushTask, base: Pose2) -> np.ndarray:
    """World position of the middle of the base's front edge (the body pusher's pushing point)."""
    f = task.geometry.front_x
    return np.array([base.x + f * math.cos(base.yaw), base.y + f * math.sin(base.yaw)])


def normal_world(box: Pose2, face: str) -> np.ndarray:
    h = push_heading(box, face)
    return np.array([math.cos(h), math.sin(h), 0.0])


def pusher_depth(task: PushTask, obs: Observation, box: Pose2, mode: ContactMode) -> float:
    """Signed depth of the pusher's front surface past the face plane (negative: in front of the face)."""
    n = normal_world(box, mode.face)[:2]
    ax, ay = anchor_world(box, task.box_size, mode)
    if task.config.contact == "body":
        return float((base_front(task, obs.base) - np.array([ax, ay])) @ n)
    tcp = np.array(obs.state.tcp[:2])
    return float((tcp - np.array([ax, ay])) @ n) + pad_reach(obs.state.tcp[3:], n)


def pad_reach(quat: tuple[float, ...], direction: np.ndarray) -> float:
    """How far the disc pad extends from its centre along the horizontal ``direction`` (it is tilted by
    the wrist: at the nominal pushing point its rim, not its face, leads)."""
    x, y, z, w = quat
    axis = np.array([1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)])  # pad axis = tip x
    d = np.array([direction[0], direction[1], 0.0])
    c = abs(float(axis @ d))
    return ROBOT.pad_thickness / 2.0 * c + ROBOT.pad_radius * math.sqrt(max(0.0, 1.0 - c * c))


def pusher_lateral_error(task: PushTask, obs: Observation, box: Pose2, mode: ContactMode) -> float:
    """Distance of the pusher from the anchor along the face."""
    n = normal_world(box, mode.face)[:2]
    t = np.array([-n[1], n[0]])
    ax, ay = anchor_world(box, task.box_size, mode)
    if task.config.contact == "body":
        p = base_front(task, obs.base)
    else:
        p = np.array(obs.state.tcp[:2])
    return abs(float((p - np.array([ax, ay])) @ t))


def box_clearance(task: PushTask, obs: Observation, box: Pose2) -> float:
    """Distance between the robot footprint and the box."""
    size = task.box_size
    return float(footprint_polygon(obs.base, task.scene.robot.footprint).distance(
        rectangle_polygon(box.x, box.y, size[0], size[1], box.yaw)))


# --------------------------------------------------------------------------------------------------
# pusher tracking: one controller step toward a pusher reference
# --------------------------------------------------------------------------------------------------

class PusherTracker:
    """Turns a pusher reference (point on/in the face, its velocity) into a command.

    Arm pushers use the whole-body controller on the TCP; the body pusher steers the base's front-edge
    centre with the analytic look-ahead law and keeps the arm stowed.
    """

    def __init__(self, task: PushTask) -> None:
        self.task = task
        geometry = task.geometry
        self.body = AnalyticWholeBodyController(AnalyticControllerParams().for_robot(geometry, geometry.front_x)) \
            if task.config.contact == "body" else None
        use_robot = getattr(task.controller, "use_robot", None)
        if self.body is None and callable(use_robot):
            use_robot(geometry)         # the arm controller's pushing point, tracks and arm mount
        self._fresh = True
        self._offset = 0.0
        self._key: tuple | None = None

    def reset(self) -> None:
        self.task.controller.reset()
        self._fresh = True
        self._offset = 0.0

    def _integrate(self, mode: ContactMode, error: float, dt: float) -> float:
        """Integral of the pusher lag along the face normal: the arm yields under the push load (its
        joints are force limited) and the controller tracks kinematically, so without it the pad stalls
        short of its reference at low push speeds."""
        key = (mode.face, mode.anchor)
        if key != self._key:
            self._key, self._offset = key, 0.0
        cfg = self.task.config
        self._offset = max(0.0, min(cfg.max_lag_offset, self._offset + cfg.lag_gain * error * dt))
        return self._offset

    def command(self, obs: Observation, box: Pose2, mode: ContactMode, depth: float, speed: float) -> Command:
        task = self.task
        n = normal_world(box, mode.face)
        vel = n * speed
        s = obs.state
        if self.body is not None:
            r = anchor_world(box, task.box_size, mode)
            target = np.array([r[0] + depth * n[0], r[1] + depth * n[1], 0.0])
            front = base_front(task, s.base)
            target = target + n * self._integrate(mode, float((target[:2] - front) @ n[:2]), task.config.control_dt)
            inp = self._input(obs, target, vel)
            left, right = self.body.base_command(inp)
            left, right = _clamp_tracks(left, right, task.geometry.max_track_speed)
            return Command(left, right, tuple(ARM_STOW))
        target = tcp_reference(box, task.box_size, mode, penetration=depth)
        lag = float((target[:2] - np.array(s.tcp[:2])) @ n[:2])
        target = target + n * self._integrate(mode, lag, task.config.control_dt)
        set_dir = getattr(task.controller, "set_pad_direction", None)
        if callable(set_dir):
            set_dir(n)
        if self._fresh:
            task.controller.reset()
            self._fresh = False
        out = task.controller.compute(self._input(obs, target, vel))
        left, right = _clamp_tracks(out.v_left, out.v_right, task.geometry.max_track_speed)
        return Command(left, right, tuple(float(q) for q in out.arm_q_target))

    def _input(self, obs: Observation, target: np.ndarray, vel: np.ndarray) -> ControlInput:
        s = obs.state
        return ControlInput(base=s.base, base_twist=tuple(s.velocity), track_speeds=tuple(s.tracks),
                            arm_q=np.array(s.arm_q), arm_qd=np.array(s.arm_dq), tcp=np.array(s.tcp[:3]),
                            tcp_target=target, tcp_target_vel=vel, dt=self.task.config.control_dt)


# --------------------------------------------------------------------------------------------------
# phases
# --------------------------------------------------------------------------------------------------

class ApproachPhase:
    """Drive collision-free (box as an obstacle) to the pre-contact pose of ``mode`` and stop there."""

    #: Stand-off variants tried in turn (added to ``standoff``): further back first (more room to turn
    #: in), then closer (a wall or another box right behind the nominal pre-contact pose).
    STANDOFF_STEPS = (0.0, 0.15, 0.30, -0.15)

    def __init__(self, task: PushTask, mode: ContactMode, standoff: float | None = None,
                 position_tolerance: float = 0.05, route: list[Pose2] | None = None,
                 alternatives: Sequence[ContactMode] = ()) -> None:
        self.task = task
        self.mode = mode
        #: modes tried in turn when no path reaches ``mode``'s pre-contact pose; ``mode`` ends as the one used
        self.fallbacks = [m for m in dict.fromkeys(alternatives) if m != mode]
        self.standoff = task.config.standoff if standoff is None else standoff
        self.tolerance = position_tolerance
        self.route = route
        self.goal: Pose2 | None = None
        self.follower: PathFollower | None = None
        self._future: Future | None = None
        self._start_time: float | None = None

    def cancel(self) -> None:
        if self._future is not None:
            self._future.cancel()

    #: How far the robot may reverse first when it starts in contact (e.g. after a failed push).
    BACK_OFF_STEPS = (0.2, 0.35, 0.5)

    def _plan(self, world: Scene, start: Pose2) -> tuple[NavResult, Pose2]:
        """Plan to the pre-contact pose; a robot that starts touching an obstacle first reverses straight
        back (the way it came in) to the nearest free pose, and the reverse leg is prepended to the path."""
        grid = OccupancyGrid.from_scene(world)
        res, goal = self._plan_from(world, grid, start)
        if res.status != "invalid_start":
            return res, goal
        for d in self.BACK_OFF_STEPS:
            backed = start.compose(-d, 0.0)
            if not grid.footprint_free(backed, world.robot.footprint, 0.0):
                continue  # (the leg itself starts in contact, so only its end is checked)
            res_b, goal_b = self._plan_from(world, grid, backed)
            if res_b.ok:
                reverse_leg = [Pose2(*row) for row in densify_poses([start, backed], 0.1, math.radians(5))]
                return replace(res_b, path=[*reverse_leg[:-1], *res_b.path], length=res_b.length + d), goal_b
        return res, goal

    def _plan_from(self, world: Scene, grid: OccupancyGrid, start: Pose2) -> tuple[NavResult, Pose2]:
        cfg = self.task.config
        box = world.movable_by_id(self.task.box_id).pose
        last: NavResult | None = None
        goal = pre_contact_pose(self.task, box, self.mode, self.standoff)
        for extra in self.STANDOFF_STEPS:
            goal = pre_contact_pose(self.task, box, self.mode, self.standoff + extra)
            for margin in (cfg.nav_margin, cfg.nav_margin_fallback, 0.0):
                res = plan_path(grid, start, goal, world.robot.footprint, margin, planner=cfg.planner,
                                time_limit=cfg.plan_time_limit)
                if res.ok:
                    return res, goal
                last = res
        assert last is not None
        return last, goal

    def tick(self, obs: Observation) -> PhaseTick:
        task = self.task
        if self._start_time is None:
            self._start_time = obs.time
        if self.follower is None:
            if self._future is None:
                world = observed_scene(task.scene, obs)
                if task.config.async_planning:
                    self._future = _PLANNER_POOL.submit(self._plan, world, obs.base)
                else:
                    done: Future = Future()
                    done.set_result(self._plan(world, obs.base))
                    self._future = done
            if not self._future.done():
                return PhaseTick(stow_command())
            res, goal = self._future.result()
            if not res.ok and self.fallbacks:
                failed, self.mode = self.mode, self.fallbacks.pop(0)
                task.note(obs, f"approach {failed}: no path to its pre-contact pose ({res.status}); trying {self.mode}")
                self._future = None
                return PhaseTick(stow_command())
            if not res.ok:
                return PhaseTick(stow_command(), FAILURE,
                                 f"no collision-free path to the {self.mode} pre-contact pose: {res.status} "
                                 f"{res.reason}".strip())
            self.goal = goal
            task.note(obs, f"approach {self.mode}: path of {res.length:.2f} m")
            self.follower = PathFollower(res.path, FollowParams(position_tolerance=self.tolerance), task.geometry)
        step = self.follower.command(obs.base)
        # unfold the arm into the pushing posture on the last stretch (the pad stays clear of the face)
        ready = task.config.contact != "body" and step.distance_to_end < task.config.ready_distance
        arm = ready_posture(task.geometry) if ready else tuple(ARM_STOW)
        if step.done:
            return PhaseTick(Command(0.0, 0.0, arm), SUCCESS, f"at the pre-contact pose of {self.mode}")
        if self.follower.stalled(obs.time, obs.base):
            return PhaseTick(stow_command(), FAILURE, "approach stalled (blocked?)")
        return PhaseTick(Command(step.left, step.right, arm))


class ContactPhase:
    """Bring the pusher onto the anchor of ``mode`` and confirm contact (touch reported, pad at the face)."""

    def __init__(self, task: PushTask, mode: ContactMode, tracker: PusherTracker | None = None) -> None:
        self.task = task
        self.mode = mode
        self.tracker = tracker or PusherTracker(task)
        self._t0: float | None = None
        self._depth0 = 0.0
        self._box0: Pose2 | None = None

    def tick(self, obs: Observation) -> PhaseTick:
        task, cfg = self.task, self.task.config
        box = task.box_pose(obs)
        depth = pusher_depth(task, obs, box, self.mode)
        if self._t0 is None:
            self._t0 = obs.time
            self._depth0 = max(-0.4, min(depth, 0.0))
            self._box0 = box
            self.tracker.reset()
        t = obs.time - self._t0
        touching = task.box_id in obs.state.contacts
        moved = self._box0 is not None and box.distance_to(self._box0) > 0.01
        lateral = pusher_lateral_error(task, obs, box, self.mode)
        if depth > -0.012 and (touching or moved) and lateral < 0.06:
            return PhaseTick(self.tracker.command(obs, box, self.mode, cfg.press_depth, 0.0), SUCCESS,
                             f"contact on {self.mode}")
        if t > cfg.contact_timeout:
            return PhaseTick(stow_command(), FAILURE,
                             f"no contact on {self.mode} within {cfg.contact_timeout:g} s (depth {depth:+.3f} m)")
        ref = min(cfg.press_depth, self._depth0 + cfg.contact_speed * t)
        # hold the pusher in front of the face until it sits on the anchor laterally
        if lateral > 0.04:
            ref = min(ref, -0.03)
        return PhaseTick(self.tracker.command(obs, box, self.mode, ref, 0.0))


class BackOffPhase:
    """Drive straight backward with the arm stowed: ``clearance`` m from the box, or ``distance`` m travelled."""

    def __init__(self, task: PushTask, clearance: float | None = None, distance: float | None = None,
                 timeout: float = 6.0) -> None:
        self.task = task
        self.clearance = clearance
        self.distance = distance
        self.timeout = timeout
        self._start: Pose2 | None = None
        self._t0 = 0.0

    def tick(self, obs: Observation) -> PhaseTick:
        if self._start is None:
            self._start, self._t0 = obs.base, obs.time
        travelled = obs.base.distance_to(self._start)
        done = False
        if self.distance is not None and travelled >= self.distance:
            done = True
        if self.clearance is not None and self.task.box_id in obs.boxes:
            done = done or box_clearance(self.task, obs, self.task.box_pose(obs)) >= self.clearance
        if done:
            return PhaseTick(stow_command(), SUCCESS, f"backed off {travelled:.2f} m")
        if obs.time - self._t0 > self.timeout:
            return PhaseTick(stow_command(), FAILURE, f"could not back off (travelled {travelled:.2f} m)")
        v = -self.task.config.backoff_speed
        return PhaseTick(stow_command(v, v))


class SwitchPhase:
    """Contact switch: disengage, back off, drive around the box to ``new_mode``'s face, re-contact.

    When no collision-free path reaches ``new_mode``'s pre-contact pose (at any stand-off variant), the
    ``alternatives`` are tried in order (e.g. the other anchors of the face, ranked by the Eq. 14 cost)
    before the switch fails; ``mode`` is the one finally used.
    """

    def __init__(self, task: PushTask, new_mode: ContactMode, tracker: PusherTracker | None = None,
                 alternatives: Sequence[ContactMode] = ()) -> None:
        self.task = task
        self.mode = new_mode
        self.fallbacks = [m for m in dict.fromkeys(alternatives) if m != new_mode]
        self.unreachable: list[ContactMode] = []    # modes given up for want of a path to their pre-contact
        self.tracker = tracker or PusherTracker(task)
        self.stage = "backoff"
        self.current: BackOffPhase | ApproachPhase | ContactPhase = BackOffPhase(task, clearance=task.config.backoff)

    def cancel(self) -> None:
        if isinstance(self.current, ApproachPhase):
            self.current.cancel()

    def tick(self, obs: Observation) -> PhaseTick:
        out = self.current.tick(obs)
        if out.status == FAILURE and self.stage == "reposition" and self.fallbacks:
            failed, self.mode = self.mode, self.fallbacks.pop(0)
            self.unreachable.append(failed)
            self.task.note(obs, f"switch to {failed} impossible ({out.reason}); trying {self.mode}")
            self.current = ApproachPhase(self.task, self.mode)
            return PhaseTick(out.command)
        if out.status == FAILURE:
            return PhaseTick(out.command, FAILURE, f"switch to {self.mode}: {self.stage}: {out.reason}")
        if out.status == RUNNING:
            return out
        if self.stage == "backoff":
            self.stage, self.current = "reposition", ApproachPhase(self.task, self.mode)
        elif self.stage == "reposition":
            self.stage, self.current = "contact", ContactPhase(self.task, self.mode, self.tracker)
        else:
            return PhaseTick(out.command, SUCCESS, f"switched to {self.mode}")
        return PhaseTick(out.command)


def switch_alternatives(task: PushTask, box: Pose2, target: Pose2, mode: ContactMode, leaving: str | None,
                        other_faces: bool) -> list[ContactMode]:
    """Fallback modes for a switch to ``mode`` whose pre-contact pose turns out unreachable, best first.

    The other anchors of ``mode``'s face ranked by their Eq. 14 cost toward ``target`` (only with L/C/R
    contact); with ``other_faces`` then the best anchor of every other face (not the one being left),
    faces ranked by the Eq. 12 alignment with the target displacement.
    """
    params = forced_face_params(task.config.mode_params)
    out: list[ContactMode] = []
    if task.config.contact == "lcr":
        costs = select_mode(box, task.box_size, target, mode.face, params).costs
        out += [ContactMode(mode.face, a) for a, _ in sorted(costs, key=lambda c: c[1]) if a != mode.anchor]
    if other_faces:
        e = target_error_object_frame(box, target)
        faces = [f for f in FACES if f not in (mode.face, leaving)]
        if float(np.linalg.norm(e)) > 1e-6:
            faces.sort(key=lambda f: face_alignment_angle(e, f))
        for f in faces:
            out.append(_restrict(task, select_mode(box, task.box_size, target, f, params).mode))
    return out


def forced_face_params(params: ModeSelectionParams) -> ModeSelectionParams:
    """Mode-selection parameters that always keep the current face (anchors still chosen by Eq. 14):
    within a planned face segment the face is the planner's, only the anchor is selected online."""
    return replace(params, face_hysteresis=math.pi, near_face_hysteresis=math.pi)


@dataclass
class FaceSegment:
    """A maximal run of planned push steps on one face: its first planned mode and the object poses it
    pushes through (the last is where the next face takes over, or the relocation target)."""

    face: str
    mode: ContactMode
    poses: list[Pose2]


def face_segments(path: Sequence[Pose2], modes: Sequence[ContactMode]) -> list[FaceSegment]:
    """Split a planned object path (poses after each step) by the face of each step's mode."""
    if not path or len(modes) != len(path):
        return []
    segments: list[FaceSegment] = []
    for pose, mode in zip(path, modes, strict=True):
        if segments and segments[-1].face == mode.face:
            segments[-1].poses.append(pose)
        else:
            segments.append(FaceSegment(mode.face, mode, [pose]))
    return segments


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
        close = [f for f in FACES if angles[f] <= best + math.radians(15.0)]
        goal = final or target
        direction = math.atan2(target.y - box.y, target.x - box.x)
        preferred = min(close, key=lambda f: abs(wrap_angle(push_heading(goal, f) - direction)))
    dec = select_mode(box, task.box_size, target, preferred, task.config.mode_params)
    return _restrict(task, dec.mode)


def _restrict(task: PushTask, mode: ContactMode) -> ContactMode:
    """The mode the task's pusher uses for ``mode`` (its face's centre anchor unless L/C/R)."""
    return task.pusher.restrict(mode)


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


class PushPhase:
    """Push the box along ``path`` (object poses; the last is the target) with online mode selection.

    Starts in contact with ``mode``. Each tick: pick the target (:meth:`target`), re-run Eq. 12/14 (for
    intermediate path poses with the position and heading terms of stage 2), slide the pad along the face
    for a new anchor, run a
    :class:`SwitchPhase` for a new face, else track the anchor with the pad pressed into the face and a
    feed-forward push velocity that slows down near the target. SUCCESS when the box is within the final
    tolerance; FAILURE when it stalls or switching fails.

    With the planner's ``modes`` (one per path pose, as in a relocation) the push follows the plan's face
    segments instead (paper Sec. III-C-3: "when a new segment requires a different face"): each segment is
    pushed on its planned face with the anchor re-selected online (Eq. 14), its end counts as reached
    within ``segment_*_tolerance`` or once the box has passed it, and the switch goes to the next
    segment's planned mode — a switch the planner checked — with the face's other anchors as fallbacks.
    An intermediate segment that stalls hands over to the next one; only the last one can fail.
    """

    def __init__(self, task: PushTask, path: list[Pose2], mode: ContactMode,
                 tracker: PusherTracker | None = None, modes: Sequence[ContactMode] | None = None) -> None:
        if not path:
            raise ValueError("PushPhase needs a non-empty object path")
        self.task = task
        self.path = list(path)
        self.mode = mode
        self.tracker = tracker or PusherTracker(task)
        self.segments = face_segments(self.path, modes or [])
        self.segment = 0
        self._segment_start: Pose2 | None = None
        self._unreachable: dict[str, Pose2] = {}   # face -> box pose where no path led to it
        if self.segments:
            self.path = list(self.segments[0].poses)
        self.index = 0
        self.switch: SwitchPhase | None = None
        self.sliding = False
        self._switched_at: Pose2 | None = None
        self._densified = False
        self._slide_start = 0.0
        self._best = math.inf
        self._best_time: float | None = None
        cfg = task.config
        self.params = replace(cfg.mode_params, position_tolerance=cfg.position_tolerance,
                              yaw_tolerance=cfg.yaw_tolerance)
        if self.segments:
            self.params = forced_face_params(self.params)

    @property
    def planned(self) -> bool:
        return bool(self.segments)

    @property
    def last_segment(self) -> bool:
        return self.segment >= len(self.segments) - 1

    def _segment_params(self) -> ModeSelectionParams:
        if self.last_segment:
            return self.params
        cfg = self.task.config
        return replace(self.params, position_tolerance=cfg.segment_position_tolerance,
                       yaw_tolerance=cfg.segment_yaw_tolerance)

    def _passed_segment_end(self, box: Pose2) -> bool:
        """True when the box is at or beyond the current segment's end along the segment's last leg."""
        end = self.path[-1]
        start = next((q for q in reversed(self.path[:-1]) if q.distance_to(end) >= 0.2), self._segment_start)
        if start is None or start.distance_to(end) < 0.05:
            return False
        ux, uy = (end.x - start.x) / start.distance_to(end), (end.y - start.y) / start.distance_to(end)
        return (box.x - end.x) * ux + (box.y - end.y) * uy >= 0.0

    def _face_unreachable(self, face: str, box: Pose2) -> bool:
        """True when a switch to ``face`` found no path and the box has hardly moved since."""
        where = self._unreachable.get(face)
        if where is None:
            return False
        if box.distance_to(where) > 0.15 or abs(wrap_angle(box.yaw - where.yaw)) > math.radians(15.0):
            del self._unreachable[face]
            return False
        return True

    def _local_heading(self, box: Pose2) -> float:
        """Planned heading at the path pose nearest the box (among those up to the pursuit point)."""
        window = self.path[:self.index + 1]
        return min(window, key=lambda q: box.distance_to(q)).yaw

    def _go_online(self) -> None:
        """Leave the planned segments: Eq. 12 chooses faces from here (the plan no longer fits the box)."""
        self.segments = []
        cfg = self.task.config
        self.params = replace(cfg.mode_params, position_tolerance=cfg.position_tolerance,
                              yaw_tolerance=cfg.yaw_tolerance)

    def _next_segment(self, obs: Observation, box: Pose2, why: str) -> PhaseTick:
        """Hand over to the next planned face segment: a contact switch to its planned mode."""
        task = self.task
        self.segment += 1
        seg = self.segments[self.segment]
        self.path = list(seg.poses)
        self.index, self._densified = 0, False
        self._best, self._best_time = math.inf, obs.time
        self._segment_start = box
        new_mode = _restrict(task, seg.mode)
        task.note(obs, f"segment {self.segment + 1}/{len(self.segments)} ({why}): {self.mode} -> {new_mode}")
        if new_mode.face == self.mode.face:
            self.mode = new_mode
            return PhaseTick(self.tracker.command(obs, box, self.mode, -0.005, 0.0))
        if task.switches >= task.config.max_switches:
            return PhaseTick(stow_command(), FAILURE, f"more than {task.config.max_switches} contact switches")
        task.switches += 1
        target = densify_object_path([box, *self.path], task.config.path_step)[1]
        alternatives = switch_alternatives(task, box, target, new_mode, self.mode.face, other_faces=False)
        self.sliding = False
        self.switch = SwitchPhase(task, new_mode, self.tracker, alternatives)
        self.mode = new_mode
        return self.switch.tick(obs)

    def cancel(self) -> None:
        if self.switch is not None:
            self.switch.cancel()

    def target(self, box: Pose2) -> Pose2:
        """The pose to push toward now: the next unpassed path pose (an intermediate one counts as passed
        within ``waypoint_tolerance``); on a dense path, poses closer than ``lookahead`` to the box are
        skipped when the next one is also close (pursuit along the path)."""
        cfg = self.task.config
        last = len(self.path) - 1
        while self.index < last:
            here, nxt = self.path[self.index], self.path[self.index + 1]
            passed = box.distance_to(here) < cfg.waypoint_tolerance
            dense = box.distance_to(here) < cfg.lookahead and here.distance_to(nxt) < cfg.lookahead
            if not (passed or dense):
                break
            self.index += 1
        if self.index < last:
            return self.path[self.index]
        final = self.path[last]
        if cfg.line_lookahead <= 0.0:
            return final
        # pure pursuit on the final pose's approach line: aim at the point `line_lookahead` ahead of the
        # box's projection onto the line, so a lateral offset is taken out while there is room and the
        # box arrives roughly aligned with the target heading
        start = self.path[last - 1] if last > 0 else None
        ux, uy = math.cos(final.yaw), math.sin(final.yaw)
        if start is not None and start.distance_to(final) > 1e-6:
            ux, uy = (final.x - start.x) / start.distance_to(final), (final.y - start.y) / start.distance_to(final)
        along = (box.x - final.x) * ux + (box.y - final.y) * uy      # negative: before the target
        ahead = along + cfg.line_lookahead
        if ahead >= 0.0:
            return final
        return Pose2(final.x + ahead * ux, final.y + ahead * uy, final.yaw)

    def _holding(self, box: Pose2, target: Pose2) -> bool:
        """Right after a switch, keep the new face until the box has moved a little, unless the target
        lies more than 100 deg off its normal: online re-evaluation otherwise chatters between two faces
        whose costs are close (each switch costs seconds of driving around the box)."""
        ref = self._switched_at
        if ref is None:
            return False
        cfg = self.task.config
        moved = box.distance_to(ref) >= cfg.switch_hold_distance or \
            abs(wrap_angle(box.yaw - ref.yaw)) >= cfg.switch_hold_yaw
        if moved:
            self._switched_at = None
            return False
        e = np.array(box.to_local(target.x, target.y))
        return float(np.linalg.norm(e)) < 1e-6 or face_alignment_angle(e, self.mode.face) < math.radians(100.0)

    def _progress(self, obs: Observation, box: Pose2) -> bool:
        """False when the box has not got 2 cm / 2 deg closer to the final target for ``stall_time``."""
        final = self.path[-1]
        score = box.distance_to(final) + 0.3 * abs(wrap_angle(final.yaw - box.yaw))
        if self._best_time is None or score < self._best - 0.02:
            self._best, self._best_time = min(score, self._best), obs.time
            return True
        return obs.time - self._best_time <= self.task.config.stall_time

    def tick(self, obs: Observation) -> PhaseTick:
        task, cfg = self.task, self.task.config
        box = task.box_pose(obs)
        if not self._densified:
            self._densified = True
            if len(self.path) > 1:
                self.path = densify_object_path([box, *self.path], cfg.path_step)[1:]
        if self._segment_start is None:
            self._segment_start = box
        if self.switch is not None:
            out = self.switch.tick(obs)
            if out.status == FAILURE:
                return out
            if out.status == SUCCESS:
                task.note(obs, out.reason)
                self.mode = self.switch.mode        # a fallback mode when the chosen one was unreachable
                for m in self.switch.unreachable:
                    if m.face != self.mode.face:
                        self._unreachable[m.face] = box
                self.switch = None
                self._switched_at = box
                self._best_time = obs.time          # the switch itself is not a stall
            return PhaseTick(out.command)
        final = self.path[-1]
        final_dec = select_mode(box, task.box_size, final, self.mode.face, self._segment_params(), self.mode.anchor)
        if self.planned:
            deviation = path_deviation(box, [self._segment_start or box, *self.path])
            if deviation > cfg.max_path_deviation:
                return PhaseTick(stow_command(), FAILURE,
                                 f"box left the planned push path ({deviation:.2f} m off, segment "
                                 f"{self.segment + 1}/{len(self.segments)} on the {self.mode.face} face)")
        if self.planned and not self.last_segment:
            if final_dec.reached or self._passed_segment_end(box):
                return self._next_segment(obs, box, "reached")
            if not self._progress(obs, box):
                return self._next_segment(obs, box, f"stalled {final_dec.distance:.2f} m from its end")
        if final_dec.reached:
            return PhaseTick(stow_command(), SUCCESS,
                             f"object at target ({final_dec.distance:.3f} m, {math.degrees(final_dec.yaw_error):+.1f} deg)")
        if self.planned and self._passed_segment_end(box):
            if final_dec.distance <= cfg.accept_position_tolerance and \
                    abs(final_dec.yaw_error) <= cfg.accept_yaw_tolerance:
                return PhaseTick(stow_command(), SUCCESS,
                                 f"object past its target, within the planner's tolerance ({final_dec.distance:.3f} m, "
                                 f"{math.degrees(final_dec.yaw_error):+.1f} deg)")
            task.note(obs, f"object past its target ({final_dec.distance:.2f} m, "
                           f"{math.degrees(final_dec.yaw_error):+.0f} deg off): online face selection from here")
            self._go_online()
            final_dec = select_mode(box, task.box_size, final, self.mode.face, self.params, self.mode.anchor)
        if not self._progress(obs, box):
            return PhaseTick(stow_command(), FAILURE,
                             f"push stalled: object {final_dec.distance:.2f} m / "
                             f"{math.degrees(final_dec.yaw_error):+.0f} deg from its target")
        target = self.target(box)
        # intermediate path poses: Eq. 14 stage 1 (d_s = 0) steers the pushing direction onto the pursuit
        # point. On a planned segment, once the box heading is more than ``segment_yaw_tolerance`` off the
        # planned heading where the box is now (not the pursuit point's, which on a tight turn lies far
        # ahead), stage 2 (d_s = inf) turns it back onto the plan's heading profile: stage 1 alone circles
        # round a pursuit point beside a tight planned turn
        ref, d_s = target, 0.0
        if self.planned and target is not final:
            local_yaw = self._local_heading(box)
            if abs(wrap_angle(local_yaw - box.yaw)) > cfg.segment_yaw_tolerance:
                ref, d_s = Pose2(target.x, target.y, local_yaw), math.inf
        dec = final_dec if target is final else select_mode(box, task.box_size, ref, self.mode.face,
                                                             replace(self.params, d_s=d_s), self.mode.anchor)
        new_mode = _restrict(task, dec.mode)
        change = mode_changed(replace(dec, mode=new_mode, face=new_mode.face), self.mode)
        if change == "switch" and self._holding(box, target):
            change = "none"
            new_mode = self.mode
        if change == "switch" and self._face_unreachable(new_mode.face, box):
            # that face had no room for the robot just now: keep the current face (best anchor on it)
            # instead of driving round the box again and again
            keep_params = self._segment_params() if target is final else replace(self.params, d_s=d_s)
            keep = select_mode(box, task.box_size, ref, self.mode.face, forced_face_params(keep_params),
                               self.mode.anchor)
            new_mode = _restrict(task, keep.mode)
            change = mode_changed(replace(keep, mode=new_mode, face=new_mode.face), self.mode)
        if change == "switch":
            if task.switches >= cfg.max_switches:
                return PhaseTick(stow_command(), FAILURE, f"more than {cfg.max_switches} contact switches")
            task.switches += 1
            task.note(obs, f"switch {self.mode} -> {new_mode} (target {dec.distance:.2f} m away)")
            alternatives = switch_alternatives(task, box, target, new_mode, self.mode.face, other_faces=True)
            self.mode = new_mode
            self.sliding = False
            self.switch = SwitchPhase(task, new_mode, self.tracker, alternatives)
            return self.switch.tick(obs)
        if change == "slide":
            self.mode = new_mode
            self.sliding, self._slide_start = True, obs.time
        if self.sliding and (pusher_lateral_error(task, obs, box, self.mode) < cfg.slide_tolerance
                             or obs.time - self._slide_start > cfg.slide_timeout):
            self.sliding = False
        if self.sliding:
            return PhaseTick(self.tracker.command(obs, box, self.mode, -0.005, 0.0))
        remaining = final_dec.distance + 0.3 * abs(final_dec.yaw_error)
        speed = max(cfg.min_push_speed, min(cfg.push_speed, cfg.slow_gain * remaining))
        return PhaseTick(self.tracker.command(obs, box, self.mode, cfg.press_depth, speed))


class RetreatPhase(BackOffPhase):
    """Back away ``distance`` m from the pushed object with the arm stowed."""

    def __init__(self, task: PushTask, distance: float = 0.4, timeout: float = 8.0) -> None:
        super().__init__(task, distance=distance, timeout=timeout)


# --------------------------------------------------------------------------------------------------
# the whole manoeuvre, for benchmarks and scripts
# --------------------------------------------------------------------------------------------------

class PushExecutor:
    """Approach -> contact -> push (with switching) for one box along an object path, tick by tick
    (``modes``: the planner's mode per path pose, see :class:`PushPhase`)."""

    def __init__(self, task: PushTask, path: list[Pose2], first: ContactMode | None = None,
                 approach: bool = True, modes: Sequence[ContactMode] | None = None) -> None:
        self.task = task
        self.path = list(path)
        self.modes = list(modes or [])       # planned mode per path pose: push by the plan's face segments
        if first is None and self.modes:
            first = _restrict(task, self.modes[0])
        self.first = first
        self.tracker = PusherTracker(task)
        self.stage = "approach" if approach else "contact"
        self.phase: ApproachPhase | ContactPhase | PushPhase | None = None
        self.mode: ContactMode | None = first
        self.status = RUNNING
        self.reason = ""

    def tick(self, obs: Observation) -> Command:
        if self.status != RUNNING:
            return stow_command()
        task = self.task
        if self.phase is None:
            if self.mode is None:
                box = task.box_pose(obs)
                probe = PushPhase(task, self.path, ContactMode("back", "C"))
                self.mode = first_mode(task, box, probe.target(box), self.path[-1])
            self.phase = self._make(self.stage)
        out = self.phase.tick(obs)
        if out.status == FAILURE:
            self.status, self.reason = FAILURE, f"{self.stage}: {out.reason}"
            return stow_command()
        if out.status == SUCCESS:
            task.note(obs, f"{self.stage}: {out.reason}")
            if self.stage == "push":
                self.status, self.reason = SUCCESS, out.reason
                return stow_command()
            self.stage = "contact" if self.stage == "approach" else "push"
            self.phase = self._make(self.stage)
        return out.command

    def _make(self, stage: str):
        assert self.mode is not None
        if stage == "approach":
            return ApproachPhase(self.task, self.mode)
        if stage == "contact":
            return ContactPhase(self.task, self.mode, self.tracker)
        return PushPhase(self.task, self.path, self.mode, self.tracker, self.modes)

    def cancel(self) -> None:
        cancel = getattr(self.phase, "cancel", None)
        if callable(cancel):
            cancel()
