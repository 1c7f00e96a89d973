"""Hybrid A* for a tracked base that drives forward/backward and turns in place.

Search states lie on a lattice anchored at the start pose: positions ``start + lattice * (i, j)`` and 16
headings whose directions are lattice vectors ((1,0), (2,1), (1,1), (1,2), ...), so straight moves land
exactly on lattice points and every state is reached again exactly (no bin pruning that could miss a
narrow gap). Motion primitives: straight forward/backward by about ``step`` and in-place rotation to the
next heading. The continuous part: an analytic rotate-straight-rotate shot to the *exact* goal pose is
tried from nodes near the goal (and periodically from all nodes), and the found path is shortcut into
any-angle straight segments joined by in-place rotations.

An off-lattice start yaw may also drive straight along itself first (``PRE_STEP`` anchors, each the root
of its own lattice), so a robot that cannot turn where it stands (right after a push) backs up first.
Two passes: a coarse lattice (0.1 m, capped expansions) and, if it fails, a fine one (0.05 m) that
threads passages only a few centimetres wider than the footprint. Both are bounded by expansion budgets,
never by the clock (the time limit is only a safety net), so a query's answer depends on its inputs alone.
Near the goal the analytic shot may also enter the goal straight along its heading (``GOAL_LEADS``), for
goals that leave no room to turn. A pass that runs out of lattice, or the last pass running out of budget,
is followed by the orientation-aware proof of :mod:`namo_bt.planning.pose_space`.

Heuristic: 2-D Dijkstra distance to the goal on a coarse grid of cells that can hold the footprint's
centre (clearance >= half the footprint's short side). Before searching, the same condition on the fine
grid (:func:`~namo_bt.planning.grid.centre_connected`) proves ``no_path`` at once for enclosed goals and
passages narrower than the footprint.

Every motion is collision-checked by sampling it at the same density that
:meth:`~namo_bt.planning.grid.OccupancyGrid.path_free` uses, and the returned poses are exactly the checked
samples, so the returned path always passes ``path_free``.
"""

from __future__ import annotations

import heapq
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from namo_bt.geometry import Pose2, wrap_angle
from namo_bt.planning.cancel import CancelChecker, check_cancel
from namo_bt.planning.geodesic import shortest_distances
from namo_bt.planning.grid import MAX_ROT_STEP, OccupancyGrid, cell_graph, centre_connected
from namo_bt.planning.path_smoothing import Linker, tighten
from namo_bt.planning.pose_space import known_disconnected, pose_space_connected
from namo_bt.planning.ties import cell_index

#: Lattice heading directions (counter-clockwise from +x), 16 of them.
DIRECTIONS = (
    (1, 0), (2, 1), (1, 1), (1, 2), (0, 1), (-1, 2), (-1, 1), (-2, 1),
    (-1, 0), (-2, -1), (-1, -1), (-1, -2), (0, -1), (1, -2), (1, -1), (2, -1),
)
HEADINGS = np.array([math.atan2(dy, dx) for dx, dy in DIRECTIONS])
#: Spacing of straight-motion samples (m): also the output density along straight segments.
STRAIGHT_SAMPLE = 0.1
_EMPTY = np.zeros((0, 3))
_EMPTY.flags.writeable = False
#: Distances (m) before the goal, along its heading, from which an analytic shot may drive straight in.
GOAL_LEADS = (0.3, 0.6, 1.0)
NO_POSE_PATH = ("the goal is not reachable: no collision-free sequence of footprint poses (position and "
                "heading) connects start and goal")
#: Default expansion budget of the fine pass.
FINE_BUDGET = 2500
#: Expansions between two polls of the caller's cancel checker (an expansion costs ~0.1-0.5 ms, up to
#: ~6 ms with exact checks on a large map: 16 of them once ran 94 ms without a poll).
CANCEL_CHECK_EVERY = 4
#: Successor verdicts remembered per grid (see :meth:`HybridAStar.search`).
SUCC_CACHE_LIMIT = 20_000
#: Straight steps along an off-lattice start yaw (m) and how many of them either way.
PRE_STEP = 0.2
MAX_PRE_STEPS = 4
#: A start yaw this near a lattice heading starts on it (after a turn by at most this much where it stands):
#: a robot whose yaw is 0.01 deg off (a contact pose of a box turned by that, a simulator's report) gets
#: the same search, and the same path, as one on the heading, instead of the off-lattice start's.
YAW_SNAP = math.radians(0.2)
#: In an off-lattice start's search, f values (and g values of two ways to one node) closer than this
#: are equal: nominally equal costs reached in another order differ only in float rounding.
F_TIE = 1e-6
G_TIE = 1e-6


