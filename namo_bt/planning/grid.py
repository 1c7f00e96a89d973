"""Occupancy grid with fast, exact footprint checks for the navigation planners.

A cell is occupied when an obstacle polygon overlaps it with positive area (touching does not count), and
everything outside ``bounds`` counts as occupied. A rectangular footprint (grown by a safety margin) at a
pose is free when it overlaps no occupied cell: the test is exact for squares against a rotated rectangle
(separating axes), so a free footprint on the grid is also free against the original polygons.

Speed: most poses are decided by a distance-transform filter (discs covering the rectangle against the
distance to the nearest occupied cell); only poses near obstacles fall back to the exact per-cell test.
No shapely in the query path; shapely is only used to rasterise non-convex polygons.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
import shapely
from scipy import ndimage
from scipy.sparse import csr_matrix
from shapely.geometry import Polygon
from shapely.geometry.base import BaseGeometry

from namo_bt.geometry import Pose2, wrap_angle
from namo_bt.planning.cancel import CancelChecker, check_cancel
from namo_bt.planning.distance_field import distance_transform
from namo_bt.planning.exact import ExactObstacles, touch_for
from namo_bt.planning.footprint_filter import classify
from namo_bt.planning.footprint_query import all_free_compiled, poses_free_compiled

#: Overlap smaller than this (m) counts as touching, not colliding.
EPS = 1e-9
SQRT2 = math.sqrt(2.0)
#: Densification used by :meth:`OccupancyGrid.path_free` for rotations (rad, upper bound).
MAX_ROT_STEP = math.radians(5.0)


@dataclass(frozen=True)
class FootprintShape:
    """A footprint grown by its margin, with the disc cover used by the distance filter."""

    half_length: float              # a: half extent along the heading
    half_width: float               # b: half extent across the heading
    disc_offsets: np.ndarray        # positions of the covering discs along the major axis (m)
    disc_radius: float              # radius that makes the discs cover the whole rectangle
    inner_offsets: np.ndarray       # offsets whose inscribed disc (radius = minor half) lies inside
    major_is_heading: bool          # True when the long side is along the heading
    all_offsets: np.ndarray         # disc_offsets followed by inner_offsets

    @property
    def corner_radius(self) -> float:
        return math.hypot(self.half_length, self.half_width)

    @property
    def minor(self) -> float:
        return min(self.half_length, self.half_width)


def footprint_shape(footprint: tuple[float, float], margin: float) -> FootprintShape:
    """Half extents and disc cover of ``footprint`` (length, width) grown by ``margin`` on every side."""
    a = footprint[0] / 2.0 + margin
    b = footprint[1] / 2.0 + margin
    if a <= 0 or b <= 0:
        raise ValueError(f"footprint {footprint} with margin {margin} has no area")
    major, minor = max(a, b), min(a, b)
    k = max(1, math.ceil(2.0 * major / (0.6 * minor)))
    s = 2.0 * major / k
    offsets = -major + s * (np.arange(k) + 0.5)
    radius = math.hypot(s / 2.0, minor)
    inner = np.unique(np.concatenate([[0.0], offsets[np.abs(offsets) <= major - minor + EPS]]))
    return FootprintShape(a, b, offsets, radius, inner, a >= b, np.concatenate([offsets, inner]))


@dataclass(frozen=True)
class Stamp:
    """One polygon's cells in a grid: the block at row ``i0``, column ``j0`` it overlaps (``hit``) and lies
    entirely over (``core``)."""

    i0: int
    j0: int
    hit: np.ndarray
    core: np.ndarray


@dataclass(eq=False)
class OccupancyGrid:
    """Boolean occupancy on a regular grid; row ``i`` covers y in [ymin + i*res, ymin + (i+1)*res).

    Treat ``occupied`` as read-only once queries ran (distance field and planner caches derive from it);
    use :meth:`with_polygons` to get a grid with more obstacles.
    """

    bounds: tuple[float, float, float, float]
    resolution: float
    occupied: np.ndarray
    #: the real polygons behind the cells: poses the cells cannot prove free are decided on them
    exact: ExactObstacles | None = None
    #: cells entirely inside an obstacle (only with ``exact``): a footprint overlapping one surely collides
    core: np.ndarray | None = None
    _pad: np.ndarray | None = field(default=None, init=False, repr=False)
    _dist: np.ndarray | None = field(default=None, init=False, repr=False)
    _shapes: dict = field(default_factory=dict, init=False, repr=False)
    cache: dict = field(default_factory=dict, init=False, repr=False)   # planner caches (heuristics)

    def __post_init__(self) -> None:
        self.occupied = np.asarray(self.occupied, dtype=bool)
        if self.occupied.ndim != 2:
            raise ValueError("occupied must be a 2-D (ny, nx) array")
        if self.resolution <= 0:
            raise ValueError("resolution must be positive")
        if self.exact is not None and self.core is None:
            self.core = np.zeros_like(self.occupied)

    # --- construction ------------------------------------------------------------------------------
    @staticmethod
    def grid_shape(bounds: Sequence[float], resolution: float) -> tuple[int, int]:
        xmin, ymin, xmax, ymax = bounds
        nx = max(1, math.ceil((xmax - xmin) / resolution - 1e-9))
        ny = max(1, math.ceil((ymax - ymin) / resolution - 1e-9))
        return ny, nx

    @classmethod
    def empty(cls, bounds: Sequence[float], resolution: float = 0.05) -> OccupancyGrid:
        """A grid with nothing in it; a last row/column that sticks out of the bounds counts as blocked."""
        b = tuple(float(v) for v in bounds)
        occ = np.zeros(cls.grid_shape(b, resolution), dtype=bool)
        ny, nx = occ.shape
        if nx * resolution > b[2] - b[0] + 1e-9:
            occ[:, -1] = True
        if ny * resolution > b[3] - b[1] + 1e-9:
            occ[-1, :] = True
        return cls(b, float(resolution), occ)

    @classmethod
    def from_polygons(cls, bounds, polygons: Iterable[BaseGeometry], resolution: float = 0.05,
                      cancel: CancelChecker | None = None) -> OccupancyGrid:
        """Rasterise polygons: a cell is occupied when a polygon overlaps it with positive area (``cancel``
        is polled between polygons: a world of a hundred boxes takes a few hundred ms)."""
        polygons = list(polygons)
        grid = cls.empty(bounds, resolution)
        grid.exact = ExactObstacles.of(grid.bounds, polygons)
        grid.core = np.zeros_like(grid.occupied)
        for poly in polygons:
            check_cancel(cancel, "rasterising obstacles")
            grid._rasterize(poly)
        return grid

    @classmethod
    def from_scene(cls, scene, resolution: float = 0.05, include_movable: bool = True, exclude=(),
                   extra_polygons=()) -> OccupancyGrid:
        """Grid of a :class:`~namo_bt.scene.Scene`: fixed obstacles, movables (minus ``exclude``), extras."""
        polys = list(scene.obstacle_polygons(include_movable=include_movable, exclude=exclude))
        polys += list(extra_polygons)
        return cls.from_polygons(scene.bounds, polys, resolution)

    def with_polygons(self, polygons: Iterable[BaseGeometry]) -> OccupancyGrid:
        """A copy with more polygons marked occupied (cheap way to add boxes to a fixed-obstacle grid)."""
        polygons = list(polygons)
        return self.with_stamps([st for poly in polygons for st in self.stamps(poly)], polygons)

    def fresh_copy(self) -> OccupancyGrid:
        """The same grid without any cached derived data (to time or repeat queries from scratch)."""
        core = None if self.core is None else self.core.copy()
        return OccupancyGrid(self.bounds, self.resolution, self.occupied.copy(), self.exact, core)

    def with_mask(self, mask: np.ndarray, polygons: Sequence[BaseGeometry] = (),
                  allowed: Polygon | None = None) -> OccupancyGrid:
        """A copy with the cells of ``mask`` blocked, where ``mask`` rasterises ``polygons`` and the outside
        of ``allowed`` (the exact obstacles get the same additions)."""
        exact = None if self.exact is None else self.exact.with_polygons(polygons).restricted_to(allowed)
        core = None if self.core is None else self.core | mask    # planner-made regions: surely blocked
        return OccupancyGrid(self.bounds, self.resolution, self.occupied | mask, exact, core)

    def stamps(self, geom: BaseGeometry) -> list[Stamp]:
        """The cells ``geom`` overlaps (and lies entirely over), as stamps to OR into grids of this shape."""
        if geom is None or geom.is_empty:
            return []
        if geom.geom_type in ("MultiPolygon", "GeometryCollection"):
            return [st for g in geom.geoms for st in self.stamps(g)]
        if geom.geom_type != "Polygon":
            return []
        xmin, ymin, _, _ = self.bounds
        ny, nx = self.occupied.shape
        res = self.resolution
        gx0, gy0, gx1, gy1 = geom.bounds
        j0 = max(0, math.floor((gx0 - xmin) / res))
        j1 = min(nx - 1, math.floor((gx1 - xmin) / res))
        i0 = max(0, math.floor((gy0 - ymin) / res))
        i1 = min(ny - 1, math.floor((gy1 - ymin) / res))
        if j1 < j0 or i1 < i0:
            return []
        jj, ii = np.meshgrid(np.arange(j0, j1 + 1), np.arange(i0, i1 + 1))
        cx = xmin + (jj + 0.5) * res
        cy = ymin + (ii + 0.5) * res
        hit = _cells_overlap_polygon(geom, cx, cy, res / 2.0)
        core = _cells_inside_polygon(geom, cx, cy, res / 2.0) & hit
        return [Stamp(i0, j0, hit, core)]

    def with_stamps(self, stamps: Iterable[Stamp], polygons: Sequence[BaseGeometry]) -> OccupancyGrid:
        """A copy with the cells of ``stamps`` (made by :meth:`stamps` of ``polygons``) occupied: adding
        cached boxes to a fixed-obstacle grid without rasterising them again."""
        exact = None if self.exact is None else self.exact.with_polygons(polygons)
        core = None if self.core is None else self.core.copy()
        grid = OccupancyGrid(self.bounds, self.resolution, self.occupied.copy(), exact, core)
        for st in stamps:
            grid._apply(st)
        return grid

    def _apply(self, st: Stamp) -> None:
        h, w = st.hit.shape
        self.occupied[st.i0:st.i0 + h, st.j0:st.j0 + w] |= st.hit
        if self.core is not None:
            self.core[st.i0:st.i0 + h, st.j0:st.j0 + w] |= st.core
        self._pad = None
        self._dist = None
        self.cache.clear()

    def _rasterize(self, geom: BaseGeometry) -> None:
        for st in self.stamps(geom):
            self._apply(st)

    # --- caches ------------------------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int]:
        return self.occupied.shape

    @property
    def padded(self) -> np.ndarray:
        """Occupancy with a one-cell occupied border (outside the bounds is blocked)."""
        if self._pad is None:
            self._pad = np.pad(self.occupied, 1, constant_values=True)
        return self._pad

    @property
    def distance(self) -> np.ndarray:
        """Padded array: distance (m) from each cell centre to the nearest occupied cell centre."""
        return self._distance_field()

    def _distance_field(self, cancel: CancelChecker | None = None) -> np.ndarray:
        if self._dist is None:
            self._dist = distance_transform(~self.padded, cancel) * self.resolution
        return self._dist

    def prepare_distances(self, cancel: CancelChecker | None = None) -> None:
        """Compute both distance fields now, polling ``cancel`` as they are built (a first footprint query
        would otherwise build both without a poll)."""
        self._distance_field(cancel)
        self._core_distance_field(cancel)

    @property
    def core_distance(self) -> np.ndarray:
        """Padded distance (m) from each cell centre to the nearest cell surely inside an obstacle (the
        occupied cells themselves on a grid without polygons; outside the bounds counts as inside)."""
        return self._core_distance_field()

    def _core_distance_field(self, cancel: CancelChecker | None = None) -> np.ndarray:
        if self.core is None:
            return self._distance_field(cancel)
        d = self.cache.get("_core_dist")
        if d is None:
            d = self.cache["_core_dist"] = distance_transform(~self._padded_core(), cancel) * self.resolution
        return d

    def shape_for(self, footprint: tuple[float, float], margin: float) -> FootprintShape:
        key = (float(footprint[0]), float(footprint[1]), float(margin))
        shp = self._shapes.get(key)
        if shp is None:
            shp = self._shapes[key] = footprint_shape(footprint, margin)
        return shp

    def cell_index(self, x, y):
        """Padded (row, col) indices of the cells containing points (arrays allowed)."""
        xmin, ymin, _, _ = self.bounds
        j = np.floor((np.asarray(x) - xmin) / self.resolution).astype(np.int64) + 1
        i = np.floor((np.asarray(y) - ymin) / self.resolution).astype(np.int64) + 1
        return i, j

    def in_bounds(self, x, y):
        xmin, ymin, xmax, ymax = self.bounds
        x = np.asarray(x)
        y = np.asarray(y)
        return (x >= xmin) & (x <= xmax) & (y >= ymin) & (y <= ymax)

    def point_free(self, x: float, y: float) -> bool:
        """True when the point lies inside the bounds in a free cell."""
        if not self.in_bounds(x, y):
            return False
        i, j = self.cell_index(x, y)
        ny, nx = self.occupied.shape
        return not self.padded[min(int(i), ny), min(int(j), nx)]

    # --- footprint queries ---------------------------------------------------------------------------
    def footprint_free(self, pose: Pose2, footprint: tuple[float, float], margin: float) -> bool:
        """Is the footprint (length x width, grown by ``margin``) at ``pose`` free of obstacles and bounds?"""
        return bool(self.poses_free(np.array([[pose.x, pose.y, pose.yaw]]), footprint, margin)[0])

    def poses_free(self, poses: np.ndarray, footprint, margin) -> np.ndarray:
        """Vectorised :meth:`footprint_free` for an (N, 3) array of x, y, yaw; returns (N,) bool."""
        poses = np.asarray(poses, dtype=float).reshape(-1, 3)
        if self.exact is not None:
            free = np.empty(len(poses), dtype=bool)
            if len(poses):
                poses = np.ascontiguousarray(poses)
                poses_free_compiled(poses, *self._compiled_args(poses, footprint, margin), free)
            return free
        cls = self._classify(poses, footprint, margin)
        if cls is None:
            return np.zeros(0, dtype=bool)
        free, todo, _, x, y, c, s, shp = cls
        if len(todo):
            free[todo] = self._decide(x[todo], y[todo], c[todo], s[todo], shp)
        return free

    def all_free(self, poses: np.ndarray, footprint, margin) -> bool:
        """True when every pose is free; stops early (no exact checks) once the filter finds a blocked one."""
        poses = np.asarray(poses, dtype=float).reshape(-1, 3)
        if self.exact is not None:
            if not len(poses):
                return True
            poses = np.ascontiguousarray(poses)
            return bool(all_free_compiled(poses, *self._compiled_args(poses, footprint, margin),
                                          np.empty(len(poses), dtype=np.bool_)))
        cls = self._classify(poses, footprint, margin, stop_on_blocked=True)
        if cls is None:
            return True
        free, todo, _, x, y, c, s, shp = cls
        if free is False:
            return False
        chunk = 64
        for k in range(0, len(todo), chunk):
            part = todo[k:k + chunk]
            if not self._decide(x[part], y[part], c[part], s[part], shp).all():
                return False
        return True

    def _compiled_args(self, poses: np.ndarray, footprint, margin) -> tuple:
        """Arguments of :mod:`~namo_bt.planning.footprint_query`'s passes for ``poses``: their cos and sin
        (numpy's, as the filter's), then the grid's look-up tables and the exact obstacles' arrays for this
        footprint and margin (kept per footprint, margin and obstacle set)."""
        key = ("_query", float(footprint[0]), float(footprint[1]), float(margin))
        entry = self.cache.get(key)
        if entry is None or entry[0] is not self.exact:
            shp = self.shape_for(footprint, margin)
            flat_dist, width, offset = self._lookup(shp.corner_radius)
            core_dist = self._lookup(shp.corner_radius, core=True)[0]
            res = self.resolution
            touch = touch_for(margin)
            ex = self.exact
            fl = ex.flat
            args = (np.asarray(self.bounds, dtype=float), 1.0 / res, offset, width,
                    np.ascontiguousarray(shp.all_offsets, dtype=np.float64), len(shp.disc_offsets), flat_dist,
                    core_dist, shp.disc_radius + SQRT2 * res, shp.minor - res / SQRT2 - EPS,
                    bool(shp.major_is_heading), shp.half_length - touch, shp.half_width - touch,
                    np.asarray(ex.bounds, dtype=float), fl.x, fl.y, fl.ring_start, fl.poly_start, fl.boxes)
            entry = self.cache[key] = (ex, args)
        yaw = poses[:, 2]
        return (np.cos(yaw), np.sin(yaw)) + entry[1]

    def _padded_core(self) -> np.ndarray:
        pad = self.cache.get("_core_pad")
        if pad is None:
            pad = self.cache["_core_pad"] = np.pad(self.core, 1, constant_values=True)
        return pad

    def _decide(self, x, y, c, s, shp: FootprintShape) -> np.ndarray:
        """Free/blocked, for a grid without polygons, of poses the distance filter left open: the exact
        square-vs-rectangle test against the occupied cells (a grid with polygons decides them on the
        polygons, :meth:`_compiled_args`)."""
        free = ~self.padded[self.cell_index(x, y)]
        if free.any():
            free[free] = self._exact_free(x[free], y[free], c[free], s[free], shp)
        return free

    def _classify(self, poses, footprint, margin, stop_on_blocked: bool = False):
        """Distance-filter pass: (free so far, indices left open, certainly blocked, x, y, cos, sin,
        shape); with ``stop_on_blocked``, ``(False, ...)`` as soon as one pose is certainly blocked.

        Free: discs covering the footprint clear of occupied cells. Blocked: an inscribed disc on the
        footprint's axis reaches a cell that is surely inside an obstacle (a core cell; without polygons
        every occupied cell is one).
        """
        n = len(poses)
        if n == 0:
            return None
        stop = (False,) + (None,) * 7
        shp = self.shape_for(footprint, margin)
        flat_dist, width, offset = self._lookup(shp.corner_radius)
        core_dist = self._lookup(shp.corner_radius, core=True)[0] if self.core is not None else flat_dist
        xmin, ymin, xmax, ymax = self.bounds
        x, y, yaw = poses[:, 0], poses[:, 1], poses[:, 2]
        inside = (x >= xmin) & (x <= xmax) & (y >= ymin) & (y <= ymax)
        all_inside = bool(inside.all())
        if not all_inside:
            if stop_on_blocked:
                return stop
            x = np.where(inside, x, xmin)
            y = np.where(inside, y, ymin)
        inv = 1.0 / self.resolution
        res = self.resolution
        # a core centre closer than this to a point of the footprint's axis lies inside the footprint
        sure = shp.minor - res / SQRT2 - EPS
        if stop_on_blocked and n > 8:
            # quick reject: a footprint centre closer to an obstacle than half the short side is blocked
            d0 = core_dist[((y - ymin) * inv + offset).astype(np.intp) * width + ((x - xmin) * inv + offset).astype(np.intp)]
            if bool(np.any(d0 < sure)):
                return stop
        free, blocked, c, s = classify(x, y, yaw, xmin, ymin, inv, offset, width, shp.all_offsets,
                                       len(shp.disc_offsets), flat_dist, core_dist,
                                       shp.disc_radius + SQRT2 * res, sure, shp.major_is_heading)
        if stop_on_blocked and blocked.any():
            return stop
        if all_inside:
            todo = np.nonzero(~(free | blocked))[0]
        else:
            free &= inside
            blocked |= ~inside
            todo = np.nonzero(~(free | blocked))[0]
        return free, todo, blocked, x, y, c, s, shp

    def _lookup(self, reach: float, core: bool = False) -> tuple[np.ndarray, int, float]:
        """Flattened distance field (to occupied cells, or with ``core`` to cells surely inside obstacles)
        padded so that points within ``reach`` of the bounds index safely. Both fields are always padded
        alike, so one index serves both."""
        need = math.ceil(reach / self.resolution) + 2
        lut = self.cache.get("_lookup")
        if lut is None or lut[3] < need:
            big = np.pad(self.distance, need, constant_values=0.0)
            lut = self.cache["_lookup"] = (big.ravel(), big.shape[1], float(need + 1), need)
            self.cache.pop("_lookup_core", None)
        if not core:
            return lut[0], lut[1], lut[2]
        flat = self.cache.get("_lookup_core")
        if flat is None:
            flat = self.cache["_lookup_core"] = np.pad(self.core_distance, lut[3], constant_values=0.0).ravel()
        return flat, lut[1], lut[2]

    def _boundary(self, reach: float, core: bool = False) -> tuple[np.ndarray, int, int]:
        """Flattened mask of occupied cells (outside included; with ``core`` the cells surely inside an
        obstacle) that touch a cell that is not, padded for reach."""
        need = math.ceil(reach / self.resolution) + 2
        key = "_boundary_core" if core and self.core is not None else "_boundary"
        entry = self.cache.get(key)
        if entry is None or entry[2] < need:
            pad = self._padded_core() if key == "_boundary_core" else self.padded
            near_free = ndimage.binary_dilation(~pad, structure=np.ones((3, 3), dtype=bool))
            big = np.pad(pad & near_free, need, constant_values=False)
            entry = self.cache[key] = (big.ravel(), big.shape[1], need)
        return entry

    def _window(self, shp: FootprintShape, width: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Cell offsets (di, dj, flat) whose squares can reach a footprint centred in the middle cell."""
        key = ("_window", shp.half_length, shp.half_width, width)
        win = self.cache.get(key)
        if win is None:
            reach = shp.corner_radius + 1.5 * SQRT2 * self.resolution
            r = math.ceil(reach / self.resolution)
            di, dj = np.meshgrid(np.arange(-r, r + 1), np.arange(-r, r + 1), indexing="ij")
            keep = np.hypot(di, dj) * self.resolution <= reach
            di, dj = di[keep], dj[keep]
            win = self.cache[key] = (di, dj, di * width + dj)
        return win

    def _exact_free(self, x: np.ndarray, y: np.ndarray, c: np.ndarray, s: np.ndarray,
                    shp: FootprintShape, core: bool = False) -> np.ndarray:
        """Exact square-vs-rotated-rectangle test for poses whose centre lies in a free cell (with
        ``core``: in a cell not surely inside an obstacle), against the occupied (core) cells.

        Such a footprint overlaps an occupied cell iff it overlaps an occupied cell next to a free one,
        so only those boundary cells in a window around the footprint are tested (separating axes).
        """
        bflat, width, pad = self._boundary(shp.corner_radius + 2 * self.resolution, core)
        di, dj, dflat = self._window(shp, width)
        m = len(x)
        res = self.resolution
        xmin, ymin = self.bounds[0], self.bounds[1]
        ci = np.floor((y - ymin) / res).astype(np.intp) + 1 + pad
        cj = np.floor((x - xmin) / res).astype(np.intp) + 1 + pad
        cand = bflat[(ci * width + cj)[:, None] + dflat[None, :]]
        pi, kk = np.nonzero(cand)
        if len(pi) == 0:
            return np.ones(m, dtype=bool)
        h = res / 2.0
        # centre of padded cell (i, j): ymin + (i - 1 - pad + 0.5) * res
        dx = xmin + (cj[pi] + dj[kk] - 0.5 - pad) * res - x[pi]
        dy = ymin + (ci[pi] + di[kk] - 0.5 - pad) * res - y[pi]
        a, b = shp.half_length, shp.half_width
        cc, ss = c[pi], s[pi]
        ac, as_ = np.abs(cc), np.abs(ss)
        hs = h * (ac + as_)
        hit = (
            (np.abs(cc * dx + ss * dy) < a + hs - EPS)
            & (np.abs(cc * dy - ss * dx) < b + hs - EPS)
            & (np.abs(dx) < a * ac + b * as_ + h - EPS)
            & (np.abs(dy) < a * as_ + b * ac + h - EPS)
        )
        return np.bincount(pi[hit], minlength=m) == 0

    def path_free(self, path: Sequence[Pose2], footprint, margin) -> bool:
        """Every pose of ``path`` and the motions between them (densified) are free."""
        if len(path) == 0:
            return False
        shp = self.shape_for(footprint, margin)
        dense = densify_poses(path, self.resolution, min(MAX_ROT_STEP, self.resolution / shp.corner_radius))
        return self.all_free(dense, footprint, margin)

    def clearance_free_mask(self, radius: float) -> np.ndarray:
        """Unpadded (ny, nx) mask of cells that may hold a point with clearance >= ``radius`` (superset).

        For p in cell c (centre c, half size h) and the nearest core centre q (a cell surely inside an
        obstacle: every occupied cell on a grid without polygons): the square around q lies inside the
        obstacle and contains the disc of radius h, so clearance(p) <= |p - c| + |c - q| - h <= D_c + h(sqrt2 - 1).
        """
        h = self.resolution / 2.0
        return (self.core_distance + h * (SQRT2 - 1.0) >= radius - EPS)[1:-1, 1:-1]


