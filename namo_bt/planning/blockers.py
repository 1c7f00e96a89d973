"""Reference paths, traversability corridors and key blockers (paper Sec. III-B-1, Eq. 4-5).

With all movable obstacles removed, several distinct reference paths are planned: after each path is
found, its centre line (minus the ends near start and goal) is forbidden and the query is repeated, so
the next path takes another corridor; near-identical paths are dropped. The robot footprint plus safety
margin swept along a path is its corridor C(pi). Movables intersecting C(pi) are the initial blockers
(Eq. 4); those whose individual restoration makes the route infeasible are the key blockers (Eq. 5). The
replanning for Eq. 5 is *path-conditioned*: it is restricted to a tube around the corridor, otherwise a
restored box would just send the query into another corridor and nothing would ever be "key".
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import shapely
from shapely.geometry import LineString, Point, Polygon, box
from shapely.ops import unary_union

from namo_bt.geometry import Pose2, footprint_polygon
from namo_bt.planning.box_raster import densify, path_length
from namo_bt.planning.cancel import CancelChecker, check_cancel
from namo_bt.planning.exact import MARGIN_TOUCH
from namo_bt.planning.ties import rank_with_ties
from namo_bt.planning.world_nav import NavContext
from namo_bt.scene import OVERLAP_TOLERANCE, Scene

#: Paths whose Hausdorff distance is below this (m) are the same reference path.
DUPLICATE_PATH_TOL = 1.0
#: Expansion budget of a query for an alternative reference path (see :func:`reference_paths`).
ALTERNATIVE_EXPANSIONS = 2000
#: Width (m) added around a corridor for the path-conditioned replanning of Eq. 5.
TUBE_WIDTH = 0.6
#: Most vertices of a corridor piece grown into the tube in one call (see :func:`route_tube`).
TUBE_SPLIT_VERTICES = 100
#: Effort bound of one Eq. 5 query: a box whose restoration leaves no route found within it is key
#: (moving a box that did not strictly need moving costs J_man; missing a key blocker fails the plan).
KEY_QUERY_EXPANSIONS = 1500


@dataclass
class ReferencePath:
    """pi_ref_k with its corridor C(pi_ref_k), initial blockers (Eq. 4) and key blockers (Eq. 5)."""

    index: int
    path: list[Pose2]
    length: float
    corridor: Polygon
    initial_blockers: list[str] = field(default_factory=list)
    key_blockers: list[str] = field(default_factory=list)

    def to_json(self) -> dict:
        """A compact view (tree logs): the path and its blockers, not the corridor polygon."""
        return {"index": self.index, "length": round(self.length, 4), "path": [p.as_deg_list() for p in self.path],
                "initial_blockers": list(self.initial_blockers), "key_blockers": list(self.key_blockers)}


def sweep_corridor(path: Sequence[Pose2], footprint: tuple[float, float], margin: float,
                   cancel: CancelChecker | None = None) -> Polygon:
    """C(pi): the union of the robot footprint grown by ``margin`` at every pose of a densified path
    (united in chunks, ``cancel`` polled between them: a 20 m path has 200 poses)."""
    dense = densify(path, max_step=0.1)
    parts = []
    for a in range(0, len(dense), 48):
        check_cancel(cancel, "route corridor")
        parts.append(unary_union([footprint_polygon(p, footprint, margin) for p in dense[a:a + 48]]))
    return unary_union(parts)


def route_tube(corridor: Polygon, width: float, cancel: CancelChecker | None = None) -> Polygon:
    """The corridor grown by ``width``: the tube that confines the path-conditioned queries of Eq. 5.

    Growing distributes over union (the points within ``width`` of A or B are those within ``width`` of
    A, or of B), and one GEOS buffer of a long swept corridor, or of the star a turn on the spot sweeps,
    runs for up to ~100 ms without a chance to poll ``cancel``. So a corridor with many vertices is halved
    across its longer side until each piece has at most :data:`TUBE_SPLIT_VERTICES`, each piece is grown
    on its own with ``cancel`` polled in between, and the grown pieces are united: the same region, to
    within the round joins' polygonal approximation (< 1 mm), in short calls."""
    grown: list[Polygon] = []
    pieces = [corridor]
    while pieces:
        piece = pieces.pop()
        check_cancel(cancel, "route tube")
        if piece.is_empty:
            continue
        if shapely.get_num_coordinates(piece) <= TUBE_SPLIT_VERTICES:
            grown.append(piece.buffer(width))
            continue
        x0, y0, x1, y1 = piece.bounds
        if x1 - x0 >= y1 - y0:
            xm = 0.5 * (x0 + x1)
            halves = (box(x0, y0, xm, y1), box(xm, y0, x1, y1))
        else:
            ym = 0.5 * (y0 + y1)
            halves = (box(x0, y0, x1, ym), box(x0, ym, x1, y1))
        pieces.extend(piece.intersection(h) for h in halves)
    check_cancel(cancel, "route tube")
    return grown[0] if len(grown) == 1 else unary_union(grown)