@dataclass(frozen=True)
class SearchConfig:
    """Tuning of one search pass."""

    lattice: float = 0.1            # lattice spacing (m)
    step: float = 0.4               # target length of a straight primitive (m)
    heuristic_resolution: float = 0.2
    heuristic_weight: float = 1.6   # weighted A*: > 1 trades optimality for speed; shortcutting recovers
    rotation_cost: float = 0.1      # cost per radian of in-place rotation (m-equivalent)
    reverse_factor: float = 1.05    # driving backwards costs slightly more (prefer forward when equal)
    shot_every: int = 5             # try the analytic shot from every n-th expanded node ...
    shot_radius: float = 1.5        # ... and from every node within this heuristic distance of the goal
    max_expansions: int = 0         # > 0: give up this pass after so many expansions (next pass takes over)


#: Fast pass; capped so that a query it cannot solve quickly falls through to the fine pass.
COARSE = SearchConfig(max_expansions=1500)
#: Fine lattice: threads passages only a few centimetres wider than the footprint, at any lattice heading.
#: Its expansion budget (not the wall clock) ends a search that cannot finish, so answers are reproducible.
FINE = SearchConfig(lattice=0.05, step=0.15, heuristic_weight=1.3, max_expansions=FINE_BUDGET)


@dataclass
class SearchOutcome:
    status: str                         # ok | no_path | timeout | invalid_start | invalid_goal
    poses: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    expansions: int = 0
    reason: str = ""


class _Template:
    """Successor motions of one heading: (di, dj, new heading, cost, n samples, anchor step) and samples
    relative to the node position (yaw absolute), concatenated so they are checked in one call."""

    __slots__ = ("succ", "samples", "starts", "ends", "spans")

    def __init__(self, succ: list[tuple[int, int, int, float, int, int]], samples: np.ndarray):
        self.succ = succ
        counts = np.array([c[4] for c in succ])
        self.ends = np.cumsum(counts)
        self.starts = self.ends - counts
        #: (start, end) of each successor's samples as Python ints (the expansion loop slices with them)
        self.spans = list(zip(self.starts.tolist(), self.ends.tolist(), strict=True))
        self.samples = samples


#: Successor templates per (search config, rotation sample step); they only depend on these.
_TEMPLATES: dict[tuple, list[_Template]] = {}


class _Deadline(Exception):
    pass


class _Motion:
    """Samples (poses after the start of the motion, end included) and cost of one primitive or shot."""

    __slots__ = ("samples", "cost")

    def __init__(self, samples: np.ndarray, cost: float):
        self.samples = samples
        self.cost = cost


def rotation_samples(x: float, y: float, yaw0: float, delta: float, rot_step: float) -> np.ndarray:
    """In-place rotation by signed ``delta`` sampled every <= rot_step (start excluded, end included)."""
    if abs(delta) <= 1e-12:
        return _EMPTY
    n = max(1, math.ceil(abs(delta) / rot_step - 1e-9))
    out = np.empty((n, 3))
    out[:, 0] = x
    out[:, 1] = y
    out[:, 2] = np.mod(yaw0 + delta * (np.arange(1, n + 1) / n) + math.pi, 2.0 * math.pi) - math.pi
    return out


def straight_samples(x0: float, y0: float, x1: float, y1: float, yaw: float) -> np.ndarray:
    """Straight drive from (x0, y0) to (x1, y1) at fixed yaw, every <= STRAIGHT_SAMPLE (end included)."""
    d = math.hypot(x1 - x0, y1 - y0)
    if d <= 1e-12:
        return _EMPTY
    n = max(1, math.ceil(d / STRAIGHT_SAMPLE - 1e-9))
    f = np.arange(1, n + 1) / n
    out = np.empty((n, 3))
    out[:, 0] = x0 + (x1 - x0) * f
    out[:, 1] = y0 + (y1 - y0) * f
    out[:, 2] = yaw
    return out


