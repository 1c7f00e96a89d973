"""Navigation queries in scene variants, as the NAMO layer needs them (thin layer over the nav planner).

The NAMO planner asks many questions of the form "can the robot drive from A to B in this world?", where
the world is the scene with some boxes moved, removed or with extra forbidden regions. :class:`NavContext`
holds the planner options, builds one occupancy grid per distinct world (cached) and counts the queries.
Its ``cancel`` checker reaches every query made through it (and the searches that share it).
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage
from shapely.geometry import Polygon

from namo_bt.geometry import Pose2
from namo_bt.planning.cancel import CancelChecker, check_cancel
from namo_bt.planning.grid import OccupancyGrid
from namo_bt.planning.navigation import NavResult, plan_path
from namo_bt.scene import Scene

#: World-variant grids kept (least recently used dropped): a 30 x 30 m grid with its caches is ~20-60 MB.
MAX_GRIDS = 24


@dataclass
class NavContext:
    """Planner options plus a grid cache; ``queries`` counts navigation queries for progress/benchmarks."""

    planner: str = "hybrid-astar"
    seed: int = 0
    time_limit: float = 2.0
    resolution: float = 0.05
    queries: int = 0
    _grids: OrderedDict = field(default_factory=OrderedDict, repr=False)
    _fixed: dict = field(default_factory=dict, repr=False)
    pruned: int = 0
    _stamp_cache: dict = field(default_factory=dict, repr=False)   # rasterised boxes by pose
    #: relocation searches of this planning call by their question (namo_bt.planning.relocation_memo)
    relocations: dict = field(default_factory=dict, repr=False)
    #: the caller's cancel checker (:mod:`namo_bt.planning.cancel`), polled by every query of this context
    cancel: CancelChecker | None = field(default=None, repr=False)
    #: the Hybrid A* passes of every query (None: the planner's defaults; see namo_bt.planning.settings)
    search: tuple | None = field(default=None, repr=False)

    def maybe_connected(self, grid: OccupancyGrid, start: Pose2, goal: Pose2, radius: float) -> bool:
        """False only when no path can exist: start and goal are not connected even for the footprint's
        inscribed disc (a necessary condition, sound up to one cell of rounding)."""
        key = ("_disc_labels", round(radius, 4))
        labels = grid.cache.get(key)
        if labels is None:
            mask = grid.clearance_free_mask(radius)          # a distance transform, then a labelling:
            check_cancel(self.cancel, "navigation query")    # each one call of tens of ms on a large map
            labels, _ = ndimage.label(mask, structure=np.ones((3, 3), dtype=bool))
            check_cancel(self.cancel, "navigation query")
            labels = grid.cache[key] = np.pad(labels, 1)     # padded like grid.cell_index
        (si, gi), (sj, gj) = grid.cell_index([start.x, goal.x], [start.y, goal.y])
        h, w = labels.shape
        if not (0 <= si < h and 0 <= gi < h and 0 <= sj < w and 0 <= gj < w):
            return True
        a, b = labels[si, sj], labels[gi, gj]
        return not (a and b and a != b)

    def _stamps(self, base: OccupancyGrid, box, polygon: Polygon) -> list:
        """A box's cells at its pose, rasterised once per pose (worlds differ by a box or two)."""
        key = (id(base), box.id, _pose_key(box.pose), tuple(box.size[:2]))
        st = self._stamp_cache.get(key)
        if st is None:
            if len(self._stamp_cache) > 20000:
                self._stamp_cache.clear()
            st = self._stamp_cache[key] = base.stamps(polygon)
        return st

    def grid(self, world: Scene, extra_polygons: Sequence[Polygon] = (), tag: object = None,
             allowed: Polygon | None = None) -> OccupancyGrid:
        """Occupancy grid of ``world`` (all its movables) plus ``extra_polygons``; ``tag`` names the extras
        for caching (pass a stable hashable value when extras are given)."""
        key = (id(world.fixed), tuple(world.bounds), world_key(world),
               tag if (extra_polygons or allowed is not None) else None)
        g = self._grids.get(key)
        if g is not None:
            self._grids.move_to_end(key)
        else:
            while len(self._grids) >= MAX_GRIDS:      # least recently used first: grids are 10-100 MB
                self._grids.popitem(last=False)
            entry = self._fixed.get(id(world.fixed))
            if entry is None or entry[0] is not world.fixed or entry[1].bounds != tuple(world.bounds):
                entry = (world.fixed, OccupancyGrid.from_polygons(
                    world.bounds, [f.polygon for f in world.fixed], resolution=self.resolution, cancel=self.cancel))
                self._fixed[id(world.fixed)] = entry
            base = entry[1]
            polys = [m.polygon for m in world.movable]
            stamps = []
            for k, (m, p) in enumerate(zip(world.movable, polys, strict=True)):
                if k % 8 == 0:
                    check_cancel(self.cancel, "navigation grid")
                stamps += self._stamps(base, m, p)
            g = base.with_stamps(stamps, polys)
            if extra_polygons or allowed is not None:
                g = g.with_mask(forbidden_mask(g, extra_polygons, allowed, self.cancel), extra_polygons, allowed)
            self._grids[key] = g
        return g

    def plan(self, world: Scene, start: Pose2, goal: Pose2, *, extra_polygons: Sequence[Polygon] = (),
             allowed: Polygon | None = None,
             tag: object = None, time_limit: float | None = None, max_expansions: int | None = None) -> NavResult:
        """A navigation query for the scene's robot footprint and safety margin; ``max_expansions`` bounds
        the search effort (for local queries such as walking round a box: no sampling fallback)."""
        check_cancel(self.cancel, "navigation query")
        grid = self.grid(world, extra_polygons, tag, allowed)
        check_cancel(self.cancel, "navigation query")
        limit = self.time_limit if time_limit is None else time_limit
        # searches are effort-bounded, so the answer does not depend on the time limit (a safety net):
        # cache by world and endpoints only, and never cache a wall-clock timeout
        rkey = (_pose_key(start), _pose_key(goal), max_expansions)
        results = grid.cache.setdefault("_nav_results", {})    # they go with their grid
        cached = results.get(rkey)
        if cached is not None:
            return cached
        result = self._query(grid, world, start, goal, limit, max_expansions)
        if not is_wall_clock_timeout(result):
            results[rkey] = result
        return result

    def _query(self, grid: OccupancyGrid, world: Scene, start: Pose2, goal: Pose2, limit: float,
               max_expansions: int | None = None) -> NavResult:
        self.queries += 1
        fp, margin = world.robot.footprint, world.planner.safety_margin
        grid.prepare_distances(self.cancel)
        # (an end inside the margin leaves along a relaxed motion that the disc check does not know)
        ends_keep_margin = grid.footprint_free(start, fp, margin) and grid.footprint_free(goal, fp, margin)
        if ends_keep_margin and not self.maybe_connected(grid, start, goal, min(fp) / 2.0 + margin):
            self.pruned += 1
            return NavResult("no_path", planner=self.planner,
                             reason="start and goal lie in different free regions (inscribed-disc check)")
        return plan_path(grid, start, goal, world.robot.footprint, world.planner.safety_margin,
                         planner=self.planner, time_limit=limit, seed=self.seed, max_expansions=max_expansions,
                         cancel=self.cancel, search=self.search)


