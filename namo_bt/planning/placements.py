"""Candidate relocation targets over the box's reachable free space, with lower bounds on J_man.

The paper samples targets hierarchically, near first. Sampling only a few small rings, and stopping one ring
after the first feasible target, misses the cheap target whenever it lies beyond the rings or past the ring
where something feasible but dear turned up. Here candidates are the points of a lattice aligned with the
box (so straight pushes along a face end on lattice points) over every place the box can reach, in levels
of growing geodesic distance from the box (near first). Each candidate's placement is checked against the
real polygons (vectorised), and each gets a lower bound of the J_man any relocation to it can have:

    LB = alpha * max(geodesic box distance, turn distance) + gamma * approach
         + (beta + gamma * shortest walk between two faces) * [needs a switch],

where the approach is the robot's straight-line distance to the nearest pre-contact pose it can reach and
"needs a switch" means the target is off every single-mode push curve of the modes the robot can reach
first (a centre push moves the box straight along the face normal, an off-centre one along an arc; each
curve ends where the box or the robot's contact pose would collide), so a straight push that opens the
way is tried before targets that need the robot to walk round the box. Where a push that keeps the box's
heading is stopped by a fixed obstacle, the box pushed as far as it goes is a candidate too: the lattice's
points lie whole spacings apart, and a box slid along a wall until a stub stops it, just far enough to open
the doorway beside it, or nudged a few centimetres, often has none there. The planner
evaluates candidates in increasing LB and stops when the next LB cannot beat the best J_man found.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import shapely
from shapely.geometry import Polygon

from namo_bt.geometry import Pose2
from namo_bt.planning.cancel import CancelChecker, check_cancel
from namo_bt.planning.exact import MARGIN_TOUCH, ExactObstacles, rectangle_corners, touch_for
from namo_bt.planning.push_search import PushSearch, compose_many, compose_many_rows
from namo_bt.planning.ties import cell_index
from namo_bt.scene import OVERLAP_TOLERANCE, MovableBox

#: Candidates placed per exact test between two polls of the cancel checker.
CHUNK = 150
#: (candidate, curve point) pairs tested between two polls of the cancel checker in :func:`on_curves`
CURVE_PAIRS = 131_072
#: Depth (m) past the core's edge that proves a corridor overlap above OVERLAP_TOLERANCE without its area:
#: a quarter disc of this radius has 3.1e-6 m^2 (see :func:`placeable`).
DEEP_TEST = 0.002


@dataclass(frozen=True)
class CandidateSet:
    """Placeable candidates of one level, cheapest lower bound first."""

    poses: np.ndarray            # (N, 3) x, y, yaw
    lower_bounds: np.ndarray     # (N,) lower bound on J_man
    distances: np.ndarray        # (N,) geodesic box distance (m)
    keys: np.ndarray             # (N, 3) lattice index (yaw offset, across, along the box): see lattice_poses

    def __len__(self) -> int:
        return len(self.poses)


def lattice_poses(box: MovableBox, bounds: tuple[float, float, float, float], spacing: float,
                  yaw_offsets: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3) poses on a lattice aligned with the box's frame covering ``bounds``, one per yaw offset, and
    their (N, 3) integer lattice indices (yaw offset, across, along the box), in the order generated.

    The indices are exact whatever the box pose, so they order candidates whose costs tie (a box that may
    go left or right of a corridor at equal cost) the same way when the scene moves by a fraction of a
    millimetre, where the poses' coordinates and costs would not."""
    x0, y0, x1, y1 = bounds
    reach = math.hypot(x1 - x0, y1 - y0)
    n = int(math.ceil(reach / spacing))
    k = np.arange(-n, n + 1)
    iu, iv = np.meshgrid(k, k)
    iu, iv = iu.ravel(), iv.ravel()
    keep = (iu != 0) | (iv != 0)
    iu, iv = iu[keep], iv[keep]
    u, v = iu * spacing, iv * spacing
    c, s = math.cos(box.pose.yaw), math.sin(box.pose.yaw)
    x = box.pose.x + c * u - s * v
    y = box.pose.y + s * u + c * v
    inside = (x > x0) & (x < x1) & (y > y0) & (y < y1)
    x, y, iu, iv = x[inside], y[inside], iu[inside], iv[inside]
    out = [np.stack([x, y, np.full(len(x), box.pose.yaw + math.radians(d))], axis=1) for d in yaw_offsets]
    keys = [np.stack([np.full(len(x), a), iv, iu], axis=1) for a in range(len(yaw_offsets))]
    poses = np.concatenate(out) if out else np.zeros((0, 3))
    poses[:, 2] = (poses[:, 2] + math.pi) % (2 * math.pi) - math.pi
    return poses, (np.concatenate(keys) if keys else np.zeros((0, 3), dtype=np.int64)).astype(np.int64)


