"""Manipulation-feasible relocation (Eq. 6-9): contact-mode admissibility, rejection records with culprits,
verified push paths and the J_man cost."""

from __future__ import annotations

import heapq
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
from shapely.geometry import box as shapely_box

from namo_bt.contact import ContactMode
from namo_bt.geometry import Pose2, footprint_polygon
from namo_bt.planning.navigation import NavResult, check_density
from namo_bt.planning.push_search import PushSearchParams
from namo_bt.planning.relocation import (
    RejectedCandidate,
    Relocation,
    RelocationParams,
    _CandidateQueue,
    _Planner,
    admissible_modes,
    evaluate_target,
    plan_relocation,
    reachable_faces,
)
from namo_bt.planning.ties import COST_TIE
from namo_bt.planning.world_nav import NavContext
from namo_bt.scene import load_scene, scene_from_dict

BOX = [0.8, 0.6, 0.5]


def scene(fixed=(), movable=(), start=(1.0, 3.0, 0), goal=(9.0, 3.0, 0), bounds=(0, 0, 10, 6)):
    return scene_from_dict({
        "name": "t", "bounds": list(bounds),
        "robot": {"footprint": [0.9, 0.6], "start": list(start), "goal": list(goal)},
        "fixed": list(fixed), "movable": list(movable),
    })


def test_box_against_a_wall_cannot_be_pushed_from_the_wall_side():
    # the box's -x face (back) touches the wall at x = 3.0: no robot can stand there
    world = scene(fixed=[{"id": "wall", "center": [2.9, 3.0], "size": [0.2, 6.0]}],
                  movable=[{"id": "o1", "center": [3.4, 3.0], "size": BOX}], start=(6.0, 3.0, 180))
    faces = {m.face for m in admissible_modes(world, "o1")}
    assert "back" not in faces
    assert {"front", "left", "right"} <= faces
    # a target straight away from the wall (+x) needs the back face: rejected, the wall is named
    out = evaluate_target(world, "o1", world.robot.start, Pose2(4.6, 3.0, 0.0), Pose2(9.0, 1.0, 0.0))
    assert isinstance(out, RejectedCandidate)
    assert out.kind in ("push_path_blocked", "approach_blocked")
    assert "wall" in out.culprits


def test_target_whose_approach_space_is_occupied_names_the_culprit():
    # o1 in a 1.2 m corridor; o2 stands right behind its back face, where the robot must stand to push +x
    walls = [{"id": "wall_s", "center": [5.0, 2.2], "size": [10.0, 0.4]},
             {"id": "wall_n", "center": [5.0, 3.8], "size": [10.0, 0.4]}]
    world = scene(fixed=walls, movable=[{"id": "o1", "center": [5.0, 3.0], "size": BOX},
                                        {"id": "o2", "center": [3.9, 3.0], "size": BOX}])
    out = evaluate_target(world, "o1", Pose2(1.0, 3.0, 0.0), Pose2(6.5, 3.0, 0.0), Pose2(9.0, 3.0, 0.0))
    assert isinstance(out, RejectedCandidate)
    assert out.kind in ("approach_blocked", "push_path_blocked")
    assert "o2" in out.culprits


def test_a_face_behind_a_gap_the_robot_passes_only_without_its_margin_is_not_approachable():
    # a 1 m box in a 2 m long passage: 0.7 m free north of it (the 0.6 m wide robot fits bare, not with its
    # 0.1 m margin on each side), 0.3 m south. No route reaches the east face: only the west one is
    # approachable, so a failure says that a pull is what would be needed, not that pushes from the east
    # failed. The robot starts inside its margin, 5 cm from a wall: that rules out nothing.
    walls = [{"id": "wall_n", "center": [5.0, 5.1], "size": [2.0, 1.8]},
             {"id": "wall_s", "center": [5.0, 1.1], "size": [2.0, 2.2]},
             {"id": "post", "center": [1.0, 4.0], "size": [1.0, 0.4]}]
    for start in ((1.0, 3.0, 0.0), (1.0, 3.45, 0.0)):
        world = scene(fixed=walls, movable=[{"id": "o1", "center": [5.0, 3.0], "size": [1.0, 1.0, 0.5]}],
                      start=start)
        pl = _Planner(world, "o1", world.robot.start, world.robot.goal, None, (), RelocationParams(), NavContext())
        assert reachable_faces(pl) == ("west",)
    # without the margin the north gap is a way round, and the east face counts
    world = scene(fixed=walls, movable=[{"id": "o1", "center": [5.0, 3.0], "size": [1.0, 1.0, 0.5]}])
    world = replace(world, planner=replace(world.planner, safety_margin=0.0))
    pl = _Planner(world, "o1", world.robot.start, world.robot.goal, None, (), RelocationParams(), NavContext())
    assert set(reachable_faces(pl)) == {"west", "east"}


