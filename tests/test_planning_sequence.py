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