def placeable(poses: np.ndarray, box: MovableBox, exact: ExactObstacles, clearance: float) -> np.ndarray:
    """(N,) bool: inside the bounds and ``clearance`` away from every obstacle (the route corridor is
    :func:`in_protected`'s, tested separately so that what it hides is known).

    The clearance is kept as a footprint keeps its margin (:func:`~namo_bt.planning.exact.touch_for`): up to
    2 mm of it may be missing. A box slid along the wall it stands against keeps the clearance it has now
    (the placement clearance is then exactly that); a target on that line must not become unplaceable
    because the box's start was reported 0.05 deg off, turning the slid box 0.6 mm towards the wall.
    """
    hl, hw = box.size[0] / 2.0, box.size[1] / 2.0
    return exact.rects_free(poses, hl + clearance, hw + clearance, touch_for(clearance))


def in_protected(poses: np.ndarray, box: MovableBox, protect: Polygon) -> np.ndarray:
    """(N,) bool: the box at these poses reaches into ``protect`` (its core, less MARGIN_TOUCH, overlaps it
    by more than OVERLAP_TOLERANCE, as blockers.in_corridor tests one box)."""
    hl, hw = box.size[0] / 2.0, box.size[1] / 2.0
    out = np.zeros(len(poses), dtype=bool)
    if not len(poses) or protect.is_empty:
        return out
    rects = shapely.polygons(rectangle_corners(poses, hl - MARGIN_TOUCH, hw - MARGIN_TOUCH))
    shapely.prepare(protect)
    hit = shapely.intersects(protect, rects)
    if hit.any():
        # a core that reaches DEEP_TEST m further in overlaps by more than OVERLAP_TOLERANCE (the corridor is
        # a union of rectangles: a quarter disc of that radius round the point is inside it); only the
        # cores at the corridor's edge need the (costly, the corridor has hundreds of vertices) area
        ihl, ihw = hl - MARGIN_TOUCH - DEEP_TEST, hw - MARGIN_TOUCH - DEEP_TEST
        deep = np.zeros(int(hit.sum()), dtype=bool)
        if ihl > 0.0 and ihw > 0.0:
            deep = shapely.intersects(protect, shapely.polygons(rectangle_corners(poses[hit], ihl, ihw)))
        edge = np.flatnonzero(~deep)
        if len(edge):
            area = shapely.area(shapely.intersection(rects[hit][edge], protect))
            deep[edge] = area > OVERLAP_TOLERANCE
        out[np.flatnonzero(hit)[deep]] = True
    return out