class Heuristic:
    """Coarse 2-D distance-to-goal field over cells that can hold the footprint's centre."""

    def __init__(self, grid: OccupancyGrid, goal: Pose2, minor_half: float, resolution: float,
                 cancel: CancelChecker | None = None):
        res = grid.resolution
        self.f = max(1, round(resolution / res))
        self.cell = self.f * res
        self.xmin, self.ymin = grid.bounds[0], grid.bounds[1]
        fine = grid.clearance_free_mask(minor_half)
        ny, nx = fine.shape
        cy, cx = math.ceil(ny / self.f), math.ceil(nx / self.f)
        padded = np.zeros((cy * self.f, cx * self.f), dtype=bool)
        padded[:ny, :nx] = fine
        passable = padded.reshape(cy, self.f, cx, self.f).any(axis=(1, 3))
        self.shape = (cy, cx)
        gi, gj = self._cell(goal.x, goal.y)
        self.dist = np.full((cy, cx), np.inf)
        #: the field as nested lists: the searches read it one value at a time, and a numpy scalar read
        #: (and arithmetic on numpy floats) costs several times a list's (same float64 values)
        self.rows: list[list[float]] = self.dist.tolist()
        if not (0 <= gi < cy and 0 <= gj < cx):
            return
        passable[gi, gj] = True
        graph = cell_graph(passable, self.cell)
        d = shortest_distances(graph, gi * cx + gj, cancel=cancel, where="Hybrid A* heuristic")
        self.dist = d.reshape(cy, cx)
        self.rows = self.dist.tolist()
        self.gx, self.gy = goal.x, goal.y

    def _cell(self, x: float, y: float) -> tuple[int, int]:
        # rounded first (ties.cell_index): lattice nodes of a start on round coordinates lie on cell
        # borders, and a start 0.1 mm off would otherwise see other cells (another search)
        return (cell_index(y, self.ymin, self.cell), cell_index(x, self.xmin, self.cell))

    def __call__(self, x: float, y: float) -> float:
        i, j = self._cell(x, y)
        if not (0 <= i < self.shape[0] and 0 <= j < self.shape[1]):
            return math.inf
        d = self.rows[i][j]
        if d == 0.0:
            return math.hypot(x - self.gx, y - self.gy)
        return d

    def interpolated(self, x: float, y: float) -> float:
        """The field read continuously: bilinear between cell centres, never below the straight distance
        to the goal, so a point 0.5 mm off gets a value about 0.5 mm off (read per cell, a point near a
        cell border sees the neighbour's value, up to 0.3 m away). A corner across a wall (more than one
        diagonal step above the least corner, or unreachable) counts as that step, so the far side's
        distance does not bleed through the wall; a point in a cell the footprint's centre cannot reach
        is infinite."""
        i, j = self._cell(x, y)
        if not (0 <= i < self.shape[0] and 0 <= j < self.shape[1]) or not math.isfinite(self.rows[i][j]):
            return math.inf
        u = (x - self.xmin) / self.cell - 0.5
        v = (y - self.ymin) / self.cell - 0.5
        j0, i0 = math.floor(u), math.floor(v)
        fu, fv = u - j0, v - i0
        cy, cx = self.shape
        j0, j1 = min(max(j0, 0), cx - 1), min(max(j0 + 1, 0), cx - 1)
        i0, i1 = min(max(i0, 0), cy - 1), min(max(i0 + 1, 0), cy - 1)
        r0, r1 = self.rows[i0], self.rows[i1]
        c00, c01, c10, c11 = r0[j0], r0[j1], r1[j0], r1[j1]
        cap = min(c00, c01, c10, c11) + self.cell * math.sqrt(2.0)
        c00, c01, c10, c11 = min(c00, cap), min(c01, cap), min(c10, cap), min(c11, cap)
        value = (1.0 - fv) * ((1.0 - fu) * c00 + fu * c01) + fv * ((1.0 - fu) * c10 + fu * c11)
        return max(value, math.hypot(x - self.gx, y - self.gy))


def heuristic_for(grid: OccupancyGrid, goal: Pose2, minor_half: float, resolution: float,
                  cancel: CancelChecker | None = None) -> Heuristic:
    """Cached :class:`Heuristic` (grids are reused across many queries to the same goal); a cancelled
    build caches nothing."""
    key = ("heuristic", round(goal.x, 6), round(goal.y, 6), round(minor_half, 6), round(resolution, 6))
    h = grid.cache.get(key)
    if h is None:
        h = grid.cache[key] = Heuristic(grid, goal, minor_half, resolution, cancel)
    return h


