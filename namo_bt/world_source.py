"""Where the mission's world observations come from, and the trajectory it records.

* :class:`GroundTruthSource` — robot and box poses as the backend reports them (simulator ground truth,
  or whatever a real-robot bridge publishes).
* :class:`AprilTagSource` — robot pose from the backend, box poses from camera images through
  :class:`namo_bt.perception.world_model.AprilTagWorldModel` (boxes need ``tags:`` in the scene). Boxes
  never seen keep their scene pose (prior); boxes seen keep their last estimate when out of view.
* :class:`Trajectory` — robot and box poses over backend time, recorded once per executive tick; the
  report and the pictures are made from it (including the robot's collisions with fixed obstacles).

Both sources give ``observe() -> {"robot": Pose2, "objects": {id: Pose2}}`` (the blackboard's ``world``)
and ``deviations(expected) -> [reason, ...]`` for boxes that are observed away from where the plan
expects them.

Observations are reconciled with the scene (:func:`reconcile_with_scene`): a pose within the sensor
tolerance of its scene pose *is* the scene pose. A simulator reports its boxes a tenth of a millimetre off
the scene after settling; a plan must not depend on that, so `plan SCENE` and `run SCENE` (spawned or
connected) plan on the same world and select the same plan.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import Any

import py_trees
from py_trees.common import Status

from namo_bt.bt.failure import ErrorCode
from namo_bt.bt.ports import PortBinding
from namo_bt.bt.registry import Registry
from namo_bt.depenetration import separated
from namo_bt.errors import UserError
from namo_bt.geometry import Pose2, footprint_polygon, wrap_angle
from namo_bt.scene import Scene

log = logging.getLogger(__name__)

PERCEPTION_MODES = ("ground-truth", "apriltag")

#: how far an observed pose may be from its scene pose and still be the scene pose (sensor tolerance)
RECONCILE_XY_M = 0.005
RECONCILE_YAW_RAD = math.radians(0.5)


def _near(a: Pose2, b: Pose2) -> bool:
    return a.distance_to(b) <= RECONCILE_XY_M and abs(wrap_angle(a.yaw - b.yaw)) <= RECONCILE_YAW_RAD


def reconcile_with_scene(scene: Scene, robot: Pose2, objects: dict[str, Pose2]) -> dict[str, Any]:
    """The world ``{"robot", "objects"}`` with every pose within sensor tolerance of the scene's replaced
    by the scene's (the robot's start, each box's initial pose); poses farther away are kept as observed,
    except that a box observed a few millimetres inside a wall, another box or the map's edge is moved
    just out of it (:func:`namo_bt.depenetration.separated`). A box at its scene pose stays there, so
    `plan SCENE` and `run SCENE` plan on the same world."""
    if robot is not None and _near(robot, scene.robot.start):
        robot = scene.robot.start
    initial = {m.id: m.pose for m in scene.movable}
    at_start = {box_id for box_id, pose in objects.items() if box_id in initial and _near(pose, initial[box_id])}
    out = {box_id: initial[box_id] if box_id in at_start else pose for box_id, pose in objects.items()}
    return {"robot": robot, "objects": separated(scene, out, as_given=at_start)}

#: what the plan expects of one box: a pose, or several acceptable poses (e.g. not yet pushed, or done)
Expected = Pose2 | list[Pose2]


class GroundTruthSource:
    """Poses as reported by the backend (``link`` is a :class:`namo_bt.skills.link.BackendLink`)."""

    mode = "ground-truth"

    def __init__(self, link: Any, scene: Scene):
        self.link = link
        self.scene = scene

    def observe(self) -> dict[str, Any]:
        obs = self.link.sense() if self.link.last is None else self.link.last
        return reconcile_with_scene(self.scene, obs.base, dict(obs.boxes))

    def deviations(self, expected: dict[str, Expected], tol_xy: float = 0.15,
                   tol_yaw: float = math.radians(15.0), loose: frozenset[str] = frozenset()) -> list[str]:
        """Boxes observed away from every expected pose (``loose`` ones get twice the tolerances)."""
        objects = self.observe()["objects"]
        out = []
        for box_id, poses in expected.items():
            seen = objects.get(box_id)
            if seen is None:
                continue
            k = 2.0 if box_id in loose else 1.0
            gaps = [(p.distance_to(seen), abs(wrap_angle(seen.yaw - p.yaw))) for p in _alternatives(poses)]
            if all(dxy > k * tol_xy or dyaw > k * tol_yaw for dxy, dyaw in gaps):
                dxy, dyaw = min(gaps)
                out.append(f"{box_id} moved {dxy:.2f} m / {math.degrees(dyaw):.0f} deg from its planned pose")
        return out


def _alternatives(poses: Expected) -> list[Pose2]:
    return list(poses) if isinstance(poses, (list, tuple)) else [poses]


class AprilTagSource:
    """Box poses from AprilTag detections in backend camera images."""

    mode = "apriltag"

    def __init__(self, link: Any, scene: Scene, min_interval_s: float = 1.0):
        from namo_bt.perception.world_model import AprilTagWorldModel

        untagged = [b.id for b in scene.movable if not b.tags]
        if untagged:
            raise UserError(f"{scene.source}: --perception apriltag needs 'tags:' on every movable box "
                            f"(missing on {', '.join(untagged)})")
        self.link = link
        self.scene = scene
        self.model = AprilTagWorldModel.from_scene(scene, seed_from_scene=True)
        self.min_interval_s = min_interval_s
        self.frames = 0
        self.last_frame_time: float | None = None      # on the monotonic stamp scale below
        self.last_error = ""
        self._offset = 0.0                             # keeps stamps monotonic if the backend clock restarts

    def refresh(self) -> None:
        """Request one camera image and fuse it (errors are logged, the estimates stay); at most one
        frame per ``min_interval_s`` of backend time, since detection costs tens of milliseconds."""
        from namo_bt.perception.errors import PerceptionError
        from namo_bt.transport.client import BackendError

        now = self.link.last.time + self._offset if self.link.last is not None else None
        if now is not None and self.last_frame_time is not None and \
                0.0 <= now - self.last_frame_time < self.min_interval_s:
            return

        try:
            img = self.link.client.request_image()
        except BackendError as exc:
            self.last_error = str(exc)
            log.warning("camera image: %s", exc)
            return
        stamp = img.time + self._offset
        if self.last_frame_time is not None and stamp <= self.last_frame_time:
            if self.last_frame_time - stamp < 1e-6:
                return                                  # the same frame again
            self._offset += self.last_frame_time - stamp + 1e-3   # backend clock restarted (scene reload)
            stamp = img.time + self._offset
        try:
            self.model.update(img.array(), img.intrinsics, img.T_wc, stamp)
        except PerceptionError as exc:
            self.last_error = str(exc)
            log.warning("perception: %s", exc)
            return
        self.frames += 1
        self.last_frame_time = stamp

    def box_poses(self) -> dict[str, Pose2]:
        return {box_id: est.pose for box_id, est in self.model.estimates().items()}

    def observe(self) -> dict[str, Any]:
        self.refresh()
        obs = self.link.last or self.link.sense()
        objects = {b.id: b.pose for b in self.scene.movable}
        objects.update(self.box_poses())
        return reconcile_with_scene(self.scene, obs.base, objects)

    def deviations(self, expected: dict[str, Expected], tol_xy: float = 0.15,
                   tol_yaw: float = math.radians(15.0), loose: frozenset[str] = frozenset()) -> list[str]:
        """Boxes whose fresh estimate left every expected pose (``loose`` ones: twice the tolerances)."""
        self.refresh()
        out = []
        for box_id, poses in expected.items():
            k = 2.0 if box_id in loose else 1.0
            checks = [self.model.check_moved(box_id, p, tol_xy=k * tol_xy, tol_yaw=k * tol_yaw)
                      for p in _alternatives(poses)]
            if checks and all(c.moved for c in checks):
                out.append(f"{box_id} {min(checks, key=lambda c: c.dxy).reason} (AprilTag)")
        return out


def make_world_source(mode: str, link: Any, scene: Scene) -> GroundTruthSource | AprilTagSource:
    if mode == "ground-truth":
        return GroundTruthSource(link, scene)
    if mode == "apriltag":
        return AprilTagSource(link, scene)
    raise UserError(f"unknown perception mode {mode!r} (expected one of {', '.join(PERCEPTION_MODES)})")


@dataclass
class Trajectory:
    """Robot and box poses over backend time (one sample per new observation)."""

    times: list[float] = field(default_factory=list)
    robot: list[Pose2] = field(default_factory=list)
    boxes: dict[str, list[Pose2]] = field(default_factory=dict)
    _last_raw: float | None = None
    _offset: float = 0.0

    def record(self, obs: Any) -> bool:
        """Add ``obs`` (a :class:`namo_bt.skills.link.Observation`) if backend time advanced (a backend
        clock that restarts, e.g. on a scene reload, continues from the last recorded time)."""
        if obs is None or obs.time == self._last_raw:
            return False
        if self.times and obs.time + self._offset <= self.times[-1]:
            self._offset = self.times[-1] - obs.time + 1e-3
        self._last_raw = obs.time
        self.times.append(float(obs.time + self._offset))
        self.robot.append(obs.base)
        for box_id, pose in obs.boxes.items():
            track = self.boxes.setdefault(box_id, [])
            # boxes appear in every observation; keep tracks aligned with `times`
            while len(track) < len(self.times) - 1:
                track.append(track[-1] if track else pose)
            track.append(pose)
        return True

    def __len__(self) -> int:
        return len(self.times)

    @property
    def duration(self) -> float:
        return self.times[-1] - self.times[0] if self.times else 0.0

    def box_at(self, box_id: str, i: int) -> Pose2 | None:
        track = self.boxes.get(box_id) or []
        if not track:
            return None
        return track[min(i, len(track) - 1)]

    def robot_length(self) -> float:
        return sum(a.distance_to(b) for a, b in zip(self.robot, self.robot[1:], strict=False))

    def collisions_with_fixed(self, scene: Scene, depth: float = 0.02) -> int:
        """Number of times the robot footprint started to overlap a fixed obstacle by more than ``depth`` m."""
        fixed = scene.fixed_union().buffer(-depth) if scene.fixed else None
        if fixed is None or fixed.is_empty:
            return 0
        events, inside = 0, False
        for pose in self.robot:
            hit = footprint_polygon(pose, scene.robot.footprint).intersects(fixed)
            if hit and not inside:
                events += 1
            inside = hit
        return events

    def to_json(self, every: int = 1) -> dict[str, Any]:
        idx = list(range(0, len(self.times), max(1, every)))
        if self.times and idx[-1] != len(self.times) - 1:
            idx.append(len(self.times) - 1)
        return {
            "t": [round(self.times[i], 3) for i in idx],
            "robot": [[round(v, 4) for v in self.robot[i].as_deg_list()] for i in idx],
            "boxes": {b: [[round(v, 4) for v in self.box_at(b, i).as_deg_list()] for i in idx] for b in self.boxes},
        }


# --------------------------------------------------------------------------------------------------
# tree leaves reading a world source: ObserveWorld and WorldConsistent (implementation "observe")
# --------------------------------------------------------------------------------------------------
# Both read the source injected with ``tree.setup(world_source=...)``. ``ObserveWorld`` writes ``world``;
# ``WorldConsistent`` (inputs and the ``deviation`` output through its ports only) compares the observed
# boxes with what the executed plan expects: boxes already
# relocated at their targets, boxes not yet touched where they were observed when planning (the box being
# pushed right now is skipped). FAILURE (-> the mission replans) when a box moved unexpectedly.

IMPL = "observe"


class WorldSourceMissing(RuntimeError):
    """The tree was set up without a world source."""


class _WorldLeaf(py_trees.behaviour.Behaviour):
    def __init__(self, name: str, ports: PortBinding):
        super().__init__(name)
        self.ports = ports
        self.source: Any = None

    def setup(self, **kwargs: Any) -> None:
        self.source = kwargs.get("world_source")
        if self.source is None:
            raise WorldSourceMissing(f"{self.name} needs tree.setup(world_source=<GroundTruthSource|AprilTagSource>)")


class ObserveWorld(_WorldLeaf):
    """Observe robot and box poses once and write them to ``world``."""

    def update(self) -> Status:
        try:
            world = self.source.observe()
        except UserError as exc:          # BackendError: backend gone or not answering
            self.feedback_message = f"cannot observe the world: {exc}"
            self.error_code = ErrorCode.BACKEND
            return Status.FAILURE
        self.ports.set("world", world)
        self.feedback_message = f"{self.source.mode}: {len(world.get('objects') or {})} box(es)"
        return Status.SUCCESS


class WorldConsistent(_WorldLeaf):
    """Condition: the observed boxes are where the executed plan expects them."""

    def __init__(self, name: str, ports: PortBinding):
        super().__init__(name, ports)
        self._plan_seen: Any = None
        self.deviations: list[str] = []
        self.loose: frozenset[str] = frozenset()
        self._touched: set[int] = set()

    def expected_poses(self) -> dict[str, Any]:
        """Box id -> pose the plan expects now: relocated boxes at their targets, later ones where they were
        planned from, the current one at its start until contact, skipped while in contact, then at its target.

        Reads its ports only: ``relocations``, ``index``, ``strategy``, ``world`` (as observed when planning)
        and ``contact_mode``; each may be unset (no plan yet, nothing relocated, no contact)."""
        relocations = list(self.ports.get("relocations", None) or [])
        if self.ports.get("strategy", None) == "navigation-only":
            relocations = []            # `relocations` may be left over from an earlier plan (a "blocked"
            #                             strategy executes the relocations of the LLM branch)
        index = self.ports.get("index", None)
        # a fresh plan: ForEachRelocation has not written its index yet (the previous plan's is stale)
        if relocations is not self._plan_seen and not _same(relocations, self._plan_seen):
            self._plan_seen = relocations
            index = 0
        index = 0 if index is None else max(0, min(int(index), len(relocations)))
        world = self.ports.get("world", None) or {}
        in_contact = self.ports.get("contact_mode", None) is not None
        expected: dict[str, Any] = dict(world.get("objects") or {})
        # relocated boxes (pushed within the skill's tolerance) and the box about to be pushed (the robot may
        # nudge it while approaching; the skills follow its observed pose) are checked with twice the tolerance
        self.loose = frozenset(rel.obstacle for rel in relocations[:index + 1])
        for i, rel in enumerate(relocations):
            if i < index:
                expected[rel.obstacle] = rel.target
            elif i == index:
                if in_contact:                          # being pushed: it moves on purpose
                    self._touched.add(id(rel))
                    expected.pop(rel.obstacle, None)
                elif id(rel) in self._touched:          # pushed and retreated from: at its target
                    expected[rel.obstacle] = rel.target
                else:                                   # not touched yet: where it was planned from
                    expected[rel.obstacle] = rel.start
            else:
                expected[rel.obstacle] = rel.start
        return expected

    def update(self) -> Status:
        tol = float(self.ports.get("tolerance_m"))
        try:
            expected = self.expected_poses()
            self.deviations = self.source.deviations(expected, tol_xy=tol, loose=self.loose)
        except UserError as exc:
            self.feedback_message = f"cannot observe the world: {exc}"
            self.error_code = ErrorCode.BACKEND
            return Status.FAILURE
        if self.deviations:
            self.feedback_message = "world deviates from the plan: " + "; ".join(self.deviations)
            self.error_code = ErrorCode.WORLD_DEVIATED
            self.ports.set_if_bound("deviation", self.feedback_message)
            return Status.FAILURE
        self.feedback_message = "consistent"
        return Status.SUCCESS


def _same(a: list, b: Any) -> bool:
    return isinstance(b, list) and len(a) == len(b) and all(x is y for x, y in zip(a, b, strict=True))


def register(registry: Registry, observe_default: bool = False, consistent_default: bool = False) -> None:
    """Register both leaves under the implementation name ``observe`` (optionally as the defaults)."""
    registry.add_leaf_impl("ObserveWorld", IMPL, ObserveWorld, default=observe_default)
    registry.add_leaf_impl("WorldConsistent", IMPL, WorldConsistent, default=consistent_default)