class CandidateGenerator:
    """Levels of placeable candidates for one box, near first, with their J_man lower bounds."""

    def __init__(self, search: PushSearch, box: MovableBox, robot_pose: Pose2, approachable: np.ndarray,
                 exact: ExactObstacles, bounds: tuple[float, float, float, float], *, spacing: float,
                 yaw_offsets: tuple[float, ...], clearance: float, protect: Polygon | None,
                 cancel: CancelChecker | None = None, end_rule: PushEndRule | None = None):
        """``end_rule``: which blocked pushes end where they are stopped (see :func:`push_ends`)."""
        self.search = search
        self.cancel = cancel
        self.box = box
        offsets = yaw_offsets if search.can_turn else (0.0,)
        self.poses, self.keys = lattice_poses(box, bounds, spacing, offsets)
        #: keys whose first index reaches this are push ends (one per mode: this + the mode's index)
        self.end_key0 = len(offsets)
        self.exact = exact
        self.clearance = clearance
        self.protect = protect
        tab = search.table
        pre = compose_many(box.pose.as_tuple(), tab.precontact)
        reach = approachable if approachable.any() else np.ones(len(pre), dtype=bool)
        self.approach = float(np.min(np.hypot(pre[reach, 0] - robot_pose.x, pre[reach, 1] - robot_pose.y)))
        pushes = single_mode_curves(search, box.pose, reach, cancel=cancel, exact=exact, box=box,
                                    clearance=clearance, end_rule=end_rule)
        self.curves = np.vstack([pushes.poses, pushes.ends])
        if len(pushes.ends):    # where blocked pushes end: candidates between the lattice's points
            modes = pushes.end_modes
            extra = np.stack([self.end_key0 + modes, np.zeros_like(modes), np.zeros_like(modes)], axis=1)
            self.poses = np.vstack([self.poses, pushes.ends])
            self.keys = np.vstack([self.keys, extra.astype(np.int64)])
        faces = np.array([m.face for m in tab.modes])
        other_face = faces[:, None] != faces[None, :]
        self.switch_walk = float(np.min(tab.switch_distance[other_face])) if other_face.any() else 0.0
        self.done = 0.0
        #: reachable lattice poses that failed the placement check (for the rejection record)
        self.unplaceable: list[np.ndarray] = []
        #: the least J_man lower bound of a placeable candidate that ``protect`` hid (inf: none hidden)
        self.hidden_bound = math.inf

    def is_push_end(self, key: tuple[int, ...] | np.ndarray) -> bool:
        """Whether the candidate with lattice index ``key`` is where a blocked push ends (no lattice point)."""
        return int(key[0]) >= self.end_key0

    def level(self, limit: float) -> CandidateSet:
        """Placeable candidates whose geodesic distance lies in (previous limit, ``limit``]."""
        geo = self.search.geodesic_to(self.box.pose, limit=limit + 1e-6)
        rs = self.search.raster
        i = np.clip(cell_index(self.poses[:, 1], rs.bounds[1], rs.res), 0, rs.ny - 1)
        j = np.clip(cell_index(self.poses[:, 0], rs.bounds[0], rs.res), 0, rs.nx - 1)
        d = geo[i, j]
        sel = np.flatnonzero(np.isfinite(d) & (d > self.done) & (d <= limit))
        self.done = limit
        ok = np.zeros(len(sel), dtype=bool)
        hidden = np.zeros(len(sel), dtype=bool)
        for a in range(0, len(sel), CHUNK):     # thousands of exact tests: poll the cancel checker between
            check_cancel(self.cancel, "relocation targets")
            part = self.poses[sel[a:a + CHUNK]]
            ok[a:a + CHUNK] = placeable(part, self.box, self.exact, self.clearance)
            if self.protect is not None and ok[a:a + CHUNK].any():
                free = np.flatnonzero(ok[a:a + CHUNK]) + a
                hidden[free] = in_protected(self.poses[sel[free]], self.box, self.protect)
        ok &= ~hidden
        if hidden.any():
            lb_hidden = self.lower_bounds(self.poses[sel[hidden]], d[sel[hidden]])
            self.hidden_bound = min(self.hidden_bound, float(np.min(lb_hidden)))
        self.unplaceable.append(self.poses[sel[~ok]])
        sel = sel[ok]
        poses, dist, keys = self.poses[sel], d[sel], self.keys[sel]
        lb = self.lower_bounds(poses, dist)
        order = np.lexsort((np.arange(len(lb)), lb))
        return CandidateSet(poses[order], lb[order], dist[order], keys[order])

    def lower_bounds(self, poses: np.ndarray, geodesic: np.ndarray) -> np.ndarray:
        s = self.search
        q = self.box.pose
        straight = np.hypot(poses[:, 0] - q.x, poses[:, 1] - q.y)
        turn = np.abs((poses[:, 2] - q.yaw + math.pi) % (2 * math.pi) - math.pi)
        travel = np.maximum(np.maximum(geodesic, straight), turn * (s.min_travel / s.max_dtheta))
        switch = ~on_curves(poses, self.curves, s.p.pos_tol + s.p.step / 2.0, s.p.yaw_tol + s.max_dtheta / 2.0,
                            cancel=self.cancel)
        return s.alpha * travel + s.gamma * self.approach + (s.beta + s.gamma * self.switch_walk) * switch


class PushEndRule(Protocol):
    """Which blocked pushes end where they are stopped (see :func:`push_ends`)."""

    def stops(self, pose: np.ndarray) -> bool:
        """Whether what blocks the box at ``pose`` (3,) may stop a push."""

    def may_end(self, poses: np.ndarray) -> np.ndarray:
        """(N,) bool: the box poses (N, 3) where a push may end."""