def in_corridor(region: Polygon, corridor: Polygon) -> bool:
    """Whether a box's ``region`` reaches into a route ``corridor`` (the footprint grown by the margin, swept
    along the route) deeper than the route may graze its margin (:data:`~namo_bt.planning.exact.MARGIN_TOUCH`,
    as a footprint keeps its margin): a box placed right at the corridor's edge, or reported 0.05 deg off
    it, is outside."""
    if region.is_empty or corridor.is_empty or not region.intersects(corridor):
        return False
    core = region.buffer(-MARGIN_TOUCH, join_style="mitre")
    return core.intersection(corridor).area > OVERLAP_TOLERANCE


def initial_blockers(world: Scene, corridor: Polygon, path: Sequence[Pose2] | None = None) -> list[str]:
    """Eq. 4: movables whose region intersects the corridor, ordered by where the path first meets them."""
    hits = [m for m in world.movable if in_corridor(m.polygon, corridor)]
    if path is None:
        return [m.id for m in hits]
    return [m.id for m in sorted(hits, key=lambda m: first_contact_index(world, m.id, path))]


def first_contact_index(world: Scene, obstacle_id: str, path: Sequence[Pose2]) -> int:
    """Index of the first path pose whose footprint (plus margin) touches the obstacle (len(path) if none)."""
    poly = world.movable_by_id(obstacle_id).polygon
    fp, margin = world.robot.footprint, world.planner.safety_margin
    for i, p in enumerate(path):
        if footprint_polygon(p, fp, margin).intersects(poly):
            return i
    return len(path)


def key_blockers(world: Scene, ref: ReferencePath, nav: NavContext, candidates: Sequence[str] | None = None
                 ) -> list[str]:
    """Eq. 5: the initial blockers whose individual restoration (in the reference world, route confined to
    the tube around the corridor) makes the start-goal query fail. Falls back to all initial blockers when
    no single one is key but together they block the route."""
    cands = list(ref.initial_blockers if candidates is None else candidates)
    if not cands:
        return []
    start, goal = world.robot.start, world.robot.goal
    tube: Polygon | None = route_tube(ref.corridor, TUBE_WIDTH, nav.cancel)
    tag: object = ("tube", ref.index)
    empty = world.without_movables()
    if not nav.plan(empty, start, goal, allowed=tube, tag=tag).ok:
        tube, tag = None, None   # the tube is too tight for the planner: condition on the whole map
    keys = []
    for oid in cands:
        restored = world.without_movables([m for m in world.movable_ids if m != oid])
        if not nav.plan(restored, start, goal, allowed=tube, tag=tag, max_expansions=KEY_QUERY_EXPANSIONS).ok:
            keys.append(oid)
    if not keys:
        together = world.without_movables([m for m in world.movable_ids if m not in cands])
        if not nav.plan(together, start, goal, allowed=tube, tag=tag, max_expansions=KEY_QUERY_EXPANSIONS).ok:
            keys = list(cands)
    return keys