def test_occupied_placement_is_rejected_with_the_occupant():
    world = scene(movable=[{"id": "o1", "center": [5.0, 3.0], "size": BOX},
                           {"id": "o2", "center": [5.0, 4.5], "size": BOX}])
    out = evaluate_target(world, "o1", world.robot.start, Pose2(5.0, 4.3, 0.0), world.robot.goal)
    assert isinstance(out, RejectedCandidate) and out.kind == "placement_occupied"
    assert out.culprits == ("o2",)


def test_candidates_cover_the_reachable_space_near_first_with_sound_bounds():
    # a box in a room with a wall: candidates cover the whole room (not a few rings), come in levels of
    # growing geodesic distance, never overlap anything, and their lower bounds never exceed the J_man of a
    # verified relocation to them
    from namo_bt.planning.placements import CandidateGenerator
    from namo_bt.planning.relocation import _Planner

    world = scene(fixed=[{"id": "wall", "center": [7.0, 3.0], "size": [0.2, 4.0]}],
                  movable=[{"id": "o1", "center": [3.0, 3.0], "size": BOX}])
    params = RelocationParams()
    pl = _Planner(world, "o1", world.robot.start, world.robot.goal, None, (), params, NavContext())
    gen = CandidateGenerator(pl.search, pl.box, world.robot.start, pl.approachable, pl.exact, world.bounds,
                             spacing=0.25, yaw_offsets=(0.0, 25.0, -25.0), clearance=0.05, protect=None)
    near, far = gen.level(2.0), gen.level(40.0)
    assert len(near) > 50 and len(far) > 2 * len(near)
    assert near.distances.max() <= 2.0 < far.distances.min()
    assert far.poses[:, 0].max() > 8.5                  # beyond the wall's end, 5+ m away
    assert len({round(float(t), 3) for t in near.poses[:, 2]}) == 3      # several yaws per position
    assert list(near.lower_bounds) == sorted(near.lower_bounds)
    polys = [f.polygon for f in world.fixed]
    for x, y, t in near.poses[::7]:
        fp = pl.box.polygon_at(Pose2(x, y, t))
        assert all(fp.intersection(p).area < 1e-9 for p in polys)
    # straight pushes (single-mode curves) get the smallest bounds for their distance
    straight = Pose2(3.0 + 1.5, 3.0, 0.0)
    for pose, lb in zip(near.poses.tolist(), near.lower_bounds.tolist(), strict=True):
        if Pose2(*pose).distance_to(straight) < 0.01 and abs(pose[2]) < 1e-9:
            out = pl.evaluate(straight)
            assert isinstance(out, Relocation) and lb <= out.J_man + 1e-9
            break
    else:
        raise AssertionError("the straight-push target is a candidate")


def test_relocation_finds_the_cheap_straight_push_beyond_small_rings():
    # the doorway box must go 2.5 m straight on before it leaves the route corridor; near targets that need
    # the robot to walk round the box in the doorway fail. The best-first search over all reachable targets
    # finds the straight push with one evaluation and stops on the bound (no out-and-back pushes).
    world = scene(fixed=[{"id": "wall_s", "center": [5.0, 1.75], "size": [0.2, 3.5]},
                         {"id": "wall_n", "center": [5.0, 6.25], "size": [0.2, 3.5]}],
                  movable=[{"id": "door_box", "center": [5.0, 4.0], "size": [0.6, 0.94, 0.5]}],
                  start=(2.0, 4.0, 0), goal=(8.0, 2.0, 0), bounds=(0, 0, 10, 8))
    from namo_bt.planning.blockers import infer_blockers

    nav = NavContext()
    ref = infer_blockers(world, nav, max_paths=1)[0]
    assert ref.key_blockers == ["door_box"]
    res = plan_relocation(world, "door_box", world.robot.start, world.robot.goal, protect=ref.corridor, nav=nav)
    assert res.ok, [r.kind for r in res.rejected if r.kind not in ("in_route_corridor", "placement_occupied")]
    rel = res.relocation
    assert rel.switches == 0 and abs(rel.target.y - 4.0) < 0.05 and rel.target.x > 6.5
    assert rel.L_o < rel.target.distance_to(rel.start) + 0.1          # no detour of the box
    assert res.candidates_tried <= 3


