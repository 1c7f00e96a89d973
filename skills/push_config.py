"""Tunables of the pushing skills, in one frozen dataclass (SI units, radians).

The values shared with the relocation planner are not copies: the stand-off behind a contact pose and the
tolerance within which a box pushed past its target is accepted are the planner's own
(:class:`namo_bt.planning.push_search.PushSearchParams` ``standoff``, ``pos_tol``, ``yaw_tol``), so a push
is executed against the same numbers it was planned with.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from namo_bt.skills.drive import FollowParams, NavigateParams

from namo_bt.contact import ModeSelectionParams
from namo_bt.planning.push_search import PushSearchParams
from namo_bt.pushers import PUSHERS

#: The planner's push parameters: the source of the shared stand-off and acceptance tolerances.
PLANNER_PUSH = PushSearchParams()


@dataclass(frozen=True)
class PushConfig:
    """Tunables of the pushing skills (SI units, radians)."""

    contact: str = "lcr"                   # the pusher: lcr | center | body (namo_bt.pushers.PUSHERS)
    # -- pushing ----------------------------------------------------------------------------------------
    push_speed: float = 0.35               # nominal pad speed along the face normal while pushing
    min_push_speed: float = 0.05
    slow_gain: float = 0.5                 # 1/s: push speed = slow_gain * remaining distance (capped)
    yaw_weight: float = 0.3                # m/rad: heading error counted as distance (progress, slow down)
    press_depth: float = 0.03              # pad commanded this far into the face while pushing
    slide_depth: float = -0.005            # pad held this far in front of the face while sliding along it
    position_tolerance: float = 0.05       # final object pose tolerance
    yaw_tolerance: float = math.radians(5.0)
    waypoint_tolerance: float = 0.15       # intermediate object poses count as passed within this
    line_lookahead: float = 0.6            # pursuit distance along the final approach line (0: aim at the pose)
    path_step: float = 0.10                # multi-pose object paths are interpolated at this spacing
    lookahead: float = 0.7                 # next target: first path pose at least this far from the box
    stall_time: float = 5.0                # s without the box getting closer to its target -> failure
    stall_progress: float = 0.02           # ... closer by at least this (m, heading counted by yaw_weight)
    # -- planned face segments --------------------------------------------------------------------------
    # a planned face segment's end counts as reached within these (or once the box has passed it); tight in
    # position: the error along this segment is lateral to the next one, where pushing cannot remove it
    segment_position_tolerance: float = 0.03
    segment_yaw_tolerance: float = math.radians(12.0)
    segment_end_leg: float = 0.2           # the segment's last leg (for "box passed its end") is this long
    segment_min_leg: float = 0.05          # ... and a shorter one cannot tell (never "passed")
    # a box pushed past the final target (pushing on only moves it away) is accepted within the planner's
    # own goal tolerance; otherwise the push goes on with online faces
    accept_position_tolerance: float = PLANNER_PUSH.pos_tol
    accept_yaw_tolerance: float = PLANNER_PUSH.yaw_tol
    # a box this far from its planned push path has left the plan (the planner's checks of room for the
    # robot no longer hold there): the push fails so that the tree replans from the observed world
    max_path_deviation: float = 0.30
    # a box pushed this near (m) to a box that stays put (one it started farther from) stops the push, so the
    # tree replans before it is shoved; the planner keeps push paths 3 cm clear (skills/bystanders.py)
    bystander_guard: float = 0.02
    # -- online face selection --------------------------------------------------------------------------
    switch_hold_distance: float = 0.20     # after a switch keep the face until the box moved this far ...
    switch_hold_yaw: float = math.radians(20.0)  # ... or turned this much
    switch_hold_angle: float = math.radians(100.0)  # ... unless the target lies this far off its normal
    unreachable_forget_distance: float = 0.15   # a face without room is retried once the box moved this far
    unreachable_forget_yaw: float = math.radians(15.0)  # ... or turned this much
    first_face_margin: float = math.radians(15.0)  # faces this close in Eq. 12 alignment count as a tie
    max_switches: int = 8
    slide_tolerance: float = 0.03          # lateral pad error below which a within-face slide is done
    slide_timeout: float = 1.0             # s: a slide that has not converged by then ends (pushing resumes)
    # stage switch of Eq. 14 at 0.35 m instead of 0.5 m: measured on the Table II benchmark, the far-stage
    # direction alignment then has room to take out the drift of large heading corrections
    mode_params: ModeSelectionParams = ModeSelectionParams(d_s=0.35)
    # -- making contact ---------------------------------------------------------------------------------
    contact_speed: float = 0.25            # pad speed toward the face while making contact
    contact_timeout: float = 6.0
    contact_start_depth: float = -0.4      # the contact reference starts no further in front of the face
    contact_depth: float = -0.012          # contact: pusher surface at least this deep (negative: in front)
    contact_lateral: float = 0.06          # ... at most this far from the anchor along the face
    contact_box_moved: float = 0.01        # ... and touching reported, or the box moved this far
    contact_align_lateral: float = 0.04    # farther off the anchor than this, the pad waits in front ...
    contact_align_depth: float = -0.03     # ... this far in front of the face
    # -- approach, disengaging, repositioning -----------------------------------------------------------
    ready_distance: float = 0.35           # unfold the arm this close to the pre-contact pose
    standoff: float = PLANNER_PUSH.standoff  # base distance behind the contact pose before contact
    #: stand-off variants tried in turn (added to ``standoff``): further back first (more room to turn
    #: in), then closer (a wall or another box right behind the nominal pre-contact pose)
    standoff_steps: tuple[float, ...] = (0.0, 0.15, 0.30, -0.15)
    #: how far the robot may reverse first when it starts in contact (e.g. after a failed push)
    start_backoff_steps: tuple[float, ...] = (0.2, 0.35, 0.5)
    reverse_leg_step: float = 0.10          # ... that straight reverse leg is followed as poses this far apart
    reverse_leg_yaw_step: float = math.radians(5.0)
    backoff: float = 0.30                  # clearance (base footprint to box) reached when disengaging
    backoff_speed: float = 0.25
    backoff_timeout: float = 6.0
    retreat_timeout: float = 8.0
    # repositioning keeps this margin (then the fallback): with exact geometry a path may run right at
    # its margin, and tracking errors of a few cm must not touch the box
    nav_margin: float = 0.10
    nav_margin_fallback: float = 0.05
    plan_time_limit: float = 2.0
    planner: str = "hybrid-astar"
    async_planning: bool = True
    #: the Hybrid A* passes of the skills' navigation (repositioning, Navigate): the configuration's
    #: ``search`` namespace (namo_bt.config); empty: the planner's defaults
    search: tuple[Any, ...] = ()
    #: the base's path follower (approach, repositioning, Navigate; tolerances are each caller's) and the
    #: Navigate leaf's own settings: the configuration's ``path_following`` and ``navigate`` namespaces
    follow: FollowParams = FollowParams()
    navigate: NavigateParams = NavigateParams()
    # -- control ----------------------------------------------------------------------------------------
    control_dt: float = 0.02               # s per tick (the link's control period)
    lag_gain: float = 2.0                  # 1/s: integral gain on the pusher's lag behind its reference
    max_lag_offset: float = 0.08

    def __post_init__(self) -> None:
        if self.contact not in PUSHERS:
            raise ValueError(f"unknown contact kind {self.contact!r} (expected one of {', '.join(PUSHERS)})")

    def progress_score(self, distance: float, yaw_error: float) -> float:
        """Distance to a target with the heading error counted by ``yaw_weight``."""
        return distance + self.yaw_weight * abs(yaw_error)