def centre_connected(grid: OccupancyGrid, a: Pose2, b: Pose2, radius: float) -> bool:
    """Necessary condition for any path a -> b: the cells of both points are connected (8-neighbourhood)
    through cells that may hold a point with clearance >= ``radius`` (half the footprint's short side)."""
    key = ("_centre_labels", round(radius, 9))
    labels = grid.cache.get(key)
    if labels is None:
        labels, _ = ndimage.label(grid.clearance_free_mask(radius), structure=np.ones((3, 3), dtype=bool))
        grid.cache[key] = labels
    ny, nx = labels.shape
    (ia, ib), (ja, jb) = grid.cell_index([a.x, b.x], [a.y, b.y])
    ia, ib, ja, jb = int(ia) - 1, int(ib) - 1, int(ja) - 1, int(jb) - 1
    if not (0 <= ia < ny and 0 <= ib < ny and 0 <= ja < nx and 0 <= jb < nx):
        return False
    return bool(labels[ia, ja]) and labels[ia, ja] == labels[ib, jb]


def densify_poses(path: Sequence[Pose2], max_step: float, max_rot: float) -> np.ndarray:
    """(N, 3) poses interpolating ``path`` linearly (shortest yaw) so steps are <= max_step and <= max_rot."""
    pts = [(p.x, p.y, p.yaw) for p in path]
    out = [np.array([pts[0]])]
    for (x0, y0, t0), (x1, y1, t1) in zip(pts[:-1], pts[1:], strict=True):
        dyaw = wrap_angle(t1 - t0)
        n = max(1, math.ceil(max(math.hypot(x1 - x0, y1 - y0) / max_step, abs(dyaw) / max_rot) - 1e-9))
        f = np.arange(1, n + 1) / n
        seg = np.stack([x0 + (x1 - x0) * f, y0 + (y1 - y0) * f, t0 + dyaw * f], axis=1)
        out.append(seg)
    return np.concatenate(out)


