"""Where a blocked push ends is a relocation target (namo_bt.planning.placements.push_ends).

``tests/data/nudge_small.yaml``: a 0.5 x 0.43 m box stands 5 cm above a 0.95 m gap in a wall, leaving 0.27 m on
its west and 0.18 m on its east, and the 0.21 m robot needs 0.31 m (its 5 cm margin on each side). A jamb
east of the box lets it move only 18 cm east, and a shelf above it leaves the robot no room to turn and push
it south. Pushed east as far as it goes with 5 cm kept from the jamb (13 cm), it opens 0.40 m on its west.
The candidate lattice's points lie 0.25 m apart, so before the push ends were candidates the box had no
target at all, and the scene had no plan (the same shape as namosim's willow_garage_multi_shape, whose
triangle_2 must be nudged 11 cm).
"""

from __future__ import annotations

import dataclasses
import math
import random
from pathlib import Path

import numpy as np
import shapely

from namo_bt.geometry import Pose2, footprint_polygon
from namo_bt.planning.exact import touch_for
from namo_bt.planning.namo import plan_namo
from namo_bt.planning.placements import single_mode_curves
from namo_bt.planning.relocation import NavContext, RelocationParams, _Planner
from namo_bt.scene import load_scene

SCENE = Path(__file__).resolve().parent / "data" / "nudge_small.yaml"
#: the box's east edge and the jamb's west face (m)
BOX_EAST, JAMB = 2.27, 2.45


def test_the_end_of_a_push_stopped_by_a_jamb_is_where_the_box_keeps_the_placement_clearance():
    scene = load_scene(SCENE)
    params = RelocationParams().for_pusher("body")
    pl = _Planner(scene, "gap_box", scene.robot.start, scene.robot.goal, None, (), params, NavContext())
    box = pl.box.pose
    curves = single_mode_curves(pl.search, box, pl.approachable, exact=pl.exact, box=pl.box,
                                clearance=pl.placement_clearance)
    east = [e for e in curves.ends if e[0] > box.x + 0.05]
    assert len(east) == 1, curves.ends
    x, y, yaw = east[0]
    most = JAMB - pl.placement_clearance - BOX_EAST          # 13 cm of travel keeps the clearance
    # ... up to the 2 mm a kept clearance may miss (touch_for), found to a fraction of a millimetre
    assert most - 1e-3 <= x - box.x <= most + touch_for(pl.placement_clearance) + 1e-6
    assert abs(y - box.y) < 1e-9 and abs(yaw) < 1e-9      # a centre push: straight along the face normal
    # no lattice candidate lies on that push: the lattice's nearest point east is 0.25 m away
    assert most < params.candidate_spacing


def test_a_box_that_can_only_be_nudged_is_nudged_and_the_route_passes_beside_it():
    scene = load_scene(SCENE)
    plan = plan_namo(scene, pusher="body")
    sel = plan.selected_hypothesis
    assert sel is not None, plan.table()
    (rel,) = sel.relocations
    moved = rel.target.x - scene.movable_by_id("gap_box").pose.x
    assert 0.08 < moved < 0.14 and abs(rel.target.y - 2.315) < 0.01, rel.target
    after = scene.with_movable_pose("gap_box", rel.target)
    obstacles = shapely.union_all([f.polygon for f in after.fixed] + [m.polygon for m in after.movable])
    assert after.movable_by_id("gap_box").polygon.distance(shapely.union_all([f.polygon for f in after.fixed])) > 0.03
    for pose in sel.route:
        assert footprint_polygon(pose, scene.robot.footprint).intersection(obstacles).area < 1e-9, pose
    # the route goes through the gap the nudge opened, west of the box
    crossing = [p for p in sel.route if abs(p.y - 2.0) < 0.3]
    assert crossing and all(p.x < rel.target.x for p in crossing)
    assert np.isfinite(sel.J_total)


def _jittered(scene, seed: int):
    """The scene with the box and the robot's start moved by up to 0.5 mm and 0.05 deg."""
    rng = random.Random(seed)

    def jitter(p: Pose2) -> Pose2:
        return Pose2(p.x + rng.uniform(-5e-4, 5e-4), p.y + rng.uniform(-5e-4, 5e-4),
                     p.yaw + math.radians(rng.uniform(-0.05, 0.05)))

    movable = tuple(dataclasses.replace(m, pose=jitter(m.pose)) for m in scene.movable)
    return dataclasses.replace(scene, movable=movable, robot=dataclasses.replace(scene.robot,
                                                                                start=jitter(scene.robot.start)))


def test_the_end_of_a_push_and_the_push_to_it_move_with_the_scene_by_a_fraction_of_a_millimetre():
    """Sampled every centimetre from the box, the end (and a partial last step, cut at twentieths of a
    step) jumped by a whole centimetre when the box moved by a tenth of a millimetre: the plan then
    changed under sub-millimetre noise (nudge-7000-set scene nudge-7001: 6 of 20 perturbed plans)."""
    scene = load_scene(SCENE)
    ref = plan_namo(scene, pusher="body").selected_hypothesis.relocations[0]
    for seed in range(6):
        moved = _jittered(scene, seed)
        rel = plan_namo(moved, pusher="body").selected_hypothesis.relocations[0]
        shift = moved.movable_by_id("gap_box").pose.distance_to(scene.movable_by_id("gap_box").pose)
        assert rel.target.distance_to(ref.target) <= shift + 1e-3, (seed, rel.target, ref.target)
