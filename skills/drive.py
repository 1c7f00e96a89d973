"""Path following for the tracked base: pure pursuit with in-place turns, reverse segments and a final
in-place rotation to the goal heading.

A :class:`PathFollower` turns a dense pose path (e.g. from :func:`namo_bt.planning.navigation.plan_path`,
whose Hybrid A* paths drive forward, backward and turn in place) into track speeds one control period at
a time. It never blocks: :meth:`PathFollower.command` is a pure function of the measured base pose and the
follower's progress index, so skills call it once per tick.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from namo_bt.control.kinematics import tracks_from_twist
from namo_bt.geometry import Pose2, wrap_angle
from namo_bt.robot_model import ROBOT, RobotGeometry


@dataclass(frozen=True)
class FollowParams:
    """Tunables of :class:`PathFollower` (SI units)."""

    lookahead: float = 0.30          # pure-pursuit look-ahead distance
    max_speed: float = 0.50          # forward speed cap
    max_turn_rate: float = 2.0       # yaw rate cap (rad/s)
    turn_in_place: float = 0.6       # |heading error| (rad) above which the base turns on the spot
    heading_gain: float = 2.5        # 1/s, in-place turning gain
    slow_radius: float = 0.3         # slow down within this distance of the end
    position_tolerance: float = 0.05
    yaw_tolerance: float = math.radians(5.0)
    stall_time: float = 4.0          # s without progress -> failure


@dataclass(frozen=True)
class NavigateParams:
    """Tunables of the ``Navigate`` leaf's own planning and progress watch (SI units)."""

    plan_margin: float = 0.05        # safety margin of its path from the observed pose (then none)
    plan_time_limit: float = 2.0     # wall-clock safety net of that query (effort budgets decide)
    progress_distance: float = 0.05  # FAILURE when the remaining path has not shrunk by this ...
    progress_time: float = 30.0      # ... within this much sim time (moving but getting nowhere)


#: A pivot (see PathFollower.pivots) counts as reached within this distance (m).
PIVOT_REACHED = 0.05


@dataclass
class FollowStep:
    """One follower output: track speeds, and whether the path end is reached."""

    left: float
    right: float
    done: bool
    distance_to_end: float


