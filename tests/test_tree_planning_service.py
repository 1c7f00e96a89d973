"""The real planning service (plan_namo) behind the mission tree's decision leaves."""

from __future__ import annotations

import py_trees
from namo_bt.skills.scripted import LeafScript, RecordingRobot

from namo_bt.bt.executive import Executive
from namo_bt.bt.loader import load_tree
from namo_bt.bt.service import PlanNamoService, scene_with_world
from namo_bt.bt.substitution import Rule, Substitution
from namo_bt.geometry import Pose2
from namo_bt.nodes import default_registry
from namo_bt.scene import parse_scene

OPEN_ROOM = """
name: tiny-open
bounds: [0, 0, 4, 3]
robot: {footprint: [0.9, 0.6], start: [0.8, 1.5, 0], goal: [3.2, 1.5, 0]}
fixed: []
movable:
  - {id: o1, center: [2.0, 0.5], size: [0.6, 0.4, 0.5], yaw: 0}
"""


def test_scene_with_world_moves_objects_and_robot():
    scene = parse_scene(OPEN_ROOM)
    moved = scene_with_world(scene, {"robot": Pose2(1.0, 1.2, 0.1), "objects": {"o1": Pose2(2.5, 0.6, 0.2)}})
    assert moved.robot.start == Pose2(1.0, 1.2, 0.1) and moved.robot.goal == scene.robot.goal
    assert moved.movable_by_id("o1").pose == Pose2(2.5, 0.6, 0.2)
    assert scene_with_world(scene, None) is scene


def test_mission_with_real_planner_chooses_detour_without_blocking_ticks():
    scene = parse_scene(OPEN_ROOM)
    tree = load_tree("mission", default_registry(), substitution=Substitution([Rule(impl="scripted", category="skill")]))
    service = PlanNamoService(seed=0)
    robot = RecordingRobot(world={"robot": scene.robot.start, "objects": {"o1": Pose2(2.0, 0.5, 0.0)}})
    ex = Executive(tree, robot=robot, planning=service, script=LeafScript(), period_s=0.01,
                   blackboard={"scene": scene, "goal": scene.robot.goal})
    out = ex.run(max_ticks=3000)
    assert out.status == "SUCCESS", out.reason
    assert tree.guard.activations == ["ObserveWorld", "DecideDetourOrInteract", "IsNavigationOnly",
                                      "WorldConsistent", "ExecuteNavigationOnly", "NavigateDetour"]
    assert ex.ticks > 1  # planning ran in the worker thread while the tree kept ticking
    bb = py_trees.blackboard.Blackboard
    assert bb.get("strategy") == "navigation-only"
    route = bb.get("route")
    assert route[0].distance_to(scene.robot.start) < 0.3 and route[-1].distance_to(scene.robot.goal) < 0.3
    assert len(service.plans) == 1 and service.plans[0].selected == 0
