"""Shared helpers of the viewer and Groot2 tests: the mission tree with scripted leaves and one relocation."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from tree_helpers import mission

from namo_bt.bt.service import ScriptedPlanningService
from namo_bt.contact import ContactMode


@dataclass
class Relocation:
    """What the scripted skills read of a relocation (a dataclass, so the snapshot logs its fields)."""

    obstacle: str
    target: list[float] = field(default_factory=lambda: [2.0, 1.0, 0.0])
    push_path: list[list[float]] = field(default_factory=lambda: [[1.0, 1.0, 0.0], [2.0, 1.0, 0.0]])
    modes: list[ContactMode] = field(default_factory=lambda: [ContactMode("back", "C")])
    approach_pose: None = None


def namo_mission(hooks: list, push_ticks: int = 6):
    """The mission tree, NAMO strategy with one relocation whose Push runs ``push_ticks`` ticks."""
    planning = ScriptedPlanningService(strategies=["namo"], blockers=["o1"], relocations=[[Relocation("o1")]])
    return mission(planning, script={"Push": ["R" * push_ticks + "S"]}, hooks=hooks)


def recorded_mission_log(tmp_path) -> Path:
    """tree.jsonl of the scripted NAMO mission (the real tree, executive and SnapshotLogger)."""
    from namo_bt.bt.snapshot import JsonlSink, SnapshotLogger

    path = tmp_path / "tree.jsonl"
    sink = JsonlSink(path)
    m = namo_mission([SnapshotLogger([sink])])
    assert m.run().status == "SUCCESS"
    sink.close()
    return path
