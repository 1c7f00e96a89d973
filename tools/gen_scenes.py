"""Procedural NAMO scene families with seeds, each scene solvable by construction (issue 16).

A generated scene is plain data in the scene-file schema (``namo_bt.scene.scene_from_dict``). Every scene
comes with a *witness*: the boxes to push, in order, each along one straight direction by a given distance,
after which a path for the robot exists. The witness is verified here with exact geometry (shapely), for a
differential-drive robot with the default 0.9 x 0.6 m footprint and a 0.1 m margin:

* the robot may turn on the spot wherever a disc of radius ``TURN_RADIUS`` (half the diagonal of the
  footprint grown by the margin on every side: the planner keeps its margin as a rectangle round the
  footprint, so a turning robot sweeps that rectangle's circumcircle) is free, and may move freely inside
  one connected region of such centres;
* it may drive straight along a *lane* (a rectangle as wide as the footprint + 2 x margin, as long as the
  segment + the footprint length) that is free, between two such regions (a doorway, a narrow corridor);
* a push: the robot stands ``PUSH_BACKOFF`` m behind the pushed face (the arm pusher's TCP reach), reaches
  that pose along a free lane from a turning spot at least ``PUSH_STANDOFF`` further behind it (the
  pre-contact pose every contact starts from), and the swept box and swept robot lane are free; afterwards
  it backs out along the same line to the nearest turning spot.

So a failure on a generated scene is the planner's or the executor's, not the scene's. The witness is
written into the scene's ``description`` in words and as a machine-readable tail (``witness-data: ...``)
that :func:`parse_witness` reads back.

CLI: ``python tools/gen_scenes.py --out DIR [--families a,b] [--per-family N] [--seed S]``.
"""

from __future__ import annotations

import argparse
import math
import random
import re
import sys
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import shapely
import yaml
from shapely.affinity import translate
from shapely.geometry import LineString, Point, Polygon, box
from shapely.ops import unary_union
from shapely.strtree import STRtree

FOOTPRINT = (0.9, 0.6)
MARGIN = 0.1
#: A robot centred in a free disc of this radius can turn on the spot, its margin rectangle included
#: (hypot(0.55, 0.40) = 0.680 m; the footprint's own diagonal plus a round margin, 0.641 m, is not enough
#: for a planner that inflates the footprint by a rectangle, as ours does).
TURN_RADIUS = math.hypot(FOOTPRINT[0] / 2 + MARGIN, FOOTPRINT[1] / 2 + MARGIN)
LANE_WIDTH = FOOTPRINT[1] + 2 * MARGIN
#: Base centre behind the pushed face: the arm pusher's nominal TCP reach (``ROBOT.push_tcp_forward``).
PUSH_BACKOFF = 0.62
#: The robot makes contact driving straight in from this far behind its contact pose (the planner's
#: pre-contact distance, ``PushSearchParams.standoff``): a witness must leave it that room.
PUSH_STANDOFF = 0.3
#: Start and goal footprints keep at least this much clearance to everything.
POSE_CLEARANCE = 0.2
WALL = (0.15, 0.3)          # wall thickness range
BOX_SIZE = (0.4, 1.4)
MASS = (5.0, 25.0)
FRICTION = (0.3, 0.7)
HEIGHT = (0.4, 0.8)
AREA_TOL = 1e-6
PUSH_STEP = 0.1
MAX_ATTEMPTS = 60
#: An off-centre push turns the box unless a fixed obstacle beside it holds it: a probe this far (m)
#: beside the leading corner on the side the box's front swings to, and this far back from the front,
#: must lie in a fixed obstacle (or outside the bounds) over the whole push (a box pressed 2 mm from a wall).
HOLD_PROBE = 0.02


# ======================================================================================================
# Witness records
# ======================================================================================================

@dataclass(frozen=True)
class Push:
    """Push box ``box`` along ``direction_deg`` (world frame) by ``distance`` m.

    ``offset`` shifts the robot's line sideways (left of the direction, m) from the box centre, e.g. to keep
    the robot off a wall the box slides along.
    """

    box: str
    direction_deg: float
    distance: float
    offset: float = 0.0

    @property
    def unit(self) -> tuple[float, float]:
        a = math.radians(self.direction_deg)
        return (math.cos(a), math.sin(a))


@dataclass(frozen=True)
class Lane:
    """A straight drive the robot may use between two turning spots (e.g. through a doorway)."""

    a: tuple[float, float]
    b: tuple[float, float]


@dataclass(frozen=True)
class Witness:
    """A construction certificate: pushes in order, extra lanes, and whether no push is needed at all."""

    pushes: tuple[Push, ...] = ()
    lanes: tuple[Lane, ...] = ()
    also_without_push: bool = False          # detour: an open detour exists as well
    distractors: tuple[str, ...] = ()        # boxes that never need to move

    def with_distance(self, index: int, distance: float) -> Witness:
        pushes = list(self.pushes)
        pushes[index] = replace(pushes[index], distance=round(distance, 3))
        return replace(self, pushes=tuple(pushes))


@dataclass(frozen=True)
class WitnessCheck:
    """Outcome of :func:`check_witness`; ``grow`` names the push whose distance is too short, if known."""

    ok: bool
    stage: str = ""
    reason: str = ""
    grow: int | None = None


@dataclass
class Generated:
    """One generated scene: its schema dict, its witness and the generator's own checks."""

    family: str
    seed: int
    scene: dict[str, Any]
    witness: Witness
    blocked: bool            # no route without moving a box (necessary-condition check)
    goal_box: str | None = None   # goal_covered: the box standing on the goal

    @property
    def name(self) -> str:
        return self.scene["name"]


# ======================================================================================================
# Geometry of a scene dict
# ======================================================================================================

def _rect(center: Iterable[float], size: Iterable[float], yaw_deg: float) -> Polygon:
    """A rotated rectangle (the same corners as ``namo_bt.geometry.rectangle_polygon``, without numpy)."""
    (cx, cy), (sx, sy) = list(center)[:2], list(size)[:2]
    a = math.radians(yaw_deg)
    c, s, hl, hw = math.cos(a), math.sin(a), sx / 2, sy / 2
    return Polygon([(cx + c * x - s * y, cy + s * x + c * y) for x, y in ((hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw))])


def fixed_polygon(item: dict[str, Any]) -> Polygon:
    """Polygon of a ``fixed`` entry (box or polygon form)."""
    if "polygon" in item:
        return Polygon(item["polygon"])
    return _rect(item["center"], item["size"], item.get("yaw", 0.0))


def box_polygon(item: dict[str, Any], shift: tuple[float, float] = (0.0, 0.0)) -> Polygon:
    """Footprint of a ``movable`` entry, optionally translated by ``shift``."""
    c = item["center"]
    return _rect((c[0] + shift[0], c[1] + shift[1]), item["size"], item.get("yaw", 0.0))


def robot_polygon(pose: Iterable[float], grow: float = 0.0) -> Polygon:
    x, y, yaw = pose
    return _rect((x, y), (FOOTPRINT[0] + 2 * grow, FOOTPRINT[1] + 2 * grow), yaw)


def lane_polygon(a: tuple[float, float], b: tuple[float, float]) -> Polygon:
    """The area the robot (plus margin) sweeps driving straight from ``a`` to ``b`` aligned with it."""
    length = math.dist(a, b)
    yaw = math.degrees(math.atan2(b[1] - a[1], b[0] - a[0])) if length > 1e-9 else 0.0
    mid = ((a[0] + b[0]) / 2, (a[1] + b[1]) / 2)
    return _rect(mid, (length + FOOTPRINT[0], LANE_WIDTH), yaw)