def path_block(path: Sequence[Pose2], start: Pose2, goal: Pose2, keep_clear: float, width: float = 0.1
               ) -> Polygon | None:
    """A thin polygon along the path's centre line, minus discs of radius ``keep_clear`` at start and goal."""
    pts = [(p.x, p.y) for p in densify(path, max_step=0.1)]
    if len(pts) < 2:
        return None
    line = LineString(pts).buffer(width / 2.0)
    clear = unary_union([Point(start.x, start.y).buffer(keep_clear), Point(goal.x, goal.y).buffer(keep_clear)])
    block = line.difference(clear)
    return None if block.is_empty else block


def reference_paths(world: Scene, nav: NavContext, max_paths: int = 3, max_queries: int = 5,
                    progress: Callable[[str], None] | None = None,
                    alternative_expansions: int = ALTERNATIVE_EXPANSIONS,
                    keep: Sequence[str] = ()) -> list[ReferencePath]:
    """Several distinct reference paths pi_ref_k with all movables removed, shortest first.

    The first is a full query. Each further one must avoid a thin wall along the previous paths, which
    leaves the heuristic little to go on near the wall's ends: those queries get a bounded effort
    (``alternative_expansions``, no sampling fallback), so a scene without another way does not pay
    seconds to prove it. The movables in ``keep`` stay where they are, as obstacles (boxes that cannot
    be relocated: the route goes round them).
    """
    empty = world.without_movables([m for m in world.movable_ids if m not in set(keep)])
    start, goal = world.robot.start, world.robot.goal
    fp, margin = world.robot.footprint, world.planner.safety_margin
    keep_clear = 0.5 * (fp[0] ** 2 + fp[1] ** 2) ** 0.5 + margin + 0.3
    blocks: list[Polygon] = []
    found: list[ReferencePath] = []
    for q in range(max_queries):
        res = nav.plan(empty, start, goal, extra_polygons=blocks, tag=("refs", tuple(keep), q),
                       max_expansions=alternative_expansions if q else None)
        if not res.ok:
            if q and progress:
                progress(f"no further reference path ({res.status} after {res.expansions} expansions)")
            break
        path = list(res.path)
        line = LineString([(p.x, p.y) for p in path]) if len(path) > 1 else None
        duplicate = line is not None and any(
            line.hausdorff_distance(LineString([(p.x, p.y) for p in r.path])) < DUPLICATE_PATH_TOL for r in found
        )
        if not duplicate:
            found.append(ReferencePath(len(found), path, path_length(path),
                                       sweep_corridor(path, fp, margin, nav.cancel)))
            if progress:
                progress(f"reference path {len(found)}: {found[-1].length:.2f} m")
            if len(found) >= max_paths:
                break
        block = path_block(path, start, goal, keep_clear)
        if block is None:
            break
        blocks.append(block)
    # shortest first; paths of equal length (a symmetric detour) keep the order they were found in
    found = rank_with_ties(found, [r.length for r in found], list(range(len(found))))
    for i, r in enumerate(found):
        r.index = i
    return found


def infer_blockers(world: Scene, nav: NavContext, max_paths: int = 3,
                   progress: Callable[[str], None] | None = None) -> list[ReferencePath]:
    """Reference paths with their initial and key blockers filled in (Eq. 4-5)."""
    refs = reference_paths(world, nav, max_paths=max_paths, progress=progress)
    for r in refs:
        fill_blockers(world, r, nav, progress)
    return refs


def fill_blockers(world: Scene, ref: ReferencePath, nav: NavContext,
                  progress: Callable[[str], None] | None = None) -> ReferencePath:
    """Fill in the initial (Eq. 4) and key (Eq. 5) blockers of one reference path."""
    ref.initial_blockers = initial_blockers(world, ref.corridor, ref.path)
    check_cancel(nav.cancel, "key blockers")
    ref.key_blockers = key_blockers(world, ref, nav)
    if progress:
        progress(f"reference path {ref.index + 1}: initial blockers {ref.initial_blockers or '-'}, "
                 f"key blockers {ref.key_blockers or '-'}")
    return ref
