"""Shared test data for the LLM tests: a small scene and rejected relocation candidates naming culprits."""

from __future__ import annotations

from dataclasses import dataclass, field

from namo_bt.geometry import Pose2
from namo_bt.llm.context import FailureContext, build_failure_context
from namo_bt.scene import Scene, scene_from_dict

SCENE = {
    "name": "llm-test",
    "bounds": [0, 0, 8, 4],
    "robot": {"footprint": [0.9, 0.6], "start": [1, 2, 0], "goal": [7, 2, 0]},
    "fixed": [{"id": "wall", "center": [4, 3.9], "size": [8, 0.2]}],
    "movable": [
        {"id": "o1", "center": [4.0, 3.0], "size": [0.7, 0.7, 0.5]},
        {"id": "o2", "center": [4.0, 2.0], "size": [0.7, 0.7, 0.5]},
        {"id": "o3", "center": [4.0, 1.0], "size": [0.7, 0.7, 0.5]},
        {"id": "far", "center": [7.5, 0.5], "size": [0.6, 0.6, 0.5]},
    ],
}


@dataclass(frozen=True)
class Rejected:
    """Stand-in for the relocation planner's RejectedCandidate (same fields)."""

    target: Pose2
    kind: str
    culprits: tuple[str, ...] = ()
    detail: str = ""


@dataclass
class Result:
    """Stand-in for RelocationResult: no feasible relocation, only rejected candidates."""

    relocation: object = None
    rejected: list[Rejected] = field(default_factory=list)


def scene() -> Scene:
    return scene_from_dict(SCENE)


def o2_rejections() -> list[Rejected]:
    """o1 spoils most candidates of o2, o3 a few, one has no culprit."""
    out = [Rejected(Pose2(4.0 + 0.1 * i, 3.0), "placement_occupied", ("o1",), "overlaps o1") for i in range(5)]
    out += [Rejected(Pose2(3.0, 2.5), "approach_blocked", ("o1", "o3"))]
    out += [Rejected(Pose2(4.0, 1.0), "push_path_blocked", ("o3",))]
    out += [Rejected(Pose2(5.0, 2.0), "no_downstream_path", ())]
    return out


def o2_context() -> FailureContext:
    return build_failure_context(scene(), "o2", o2_rejections(), key_blockers=["o2"], robot_pose=Pose2(1, 2, 0))
