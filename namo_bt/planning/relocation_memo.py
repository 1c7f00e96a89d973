"""Remembering relocation searches within one planning call.

A relocation search depends on its inputs alone (its searches are bounded by expansion budgets, not by
the clock), and the dependency expansion asks the same question many times: every hypothesis that moves
``movable_box_9`` first asks for it in the same world, from the same robot pose, and a failed blocker is
expanded again under every ordering that reaches it. On willow_garage_multi_shape (namosim) one such
search took seconds and was repeated dozens of times. The memo answers a repeated question with the first
answer (a copy: callers may extend its lists).
"""

from __future__ import annotations

from collections.abc import Hashable, Sequence
from dataclasses import replace
from typing import TYPE_CHECKING

from shapely.geometry import Polygon

from namo_bt.geometry import Pose2
from namo_bt.scene import Scene

if TYPE_CHECKING:
    from namo_bt.planning.relocation import RelocationParams, RelocationResult


def world_key(world: Scene) -> Hashable:
    """Everything of ``world`` a relocation search reads: bounds, robot, planner weights, every obstacle."""
    fixed = tuple((f.id, f.polygon.wkb) for f in world.fixed)
    movable = tuple((m.id, tuple(m.size), m.pose.as_tuple()) for m in world.movable)
    return (tuple(world.bounds), repr(world.robot), repr(world.planner), fixed, movable)


def relocation_key(world: Scene, obstacle_id: str, robot_pose: Pose2, next_goal: Pose2, protect: Polygon | None,
                   ignore: Sequence[str], params: RelocationParams, exclude_targets: Sequence[Pose2],
                   cost_bound: float) -> Hashable:
    """The question a :func:`~namo_bt.planning.relocation.plan_relocation` call asks, as a dictionary key."""
    return (world_key(world), obstacle_id, robot_pose.as_tuple(), next_goal.as_tuple(),
            None if protect is None else protect.wkb, tuple(ignore), repr(params),
            tuple(t.as_tuple() for t in exclude_targets), cost_bound)


def _copy(result: RelocationResult) -> RelocationResult:
    return replace(result, rejected=list(result.rejected), alternatives=list(result.alternatives))


def recall(memo: dict, key: Hashable) -> RelocationResult | None:
    """A copy of the remembered answer to ``key`` (None: not asked before)."""
    found = memo.get(key)
    return None if found is None else _copy(found)


def remember(memo: dict, key: Hashable, result: RelocationResult) -> None:
    """Keep a copy of ``result`` as the answer to ``key`` (the caller keeps its own to extend)."""
    memo[key] = _copy(result)
