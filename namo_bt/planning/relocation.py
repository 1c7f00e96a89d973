"""Manipulation-feasible obstacle relocation (paper Sec. III-B-2, Eq. 6-9).

For a key blocker, candidate targets come from :mod:`namo_bt.planning.placements` (a lattice over all the
space the box can reach, in levels of geodesic distance, near first, several yaws) and are evaluated
best-first by their lower bound on J_man until no candidate can beat the best one found. Each candidate
goes through, cheapest check first:

1. placement: inside the bounds, clear of fixed obstacles and other movables, outside the protected route
   corridor (``protect``);
2. object push path (Eq. 7) by :mod:`namo_bt.planning.push_search`, whose transitions already require the
   robot base pose of every mode to be collision-free (first line of Eq. 9);
3. Phi_nav (Eq. 8): from the robot pose after the push to ``next_goal`` in the updated world;
4. Phi_man contact switches (second line of Eq. 9): navigation from the robot's approach pose to the first
   pre-contact pose, and at every mode change around the box (box at that pose) — a navigation query.

Modes and robot base poses are those of the pusher that will execute the push
(``RelocationParams.push.pusher``, :class:`namo_bt.pushers.Pusher`): a centre-only pusher gets only its four
modes, and, since it cannot turn the box, only candidates with the box's current heading.

Feasible candidates are ranked by J_man = alpha L_o + beta N_sw + gamma L_r (Eq. 9), L_r = approach +
repositioning path length. Every rejected candidate is recorded with the obstacles responsible so the
dependency expansion (Eq. 10) can reason about it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
import shapely
from shapely.geometry import Polygon

from namo_bt.contact import ContactMode, inward_normal, select_face
from namo_bt.geometry import Pose2, footprint_polygon, wrap_angle
from namo_bt.planning.blockers import in_corridor, sweep_corridor
from namo_bt.planning.box_raster import ObstacleRaster, path_length
from namo_bt.planning.cancel import CancelChecker, check_cancel
from namo_bt.planning.exact import rectangle_corners, touch_for
from namo_bt.planning.grid import OccupancyGrid
from namo_bt.planning.placements import CandidateGenerator
from namo_bt.planning.push_search import (
    PushPlan,
    PushSearch,
    PushSearchFailure,
    PushSearchParams,
    compose_many,
)
from namo_bt.planning.relocation_memo import recall, relocation_key, remember
from namo_bt.planning.retrace import forward_trajectory, way_back
from namo_bt.planning.slide_clearance import slide_clearance
from namo_bt.planning.ties import COST_TIE, rank_with_ties
from namo_bt.planning.wall_slide import WallHold
from namo_bt.planning.world_nav import NavContext
from namo_bt.pushers import Pusher, pusher_capability
from namo_bt.scene import OVERLAP_TOLERANCE, Scene

#: (m, rad) tolerances, tighter and tighter, that a push is searched for again when one that ended merely
#: within the push search's own tolerance left the route closed: near a wall, the few centimetres between
#: the target and where the push stopped can be all the room the route has (a goal box left 7 cm from its
#: target still covers the goal). Halving each time: a tight end needs more expansions, within the budget.
ON_TARGET_TOLERANCES = ((0.04, math.radians(4.0)), (0.02, math.radians(2.0)))

REJECTION_KINDS = ("out_of_bounds", "placement_occupied", "in_route_corridor", "push_path_blocked",
                   "approach_blocked", "switch_unreachable", "no_downstream_path", "over_cost_bound")


@dataclass(frozen=True)
class RelocationParams:
    candidate_spacing: float = 0.25                 # lattice spacing of candidate positions (m)
    level_limits: tuple[float, ...] = (2.0, 5.0, 12.0, 40.0)   # geodesic distance of each level (m)
    yaw_offsets_deg: tuple[float, ...] = (0.0, 25.0, -25.0)
    max_evaluations: int = 12                       # push searches + verifications per relocation
    max_verified: int = 4                           # feasible candidates collected before ranking
    failure_radius: float = 0.3                     # skip candidates this near (m) a failed one of its yaw
    recorded_rejections: int = 300                  # nearest unplaceable candidates recorded (for Eq. 10)
    placement_clearance: float = 0.05               # clearance around a placed box (m)
    push: PushSearchParams = field(default_factory=PushSearchParams)
    nav_time_limit: float = 30.0                    # safety net per sub-query (effort budgets decide)
    switch_retries: int = 1                         # lazy re-searches after an unreachable contact switch
    switch_expansions: int = 400                    # effort bound of a contact-switch navigation query
    wall_push_margin: float = 0.03                  # robot margin pushing a box pressed against a wall, when no push keeps the safety margin (m)

    @property
    def pusher(self) -> Pusher:
        """The pusher the relocations are planned for (``push.pusher``)."""
        return self.push.pusher

    def for_pusher(self, kind: str | Pusher | None) -> RelocationParams:
        """These parameters planning for ``kind`` (a name or capability; None keeps the current one)."""
        if kind is None:
            return self
        return replace(self, push=replace(self.push, pusher=pusher_capability(kind)))


@dataclass(frozen=True)
class RejectedCandidate:
    """Why one candidate target failed, and which obstacles are responsible (for Eq. 10)."""

    target: Pose2
    kind: str
    culprits: tuple[str, ...] = ()
    detail: str = ""


@dataclass
class Relocation:
    """A verified relocation of one box: push path, modes, costs, and the robot's part in it."""

    obstacle: str
    start: Pose2
    target: Pose2
    push_path: list[Pose2]                  # object poses q_0 .. q_K
    modes: list[ContactMode]                # one per push step (len(push_path) - 1)
    switches: int
    L_o: float
    L_r: float
    J_man: float
    approach_pose: Pose2                    # pre-contact pose the robot drives to first
    robot_after: Pose2                      # robot pose after the last push (retreated): q_r^+
    contact_poses: list[Pose2] = field(default_factory=list)       # base pose at the start of each segment
    segments: list[tuple[int, int, ContactMode]] = field(default_factory=list)  # (first step, end step, mode)
    approach_path: list[Pose2] = field(default_factory=list)
    reposition_paths: list[list[Pose2]] = field(default_factory=list)
    downstream_path: list[Pose2] = field(default_factory=list)

    def to_json(self) -> dict:
        return {
            "obstacle": self.obstacle,
            "from": self.start.as_deg_list(),
            "target": self.target.as_deg_list(),
            "push_path": [p.as_deg_list() for p in self.push_path],
            "modes": [m.as_list() for m in self.modes],
            "switches": self.switches,
            "L_o": round(self.L_o, 4),
            "L_r": round(self.L_r, 4),
            "J_man": round(self.J_man, 4),
        }