class World:
    """Bounds, fixed obstacles and box positions of a scene, with the free-space queries the witness needs."""

    def __init__(self, scene: dict[str, Any], shifts: dict[str, tuple[float, float]] | None = None,
                 cache: dict[Any, World] | None = None):
        self.scene = scene
        self.cache = {} if cache is None else cache     # worlds of this scene by box shifts (fitting reuses them)
        self.bounds = box(*scene["bounds"])
        self.inside = self.bounds.buffer(1e-9, join_style=2)
        self.fixed = [fixed_polygon(f) for f in scene.get("fixed") or []]
        self.shifts = dict(shifts or {})
        self.boxes = {m["id"]: box_polygon(m, self.shifts.get(m["id"], (0.0, 0.0)))
                      for m in scene.get("movable") or []}
        self._union: dict[tuple[str, ...], Any] = {}
        self._regions: list[Polygon] | None = None
        self.links: dict[tuple[Lane, ...], _Links] = {}

    def moved(self, box_id: str, dx: float, dy: float) -> World:
        """The world after translating ``box_id`` by (dx, dy)."""
        shifts = dict(self.shifts)
        ox, oy = shifts.get(box_id, (0.0, 0.0))
        shifts[box_id] = (round(ox + dx, 9), round(oy + dy, 9))
        key = tuple(sorted(shifts.items()))
        if key not in self.cache:
            self.cache[key] = World(self.scene, shifts, self.cache)
        return self.cache[key]

    def linked(self, lanes: tuple[Lane, ...]) -> _Links:
        """Connectivity of the turning regions through ``lanes`` (cached per world)."""
        if lanes not in self.links:
            self.links[lanes] = _Links(self, lanes)
        return self.links[lanes]

    def obstacles(self, skip: tuple[str, ...] = ()) -> Any:
        if skip not in self._union:
            polys = self.fixed + [p for k, p in self.boxes.items() if k not in skip]
            self._union[skip] = unary_union(polys) if polys else Polygon()
        return self._union[skip]

    def is_free(self, poly: Polygon, skip: tuple[str, ...] = ()) -> bool:
        """Inside the bounds and not overlapping any obstacle (touching is allowed)."""
        if not self.inside.contains(poly):
            return False
        return self.obstacles(skip).intersection(poly).area <= AREA_TOL

    def turning_regions(self) -> list[Polygon]:
        """Connected regions of centres where the robot can turn on the spot."""
        if self._regions is None:
            inner = self.bounds.buffer(-TURN_RADIUS, join_style=2)
            grown = self.obstacles().buffer(TURN_RADIUS + 0.005, quad_segs=8)
            free = inner.difference(grown)
            self._regions = [g for g in getattr(free, "geoms", [free]) if not g.is_empty]
            for g in self._regions:
                shapely.prepare(g)
        return self._regions

    def region_of(self, xy: tuple[float, float]) -> int | None:
        for i, g in enumerate(self.turning_regions()):
            if shapely.contains_xy(g, xy[0], xy[1]):
                return i
        return None


# ======================================================================================================
# Witness check
# ======================================================================================================

class _Links:
    """Union-find over the turning regions of one world, joined by the free lanes."""

    def __init__(self, world: World, lanes: Iterable[Lane]):
        self.world = world
        self.parent = list(range(len(world.turning_regions())))
        for lane in lanes:
            ra, rb = world.region_of(lane.a), world.region_of(lane.b)
            if ra is not None and rb is not None and world.is_free(lane_polygon(lane.a, lane.b)):
                self.parent[self.find(ra)] = self.find(rb)

    def find(self, i: int) -> int:
        while self.parent[i] != i:
            self.parent[i] = self.parent[self.parent[i]]
            i = self.parent[i]
        return i

    def joined(self, a: int | None, b: int | None) -> bool:
        return a is not None and b is not None and self.find(a) == self.find(b)


def push_pose(world: World, push: Push) -> tuple[float, float]:
    """Robot centre for ``push``: ``PUSH_BACKOFF`` behind the box's rear extent along the direction."""
    ux, uy = push.unit
    poly = world.boxes[push.box]
    c = poly.centroid
    ext = max((x - c.x) * ux + (y - c.y) * uy for x, y in poly.exterior.coords)
    back = ext + PUSH_BACKOFF
    return (c.x - ux * back - uy * push.offset, c.y - uy * back + ux * push.offset)


def precontact_pose(pose: tuple[float, float], unit: tuple[float, float]) -> tuple[float, float]:
    """Robot centre ``PUSH_STANDOFF`` behind the push pose ``pose`` (pushing along ``unit``)."""
    return (pose[0] - unit[0] * PUSH_STANDOFF, pose[1] - unit[1] * PUSH_STANDOFF)


def spot_behind(world: World, pose: tuple[float, float], unit: tuple[float, float],
                skip: tuple[str, ...] = (), reach: float = 8.0) -> tuple[float, float] | None:
    """The nearest turning spot straight behind ``pose`` that a free lane joins to it (or None)."""
    steps = int(reach / 0.05)
    for i in range(steps + 1):
        p = (pose[0] - unit[0] * 0.05 * i, pose[1] - unit[1] * 0.05 * i)
        if world.region_of(p) is not None and world.is_free(lane_polygon(p, pose), skip):
            return p
    return None


def _fail(stage: str, reason: str, grow: int | None = None) -> WitnessCheck:
    return WitnessCheck(False, stage, reason, grow)


def _check_push(world: World, push: Push, index: int, here: int | None, links: _Links
                ) -> tuple[WitnessCheck | None, World, tuple[float, float] | None]:
    """Approach, sweep and back-out of one push; returns (failure or None, world after, robot spot)."""
    if push.box not in world.boxes:
        return _fail(f"push {index}", f"no box '{push.box}'"), world, None
    u = push.unit
    pose = push_pose(world, push)
    spot = spot_behind(world, precontact_pose(pose, u), u)
    if spot is None or not world.is_free(lane_polygon(spot, pose)):
        return _fail(f"push {index}", "no turning spot behind the pre-contact pose"), world, None
    if not links.joined(here, world.region_of(spot)):
        return _fail(f"approach {index}", "push pose not reachable", grow=index - 1 if index else None), world, None
    dx, dy = u[0] * push.distance, u[1] * push.distance
    swept = unary_union([world.boxes[push.box], translate(world.boxes[push.box], dx, dy)]).convex_hull
    if not world.is_free(swept, skip=(push.box,)):
        return _fail(f"push {index}", "box sweep hits an obstacle"), world, None
    end = (pose[0] + dx, pose[1] + dy)
    if not world.is_free(lane_polygon(pose, end), skip=(push.box,)):
        return _fail(f"push {index}", "robot sweep hits an obstacle"), world, None
    if push.offset and not held_while_pushed(world, push):
        return _fail(f"push {index}", "an off-centre push turns the box: no wall holds it on the side it "
                                      "turns to"), world, None
    after = world.moved(push.box, dx, dy)
    back = spot_behind(after, end, u)
    if back is None:
        return _fail(f"retreat {index}", "no turning spot behind the robot after the push"), after, None
    return None, after, back


def held_while_pushed(world: World, push: Push) -> bool:
    """Whether a fixed obstacle holds the box of an off-centre push over the whole push, so that it slides
    along it instead of turning.

    Pushed along u with the robot's line ``offset`` to the left of its centre, the box turns away from the
    robot's line: its front swings right for a positive offset, left for a negative one. A wall beside the
    leading corner on that side stops the turn (measured in PyBullet on against_wall-21000: held, the box
    slid 1.2 m along its wall and turned 5.6 deg; over a doorway, unheld, it turned 90 deg in 1.4 m).
    """
    ux, uy = push.unit
    side = -1.0 if push.offset > 0 else 1.0            # +1: the front swings to the left of u
    sx, sy = -uy * side, ux * side
    poly = world.boxes[push.box]
    c = poly.centroid
    front = max((x - c.x) * ux + (y - c.y) * uy for x, y in poly.exterior.coords)
    lateral = max((x - c.x) * sx + (y - c.y) * sy for x, y in poly.exterior.coords)
    fixed = unary_union(world.fixed) if world.fixed else Polygon()
    steps = max(1, math.ceil(push.distance / PUSH_STEP))
    for k in range(steps + 1):
        along = front - HOLD_PROBE + push.distance * k / steps
        probe = Point(c.x + ux * along + sx * (lateral + HOLD_PROBE), c.y + uy * along + sy * (lateral + HOLD_PROBE))
        if not (fixed.contains(probe) or not world.bounds.contains(probe)):
            return False
    return True


