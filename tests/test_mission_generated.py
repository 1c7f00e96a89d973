"""End to end on generated scenes (tools/gen_scenes.py): a doorway box with a few cm to spare and a box on
the goal, each a full `namo-bt run` mission (plan, PyBullet backend over loopback Zenoh, mission tree)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))

import gen_scenes as gs  # noqa: E402

from namo_bt.mission import Mission, MissionConfig  # noqa: E402


@pytest.mark.slow
@pytest.mark.parametrize(("family", "seed"), [("doorway_tight", 0), ("goal_covered", 0)])
def test_generated_mission_succeeds_without_disturbing_anything(family: str, seed: int, tmp_path: Path) -> None:
    generated = gs.generate_detailed(family, seed)
    path = tmp_path / f"{family}-{seed}.yaml"
    path.write_text(yaml.safe_dump(generated.scene, sort_keys=False), encoding="utf-8")
    report = Mission(MissionConfig(scene=str(path), out_dir=tmp_path / "run", quiet=True, pictures=False,
                                   animation=False)).run()
    assert report.success, report.reason
    assert report.collisions_with_fixed == 0
    planned = set(report.hypothesis["blockers"]) | set(report.hypothesis.get("auxiliary") or [])
    for ob in report.obstacles:
        if ob.id not in planned:
            assert ob.moved_m <= 0.05, (ob.id, ob.moved_m)       # distractors stay put