def _cells_inside_polygon(poly: Polygon, cx: np.ndarray, cy: np.ndarray, h: float) -> np.ndarray:
    """Which axis-aligned squares (centres cx, cy, half size h) lie entirely inside ``poly`` (up to
    rounding: a polygon edge on a cell edge, as 4.4 vs 88 x 0.05, keeps that cell inside)."""
    hull = poly.convex_hull
    grown = poly.buffer(1e-9, join_style="mitre")
    if len(poly.interiors) == 0 and abs(hull.area - poly.area) <= 1e-12 * max(1.0, poly.area):
        inside = np.ones(cx.shape, dtype=bool)
        for sx, sy in ((-1, -1), (-1, 1), (1, -1), (1, 1)):
            inside &= shapely.intersects_xy(grown, cx + sx * h, cy + sy * h)
        return inside
    return shapely.covers(grown, shapely.box(cx - h, cy - h, cx + h, cy + h))


def _cells_overlap_polygon(poly: Polygon, cx: np.ndarray, cy: np.ndarray, h: float) -> np.ndarray:
    """Which axis-aligned squares (centres cx, cy, half size h) overlap ``poly`` with positive area."""
    hull = poly.convex_hull
    if len(poly.interiors) == 0 and abs(hull.area - poly.area) <= 1e-12 * max(1.0, poly.area):
        return _cells_overlap_convex(np.asarray(poly.exterior.coords)[:-1], cx, cy, h)
    shrink = h - 1e-7
    boxes = shapely.box(cx - shrink, cy - shrink, cx + shrink, cy + shrink)
    return shapely.intersects(poly, boxes)


