"""Regression tests for scenes users bring: each cause of a failure on freshly drawn scenes, on a small scene
that failed before its fix (tight clearances, starts and goals inside the margin, a box on the goal,
hypotheses that cannot win, a robot pressed against an obstacle)."""

from __future__ import annotations

import math

import pytest
import shapely
from shapely.geometry import box as shapely_box

from namo_bt.geometry import Pose2, footprint_polygon
from namo_bt.planning.grid import OccupancyGrid
from namo_bt.planning.namo import plan_namo
from namo_bt.planning.navigation import plan_path
from namo_bt.planning.relocation import Relocation, evaluate_target
from namo_bt.scene import SceneError, scene_from_dict

FP = (0.9, 0.6)


def scene(fixed=(), movable=(), start=(1.0, 3.0, 0), goal=(9.0, 3.0, 0), bounds=(0, 0, 10, 6), margin=0.1):
    return scene_from_dict({
        "name": "t", "bounds": list(bounds),
        "robot": {"footprint": list(FP), "start": list(start), "goal": list(goal)},
        "fixed": list(fixed), "movable": list(movable), "planner": {"safety_margin": margin},
    })


def doorway(gap: float, x: float = 5.0, height: float = 6.0, centre: float = 3.0):
    """Two wall segments at ``x`` leaving a ``gap`` m doorway centred at y = ``centre``."""
    lo, hi = centre - gap / 2.0, centre + gap / 2.0
    return [{"id": "wall_s", "center": [x, lo / 2.0], "size": [0.2, lo]},
            {"id": "wall_n", "center": [x, (hi + height) / 2.0], "size": [0.2, height - hi]}]


def clear_of(world, poses, margin: float = 0.0) -> bool:
    obstacles = shapely.union_all([f.polygon for f in world.fixed] + [m.polygon for m in world.movable])
    return all(footprint_polygon(p, FP, margin).intersection(obstacles).area < 1e-9 for p in poses)


def test_a_box_with_one_centimetre_per_side_is_pushed_out_of_its_doorway():
    # cause 1: the 5 cm raster (plus its rounding and the 3 cm box clearance) locked the box in its pose
    world = scene(fixed=doorway(1.0), movable=[{"id": "door_box", "center": [5.0, 3.0], "size": [0.6, 0.98, 0.5]}])
    out = evaluate_target(world, "door_box", world.robot.start, Pose2(6.5, 3.0, 0.0), world.robot.goal)
    assert isinstance(out, Relocation), out
    assert out.switches == 0 and abs(out.L_o - 1.5) < 0.1
    walls = shapely.union_all([f.polygon for f in world.fixed])
    box = world.movable_by_id("door_box")
    assert all(box.polygon_at(q).intersection(walls).area < 1e-9 for q in out.push_path)


def test_a_goal_inside_the_margin_is_reached_along_a_relaxed_segment():
    # cause 2: a goal 6 cm from a rail with a 10 cm margin was "in collision" and the NAMO row blamed the
    # (absent) movables
    world = scene(fixed=[{"id": "rail", "center": [5.0, 0.02], "size": [10.0, 0.04]}], goal=(8.0, 0.4, 0))
    plan = plan_namo(world)
    sel = plan.selected_hypothesis
    assert sel is not None and sel.strategy == "navigation-only", plan.table()
    assert sel.route[-1].distance_to(world.robot.goal) < 1e-9
    assert clear_of(world, sel.route)                     # never touches the rail ...
    assert not clear_of(world, sel.route[-1:], margin=0.1)  # ... though the goal is inside the margin


def test_a_start_pressed_against_an_obstacle_backs_out():
    # cause 7: after a push the robot may touch (or sink 1 cm into) what it pushed; replanning from there
    # must work, while a real overlap of several cm stays an invalid start
    grid = OccupancyGrid.from_polygons((0, 0, 8, 5), [shapely_box(4.0, 0.0, 4.5, 5.0)], 0.05)
    goal = Pose2(1.0, 1.0, 0.0)
    for x in (3.55, 3.56):                            # touching, 1 cm in
        res = plan_path(grid, Pose2(x, 2.5, 0.0), goal, FP, 0.1)
        assert res.ok, res.reason
        assert res.path[1].x < x                      # first it backs away from the wall
    assert plan_path(grid, Pose2(3.6, 2.5, 0.0), goal, FP, 0.1).status == "invalid_start"


