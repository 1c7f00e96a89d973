"""The push search keeps the collision verdicts of the box poses it expands for its next searches of the same
box: the searches of one relocation start at the same pose and retrace each other. A recalled verdict must
be the one a fresh search makes, so every search answers as if it were the first."""

from __future__ import annotations

import math

import pytest

from namo_bt.geometry import Pose2
from namo_bt.planning.box_raster import ObstacleRaster
from namo_bt.planning.grid import OccupancyGrid
from namo_bt.planning.push_search import PushPlan, PushSearch
from namo_bt.scene import scene_from_dict

SIZE = (0.8, 0.6, 0.5)
BOX_POSE = Pose2(5.0, 3.0, 0.0)
#: targets of one box: straight on through the doorway, beyond it and turned (face switches needed), back
#: into the west room, and into a wall (no push reaches it)
TARGETS = (Pose2(6.3, 3.0, 0.0), Pose2(6.6, 4.2, math.radians(90.0)), Pose2(6.8, 2.0, math.radians(-30.0)),
           Pose2(3.6, 3.0, 0.0), Pose2(5.0, 4.6, 0.0), Pose2(6.6, 4.0, math.radians(45.0)))


def doorway_world(doorway: float):
    """A wall at x = 5 with a doorway round y = 3 that the 0.6 m wide box stands in."""
    side = 3.0 - doorway / 2.0
    walls = [{"id": "wall_s", "center": [5.0, side / 2.0], "size": [0.3, side]},
             {"id": "wall_n", "center": [5.0, 6.0 - side / 2.0], "size": [0.3, side]}]
    return scene_from_dict({
        "name": "doorway", "bounds": [0, 0, 10, 6],
        "robot": {"footprint": [0.9, 0.6], "start": [2.0, 3.0, 0.0], "goal": [8.5, 3.0, 0.0]},
        "fixed": walls, "movable": [{"id": "door_box", "center": [5.0, 3.0], "size": list(SIZE)}]})


def make_search(exact: bool) -> PushSearch:
    """The exact re-check plans the box through a 1.0 m doorway (20 cm a side); the conservative raster
    alone needs a 1.6 m one."""
    world = doorway_world(1.0 if exact else 1.6)
    polys = [f.polygon for f in world.fixed]
    raster = ObstacleRaster(world.bounds, polys, resolution=0.05)
    grid = OccupancyGrid.from_polygons(world.bounds, polys, resolution=0.05) if exact else None
    return PushSearch(SIZE, raster, world.robot.footprint, world.planner.safety_margin, 1.0, 1.0, 1.0,
                      exact=grid)


def outcome(result) -> tuple:
    if isinstance(result, PushPlan):
        return ("plan", [q.as_tuple() for q in result.poses], [m for m in result.modes], result.cost,
                result.expansions)
    return ("failure", result.reason, result.expansions)


@pytest.mark.parametrize("exact", [True, False], ids=["exact re-check", "raster only"])
def test_searches_sharing_their_verdicts_answer_as_fresh_searches_do(exact):
    shared = make_search(exact)
    robot = Pose2(2.0, 3.0, 0.0)
    fresh_expansions = 0
    kinds = set()
    for target in TARGETS:
        fresh = make_search(exact).search(BOX_POSE, target, robot)
        again = shared.search(BOX_POSE, target, robot)
        assert outcome(again) == outcome(fresh), target
        fresh_expansions += fresh.expansions
        kinds.add(outcome(fresh)[0])
    assert kinds == {"plan", "failure"}           # both kinds of answer were compared
    plans = [r for r in (shared.search(BOX_POSE, t, robot) for t in TARGETS) if isinstance(r, PushPlan)]
    assert any(p.switches for p in plans)         # ... and a plan that changes faces (the switch verdicts)
    # the later searches recalled verdicts: fewer poses were tested than the searches expanded
    assert 0 < len(shared._expanded) < fresh_expansions


def test_a_recalled_pose_gets_the_exact_verdicts_its_new_search_needs():
    # the first search of a pose re-checks exactly only the robot poses it needs (the modes whose box
    # step is free, the switching ones); a later search from another mode needs others, and gets them
    search = make_search(exact=True)
    q = BOX_POSE.as_tuple()
    first = search.search(BOX_POSE, TARGETS[0], Pose2(2.0, 3.0, 0.0))
    assert isinstance(first, PushPlan)
    rec = search._expanded[q]
    unknown_before = int((~rec.robot_known).sum())
    for target in TARGETS[1:]:
        search.search(BOX_POSE, target, Pose2(2.0, 3.0, 0.0))
    fresh = make_search(exact=True)
    n = len(fresh.table.modes)
    from namo_bt.planning.push_search import compose_many
    allp = compose_many(q, fresh.table.expansion_local)
    truth = fresh.robot_free(allp[n:])
    known = rec.robot_known
    assert (rec.robot_free[known] == truth[known]).all()       # every verdict made is the true one
    assert unknown_before >= int((~known).sum())