def _cells_overlap_convex(verts: np.ndarray, cx: np.ndarray, cy: np.ndarray, h: float) -> np.ndarray:
    """Separating-axis test of squares against a convex polygon (vertices (M, 2))."""
    hit = np.ones(cx.shape, dtype=bool)
    # grid axes
    hit &= (cx + h > verts[:, 0].min() + EPS) & (cx - h < verts[:, 0].max() - EPS)
    hit &= (cy + h > verts[:, 1].min() + EPS) & (cy - h < verts[:, 1].max() - EPS)
    edges = np.roll(verts, -1, axis=0) - verts
    for ex, ey in edges:
        norm = math.hypot(ex, ey)
        if norm < 1e-12:
            continue
        nx, ny = -ey / norm, ex / norm
        proj = verts @ np.array([nx, ny])
        lo, hi = proj.min(), proj.max()
        centre = cx * nx + cy * ny
        rad = h * (abs(nx) + abs(ny))
        hit &= (centre + rad > lo + EPS) & (centre - rad < hi - EPS)
    return hit


#: Graph rows assembled between two polls of the cancel checker in :func:`cell_graph`.
GRAPH_CHUNK = 65536
#: The 8 neighbour offsets (row, column, step length in cells) in increasing flat-index order.
_NEIGHBOURS = ((-1, -1, math.sqrt(2)), (-1, 0, 1.0), (-1, 1, math.sqrt(2)), (0, -1, 1.0), (0, 1, 1.0),
               (1, -1, math.sqrt(2)), (1, 0, 1.0), (1, 1, math.sqrt(2)))