@dataclass
class RelocationResult:
    relocation: Relocation | None
    rejected: list[RejectedCandidate] = field(default_factory=list)
    candidates_tried: int = 0
    alternatives: list[Relocation] = field(default_factory=list)   # all verified ones, cheapest first
    bounded: bool = False            # the search stopped on the caller's cost bound
    corridor_relaxed: bool = False   # no target outside the route corridor: Phi_nav alone decided
    #: the robot's margin during the push when it is below the scene's (a box slid along its wall)
    push_margin: float | None = None
    #: the box's faces the robot can reach from where it stands, as compass directions of their normals
    reachable_faces: tuple[str, ...] = ()
    #: the least J_man lower bound among the placeable targets the route corridor hid (inf: none)
    corridor_hidden_bound: float = math.inf

    @property
    def ok(self) -> bool:
        return self.relocation is not None

    def useful(self, cost_bound: float) -> bool:
        """Whether a verified relocation costs less than ``cost_bound`` (the others cannot win)."""
        return self.relocation is not None and self.relocation.J_man < cost_bound


# ======================================================================================================

def segments_of(modes: Sequence[ContactMode]) -> list[tuple[int, int, ContactMode]]:
    """Maximal runs of equal modes: (first step index, end step index (exclusive), mode)."""
    segs: list[tuple[int, int, ContactMode]] = []
    for i, m in enumerate(modes):
        if segs and segs[-1][2] == m:
            segs[-1] = (segs[-1][0], i + 1, m)
        else:
            segs.append((i, i + 1, m))
    return segs


@dataclass(frozen=True)
class _Bystanders:
    """The boxes a relocation leaves where they are, as arrays: ids, polygons, bounds (B, 4), the clearance
    the pushed box keeps from each (B,) and the least gap that keeps it (B,: a clearance is kept as a
    footprint keeps its margin, see :func:`~namo_bt.planning.exact.touch_for`)."""

    ids: list[str]
    polygons: np.ndarray
    bounds: np.ndarray
    keep: np.ndarray
    least: np.ndarray

    @classmethod
    def of(cls, boxes: Sequence[tuple[str, Polygon, tuple[float, ...]]], keep: Sequence[float]) -> _Bystanders:
        return cls([oid for oid, _, _ in boxes], np.array([p for _, p, _ in boxes], dtype=object),
                   np.array([b for _, _, b in boxes], dtype=float).reshape(-1, 4), np.array(keep, dtype=float),
                   np.array([k - touch_for(k) for k in keep], dtype=float))

    def near(self, lo: np.ndarray, hi: np.ndarray, pad: float | None = None) -> np.ndarray:
        """(N, B) bool: boxes whose bounds come within their clearance (or ``pad``) of the bounds (lo, hi),
        each (N, 2)."""
        b, k = self.bounds, (self.keep if pad is None else pad)
        return ~((b[None, :, 0] >= hi[:, None, 0] + k) | (b[None, :, 2] <= lo[:, None, 0] - k)
                 | (b[None, :, 1] >= hi[:, None, 1] + k) | (b[None, :, 3] <= lo[:, None, 1] - k))


