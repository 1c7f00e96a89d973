"""A world whose only way is narrower than footprint + safety margin, but wider than the footprint, is
planned with a relaxed margin (the margin is a preference, an overlap is a collision), and says so."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
import yaml
from shapely.ops import unary_union

from namo_bt.geometry import footprint_polygon
from namo_bt.mission import Mission, MissionConfig
from namo_bt.planning.namo import plan_namo
from namo_bt.planning.settings import NavigationParams, PlanningSettings
from namo_bt.scene import Scene, scene_from_dict

GAP = 0.6          # doorway width (m): the 0.4 m wide robot passes with 0.1 m to spare on each side


def doorway_world(margin: float = 0.2) -> Scene:
    """Two 4 x 3 m rooms joined by a GAP-wide doorway in a 0.2 m wall at x = 4."""
    half = GAP / 2.0
    return scene_from_dict({
        "name": "narrow-doorway",
        "bounds": [0.0, 0.0, 8.0, 3.0],
        "robot": {"footprint": [0.6, 0.4], "start": [1.5, 1.5, 0.0], "goal": [6.5, 1.5, 0.0]},
        "fixed": [
            {"id": "wall_south", "center": [4.0, (1.5 - half) / 2.0], "size": [0.2, 1.5 - half], "yaw": 0.0},
            {"id": "wall_north", "center": [4.0, 3.0 - (1.5 - half) / 2.0], "size": [0.2, 1.5 - half], "yaw": 0.0},
        ],
        "movable": [],
        "planner": {"safety_margin": margin},
    })


def test_a_doorway_narrower_than_the_margin_allows_is_planned_with_a_relaxed_margin() -> None:
    scene = doorway_world()
    plan = plan_namo(scene, pusher="body")
    assert plan.selected is not None, plan.table()
    assert plan.margin_relaxed_from == 0.2
    used = plan.scene.planner.safety_margin
    assert 0.0 <= used < 0.2
    assert plan.to_json()["safety_margin"] == {"scene": 0.2, "used": used}
    assert "safety margin relaxed from 0.2 m" in plan.table()
    # the route is collision-free against the real wall polygons, with at least the margin it used
    walls = unary_union([f.polygon for f in scene.fixed])
    clearance = min(footprint_polygon(q, scene.robot.footprint).distance(walls) for q in plan.selected_hypothesis.route)
    assert clearance >= used - 1e-6


def test_without_relaxation_the_same_doorway_has_no_route_and_says_why() -> None:
    settings = PlanningSettings(navigation=NavigationParams(relaxed_margins=()))
    plan = plan_namo(doorway_world(), pusher="body", settings=settings)
    assert plan.selected is None
    assert plan.margin_relaxed_from is None
    assert "no route even with all movables removed" in plan.table()


def test_a_world_whose_route_keeps_the_margin_is_not_relaxed() -> None:
    scene = doorway_world(margin=0.05)
    plan = plan_namo(scene, pusher="body")
    assert plan.selected is not None
    assert plan.margin_relaxed_from is None
    assert plan.scene.planner.safety_margin == 0.05
    assert "safety_margin" not in plan.to_json()


def test_a_doorway_narrower_than_the_robot_is_not_planned_through() -> None:
    wide = dataclasses.replace(doorway_world().robot, footprint=(0.7, 0.65))
    plan = plan_namo(dataclasses.replace(doorway_world(), robot=wide), pusher="body")
    assert plan.selected is None
    assert "no route even with all movables removed" in plan.table()


@pytest.mark.slow
def test_the_built_in_robot_drives_through_a_doorway_that_leaves_it_half_its_margin(tmp_path: Path) -> None:
    """0.7 m doorway, 0.6 m wide robot, 0.1 m margin: planned with 0.05 m, executed in PyBullet."""
    path = tmp_path / "narrow.yaml"
    path.write_text(yaml.safe_dump({
        "name": "narrow-doorway-run",
        "bounds": [0.0, 0.0, 8.0, 3.0],
        "robot": {"footprint": [0.9, 0.6], "start": [1.5, 1.5, 0.0], "goal": [6.5, 1.5, 0.0]},
        "fixed": [{"id": "wall_south", "center": [4.0, 0.575], "size": [0.2, 1.15], "yaw": 0.0},
                  {"id": "wall_north", "center": [4.0, 2.425], "size": [0.2, 1.15], "yaw": 0.0}],
        "movable": [],
        "planner": {"safety_margin": 0.1},
    }), encoding="utf-8")
    report = Mission(MissionConfig(scene=str(path), out_dir=tmp_path / "run", quiet=True, pictures=False,
                                   animation=False)).run()
    assert report.success, report.reason
    assert report.collisions_with_fixed == 0


CORNERED = Path(__file__).parent / "data" / "sequence_18000_cornered.yaml"


def test_a_robot_cornered_inside_its_margin_is_planned_out_with_a_relaxed_margin() -> None:
    """A replan from a pocket beside the box it pushed: nothing keeps the margin from there, a plan with
    half of it does; without the cornered rule there is no plan (as the mission found, 3 replans in a row)."""
    from namo_bt.scene import load_scene

    scene = load_scene(CORNERED)
    strict = plan_namo(scene, relax_cornered=False)
    assert strict.selected is None
    plan = plan_namo(scene)
    assert plan.selected is not None, plan.table()
    assert plan.margin_relaxed_from == 0.1 and plan.scene.planner.safety_margin == 0.05


def test_the_stages_after_a_relaxed_decision_plan_with_its_margin() -> None:
    """The staged tree's relocation stage plans with the margin the decision relaxed to (else it fails
    where the decision succeeded)."""
    from namo_bt.bt.service import PlanNamoService
    from namo_bt.scene import load_scene

    scene = load_scene(CORNERED)
    service = PlanNamoService()
    decision = service.decide(scene, {})
    assert decision.strategy == "namo" and service.relaxed_margin == 0.05
    blockers = service.infer_blockers(scene, {}, decision.plan)
    out = service.plan_relocations(scene, {}, blockers.blockers, blockers.reference)
    assert [r.obstacle for r in out.relocations] == blockers.blockers
