"""One plan for one scene: observations within sensor tolerance of the scene are reconciled with it, so `plan`
and `run` (spawned or connected backend, whose poses come back a fraction of a millimetre off) plan on the
same world; and planning that world again gives the same plan (deterministic tie-breaking)."""

from __future__ import annotations

import math
import random
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))

import gen_scenes as gs  # noqa: E402
from bench_plan_stability import perturbed  # noqa: E402
from mission_helpers import TINY  # noqa: E402

from namo_bt.bt.service import scene_with_world  # noqa: E402
from namo_bt.geometry import Pose2  # noqa: E402
from namo_bt.planning.namo import plan_namo  # noqa: E402
from namo_bt.scene import builtin_scene_names, load_scene, scene_from_dict  # noqa: E402
from namo_bt.world_source import RECONCILE_XY_M, reconcile_with_scene  # noqa: E402

SEEDS = range(20)
GENERATED = [("doorway_tight", 1), ("wide_gap", 2), ("rotated", 3), ("sequence", 4), ("clutter", 5)]


def jitter(pose: Pose2, rng: random.Random, xy: float = 0.0005, yaw_deg: float = 0.05) -> Pose2:
    """``pose`` moved by up to ``xy`` m per axis and ``yaw_deg`` degrees (what a simulator reports back)."""
    return Pose2(pose.x + rng.uniform(-xy, xy), pose.y + rng.uniform(-xy, xy),
                 pose.yaw + math.radians(rng.uniform(-yaw_deg, yaw_deg)))


def observed(scene, seed: int) -> dict:
    rng = random.Random(seed)
    return {"robot": jitter(scene.robot.start, rng), "objects": {m.id: jitter(m.pose, rng) for m in scene.movable}}


def scenes():
    for name in builtin_scene_names():
        yield load_scene(name)
    for family, seed in GENERATED:
        yield scene_from_dict(gs.generate(family, seed))


@pytest.mark.parametrize("scene", list(scenes()), ids=lambda s: s.name)
def test_perturbed_observations_reconcile_to_the_scene(scene):
    for seed in SEEDS:
        world = observed(scene, seed)
        fixed = reconcile_with_scene(scene, world["robot"], world["objects"])
        assert fixed["robot"] == scene.robot.start
        assert fixed["objects"] == {m.id: m.pose for m in scene.movable}
        # the planner then sees exactly the scene
        assert scene_with_world(scene, fixed) == scene


def test_poses_beyond_the_sensor_tolerance_are_kept():
    scene = load_scene(TINY)
    door = scene.movable_by_id("door").pose
    moved = Pose2(door.x + 2 * RECONCILE_XY_M, door.y, door.yaw)
    fixed = reconcile_with_scene(scene, scene.robot.start, {"door": moved})
    assert fixed["objects"]["door"] == moved


def signature(plan) -> tuple:
    """What `plan` and `run` must agree on: the selected hypothesis, its relocations and targets."""
    hyp = plan.selected_hypothesis
    if hyp is None:
        return (None,)
    return (hyp.label, hyp.strategy, tuple(hyp.blockers),
            tuple((r.obstacle, r.target, tuple(r.modes)) for r in hyp.relocations), round(hyp.J_total, 9))


@pytest.mark.parametrize("source", ["tiny", "doorway_tight"])
def test_replanning_a_reconciled_world_gives_the_same_plan(source):
    scene = load_scene(TINY) if source == "tiny" else scene_from_dict(gs.generate(source, 1))
    reference = signature(plan_namo(scene))
    assert reference != (None,)
    for seed in (0, 1):
        world = observed(scene, seed)
        fixed = reconcile_with_scene(scene, world["robot"], world["objects"])
        assert signature(plan_namo(scene_with_world(scene, fixed))) == reference


# --- robust tie-breaking: the scene itself moved by a fraction of a millimetre, no reconciliation ---------

def perturbed_scene(scene, seed: int):
    """``scene`` with every box and the robot's start moved as tools/bench_plan_stability.py moves them."""
    return perturbed(scene, seed)


def choice(plan) -> tuple:
    """The selected hypothesis and its boxes with targets rounded to 1 cm / 1 deg."""
    hyp = plan.selected_hypothesis
    if hyp is None:
        return (None,)
    return (hyp.label, tuple((r.obstacle, round(r.target.x, 2), round(r.target.y, 2),
                              round(math.degrees(r.target.yaw))) for r in hyp.relocations))


@pytest.mark.parametrize("name", ["paper-scene-4", "l-corridor-door-closed"])
def test_a_sub_millimetre_change_of_the_scene_keeps_the_plan(name):
    """paper-scene-4: pushing o2 north or south costs the same (a tie decided by the candidates' lattice
    index, not by 1e-4 of cost noise); l-corridor-door-closed: a robot start 0.2 mm / 0.01 deg off gave
    another reference route (Hybrid A*'s heuristic cells and off-lattice start yaw), hence another corridor
    and another target for the door. Both flipped before on some of these seeds."""
    scene = load_scene(name)
    reference = choice(plan_namo(scene))
    assert reference != (None,)
    for seed in (0, 1, 2):
        assert choice(plan_namo(perturbed_scene(scene, seed))) == reference, seed


def test_routes_do_not_move_with_a_sub_millimetre_start_change():
    from namo_bt.planning.world_nav import NavContext

    scene = load_scene("l-corridor-door-closed")
    empty = scene.without_movables()
    length = NavContext(time_limit=30).plan(empty, scene.robot.start, scene.robot.goal).length
    for seed in range(4):
        start = perturbed_scene(scene, seed).robot.start
        assert NavContext(time_limit=30).plan(empty, start, scene.robot.goal).length == pytest.approx(length, abs=1e-3)