class HybridAStar:
    """One query: start -> goal for a footprint + margin on a grid, within a deadline."""

    def __init__(self, grid: OccupancyGrid, start: Pose2, goal: Pose2, footprint: tuple[float, float],
                 margin: float, deadline: float, cancel: CancelChecker | None = None):
        self.grid = grid
        self.cancel = cancel
        self._polls = 0
        self.start = start
        self.goal = goal
        self.footprint = footprint
        self.margin = margin
        self.deadline = deadline
        shp = grid.shape_for(footprint, margin)
        self.rot_step = min(MAX_ROT_STEP, grid.resolution / shp.corner_radius)
        self.minor = shp.minor
        #: per goal-side point (the goal, the lead-in points): free flags of a ring of headings, so an
        #: analytic shot whose last turn there surely collides is dropped before its head is checked
        self._rings: dict[tuple[float, float], list[int]] = {}
        self._ring_n = max(16, math.ceil(2.0 * math.pi / self.rot_step))
        self._lead_lines: dict[tuple[float, float], bool] = {}
        #: cost per radian of the analytic shots' turns: the running pass's (set by :meth:`search`)
        self.rotation_cost = COARSE.rotation_cost
        self.expansions = 0

    # --- collision helpers -------------------------------------------------------------------------
    def free(self, samples: np.ndarray) -> bool:
        return self.grid.all_free(samples, self.footprint, self.margin)

    def check_deadline(self) -> None:
        """The wall-clock safety net, and every CANCEL_CHECK_EVERY calls the caller's cancel checker."""
        if time.perf_counter() > self.deadline:
            raise _Deadline
        self._polls += 1
        if self.cancel is not None and self._polls % CANCEL_CHECK_EVERY == 0:
            check_cancel(self.cancel, "Hybrid A*")

    # --- analytic shot -----------------------------------------------------------------------------
    def turn_surely_blocked(self, x: float, y: float, yaw0: float, delta: float) -> bool:
        """True when an in-place turn at a goal-side point (x, y) from ``yaw0`` by ``delta`` sweeps through a
        blocked heading of the point's ring (then it collides whatever the sampling; False: not known)."""
        cum = self._rings.get((x, y))
        n = self._ring_n
        if cum is None:
            poses = np.empty((n, 3))
            poses[:, 0], poses[:, 1] = x, y
            poses[:, 2] = np.arange(n) * (2.0 * math.pi / n) - math.pi
            blocked = ~self.grid.poses_free(poses, self.footprint, self.margin)
            # blocked counts over the ring twice round: any arc is one difference of two entries
            cum = self._rings[(x, y)] = [0, *np.cumsum(np.concatenate([blocked, blocked])).tolist()]
        step = 2.0 * math.pi / n
        lo, hi = sorted(((yaw0 + math.pi) / step, (yaw0 + delta + math.pi) / step))
        a, b = math.ceil(lo - 1e-9), math.floor(hi + 1e-9)
        if b < a:
            return False
        if b - a + 1 >= n:
            return cum[n] > 0
        a0 = a % n
        return cum[a0 + b - a + 1] - cum[a0] > 0

    def lead_line_free(self, vx: float, vy: float) -> bool:
        """Whether the straight lead-in from (vx, vy) to the goal along its heading is free (cached)."""
        free = self._lead_lines.get((vx, vy))
        if free is None:
            goal = self.goal
            free = self._lead_lines[(vx, vy)] = self.free(straight_samples(vx, vy, goal.x, goal.y, goal.yaw))
        return free

    def connect(self, x: float, y: float, yaw: float, tx: float, ty: float, final_yaw: float | None,
                fixed_end: bool = False) -> _Motion | None:
        """Rotate-straight(-rotate) from (x, y, yaw) to (tx, ty[, final_yaw]); None when blocked.

        Drives forward or backward (whichever needs less turning first), turns the short way round and,
        for the final turn only, the long way round when the short one is blocked. ``fixed_end``: (tx, ty)
        is a goal-side point, whose heading ring rules out final turns that surely collide.
        """
        check_cancel(self.cancel, "Hybrid A*")      # a long motion checks hundreds of poses exactly
        d = math.hypot(tx - x, ty - y)
        if d > 1e-9:
            bearing = math.atan2(ty - y, tx - x)
            options = [(wrap_angle(bearing - yaw), bearing), (wrap_angle(bearing + math.pi - yaw),
                                                            wrap_angle(bearing + math.pi))]
            if final_yaw is None:
                options.sort(key=lambda o: abs(o[0]))
            else:
                options.sort(key=lambda o: abs(o[0]) + abs(wrap_angle(final_yaw - o[1])))
        else:
            d = 0.0
            options = [(0.0, yaw)]
        for delta, facing in options:
            fin_delta = wrap_angle(final_yaw - facing) if final_yaw is not None else 0.0
            if fixed_end and self._final_turn(tx, ty, facing, fin_delta) is None:
                continue
            rot = rotation_samples(x, y, yaw, delta, self.rot_step)
            line = straight_samples(x, y, tx, ty, facing) if d > 0 else np.zeros((0, 3))
            fin = rotation_samples(tx, ty, facing, fin_delta, self.rot_step)
            head = np.concatenate([rot, line])
            if not self.free(head):
                continue
            if not self.free(fin):
                if abs(fin_delta) < 1e-9:
                    continue
                fin_delta -= math.copysign(2 * math.pi, fin_delta)
                fin = rotation_samples(tx, ty, facing, fin_delta, self.rot_step)
                if not self.free(fin):
                    continue
            samples = np.concatenate([head, fin])
            if final_yaw is not None and len(samples):
                samples[-1] = (tx, ty, final_yaw)
            return _Motion(samples, d + (abs(delta) + abs(fin_delta)) * self.rotation_cost)
        return None

    def _final_turn(self, tx: float, ty: float, facing: float, fin_delta: float) -> float | None:
        """The final turn at a goal-side point the ring does not rule out: short way, else long way (None:
        both surely collide)."""
        if not self.turn_surely_blocked(tx, ty, facing, fin_delta):
            return fin_delta
        if abs(fin_delta) < 1e-9:
            return None
        long_way = fin_delta - math.copysign(2 * math.pi, fin_delta)
        return None if self.turn_surely_blocked(tx, ty, facing, long_way) else long_way

    def connect_goal(self, x: float, y: float, yaw: float, near: bool) -> tuple[_Motion, tuple | None] | None:
        """Analytic shot to the exact goal pose: rotate-straight-rotate, or (``near`` the goal) via a point on
        the goal's heading line, so a goal that leaves no room to turn (against a wall or a box) is entered
        straight, forwards or backwards. Returns (motion, via pose or None) or None."""
        goal = self.goal
        check_cancel(self.cancel, "Hybrid A*")     # a shot near the goal checks up to a dozen motions
        direct = self.connect(x, y, yaw, goal.x, goal.y, goal.yaw, fixed_end=True)
        if direct is not None or not near:
            return (direct, None) if direct is not None else None
        c, s = math.cos(goal.yaw), math.sin(goal.yaw)
        for d in GOAL_LEADS:
            for sgn in (1.0, -1.0):
                vx, vy = goal.x - sgn * d * c, goal.y - sgn * d * s
                if not self.lead_line_free(vx, vy):
                    continue
                first = self.connect(x, y, yaw, vx, vy, goal.yaw, fixed_end=True)
                if first is None:
                    continue
                line = straight_samples(vx, vy, goal.x, goal.y, goal.yaw)
                samples = np.concatenate([first.samples, line])
                samples[-1] = (goal.x, goal.y, goal.yaw)
                return _Motion(samples, first.cost + d), (vx, vy, goal.yaw)
        return None

    # --- search ------------------------------------------------------------------------------------
    def _templates(self, cfg: SearchConfig) -> list[_Template]:
        key = (cfg, self.rot_step)
        cached = _TEMPLATES.get(key)
        if cached is not None:
            return cached
        lat = cfg.lattice
        out = []
        for hd, (dx, dy) in enumerate(DIRECTIONS):
            yaw = float(HEADINGS[hd])
            succ = []
            parts = []
            for dh in (1, -1):
                hh = (hd + dh) % 16
                delta = wrap_angle(HEADINGS[hh] - yaw)
                rot = rotation_samples(0.0, 0.0, yaw, delta, self.rot_step)
                succ.append((0, 0, hh, abs(delta) * cfg.rotation_cost, len(rot), 0))
                parts.append(rot)
            m = max(1, round(cfg.step / (lat * math.hypot(dx, dy))))
            length = m * lat * math.hypot(dx, dy)
            for sgn in (1, -1):
                di, dj = sgn * m * dx, sgn * m * dy
                line = straight_samples(0.0, 0.0, di * lat, dj * lat, yaw)
                succ.append((di, dj, hd, length * (1.0 if sgn > 0 else cfg.reverse_factor), len(line), 0))
                parts.append(line)
            out.append(_Template(succ, np.concatenate(parts)))
        if len(_TEMPLATES) > 64:
            _TEMPLATES.clear()
        _TEMPLATES[key] = out
        return out

    def search(self, cfg: SearchConfig) -> tuple[str, list[tuple[float, float, float]], list[np.ndarray]]:
        """Run one pass; returns (status, vertex poses, motion samples between vertices)."""
        start, goal = self.start, self.goal
        self.rotation_cost = cfg.rotation_cost
        field_ = heuristic_for(self.grid, goal, self.minor, cfg.heuristic_resolution, self.cancel)
        if not math.isfinite(field_(start.x, start.y)):
            return "no_path", [], []
        lat = cfg.lattice
        templates = self._templates(cfg)
        succ_ok = self.grid.cache.setdefault(("_succ_ok", tuple(self.footprint), self.margin), {})
        # nodes: parallel lists
        nx_: list[float] = [start.x]
        ny_: list[float] = [start.y]
        nyaw: list[float] = [start.yaw]
        nkey: list[tuple[int, int, int, int]] = []
        parent: list[int] = [-1]
        motion: list[np.ndarray | None] = [None]
        g: list[float] = [0.0]
        # key (anchor, i, j, heading): heading -1 = the start yaw, off the lattice headings. Such nodes
        # ("anchors", k pre-steps of PRE_STEP along the start yaw) may also drive straight along the start
        # yaw, so a robot that cannot turn where it stands (e.g. right after a push) backs up first;
        # every anchor roots its own lattice.
        h_start = _lattice_heading(start.yaw, YAW_SNAP)
        #: the turn onto a snapped heading, checked here and prefixed to the root's motions
        snap = None
        if h_start >= 0 and wrap_angle(float(HEADINGS[h_start]) - start.yaw) != 0.0:
            snap = np.array([[start.x, start.y, float(HEADINGS[h_start])]])
            if not self.grid.poses_free(snap, self.footprint, self.margin).all():
                h_start, snap = -1, None
        c0, s0 = math.cos(start.yaw), math.sin(start.yaw)
        heur, rank, g_tie = _open_list_rule(field_, off_lattice=h_start < 0)
        nkey.append((0, 0, 0, h_start))
        best_g = {nkey[0]: 0.0}
        closed: set[tuple[int, int, int, int]] = set()
        heap: list[tuple] = [(rank(cfg.heuristic_weight * heur(start.x, start.y), nkey[0], 0), 0)]
        counter = 1
        pass_expansions = 0
        while heap:
            self.check_deadline()
            if cfg.max_expansions and pass_expansions >= cfg.max_expansions:
                return "capped", [], []
            pass_expansions += 1
            n = heapq.heappop(heap)[-1]
            key = nkey[n]
            if key in closed:
                continue
            closed.add(key)
            self.expansions += 1
            x, y, yaw = nx_[n], ny_[n], nyaw[n]
            hn = heur(x, y)
            every = cfg.shot_every if self.expansions < 200 else 10 * cfg.shot_every   # long searches: rarer
            if hn <= cfg.shot_radius or self.expansions % every == 1:
                shot = self.connect_goal(x, y, yaw, hn <= cfg.shot_radius)
                if shot is not None:
                    return "ok", *self._trace(n, nx_, ny_, nyaw, parent, motion, shot[0].samples, shot[1])
            an, i, j, hd = key
            gn = g[n]
            if hd < 0:   # start yaw between lattice headings: rotate onto the neighbouring ones
                order = np.argsort(HEADINGS)
                k = int(np.searchsorted(HEADINGS[order], yaw))
                succ = []
                parts = []
                for hh in sorted({int(order[k % 16]), int(order[(k - 1) % 16])}):
                    delta = wrap_angle(HEADINGS[hh] - yaw)
                    rot = rotation_samples(0.0, 0.0, yaw, delta, self.rot_step)
                    succ.append((0, 0, hh, abs(delta) * cfg.rotation_cost, len(rot), 0))
                    parts.append(rot)
                for sgn in (1, -1):   # ... or drive on along the start yaw to the next anchor
                    if abs(an + sgn) <= MAX_PRE_STEPS:
                        line = straight_samples(0.0, 0.0, sgn * PRE_STEP * c0, sgn * PRE_STEP * s0, yaw)
                        succ.append((0, 0, -1, PRE_STEP * (1.0 if sgn > 0 else cfg.reverse_factor), len(line),
                                     sgn))
                        parts.append(line)
                tpl = _Template(succ, np.concatenate(parts))
            else:
                tpl = templates[hd]
            samples = tpl.samples + np.array([x, y, 0.0])
            # queries from one start (approaches to many candidate targets) expand the same lattice nodes
            # again: their successor checks are remembered with the grid (a function of grid and samples)
            ck = (samples.tobytes(), tpl.starts.tobytes())
            ok = succ_ok.get(ck)
            if ok is None:
                ok = np.logical_and.reduceat(self.grid.poses_free(samples, self.footprint, self.margin), tpl.starts)
                if len(succ_ok) < SUCC_CACHE_LIMIT:
                    succ_ok[ck] = ok
            for (di, dj, hh, cost, _cnt, dk), valid, (a, b) in zip(tpl.succ, ok.tolist(), tpl.spans, strict=True):
                if not valid:
                    continue
                skey = (an + dk, i + di, j + dj, hh)
                gs = gn + cost
                if skey in closed or gs >= best_g.get(skey, math.inf) - g_tie:
                    continue
                ax = start.x + skey[0] * PRE_STEP * c0
                ay = start.y + skey[0] * PRE_STEP * s0
                sx, sy = ax + skey[1] * lat, ay + skey[2] * lat
                hs = heur(sx, sy)
                if not math.isfinite(hs):
                    continue
                best_g[skey] = gs
                nx_.append(sx)
                ny_.append(sy)
                nyaw.append(float(HEADINGS[hh]) if hh >= 0 else start.yaw)
                nkey.append(skey)
                parent.append(n)
                motion.append(samples[a:b] if snap is None or n else np.concatenate([snap, samples[a:b]]))
                g.append(gs)
                heapq.heappush(heap, (rank(gs + cfg.heuristic_weight * hs, skey, counter), len(nx_) - 1))
                counter += 1
        return "no_path", [], []

    def _trace(self, n, nx_, ny_, nyaw, parent, motion, shot_samples, via=None):
        chain = []
        while n >= 0:
            chain.append(n)
            n = parent[n]
        chain.reverse()
        verts = [(nx_[k], ny_[k], nyaw[k]) for k in chain]
        if via is not None:
            verts.append(via)
        motions = [motion[k] for k in chain[1:]]
        verts.append((self.goal.x, self.goal.y, self.goal.yaw))
        motions.append(shot_samples)
        return verts, motions

    # --- smoothing ---------------------------------------------------------------------------------
    def linker(self) -> Linker:
        """The motions :func:`~namo_bt.planning.path_smoothing.tighten` may shortcut a path with."""
        def link(cur, target, final: bool) -> np.ndarray | None:
            # (connect polls the cancel checker first: a long link checks hundreds of poses exactly)
            m = self.connect(cur[0], cur[1], cur[2], target[0], target[1], target[2] if final else None)
            return None if m is None else m.samples

        def turn(cur, yaw: float) -> np.ndarray | None:
            delta = wrap_angle(yaw - cur[2])
            for d in (delta, delta - math.copysign(2.0 * math.pi, delta)) if abs(delta) > 1e-9 else (0.0,):
                rot = rotation_samples(cur[0], cur[1], cur[2], d, self.rot_step)
                if self.free(rot):
                    return rot
            return None

        return Linker(link, turn, self.cancel)