#: Resolution (m) of pusher travel at which the end of a blocked push is first sampled (see :func:`push_ends`).
PUSH_END_RESOLUTION = 0.01


@dataclass(frozen=True)
class PushCurves:
    """The single-mode pushes from a box pose: the box poses after each free whole step of every mode, and
    where each blocked push ends (its farthest placeable pose, see :func:`push_ends`)."""

    poses: np.ndarray        # (K, 3) box poses after 1..n whole steps, all modes
    ends: np.ndarray         # (E, 3) farthest placeable pose of each blocked push
    end_modes: np.ndarray    # (E,) mode index of each end


def mode_step(search: PushSearch, q: tuple[float, float, float], k: int) -> np.ndarray:
    """Object-frame box motion of one step of mode ``k`` at box pose ``q``: the slide along a wall where
    the search's wall hold stops the turn (see :mod:`~namo_bt.planning.wall_slide`), else the sticking one."""
    hold = search.wall_hold
    if hold is not None and search.table.motion[k, 2] != 0.0 and hold.held(q, search.slides)[k]:
        return search.slides.motion[k]
    return search.table.motion[k]


def single_mode_curves(search: PushSearch, start: Pose2, modes: np.ndarray, max_steps: int = 80,
                       cancel: CancelChecker | None = None, exact: ExactObstacles | None = None,
                       box: MovableBox | None = None, clearance: float = 0.0,
                       end_rule: PushEndRule | None = None) -> PushCurves:
    """The pushes of each mode in ``modes`` (bool mask) from ``start`` (slid along a wall where the
    search's wall hold stops the turn), each cut at its first whole step whose box pose or robot contact
    pose is blocked (the push cannot go on); with ``exact`` and ``box``, also where each blocked push that
    keeps the box's heading ends (:func:`push_ends`)."""
    tab = search.table
    curves, ends, end_modes = [], [], []
    for k in np.flatnonzero(modes).tolist():
        check_cancel(cancel, "relocation targets")
        q = start.as_tuple()
        curve = []
        for _ in range(max_steps):
            q = tuple(compose_many(q, mode_step(search, q, k)[None, :])[0])
            curve.append(q)
        poses = np.array(curve)
        contact = np.array([compose_many(tuple(p), tab.contact[k][None, :])[0] for p in poses])
        n = _first_blocked(search, poses, contact)
        curves.append(poses[:n])
        if n < max_steps and exact is not None and box is not None:
            end = push_ends(search, start.as_tuple() if n == 0 else curve[n - 1], k, box, exact, clearance, n > 0,
                            end_rule)
            # only a push that keeps the box's heading ends between lattice points of its own line (the
            # lattice is aligned with the box); an arc's end is a target of another kind
            if end is not None and _keeps_heading(np.vstack([poses[:n], end[None, :]]), start.yaw):
                ends.append(end)
                end_modes.append(k)
    return PushCurves(np.concatenate(curves) if curves else np.zeros((0, 3)),
                      np.array(ends) if ends else np.zeros((0, 3)), np.array(end_modes, dtype=np.int64))


def _keeps_heading(poses: np.ndarray, yaw: float) -> bool:
    """Whether every pose (N, 3) has heading ``yaw`` (to 1e-9 rad, across the wrap at +-pi)."""
    return bool(np.all(np.abs((poses[:, 2] - yaw + math.pi) % (2.0 * math.pi) - math.pi) < 1e-9))


