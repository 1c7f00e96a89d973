"""Face segments of a planned push: the unit the mission tree pushes, one behaviour visit each.

A relocation plan gives an object path (the box pose after each push step) and the contact mode of each
step. A *face segment* is a maximal run of steps on one face: it is pushed without a contact switch, and
between two segments the robot switches face (``SwitchContact`` in the tree). A relocation without
planned modes is one *online* segment (``mode`` None): the pushing skill then chooses faces itself.

Used by the ``ForEachSegment`` decorator (which publishes the current segment on the blackboard) and by
the pushing skills; pure data, no behaviour-tree or simulator imports.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:       # type hints only: the behaviour-tree core imports this module
    from namo_bt.contact import ContactMode
    from namo_bt.geometry import Pose2


@dataclass(frozen=True)
class FaceSegment:
    """One face segment: its face and first planned mode (both None online), the object poses it pushes
    through (the last is where the next face takes over, or the relocation target), and its place in the
    relocation (``index`` of ``count``)."""

    face: str | None
    mode: ContactMode | None
    poses: list[Pose2] = field(default_factory=list)
    index: int = 0
    count: int = 1

    @property
    def planned(self) -> bool:
        """True for a segment of the plan (its face is fixed), False for online face selection."""
        return self.mode is not None

    @property
    def final(self) -> bool:
        """True for the relocation's last segment: its end is the relocation target."""
        return self.index >= self.count - 1

    @property
    def label(self) -> str:
        return f"segment {self.index + 1}/{self.count}"

    def to_json(self) -> dict[str, Any]:
        """Compact form for the tree log."""
        return {"face": self.face, "mode": None if self.mode is None else str(self.mode),
                "index": self.index, "count": self.count, "end": list(self.poses[-1].as_deg_list())
                if self.poses else None}


def face_segments(path: Sequence[Pose2], modes: Sequence[ContactMode]) -> list[FaceSegment]:
    """Split a planned object path (poses after each step) by the face of each step's mode; empty when
    there are no modes or they do not match the path."""
    if not path or len(modes) != len(path):
        return []
    runs: list[tuple[str, ContactMode, list[Pose2]]] = []
    for pose, mode in zip(path, modes, strict=True):
        if runs and runs[-1][0] == mode.face:
            runs[-1][2].append(pose)
        else:
            runs.append((mode.face, mode, [pose]))
    return [FaceSegment(face, mode, poses, k, len(runs)) for k, (face, mode, poses) in enumerate(runs)]


def online_segment(path: Sequence[Pose2]) -> FaceSegment:
    """The whole object path as one segment with online face selection."""
    return FaceSegment(None, None, list(path))


def object_path(relocation: Any) -> list[Pose2]:
    """The object poses to push through: the planned push path after its start (or just the target)."""
    path = list(getattr(relocation, "push_path", []) or [])[1:]
    return path or [relocation.target]


def planned_modes(relocation: Any) -> list[ContactMode]:
    """The planner's mode for each pose of :func:`object_path` (empty when it has none or they disagree)."""
    modes = list(getattr(relocation, "modes", []) or [])
    path = list(getattr(relocation, "push_path", []) or [])[1:]
    return modes if path and len(modes) == len(path) else []


def relocation_segments(relocation: Any) -> list[FaceSegment]:
    """The face segments a relocation is pushed in: its planned ones, or one online segment."""
    path = object_path(relocation)
    return face_segments(path, planned_modes(relocation)) or [online_segment(path)]