def _open_list_rule(field_: Heuristic, off_lattice: bool
                    ) -> tuple[Callable[[float, float], float], Callable[[float, tuple, int], tuple], float]:
    """How one search reads the heuristic and orders its open list: (heuristic, order key, g tie).

    A start on a lattice heading puts every node at the start plus lattice multiples, all at the start's
    offset from the cell borders, so the per-cell field is read stably and equal f values go first in,
    first out. The nodes of an off-lattice start (the pre-steps along its yaw root lattices of their own)
    lie anywhere, and some lie within noise of a cell border: for them the field is read interpolated,
    f values within :data:`F_TIE` are equal and go in the order of their lattice keys (which 0.5 mm of
    noise does not move), and a second way to a node replaces the first only when it is more than
    :data:`G_TIE` shorter, so a start 0.5 mm / 0.05 deg off gets the same search and the same route."""
    if not off_lattice:
        return field_, lambda f, _key, counter: (f, counter), 0.0
    return field_.interpolated, lambda f, key, _counter: (round(f / F_TIE), key), G_TIE


def _lattice_heading(yaw: float, tol: float = 1e-9) -> int:
    """The lattice heading within ``tol`` of ``yaw``, or -1."""
    diff = np.abs(np.array([wrap_angle(h - yaw) for h in HEADINGS]))
    k = int(np.argmin(diff))
    return k if diff[k] < tol else -1