@pytest.mark.parametrize("family,seed", [("clutter", 7001), ("sequence", 7000)])
def test_routes_from_an_off_lattice_start_yaw_do_not_move_with_noise(family, seed):
    """Start yaws of 49 and -29 deg lie between lattice headings: the pre-steps along them root lattices
    whose nodes lie anywhere, some within 0.5 mm of a heuristic cell border. Read per cell, the route
    came out 9.41 or 9.81 m (clutter) and 12.17-13.21 m (sequence) over these seeds."""
    from namo_bt.planning.world_nav import NavContext

    scene = scene_from_dict(gs.generate(family, seed))
    empty = scene.without_movables()
    length = NavContext(time_limit=30).plan(empty, scene.robot.start, scene.robot.goal).length
    for s in range(1, 6):
        start = perturbed_scene(scene, s).robot.start
        assert NavContext(time_limit=30).plan(empty, start, scene.robot.goal).length == pytest.approx(length, abs=1e-2)


def test_near_ties_are_ranked_by_key_not_by_noise():
    from namo_bt.planning.ties import COST_TIE, rank_with_ties

    # two options 1e-4 apart: the smaller key wins whichever is cheaper; a real difference still counts
    assert rank_with_ties(["south", "north"], [3.9057, 3.9051], [0, 1]) == ["south", "north"]
    assert rank_with_ties(["south", "north"], [3.9051, 3.9057], [0, 1]) == ["south", "north"]
    assert rank_with_ties(["a", "b", "c"], [2.0 + 2 * COST_TIE, 1.0, 2.0], [0, 1, 2]) == ["b", "c", "a"]


def test_the_candidate_order_does_not_move_with_the_noise():
    """paper-scene-2, perturbed with seed 4: the two mirror-image targets of o2 (north, south) have lower
    bounds 1e-4 apart. Ordered by the raw float, another candidate came between them, the feasible cap was
    reached before the south one and the plan flipped to the north; ordered at COST_TIE resolution with the
    lattice index second, both are verified and the tie goes the same way as on the exact scene."""
    import bench_plan_stability as bench

    scene = load_scene("paper-scene-2")
    reference = bench.choice(plan_namo(scene))
    assert bench.same(bench.choice(plan_namo(perturbed_scene(scene, 4))), reference), reference


def test_a_box_slides_along_the_wall_it_stands_against_whatever_its_reported_yaw():
    """against_wall scenes: a box 2 mm from a wall, reported 0.05 deg off it. Stretched along its own axis
    the box runs into the wall ten metres on, and the 2 mm it keeps sliding along the wall dropped out of
    the measure (the clearance became that of the next obstacle, 2 cm): every target along the wall became
    unplaceable. The slide is measured along the wall's edge now."""
    from shapely.geometry import box as rect

    from namo_bt.planning.slide_clearance import slide_clearance

    wall = rect(0.0, 5.0, 20.0, 5.4)                     # box top at y = 5.0 - 0.002
    jamb = rect(8.0, 0.0, 8.4, 4.0)                       # 2 cm beside the box's right face
    for yaw_deg in (0.0, 0.05, -0.05):
        pose = Pose2(7.38 - 0.35, 5.0 - 0.002 - 0.35, math.radians(yaw_deg))
        clearance = slide_clearance(pose, (0.7, 0.7), [wall, jamb], (0.0, 0.0, 20.0, 10.0), 0.05)
        assert clearance == pytest.approx(0.002, abs=5e-4), yaw_deg


def test_a_box_in_a_doorway_below_the_wall_line_slides_under_the_wall_beside_it():
    """against_wall-9001: the box stands in a 1.24 m doorway, 2 mm below the wall line and 10 cm from the
    jamb's corner. Only obstacles nearer than the search clearance were stretched past, so the wall beside
    the doorway did not count and the box "had" 10 cm: every target slid under that wall was unplaceable.
    An obstacle the box passes nearer than the search clearance when slid along its line counts too."""
    from shapely.geometry import box as rect

    from namo_bt.planning.slide_clearance import slide_clearance

    left = rect(0.0, 5.0, 4.0, 5.15)
    right = rect(5.24, 5.0, 9.7, 5.15)                  # doorway x 4.0 .. 5.24
    pose = Pose2(4.1 + 0.465, 5.0 - 0.002 - 0.617, 0.0)  # 0.93 x 1.234 box, 10 cm from the left jamb
    clearance = slide_clearance(pose, (0.93, 1.234), [left, right], (0.0, 0.0, 9.7, 12.0), 0.05)
    assert clearance == pytest.approx(0.002, abs=5e-4)
    # a box well below the wall line keeps the search clearance: nothing is near, slid or not
    low = Pose2(pose.x, pose.y - 0.3, 0.0)
    assert slide_clearance(low, (0.93, 1.234), [left, right], (0.0, 0.0, 9.7, 12.0), 0.05) > 0.05


def test_a_box_at_the_edge_of_a_route_corridor_is_outside_it():
    """paper-scene-5: o2's target just north of the hallway touches the route corridor's edge; turned by
    0.01 deg it overlapped it by 1e-5 m^2 and was rejected as still in the corridor. A box is in a corridor
    only when it reaches deeper than a route may graze its margin (2 mm)."""
    from shapely.geometry import box as rect

    from namo_bt.planning.blockers import in_corridor

    corridor = rect(0.0, 4.6, 10.0, 5.4)
    assert not in_corridor(rect(4.65, 5.399, 5.35, 6.1), corridor)                 # 1 mm in
    assert not in_corridor(rect(4.65, 5.4, 5.35, 6.1).buffer(0.0), corridor)      # touching
    assert in_corridor(rect(4.65, 5.39, 5.35, 6.1), corridor)                     # 1 cm in