def test_relocation_out_of_the_route_is_verified_and_costed():
    # o1 blocks a doorway; it must end up outside the route corridor and leave the goal reachable
    walls = [{"id": "wall_s", "center": [5.0, 1.15], "size": [0.2, 2.3]},
             {"id": "wall_n", "center": [5.0, 4.85], "size": [0.2, 2.3]}]
    world = scene(fixed=walls, movable=[{"id": "o1", "center": [5.0, 3.0], "size": BOX}])
    protect = shapely_box(0.5, 2.55, 9.5, 3.45)
    nav = NavContext()
    res = plan_relocation(world, "o1", world.robot.start, world.robot.goal, protect=protect, nav=nav)
    rel = res.relocation
    assert isinstance(rel, Relocation), [r.kind for r in res.rejected][:20]
    assert res.rejected, "near candidates inside the corridor must have been rejected"
    moved = world.movable_by_id("o1").polygon_at(rel.target)
    assert moved.intersection(protect).area < 1e-6
    for f in world.fixed:
        assert moved.intersection(f.polygon).area < 1e-6
    p = world.planner
    assert rel.J_man == p.alpha * rel.L_o + p.beta * rel.switches + p.gamma * rel.L_r
    assert len(rel.modes) == len(rel.push_path) - 1 and all(isinstance(m, ContactMode) for m in rel.modes)
    assert rel.L_r > 0 and rel.approach_path[0] == world.robot.start
    # the robot's contact poses are collision-free with the box at the corresponding pose
    for (_first, _, mode), base in zip(rel.segments, rel.contact_poses, strict=False):
        fp = footprint_polygon(base, world.robot.footprint)
        for f in world.fixed:
            assert fp.intersection(f.polygon).area < 1e-6, (mode, base)
    # Phi_nav: the goal is reachable from the robot pose after the push in the updated world
    after = world.with_movable_pose("o1", rel.target)
    assert nav.plan(after, rel.robot_after, world.robot.goal).ok
    assert [r.J_man for r in res.alternatives] == sorted(r.J_man for r in res.alternatives)


def test_failure_result_lists_rejected_candidates_with_kinds():
    # a box in a dead-end pocket just as wide as itself: nothing can push it anywhere
    walls = [{"id": "pocket_s", "center": [8.6, 2.55], "size": [1.6, 0.3]},
             {"id": "pocket_n", "center": [8.6, 3.45], "size": [1.6, 0.3]},
             {"id": "pocket_e", "center": [9.55, 3.0], "size": [0.3, 1.2]}]
    world = scene(fixed=walls, movable=[{"id": "o1", "center": [9.0, 3.0], "size": BOX}],
                  start=(1.0, 3.0, 0), goal=(3.0, 3.0, 0))
    res = plan_relocation(world, "o1", world.robot.start, world.robot.goal,
                          params=RelocationParams(level_limits=(0.8,)))
    assert res.relocation is None and not res.ok
    assert res.rejected and all(r.kind for r in res.rejected)
    assert {r.kind for r in res.rejected} <= {"out_of_bounds", "placement_occupied", "in_route_corridor",
                                              "push_path_blocked", "approach_blocked", "switch_unreachable",
                                              "no_downstream_path"}


