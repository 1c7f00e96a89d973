"""Object push-path search in (x, y, theta) over the discrete contact modes (paper Eq. 7, Eq. 11-13).

Each transition q_k -> q_k+1 is one short push of pusher travel ``step`` in one mode m = (face, anchor),
its object motion given by the quasi-static sticking model (:func:`namo_bt.contact.sticking_motion`).
A transition is admissible when the box at q_k+1 is collision-free and the robot base pose the mode needs
(``PushSearchParams.pusher``: the arm's :func:`namo_bt.contact.contact_base_pose` or the base front's
:func:`namo_bt.pushers.body_contact_pose`) is collision-free at q_k and q_k+1; a mode change additionally
needs the pre-contact (stand-off) poses of both modes free. The modes are the pusher's own
(:class:`namo_bt.pushers.Pusher`: all faces x L/C/R, or x C only for the centre and body pushers). The
search is weighted A* on a discretised state lattice with cost alpha * object travel + beta per switch +
gamma * estimated robot repositioning.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from namo_bt.contact import FACES, ContactMode, sticking_motion
from namo_bt.geometry import Pose2, wrap_angle
from namo_bt.planning.box_raster import ObstacleRaster, RectCSpace
from namo_bt.planning.cancel import CancelChecker, check_cancel
from namo_bt.planning.distance_field import distance_transform
from namo_bt.planning.geodesic import shortest_distances
from namo_bt.planning.grid import OccupancyGrid, cell_graph
from namo_bt.planning.push_expansion import box_heuristic, compose_pose
from namo_bt.planning.robot_reach import reach_cells, reachable_region
from namo_bt.planning.ties import cell_index
from namo_bt.planning.wall_slide import WallHold, slide_table
from namo_bt.pushers import LCR, Pusher

#: Box corners by the two faces they join (object frame signs).
_CORNERS = {"front-left": (1, 1), "left-back": (-1, 1), "back-right": (-1, -1), "right-front": (1, -1)}
_RING = ("front", "left", "back", "right")


def _ways_round() -> dict[tuple[str, str], list[list[str]]]:
    """For each ordered face pair, the corner sequences of the two ways round the box."""
    names = ["front-left", "left-back", "back-right", "right-front"]   # corner k joins _RING[k], _RING[k+1]
    ways: dict[tuple[str, str], list[list[str]]] = {}
    for a in range(4):
        for b in range(4):
            if a == b:
                continue
            ccw = [names[(a + k) % 4] for k in range((b - a) % 4)]
            cw = [names[(a - 1 - k) % 4] for k in range((a - b) % 4)]
            ways[(_RING[a], _RING[b])] = [ccw, cw]
    return ways


_WAYS = _ways_round()

#: A final push step may be this many fractions of a whole step (reach targets between whole steps).
PARTIAL_STEPS = 20
#: Geodesic heuristic field: computed up to this multiple of the straight distance plus the pad (m);
#: further cells count as far away (a push search's budget never reaches them).
GEODESIC_LIMIT_FACTOR = 3.0
GEODESIC_LIMIT_PAD = 2.0
#: Geodesic fields a push search keeps (the oldest goes first; a 30 x 30 m map's field is 2.9 MB).
GEODESIC_FIELDS_KEPT = 8
#: Radius (m) around a failed switch in which the same switch is not tried again.
BAN_RADIUS = 0.35
#: Expansions between two polls of the caller's cancel checker: every one (an expansion costs ~0.2-10 ms near
#: obstacles on a large map; a poll ~0.1 µs).
CANCEL_CHECK_EVERY = 1
#: Poses given to the exact re-check between two polls of the cancel checker.
EXACT_CHUNK = 256
#: Expanded box poses whose collision verdicts a push search keeps for the next searches of the same box
#: (~0.4 kB each): the searches of one relocation start at the same pose, so most of their expansions
#: (two in three, measured on doorway boxes) are poses an earlier search already tested.
EXPANDED_KEPT = 50_000


@dataclass(frozen=True)
class PushSearchParams:
    step: float = 0.2                   # pusher travel per primitive (m)
    standoff: float = 0.3                # pre-contact distance behind the contact pose (m)
    pos_tol: float = 0.08                # goal tolerance (m)
    yaw_tol: float = math.radians(8.0)   # goal tolerance (rad)
    box_clearance: float = 0.03          # clearance the raster keeps between the box and obstacles (m)
    exact_box_clearance: float = 0.005   # ... and the least clearance the exact re-check accepts (m)
    max_expansions: int = 350
    heuristic_weight: float = 3.0
    lattice_xy: float = 0.08
    lattice_yaw: float = math.radians(8.0)
    budget_per_metre: float = 90.0       # expansion budget grows with the target distance
    pusher: Pusher = LCR                 # what executes the pushes: its modes and contact base poses


@dataclass
class PushPlan:
    """A found push path: poses q_0..q_K and one mode per step."""

    poses: list[Pose2]
    modes: list[ContactMode]
    cost: float
    expansions: int

    @property
    def travel(self) -> float:
        return float(sum(a.distance_to(b) for a, b in zip(self.poses, self.poses[1:], strict=False)))

    @property
    def switches(self) -> int:
        return sum(1 for a, b in zip(self.modes, self.modes[1:], strict=False) if a != b)


@dataclass
class _Expanded:
    """The goal-independent verdicts of one expanded box pose q (exact float tuple): which modes' next box
    pose is free, the robot poses of the expansion (contact after the step, contact and pre-contact before
    it) that are free, and which of those verdicts are final (raster-free, or re-checked exactly: the
    exact re-check is only made where a search needed it), and the face switches found plausible at q."""

    box_ok: np.ndarray
    robot_free: np.ndarray
    robot_known: np.ndarray
    plausible: dict[tuple[str, str], bool]
    #: (M,) bool: the modes whose step is a slide along a wall at q (see :mod:`~namo_bt.planning.wall_slide`)
    held: np.ndarray | None = None
    #: the expansion's poses with those slides in place (None: no mode slides at q)
    slid: np.ndarray | None = None


@dataclass
class PushSearchFailure:
    reason: str               # "no_contact_space" | "not_approachable" | "unreachable" | "cannot_turn" | ...
    expansions: int


class ModeTable:
    """Per-mode constants for one box size and pusher: object-frame motion and contact/pre-contact base
    poses of each of the pusher's modes."""

    def __init__(self, size: tuple[float, ...], step: float, standoff: float, pusher: Pusher = LCR):
        self.pusher = pusher
        self.modes = pusher.modes
        #: face index (in FACES) of each mode: search states differ by face, not by anchor
        self.face_index = np.array([FACES.index(m.face) for m in self.modes])
        self.motion = np.array([sticking_motion(size, m, step) for m in self.modes])      # (M, 3)
        origin = Pose2(0.0, 0.0, 0.0)
        self.contact = np.array([pusher.contact_pose(origin, size, m).as_tuple() for m in self.modes])
        self.precontact = np.array([pusher.contact_pose(origin, size, m, standoff).as_tuple() for m in self.modes])
        m = len(self.modes)
        #: contact pose after each mode's step, in the frame of the box before it
        self.after_contact = np.array([Pose2(*self.motion[k]).compose(*self.contact[k]).as_tuple()
                                       for k in range(m)]).reshape(m, 3)
        #: everything one expansion checks, composed with the box pose in one call: the box after each
        #: step, the contact pose after it, and the contact and pre-contact poses before it
        self.expansion_local = np.vstack([self.motion, self.after_contact, self.contact, self.precontact])
        #: partial final steps (fractions of ``step``) that let the search end on a target between lattice
        #: points of whole steps
        self.fractions = np.arange(1, PARTIAL_STEPS) / PARTIAL_STEPS
        d = self.precontact[:, None, :2] - self.precontact[None, :, :2]
        #: straight-line distance between the pre-contact poses of two modes (independent of the box pose)
        self.switch_distance = np.hypot(d[..., 0], d[..., 1])