def check_witness(scene: dict[str, Any], witness: Witness, world: World | None = None) -> WitnessCheck:
    """Verify that the witness's pushes, done in order, leave a robot path from start to goal.

    ``world``: the scene's initial :class:`World`, to reuse its cached geometry over repeated checks.
    """
    world = world or World(scene)
    first = world
    start, goal = tuple(scene["robot"]["start"][:2]), tuple(scene["robot"]["goal"][:2])
    here = world.region_of(start)
    if here is None:
        return _fail("start", "robot cannot turn at its start")
    for i, push in enumerate(witness.pushes):
        failure, world, spot = _check_push(world, push, i, here, world.linked(witness.lanes))
        if failure is not None:
            return failure
        here = world.region_of(spot)
    if not world.linked(witness.lanes).joined(here, world.region_of(goal)):
        return _fail("goal", "goal not reachable after the pushes",
                     grow=len(witness.pushes) - 1 if witness.pushes else None)
    if witness.also_without_push:
        return check_witness(scene, replace(witness, pushes=(), also_without_push=False), first)
    return WitnessCheck(True)


def is_blocked(scene: dict[str, Any]) -> bool:
    """True when no route exists without moving boxes, by a necessary condition.

    Any robot route keeps the base centre at least half the footprint width from every obstacle, so if the
    free space shrunk by that much does not join start and goal, no route exists.
    """
    world = World(scene)
    free = world.bounds.buffer(-FOOTPRINT[1] / 2, join_style=2).difference(
        world.obstacles().buffer(FOOTPRINT[1] / 2 - 1e-3, quad_segs=8))
    start, goal = Point(scene["robot"]["start"][:2]), Point(scene["robot"]["goal"][:2])
    for g in getattr(free, "geoms", [free]):
        if g.contains(start):
            return not g.contains(goal)
    return True


def fit_pushes(scene: dict[str, Any], witness: Witness, d_max: float = 3.0) -> Witness | None:
    """Lengthen the witness's pushes (from their initial distances) until it checks, or None."""
    world = World(scene)
    for _ in range(200):
        res = check_witness(scene, witness, world)
        if res.ok:
            return witness
        k = res.grow
        if k is None or witness.pushes[k].distance + PUSH_STEP > d_max + 1e-9:
            return None
        witness = witness.with_distance(k, witness.pushes[k].distance + PUSH_STEP)
    return None


# ======================================================================================================
# Drafts: scenes under construction (canonical frame, walls vertical)
# ======================================================================================================

@dataclass
class Draft:
    """A scene being built: schema pieces, witness and words for the description."""

    family: str
    seed: int
    bounds: list[float]
    fixed: list[dict[str, Any]] = field(default_factory=list)
    movable: list[dict[str, Any]] = field(default_factory=list)
    start: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    goal: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    witness: Witness = Witness()
    text: str = ""
    expect_blocked: bool = True
    goal_box: str | None = None              # goal_covered: the box standing on the goal

    def to_scene(self) -> dict[str, Any]:
        return {
            "name": f"{self.family}-{self.seed}",
            "description": self.text,
            "bounds": [round(v, 4) for v in self.bounds],
            "robot": {"footprint": list(FOOTPRINT), "start": self.start, "goal": self.goal},
            "fixed": self.fixed,
            "movable": self.movable,
        }


def _r(v: float) -> float:
    return round(float(v), 4)


def add_wall(d: Draft, wid: str, x0: float, y0: float, x1: float, y1: float) -> None:
    """Axis-aligned fixed rectangle with corners (x0, y0), (x1, y1); empty ones are skipped."""
    if x1 - x0 > 1e-6 and y1 - y0 > 1e-6:
        d.fixed.append({"id": wid, "center": [_r((x0 + x1) / 2), _r((y0 + y1) / 2)],
                        "size": [_r(x1 - x0), _r(y1 - y0)], "yaw": 0.0})


def wall_with_doors(d: Draft, wid: str, x: float, t: float, doors: list[tuple[float, float]]) -> list[Lane]:
    """A vertical wall across the bounds at ``x`` (thickness ``t``) with doors (centre y, width).

    Returns a lane through each door, between turning spots on either side.
    """
    y = d.bounds[1]
    lanes = []
    for i, (yc, width) in enumerate(sorted(doors)):
        add_wall(d, f"{wid}_{i}", x - t / 2, y, x + t / 2, yc - width / 2)
        y = yc + width / 2
        off = t / 2 + TURN_RADIUS + 0.02
        lanes.append(Lane((_r(x - off), _r(yc)), (_r(x + off), _r(yc))))
    add_wall(d, f"{wid}_{len(doors)}", x - t / 2, y, x + t / 2, d.bounds[3])
    return lanes


def add_box(d: Draft, rng: random.Random, bid: str, cx: float, cy: float, sx: float, sy: float,
            yaw: float = 0.0) -> dict[str, Any]:
    """A movable box with random height, mass and friction."""
    item = {"id": bid, "center": [_r(cx), _r(cy)], "size": [_r(sx), _r(sy), _r(rng.uniform(*HEIGHT))],
            "yaw": _r(yaw), "mass": _r(rng.uniform(*MASS)), "friction": _r(rng.uniform(*FRICTION))}
    d.movable.append(item)
    return item


def _occupied(d: Draft) -> Any:
    return unary_union([fixed_polygon(f) for f in d.fixed] + [box_polygon(m) for m in d.movable])


def sample_pose(d: Draft, rng: random.Random, region: tuple[float, float, float, float],
                avoid: Polygon | None = None) -> list[float] | None:
    """A robot pose in ``region`` with a turning disc and ``POSE_CLEARANCE`` free around it (or None)."""
    occ = _occupied(d)
    inner = box(*d.bounds).buffer(-TURN_RADIUS)
    for _ in range(300):
        x, y = rng.uniform(region[0], region[2]), rng.uniform(region[1], region[3])
        pose = [_r(x), _r(y), _r(rng.uniform(-180.0, 180.0))]
        if not inner.contains(Point(x, y)) or occ.distance(Point(x, y)) < TURN_RADIUS:
            continue
        if avoid is not None and avoid.distance(robot_polygon(pose)) < POSE_CLEARANCE:
            continue
        if occ.distance(robot_polygon(pose)) >= POSE_CLEARANCE:
            return pose
    return None


def box_size(rng: random.Random, lo: float = BOX_SIZE[0], hi: float = BOX_SIZE[1]) -> float:
    return rng.uniform(max(lo, BOX_SIZE[0]), min(hi, BOX_SIZE[1]))