def test_straight_push_reaches_targets_between_whole_steps():
    # 1.2 m corridor: only straight pushes fit. 1.1 m and 1.5 m are not multiples of the 0.2 m push step;
    # a final partial step ends the push on the target (within the goal tolerance)
    walls = [{"id": "wall_s", "center": [5.0, 2.2], "size": [10.0, 0.4]},
             {"id": "wall_n", "center": [5.0, 3.8], "size": [10.0, 0.4]}]
    world = scene(fixed=walls, movable=[{"id": "o1", "center": [4.0, 3.0], "size": BOX}])
    for dist in (1.1, 1.5):
        target = Pose2(4.0 + dist, 3.0, 0.0)
        out = evaluate_target(world, "o1", Pose2(1.0, 3.0, 0.0), target, Pose2(1.5, 3.0, 0.0))
        assert isinstance(out, Relocation), out
        assert out.target.distance_to(target) <= RelocationParams().push.pos_tol
        assert out.switches == 0 and abs(out.L_o - dist) < 0.1


def test_contact_poses_in_a_tight_pocket_are_judged_consistently():
    # 1.0 m pocket: the robot (0.6 m + margins) fits behind the box's back face with 10 cm to spare. The
    # default raster check is conservative (~7-10 cm) and rejects it; with the exact re-check it is admitted.
    # Either way every admitted mode is free against the real polygons, and admissible_modes and the push
    # search use one predicate (the search starts only from admitted modes).
    from namo_bt.contact import ALL_MODES, contact_base_pose
    from namo_bt.planning.box_raster import ObstacleRaster
    from namo_bt.planning.grid import OccupancyGrid
    from namo_bt.planning.push_search import PushSearch

    walls = [{"id": "wall_s", "center": [5.0, 2.3], "size": [10.0, 0.6]},
             {"id": "wall_n", "center": [5.0, 3.7], "size": [10.0, 0.6]}]
    size = (0.8, 0.5, 0.5)
    world = scene(fixed=walls, movable=[{"id": "o1", "center": [5.0, 3.0], "size": list(size)}])
    fp, margin = world.robot.footprint, world.planner.safety_margin
    assert fp[1] + 2 * margin < 1.0
    polys = [f.polygon for f in world.fixed]
    raster = ObstacleRaster(world.bounds, polys, resolution=0.05)
    box_pose = world.movable_by_id("o1").pose
    standoff = RelocationParams().push.standoff
    obstacles = shapely_box(0, 0, 10, 2.6).union(shapely_box(0, 3.4, 10, 6))

    def exact_free(m):
        return all(footprint_polygon(contact_base_pose(box_pose, size, m, d), fp, margin).intersection(
            obstacles).area < 1e-9 for d in (0.0, standoff))

    default = PushSearch(size, raster, fp, margin, 1.0, 1.0, 1.0)
    exact = PushSearch(size, raster, fp, margin, 1.0, 1.0, 1.0, exact=OccupancyGrid.from_polygons(world.bounds, polys))
    modes_default, modes_exact = default.admissible_modes(box_pose), exact.admissible_modes(box_pose)
    assert modes_exact == admissible_modes(world, "o1")     # the planner decides on the real polygons
    assert set(modes_default) <= set(modes_exact)
    assert "back" in {m.face for m in modes_exact} and "front" in {m.face for m in modes_exact}
    assert all(exact_free(m) for m in modes_exact)
    assert any(exact_free(m) for m in ALL_MODES if m not in modes_default)   # the default is conservative
    # the search starts only from admitted modes: a straight push along the pocket
    plan = exact.search(box_pose, Pose2(6.1, 3.0, 0.0))
    assert not hasattr(plan, "reason"), plan
    assert plan.modes[0] in modes_exact and plan.poses[-1].distance_to(Pose2(6.1, 3.0, 0.0)) <= 0.08
    # a target searched again (a banned switch, a tighter tolerance) reuses its geodesic field, which
    # depends on the target's cell only; the field is read-only, so no search can spoil it for the next
    field = exact.geodesic_to(Pose2(6.1, 3.0, 0.0), limit=5.0)
    assert exact.geodesic_to(Pose2(6.1001, 3.0, 0.3), limit=5.0) is field
    assert exact.geodesic_to(Pose2(6.1, 3.0, 0.0), limit=4.0) is not field
    assert not field.flags.writeable
    again = exact.search(box_pose, Pose2(6.1, 3.0, 0.0))
    assert [q.as_tuple() for q in again.poses] == [q.as_tuple() for q in plan.poses]