def plan_hybrid_astar(grid: OccupancyGrid, start: Pose2, goal: Pose2, footprint: tuple[float, float],
                      margin: float, time_limit: float, configs: tuple[SearchConfig, ...] = (COARSE, FINE),
                      smooth: bool = True, max_expansions: int | None = None,
                      cancel: CancelChecker | None = None) -> SearchOutcome:
    """Full query: validity checks, coarse then fine lattice search, shortcutting.

    The passes are bounded by their expansion budgets (``max_expansions``, when given, caps all passes
    together), so the outcome is a function of the inputs; ``time_limit`` is only a safety net that
    reports ``timeout``. Before the fine pass, :func:`~namo_bt.planning.pose_space.pose_space_connected`
    may prove ``no_path``. ``cancel`` is polled every CANCEL_CHECK_EVERY expansions; once it returns True
    the query raises :class:`~namo_bt.planning.cancel.PlanningCancelled`.
    """
    budget = None if max_expansions is None else max(0, int(max_expansions))
    t0 = time.perf_counter()
    planner = HybridAStar(grid, start, goal, footprint, margin, t0 + time_limit, cancel)
    if not grid.footprint_free(start, footprint, margin):
        return SearchOutcome("invalid_start", reason=f"start pose {start.as_deg_list()} is in collision "
                             "or out of bounds")
    if not grid.footprint_free(goal, footprint, margin):
        return SearchOutcome("invalid_goal", reason=f"goal pose {goal.as_deg_list()} is in collision "
                             "or out of bounds")
    check_cancel(cancel, "Hybrid A*")
    if not centre_connected(grid, start, goal, planner.minor):
        return SearchOutcome("no_path", reason="the goal is not reachable: no free corridor wide enough for the "
                                               "footprint connects start and goal")
    # a proof an earlier query built on this grid answers at once; every pass would end in it (a pass
    # cannot find what the proof excludes), so only the expansions spent before it are saved
    if budget is None and known_disconnected(grid, start, goal, footprint, margin):
        return SearchOutcome("no_path", reason=NO_POSE_PATH)
    try:
        direct = planner.connect(start.x, start.y, start.yaw, goal.x, goal.y, goal.yaw)
        if direct is not None:   # rotate-drive-rotate straight to the goal: no search needed
            poses = np.concatenate([np.array([start.as_tuple()]), direct.samples])
            poses[-1] = goal.as_tuple()
            return SearchOutcome("ok", poses=poses, expansions=0)
        verts: list = []
        motions: list = []
        status = "no_path"
        for k, cfg in enumerate(configs):
            check_cancel(cancel, "Hybrid A*")
            if budget is not None:
                left = budget - planner.expansions
                if left <= 0:
                    status = "capped"
                    break
                cfg = replace(cfg, max_expansions=min(cfg.max_expansions, left) if cfg.max_expansions else left)
            # the pose-space proof (~0.1-0.3 s per grid) only where a dead end is likely: the previous pass
            # ran out of lattice, not of budget (a capped pass gets the proof at the end)
            if (k > 0 and status == "no_path" and budget is None
                    and not pose_space_connected(grid, start, goal, footprint, margin, cancel=cancel)):
                return SearchOutcome("no_path", expansions=planner.expansions, reason=NO_POSE_PATH)
            status, verts, motions = planner.search(cfg)
            if status == "ok":
                break
            if not math.isfinite(heuristic_for(grid, goal, planner.minor, cfg.heuristic_resolution)(
                    start.x, start.y)):
                return SearchOutcome("no_path", expansions=planner.expansions,
                                     reason="the goal is not reachable: no free corridor wide enough for "
                                            "the footprint connects start and goal")
        check_cancel(cancel, "Hybrid A*")
        # an effort-bounded (local) query gets no whole-map proof: its caller only asks "within this effort?"
        if status == "capped" and budget is None and not pose_space_connected(grid, start, goal, footprint, margin,
                                                                                cancel=cancel):
            return SearchOutcome("no_path", expansions=planner.expansions, reason=NO_POSE_PATH)
        if status == "capped":
            return SearchOutcome("timeout", expansions=planner.expansions,
                                 reason=f"search budget exhausted after {planner.expansions} expansions")
        if status != "ok":
            return SearchOutcome("no_path", expansions=planner.expansions,
                                 reason="search exhausted without reaching the goal")
        raw = np.concatenate([np.array([start.as_tuple()])] + [m for m in motions if len(m)])
        poses = tighten(raw, verts, planner.linker()) if smooth else raw
        poses[-1] = goal.as_tuple()
        return SearchOutcome("ok", poses=poses, expansions=planner.expansions)
    except _Deadline:
        return SearchOutcome("timeout", expansions=planner.expansions,
                             reason=f"no path found within the time limit of {time_limit:g} s")