def _band(raster: ObstacleRaster, size: Sequence[float], margin: float, cs: RectCSpace, extra: float
          ) -> RectCSpace | None:
    """Raster map of the rectangle shrunk by everything that makes ``cs`` conservative: the raster's
    half-cell growth, ``cs``'s own growth (twice: the shrunk map grows too) and ``extra``. A pose blocked
    even there surely collides; None when the shrunk rectangle would vanish (then every pose is checked)."""
    shrink = raster.res * math.sqrt(2.0) / 2.0 + 2.0 * cs.grow + extra
    hl, hw = size[0] / 2.0 + margin - shrink, size[1] / 2.0 + margin - shrink
    if min(hl, hw) < 0.02:
        return None
    return RectCSpace(raster, 2.0 * hl, 2.0 * hw, 0.0)


def _exact_in_band(poses: np.ndarray, band: RectCSpace | None, exact,
                   cancel: CancelChecker | None = None) -> np.ndarray:
    """``exact(poses)`` where the shrunk rectangle is raster-free (the band), False elsewhere; ``cancel``
    is polled between the band's map builds and the exact tests."""
    out = np.zeros(len(poses), dtype=bool)
    maybe = np.flatnonzero(band.free(poses)) if band is not None else np.arange(len(poses))
    for a in range(0, len(maybe), EXACT_CHUNK):
        check_cancel(cancel, "push search")
        part = maybe[a:a + EXACT_CHUNK]
        out[part] = exact(poses[part])
    return out