class _Planner:
    """State shared by the candidate evaluations of one plan_relocation call."""

    def __init__(self, world: Scene, obstacle_id: str, robot_pose: Pose2, next_goal: Pose2,
                 protect: Polygon | None, ignore: Sequence[str], params: RelocationParams, nav: NavContext,
                 push_margin: float | None = None, wall_slide: bool = False):
        params = params.for_pusher(params.pusher.on(world.robot.geometry))   # the scene's robot pushes
        self.world = world
        self.oid = obstacle_id
        self.box = world.movable_by_id(obstacle_id)
        self.robot_pose = robot_pose
        self.next_goal = next_goal
        self.protect = protect
        self.ignore = tuple(i for i in ignore if i != obstacle_id)
        self.params = params
        self.nav = nav
        self.others = [m for m in world.movable if m.id != obstacle_id]
        self.pusher = params.pusher
        # polygons are rebuilt on every access of ``.polygon``: keep them (with their bounds for a cheap
        # pre-test) for the thousands of overlap tests of one relocation
        self._other_polys = [(m.id, m.polygon) for m in self.others]
        self._fixed_polys = [(f.id, f.polygon) for f in world.fixed]
        self._other_boxes = [(oid, p, p.bounds) for oid, p in self._other_polys]
        self._fixed_boxes = [(oid, p, p.bounds) for oid, p in self._fixed_polys]
        self.bounds_poly = world.bounds_polygon
        polys = [p for _, p in self._fixed_polys] + [p for _, p in self._other_polys]
        raster = ObstacleRaster(world.bounds, polys, resolution=0.05, cancel=nav.cancel)
        check_cancel(nav.cancel, "relocation")      # each of these maps takes tens of ms on a large world
        pl = world.planner
        exact_grid = OccupancyGrid.from_polygons(world.bounds, polys, resolution=0.05, cancel=nav.cancel)
        # its two distance transforms now, a poll after each, not inside the search's first exact check
        exact_grid.prepare_distances(nav.cancel)
        self.exact = exact_grid.exact
        # a box that stands closer to something than the search's clearance (pressed against a wall) may
        # still slide along it: the least clearance it must keep is never more than it has
        self.clearance0 = self.current_clearance(polys)
        check_cancel(nav.cancel, "relocation")
        clearance = min(params.push.exact_box_clearance, self.clearance0)
        #: a box may end as near the obstacles as it starts (slid along the wall it stands against)
        self.placement_clearance = min(params.placement_clearance, self.clearance0)
        #: the robot's margin in the push search (the scene's, or the wall-push fallback's)
        self.push_margin = pl.safety_margin if push_margin is None else min(push_margin, pl.safety_margin)
        self.search = PushSearch(self.box.size, raster, world.robot.footprint, self.push_margin,
                                 pl.alpha, pl.beta, pl.gamma, replace(params.push, exact_box_clearance=clearance),
                                 exact=exact_grid, cancel=nav.cancel)
        self.search.set_cancel(nav.cancel)
        self.search.box_filter = self._keeps_bystander_clearance
        if wall_slide:       # off-centre pushes that a wall beside the box holds slide it along the wall
            self.search.wall_hold = WallHold([p for _, p in self._fixed_polys], world.bounds)
        check_cancel(nav.cancel, "relocation")
        full = ObstacleRaster(world.bounds, polys + [self.box.polygon], resolution=0.05, cancel=nav.cancel)
        check_cancel(nav.cancel, "relocation")
        check_cancel(nav.cancel, "relocation")      # a distance transform, labelling and dilations of the map
        self.approachable = self.search.approachable_modes(full.occ, robot_pose, self.box.pose)
        self._separation: tuple[str, ...] | None = None
        self._bystanders: _Bystanders | None = None
        #: relocations whose J_man reaches this cannot make the hypothesis beat the best plan in hand
        self.cost_bound = math.inf

    def current_clearance(self, polys: Sequence[Polygon]) -> float:
        """The clearance (m) the box keeps now and may keep when it slides along what it stands against
        (:func:`~namo_bt.planning.slide_clearance.slide_clearance`); 0 when touching."""
        return slide_clearance(self.box.pose, self.box.size[:2], polys, self.world.bounds,
                               self.params.placement_clearance, self.nav.cancel)

    def separation_culprits(self) -> tuple[str, ...]:
        """Movables that cut the robot off from the box's usable faces: each one whose removal alone
        reconnects them (else all of them if removing every movable does; else the nearby fixed ones)."""
        if self._separation is not None:
            return self._separation
        fixed_polys = [f.polygon for f in self.world.fixed]
        q0 = self.box.pose.as_tuple()
        tab = self.search.table
        usable = self.search.robot_free(compose_many(q0, tab.contact)) & self.search.robot_free(
            compose_many(q0, tab.precontact))

        def reaches(without: set[str]) -> bool:
            polys = fixed_polys + [m.polygon for m in self.others if m.id not in without] + [self.box.polygon]
            occ = ObstacleRaster(self.world.bounds, polys, resolution=0.05, cancel=self.nav.cancel).occ
            return bool((self.search.approachable_modes(occ, self.robot_pose, self.box.pose) & usable).any())

        single = tuple(m.id for m in self.others if reaches({m.id}))
        if single:
            self._separation = single
        elif self.others and reaches({m.id for m in self.others}):
            self._separation = tuple(m.id for m in self.others)
        else:
            self._separation = self.contact_space_culprits()
        return self._separation

    # --- culprit helpers -------------------------------------------------------------------------------
    def movables_hit(self, region: Polygon, skip_self: bool = True) -> tuple[str, ...]:
        if not skip_self:
            return tuple(m.id for m in self.world.movable if m.polygon.intersects(region))
        return _overlapping(self._other_boxes, region)

    def bystander_too_near(self, poly: Polygon) -> tuple[str, float, float] | None:
        """(id, gap, clearance kept) of the first other box that the box at ``poly`` comes nearer than it
        must, or None. Along its whole path the pushed box keeps the push search's box clearance (3 cm) from
        the boxes that stay put, which the exact re-check alone would let it graze (a push executed a
        centimetre off its plan must not shove them), or as much as it has at its start (two boxes side by
        side slide along each other). Its target keeps the placement clearance (check_placement)."""
        by = self._bystander_table()
        x0, y0, x1, y1 = poly.bounds
        idx = np.flatnonzero(by.near(np.array([[x0, y0]]), np.array([[x1, y1]]))[0])
        if len(idx):
            gaps = shapely.distance(poly, by.polygons[idx])
            bad = np.flatnonzero(gaps < by.least[idx])
            if len(bad):
                j, k = int(idx[bad[0]]), int(bad[0])
                return by.ids[j], float(gaps[k]), float(by.keep[j])
        return None

    def _bystander_table(self) -> _Bystanders:
        if self._bystanders is None:
            start, keep = self.box.polygon, self.params.push.box_clearance
            self._bystanders = _Bystanders.of(self._other_boxes, [min(keep, start.distance(p))
                                                                  for _, p, _ in self._other_boxes])
        return self._bystanders

    def _keeps_bystander_clearance(self, poses: np.ndarray) -> np.ndarray:
        """Per box pose (N, 3): True when it keeps its clearance from the boxes that stay put (the test of
        :meth:`bystander_too_near`, vectorised over poses and boxes: the search asks it for thousands of
        poses, and a large room has hundreds of boxes)."""
        poses = np.atleast_2d(np.asarray(poses, dtype=float))
        out = np.ones(len(poses), dtype=bool)
        pose_i, box_j, gaps = self._bystander_gaps(poses)
        out[pose_i[gaps < self._bystander_table().least[box_j]]] = False
        return out

    def _bystander_gaps(self, poses: np.ndarray, pad: float | None = None
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(pose index, bystander index, gap) for each box pose (N, 3) and box that stays put whose bounds
        come within its clearance (or ``pad``) of the pose's: the pairs whose gap can matter."""
        by = self._bystander_table()
        if not len(by.ids) or not len(poses):
            empty = np.zeros(0, dtype=np.int64)
            return empty, empty, np.zeros(0)
        corners = rectangle_corners(poses, self.box.size[0] / 2.0, self.box.size[1] / 2.0)
        pose_i, box_j = np.nonzero(by.near(corners.min(axis=1), corners.max(axis=1), pad))
        gaps = shapely.distance(shapely.polygons(corners[pose_i]), by.polygons[box_j]) if len(pose_i) else np.zeros(0)
        return pose_i, box_j, gaps

    def stops(self, pose: np.ndarray) -> bool:
        """Whether a push blocked with the box at ``pose`` is stopped by a fixed obstacle or the map's edge
        (which it may be pushed up to; not a box that stays put, nor the robot's own contact pose)."""
        poly = self.box.polygon_at(Pose2(*(float(v) for v in pose))).buffer(
            self.search.p.exact_box_clearance + 1e-3, join_style="mitre")
        return bool(self.fixed_hit(poly)) or not self.bounds_poly.contains(poly)

    def may_end(self, poses: np.ndarray) -> np.ndarray:
        """Per box pose (N, 3): True when it keeps the placement clearance plus the push's goal tolerance from
        the boxes that stay put: a push executed to within its tolerance of the target must not shove them."""
        poses = np.atleast_2d(np.asarray(poses, dtype=float))
        out = np.ones(len(poses), dtype=bool)
        keep = self.placement_clearance + self.params.push.pos_tol
        pose_i, _, gaps = self._bystander_gaps(poses, keep)
        out[pose_i[gaps < keep]] = False
        return out

    def fixed_hit(self, region: Polygon) -> tuple[str, ...]:
        return _overlapping(self._fixed_boxes, region)

    def robot_region(self, pose: Pose2, grow: float = 0.0) -> Polygon:
        return footprint_polygon(pose, self.world.robot.footprint, self.world.planner.safety_margin + grow)

    # --- stage 1: placement ----------------------------------------------------------------------------
    def check_placement(self, target: Pose2) -> RejectedCandidate | None:
        poly = self.box.polygon_at(target)
        if not self.bounds_poly.contains(poly):
            return RejectedCandidate(target, "out_of_bounds", (), "box would leave the map")
        # the clearance is kept up to touch_for(clearance), as placements.placeable keeps it
        grown = poly.buffer(self.placement_clearance - touch_for(self.placement_clearance), join_style="mitre")
        fixed = self.fixed_hit(grown)
        mov = self.movables_hit(grown)
        if fixed or mov:
            return RejectedCandidate(target, "placement_occupied", mov + fixed,
                                     f"target overlaps {', '.join(mov + fixed)}")
        if self.protect is not None and in_corridor(poly, self.protect):
            return RejectedCandidate(target, "in_route_corridor", (), "target still blocks the route corridor")
        return None

    # --- stage 2: push path ----------------------------------------------------------------------------
    def push_culprits(self, target: Pose2) -> tuple[str, ...]:
        """Obstacles in the straight-push sweep of the box and the pushing space behind it."""
        start = self.box.pose
        sweep = self.box.polygon_at(start).union(self.box.polygon_at(target)).convex_hull
        face = _face_towards(start, target)
        for q in (start, target):
            pose = self.pusher.contact_pose(q, self.box.size, ContactMode(face, "C"), self.params.push.standoff)
            sweep = sweep.union(self.robot_region(pose))
        return self.movables_hit(sweep) + self.fixed_hit(sweep)

    # --- full evaluation -------------------------------------------------------------------------------
    def evaluate(self, target: Pose2) -> Relocation | RejectedCandidate:
        bad = self.check_placement(target)
        if bad is not None:
            return bad
        if not self.search.admissible_modes(target):
            region = Polygon()
            for m in self.search.table.modes:
                region = region.union(self.robot_region(self.pusher.contact_pose(target, self.box.size, m)))
            return RejectedCandidate(target, "approach_blocked", self.movables_hit(region) + self.fixed_hit(region),
                                     "no contact mode has room for the robot at the target")
        banned: list[tuple[float, float, str]] = []
        out: Relocation | RejectedCandidate | None = None
        for _ in range(1 + self.params.switch_retries):
            found = self.search.search(self.box.pose, target, self.robot_pose, banned, self.approachable,
                                       cancel=self.nav.cancel)
            if isinstance(found, PushSearchFailure):
                if out is not None:
                    return out
                if found.reason == "not_approachable":
                    return RejectedCandidate(target, "approach_blocked", self.separation_culprits(),
                                             "the robot cannot reach any usable face of the box")
                if found.reason == "cannot_turn":
                    return RejectedCandidate(target, "push_path_blocked", (),
                                             f"the {self.pusher.kind} pusher cannot turn the box")
                if found.reason == "no_contact_space":
                    culprits = self.contact_space_culprits()
                    return RejectedCandidate(target, "approach_blocked", culprits,
                                             "no contact mode has room for the robot")
                return RejectedCandidate(target, "push_path_blocked", self.push_culprits(target),
                                         f"no push path ({found.reason}, {found.expansions} expansions)")
            bound = self.push_lower_bound(found)
            if bound >= self.cost_bound:
                return RejectedCandidate(target, "over_cost_bound", (),
                                         f"J_man >= {bound:.2f}: cannot beat the best plan (bound {self.cost_bound:.2f})")
            out = self.verify(target, found)
            if isinstance(out, RejectedCandidate) and out.kind == "no_downstream_path":
                return self._retry_on_target(target, found, banned, out)
            if isinstance(out, Relocation) or out.kind != "switch_unreachable" or self._failed_switch is None:
                return out
            banned.append(self._failed_switch)
        return out

    def _retry_on_target(self, target: Pose2, found: PushPlan, banned: Sequence[tuple[float, float, str]],
                         rejected: RejectedCandidate) -> Relocation | RejectedCandidate:
        """Search again, with each tighter tolerance in ON_TARGET_TOLERANCES that ``found``'s end misses,
        for a push that ends nearer ``target`` when the route from where ``found`` ended is closed; the
        first verified one is the answer, the first rejection stands otherwise."""
        end = found.poses[-1]
        for pos_tol, yaw_tol in ON_TARGET_TOLERANCES:
            if end.distance_to(target) <= pos_tol and abs(wrap_angle(end.yaw - target.yaw)) <= yaw_tol:
                continue
            tight = self.search.search(self.box.pose, target, self.robot_pose, banned, self.approachable,
                                       cancel=self.nav.cancel, tolerance=(pos_tol, yaw_tol))
            if isinstance(tight, PushSearchFailure) or self.push_lower_bound(tight) >= self.cost_bound:
                continue
            again = self.verify(target, tight, culprits=False)     # its rejection would be dropped
            if isinstance(again, Relocation):
                return again
            end = tight.poses[-1]
        return rejected

    def push_lower_bound(self, plan: PushPlan) -> float:
        """A lower bound on J_man of a relocation along ``plan``: its object travel and switches, and the
        straight-line approach to its first pre-contact pose (the real L_r is longer)."""
        first = self.pusher.contact_pose(plan.poses[0], self.box.size, plan.modes[0], self.params.push.standoff)
        pl = self.world.planner
        return pl.alpha * plan.travel + pl.beta * plan.switches + pl.gamma * first.distance_to(self.robot_pose)

    def contact_space_culprits(self) -> tuple[str, ...]:
        region = Polygon()
        for m in self.search.table.modes:
            region = region.union(self.robot_region(self.pusher.contact_pose(self.box.pose, self.box.size, m)))
        return self.movables_hit(region) + self.fixed_hit(region)

    def verify(self, target: Pose2, plan: PushPlan, culprits: bool = True) -> Relocation | RejectedCandidate:
        """The relocation along ``plan`` if every check passes, else the first failed check's rejection
        (``culprits=False``: a failed downstream check names no culprits, sparing the query that finds them)."""
        self._failed_switch: tuple[float, float, str] | None = None
        final = plan.poses[-1]
        world_after = self.world.with_movable_pose(self.oid, final)
        # exact check of the object path against the world (the raster is conservative, this is exact)
        for q in plan.poses[1:]:
            poly = self.box.polygon_at(q)
            if not self.bounds_poly.contains(poly) or self.fixed_hit(poly) or self.movables_hit(poly):
                return RejectedCandidate(target, "push_path_blocked", self.movables_hit(poly) + self.fixed_hit(poly),
                                         "object path collides")
            near = self.bystander_too_near(poly)
            if near is not None:
                oid, gap, keep = near
                return RejectedCandidate(target, "push_path_blocked", (oid,),
                                         f"object path passes {100 * gap:.1f} cm from {oid} (a box that stays put "
                                         f"is kept {100 * keep:.1f} cm clear)")
        if self.protect is not None and in_corridor(self.box.polygon_at(final), self.protect):
            return RejectedCandidate(target, "in_route_corridor", (), "reached pose still blocks the route corridor")
        segs = segments_of(plan.modes)
        size = self.box.size
        base_pose = self.pusher.contact_pose
        standoff = self.params.push.standoff
        tl = self.params.nav_time_limit
        # Phi_man, first the approach: it depends on the first contact mode only, so its answer (cached by
        # the navigation context) serves every candidate pushed from that face, where the downstream query
        # below is new for each target
        approach_pose = base_pose(plan.poses[0], size, segs[0][2], standoff)
        appr = self.nav.plan(self.world, self.robot_pose, approach_pose, time_limit=tl)
        if not appr.ok:
            region = self.robot_region(approach_pose, grow=0.5)
            return RejectedCandidate(target, "approach_blocked", self.movables_hit(region) + self.fixed_hit(region),
                                     f"robot cannot reach the first contact ({appr.status})")
        # Phi_nav (Eq. 8): downstream navigation in the updated world
        robot_after = base_pose(final, size, segs[-1][2], standoff)
        down_world = world_after.without_movables(self.ignore) if self.ignore else world_after
        down = self.nav.plan(down_world, robot_after, self.next_goal, time_limit=tl)
        # back where it came from: a search that ran out of budget is answered by the robot's own way back
        retrace = down.status == "timeout" and self.returns_home
        if not down.ok and not retrace:
            return self._no_downstream(target, down_world, robot_after, down.status, culprits)
        # ... and every contact switch is navigable around the box
        repositions = []
        for (_, _end_a, mode_a), (start_b, _, mode_b) in zip(segs, segs[1:], strict=False):
            q = plan.poses[start_b]
            world_q = self.world.with_movable_pose(self.oid, q)
            a = base_pose(q, size, mode_a, standoff)
            b = base_pose(q, size, mode_b, standoff)
            sw = self.nav.plan(world_q, a, b, time_limit=tl, max_expansions=self.params.switch_expansions)
            if not sw.ok:
                self._failed_switch = (q.x, q.y, mode_b.face)
                region = self.robot_region(b, grow=0.5).union(self.robot_region(a, grow=0.5))
                return RejectedCandidate(target, "switch_unreachable",
                                         self.movables_hit(region) + self.fixed_hit(region),
                                         f"switch {mode_a} -> {mode_b} not navigable ({sw.status})")
            repositions.append(list(sw.path))
        downstream = list(down.path)
        if not down.ok:
            trajectory = forward_trajectory(plan.poses, segs, base_pose, size, standoff, appr.path, repositions)
            fp, margin = self.world.robot.footprint, self.world.planner.safety_margin
            back = way_back(trajectory, self.nav.grid(down_world), fp, margin)
            if back is None:
                return self._no_downstream(target, down_world, robot_after, down.status, culprits)
            downstream = back
        L_o = plan.travel
        L_r = appr.length + sum(path_length(p) for p in repositions)
        pl = self.world.planner
        n_sw = len(segs) - 1
        j_man = pl.alpha * L_o + pl.beta * n_sw + pl.gamma * L_r
        return Relocation(
            obstacle=self.oid, start=plan.poses[0], target=final, push_path=list(plan.poses), modes=list(plan.modes),
            switches=n_sw, L_o=L_o, L_r=L_r, J_man=j_man, approach_pose=approach_pose, robot_after=robot_after,
            contact_poses=[base_pose(plan.poses[s], size, m) for s, _, m in segs], segments=segs,
            approach_path=list(appr.path), reposition_paths=repositions, downstream_path=downstream,
        )

    @property
    def returns_home(self) -> bool:
        """Whether the robot's next goal is where it starts (an auxiliary relocation: back to the blocker)."""
        home, goal = self.robot_pose, self.next_goal
        return home.distance_to(goal) < 1e-6 and abs(wrap_angle(home.yaw - goal.yaw)) < 1e-6

    def _no_downstream(self, target: Pose2, down_world: Scene, robot_after: Pose2, status: str,
                       culprits: bool) -> RejectedCandidate:
        named = self.downstream_culprits(down_world, robot_after) if culprits else ()
        return RejectedCandidate(target, "no_downstream_path", named,
                                 f"no path from the post-push pose to the next goal ({status})")

    def downstream_culprits(self, down_world: Scene, robot_after: Pose2) -> tuple[str, ...]:
        """Movables on the way when the downstream query fails: replan with the other movables removed and
        name those on that path; if it still fails, the relocated box itself is responsible."""
        others = [m.id for m in down_world.movable if m.id != self.oid]
        if not others:
            return (self.oid,)
        bare = down_world.without_movables(others)
        res = self.nav.plan(bare, robot_after, self.next_goal, time_limit=self.params.nav_time_limit)
        if not res.ok:
            return (self.oid,)
        corridor = sweep_corridor(res.path, self.world.robot.footprint, self.world.planner.safety_margin)
        hit = tuple(m.id for m in down_world.movable if m.id != self.oid and in_corridor(m.polygon, corridor))
        return hit or (self.oid,)


def _overlapping(polys: Sequence[tuple[str, Polygon, tuple[float, ...]]], region: Polygon) -> tuple[str, ...]:
    """Ids of the polygons (id, polygon, bounds) overlapping ``region`` by more than OVERLAP_TOLERANCE
    (bounds pre-test first)."""
    if region.is_empty:
        return ()
    rx0, ry0, rx1, ry1 = region.bounds
    out = []
    for oid, poly, (x0, y0, x1, y1) in polys:
        if x0 >= rx1 or x1 <= rx0 or y0 >= ry1 or y1 <= ry0:
            continue
        if poly.intersects(region) and poly.intersection(region).area > OVERLAP_TOLERANCE:
            out.append(oid)
    return tuple(out)


def _face_towards(pose: Pose2, target: Pose2) -> str:
    return select_face(pose, target)


def plan_relocation(world: Scene, obstacle_id: str, robot_pose: Pose2, next_goal: Pose2, *,
                    protect: Polygon | None = None, ignore: Sequence[str] = (),
                    params: RelocationParams | None = None, nav: NavContext | None = None,
                    planner: str = "hybrid-astar", seed: int = 0, exclude_targets: Sequence[Pose2] = (),
                    progress: Callable[[str], None] | None = None, cost_bound: float = math.inf) -> RelocationResult:
    """Find the cheapest verified relocation of ``obstacle_id`` (Eq. 6-9).

    ``robot_pose``: where the robot starts (its approach is part of L_r). ``next_goal``: pose the robot must
    reach afterwards (Phi_nav). ``protect``: region (route corridor) the box must not end in. ``ignore``:
    movables left out of the downstream check (later blockers that will be moved anyway).
    ``exclude_targets``: targets already tried by a caller that backtracks. ``cost_bound``: relocations
    with J_man at or above it are useless to the caller (they cannot beat its best plan): candidates whose
    lower bound reaches it are not evaluated. ``nav.cancel`` (:mod:`namo_bt.planning.cancel`) is polled
    per candidate and inside the push and navigation searches.
    """
    params = params or RelocationParams()
    nav = nav or NavContext(planner=planner, seed=seed)
    check_cancel(nav.cancel, "relocation")
    key = relocation_key(world, obstacle_id, robot_pose, next_goal, protect, ignore, params, exclude_targets,
                         cost_bound)
    known = recall(nav.relocations, key)
    if known is not None:
        if progress:
            progress(f"relocate {obstacle_id}: asked before in this very world; the same answer "
                     f"({len(known.alternatives)} feasible)")
        return known
    out = _plan_relocation(world, obstacle_id, robot_pose, next_goal, protect, ignore, params, nav,
                           exclude_targets, progress, cost_bound)
    remember(nav.relocations, key, out)
    return out


def _plan_relocation(world: Scene, obstacle_id: str, robot_pose: Pose2, next_goal: Pose2, protect: Polygon | None,
                     ignore: Sequence[str], params: RelocationParams, nav: NavContext,
                     exclude_targets: Sequence[Pose2], progress: Callable[[str], None] | None,
                     cost_bound: float) -> RelocationResult:
    """:func:`plan_relocation` for a question not asked before."""
    pl = _Planner(world, obstacle_id, robot_pose, next_goal, protect, ignore, params, nav)
    pl.cost_bound = cost_bound
    out = _search_relaxing_corridor(pl, protect, exclude_targets, progress)
    pressed = pl.clearance0 < params.placement_clearance      # the box stands against something
    if out.ok or not pressed or params.wall_push_margin >= pl.push_margin:
        return out
    if out.bounded and all(r.kind in PLACEMENT_KINDS + ("over_cost_bound",) for r in out.rejected):
        return out       # stopped by the bound, and no cheaper target failed on its push: nothing to retry
    # A box pressed against a wall is pushed along it with the robot beside the wall: a robot as wide as the
    # box keeps less than the safety margin there (a footprint 0.6 m wide on a 0.77 m face, 9 cm from the
    # wall for a 10 cm margin). Only such a box, and only when no push keeps the margin, may be pushed with
    # the robot this near, and pushed off-centre so that the wall holds it and it slides along it (a robot
    # that cannot reach the face's centre: the centre line is too near the wall to turn on).
    if progress:
        progress(f"relocate {obstacle_id}: no push keeps the {pl.push_margin:g} m margin; pushes that keep "
                 f"{params.wall_push_margin:g} m (along a wall)")
    near = _Planner(world, obstacle_id, robot_pose, next_goal, protect, ignore, params, nav,
                    push_margin=params.wall_push_margin, wall_slide=True)
    near.cost_bound = cost_bound
    relaxed = _search_relaxing_corridor(near, protect, exclude_targets, progress)
    relaxed.candidates_tried += out.candidates_tried
    relaxed.push_margin = near.push_margin
    if not relaxed.ok:
        relaxed.rejected = out.rejected + relaxed.rejected
    return relaxed


def _search_relaxing_corridor(pl: _Planner, protect: Polygon | None, exclude_targets: Sequence[Pose2],
                              progress: Callable[[str], None] | None) -> RelocationResult:
    """Targets outside the route corridor first; when none passes, targets anywhere (Phi_nav decides)."""
    obstacle_id = pl.oid
    out = _search_targets(pl, protect, exclude_targets, progress)
    if out.useful(pl.cost_bound) or protect is None or protect.is_empty:
        return out
    # Nothing found that can beat the caller's bound, or nothing at all. The corridor is reconsidered when it
    # rejected or hid a target that could have: the bound only says that the targets the search did not
    # reach cannot beat it (a target the corridor hid or rejected was never judged by Phi_nav).
    if out.ok or out.bounded:
        hid_cheaper = out.corridor_hidden_bound < pl.cost_bound
        if not hid_cheaper and not any(r.kind == "in_route_corridor" for r in out.rejected):
            return out
    # The corridor is a cheap stand-in for "the route stays open"; the real requirement is Phi_nav, which
    # every candidate is verified against. A box in a doorway that can only be slid along the wall ends
    # where the one reference route ran (another way through stays open): try again without the corridor.
    if progress:
        progress(f"relocate {obstacle_id}: no target outside the route corridor; any target that keeps a "
                 "route to the goal (Phi_nav)")
    pl.protect = None
    relaxed = _search_targets(pl, None, exclude_targets, progress)
    # the corridor rejections of the first pass were all reconsidered: they explain nothing any more
    relaxed.rejected = [r for r in out.rejected if r.kind != "in_route_corridor"] + relaxed.rejected
    relaxed.candidates_tried += out.candidates_tried
    relaxed.corridor_relaxed = True
    if not relaxed.useful(pl.cost_bound) and out.ok:
        return out         # the targets outside the corridor, dear as they are, stay the answer
    return relaxed


#: Rejections decided by the target's placement alone (no push was searched for them).
PLACEMENT_KINDS = ("out_of_bounds", "placement_occupied", "in_route_corridor")
_COMPASS = ("east", "north-east", "north", "north-west", "west", "south-west", "south", "south-east")


def face_compass(face: str, yaw: float) -> str:
    """The compass direction ('north', 'south-west', ...) a face of a box at heading ``yaw`` looks to."""
    nx, ny = -inward_normal(face)
    angle = math.degrees(math.atan2(ny, nx) + yaw) % 360.0
    return _COMPASS[round(angle / 45.0) % 8]


def reachable_faces(pl: _Planner) -> tuple[str, ...]:
    """Compass names of the faces with at least one mode the robot can reach (see approachable_modes)."""
    modes = pl.search.table.modes
    faces = dict.fromkeys(m.face for m, ok in zip(modes, pl.approachable.tolist(), strict=True) if ok)
    return tuple(face_compass(f, pl.box.pose.yaw) for f in faces)


def _search_targets(pl: _Planner, protect: Polygon | None, exclude_targets: Sequence[Pose2],
                    progress: Callable[[str], None] | None) -> RelocationResult:
    """Best-first evaluation of the candidate targets outside ``protect`` (see :func:`plan_relocation`)."""
    params, world, nav, obstacle_id, cost_bound = pl.params, pl.world, pl.nav, pl.oid, pl.cost_bound
    gen = CandidateGenerator(pl.search, pl.box, pl.robot_pose, pl.approachable, pl.exact, world.bounds,
                             spacing=params.candidate_spacing, yaw_offsets=params.yaw_offsets_deg,
                             clearance=pl.placement_clearance, protect=protect, cancel=nav.cancel,
                             end_rule=pl)
    rejected: list[RejectedCandidate] = []
    feasible: list[Relocation] = []
    keys: list[tuple[int, ...]] = []     # the feasible ones' lattice indices
    failed: list[Pose2] = []
    tried = 0
    bounded = False
    for lb, key, t in _best_first(gen, params.level_limits, world.planner.alpha, progress, obstacle_id,
                                  nav.cancel):
        if lb >= cost_bound:
            bounded = True
            break
        if tried >= params.max_evaluations or len(feasible) >= params.max_verified or _bound_reached(feasible, lb):
            break
        # the failure radius spreads the evaluations over the lattice; where a push ends is no lattice point
        # (a box pushed as far as it goes), neither hidden by a failed neighbour nor hiding one
        lattice = not gen.is_push_end(key)
        if _near_any(t, exclude_targets, 0.15) or (lattice and _near_any(t, failed, params.failure_radius)):
            continue
        check_cancel(nav.cancel, "relocation")
        tried += 1
        out = pl.evaluate(t)
        if isinstance(out, RejectedCandidate):
            rejected.append(out)
            if lattice:
                failed.append(t)
        else:
            feasible.append(out)
            keys.append(key)
    if progress:
        progress(f"relocate {obstacle_id}: {tried} targets evaluated, {len(feasible)} feasible"
                 + (f" (best J_man {min(r.J_man for r in feasible):.2f})" if feasible else ""))
    if not feasible:
        # why the nearest targets could not even be placed: only a failure is explained (Eq. 10's culprits)
        rejected = _placement_rejections(pl, gen, params.recorded_rejections) + rejected
    feasible = rank_with_ties(feasible, [r.J_man for r in feasible], keys)
    bounded = bounded or any(r.kind == "over_cost_bound" for r in rejected)
    return RelocationResult(feasible[0] if feasible else None, rejected, tried, feasible, bounded,
                            reachable_faces=reachable_faces(pl), corridor_hidden_bound=gen.hidden_bound)


def _best_first(gen: CandidateGenerator, limits: Sequence[float], alpha: float,
                progress: Callable[[str], None] | None, oid: str, cancel: CancelChecker | None = None
                ) -> Iterator[tuple[float, tuple[int, ...], Pose2]]:
    """Candidates in increasing lower bound over all levels: the next level (farther targets, whose bounds
    are at least alpha x the previous limit) is generated only when its bounds could be the smallest.
    Yields (lower bound, lattice index, target). Bounds are ordered at COST_TIE resolution, equal ones in
    lattice-index order: sub-millimetre noise must not reorder the candidates (a cap on the evaluations
    or the feasible ones collected then keeps the same set). The queue is a sorted array, merged with each
    new level (a far level holds tens of thousands of candidates: as Python tuples on a heap their
    allocation alone triggered garbage collections of 50 ms and more)."""
    queue = _CandidateQueue()
    pending = list(limits)
    while True:
        while pending and (queue.empty or queue.head_bound > alpha * gen.done):
            limit = pending.pop(0)
            check_cancel(cancel, "relocation")
            level = gen.level(limit)
            queue.merge(level.poses, level.lower_bounds, level.keys)
            if progress:
                progress(f"relocate {oid}: {len(level)} placeable targets within {limit:g} m")
        if queue.empty:
            return
        yield queue.pop()


class _CandidateQueue:
    """Candidates ordered by (lower bound at COST_TIE resolution, lattice index): a sorted array and the
    position of its head, the order a heap of ``(round(lb / COST_TIE), key, ...)`` tuples pops them in
    (every lattice index occurs once over all levels, so the order is total)."""

    def __init__(self) -> None:
        self.poses = np.zeros((0, 3))
        self.bounds = np.zeros(0)
        self.keys = np.zeros((0, 3), dtype=np.int64)
        self.head = 0

    @property
    def empty(self) -> bool:
        return self.head >= len(self.bounds)

    @property
    def head_bound(self) -> float:
        return float(self.bounds[self.head])

    def merge(self, poses: np.ndarray, bounds: np.ndarray, keys: np.ndarray) -> None:
        """Add a level's candidates to the ones not yet popped."""
        h = self.head
        poses = np.concatenate([self.poses[h:], np.asarray(poses, dtype=float).reshape(-1, 3)])
        bounds = np.concatenate([self.bounds[h:], np.asarray(bounds, dtype=float)])
        keys = np.concatenate([self.keys[h:], np.asarray(keys, dtype=np.int64).reshape(-1, self.keys.shape[1])])
        tie = np.rint(bounds / COST_TIE)
        order = np.lexsort((*(keys[:, c] for c in range(keys.shape[1] - 1, -1, -1)), tie))
        self.poses, self.bounds, self.keys, self.head = poses[order], bounds[order], keys[order], 0

    def pop(self) -> tuple[float, tuple[int, ...], Pose2]:
        k = self.head
        self.head += 1
        return float(self.bounds[k]), tuple(int(v) for v in self.keys[k]), Pose2(*self.poses[k].tolist())


def _bound_reached(feasible: Sequence[Relocation], lower_bound: float) -> bool:
    """True when no candidate with this J_man lower bound can beat, or tie (COST_TIE), the best feasible one."""
    return bool(feasible) and lower_bound >= min(r.J_man for r in feasible) + COST_TIE


def _near_any(t: Pose2, poses: Sequence[Pose2], radius: float) -> bool:
    return any(t.distance_to(e) < radius and abs(wrap_angle(t.yaw - e.yaw)) < 0.2 for e in poses)


def _placement_rejections(pl: _Planner, gen: CandidateGenerator, count: int) -> list[RejectedCandidate]:
    """Why the nearest unplaceable candidates failed (kinds and culprits, for the dependency expansion)."""
    if not gen.unplaceable or count <= 0:
        return []
    poses = np.concatenate(gen.unplaceable)
    q = pl.box.pose
    order = np.argsort(np.hypot(poses[:, 0] - q.x, poses[:, 1] - q.y), kind="stable")[:count]
    out = []
    for k, (x, y, t) in enumerate(poses[order].tolist()):
        if k % 32 == 0:
            check_cancel(pl.nav.cancel, "relocation")
        bad = pl.check_placement(Pose2(x, y, t))
        if bad is not None:
            out.append(bad)
    return out


def admissible_modes(world: Scene, obstacle_id: str, pose: Pose2 | None = None,
                     pusher: str | Pusher | None = None) -> list[ContactMode]:
    """Contact modes of ``pusher`` (default L/C/R) whose robot contact and pre-contact base poses are
    collision-free (box at ``pose``)."""
    box = world.movable_by_id(obstacle_id)
    pl = _Planner(world, obstacle_id, world.robot.start, world.robot.goal, None, (),
                  RelocationParams().for_pusher(pusher), NavContext())
    return pl.search.admissible_modes(pose or box.pose)


def evaluate_target(world: Scene, obstacle_id: str, robot_pose: Pose2, target: Pose2, next_goal: Pose2, *,
                    protect: Polygon | None = None, ignore: Sequence[str] = (),
                    params: RelocationParams | None = None, nav: NavContext | None = None
                    ) -> Relocation | RejectedCandidate:
    """Run every check of :func:`plan_relocation` on one candidate target."""
    pl = _Planner(world, obstacle_id, robot_pose, next_goal, protect, ignore, params or RelocationParams(),
                  nav or NavContext())
    return pl.evaluate(target)
