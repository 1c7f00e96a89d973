"""Generated scene families (tools/gen_scenes.py) plan, and every plan holds up against the real polygons:
box paths and targets overlap nothing, the robot's route and contact poses stay collision-free, and boxes
that were not planned to move stay where they are."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
import shapely

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))

import gen_scenes as gs  # noqa: E402

from namo_bt.geometry import footprint_polygon  # noqa: E402
from namo_bt.planning.namo import plan_namo  # noqa: E402
from namo_bt.scene import load_scene, scene_from_dict  # noqa: E402

#: (family, seed): a few seeds per family, sized to keep the module within a couple of minutes
CASES = [("doorway_tight", 3), ("wide_gap", 4), ("l_corridor", 5), ("against_wall", 6), ("goal_covered", 7),
         ("rotated", 8),
         # failed before: every target outside the one reference corridor was unreachable (the corridor is
         # a preference, Phi_nav the rule), and the robot's pre-contact pose beside the wall was judged by
         # the margin-grown disc on the raster
         ("against_wall", 3100),
         # failed before: the box, 2 mm below the wall line and 2 cm from the doorway jamb, "had" 2 cm of
         # clearance, so sliding it under the wall was ruled out
         ("against_wall", 4201),
         # failed before: the box is pushed along the wall it stands against, and a robot centred on its
         # 0.77 m face stands 8.7 cm from that wall, inside the 10 cm margin (see the wall-push test below)
         ("against_wall", 5008),
         # failed before: the box stands inside the doorway, 2 mm below the wall line, 10 cm from the jamb;
         # the wall it slides under was not near enough to count (see test_plan_stability)
         ("against_wall", 9001),
         # failed before: the box can slide only 0.40 m (seed 0; 0.35-0.39 m, seed 1) along the wall before a
         # stub stops it, and 0.35 m (0.33 m) opens the doorway; the lattice's target 0.25 m along the slide
         # does not open it, and its 0.5 m one lies in the stub (where the push ends is a target now, see
         # tests/test_planning_push_ends.py)
         ("nudge", 0), ("nudge", 1),
         # failed before: the first target 0.25 m along the slide is pushed from the face's centre, which the
         # robot cannot reach beside the wall; the end of the push, 0.47 m, pushed from the anchor beside it,
         # lay within the failure radius of that target and was skipped (the failure radius is a rule among
         # lattice points: a push's end is neither hidden by a failed target nor hides one)
         ("nudge", 30001)]


#: Cases whose scene the generator no longer draws for that seed (its witnesses changed), kept as drawn
FROZEN = {("against_wall", 4201): "against_wall_4201.yaml", ("against_wall", 9001): "against_wall_9001.yaml"}
DATA = Path(__file__).resolve().parent / "data"


def case_scene(family: str, seed: int):
    """The scene of a case: drawn by the generator, or the frozen copy of one it drew before."""
    frozen = FROZEN.get((family, seed))
    if frozen is not None:
        return load_scene(DATA / frozen)
    return scene_from_dict(gs.generate(family, seed), source=f"{family}-{seed}")


def _overlap(a, b) -> float:
    return a.intersection(b).area


@pytest.mark.parametrize(("family", "seed"), CASES)
def test_generated_scene_plans_and_the_plan_is_exactly_collision_free(family: str, seed: int) -> None:
    scene = case_scene(family, seed)
    plan = plan_namo(scene)
    sel = plan.selected_hypothesis
    assert sel is not None, plan.table()
    walls = shapely.union_all([f.polygon for f in scene.fixed])
    world = scene
    moved = set()
    for rel in sel.relocations:
        box = world.movable_by_id(rel.obstacle)
        others = shapely.union_all([m.polygon for m in world.movable if m.id != rel.obstacle] + [walls])
        for q in rel.push_path:
            assert _overlap(box.polygon_at(q), others) < 1e-9, (rel.obstacle, q)
        for base in rel.contact_poses:
            assert _overlap(footprint_polygon(base, scene.robot.footprint), walls) < 1e-9
        world = world.with_movable_pose(rel.obstacle, rel.target)
        moved.add(rel.obstacle)
    everything = shapely.union_all([m.polygon for m in world.movable] + [walls])
    for pose in sel.route[1:-1]:
        assert _overlap(footprint_polygon(pose, scene.robot.footprint), everything) < 1e-9, pose
    for m in scene.movable:
        if m.id not in moved:
            assert world.movable_by_id(m.id).pose == m.pose


def test_a_box_is_pushed_along_its_wall_with_the_wall_push_margin_only_when_nothing_keeps_the_margin():
    from dataclasses import replace

    from namo_bt.planning.relocation import RelocationParams, plan_relocation

    scene = scene_from_dict(gs.generate("against_wall", 5008), source="against_wall-5008")
    start, goal = scene.robot.start, scene.robot.goal
    strict = replace(RelocationParams(), wall_push_margin=scene.planner.safety_margin)
    assert not plan_relocation(scene, "wall_box", start, goal, params=strict).ok
    out = plan_relocation(scene, "wall_box", start, goal)
    assert out.ok and out.push_margin == RelocationParams().wall_push_margin
    walls = shapely.union_all([f.polygon for f in scene.fixed])
    for base in out.relocation.contact_poses:
        assert footprint_polygon(base, scene.robot.footprint).distance(walls) >= out.push_margin - 2e-3
    doorway = scene_from_dict(gs.generate("doorway_tight", 3))          # room beside the box: the scene's margin
    kept = plan_relocation(doorway, "door_box", doorway.robot.start, doorway.robot.goal)
    assert kept.ok and kept.push_margin is None