def cell_graph(free: np.ndarray, cell: float, cancel: CancelChecker | None = None):
    """8-connected graph (scipy CSR, edge weight = metric step) over the True cells of ``free``, indexed
    row-major, with every edge stored both ways: search it with ``dijkstra(..., directed=True)``, which then
    need not transpose it on every call (the distances are those of the undirected graph). Used for
    distance-to-goal fields (Hybrid A* heuristic, push-search geodesics). The rows are written in order
    (no sorting of edge lists); ``cancel`` is polled between the neighbour directions and before the matrix
    is assembled."""
    ny, nx = free.shape
    n = ny * nx
    pad = np.zeros((ny + 2, nx + 2), dtype=bool)
    pad[1:-1, 1:-1] = free
    ok = np.empty((ny, nx, len(_NEIGHBOURS)), dtype=bool)
    for k, (di, dj, _) in enumerate(_NEIGHBOURS):
        check_cancel(cancel, "distance field")
        ok[:, :, k] = free & pad[1 + di:1 + di + ny, 1 + dj:1 + dj + nx]
    flat = ok.reshape(n, len(_NEIGHBOURS))
    check_cancel(cancel, "distance field")
    # int32 indices, as scipy would store them (it would otherwise copy int64 ones into int32 in one call)
    itype = np.int32 if n < 2 ** 31 and 8 * n < 2 ** 31 else np.int64
    indptr = np.zeros(n + 1, dtype=itype)
    np.cumsum(np.count_nonzero(flat, axis=1), out=indptr[1:])
    step = np.array([di * nx + dj for di, dj, _ in _NEIGHBOURS], dtype=itype)
    length = np.array([c * cell for _, _, c in _NEIGHBOURS])
    indices = np.empty(int(indptr[-1]), dtype=itype)
    weights = np.empty(int(indptr[-1]), dtype=np.float64)
    for a in range(0, n, GRAPH_CHUNK):        # rows in blocks: tens of ms per million edges
        check_cancel(cancel, "distance field")
        part = flat[a:a + GRAPH_CHUNK]
        lo, hi = indptr[a], indptr[a + len(part)]
        indices[lo:hi] = (np.arange(a, a + len(part), dtype=itype)[:, None] + step[None, :])[part]
        weights[lo:hi] = np.broadcast_to(length, part.shape)[part]
    check_cancel(cancel, "distance field")
    return csr_matrix((weights, indices, indptr), shape=(n, n), copy=False)
