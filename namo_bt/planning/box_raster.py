"""Fast rectangle-vs-world checks and path utilities for the relocation search.

The object push search checks thousands of box and robot rectangles per query, so it rasterises the world
once (shapely, outside the inner loop) and tests rectangles by sampling points on a boolean grid (numpy only).
Obstacles are grown by half a cell diagonal when rasterised so a sampled rectangle never misses a touch.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np
import shapely
from numba import njit
from scipy import fft
from shapely.geometry import Polygon

from namo_bt.geometry import Pose2, wrap_angle
from namo_bt.planning.cancel import CancelChecker, check_cancel
from namo_bt.planning.geodesic import shortest_distances
from namo_bt.planning.grid import cell_graph


class ObstacleRaster:
    """Boolean occupancy raster of some polygons inside ``bounds`` (outside the bounds counts as occupied)."""

    def __init__(self, bounds: tuple[float, float, float, float], polygons: Iterable[Polygon],
                 resolution: float = 0.05, cancel: CancelChecker | None = None):
        self.bounds = bounds
        self.res = resolution
        xmin, ymin, xmax, ymax = bounds
        self.nx = max(1, int(math.ceil((xmax - xmin) / resolution)))
        self.ny = max(1, int(math.ceil((ymax - ymin) / resolution)))
        self.occ = np.zeros((self.ny, self.nx), dtype=bool)
        grow = resolution * 0.5 * math.sqrt(2.0)
        for poly in polygons:
            check_cancel(cancel, "rasterising obstacles")    # a wall across a large map is 10^5 tests
            if poly.is_empty:
                continue
            g = poly.buffer(grow, join_style="mitre")
            bx0, by0, bx1, by1 = g.bounds
            i0, i1 = self._clip_ix(bx0), self._clip_ix(bx1) + 1
            j0, j1 = self._clip_iy(by0), self._clip_iy(by1) + 1
            if i1 <= i0 or j1 <= j0:
                continue
            xs = xmin + (np.arange(i0, i1) + 0.5) * resolution
            ys = ymin + (np.arange(j0, j1) + 0.5) * resolution
            gx, gy = np.meshgrid(xs, ys)
            self.occ[j0:j1, i0:i1] |= shapely.contains_xy(g, gx, gy)

    def _clip_ix(self, x: float) -> int:
        return int(min(max((x - self.bounds[0]) / self.res, 0), self.nx - 1))

    def _clip_iy(self, y: float) -> int:
        return int(min(max((y - self.bounds[1]) / self.res, 0), self.ny - 1))

    def rects_free(self, poses: np.ndarray, length: float, width: float, margin: float = 0.0) -> np.ndarray:
        """(N,) bool: whether each rectangle (length x width grown by margin) at poses (N,3) is free."""
        poses = np.atleast_2d(np.asarray(poses, dtype=float))
        local = _rect_samples(length + 2 * margin, width + 2 * margin, self.res)
        c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
        wx = poses[:, 0:1] + c[:, None] * local[None, :, 0] - s[:, None] * local[None, :, 1]
        wy = poses[:, 1:2] + s[:, None] * local[None, :, 0] + c[:, None] * local[None, :, 1]
        ix = np.floor((wx - self.bounds[0]) / self.res).astype(np.int64)
        iy = np.floor((wy - self.bounds[1]) / self.res).astype(np.int64)
        inside = (ix >= 0) & (ix < self.nx) & (iy >= 0) & (iy < self.ny)
        hit = np.ones_like(inside)
        hit[inside] = self.occ[iy[inside], ix[inside]]
        return ~np.any(hit, axis=1)

    def rect_free(self, pose: Pose2, length: float, width: float, margin: float = 0.0) -> bool:
        return bool(self.rects_free(np.array([pose.as_tuple()]), length, width, margin)[0])


_SAMPLE_CACHE: dict[tuple[float, float, float], np.ndarray] = {}


def _rect_samples(length: float, width: float, res: float, interior: float = 0.2) -> np.ndarray:
    """Points covering a centred rectangle: its boundary at spacing <= ``res`` plus a coarse interior grid
    (obstacles here are at least ``interior`` m wide, so they cannot hide between interior points)."""
    key = (round(length, 4), round(width, 4), round(res, 4))
    pts = _SAMPLE_CACHE.get(key)
    if pts is None:
        hl, hw = length / 2.0, width / 2.0
        nx = max(2, int(math.ceil(length / res)) + 1)
        ny = max(2, int(math.ceil(width / res)) + 1)
        xs = np.linspace(-hl, hl, nx)
        ys = np.linspace(-hw, hw, ny)
        edge = [np.column_stack([xs, np.full(nx, hw)]), np.column_stack([xs, np.full(nx, -hw)]),
                np.column_stack([np.full(ny, hl), ys]), np.column_stack([np.full(ny, -hl), ys])]
        ix = np.linspace(-hl, hl, max(2, int(math.ceil(length / interior)) + 1))
        iy = np.linspace(-hw, hw, max(2, int(math.ceil(width / interior)) + 1))
        gx, gy = np.meshgrid(ix, iy)
        edge.append(np.column_stack([gx.ravel(), gy.ravel()]))
        pts = np.unique(np.round(np.vstack(edge), 6), axis=0)
        _SAMPLE_CACHE[key] = pts
    return pts


# --- path utilities ------------------------------------------------------------------------------------

def path_length(path: Sequence[Pose2]) -> float:
    """Planar length of a pose sequence (m)."""
    return float(sum(a.distance_to(b) for a, b in zip(path, path[1:], strict=False)))


def densify(path: Sequence[Pose2], max_step: float = 0.25, max_turn: float = math.radians(15.0)) -> list[Pose2]:
    """Insert interpolated poses so consecutive poses differ by at most ``max_step`` m and ``max_turn`` rad."""
    if not path:
        return []
    out = [path[0]]
    for a, b in zip(path, path[1:], strict=False):
        dyaw = wrap_angle(b.yaw - a.yaw)
        n = max(1, int(math.ceil(a.distance_to(b) / (max_step * 0.999))),
                int(math.ceil(abs(dyaw) / (max_turn * 0.999))))
        for k in range(1, n + 1):
            t = k / n
            out.append(Pose2(a.x + t * (b.x - a.x), a.y + t * (b.y - a.y), wrap_angle(a.yaw + t * dyaw)))
    return out


def poses_array(path: Sequence[Pose2]) -> np.ndarray:
    return np.array([p.as_tuple() for p in path], dtype=float).reshape(-1, 3)


# --- configuration-space lookups ----------------------------------------------------------------------

class RectCSpace:
    """Lazy configuration-space maps of one rectangle in an :class:`ObstacleRaster`, one per yaw bin.

    Cell (i, j) of bin b is free when the rectangle centred anywhere in that cell, at any yaw within the
    bin, overlaps no occupied cell (the rectangle is grown by the in-cell offset and the yaw slack, then
    the raster is dilated with it by FFT convolution). A query is then one array lookup per pose.

    The maps are built tile by tile (``TILE`` x ``TILE`` cells, FFT of the tile plus the kernel's reach),
    only where queries land: a search near one box never pays for the whole map at every yaw.
    """

    TILE = 32
    #: tiles built per FFT batch; the ``cancel`` checker is polled between batches
    BATCH = 8

    def __init__(self, raster: ObstacleRaster, length: float, width: float, margin: float = 0.0,
                 yaw_bins: int = 72):
        self.raster = raster
        self.hl = length / 2.0 + margin
        self.hw = width / 2.0 + margin
        self.bins = yaw_bins
        self.bin_width = 2 * math.pi / yaw_bins
        radius = math.hypot(self.hl, self.hw)
        self.grow = raster.res * math.sqrt(2.0) / 2.0 + radius * math.sin(self.bin_width / 2.0)
        t = self.TILE
        self._nty = -(-raster.ny // t)
        self._ntx = -(-raster.nx // t)
        self._stack = np.zeros((yaw_bins, raster.ny, raster.nx), dtype=bool)   # maps by bin, where built
        self._built = np.zeros(yaw_bins * self._nty * self._ntx, dtype=bool)  # flat (bin, tile row, tile col)
        self._r = int(math.ceil(math.hypot(self.hl + self.grow, self.hw + self.grow) / raster.res)) + 1
        r = self._r
        # tiles read windows of the occupancy with the kernel's reach around them (zeros outside the map)
        self._occ = np.zeros((self._nty * t + 2 * r, self._ntx * t + 2 * r), dtype=np.float32)
        self._occ[r:r + raster.ny, r:r + raster.nx] = raster.occ
        w = t + 2 * r
        self._fft_shape = (fft.next_fast_len(w + 2 * r, real=True), fft.next_fast_len(w + 2 * r, real=True))
        self._kernels: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self._win_specs: dict[tuple[int, int], np.ndarray] = {}
        self._whole_spec: tuple | None = None
        #: the planning call's cancel checker (:mod:`namo_bt.planning.cancel`), polled between map builds
        self.cancel: CancelChecker | None = None

    def _kernel(self, b: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Kernel spectrum of bin ``b`` and its in-bounds masks (columns, rows)."""
        k = self._kernels.get(b)
        if k is None:
            yaw = b * self.bin_width
            hl, hw = self.hl + self.grow, self.hw + self.grow
            r = self._r
            off = np.arange(-r, r + 1) * self.raster.res
            gx, gy = np.meshgrid(off, off)
            c, s = math.cos(yaw), math.sin(yaw)
            lx = c * gx + s * gy
            ly = -s * gx + c * gy
            kernel = ((np.abs(lx) <= hl) & (np.abs(ly) <= hw)).astype(np.float32)
            spec = fft.rfft2(kernel, s=self._fft_shape)
            # rectangles reaching outside the map are not free
            ext_x = abs(c) * hl + abs(s) * hw
            ext_y = abs(s) * hl + abs(c) * hw
            x0, y0, x1, y1 = self.raster.bounds
            xs = x0 + (np.arange(self.raster.nx) + 0.5) * self.raster.res
            ys = y0 + (np.arange(self.raster.ny) + 0.5) * self.raster.res
            k = self._kernels[b] = (spec, (xs - ext_x >= x0) & (xs + ext_x <= x1),
                                    (ys - ext_y >= y0) & (ys + ext_y <= y1))
        return k

    def _build(self, tiles: np.ndarray) -> None:
        """Build the map tiles with flat indices ``tiles`` (bin, tile row, tile col), batched in one FFT."""
        t, r = self.TILE, self._r
        ny, nx = self.raster.ny, self.raster.nx
        b, rest = np.divmod(tiles, self._nty * self._ntx)
        ti, tj = np.divmod(rest, self._ntx)
        kern = np.stack([self._kernel(bb)[0] for bb in b.tolist()])
        full = fft.irfft2(self._window_spectra(ti, tj) * kern, s=self._fft_shape)
        for k, (bb, i, j) in enumerate(zip(b.tolist(), ti.tolist(), tj.tolist(), strict=True)):
            i0, j0 = i * t, j * t
            h, wd = min(t, ny - i0), min(t, nx - j0)
            _, cols, rows = self._kernel(bb)
            m = full[k, 2 * r:2 * r + h, 2 * r:2 * r + wd] < 0.5
            m &= cols[None, j0:j0 + wd]
            m &= rows[i0:i0 + h, None]
            self._stack[bb, i0:i0 + h, j0:j0 + wd] = m
        self._built[tiles] = True

    def _window_spectra(self, ti: np.ndarray, tj: np.ndarray) -> np.ndarray:
        """Spectra of the occupancy windows of tiles (``ti``, ``tj``), each computed once: the maps of
        other yaw bins at the same tile reuse it."""
        t, w = self.TILE, self.TILE + 2 * self._r
        cells = list(zip(ti.tolist(), tj.tolist(), strict=True))
        new = list(dict.fromkeys(c for c in cells if c not in self._win_specs))
        if new:
            wins = np.stack([self._occ[i * t:i * t + w, j * t:j * t + w] for i, j in new])
            for c, spec in zip(new, fft.rfft2(wins, s=self._fft_shape), strict=True):
                self._win_specs[c] = spec
        return np.stack([self._win_specs[c] for c in cells])

    def _build_whole(self, b: int) -> None:
        """Build every tile of bin ``b`` at once (one FFT of the whole map)."""
        r = self._r
        ny, nx = self.raster.ny, self.raster.nx
        _, cols, rows = self._kernel(b)
        if self._whole_spec is None:
            shape = (fft.next_fast_len(ny + 2 * r + 1, real=True), fft.next_fast_len(nx + 2 * r + 1, real=True))
            self._whole_spec = (shape, fft.rfft2(self._occ[r:r + ny, r:r + nx], s=shape))
        shape, spec = self._whole_spec
        yaw = b * self.bin_width
        hl, hw = self.hl + self.grow, self.hw + self.grow
        off = np.arange(-r, r + 1) * self.raster.res
        gx, gy = np.meshgrid(off, off)
        c, s = math.cos(yaw), math.sin(yaw)
        kernel = ((np.abs(c * gx + s * gy) <= hl) & (np.abs(-s * gx + c * gy) <= hw)).astype(np.float32)
        full = fft.irfft2(spec * fft.rfft2(kernel, s=shape), s=shape)
        m = full[r:r + ny, r:r + nx] < 0.5
        m &= cols[None, :]
        m &= rows[:, None]
        self._stack[b] = m
        per_bin = self._nty * self._ntx
        self._built[b * per_bin:(b + 1) * per_bin] = True

    def free(self, poses: np.ndarray) -> np.ndarray:
        """(N,) bool for poses (N,3): read by the compiled :func:`_read_built` when every map tile the poses
        fall on is built (the common case), else by :meth:`_free_building` (which builds them)."""
        poses = np.ascontiguousarray(np.atleast_2d(poses), dtype=np.float64)
        rs = self.raster
        out = np.empty(len(poses), dtype=bool)
        if _read_built(poses, rs.bounds[0], rs.bounds[1], 1.0 / rs.res, rs.nx, rs.ny, 1.0 / self.bin_width,
                       self.bins, self._nty, self._ntx, self.TILE, self._built, self._stack, out):
            return out
        return self._free_building(poses)

    def _free_building(self, poses: np.ndarray) -> np.ndarray:
        """:meth:`free` with numpy, building the map tiles the poses need first."""
        rs = self.raster
        fx = (poses[:, 0] - rs.bounds[0]) * (1.0 / rs.res)
        fy = (poses[:, 1] - rs.bounds[1]) * (1.0 / rs.res)
        inside = (fx >= 0.0) & (fx < rs.nx) & (fy >= 0.0) & (fy < rs.ny)
        b = np.rint(poses[:, 2] * (1.0 / self.bin_width)).astype(np.int64) % self.bins
        all_inside = bool(inside.all())
        if all_inside:
            ix = fx.astype(np.int64)
            iy = fy.astype(np.int64)
        else:
            ix = np.where(inside, fx, 0.0).astype(np.int64)
            iy = np.where(inside, fy, 0.0).astype(np.int64)
        tiles = (b * self._nty + iy // self.TILE) * self._ntx + ix // self.TILE
        need = ~self._built[tiles]
        if not all_inside:
            need &= inside
        if need.any():
            todo = np.unique(tiles[need])
            per_bin = self._nty * self._ntx
            if len(todo) * 4 > per_bin:     # most of a map at once: whole maps are cheaper in one FFT each
                bins, counts = np.unique(todo // per_bin, return_counts=True)
                for bb in bins[counts * 4 > per_bin].tolist():
                    check_cancel(self.cancel, "map build")
                    self._build_whole(bb)
                todo = todo[~self._built[todo]]
            for k in range(0, len(todo), self.BATCH):
                check_cancel(self.cancel, "map build")
                self._build(todo[k:k + self.BATCH])
        if all_inside:
            return self._stack[b, iy, ix]
        return self._stack[b, iy, ix] & inside


_READ_SIGNATURE = ("boolean(float64[:, ::1], float64, float64, float64, int64, int64, float64, int64, int64, int64, "
                   "int64, boolean[::1], boolean[:, :, ::1], boolean[::1])")


@njit(_READ_SIGNATURE, cache=True, nogil=True)
def _read_built(poses, x0, y0, inv_res, nx, ny, inv_bin, bins, nty, ntx, tile, built, stack, out):
    """out[p] = the map value at pose p (False outside the map), as :meth:`RectCSpace._free_building`
    computes it; returns False, leaving ``out`` unfinished, as soon as a pose falls on an unbuilt tile."""
    for p in range(poses.shape[0]):
        fx = (poses[p, 0] - x0) * inv_res
        fy = (poses[p, 1] - y0) * inv_res
        if not (fx >= 0.0 and fx < nx and fy >= 0.0 and fy < ny):
            out[p] = False
            continue
        b = np.int64(np.rint(poses[p, 2] * inv_bin)) % bins
        ix, iy = np.int64(fx), np.int64(fy)
        if not built[(b * nty + iy // tile) * ntx + ix // tile]:
            return False
        out[p] = stack[b, iy, ix]
    return True


def geodesic_distance(free: np.ndarray, res: float, goal_ij: tuple[int, int]) -> np.ndarray:
    """8-connected shortest-path distance (m) from a goal cell over the ``free`` cells (inf elsewhere)."""
    ny, nx = free.shape
    gi, gj = goal_ij
    d = shortest_distances(cell_graph(free, res), int(gi * nx + gj))
    return d.reshape(ny, nx)