def test_no_route_message_names_the_real_reason():
    world = scene(fixed=[{"id": "cage", "center": [8.5, 3.0], "size": [0.2, 6.0]}], goal=(9.3, 3.0, 90))
    plan = plan_namo(world)
    assert plan.selected is None
    namo = plan.hypotheses[-1]
    assert namo.reason.startswith("no route even with all movables removed (")
    assert "different free regions" in namo.reason        # the planner's own proof, not "no blockers"


def test_a_box_standing_on_the_goal_is_moved_off_it():
    # cause 6: a movable on the goal was rejected as bad input; it is a NAMO task
    world = scene(movable=[{"id": "on_goal", "center": [9.0, 3.0], "size": [0.6, 0.6, 0.5]}])
    plan = plan_namo(world)
    sel = plan.selected_hypothesis
    assert sel is not None and sel.blockers == ["on_goal"], plan.table()
    moved = world.movable_by_id("on_goal").polygon_at(sel.relocations[0].target)
    assert moved.intersection(footprint_polygon(world.robot.goal, FP)).area < 1e-9
    with pytest.raises(SceneError, match=r"robot.start: .*movable 'in_start'.*cm deep"):
        scene(movable=[{"id": "in_start", "center": [1.2, 3.0], "size": [0.6, 0.6, 0.5]}])


def test_pruning_skips_hypotheses_that_cannot_win_and_keeps_the_selection():
    # cause 5: the open way costs 3 m; the NAMO hypothesis through the blocked doorway (~7 m) is expanded in
    # full without pruning, but cannot win: pruned, the selection is identical and the work smaller
    walls = doorway(1.0, height=4.0) + [{"id": "low", "center": [5.0, 5.9], "size": [0.2, 0.2]}]
    world = scene(fixed=walls, movable=[{"id": "door_box", "center": [5.0, 3.0], "size": [0.6, 0.9, 0.5]}],
                  start=(3.5, 4.9, 0), goal=(6.5, 4.9, 0))
    pruned, full = plan_namo(world), plan_namo(world, prune=False)
    assert pruned.selected is not None and pruned.selected == full.selected
    a, b = pruned.selected_hypothesis, full.selected_hypothesis
    assert a.strategy == b.strategy and math.isclose(a.J_total, b.J_total)
    assert [r.target for r in a.relocations] == [r.target for r in b.relocations]
    assert pruned.nav_queries < full.nav_queries


def test_a_forced_hypothesis_is_expanded_although_it_cannot_win():
    # `run --hypothesis NAMO-B`: the mission plans without pruning, so the dearer hypothesis is feasible
    # and executed instead of being stopped on the lower bound
    from namo_bt.mission import MissionPlanningService
    from namo_bt.scene import load_scene

    scene = load_scene("paper-scene-2")
    forced = MissionPlanningService(prefer="NAMO-B", prune=False).decide(scene, None)
    assert forced.hypothesis is not None and forced.hypothesis.label == "NAMO-B" and forced.hypothesis.feasible
    default = MissionPlanningService().decide(scene, None)
    assert default.hypothesis.label == "NAMO-A"


def test_a_scene_without_movable_boxes_is_planned_by_the_navigation_query_alone():
    """Nothing to push, so no reference paths, blockers or NAMO row: one navigation query (there were two:
    the second looked for an alternative reference path round a wall along the first)."""
    plan = plan_namo(scene(fixed=doorway(1.2)))
    assert [h.strategy for h in plan.hypotheses] == ["navigation-only"]
    assert plan.selected == 0 and plan.reference_paths == []
    assert plan.nav_queries == 1
    closed = plan_namo(scene(fixed=[{"id": "cage", "center": [8.5, 3.0], "size": [0.2, 6.0]}], goal=(9.3, 3.0, 90)))
    assert closed.selected is None
    assert closed.hypotheses[-1].reason.startswith("no route even with all movables removed (")