#: Grid rows whose cell centres are tested between two polls of the cancel checker in :func:`forbidden_mask`.
MASK_ROWS = 64


def forbidden_mask(grid: OccupancyGrid, polygons: Sequence[Polygon], allowed: Polygon | None,
                   cancel: CancelChecker | None = None) -> np.ndarray:
    """Cells touched by ``polygons`` or not inside ``allowed`` (vectorised point tests on cell centres,
    polygons grown by half a cell diagonal so every overlapped cell is caught); tested in blocks of
    :data:`MASK_ROWS` rows with ``cancel`` polled between them (a tube on a large map is 200 000 tests)."""
    import shapely

    ny, nx = grid.occupied.shape
    res = grid.resolution
    xs = grid.bounds[0] + (np.arange(nx) + 0.5) * res
    ys = grid.bounds[1] + (np.arange(ny) + 0.5) * res
    gx, gy = np.meshgrid(xs, ys)
    mask = np.zeros((ny, nx), dtype=bool)
    grow = res * 0.7072
    tests = [(poly.buffer(grow), False) for poly in polygons] + ([(allowed, True)] if allowed is not None else [])
    for geom, outside in tests:
        for a in range(0, ny, MASK_ROWS):
            check_cancel(cancel, "navigation grid")
            inside = shapely.contains_xy(geom, gx[a:a + MASK_ROWS], gy[a:a + MASK_ROWS])
            mask[a:a + MASK_ROWS] |= ~inside if outside else inside
    return mask


def is_wall_clock_timeout(result: NavResult) -> bool:
    """A timeout of the wall-clock safety net (depends on machine load), not of an expansion budget."""
    return result.status == "timeout" and "time limit" in result.reason


def _pose_key(p: Pose2) -> tuple[float, float, float]:
    return (round(p.x, 4), round(p.y, 4), round(p.yaw, 4))


def world_key(world: Scene) -> tuple:
    """Hashable identity of a world variant: which boxes are where (fixed obstacles never change)."""
    return tuple((m.id, round(m.pose.x, 4), round(m.pose.y, 4), round(m.pose.yaw, 4)) for m in world.movable)
