"""Scene model: load, validate and query the YAML scene files described in the README (Scene files).

A scene is pure data (dataclasses + shapely geometry). Every problem a user can cause is reported as a
:class:`SceneError` whose message names the file, the entry and the problem; the CLI turns it into a
one-line message and exit code 2.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from shapely.geometry import Point, Polygon, box
from shapely.ops import unary_union
from shapely.strtree import STRtree

from namo_bt.errors import UserError
from namo_bt.geometry import Pose2, footprint_polygon, rectangle_polygon
from namo_bt.robot_model import RobotGeometry, robot_geometry_for

SCENES_DIR = Path(__file__).resolve().parent / "scenes"
FACES = ("front", "back", "left", "right")
#: Overlap area (m^2) below which two obstacles are considered merely touching.
OVERLAP_TOLERANCE = 1e-6


class SceneError(UserError, ValueError):
    """A scene file is unreadable or invalid; the message names file, entry and problem."""


@dataclass(frozen=True)
class FixedObstacle:
    """A static obstacle: a rotated box (center/size/yaw) or an arbitrary polygon."""

    id: str
    polygon: Polygon
    center: tuple[float, float] | None = None
    size: tuple[float, float] | None = None
    yaw: float = 0.0


@dataclass(frozen=True)
class MovableBox:
    """A pushable box. ``size`` is (length along object x, width along object y, height)."""

    id: str
    pose: Pose2
    size: tuple[float, float, float]
    mass: float = 20.0
    friction: float = 0.5
    tags: Mapping[str, int] = field(default_factory=dict)

    @property
    def length(self) -> float:
        return self.size[0]

    @property
    def width(self) -> float:
        return self.size[1]

    @property
    def height(self) -> float:
        return self.size[2]

    def polygon_at(self, pose: Pose2 | None = None) -> Polygon:
        """Footprint of the box at ``pose`` (default: its current pose)."""
        p = pose or self.pose
        return rectangle_polygon(p.x, p.y, self.size[0], self.size[1], p.yaw)

    @property
    def polygon(self) -> Polygon:
        return self.polygon_at(self.pose)

    def moved_to(self, pose: Pose2) -> MovableBox:
        return replace(self, pose=pose)


@dataclass(frozen=True)
class FrictionPatch:
    """A floor region with its own friction coefficient (non-uniform floor friction, simulator only)."""

    id: str
    polygon: Polygon
    center: tuple[float, float]
    size: tuple[float, float]
    yaw: float
    friction: float


@dataclass(frozen=True)
class RobotSpec:
    """The scene's robot: its footprint (length, width) and start and goal poses."""

    footprint: tuple[float, float]
    start: Pose2
    goal: Pose2

    @property
    def geometry(self) -> RobotGeometry:
        """The whole robot description for this footprint (contact poses, arm, simulator base), see
        :func:`namo_bt.robot_model.robot_geometry_for`."""
        return robot_geometry_for(self.footprint)


@dataclass(frozen=True)
class PlannerParams:
    """Cost weights and margins; defaults are the paper's (Sec. IV-B)."""

    alpha: float = 1.0
    beta: float = 0.5
    gamma: float = 1.0
    w_nav: float = 1.0
    w_man: float = 1.0
    safety_margin: float = 0.1


