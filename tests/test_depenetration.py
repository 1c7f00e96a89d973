"""Observed boxes a few millimetres inside a wall, another box or the map's edge are moved just out of it
(namo_bt.depenetration), so a replan after a push that stalled against a wall still finds a push."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

from namo_bt.depenetration import MAX_DEPENETRATION_M, SEPARATION_GAP_M, separated
from namo_bt.geometry import Pose2, rectangle_polygon
from namo_bt.planning.namo import plan_namo
from namo_bt.scene import load_scene, scene_from_dict
from namo_bt.world_source import reconcile_with_scene

DATA = Path(__file__).resolve().parent / "data"


def _room(boxes: list[dict]) -> object:
    """A 6 x 4 m room with a wall along y = 3 .. 3.2 and the given boxes."""
    return scene_from_dict({
        "name": "depenetration", "bounds": [0, 0, 6, 4],
        "robot": {"footprint": [0.9, 0.6], "start": [1, 1, 0], "goal": [5, 1, 0]},
        "fixed": [{"id": "wall", "center": [3.0, 3.1], "size": [6.0, 0.2], "yaw": 0}],
        "movable": boxes})


def _gap(scene, box_id: str, pose: Pose2, other) -> float:
    size = scene.movable_by_id(box_id).size
    return rectangle_polygon(pose.x, pose.y, size[0], size[1], pose.yaw).distance(other)


def test_a_box_two_millimetres_inside_a_wall_is_moved_out_along_the_wall_normal_keeping_its_heading():
    scene = _room([{"id": "b", "center": [3.0, 2.5], "size": [0.8, 0.6, 0.5], "yaw": 0}])
    seen = Pose2(3.0, 2.702, math.radians(0.1))           # its top edge 2 mm (and a corner 2.7 mm) inside
    out = separated(scene, {"b": seen})["b"]
    assert out.yaw == seen.yaw
    assert abs(out.x - seen.x) < 1e-4 and out.y < seen.y
    gap = _gap(scene, "b", out, scene.fixed[0].polygon)
    assert SEPARATION_GAP_M - 1e-6 <= gap <= SEPARATION_GAP_M + 1e-4
    assert seen.y - out.y < 0.004                           # the shortest way out, not a detour


def test_boxes_that_overlap_nothing_and_boxes_deep_inside_something_are_left_as_observed():
    scene = _room([{"id": "b", "center": [3.0, 2.5], "size": [0.8, 0.6, 0.5], "yaw": 0}])
    clear = Pose2(3.0, 2.69, 0.0)                           # 1 cm below the wall
    assert separated(scene, {"b": clear})["b"] is clear
    deep = Pose2(3.0, 2.7 + 2 * MAX_DEPENETRATION_M, 0.0)  # 2 cm inside: not contact sinking
    assert separated(scene, {"b": deep})["b"] == deep
    unknown = {"ghost": Pose2(3.0, 3.1, 0.0)}              # a box the scene does not know passes through
    assert separated(scene, unknown) == unknown
    inside = Pose2(3.0, 2.702, 0.0)
    assert separated(scene, {"b": inside}, as_given=["b"])["b"] is inside


def test_a_box_at_its_scene_pose_stays_there_even_touching_a_wall_so_plan_and_run_see_one_world():
    """The loader accepts overlaps below namo_bt.scene.OVERLAP_TOLERANCE (1e-6 m2); `plan` plans on the
    scene as written, so `run` must not move such a box before it has moved."""
    scene = _room([{"id": "b", "center": [3.0, 2.700001], "size": [0.8, 0.6, 0.5], "yaw": 0}])   # 1 um in
    box = scene.movable_by_id("b")
    assert separated(scene, {"b": box.pose})["b"] != box.pose          # as an observation, it would move
    world = reconcile_with_scene(scene, scene.robot.start, {"b": Pose2(box.pose.x + 1e-4, box.pose.y, 0.0)})
    assert world["objects"]["b"] is box.pose


def test_a_box_past_the_map_edge_or_inside_another_box_is_moved_out_of_it():
    scene = _room([{"id": "a", "center": [2.0, 1.0], "size": [0.8, 0.6, 0.5], "yaw": 0},
                   {"id": "b", "center": [3.0, 1.0], "size": [0.8, 0.6, 0.5], "yaw": 0}])
    edge = separated(scene, {"a": Pose2(0.398, 1.0, 0.0), "b": Pose2(3.0, 1.0, 0.0)})
    assert 0.4 < edge["a"].x < 0.4 + 2 * SEPARATION_GAP_M and edge["b"] == Pose2(3.0, 1.0, 0.0)
    pair = separated(scene, {"a": Pose2(2.0, 1.0, 0.0), "b": Pose2(2.797, 1.0, 0.0)})
    a, b = pair["a"], pair["b"]
    size = scene.movable_by_id("a").size
    gap = rectangle_polygon(a.x, a.y, size[0], size[1], a.yaw).distance(
        rectangle_polygon(b.x, b.y, size[0], size[1], b.yaw))
    assert gap >= SEPARATION_GAP_M - 1e-6 and a.distance_to(Pose2(2.0, 1.0, 0.0)) + \
        b.distance_to(Pose2(2.797, 1.0, 0.0)) < 0.006


def test_a_replan_after_a_push_that_stalled_against_the_wall_finds_a_push_again():
    """nudge-34005 with a 0.75 x 0.5 m robot (generated, seed 34005): the 24 kg box stalled 5.6 cm into its
    slide along the wall and the simulator reported it turned by 0.12 deg, one corner 0.2 mm inside the
    wall. Planned from that pose, every push started in collision ("nudge_box cannot be relocated",
    push_path_blocked 48) and the mission failed; reconciled, the box is pushed on."""
    scene = load_scene(DATA / "nudge_34005_small_robot.yaml")
    robot = Pose2(4.7248, 5.1035, math.radians(1.269))
    seen = Pose2(5.736, 5.1147, math.radians(-0.118))
    world = reconcile_with_scene(scene, robot, {"nudge_box": seen})
    assert world["objects"]["nudge_box"] != seen
    after = scene.with_movable_pose("nudge_box", world["objects"]["nudge_box"])
    plan = plan_namo(replace(after, robot=replace(after.robot, start=robot)))
    assert plan.selected_hypothesis is not None
    assert [r.obstacle for r in plan.selected_hypothesis.relocations] == ["nudge_box"]
