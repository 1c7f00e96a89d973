"""Structured failure context X_fail (paper Sec. III-B-3, Eq. 10).

When the deterministic relocation planner finds no feasible target for a key blocker, the reasons it rejected
each candidate are condensed into a JSON-serialisable :class:`FailureContext`: the key blockers, the local map
around the blocker (ids, poses, sizes, movability), the task (start, goal) and the aggregated failure reasons
("placement occupied by o1" x 12, ...). A reasoner reads only this context; its digest keys the reply cache.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

from namo_bt.scene import Scene

#: Obstacles whose footprint lies within this distance (m) of the blocker's footprint form the local map.
LOCAL_MAP_RADIUS = 2.5
#: At most this many example candidate targets are kept per failure reason (keeps prompts short).
EXAMPLES_PER_REASON = 3


@dataclass(frozen=True)
class MapObstacle:
    """One obstacle of the local map. ``pose`` is [x, y, yaw_deg]; ``size`` is [length, width] (m)."""

    id: str
    movable: bool
    pose: list[float]
    size: list[float]
    distance: float  # gap (m) between this obstacle's footprint and the blocker's footprint


@dataclass(frozen=True)
class FailureReason:
    """Candidates of one rejection ``kind`` attributed to one culprit (``None``: no obstacle named)."""

    kind: str
    culprit: str | None
    count: int
    examples: list[list[float]] = field(default_factory=list)  # candidate targets [x, y, yaw_deg]
    detail: str = ""


@dataclass(frozen=True)
class FailureContext:
    """X_fail for one blocker: everything a reasoner may use, nothing it must not (no planner internals)."""

    scene: str
    blocker: str
    key_blockers: list[str]
    task: dict[str, list[float]]          # {"start": [x, y, yaw_deg], "goal": [...], "robot": [...]}
    local_map: list[MapObstacle]
    failures: list[FailureReason]
    movable_ids: list[str]                # every movable id in the world: the only ids a reply may name
    candidates_rejected: int

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def to_json(self, indent: int | None = None) -> str:
        return json.dumps(self.to_dict(), indent=indent, sort_keys=True)

    def digest(self) -> str:
        """Stable hash of the whole context: equal contexts give equal digests (cache key)."""
        return hashlib.sha256(self.to_json().encode("utf-8")).hexdigest()

    def culprit_counts(self) -> dict[str, int]:
        """Rejected candidates per named culprit obstacle (blocker itself excluded)."""
        out: dict[str, int] = {}
        for f in self.failures:
            if f.culprit is not None and f.culprit != self.blocker:
                out[f.culprit] = out.get(f.culprit, 0) + f.count
        return out


def _pose_list(pose: Any) -> list[float]:
    return [round(float(pose.x), 3), round(float(pose.y), 3), round(math.degrees(float(pose.yaw)), 1)]


def aggregate_rejections(rejected: Iterable[Any]) -> list[FailureReason]:
    """Group rejected candidates by (kind, culprit); a candidate with several culprits counts for each.

    ``rejected`` items need ``kind``, ``culprits`` and optionally ``target`` (a Pose2) and ``detail``.
    Sorted by count (descending), then kind and culprit, so the result is deterministic.
    """
    groups: dict[tuple[str, str | None], dict[str, Any]] = {}
    for cand in rejected:
        kind = str(getattr(cand, "kind", "unknown"))
        culprits = tuple(getattr(cand, "culprits", ()) or ()) or (None,)
        target = getattr(cand, "target", None)
        for culprit in culprits:
            g = groups.setdefault((kind, None if culprit is None else str(culprit)),
                                  {"count": 0, "examples": [], "detail": ""})
            g["count"] += 1
            if target is not None and len(g["examples"]) < EXAMPLES_PER_REASON:
                g["examples"].append(_pose_list(target))
            if not g["detail"]:
                g["detail"] = str(getattr(cand, "detail", "") or "")
    reasons = [FailureReason(kind=k, culprit=c, count=g["count"], examples=g["examples"], detail=g["detail"])
               for (k, c), g in groups.items()]
    reasons.sort(key=lambda r: (-r.count, r.kind, r.culprit or ""))
    return reasons


def build_failure_context(
    world: Scene,
    blocker_id: str,
    rejected: Iterable[Any],
    *,
    key_blockers: Sequence[str] = (),
    robot_pose: Any | None = None,
    radius: float = LOCAL_MAP_RADIUS,
) -> FailureContext:
    """X_fail for ``blocker_id`` in ``world`` from the relocation planner's rejected candidates."""
    rejected = list(rejected)
    blocker = world.movable_by_id(blocker_id)
    blocker_poly = blocker.polygon
    failures = aggregate_rejections(rejected)
    named = {f.culprit for f in failures if f.culprit is not None}
    local: list[MapObstacle] = []
    for m in world.movable:
        gap = blocker_poly.distance(m.polygon)
        if m.id == blocker_id or gap <= radius or m.id in named:
            local.append(MapObstacle(m.id, True, _pose_list(m.pose), [m.length, m.width], round(gap, 3)))
    for f in world.fixed:
        gap = blocker_poly.distance(f.polygon)
        if gap <= radius or f.id in named:
            if f.center is not None and f.size is not None:
                pose = [round(f.center[0], 3), round(f.center[1], 3), round(math.degrees(f.yaw), 1)]
                size = [f.size[0], f.size[1]]
            else:
                c = f.polygon.centroid
                minx, miny, maxx, maxy = f.polygon.bounds
                pose, size = [round(c.x, 3), round(c.y, 3), 0.0], [round(maxx - minx, 3), round(maxy - miny, 3)]
            local.append(MapObstacle(f.id, False, pose, size, round(gap, 3)))
    local.sort(key=lambda o: (o.distance, o.id))
    task = {"start": _pose_list(world.robot.start), "goal": _pose_list(world.robot.goal)}
    if robot_pose is not None:
        task["robot"] = _pose_list(robot_pose)
    keys = list(dict.fromkeys([*key_blockers, blocker_id]))
    return FailureContext(
        scene=world.name,
        blocker=blocker_id,
        key_blockers=keys,
        task=task,
        local_map=local,
        failures=failures,
        movable_ids=sorted(world.movable_ids),
        candidates_rejected=len(rejected),
    )