class PathFollower:
    """Follows ``path`` (world poses, last = goal) with the tracked base of the robot ``geometry`` (the
    scene's, ``Scene.robot.geometry``: its track width and speed limit turn twists into track speeds)."""

    def __init__(self, path: list[Pose2], params: FollowParams | None = None,
                 geometry: RobotGeometry = ROBOT) -> None:
        if not path:
            raise ValueError("PathFollower needs at least one pose")
        self.path = _drop_in_place_turns(list(path))
        self.params = params or FollowParams()
        #: poses the base must reach before looking past them (turns on the spot, changes of direction)
        self.pivots = _pivots(self.path, self.params.turn_in_place)
        self.geometry = geometry
        self.index = 0
        self._stall_ref: Pose2 | None = None
        self._last_progress_time: float | None = None

    @property
    def goal(self) -> Pose2:
        return self.path[-1]

    def _remaining(self, i: int, base: Pose2) -> float:
        rest = sum(a.distance_to(b) for a, b in zip(self.path[i:-1], self.path[i + 1:], strict=True))
        return base.distance_to(self.path[i]) + rest

    def _advance(self, base: Pose2) -> None:
        """Move the progress index to the nearest path pose within a short window ahead."""
        end = min(len(self.path), self.index + 12)
        best, best_d = self.index, math.inf
        for i in range(self.index, end):
            d = base.distance_to(self.path[i])
            if d <= best_d + 1e-9:
                best, best_d = i, d
        self.index = best

    def _segment_reversed(self, i: int) -> bool:
        """True when the path around pose ``i`` is driven backwards (motion opposite to the pose heading)."""
        for j in range(i, len(self.path) - 1):
            a, b = self.path[j], self.path[j + 1]
            dx, dy = b.x - a.x, b.y - a.y
            if math.hypot(dx, dy) > 1e-3:
                return dx * math.cos(a.yaw) + dy * math.sin(a.yaw) < 0.0
        return False

    def _lookahead_target(self, base: Pose2) -> Pose2:
        """First pose at least ``lookahead`` away, never past the next pivot the base has not reached: a
        look-ahead across a turn on the spot cuts the corner, and a base that must back away from a wall
        before it turns would turn against the wall instead (and wobble there)."""
        stop = len(self.path) - 1
        for k in self.pivots:
            if k > self.index or (k == self.index and base.distance_to(self.path[k]) > PIVOT_REACHED):
                stop = k
                break
        for j in range(self.index, stop + 1):
            if base.distance_to(self.path[j]) >= self.params.lookahead:
                return self.path[j]
        return self.path[stop]

    def stalled(self, now: float, base: Pose2) -> bool:
        """True when the base has moved less than 2 cm and turned less than 3 deg for ``stall_time`` s."""
        ref = self._stall_ref
        if ref is None or base.distance_to(ref) > 0.02 or abs(wrap_angle(base.yaw - ref.yaw)) > math.radians(3.0):
            self._stall_ref, self._last_progress_time = base, now
            return False
        since = self._last_progress_time if self._last_progress_time is not None else now
        return now - since > self.params.stall_time

    def _tracks(self, v: float, w: float) -> tuple[float, float]:
        """Track speeds (left, right) of the twist (v, w) for this robot."""
        return tracks_from_twist(v, w, self.geometry.track_width, self.geometry.max_track_speed)

    def command(self, base: Pose2) -> FollowStep:
        """Track speeds for this control period."""
        p = self.params
        self._advance(base)
        goal = self.path[-1]
        dist_end = base.distance_to(goal)
        remaining = self._remaining(self.index, base)
        if dist_end <= p.position_tolerance and (self.index >= len(self.path) - 3 or remaining < 0.15):
            err = wrap_angle(goal.yaw - base.yaw)
            if abs(err) <= p.yaw_tolerance:
                return FollowStep(0.0, 0.0, True, dist_end)
            w = max(-p.max_turn_rate, min(p.max_turn_rate, p.heading_gain * err))
            w = math.copysign(max(abs(w), 0.15), w)
            left, right = self._tracks(0.0, w)
            return FollowStep(left, right, False, dist_end)
        target = self._lookahead_target(base)
        reverse = self._segment_reversed(self.index)
        heading = base.yaw + (math.pi if reverse else 0.0)
        ang = wrap_angle(math.atan2(target.y - base.y, target.x - base.x) - heading)
        if abs(ang) > p.turn_in_place:
            w = max(-p.max_turn_rate, min(p.max_turn_rate, p.heading_gain * ang))
            left, right = self._tracks(0.0, w)
            return FollowStep(left, right, False, dist_end)
        speed = min(p.max_speed, p.max_speed * max(0.25, remaining / p.slow_radius))
        speed *= max(0.3, math.cos(ang))
        lookahead = max(0.05, base.distance_to(target))
        w = 2.0 * speed * math.sin(ang) / lookahead
        w = max(-p.max_turn_rate, min(p.max_turn_rate, w))
        v = -speed if reverse else speed
        left, right = self._tracks(v, w)
        return FollowStep(left, right, False, dist_end)


def _pivots(path: list[Pose2], turn: float) -> list[int]:
    """Indices of the poses where the path turns on the spot by at least ``turn`` (rad) or changes
    between driving forwards and backwards."""
    out = []
    for i in range(1, len(path) - 1):
        a, b, c = path[i - 1], path[i], path[i + 1]
        before = math.atan2(b.y - a.y, b.x - a.x)
        after = math.atan2(c.y - b.y, c.x - b.x)
        reverses = math.cos(before - a.yaw) * math.cos(after - b.yaw) < 0.0
        if abs(wrap_angle(b.yaw - a.yaw)) >= turn or reverses:
            out.append(i)
    return out


def _drop_in_place_turns(path: list[Pose2]) -> list[Pose2]:
    """The path without the in-place rotation poses (same position as their predecessor), keeping the
    heading of the last pose: the follower turns on the spot by itself when the heading error is large."""
    out = [path[0]]
    for pose in path[1:]:
        if pose.distance_to(out[-1]) < 1e-3:
            out[-1] = Pose2(out[-1].x, out[-1].y, pose.yaw)
        else:
            out.append(pose)
    return out