@dataclass(frozen=True)
class Scene:
    name: str
    bounds: tuple[float, float, float, float]
    robot: RobotSpec
    fixed: tuple[FixedObstacle, ...]
    movable: tuple[MovableBox, ...]
    planner: PlannerParams = PlannerParams()
    description: str = ""
    floor: tuple[FrictionPatch, ...] = ()
    source: str = "<memory>"

    # --- queries -----------------------------------------------------------------------------------
    def movable_by_id(self, obstacle_id: str) -> MovableBox:
        for m in self.movable:
            if m.id == obstacle_id:
                return m
        raise KeyError(obstacle_id)

    @property
    def movable_ids(self) -> list[str]:
        return [m.id for m in self.movable]

    @property
    def bounds_polygon(self) -> Polygon:
        return box(*self.bounds)

    def fixed_union(self) -> Polygon:
        return unary_union([f.polygon for f in self.fixed]) if self.fixed else Polygon()

    def obstacle_polygons(self, include_movable: bool = True, exclude: Iterable[str] = ()) -> list[Polygon]:
        """Polygons of fixed obstacles and (optionally) movable boxes, minus the ids in ``exclude``."""
        skip = set(exclude)
        polys = [f.polygon for f in self.fixed]
        if include_movable:
            polys += [m.polygon for m in self.movable if m.id not in skip]
        return polys

    # --- updates (scenes are immutable; these return new scenes) --------------------------------------
    def with_movable_pose(self, obstacle_id: str, pose: Pose2) -> Scene:
        self.movable_by_id(obstacle_id)
        return replace(
            self, movable=tuple(m.moved_to(pose) if m.id == obstacle_id else m for m in self.movable)
        )

    def without_movables(self, ids: Iterable[str] | None = None) -> Scene:
        """The scene with the given movables (default: all) removed."""
        if ids is None:
            return replace(self, movable=())
        drop = set(ids)
        return replace(self, movable=tuple(m for m in self.movable if m.id not in drop))

    def with_robot(self, start: Pose2 | None = None, goal: Pose2 | None = None) -> Scene:
        robot = replace(self.robot, start=start or self.robot.start, goal=goal or self.robot.goal)
        return replace(self, robot=robot)

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form in the file schema (degrees), so a scene round-trips through YAML."""
        out: dict[str, Any] = {"name": self.name}
        if self.description:
            out["description"] = self.description
        out["bounds"] = list(self.bounds)
        out["robot"] = {
            "footprint": list(self.robot.footprint),
            "start": self.robot.start.as_deg_list(),
            "goal": self.robot.goal.as_deg_list(),
        }
        fixed = []
        for f in self.fixed:
            if f.center is not None and f.size is not None:
                fixed.append(
                    {"id": f.id, "center": list(f.center), "size": list(f.size), "yaw": math.degrees(f.yaw)}
                )
            else:
                fixed.append({"id": f.id, "polygon": [list(c) for c in list(f.polygon.exterior.coords)[:-1]]})
        out["fixed"] = fixed
        out["movable"] = [
            {
                "id": m.id,
                "center": [m.pose.x, m.pose.y],
                "size": list(m.size),
                "yaw": math.degrees(m.pose.yaw),
                "mass": m.mass,
                "friction": m.friction,
                **({"tags": dict(m.tags)} if m.tags else {}),
            }
            for m in self.movable
        ]
        out["planner"] = {
            k: getattr(self.planner, k) for k in ("alpha", "beta", "gamma", "w_nav", "w_man", "safety_margin")
        }
        if self.floor:
            out["floor"] = [
                {"id": p.id, "center": list(p.center), "size": list(p.size), "yaw": math.degrees(p.yaw),
                 "friction": p.friction}
                for p in self.floor
            ]
        return out


# ======================================================================================================
# Loading and validation
# ======================================================================================================

TOP_KEYS = {"name", "description", "bounds", "robot", "fixed", "movable", "planner", "floor"}
ROBOT_KEYS = {"footprint", "start", "goal"}
FIXED_KEYS = {"id", "center", "size", "yaw", "polygon"}
MOVABLE_KEYS = {"id", "center", "size", "yaw", "mass", "friction", "tags"}
PLANNER_KEYS = {"alpha", "beta", "gamma", "w_nav", "w_man", "safety_margin"}
FLOOR_KEYS = {"id", "center", "size", "yaw", "friction"}


def builtin_scene_names() -> list[str]:
    """Names of the scenes shipped as package data."""
    return sorted(p.stem for p in SCENES_DIR.glob("*.yaml"))


def resolve_scene_path(name_or_path: str | Path) -> Path:
    """A built-in scene name (``paper-scene-1``) or a path to a YAML file."""
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") or p.exists():
        return p
    candidate = SCENES_DIR / f"{name_or_path}.yaml"
    if candidate.exists():
        return candidate
    names = ", ".join(builtin_scene_names()) or "(none)"
    raise SceneError(f"{name_or_path}: no such file and no built-in scene of that name (built-in: {names})")


def load_scene(name_or_path: str | Path) -> Scene:
    """Load and validate a scene file or built-in scene; raises :class:`SceneError` on any problem."""
    path = resolve_scene_path(name_or_path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise SceneError(f"{path}: cannot read file ({exc.__class__.__name__}: {exc})") from None
    return parse_scene(text, source=str(path))


def parse_scene(text: str, source: str = "<string>") -> Scene:
    """Parse and validate scene YAML text."""
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise SceneError(f"{source}: invalid YAML{where}: {problem}") from None
    return scene_from_dict(data, source=source)


class _Reader:
    """Typed field access that raises SceneError naming file and entry."""

    def __init__(self, source: str):
        self.source = source

    def fail(self, entry: str, problem: str) -> SceneError:
        return SceneError(f"{self.source}: {entry}: {problem}")

    def mapping(self, value: Any, entry: str, allowed: set[str], required: Iterable[str] = ()) -> dict:
        if not isinstance(value, dict):
            raise self.fail(entry, f"expected a mapping, got {_type_name(value)}")
        unknown = sorted(str(k) for k in value if k not in allowed)
        if unknown:
            raise self.fail(entry, f"unknown key(s) {', '.join(unknown)} (allowed: {', '.join(sorted(allowed))})")
        for key in required:
            if key not in value:
                raise self.fail(entry, f"missing required field '{key}'")
        return value

    def number(self, value: Any, entry: str, positive: bool = False, non_negative: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(entry, f"expected a number, got {_type_name(value)}")
        v = float(value)
        if not math.isfinite(v):
            raise self.fail(entry, "must be finite")
        if positive and v <= 0:
            raise self.fail(entry, f"must be positive, got {v:g}")
        if non_negative and v < 0:
            raise self.fail(entry, f"must not be negative, got {v:g}")
        return v

    def vector(self, value: Any, entry: str, n: int, positive: bool = False) -> tuple[float, ...]:
        if not isinstance(value, (list, tuple)):
            raise self.fail(entry, f"expected a list of {n} numbers, got {_type_name(value)}")
        if len(value) != n:
            raise self.fail(entry, f"expected {n} numbers, got {len(value)}")
        return tuple(self.number(v, f"{entry}[{i}]", positive=positive) for i, v in enumerate(value))

    def text(self, value: Any, entry: str) -> str:
        if not isinstance(value, str) or not value.strip():
            raise self.fail(entry, f"expected a non-empty string, got {_type_name(value)}")
        return value


def _type_name(value: Any) -> str:
    if value is None:
        return "nothing (null)"
    return {dict: "a mapping", list: "a list", str: "a string", bool: "a boolean", int: "an integer",
            float: "a number"}.get(type(value), type(value).__name__)


def scene_from_dict(data: Any, source: str = "<memory>") -> Scene:
    """Build a validated :class:`Scene` from plain data in the file schema."""
    r = _Reader(source)
    if data is None:
        raise SceneError(f"{source}: file is empty")
    top = r.mapping(data, "scene", TOP_KEYS, required=("name", "bounds", "robot"))
    name = r.text(top["name"], "name")
    description = top.get("description") or ""
    if not isinstance(description, str):
        raise r.fail("description", f"expected a string, got {_type_name(description)}")
    xmin, ymin, xmax, ymax = r.vector(top["bounds"], "bounds", 4)
    if xmax <= xmin or ymax <= ymin:
        raise r.fail("bounds", "expected [xmin, ymin, xmax, ymax] with xmax > xmin and ymax > ymin")
    bounds = (xmin, ymin, xmax, ymax)

    rob = r.mapping(top["robot"], "robot", ROBOT_KEYS, required=ROBOT_KEYS)
    footprint = r.vector(rob["footprint"], "robot.footprint", 2, positive=True)
    start = Pose2.from_deg(*r.vector(rob["start"], "robot.start", 3))
    goal = Pose2.from_deg(*r.vector(rob["goal"], "robot.goal", 3))
    robot = RobotSpec(footprint=(footprint[0], footprint[1]), start=start, goal=goal)

    seen_ids: dict[str, str] = {}

    def check_id(raw: Any, entry: str) -> str:
        if isinstance(raw, bool) or not isinstance(raw, (str, int)):
            raise r.fail(entry, f"'id' must be a string, got {_type_name(raw)}")
        oid = str(raw)
        if oid in seen_ids:
            raise r.fail(entry, f"duplicate id '{oid}' (also used by {seen_ids[oid]})")
        seen_ids[oid] = entry
        return oid

    fixed_raw = top.get("fixed") or []
    if not isinstance(fixed_raw, list):
        raise r.fail("fixed", f"expected a list, got {_type_name(fixed_raw)}")
    fixed: list[FixedObstacle] = []
    for i, item in enumerate(fixed_raw):
        entry = _entry_name("fixed", i, item)
        f = r.mapping(item, entry, FIXED_KEYS, required=("id",))
        oid = check_id(f["id"], entry)
        entry = f"fixed[{i}] '{oid}'"
        if "polygon" in f:
            if any(k in f for k in ("center", "size", "yaw")):
                raise r.fail(entry, "give either 'polygon' or 'center'/'size'/'yaw', not both")
            pts = f["polygon"]
            if not isinstance(pts, list) or len(pts) < 3:
                raise r.fail(entry + ".polygon", "expected a list of at least 3 [x, y] points")
            coords = [r.vector(p, f"{entry}.polygon[{j}]", 2) for j, p in enumerate(pts)]
            poly = Polygon(coords)
            if not poly.is_valid or poly.area <= 0:
                raise r.fail(entry + ".polygon", "polygon is degenerate or self-intersecting")
            fixed.append(FixedObstacle(oid, poly))
        else:
            for key in ("center", "size"):
                if key not in f:
                    raise r.fail(entry, f"missing required field '{key}' (or give a 'polygon')")
            c = r.vector(f["center"], entry + ".center", 2)
            s = r.vector(f["size"], entry + ".size", 2, positive=True)
            yaw = math.radians(r.number(f.get("yaw", 0.0), entry + ".yaw"))
            fixed.append(FixedObstacle(oid, rectangle_polygon(c[0], c[1], s[0], s[1], yaw), (c[0], c[1]),
                                       (s[0], s[1]), yaw))

    movable_raw = top.get("movable") or []
    if not isinstance(movable_raw, list):
        raise r.fail("movable", f"expected a list, got {_type_name(movable_raw)}")
    movable: list[MovableBox] = []
    for i, item in enumerate(movable_raw):
        entry = _entry_name("movable", i, item)
        m = r.mapping(item, entry, MOVABLE_KEYS, required=("id",))
        oid = check_id(m["id"], entry)
        entry = f"movable[{i}] '{oid}'"
        for key in ("center", "size"):
            if key not in m:
                raise r.fail(entry, f"missing required field '{key}'")
        c = r.vector(m["center"], entry + ".center", 2)
        s = r.vector(m["size"], entry + ".size", 3, positive=True)
        yaw = r.number(m.get("yaw", 0.0), entry + ".yaw")
        mass = r.number(m.get("mass", 20.0), entry + ".mass", positive=True)
        friction = r.number(m.get("friction", 0.5), entry + ".friction", non_negative=True)
        tags = _parse_tags(r, m.get("tags"), entry + ".tags")
        movable.append(MovableBox(oid, Pose2.from_deg(c[0], c[1], yaw), (s[0], s[1], s[2]), mass, friction, tags))

    planner_raw = top.get("planner") or {}
    p = r.mapping(planner_raw, "planner", PLANNER_KEYS)
    params = PlannerParams(
        **{k: r.number(v, f"planner.{k}", non_negative=True) for k, v in p.items()}
    )

    floor_raw = top.get("floor") or []
    if not isinstance(floor_raw, list):
        raise r.fail("floor", f"expected a list, got {_type_name(floor_raw)}")
    floor: list[FrictionPatch] = []
    for i, item in enumerate(floor_raw):
        entry = _entry_name("floor", i, item)
        fp = r.mapping(item, entry, FLOOR_KEYS, required=("id", "center", "size", "friction"))
        oid = check_id(fp["id"], entry)
        entry = f"floor[{i}] '{oid}'"
        c = r.vector(fp["center"], entry + ".center", 2)
        s = r.vector(fp["size"], entry + ".size", 2, positive=True)
        yaw = math.radians(r.number(fp.get("yaw", 0.0), entry + ".yaw"))
        mu = r.number(fp["friction"], entry + ".friction", non_negative=True)
        floor.append(FrictionPatch(oid, rectangle_polygon(c[0], c[1], s[0], s[1], yaw), (c[0], c[1]),
                                   (s[0], s[1]), yaw, mu))

    scene = Scene(name=name, bounds=bounds, robot=robot, fixed=tuple(fixed), movable=tuple(movable),
                  planner=params, description=description, floor=tuple(floor), source=source)
    validate_geometry(scene)
    return scene


def _entry_name(section: str, index: int, item: Any) -> str:
    """``movable[2] 'o1'`` when the entry has a usable id, else ``movable[2]``."""
    if isinstance(item, dict) and isinstance(item.get("id"), (str, int)) and not isinstance(item.get("id"), bool):
        return f"{section}[{index}] '{item['id']}'"
    return f"{section}[{index}]"


def _parse_tags(r: _Reader, raw: Any, entry: str) -> dict[str, int]:
    if raw is None:
        return {}
    tags = r.mapping(raw, entry, set(FACES))
    out: dict[str, int] = {}
    for face, tag_id in tags.items():
        if isinstance(tag_id, bool) or not isinstance(tag_id, int) or tag_id < 0 or tag_id > 586:
            raise r.fail(f"{entry}.{face}", f"expected a tag36h11 id (integer 0-586), got {tag_id!r}")
        out[face] = tag_id
    if len(set(out.values())) != len(out):
        raise r.fail(entry, "the same tag id is used on two faces")
    return out


def validate_geometry(scene: Scene) -> None:
    """Reject overlapping obstacles, out-of-bounds objects and a start or goal in collision."""
    src = scene.source
    area = scene.bounds_polygon
    for m in scene.movable:
        if not area.buffer(1e-9).contains(m.polygon):
            raise SceneError(f"{src}: movable '{m.id}': box lies (partly) outside the bounds {list(scene.bounds)}")
    boxes = [m.polygon for m in scene.movable]
    walls = [f.polygon for f in scene.fixed]
    # candidate pairs from a spatial index (a room of 200 boxes has 20 000 pairs), areas only for those
    box_pairs = STRtree(boxes).query(boxes, predicate="intersects") if boxes else np.zeros((2, 0), int)
    wall_pairs = STRtree(walls).query(boxes, predicate="intersects") if boxes and walls else np.zeros((2, 0), int)
    for i, j in sorted(zip(box_pairs[0].tolist(), box_pairs[1].tolist(), strict=True)):
        if i < j and boxes[i].intersection(boxes[j]).area > OVERLAP_TOLERANCE:
            raise SceneError(f"{src}: movable '{scene.movable[i].id}': overlaps movable '{scene.movable[j].id}'")
    for i, j in sorted(zip(wall_pairs[0].tolist(), wall_pairs[1].tolist(), strict=True)):
        if boxes[i].intersection(walls[j]).area > OVERLAP_TOLERANCE:
            raise SceneError(f"{src}: movable '{scene.movable[i].id}': overlaps fixed obstacle '{scene.fixed[j].id}'")
    for label, pose in (("start", scene.robot.start), ("goal", scene.robot.goal)):
        fp = footprint_polygon(pose, scene.robot.footprint)
        if not area.buffer(1e-9).contains(fp):
            raise SceneError(f"{src}: robot.{label}: robot footprint at {pose.as_deg_list()} is outside the bounds")
        for f in scene.fixed:
            if fp.intersection(f.polygon).area > OVERLAP_TOLERANCE:
                raise SceneError(f"{src}: robot.{label}: robot footprint collides with fixed obstacle '{f.id}' "
                                 f"({overlap_text(fp, f.polygon)})")
        if label == "goal":
            continue    # a box standing on the goal is a NAMO task: the planner moves it off
        for m in scene.movable:
            if fp.intersection(m.polygon).area > OVERLAP_TOLERANCE:
                raise SceneError(f"{src}: robot.{label}: robot footprint collides with movable '{m.id}' "
                                 f"({overlap_text(fp, m.polygon)})")


def overlap_text(a: Polygon, b: Polygon) -> str:
    """How much two polygons overlap: area and how deep the deepest point of the overlap lies in ``b``."""
    inter = a.intersection(b)
    pts = [Point(c) for g in getattr(inter, "geoms", [inter]) if hasattr(g, "exterior") for c in g.exterior.coords]
    depth = max((b.exterior.distance(p) for p in pts), default=0.0)
    depth = max(depth, max((a.exterior.distance(p) for p in pts), default=0.0))
    return f"overlap {inter.area * 1e4:.1f} cm^2, {depth * 100:.1f} cm deep"