def test_the_candidate_queue_pops_in_the_order_of_a_heap_of_rounded_bounds_and_lattice_indices():
    # the order the best-first search used to get from heapq on (round(lb / COST_TIE), key, lb, pose) tuples,
    # over levels merged one after another; many bounds tie at COST_TIE resolution
    rng = np.random.default_rng(3)
    queue, heap, popped, want = _CandidateQueue(), [], [], []
    keys = rng.permutation(np.array([(a, b, c) for a in range(3) for b in range(-6, 6) for c in range(-6, 6)]))
    for level in np.array_split(keys, 4):
        bounds = np.round(rng.uniform(0.0, 0.2, len(level)), 3)
        poses = rng.uniform(-5.0, 5.0, (len(level), 3))
        queue.merge(poses, bounds, level)
        for p, lb, k in zip(poses.tolist(), bounds.tolist(), level.tolist(), strict=True):
            heapq.heappush(heap, (round(lb / COST_TIE), tuple(k), lb, tuple(p)))
        for _ in range(len(level) // 2):          # part of each level is popped before the next comes
            lb, key, pose = queue.pop()
            popped.append((lb, key, pose.as_tuple()))
            _, k, b, p = heapq.heappop(heap)
            want.append((b, k, p))
    while not queue.empty:
        lb, key, pose = queue.pop()
        popped.append((lb, key, pose.as_tuple()))
        _, k, b, p = heapq.heappop(heap)
        want.append((b, k, p))
    assert popped == want and not heap


def test_a_search_stopped_by_the_cost_bound_still_reconsiders_the_targets_the_corridor_rejected():
    """The cheap targets (into the niche east of the box) lie in the protected corridor; the targets outside
    it cost more than the caller's bound, so the corridor pass stops on the bound. The bound says nothing
    about the corridor's targets: the pass without the corridor (Phi_nav decides) must still run, and finds
    the cheap push (before, no relocation at all: wide_gap-7000's cheaper hypothesis was pruned so)."""
    scene = load_scene(Path(__file__).parent / "data" / "mission_tiny.yaml")
    start, goal = scene.robot.start, scene.robot.goal
    free = plan_relocation(scene, "door", start, goal)
    assert free.ok
    niche = shapely_box(3.3, 1.0, 6.5, 2.6)
    res = plan_relocation(scene, "door", start, goal, protect=niche, cost_bound=free.relocation.J_man + 0.3)
    assert res.ok and res.corridor_relaxed
    assert res.relocation.J_man == free.relocation.J_man
    assert res.relocation.target.distance_to(free.relocation.target) < 1e-9


def test_targets_outside_the_corridor_that_cannot_beat_the_bound_do_not_end_the_search():
    """Three boxes fill a gap; the reference route through gap_box2's slot runs on north to the goal, so
    its corridor hides the cheap targets (gap_box2 pushed north, J_man 8.26). Outside the corridor the
    only verified targets push the box back south (J_man 19.26), more than the caller's bound of 12.4:
    useless to it. The pass without the corridor must still run and find the push north. Before, a
    verified target of any cost ended the search, and the hypothesis failed at its final route."""
    from namo_bt.planning.blockers import reference_paths
    from namo_bt.planning.world_nav import NavContext

    scene = load_scene(Path(__file__).parent / "data" / "wide_gap_7000.yaml")
    nav = NavContext()
    box = next(m for m in scene.movable if m.id == "gap_box2").pose
    ref = min(reference_paths(scene, nav), key=lambda r: min(p.distance_to(box) for p in r.path))
    res = plan_relocation(scene, "gap_box2", scene.robot.start, scene.robot.goal, protect=ref.corridor, nav=nav,
                          cost_bound=12.4)
    assert res.ok and res.corridor_relaxed
    assert res.relocation.J_man < 12.4
    assert res.relocation.target.y > 6.0                     # north, into the goal's room


def test_a_push_that_stops_near_a_tight_target_is_searched_again_to_end_on_it():
    """goal_covered-16008: the box on the goal must go 1.3 m west, which leaves 6 cm between it and the
    robot's goal footprint. The push search's own tolerance (8 cm, 8 deg) lets the push to that target stop
    7 cm and 4 deg off, with the goal still covered, and every target failed. A push whose end leaves the
    route closed is now searched again with tighter tolerances, and the one ending 4 cm off verifies."""
    scene = load_scene(Path(__file__).parent / "data" / "goal_covered_16008.yaml")
    res = plan_relocation(scene, "goal_box", scene.robot.start, scene.robot.goal)
    assert res.ok, [r.detail for r in res.rejected if r.kind == "no_downstream_path"]
    reloc = res.relocation
    assert reloc.target.x < 1.0 and reloc.downstream_path                 # pushed west, and the way is open
    assert reloc.downstream_path[-1].distance_to(scene.robot.goal) < 1e-6
    from namo_bt.planning.relocation import ON_TARGET_TOLERANCES

    assert ON_TARGET_TOLERANCES[0][0] < PushSearchParams().pos_tol         # tighter than the search's own


def test_a_relocation_asked_again_in_the_same_world_is_answered_from_memory():
    """The dependency expansion asks for the same box in the same world many times (willow_garage_multi_shape:
    dozens of repeats of a search of seconds). The second answer is the first one's, without searching; a
    change of the world, the robot pose or the bound is a new question."""
    world = scene(fixed=[{"id": "wall", "center": [7.0, 3.0], "size": [0.2, 4.0]}],
                  movable=[{"id": "o1", "center": [3.0, 3.0], "size": BOX}])
    nav = NavContext()
    first = plan_relocation(world, "o1", world.robot.start, world.robot.goal, nav=nav)
    queries = nav.queries
    again = plan_relocation(world, "o1", world.robot.start, world.robot.goal, nav=nav)
    assert nav.queries == queries and again.relocation == first.relocation
    again.rejected.append(None)                                   # the caller's copy, not the memo's
    assert None not in plan_relocation(world, "o1", world.robot.start, world.robot.goal, nav=nav).rejected
    moved = world.with_movable_pose("o1", Pose2(3.0, 3.2, 0.0))
    plan_relocation(moved, "o1", world.robot.start, world.robot.goal, nav=nav)
    assert nav.queries > queries


def test_a_push_path_keeps_its_clearance_from_boxes_that_stay_put():
    # o1 pushed 2 m east (+x) past o2, whose near side is GAP from o1's path; a push executed a cm off
    # its plan must not shove o2, so the path keeps the search's 3 cm, or as much as o1 starts with
    def world(gap: float, o2_x: float = 4.5):
        return scene(movable=[{"id": "o1", "center": [3.0, 3.0], "size": BOX},
                              {"id": "o2", "center": [o2_x, 3.0 + 0.3 + gap + 0.3], "size": [0.6, 0.6, 0.5]}],
                     start=(1.5, 3.0, 0))
    target = Pose2(5.0, 3.0, 0.0)
    near = evaluate_target(world(0.02), "o1", Pose2(1.5, 3.0, 0.0), target, Pose2(9.0, 1.0, 0.0))
    assert isinstance(near, RejectedCandidate)
    assert near.culprits == ("o2",)        # the search finds no path that keeps 3 cm from o2
    clear = evaluate_target(world(0.06), "o1", Pose2(1.5, 3.0, 0.0), target, Pose2(9.0, 1.0, 0.0))
    assert isinstance(clear, Relocation), clear
    # side by side from the start, 2 cm apart: the gap it has is the gap it keeps (it may slide along)
    pl = _Planner(world(0.02, o2_x=3.0), "o1", Pose2(1.5, 3.0, 0.0), Pose2(9.0, 1.0, 0.0), None, (),
                  RelocationParams(), NavContext())
    assert pl.bystander_too_near(pl.box.polygon_at(Pose2(3.5, 3.0, 0.0))) is None
    oid, gap, keep = pl.bystander_too_near(pl.box.polygon_at(Pose2(3.5, 3.01, 0.0)))
    assert (oid, round(gap, 3), round(keep, 3)) == ("o2", 0.01, 0.02)


def test_the_search_s_bystander_filter_gives_the_verdicts_of_the_one_box_test():
    # the push search asks the vectorised filter about thousands of poses; it must agree with
    # bystander_too_near, pose by pose, for boxes side by side (kept at their start gap) and apart (3 cm)
    movable = [{"id": "o1", "center": [3.0, 3.0], "size": BOX},
               {"id": "o2", "center": [3.0, 3.62], "size": [0.6, 0.6, 0.5]},
               {"id": "o3", "center": [4.4, 2.3], "size": [0.5, 0.8, 0.5], "yaw": 30.0},
               {"id": "o4", "center": [8.0, 5.0], "size": [0.6, 0.6, 0.5]}]
    pl = _Planner(scene(movable=movable, start=(1.5, 3.0, 0)), "o1", Pose2(1.5, 3.0, 0.0), Pose2(9.0, 1.0, 0.0),
                  None, (), RelocationParams(), NavContext())
    rng = np.random.default_rng(7)
    poses = np.column_stack([rng.uniform(2.0, 5.5, 3000), rng.uniform(1.8, 4.2, 3000), rng.uniform(-3.2, 3.2, 3000)])
    verdicts = np.concatenate([pl._keeps_bystander_clearance(poses[k:k + 7]) for k in range(0, len(poses), 7)])
    single = np.array([pl.bystander_too_near(pl.box.polygon_at(Pose2(*q))) is None for q in poses.tolist()])
    assert 300 < int((~single).sum()) < 2700        # both verdicts are common
    assert np.array_equal(verdicts, single)
    assert pl._keeps_bystander_clearance(np.zeros((0, 3))).shape == (0,)


class _HomeQueriesRunOutOfBudget(NavContext):
    """Real navigation, except that every query back to ``home`` from elsewhere ends as an exhausted search
    budget (what a way back through a cluttered room does)."""

    def __init__(self, home: Pose2):
        super().__init__()
        self.home = home
        self.refused = 0

    def plan(self, world, start, goal, **kwargs):
        if goal == self.home and start != self.home:
            self.refused += 1
            return NavResult("timeout", reason="search budget exhausted after 2500 expansions")
        return super().plan(world, start, goal, **kwargs)


def test_a_box_moved_out_of_the_way_lets_the_robot_back_the_way_it_came_when_the_search_gives_up():
    # an auxiliary relocation: afterwards the robot must return to where it started (next goal = home)
    home = Pose2(1.5, 3.0, 0.0)
    world = scene(movable=[{"id": "o1", "center": [5.0, 3.0], "size": BOX}], start=home.as_tuple())
    nav = _HomeQueriesRunOutOfBudget(home)
    out = evaluate_target(world, "o1", home, Pose2(6.5, 3.0, 0.0), home, nav=nav)
    assert isinstance(out, Relocation), out
    assert nav.refused >= 1
    back = out.downstream_path
    assert back[0] == out.robot_after and back[-1] == home
    assert check_density(back)
    after = world.with_movable_pose("o1", out.target)
    assert NavContext().grid(after).path_free(back, world.robot.footprint, world.planner.safety_margin)
    # a box pushed onto the way the robot came: that way is blocked, and nothing else vouches for a path
    home = Pose2(7.6, 3.0, math.pi)
    world = scene(movable=[{"id": "o1", "center": [5.0, 3.0], "size": BOX}], start=home.as_tuple())
    nav = _HomeQueriesRunOutOfBudget(home)
    out = evaluate_target(world, "o1", home, Pose2(6.4, 3.0, 0.0), home, nav=nav)
    assert isinstance(out, RejectedCandidate) and out.kind == "no_downstream_path", out
    assert nav.refused >= 1


class _ApproachesRunOutOfBudget(NavContext):
    """Real navigation, except that queries from the robot's start (its approaches) run out of budget;
    counts the other queries."""

    def __init__(self, start: Pose2):
        super().__init__()
        self.start = start
        self.others = 0

    def plan(self, world, start, goal, **kwargs):
        if start == self.start:
            return NavResult("timeout", reason="search budget exhausted after 2500 expansions")
        self.others += 1
        return super().plan(world, start, goal, **kwargs)


def test_a_candidate_whose_approach_fails_costs_no_downstream_query():
    # the approach depends on the first contact mode only (its answer is shared by every target pushed
    # from that face), the downstream query is new for each target: the approach is asked first
    home = Pose2(1.5, 3.0, 0.0)
    world = scene(movable=[{"id": "o1", "center": [5.0, 3.0], "size": BOX}], start=home.as_tuple())
    nav = _ApproachesRunOutOfBudget(home)
    for target in (Pose2(6.5, 3.0, 0.0), Pose2(7.0, 3.0, 0.0)):
        out = evaluate_target(world, "o1", home, target, world.robot.goal, nav=nav)
        assert isinstance(out, RejectedCandidate) and out.kind == "approach_blocked", out
    assert nav.others == 0
