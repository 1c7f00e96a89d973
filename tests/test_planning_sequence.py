"""The relocation sequencer's last step: the robot route through the world the pushes leave."""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))

import gen_scenes as gs  # noqa: E402

from namo_bt.geometry import Pose2  # noqa: E402
from namo_bt.planning.blockers import reference_paths  # noqa: E402
from namo_bt.planning.navigation import NavResult  # noqa: E402
from namo_bt.planning.relocation import RelocationParams  # noqa: E402
from namo_bt.planning.sequence import BlockerSequencer, RelocationSequence  # noqa: E402
from namo_bt.planning.world_nav import NavContext  # noqa: E402
from namo_bt.scene import scene_from_dict  # noqa: E402


@dataclass
class LongQueriesRunOutOfBudget(NavContext):
    """Real navigation, except that the one long query start -> goal ends as an exhausted search budget
    (what a long route through a gap just opened does on the fine lattice)."""

    refused: int = 0

    def plan(self, world, start: Pose2, goal: Pose2, **kwargs) -> NavResult:
        if start == world.robot.start and goal == world.robot.goal and len(world.movable) and kwargs == {}:
            self.refused += 1
            return NavResult("timeout", reason="search budget exhausted after 2500 expansions")
        return super().plan(world, start, goal, **kwargs)


def test_route_after_relocations_goes_through_the_pose_after_the_push_when_the_long_query_fails():
    scene = scene_from_dict(gs.generate("doorway_tight", 3), source="doorway_tight-3")
    nav = LongQueriesRunOutOfBudget(time_limit=30.0)
    ref = reference_paths(scene.without_movables([m.id for m in scene.movable]), nav, max_paths=1)[0]
    blocker = scene.movable[0].id
    out = BlockerSequencer(scene, [blocker], nav, RelocationParams(), reference=ref).run()
    assert isinstance(out, RelocationSequence), str(out)
    assert nav.refused >= 1
    last = out.relocations[-1]
    assert out.route[0] == scene.robot.start and out.route[-1] == scene.robot.goal
    assert last.robot_after in out.route                    # the route passes where the push left the robot
    grid = nav.grid(out.world)
    assert grid.path_free(out.route[1:-1], scene.robot.footprint, 0.0)


def test_a_blocker_that_cannot_be_pushed_says_which_faces_the_robot_reaches_and_what_the_pushes_did():
    import math

    from namo_bt.planning.relocation import RejectedCandidate, RelocationResult, face_compass
    from namo_bt.planning.sequence import _why_no_push

    assert [face_compass(f, 0.0) for f in ("front", "back", "left", "right")] == ["east", "west", "north", "south"]
    assert face_compass("front", math.pi / 2) == "north" and face_compass("front", math.radians(45)) == "north-east"
    t = Pose2(0.0, 0.0, 0.0)
    res = RelocationResult(None, [RejectedCandidate(t, "placement_occupied"), RejectedCandidate(t, "no_downstream_path"),
                                  RejectedCandidate(t, "no_downstream_path")], candidates_tried=2,
                           reachable_faces=("west",))
    assert _why_no_push(res) == ": the robot reaches only its west face; 2 pushes tried (no_downstream_path 2)"
    assert _why_no_push(RelocationResult(None)) == ": the robot reaches none of its faces"


@dataclass
class QueriesFromTheStartRunOutOfBudget(NavContext):
    """Real navigation, except that every plain query from the robot's start (the final route and its
    fallbacks; the relocations' own queries pass a time limit) ends as an exhausted search budget, and so
    do the queries in ``refused_pairs``."""

    refused: int = 0
    refuse_all_from_start: bool = True
    refused_pairs: tuple = ()

    def plan(self, world, start: Pose2, goal: Pose2, **kwargs) -> NavResult:
        plain = kwargs == {} and len(world.movable)
        if plain and ((self.refuse_all_from_start and start == world.robot.start) or (start, goal) in self.refused_pairs):
            self.refused += 1
            return NavResult("timeout", reason="search budget exhausted after 2500 expansions")
        return super().plan(world, start, goal, **kwargs)


def _sequence_scene(seed: int = 0):
    scene = scene_from_dict(gs.generate("sequence", seed), source=f"sequence-{seed}")
    ref = reference_paths(scene.without_movables([m.id for m in scene.movable]), NavContext(), max_paths=1)[0]
    return scene, ref, [m.id for m in scene.movable]


def test_route_after_relocations_goes_through_the_pose_after_every_push_when_the_shorter_ways_fail_too():
    scene, ref, blockers = _sequence_scene()
    first = BlockerSequencer(scene, blockers, NavContext(), RelocationParams(), reference=ref).run()
    assert isinstance(first, RelocationSequence) and len(first.relocations) == 2
    start, last = scene.robot.start, first.relocations[-1].robot_after
    # the direct query and the one leg start -> pose after the last push both run out of budget
    nav = QueriesFromTheStartRunOutOfBudget(refuse_all_from_start=False,
                                            refused_pairs=((start, scene.robot.goal), (start, last)))
    out = BlockerSequencer(scene, blockers, nav, RelocationParams(), reference=ref).run()
    assert isinstance(out, RelocationSequence), str(out)
    assert nav.refused == 2
    assert [r.target for r in out.relocations] == [r.target for r in first.relocations]
    assert out.route[0] == start and out.route[-1] == scene.robot.goal
    for r in out.relocations:                            # the way the robot went, push after push
        assert r.robot_after in out.route
    assert nav.grid(out.world).path_free(out.route, scene.robot.footprint, scene.planner.safety_margin)


def test_a_sequence_whose_final_route_keeps_failing_stops_after_its_backtrack_budget():
    scene, ref, blockers = _sequence_scene(3)
    # every final route fails: each choice of alternatives ends the same way (2 blockers, 2 options each)
    unbounded = QueriesFromTheStartRunOutOfBudget()
    seq = BlockerSequencer(scene, blockers, unbounded, RelocationParams(), reference=ref, max_backtracks=100)
    out = seq.run()
    assert not isinstance(out, RelocationSequence)
    assert seq.backtracks >= 2 and "gave up" not in str(out)
    tried = unbounded.refused
    bounded = QueriesFromTheStartRunOutOfBudget()
    seq = BlockerSequencer(scene, blockers, bounded, RelocationParams(), reference=ref, max_backtracks=1)
    out = seq.run()
    assert not isinstance(out, RelocationSequence)
    assert seq.backtracks == 1 and bounded.refused < tried
    assert str(out).startswith("no route after relocations (timeout)")
    assert str(out).endswith("gave up after 1 backtracks over alternative relocations")