def push_ends(search: PushSearch, q: tuple[float, float, float], k: int, box: MovableBox,
              exact: ExactObstacles, clearance: float, q_pushed: bool = True,
              end_rule: PushEndRule | None = None) -> np.ndarray | None:
    """The farthest placeable box pose of mode ``k``'s push within the step from ``q`` (its last free whole
    step) that is blocked, or ``q`` itself when nothing beyond it is and ``q_pushed`` (q is not where the
    push starts), or None. ``end_rule``: what may stop a push, and where it may end (the relocation
    planner's: only a fixed obstacle stops it, and it ends a push tolerance short of a box that stays put).

    The lattice's targets lie whole spacings apart, so where a push is stopped (a box slid along a wall
    until a stub stops it, just far enough to open the doorway beside it; a box nudged a few centimetres)
    there is often no target at all: pushed as far as it goes is one. The step is sampled every
    PUSH_END_RESOLUTION m of pusher travel, and the last good sample is refined by bisection towards the
    first bad one (END_BISECTIONS halvings), so that the end moves with the scene by no more than a
    fraction of a millimetre more than the scene moves: a sample grid anchored at the box would shift it
    by a whole sample when the scene moves by a tenth of a millimetre."""
    motion = mode_step(search, q, k)
    n = int(math.floor(search.p.step / PUSH_END_RESOLUTION + 1e-9))
    fractions = np.arange(0, n + 1) / n
    poses = compose_many(q, fractions[:, None] * motion[None, :])
    free = _step_free(search, k, poses)
    free[0] = q_pushed
    n_free = len(free) if free.all() else int(np.argmin(free[1:])) + 1
    if n_free < len(free) and end_rule is not None and not end_rule.stops(poses[n_free]):
        return None        # stopped by something that must not be pushed against (a box that stays put)
    good = _placeable_end(poses[:n_free], box, exact, clearance, end_rule) & free[:n_free]
    if not good.any():
        return None
    last = int(np.flatnonzero(good)[-1])
    if last + 1 >= len(fractions):
        return poses[last]
    lo, hi = fractions[last], fractions[last + 1]
    for _ in range(END_BISECTIONS):
        mid = 0.5 * (lo + hi)
        pose = compose_many(q, (mid * motion)[None, :])
        ok = _step_free(search, k, pose)[0] and _placeable_end(pose, box, exact, clearance, end_rule)[0]
        lo, hi = (mid, hi) if ok else (lo, mid)
    return poses[last] if lo == fractions[last] else compose_many(q, (lo * motion)[None, :])[0]


#: Halvings of the last sample interval that place the end of a push (1 cm / 2^5: 0.3 mm).
END_BISECTIONS = 5


def _step_free(search: PushSearch, k: int, poses: np.ndarray) -> np.ndarray:
    """(N,) bool: the box poses (N, 3) and mode ``k``'s robot contact poses at them are free."""
    contact = compose_many_rows(poses, np.broadcast_to(search.table.contact[k], poses.shape))
    return search.box_free(poses) & search.robot_free(contact)


def _placeable_end(poses: np.ndarray, box: MovableBox, exact: ExactObstacles, clearance: float,
                   end_rule: PushEndRule | None) -> np.ndarray:
    """(N,) bool: a push may end on these box poses (placeable, and the end rule's :meth:`may_end`)."""
    ok = placeable(poses, box, exact, clearance)
    if end_rule is not None and ok.any():
        ok[ok] = end_rule.may_end(poses[ok])
    return ok


#: Curve steps checked at a time: most pushes are blocked within a metre, and the exact checks are the cost.
CURVE_CHUNK = 16


def _first_blocked(search: PushSearch, poses: np.ndarray, contact: np.ndarray) -> int:
    """Index of the first step whose box pose or robot contact pose is blocked (len when none is)."""
    for a in range(0, len(poses), CURVE_CHUNK):
        ok = search.box_free(poses[a:a + CURVE_CHUNK]) & search.robot_free(contact[a:a + CURVE_CHUNK])
        if not ok.all():
            return a + int(np.argmin(ok))
    return len(poses)


def on_curves(poses: np.ndarray, curves: np.ndarray, pos_tol: float, yaw_tol: float,
              cancel: CancelChecker | None = None) -> np.ndarray:
    """(N,) bool: a pose lies within the tolerances of some point of ``curves`` (chunked distance test)."""
    out = np.zeros(len(poses), dtype=bool)
    if len(curves) == 0:
        return out
    chunk = max(1, CURVE_PAIRS // len(curves))        # poses per chunk: a bounded number of pairs
    for a in range(0, len(poses), chunk):
        check_cancel(cancel, "relocation targets")
        p = poses[a:a + chunk]
        d = np.hypot(p[:, None, 0] - curves[None, :, 0], p[:, None, 1] - curves[None, :, 1])
        dy = np.abs((p[:, None, 2] - curves[None, :, 2] + math.pi) % (2 * math.pi) - math.pi)
        out[a:a + chunk] = ((d <= pos_tol) & (dy <= yaw_tol)).any(axis=1)
    return out