def compose_many(pose: tuple[float, float, float], local: np.ndarray) -> np.ndarray:
    """World poses (N,3) of object-frame poses ``local`` (N,3) for an object at ``pose``
    (:func:`~namo_bt.planning.push_expansion.compose_pose`)."""
    local = np.ascontiguousarray(np.asarray(local, dtype=np.float64).reshape(-1, 3))
    return compose_pose(float(pose[0]), float(pose[1]), float(pose[2]), local)


class PushSearch:
    """Push-path search for one box in one world (rasters of everything except the box)."""

    def __init__(self, size: tuple[float, ...], raster: ObstacleRaster, robot_footprint: tuple[float, float],
                 robot_margin: float, alpha: float, beta: float, gamma: float,
                 params: PushSearchParams | None = None, exact: OccupancyGrid | None = None,
                 cancel: CancelChecker | None = None):
        self.size = size
        self.cancel = cancel                            # polled in the lazy maps (set_cancel replaces it)
        #: a grid of the same obstacles backed by their real polygons: box and robot poses the
        #: (conservative, ~7-10 cm) raster rejects are re-checked on it, so a box that fits a gap with a
        #: centimetre to spare, or a contact pose in a tight pocket, is not lost (box: with
        #: ``exact_box_clearance``; robot: with its margin)
        self.exact = exact
        #: a further test of the poses that only the exact re-check lets through, (N, 3) -> (N,) bool
        #: (the relocation planner's: such a pose must keep its clearance from the boxes that stay put)
        self.box_filter: Callable[[np.ndarray], np.ndarray] | None = None
        self.raster = raster
        self.fp = robot_footprint
        self.margin = robot_margin
        self.alpha, self.beta, self.gamma = alpha, beta, gamma
        self.p = params or PushSearchParams()
        self.table = ModeTable(size, self.p.step, self.p.standoff, self.p.pusher)
        self.robot_cs = RectCSpace(raster, robot_footprint[0], robot_footprint[1], robot_margin)
        check_cancel(cancel, "push search")
        self.box_cs = RectCSpace(raster, size[0], size[1], self.p.box_clearance)
        check_cancel(cancel, "push search")
        #: the exact re-check only where it can change the answer: poses whose rectangle, shrunk by the
        #: raster's whole conservatism, is still raster-free (else the real rectangle surely collides)
        self._robot_band = _band(raster, robot_footprint, robot_margin, self.robot_cs, 0.0)
        self._box_band = _band(raster, size[:2], self.p.box_clearance, self.box_cs,
                               self.p.box_clearance - self.p.exact_box_clearance)
        check_cancel(cancel, "push search")            # each map of this constructor is one long call
        clear = distance_transform(~raster.occ, cancel, "push search") * raster.res
        # optimistic for the heuristic: the raster grows obstacles by up to a cell diagonal
        slack = 1.5 * raster.res if exact is not None else 0.0
        self.box_disc_free = clear + slack > min(size[0], size[1]) / 2.0
        self.robot_disc = min(robot_footprint) / 2.0 + robot_margin
        self.robot_disc_free = clear > self.robot_disc
        #: least raster clearance of a cell the robot's centre may stand on: the bare footprint's inscribed
        #: disc less the raster's growth of obstacles (a robot inside its margin is legal at a route's ends;
        #: between them a route keeps the margin too, see :meth:`approachable_modes`)
        self.robot_pass_radius = min(robot_footprint) / 2.0 - (raster.res * math.sqrt(2.0) / 2.0 if exact is not None
                                                               else 0.0)
        hl, hw = size[0] / 2.0, size[1] / 2.0
        off = self.robot_disc / math.sqrt(2.0) + 0.05
        #: object-frame waypoints the robot passes around each corner when it changes faces
        self.corner_points = {k: (sx * (hl + off), sy * (hw + off)) for k, (sx, sy) in _CORNERS.items()}
        self._geo: np.ndarray | None = None
        #: recent geodesic fields by (goal cell, limit): a target is searched again with a banned switch or
        #: a tighter tolerance, and the field depends on its cell only (read-only arrays)
        self._geo_fields: dict[tuple[int, int, float], np.ndarray] = {}
        self._graph = None
        self._geo_flat: tuple | None = None
        #: verdicts of expanded box poses, shared by the searches of this box (see EXPANDED_KEPT)
        self._expanded: dict[tuple[float, float, float], _Expanded] = {}
        #: the fixed obstacles that hold a box pushed off-centre along them (None: no slides; see
        #: :mod:`~namo_bt.planning.wall_slide`), and the modes' slides; set before the first search (the
        #: expansions kept above hold its answers)
        self.wall_hold: WallHold | None = None
        self.slides = slide_table(size, [m.face for m in self.table.modes], self.table.motion, self.table.contact,
                                  self.p.step)
        #: whether any mode turns the box (centre-only pushers cannot: their plans keep the box heading)
        self.can_turn = bool(np.max(np.abs(self.table.motion[:, 2])) > 1e-9)
        self.max_dtheta = float(np.max(np.abs(self.table.motion[:, 2]))) or 1e-6
        self.min_travel = float(np.min(np.hypot(self.table.motion[:, 0], self.table.motion[:, 1])))

    def set_cancel(self, cancel: CancelChecker | None) -> None:
        """Poll ``cancel`` in the lazy map builds too (the search itself gets it as an argument)."""
        self.cancel = cancel
        for cs in (self.robot_cs, self.box_cs, self._robot_band, self._box_band):
            if cs is not None:
                cs.cancel = cancel

    # --- feasibility of robot configurations ---------------------------------------------------------
    def robot_free(self, poses: np.ndarray) -> np.ndarray:
        free = self.robot_cs.free(poses)
        if self.exact is not None and not free.all():
            poses = np.atleast_2d(poses)
            todo = np.flatnonzero(~free)
            free[todo] = self._exact_robot(poses[todo])
        return free

    def _exact_robot(self, poses: np.ndarray) -> np.ndarray:
        """Exact verdicts for raster-blocked robot poses (those outside the band stay blocked)."""
        return _exact_in_band(poses, self._robot_band, lambda p: self.exact.poses_free(p, self.fp, self.margin),
                              self.cancel)

    def _expansion(self, q: tuple[float, float, float], allp: np.ndarray, n_modes: int
                   ) -> tuple[_Expanded, np.ndarray]:
        """The verdicts kept for box pose ``q`` (``allp``: its expansion's box and robot poses), made now
        when no earlier search expanded it, and the expansion's poses with the slides along a wall in place
        of the held modes' turns. Every verdict is a function of q alone, so a search sees the same answers
        whether they are recalled or made."""
        rec = self._expanded.get(q)
        if rec is not None:
            return rec, (allp if rec.slid is None else rec.slid)
        held = self.wall_hold.held(q, self.slides) if self.wall_hold is not None else None
        if held is not None and held.any():
            allp = self._slid(q, allp, held, n_modes)
        else:
            held = None
        free = self.robot_cs.free(allp[n_modes:])
        known = free.copy() if self.exact is not None else np.ones(len(free), dtype=bool)
        rec = _Expanded(self.box_free(allp[:n_modes]), free, known, {}, held, allp if held is not None else None)
        if len(self._expanded) < EXPANDED_KEPT:
            self._expanded[q] = rec
        return rec, allp

    def _slid(self, q: tuple[float, float, float], allp: np.ndarray, held: np.ndarray, n_modes: int) -> np.ndarray:
        """``allp`` with the held modes' box pose and contact pose after the step replaced by the slide's."""
        rows = np.flatnonzero(held)
        out = allp.copy()
        out[rows] = compose_pose(q[0], q[1], q[2], np.ascontiguousarray(self.slides.motion[rows]))
        out[n_modes + rows] = compose_pose(q[0], q[1], q[2], np.ascontiguousarray(self.slides.after_contact[rows]))
        return out

    def _robot_free_where_needed(self, rec: _Expanded, poses: np.ndarray, after_needed: np.ndarray,
                                 switch_needed: np.ndarray | None) -> np.ndarray:
        """:meth:`robot_free` of one expansion's robot poses (contact after each step, then contact and
        pre-contact before it), with the exact re-check only where the answer matters and was not made
        before: modes whose box step is free, and for the poses before the step only modes that switch.
        Entries not needed keep whatever verdict ``rec`` holds (the caller never reads them)."""
        if rec.robot_known.all():
            return rec.robot_free
        n = len(after_needed)
        need = np.zeros(len(poses), dtype=bool)
        need[:n] = after_needed
        if switch_needed is not None:
            need[n:2 * n] = switch_needed
            need[2 * n:] = switch_needed
        todo = np.flatnonzero(need & ~rec.robot_known)
        if len(todo):
            rec.robot_free[todo] = self._exact_robot(poses[todo])
            rec.robot_known[todo] = True
        return rec.robot_free

    def box_free(self, poses: np.ndarray) -> np.ndarray:
        """Box poses clear of everything: raster-free ones (the raster keeps ``box_clearance``), or those the
        exact re-check lets nearer (``exact_box_clearance``) that ``box_filter`` also passes."""
        free = self.box_cs.free(poses)
        if self.exact is not None and not free.all():
            poses = np.atleast_2d(poses)
            todo = np.flatnonzero(~free)
            near = _exact_in_band(poses[todo], self._box_band, lambda p: self.exact.poses_free(
                p, self.size[:2], self.p.exact_box_clearance), self.cancel)
            if self.box_filter is not None and near.any():
                kept = np.flatnonzero(near)
                near[kept] = self.box_filter(poses[todo[kept]])
            free[todo] = near
        return free

    def _cell(self, x: float, y: float) -> tuple[int, int]:
        rs = self.raster
        return (min(max(cell_index(y, rs.bounds[1], rs.res), 0), rs.ny - 1),
                min(max(cell_index(x, rs.bounds[0], rs.res), 0), rs.nx - 1))

    def admissible_modes(self, pose: Pose2) -> list[ContactMode]:
        """Modes whose contact and pre-contact base poses are collision-free with the box at ``pose``."""
        q = pose.as_tuple()
        ok = self.robot_free(compose_many(q, self.table.contact)) & self.robot_free(
            compose_many(q, self.table.precontact))
        return [m for m, good in zip(self.table.modes, ok, strict=False) if good]

    def precontact_pose(self, pose: Pose2, mode: ContactMode) -> Pose2:
        return self.p.pusher.contact_pose(pose, self.size, mode, self.p.standoff)

    def switch_plausible(self, q: tuple[float, float, float], face_a: str, face_b: str) -> bool:
        """Cheap, optimistic test that the robot can walk around the box from face_a to face_b: the corner
        waypoints on at least one way round are free for the robot's inscribed disc."""
        if face_a == face_b:
            return True
        c, s = math.cos(q[2]), math.sin(q[2])

        def free(corner: str) -> bool:
            lx, ly = self.corner_points[corner]
            i, j = self._cell(q[0] + c * lx - s * ly, q[1] + s * lx + c * ly)
            return bool(self.robot_disc_free[i, j])

        for way in _WAYS[(face_a, face_b)]:
            if all(free(k) for k in way):
                return True
        return False

    def approachable_modes(self, occ: np.ndarray, robot_pose: Pose2, box_pose: Pose2) -> np.ndarray:
        """(M,) bool: modes whose pre-contact pose the robot can reach (:mod:`~namo_bt.planning.robot_reach`).

        ``occ``: raster (the search's grid) of the world *with* the box. Optimistic: it only rules out faces
        behind walls, other boxes or gaps that no route keeping the margin passes; the navigation check
        decides the rest. All modes when the robot's own cell is not free (nothing can be ruled out).
        """
        clear = distance_transform(~occ, self.cancel, "push search") * self.raster.res
        region = reachable_region(clear, self._cell(robot_pose.x, robot_pose.y), self.robot_pass_radius,
                                  self.margin, reach_cells(self.raster.res))
        pre = compose_many(box_pose.as_tuple(), self.table.precontact)
        if region is None:
            return np.ones(len(pre), dtype=bool)
        return np.array([bool(region[self._cell(x, y)]) for x, y, _ in pre], dtype=bool)

    # --- search --------------------------------------------------------------------------------------
    def heuristic(self, q: tuple[float, float, float], goal: Pose2) -> float:
        return float(self.heuristic_many(np.array([q], dtype=float), goal)[0])

    def heuristic_many(self, qs: np.ndarray, goal: Pose2) -> np.ndarray:
        """Vectorised :meth:`heuristic` for (N, 3) box poses (compiled:
        :func:`~namo_bt.planning.push_expansion.box_heuristic`)."""
        qs = np.ascontiguousarray(np.asarray(qs, dtype=np.float64).reshape(-1, 3))
        return box_heuristic(qs, len(qs), *self._heuristic_args(goal))

    def _heuristic_args(self, goal: Pose2) -> tuple:
        """:func:`~namo_bt.planning.push_expansion.box_heuristic`'s arguments after the poses, for ``goal``
        and the current geodesic field (none: the straight distance)."""
        if self._geo is not None:
            lower, penalty = self._geo_terms()
        else:
            lower = penalty = np.zeros(1)
        rs = self.raster
        return (goal.x, goal.y, goal.yaw, self.alpha, self.min_travel / self.max_dtheta, self._geo is not None,
                lower, penalty, float(rs.bounds[0]), float(rs.bounds[1]), float(rs.res), rs.nx, rs.ny)

    def _geo_terms(self) -> tuple[np.ndarray, np.ndarray]:
        """Flat lookup tables of the geodesic field: lower bound (geodesic - 1.5 cells, -inf where
        unreachable) and penalty (100 m where unreachable), so the heuristic needs no branches."""
        geo = self._geo
        if self._geo_flat is None or self._geo_flat[0] is not geo:
            fin = np.isfinite(geo)
            lower = np.where(fin, geo - self.raster.res * 1.5, -np.inf).ravel()
            penalty = np.where(fin, 0.0, 100.0).ravel()
            self._geo_flat = (geo, lower, penalty)
        return self._geo_flat[1], self._geo_flat[2]

    def _geodesic_graph(self):
        """Cell graph of :attr:`box_disc_free` (built once per search object; only the source changes)."""
        if self._graph is None:
            self._graph = cell_graph(self.box_disc_free, self.raster.res, self.cancel)
        return self._graph

    def geodesic_to(self, goal: Pose2, limit: float = math.inf) -> np.ndarray:
        """Distance field (m) for the box centre to ``goal`` around obstacles (optimistic: inscribed disc),
        inf beyond ``limit``. A goal cell that is not free itself is entered from its free neighbours."""
        free = self.box_disc_free
        ny, nx = free.shape
        gi, gj = self._cell(goal.x, goal.y)
        known = self._geo_fields.get((gi, gj, limit))
        if known is not None:
            return known
        sources = [(gi, gj)] if free[gi, gj] else [
            (i, j) for i in range(max(0, gi - 1), min(ny, gi + 2)) for j in range(max(0, gj - 1), min(nx, gj + 2))
            if free[i, j]]
        out = np.full((ny, nx), np.inf)
        if sources:
            d = shortest_distances(self._geodesic_graph(), [i * nx + j for i, j in sources], limit, self.cancel,
                                   "push search")
            out = d.reshape(ny, nx)
        out[gi, gj] = 0.0
        out.flags.writeable = False
        if len(self._geo_fields) >= GEODESIC_FIELDS_KEPT:
            del self._geo_fields[next(iter(self._geo_fields))]
        self._geo_fields[(gi, gj, limit)] = out
        return out

    def search(self, start: Pose2, goal: Pose2, robot_pose: Pose2 | None = None,
               banned_switches: Sequence[tuple[float, float, str]] = (),
               approachable: np.ndarray | None = None, cancel: CancelChecker | None = None,
               tolerance: tuple[float, float] | None = None) -> PushPlan | PushSearchFailure:
        """Weighted A* from ``start`` to within tolerance of ``goal``. ``approachable``: (M,) bool, modes
        the robot can reach first (see :meth:`approachable_modes`). ``tolerance``: (m, rad) instead of the
        parameters' ``pos_tol``/``yaw_tol`` (a tighter one where a few centimetres off the target matter).

        ``banned_switches``: (x, y, face) — no switch to ``face`` with the box within BAN_RADIUS of (x, y)
        (switches that the navigation check found unreachable; the search is re-run lazily without them).
        Near the goal a last, partial step of the current mode may end the push exactly on the target.
        The search is bounded by its expansion budget only, so its answer depends on the inputs alone.
        ``cancel`` is polled every CANCEL_CHECK_EVERY expansions (:class:`~namo_bt.planning.cancel.PlanningCancelled`).
        """
        p = self.p if tolerance is None else replace(self.p, pos_tol=tolerance[0], yaw_tol=tolerance[1])
        if not self.can_turn and abs(wrap_angle(goal.yaw - start.yaw)) > p.yaw_tol:
            return PushSearchFailure("cannot_turn", 0)
        tab = self.table
        modes = tab.modes
        n_modes = len(modes)
        q0 = start.as_tuple()
        start_ok = self.robot_free(compose_many(q0, np.vstack([tab.contact, tab.precontact])))
        start_ok = start_ok[:n_modes] & start_ok[n_modes:]
        if not start_ok.any():
            return PushSearchFailure("no_contact_space", 0)
        if approachable is not None:
            start_ok &= approachable
            if not start_ok.any():
                return PushSearchFailure("not_approachable", 0)
        dist0 = start.distance_to(goal)
        check_cancel(cancel, "push search")
        self._geo = self.geodesic_to(goal, limit=GEODESIC_LIMIT_FACTOR * dist0 + GEODESIC_LIMIT_PAD)
        check_cancel(cancel, "push search")             # (the geodesic field is one Dijkstra call)
        budget = min(p.max_expansions, 120 + p.budget_per_metre * dist0)
        si, sj = self._cell(start.x, start.y)
        if not math.isfinite(self._geo[si, sj]):
            return PushSearchFailure("unreachable", 0)
        approach_est = np.zeros(n_modes)
        if robot_pose is not None:
            pre0 = compose_many(q0, tab.precontact)
            approach_est = np.hypot(pre0[:, 0] - robot_pose.x, pre0[:, 1] - robot_pose.y)
        local_all = np.ascontiguousarray(tab.expansion_local, dtype=float)
        heuristic_args = self._heuristic_args(goal)
        max_step = float(np.max(np.hypot(tab.motion[:, 0], tab.motion[:, 1])))
        inv_xy, inv_yaw = 1.0 / p.lattice_xy, 1.0 / p.lattice_yaw
        faces = [m.face for m in modes]
        face_index = tab.face_index.tolist()
        arange = np.arange(n_modes)

        def key(q: tuple[float, float, float], m: int) -> tuple[int, int, int, int]:
            face = -1 if m < 0 else face_index[m]   # states differ by face, not by anchor (fewer duplicates)
            return (round(q[0] * inv_xy), round(q[1] * inv_xy), round(q[2] * inv_yaw), face)

        # node: (pose tuple, mode index or -1); parents stored by key
        open_heap: list[tuple[float, float, int, tuple, int]] = []
        counter = 0
        best_g: dict[tuple, float] = {}
        parent: dict[tuple, tuple | None] = {}
        state: dict[tuple, tuple[tuple[float, float, float], int]] = {}
        k0 = key(q0, -1)
        best_g[k0] = 0.0
        parent[k0] = None
        state[k0] = (q0, -1)
        heapq.heappush(open_heap, (p.heuristic_weight * self.heuristic(q0, goal), 0.0, counter, k0, -1))
        closed: set = set()
        expansions = 0
        while open_heap:
            _, g, _, k, _ = heapq.heappop(open_heap)
            if k in closed:
                continue
            closed.add(k)
            q, m_prev = state[k]
            if (math.hypot(goal.x - q[0], goal.y - q[1]) <= p.pos_tol
                    and abs(wrap_angle(goal.yaw - q[2])) <= p.yaw_tol and m_prev >= 0):
                return self._reconstruct(k, parent, state, g, expansions)
            expansions += 1
            if expansions > budget:
                return PushSearchFailure("budget", expansions)
            if cancel is not None and expansions % CANCEL_CHECK_EVERY == 0:
                check_cancel(cancel, "push search")
            rec, allp = self._expansion(q, compose_pose(q[0], q[1], q[2], local_all), n_modes)
            nxt = allp[:n_modes]                                           # (M,3) object poses
            ok = rec.box_ok.copy()
            same = arange == m_prev
            rob = self._robot_free_where_needed(rec, allp[n_modes:], ok, ok & ~same if m_prev >= 0 else None)
            if m_prev < 0:
                ok &= start_ok & rob[:n_modes]
            else:
                # switching needs the new mode's contact and pre-contact poses free at q
                ok &= rob[:n_modes] & (same | (rob[n_modes:2 * n_modes] & rob[2 * n_modes:]))
            if math.hypot(goal.x - q[0], goal.y - q[1]) < max_step + p.pos_tol:
                partial = self._partial_step(q, m_prev, start_ok, goal, p, rec.held)
                if partial is not None:
                    mi, qn = partial
                    cost = self.alpha * math.hypot(qn[0] - q[0], qn[1] - q[1])
                    if m_prev < 0:
                        cost += self.gamma * approach_est[mi]
                    kn = ("partial",) + key(qn, mi)
                    gn = g + cost
                    if gn < best_g.get(kn, math.inf):
                        best_g[kn] = gn
                        parent[kn] = k
                        state[kn] = (qn, mi)
                        counter += 1
                        heapq.heappush(open_heap, (gn, gn, counter, kn, mi))
            if not ok.any():
                continue
            idx = np.flatnonzero(ok)
            step_len = np.hypot(nxt[idx, 0] - q[0], nxt[idx, 1] - q[1])
            h_all = box_heuristic(allp, n_modes, *heuristic_args)[idx]
            plausible = rec.plausible
            face_prev = faces[m_prev] if m_prev >= 0 else ""
            for mi, sl, hn, qx, qy, qt in zip(idx.tolist(), step_len.tolist(), h_all.tolist(),
                                              nxt[idx, 0].tolist(), nxt[idx, 1].tolist(), nxt[idx, 2].tolist(),
                                              strict=True):
                cost = self.alpha * sl
                if m_prev < 0:
                    cost += self.gamma * approach_est[mi]
                elif mi != m_prev:
                    face = faces[mi]
                    if banned_switches and any(
                            f == face and math.hypot(q[0] - bx, q[1] - by) < BAN_RADIUS
                            for bx, by, f in banned_switches):
                        continue
                    good = plausible.get((face_prev, face))
                    if good is None:
                        good = plausible[(face_prev, face)] = self.switch_plausible(q, face_prev, face)
                    if not good:
                        continue
                    cost += self.beta + self.gamma * 1.3 * tab.switch_distance[m_prev, mi]
                qn = (qx, qy, qt)
                kn = key(qn, mi)
                gn = g + cost
                if kn in closed or gn >= best_g.get(kn, math.inf):
                    continue
                best_g[kn] = gn
                parent[kn] = k
                state[kn] = (qn, mi)
                counter += 1
                heapq.heappush(open_heap, (gn + p.heuristic_weight * hn, gn, counter, kn, mi))
        return PushSearchFailure("exhausted", expansions)

    def _partial_step(self, q: tuple[float, float, float], m_prev: int, start_ok: np.ndarray, goal: Pose2,
                      p: PushSearchParams, held: np.ndarray | None = None
                      ) -> tuple[int, tuple[float, float, float]] | None:
        """A shorter last step that ends within tolerance of ``goal`` (current mode, or a first mode), the
        one ending closest (the table's fractions of a step, and per mode the fraction that ends nearest the
        goal); its box and contact poses are checked like a whole step (``held``: the modes that slide along
        a wall at q). None if there is none."""
        tab = self.table
        cand = [m_prev] if m_prev >= 0 else [int(m) for m in np.flatnonzero(start_ok)]
        motion = tab.motion if held is None else np.where(held[:, None], self.slides.motion, tab.motion)
        # the table's fractions, and per mode the one whose straight displacement ends nearest the goal (a
        # target where a push is stopped lies between the table's fractions, at the limit of the free ones)
        fr = np.broadcast_to(np.append(tab.fractions, 0.0), (len(cand), len(tab.fractions) + 1)).copy()
        whole = compose_many(q, motion[cand])
        dx, dy = whole[:, 0] - q[0], whole[:, 1] - q[1]
        reach = dx * dx + dy * dy
        # (never shorter than the table's shortest fraction: no step of zero length)
        fr[:, -1] = np.clip(((goal.x - q[0]) * dx + (goal.y - q[1]) * dy) / np.maximum(reach, 1e-12),
                            tab.fractions[0], 1.0)
        local = (fr[:, :, None] * motion[cand][:, None, :]).reshape(-1, 3)
        poses = compose_many(q, local)
        err = np.hypot(poses[:, 0] - goal.x, poses[:, 1] - goal.y)
        yaw_err = np.abs(np.mod(poses[:, 2] - goal.yaw + math.pi, 2.0 * math.pi) - math.pi)
        within = np.flatnonzero((err <= p.pos_tol) & (yaw_err <= p.yaw_tol))
        if len(within) == 0:
            return None
        order = within[np.argsort(err[within], kind="stable")]
        for k in order[:3].tolist():
            mi = cand[k // fr.shape[1]]
            qn = poses[k]
            if self.box_free(qn[None, :])[0] and self.robot_free(
                    compose_many(tuple(qn), tab.contact[mi][None, :]))[0]:
                return mi, (float(qn[0]), float(qn[1]), float(qn[2]))
        return None

    def _reconstruct(self, k: tuple, parent: dict, state: dict, g: float, expansions: int) -> PushPlan:
        chain = []
        while k is not None:
            chain.append(state[k])
            k = parent[k]
        chain.reverse()
        poses = [Pose2(*q) for q, _ in chain]
        modes = [self.table.modes[m] for _, m in chain[1:]]
        return PushPlan(poses, modes, g, expansions)


def compose_many_rows(poses: np.ndarray, local: np.ndarray) -> np.ndarray:
    """Row-wise composition: world pose of local[i] for an object at poses[i] (both (N,3))."""
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    out = np.empty_like(poses)
    out[:, 0] = poses[:, 0] + c * local[:, 0] - s * local[:, 1]
    out[:, 1] = poses[:, 1] + s * local[:, 0] + c * local[:, 1]
    out[:, 2] = (poses[:, 2] + local[:, 2] + math.pi) % (2 * math.pi) - math.pi
    return out