class Scatter:
    """Places many boxes quickly: a grid hash of placed footprints instead of one growing union."""

    CELL = 1.5

    def __init__(self, d: Draft, keepout: Any, gap: float = 0.1):
        self.d, self.keepout, self.gap = d, keepout, gap
        self.area = box(*d.bounds).buffer(-gap)
        self.static = _occupied(d)
        self.grid: dict[tuple[int, int], list[Polygon]] = {}

    def _cells(self, poly: Polygon) -> Iterable[tuple[int, int]]:
        x0, y0, x1, y1 = poly.bounds
        for i in range(int((x0 - self.gap) // self.CELL), int((x1 + self.gap) // self.CELL) + 1):
            for j in range(int((y0 - self.gap) // self.CELL), int((y1 + self.gap) // self.CELL) + 1):
                yield (i, j)

    def fits(self, poly: Polygon) -> bool:
        if not self.area.contains(poly) or self.static.distance(poly) < self.gap:
            return False
        if self.keepout is not None and self.keepout.intersects(poly):
            return False
        return all(q.distance(poly) >= self.gap for c in self._cells(poly) for q in self.grid.get(c, ()))

    def place(self, rng: random.Random, bid: str, region: tuple[float, float, float, float]) -> bool:
        """Try a few random boxes in ``region``; add the first that fits."""
        for _ in range(40):
            sx, sy, yaw = box_size(rng), box_size(rng), rng.uniform(-90.0, 90.0)
            c = (rng.uniform(region[0], region[2]), rng.uniform(region[1], region[3]))
            poly = _rect(c, (sx, sy), yaw)
            if self.fits(poly):
                add_box(self.d, rng, bid, c[0], c[1], sx, sy, yaw)
                for cell in self._cells(poly):
                    self.grid.setdefault(cell, []).append(poly)
                return True
        return False


# ======================================================================================================
# Witness route and keep-out (where distractors must not go)
# ======================================================================================================

def witness_points(scene: dict[str, Any], witness: Witness) -> list[tuple[float, float]]:
    """Key robot positions of the witness: start, per push (spot, pose, end, back-out spot), goal."""
    world = World(scene)
    pts = [tuple(scene["robot"]["start"][:2])]
    for push in witness.pushes:
        u = push.unit
        pose = push_pose(world, push)
        spot = spot_behind(world, precontact_pose(pose, u), u) or pose
        end = (pose[0] + u[0] * push.distance, pose[1] + u[1] * push.distance)
        world = world.moved(push.box, u[0] * push.distance, u[1] * push.distance)
        pts += [spot, pose, end, spot_behind(world, end, u) or end]
    pts.append(tuple(scene["robot"]["goal"][:2]))
    return pts


def keepout(scene: dict[str, Any], witness: Witness, width: float = 1.0) -> Any:
    """A band around the witness's robot route and the pushed boxes' sweeps, start and goal."""
    pts = witness_points(scene, witness)
    parts = [LineString(pts).buffer(TURN_RADIUS + width)]
    parts += [LineString([lane.a, lane.b]).buffer(TURN_RADIUS + 0.2) for lane in witness.lanes]
    world = World(scene)
    for push in witness.pushes:
        u = push.unit
        moved = translate(world.boxes[push.box], u[0] * push.distance, u[1] * push.distance)
        parts.append(unary_union([world.boxes[push.box], moved]).convex_hull.buffer(0.5))
        world = world.moved(push.box, u[0] * push.distance, u[1] * push.distance)
    return unary_union(parts)


def fit(d: Draft, d_max: float = 3.0) -> bool:
    """Fit the draft's push distances so that its witness checks; False when impossible."""
    w = fit_pushes(d.to_scene(), d.witness, d_max)
    if w is None:
        return False
    d.witness = w
    return True


def scatter_distractors(d: Draft, rng: random.Random, n: int, region: tuple[float, float, float, float],
                        prefix: str = "d", width: float = 1.0, check_each: bool = True) -> bool:
    """Add up to ``n`` boxes outside the witness keep-out; with ``check_each`` each must keep it valid."""
    scat = Scatter(d, keepout(d.to_scene(), d.witness, width))
    placed: list[str] = []
    for _ in range(n * 3):
        if len(placed) >= n:
            break
        bid = f"{prefix}{len(placed) + 1}"
        if not scat.place(rng, bid, region):
            continue
        if check_each and not check_witness(d.to_scene(), d.witness).ok:
            d.movable.pop()
            continue
        placed.append(bid)
    d.witness = replace(d.witness, distractors=d.witness.distractors + tuple(placed))
    return bool(placed) or n == 0


# ======================================================================================================
# Families (canonical frame: walls vertical, robot starts on the left; rotated/mirrored afterwards)
# ======================================================================================================

def two_rooms(rng: random.Random, family: str, seed: int, width: tuple[float, float] = (9.0, 13.0),
              height: tuple[float, float] = (6.0, 9.0), split: tuple[float, float] = (0.4, 0.6)
              ) -> tuple[Draft, float, float]:
    """An empty world and the x and thickness of a wall that splits it into two rooms."""
    w, h = rng.uniform(*width), rng.uniform(*height)
    d = Draft(family, seed, [0.0, 0.0, _r(w), _r(h)])
    return d, _r(w * rng.uniform(*split)), _r(rng.uniform(*WALL))


def place_robot(d: Draft, rng: random.Random, start_region: tuple[float, float, float, float],
                goal_region: tuple[float, float, float, float]) -> bool:
    """Sample start and goal poses (with turning discs) in the two regions."""
    start = sample_pose(d, rng, start_region)
    goal = sample_pose(d, rng, goal_region, avoid=None if start is None else robot_polygon(start))
    if start is None or goal is None:
        return False
    d.start, d.goal = start, goal
    return True


def rooms_regions(d: Draft, x0: float, x1: float) -> tuple[float, float, float, float]:
    return (x0 + TURN_RADIUS, d.bounds[1] + TURN_RADIUS, x1 - TURN_RADIUS, d.bounds[3] - TURN_RADIUS)


def door_box(d: Draft, rng: random.Random, wx: float, t: float, clearance: tuple[float, float],
             bid: str = "door_box", y: float | None = None) -> tuple[list[Lane], str]:
    """A wall at ``wx`` whose single doorway a box fills with ``clearance`` (m) on each side."""
    bw, c, depth = box_size(rng, 0.82, 1.4), rng.uniform(*clearance), box_size(rng)
    door = bw + 2 * c
    yd = y if y is not None else rng.uniform(d.bounds[1] + door / 2 + 1.2, d.bounds[3] - door / 2 - 1.2)
    lanes = wall_with_doors(d, f"wall_{bid}", wx, t, [(yd, door)])
    add_box(d, rng, bid, wx, yd, depth, bw)
    words = (f"a {t:.2f} m wall with a {door:.2f} m doorway; box {bid} "
             f"({depth:.2f} x {bw:.2f} m) fills it, {100 * c:.0f} cm clearance per side")
    return lanes, words


def fam_doorway_tight(rng: random.Random, seed: int) -> Draft | None:
    """Two rooms; a box fills the doorway with 2-15 cm clearance per side; push it into the far room."""
    d, wx, t = two_rooms(rng, "doorway_tight", seed)
    lanes, words = door_box(d, rng, wx, t, (0.02, 0.15))
    if not place_robot(d, rng, rooms_regions(d, 0.0, wx - t / 2), rooms_regions(d, wx + t / 2, d.bounds[2])):
        return None
    d.text = f"Two rooms: {words}."
    d.witness = Witness(pushes=(Push("door_box", 0.0, 1.0),), lanes=tuple(lanes))
    return d if fit(d) else None


def fam_wide_gap(rng: random.Random, seed: int) -> Draft | None:
    """Two rooms joined by a wide gap that 2-3 boxes fill side by side; push one of them out."""
    d, wx, t = two_rooms(rng, "wide_gap", seed, height=(7.0, 10.0))
    widths = [box_size(rng, 0.82, 1.3) for _ in range(rng.choice((2, 3)))]
    spacing, c = [rng.uniform(0.005, 0.03) for _ in widths[1:]], rng.uniform(0.02, 0.1)
    gap = sum(widths) + sum(spacing) + 2 * c
    y0 = rng.uniform(d.bounds[1] + 1.0, d.bounds[3] - 1.0 - gap)
    wall_with_doors(d, "wall", wx, t, [(y0 + gap / 2, gap)])
    y = y0 + c
    for i, bw in enumerate(widths):
        add_box(d, rng, f"gap_box{i + 1}", wx, y + bw / 2, box_size(rng), bw)
        y += bw + (spacing[i] if i < len(spacing) else 0.0)
    if not place_robot(d, rng, rooms_regions(d, 0.0, wx - t / 2), rooms_regions(d, wx + t / 2, d.bounds[2])):
        return None
    mid = (d.start[1] + d.goal[1]) / 2
    order = sorted(d.movable, key=lambda m: abs(m["center"][1] - mid))
    d.text = (f"Two rooms; the wall between them has a {gap:.2f} m gap filled by "
              f"{len(widths)} boxes side by side ({', '.join(f'{w:.2f}' for w in widths)} m wide).")
    for m in order:
        d.witness = Witness(pushes=(Push(m["id"], 0.0, 1.0),))
        if fit(d):
            return d
    return None


def fam_l_corridor(rng: random.Random, seed: int) -> Draft | None:
    """An L-shaped corridor with a box at the corner; push it into the dead-end niche beyond the turn."""
    w, h, cw = rng.uniform(9.0, 13.0), rng.uniform(8.0, 12.0), rng.uniform(1.35, 1.8)
    d = Draft("l_corridor", seed, [0.0, 0.0, _r(w), _r(h)])
    yc, xc = rng.uniform(0.6, 2.0), rng.uniform(0.5 * w, w - 3.5)
    bx = box_size(rng, cw - 0.55, cw - 0.1)
    by = box_size(rng, cw - 0.5, cw - 0.08)
    niche = bx + rng.uniform(1.0, 2.0)
    add_wall(d, "wall_below", 0.0, 0.0, w, yc)
    add_wall(d, "block_left", 0.0, yc + cw, xc - cw / 2, h)
    add_wall(d, "block_right", xc + cw / 2, yc + cw, w, h)
    add_wall(d, "niche_end", xc + cw / 2 + niche, yc, w, yc + cw)
    add_box(d, rng, "corner_box", xc, yc + cw / 2, bx, by)
    if not place_robot(d, rng, (0.0, yc, xc - cw / 2 - 1.5, yc + cw), (xc - cw / 2, h - 3.0, xc + cw / 2, h)):
        return None
    d.text = (f"L-shaped corridor {cw:.2f} m wide; box corner_box "
              f"({bx:.2f} x {by:.2f} m) blocks the corner; a {niche:.2f} m dead-end niche continues straight on.")
    d.witness = Witness(pushes=(Push("corner_box", 0.0, 0.6),))
    return d if fit(d, d_max=niche) else None


def fam_against_wall(rng: random.Random, seed: int) -> Draft | None:
    """A box pressed against the wall covers the doorway from the near side; slide it along the wall."""
    d, wx, t = two_rooms(rng, "against_wall", seed, height=(7.0, 10.0))
    door = rng.uniform(0.85, 1.3)
    yd = rng.uniform(3.0, d.bounds[3] - 3.0)
    lanes = wall_with_doors(d, "wall", wx, t, [(yd, door)])
    dx, sy = box_size(rng, 0.76, 1.4), box_size(rng, 0.7, 1.4)
    face = wx - t / 2
    cx, cy = face - dx / 2 - 0.002, yd + rng.uniform(-0.25, 0.25)
    add_box(d, rng, "wall_box", cx, cy, dx, sy)
    if not place_robot(d, rng, rooms_regions(d, 0.0, face - 1.6), rooms_regions(d, wx + t / 2, d.bounds[2])):
        return None
    first = rng.choice((1.0, -1.0))
    robot_x = min(cx, face - TURN_RADIUS - 0.02)
    d.text = (f"Two rooms; the wall between them has a {door:.2f} m doorway; box wall_box "
              f"({dx:.2f} x {sy:.2f} m) stands pressed against the wall in front of it on the start side.")
    # an off-centre push slides the box only along a stretch of wall that holds it (not across the
    # doorway): the drawn direction first, then the other one
    for sign in (first, -first):
        offset = (cx - robot_x) * sign              # left of +y is -x, left of -y is +x
        d.witness = Witness(pushes=(Push("wall_box", 90.0 * sign, 0.8, _r(offset)),), lanes=tuple(lanes))
        if fit(d):
            return d
    return None


def fam_nudge(rng: random.Random, seed: int) -> Draft | None:
    """A box pressed against the wall half covers the doorway; a wall stub 25-45 cm below it lets it
    slide only a little along the wall: just enough to open the doorway, too little for a long push."""
    d, wx, t = two_rooms(rng, "nudge", seed, height=(7.0, 10.0))
    door = rng.uniform(0.9, 1.3)
    yd = rng.uniform(3.0, d.bounds[3] - 3.0)
    lanes = wall_with_doors(d, "wall", wx, t, [(yd, door)])
    face = wx - t / 2
    opening = rng.uniform(0.35, 0.55)                 # left above the box: the 0.6 m robot cannot pass
    slide = LANE_WIDTH - opening + rng.uniform(0.02, 0.06)
    travel = slide + rng.uniform(0.02, 0.06)          # where the stub stops the box
    dx, sy = box_size(rng, 0.76, 1.4), box_size(rng, max(BOX_SIZE[0], door - opening + 0.15), 1.4)
    top = yd + door / 2 - opening
    cx, cy = face - dx / 2 - 0.002, top - sy / 2
    add_box(d, rng, "nudge_box", cx, cy, dx, sy)
    stub_y = top - sy - travel
    add_wall(d, "stub", face - dx - rng.uniform(0.1, 0.4), stub_y - rng.uniform(0.15, 0.3), face, stub_y)
    y_lane = (top - slide + yd + door / 2) / 2
    lanes.append(Lane((_r(face - dx - TURN_RADIUS - 0.05), _r(y_lane)), (_r(wx + t / 2 + TURN_RADIUS + 0.02),
                                                                         _r(y_lane))))
    if not place_robot(d, rng, rooms_regions(d, 0.0, face - dx - 1.2), rooms_regions(d, wx + t / 2, d.bounds[2])):
        return None
    robot_x = min(cx, face - TURN_RADIUS - 0.02)
    d.text = (f"Two rooms; the wall between them has a {door:.2f} m doorway; box nudge_box ({dx:.2f} x "
              f"{sy:.2f} m) stands pressed against the wall and leaves {opening:.2f} m of it open; a wall "
              f"stub lets it slide only {travel:.2f} m along the wall, and {slide:.2f} m opens the way.")
    d.witness = Witness(pushes=(Push("nudge_box", -90.0, _r(slide), _r(robot_x - cx)),), lanes=tuple(lanes))
    return d if check_witness(d.to_scene(), d.witness).ok else None


def fam_goal_covered(rng: random.Random, seed: int) -> Draft | None:
    """A movable box stands on the robot's goal; push it off along one of its face normals."""
    w, h = rng.uniform(6.0, 11.0), rng.uniform(5.0, 9.0)
    d = Draft("goal_covered", seed, [0.0, 0.0, _r(w), _r(h)])
    for i in range(rng.randint(0, 2)):
        c = (rng.uniform(1.5, w - 1.5), rng.uniform(1.5, h - 1.5))
        s = rng.uniform(0.3, 0.8)
        add_wall(d, f"pillar{i + 1}", c[0] - s / 2, c[1] - s / 2, c[0] + s / 2, c[1] + s / 2)
    goal = sample_pose(d, rng, (w * 0.5, TURN_RADIUS, w - TURN_RADIUS, h - TURN_RADIUS))
    start = sample_pose(d, rng, (TURN_RADIUS, TURN_RADIUS, w * 0.4, h - TURN_RADIUS))
    if goal is None or start is None:
        return None
    d.start, d.goal = start, goal
    yaw = rng.uniform(-90.0, 90.0)
    c = (goal[0] + rng.uniform(-0.2, 0.2), goal[1] + rng.uniform(-0.2, 0.2))
    sx, sy = box_size(rng, 0.5), box_size(rng, 0.5)
    if not World(d.to_scene()).is_free(_rect(c, (sx, sy), yaw)):
        return None
    add_box(d, rng, "goal_box", c[0], c[1], sx, sy, yaw)
    d.goal_box = "goal_box"
    d.text = f"One room; box goal_box ({sx:.2f} x {sy:.2f} m, yaw {yaw:.0f} deg) stands on the robot goal."
    dirs = [yaw + 90.0 * k for k in range(4)]
    rng.shuffle(dirs)
    for a in dirs:
        d.witness = Witness(pushes=(Push("goal_box", _r(a), 0.8),))
        if fit(d):
            return d
    return None


def fam_sequence(rng: random.Random, seed: int) -> Draft | None:
    """2-3 walls in a row, each doorway filled by a box: push them one after the other."""
    k = rng.choice((2, 3))
    widths = [rng.uniform(3.0, 4.5)] + [rng.uniform(4.8, 6.0) for _ in range(k - 1)] + [rng.uniform(3.0, 4.5)]
    h = rng.uniform(6.5, 9.0)
    d = Draft("sequence", seed, [0.0, 0.0, _r(sum(widths)), _r(h)])
    x, lanes, words = 0.0, [], []
    low = rng.random() < 0.5
    for i in range(k):
        x += widths[i]
        t = _r(rng.uniform(*WALL))
        y = h * (0.3 if low else 0.7) + rng.uniform(-0.4, 0.4)
        low = not low
        more, text = door_box(d, rng, _r(x), t, (0.02, 0.2), bid=f"door{i + 1}", y=y)
        lanes += more
        words.append(text)
    first_wall = widths[0] - 0.3
    if not place_robot(d, rng, rooms_regions(d, 0.0, first_wall), rooms_regions(d, x + 0.3, d.bounds[2])):
        return None
    d.text = f"{k + 1} rooms in a row. " + "; ".join(words) + "."
    d.witness = Witness(pushes=tuple(Push(f"door{i + 1}", 0.0, 1.0) for i in range(k)), lanes=tuple(lanes))
    return d if fit(d) else None


def fam_clutter(rng: random.Random, seed: int) -> Draft | None:
    """A doorway box plus distractor boxes in both rooms that never need to move."""
    d, wx, t = two_rooms(rng, "clutter", seed, width=(10.0, 14.0), height=(7.0, 10.0))
    lanes, words = door_box(d, rng, wx, t, (0.03, 0.2))
    if not place_robot(d, rng, rooms_regions(d, 0.0, wx - t / 2), rooms_regions(d, wx + t / 2, d.bounds[2])):
        return None
    d.witness = Witness(pushes=(Push("door_box", 0.0, 1.0),), lanes=tuple(lanes))
    if not fit(d):
        return None
    n = rng.randint(3, 8)
    if not scatter_distractors(d, rng, n, tuple(d.bounds), width=0.6):
        return None
    d.text = f"Two rooms: {words}; {len(d.witness.distractors)} distractor boxes in both rooms."
    return d


def fam_rotated(rng: random.Random, seed: int) -> Draft | None:
    """A box rotated 10-45 deg stands just beyond a doorway; push it along its face normal into the room."""
    d, wx, t = two_rooms(rng, "rotated", seed)
    theta = rng.choice((1.0, -1.0)) * rng.uniform(10.0, 45.0)
    a = math.radians(abs(theta))
    door = min(1.8, LANE_WIDTH / math.cos(a) + t * math.tan(a) + rng.uniform(0.05, 0.25))
    yd = rng.uniform(2.5, d.bounds[3] - 2.5)
    lanes = wall_with_doors(d, "wall", wx, t, [(yd, door)])
    for _ in range(30):
        sl, sw = box_size(rng, 0.6), box_size(rng, 0.6)
        extent = sl * math.sin(a) + sw * math.cos(a)
        if extent >= door + 0.3:
            break
    else:
        return None
    half_x = (sl * math.cos(a) + sw * math.sin(a)) / 2
    cx = wx + t / 2 + half_x + rng.uniform(0.02, 0.2)
    cy = yd + (cx - wx) * math.tan(math.radians(theta)) + rng.uniform(-0.05, 0.05)   # push line through the door
    add_box(d, rng, "tilted_box", cx, cy, sl, sw, theta)
    if not place_robot(d, rng, rooms_regions(d, 0.0, wx - t / 2), rooms_regions(d, wx + 2.5, d.bounds[2])):
        return None
    if not is_blocked(d.to_scene()):
        return None
    d.witness = Witness(pushes=(Push("tilted_box", _r(theta), 1.0),), lanes=tuple(lanes))
    if not fit(d):
        return None
    scatter_distractors(d, rng, rng.randint(0, 2), tuple(d.bounds), prefix="tilted_d", width=0.6)
    d.text = (f"Two rooms; the wall between them has a {door:.2f} m doorway; box tilted_box "
              f"({sl:.2f} x {sw:.2f} m) rotated {theta:.0f} deg stands just beyond it.")
    return d


def fam_detour(rng: random.Random, seed: int) -> Draft | None:
    """A short route through a box-filled doorway beside an open doorway that is a detour of some length."""
    offset, y1 = rng.uniform(1.8, 12.0), rng.uniform(2.2, 3.5)
    open_w = rng.uniform(1.4, 2.0)
    h = y1 + offset + open_w / 2 + rng.uniform(1.0, 2.5)
    d, wx, t = two_rooms(rng, "detour", seed, height=(h, h))
    bw, c, depth = box_size(rng, 0.82, 1.4), rng.uniform(0.02, 0.15), box_size(rng)
    lanes = wall_with_doors(d, "wall", wx, t, [(y1, bw + 2 * c), (y1 + offset, open_w)])
    add_box(d, rng, "door_box", wx, y1, depth, bw)
    band = (max(TURN_RADIUS, y1 - 1.5), y1 + 1.5)
    if not place_robot(d, rng, (TURN_RADIUS, band[0], wx - t / 2 - TURN_RADIUS, band[1]),
                       (wx + t / 2 + TURN_RADIUS, band[0], d.bounds[2] - TURN_RADIUS, band[1])):
        return None
    s, g = d.start[:2], d.goal[:2]
    direct = math.dist(s, (wx, y1)) + math.dist((wx, y1), g)
    around = math.dist(s, (wx, y1 + offset)) + math.dist((wx, y1 + offset), g)
    d.text = (f"Two rooms; the wall between them has a doorway filled by door_box ({depth:.2f} x {bw:.2f} m, "
              f"{100 * c:.0f} cm per side) and, {offset:.1f} m further along, an open {open_w:.2f} m doorway. "
              f"Straight-line route lengths: {direct:.1f} m through the box doorway, {around:.1f} m by the "
              f"detour (+{around - direct:.1f} m).")
    d.expect_blocked = False
    # fit the push with the open doorway shut, so that the push alone is shown to open the short route
    shut = replace(d, fixed=list(d.fixed))
    add_wall(shut, "shut", wx - t / 2, y1 + offset - open_w / 2, wx + t / 2, y1 + offset + open_w / 2)
    shut.witness = Witness(pushes=(Push("door_box", 0.0, 1.0),), lanes=tuple(lanes))
    if not fit(shut):
        return None
    d.witness = replace(shut.witness, also_without_push=True)
    return d


def fam_large_room(rng: random.Random, seed: int, n_boxes: int | None = None, size: float | None = None
                   ) -> Draft | None:
    """A large room (up to 30 x 30 m) behind a doorway box, with 10-200 boxes scattered away from the route."""
    side = (size, size) if size else (14.0, 30.0)
    n = n_boxes if n_boxes is not None else rng.randint(10, 200)
    d, wx, t = two_rooms(rng, "large_room", seed, width=side, height=side, split=(0.25, 0.4))
    lanes, words = door_box(d, rng, wx, t, (0.02, 0.15))
    if not place_robot(d, rng, rooms_regions(d, 0.0, wx - t / 2), rooms_regions(d, wx + t / 2, d.bounds[2])):
        return None
    d.witness = Witness(pushes=(Push("door_box", 0.0, 1.0),), lanes=tuple(lanes))
    if not fit(d):
        return None
    far = (wx + t / 2 + 0.1, d.bounds[1], d.bounds[2], d.bounds[3])
    if n_boxes is None:                          # keep random draws placeable: about one box per 2.5 m^2
        n = min(n, int((far[2] - far[0]) * (far[3] - far[1]) / 2.5))
    scatter_distractors(d, rng, n, far, prefix="s", width=1.0, check_each=False)
    if len(d.witness.distractors) < n:
        return None
    d.text = f"Large room: {words}; {n} boxes scattered over the far side, away from the route."
    return d


FAMILIES: dict[str, Callable[..., Draft | None]] = {
    "doorway_tight": fam_doorway_tight,
    "wide_gap": fam_wide_gap,
    "l_corridor": fam_l_corridor,
    "against_wall": fam_against_wall,
    "nudge": fam_nudge,
    "goal_covered": fam_goal_covered,
    "sequence": fam_sequence,
    "clutter": fam_clutter,
    "rotated": fam_rotated,
    "detour": fam_detour,
    "large_room": fam_large_room,
}


# ======================================================================================================
# Random rotation / mirror of a finished scene, description, validation
# ======================================================================================================

def _norm_deg(a: float) -> float:
    a = (a + 180.0) % 360.0 - 180.0
    return 180.0 if abs(a + 180.0) < 1e-9 else a


class Frame:
    """Mirror (x -> -x) then rotate by ``k`` x 90 deg, shifted so that the bounds start at the origin."""

    def __init__(self, bounds: list[float], k: int, mirror: bool):
        self.k, self.mirror, self.shift = k % 4, mirror, (0.0, 0.0)
        xs, ys = zip(*(self.point(c) for c in ((bounds[0], bounds[1]), (bounds[2], bounds[3]))), strict=True)
        self.shift = (-min(xs), -min(ys))
        self.bounds = [0.0, 0.0, _r(max(xs) - min(xs)), _r(max(ys) - min(ys))]

    def point(self, p: Iterable[float]) -> tuple[float, float]:
        x, y = list(p)[:2]
        if self.mirror:
            x = -x
        for _ in range(self.k):
            x, y = -y, x
        return (_r(x + self.shift[0]) + 0.0, _r(y + self.shift[1]) + 0.0)

    def heading(self, yaw: float) -> float:
        return _r(_norm_deg((180.0 - yaw if self.mirror else yaw) + 90.0 * self.k)) + 0.0

    def rect(self, item: dict[str, Any]) -> dict[str, Any]:
        """A box entry in the new frame; axis-aligned boxes keep yaw 0 (size swapped when turned 90)."""
        out = dict(item, center=list(self.point(item["center"])))
        yaw = self.heading(item.get("yaw", 0.0)) % 180.0
        size = list(item["size"])
        if abs(yaw - 90.0) < 1e-6:
            size[0], size[1], yaw = size[1], size[0], 0.0
        elif yaw < 1e-6 or yaw > 180.0 - 1e-6:
            yaw = 0.0
        out["size"], out["yaw"] = size, _r(yaw - 180.0 if yaw > 90.0 else yaw) + 0.0
        return out

    def pose(self, pose: list[float]) -> list[float]:
        return [*self.point(pose), self.heading(pose[2])]

    def witness(self, w: Witness) -> Witness:
        pushes = tuple(replace(p, direction_deg=self.heading(p.direction_deg),
                               offset=(-p.offset if self.mirror else p.offset) + 0.0) for p in w.pushes)
        lanes = tuple(Lane(self.point(lane.a), self.point(lane.b)) for lane in w.lanes)
        return replace(w, pushes=pushes, lanes=lanes)


def reframe(d: Draft, k: int, mirror: bool) -> Draft:
    """The draft mirrored and rotated (see :class:`Frame`)."""
    f = Frame(d.bounds, k, mirror)
    return replace(d, bounds=f.bounds, fixed=[f.rect(x) for x in d.fixed], movable=[f.rect(m) for m in d.movable],
                   start=f.pose(d.start), goal=f.pose(d.goal), witness=f.witness(d.witness))


def witness_data(w: Witness) -> str:
    """The machine-readable witness tail of a description (:func:`parse_witness` reads it)."""
    parts = [f"push({p.box},{p.direction_deg:g},{p.distance:g},{p.offset:g})" for p in w.pushes]
    parts += [f"lane({a[0]:g},{a[1]:g},{b[0]:g},{b[1]:g})" for a, b in ((ln.a, ln.b) for ln in w.lanes)]
    if w.also_without_push:
        parts.append("nopush")
    return "witness-data: " + ";".join(parts)


def parse_witness(description: str) -> Witness:
    """The witness from a generated scene's description (its ``witness-data:`` tail)."""
    m = re.search(r"witness-data: (\S*)\s*$", description)
    if m is None:
        raise ValueError("description has no 'witness-data:' tail")
    pushes, lanes, nopush = [], [], False
    for part in filter(None, m.group(1).split(";")):
        name, _, args = part.partition("(")
        vals = args.rstrip(")").split(",")
        if name == "push":
            pushes.append(Push(vals[0], float(vals[1]), float(vals[2]), float(vals[3])))
        elif name == "lane":
            x0, y0, x1, y1 = map(float, vals)
            lanes.append(Lane((x0, y0), (x1, y1)))
        elif name == "nopush":
            nopush = True
    return Witness(tuple(pushes), tuple(lanes), nopush)


def describe(d: Draft) -> str:
    """Description: the construction in words, the witness in words and as data."""
    steps = "; then ".join(f"push {p.box} toward {p.direction_deg:.0f} deg by {p.distance:.2f} m"
                           + (f" (robot line {abs(p.offset):.2f} m off the box centre)" if p.offset else "")
                           for p in d.witness.pushes)
    words = f"{d.family} seed {d.seed}. {d.text} Witness: {steps}; then drive to the goal."
    if d.witness.also_without_push:
        words += " Also solvable without any push, by the open doorway."
    n = len(d.witness.distractors)
    if n:
        names = ", ".join(d.witness.distractors) if n <= 10 else f"{n} boxes {d.witness.distractors[0]}.."
        words += f" Distractors that never need to move: {names}."
    return f"{words} {witness_data(d.witness)}"


def quick_problems(scene: dict[str, Any], goal_box: str | None = None) -> list[str]:
    """Fast check of what scene validation rejects, plus the start/goal clearance the generator promises.

    ``namo_bt.scene`` validates all box pairs, which takes seconds for 200 boxes, so attempts are filtered
    here and the project's own validation runs once on the result.
    """
    world = World(scene)
    inside = world.bounds.buffer(1e-9)
    boxes = list(world.boxes.items())
    tree = STRtree([p for _, p in boxes])
    problems = [f"box {k} outside the bounds" for k, p in boxes if not inside.contains(p)]
    for i, (k, p) in enumerate(boxes):
        hits = [boxes[j][0] for j in tree.query(p) if j > i and boxes[j][1].intersection(p).area > AREA_TOL]
        hits += [f"fixed #{j}" for j, f in enumerate(world.fixed) if f.intersection(p).area > AREA_TOL]
        problems += [f"box {k} overlaps {h}" for h in hits]
    for key in ("start", "goal"):
        fp = robot_polygon(scene["robot"][key])
        skip = (goal_box,) if key == "goal" and goal_box else ()
        if not inside.contains(fp) or world.obstacles(skip).distance(fp) < POSE_CLEARANCE - 0.05:
            problems.append(f"robot {key} footprint not clear by {POSE_CLEARANCE - 0.05:.2f} m")
    return problems


def load_error(scene: dict[str, Any]) -> str | None:
    """None when ``namo_bt.scene.scene_from_dict`` accepts the scene, else its message."""
    from namo_bt.scene import SceneError, scene_from_dict

    try:
        scene_from_dict(scene, source=scene["name"])
    except SceneError as exc:
        return str(exc)
    return None


def goal_box_rejection(scene: dict[str, Any], goal_box: str | None) -> bool:
    """True when the only load error is the known rejection of a box standing on the goal."""
    err = load_error(scene)
    if err is None or goal_box is None or "robot.goal" not in err or f"'{goal_box}'" not in err:
        return False
    rest = dict(scene, movable=[m for m in scene["movable"] if m["id"] != goal_box])
    return load_error(rest) is None


# ======================================================================================================
# Public API and CLI
# ======================================================================================================

def _attempt(family: str, seed: int, attempt: int, params: dict[str, Any]) -> Generated | None:
    """One deterministic try at building a valid scene; None when this draw does not work out."""
    rng = random.Random(f"{family}:{seed}:{attempt}")
    d = FAMILIES[family](rng, seed, **params)
    if d is None:
        return None
    d = reframe(d, rng.randrange(4), rng.random() < 0.5)
    scene = d.to_scene()
    if params:
        scene["name"] += "-" + "-".join(f"{k.replace('_', '')}{v:g}" for k, v in sorted(params.items()))
    scene["description"] = describe(d)
    if not check_witness(scene, d.witness).ok:
        return None
    blocked = is_blocked(scene)
    if d.expect_blocked and not blocked:
        return None
    if quick_problems(scene, d.goal_box):
        return None
    return Generated(family, seed, scene, d.witness, blocked, d.goal_box)


def generate_detailed(family: str, seed: int, validate: bool = True, **params: Any) -> Generated:
    """A valid scene of ``family`` for ``seed`` with its witness (deterministic per family, seed, params).

    ``validate`` also runs the project's scene validation (slow for hundreds of boxes; the generator's own
    :func:`quick_problems` always runs). A box on the goal is accepted although today's validation rejects it.
    """
    if family not in FAMILIES:
        raise KeyError(f"unknown family {family!r} (known: {', '.join(FAMILIES)})")
    for attempt in range(MAX_ATTEMPTS):
        out = _attempt(family, seed, attempt, params)
        if out is None:
            continue
        if not validate or load_error(out.scene) is None or goal_box_rejection(out.scene, out.goal_box):
            return out
    raise RuntimeError(f"{family} seed {seed}: no valid scene in {MAX_ATTEMPTS} attempts")


def generate(family: str, seed: int, **params: Any) -> dict[str, Any]:
    """A scene of ``family`` for ``seed`` as plain data in the scene schema, solvable by construction.

    ``params`` go to the family (``large_room``: ``n_boxes``, ``size``).
    """
    return generate_detailed(family, seed, **params).scene


def generate_many(n_per_family: int, seed0: int = 0, families: Iterable[str] | None = None) -> list[dict[str, Any]]:
    """``n_per_family`` scenes of every family (seeds ``seed0 .. seed0 + n - 1``)."""
    return [generate(f, seed0 + i) for f in (families or FAMILIES) for i in range(n_per_family)]


def summary_line(g: Generated) -> str:
    """One line per scene for the CLI."""
    b = g.scene["bounds"]
    pushes = ", ".join(f"{p.box} {p.direction_deg:.0f}deg {p.distance:.1f}m" for p in g.witness.pushes)
    return (f"{g.name:<20} {b[2] - b[0]:5.1f} x {b[3] - b[1]:4.1f} m  boxes {len(g.scene['movable']):3d}  "
            f"blocked {'yes' if g.blocked else 'no ':<3}  witness: {pushes or '-'}"
            + ("  (+ detour)" if g.witness.also_without_push else ""))


def with_robot(scene: dict[str, Any], footprint: tuple[float, float]) -> dict[str, Any]:
    """``scene`` with a robot of ``footprint`` (length, width) instead of the default one, and the size in
    its name (``-robot0.7x0.5``): scenes for users' robots that are not ours.

    The witness still holds for any robot no longer and no wider than :data:`FOOTPRINT`, by containment:
    its turning discs, lanes and push poses are those of the larger robot, and the smaller robot's
    footprint grown by the same margin lies inside the larger one's at every pose of the witness (its arm
    stands the same 0.17 m ahead of its shorter base, so its push poses are nearer the box, inside the lane
    that the witness keeps free from the contact pose back to the turning spot). With the body pusher the
    base itself touches the face, so the strip 0.07 m deep behind the pushed face (the default arm robot's
    margin starts there) is not covered by the witness: free in the families drawn here, not guaranteed.
    A larger robot is refused (ValueError): nothing guarantees that it fits."""
    length, width = (float(v) for v in footprint)
    if not (0.0 < length <= FOOTPRINT[0] and 0.0 < width <= FOOTPRINT[1]):
        raise ValueError(f"robot footprint {length:g} x {width:g} m: the generated scenes are solvable by "
                         f"construction only for robots no larger than {FOOTPRINT[0]:g} x {FOOTPRINT[1]:g} m")
    robot = dict(scene["robot"], footprint=[length, width])
    return dict(scene, name=f"{scene['name']}-robot{length:g}x{width:g}", robot=robot)


def parse_footprint(text: str) -> tuple[float, float]:
    """``L,W`` (metres) -> (L, W) for the ``--robot`` options."""
    try:
        length, width = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected LENGTH,WIDTH in metres, e.g. 0.7,0.5 (got {text!r})") from None
    return length, width


def write_scene(scene: dict[str, Any], out_dir: Path) -> Path:
    path = out_dir / f"{scene['name']}.yaml"
    path.write_text(yaml.safe_dump(scene, sort_keys=False, width=110, default_flow_style=None), encoding="utf-8")
    return path


def parse_families(text: str | None) -> list[str]:
    """``a,b`` -> checked family names (all when empty)."""
    if not text:
        return list(FAMILIES)
    names = [s.strip() for s in text.split(",") if s.strip()]
    unknown = [n for n in names if n not in FAMILIES]
    if unknown:
        raise SystemExit(f"gen_scenes: unknown families {', '.join(unknown)} (known: {', '.join(FAMILIES)})")
    return names


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, help="directory for the scene YAML files")
    ap.add_argument("--families", help=f"comma-separated subset of: {', '.join(FAMILIES)}")
    ap.add_argument("--per-family", type=int, default=3, help="scenes per family (default 3)")
    ap.add_argument("--seed", type=int, default=0, help="first seed (default 0)")
    ap.add_argument("--robot", type=parse_footprint, metavar="L,W",
                    help=f"robot footprint (m), no larger than the default {FOOTPRINT[0]:g},{FOOTPRINT[1]:g}")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for fam in parse_families(args.families):
        for i in range(args.per_family):
            g = generate_detailed(fam, args.seed + i)
            try:
                scene = g.scene if args.robot is None else with_robot(g.scene, args.robot)
            except ValueError as exc:
                raise SystemExit(f"gen_scenes: {exc}") from None
            write_scene(scene, out)
            print(summary_line(g), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
