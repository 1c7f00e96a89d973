"""Off-centre pushes that a wall beside the box holds slide it along the wall (namo_bt.planning.wall_slide).

against_wall-21000: a 0.87 m box pressed against a wall that runs from the map's edge to a doorway. The
robot cannot turn on the box's centre line (0.43 m from the wall, turning needs 0.64 m), so no centre push is
reachable; pushed at the anchor away from the wall the box would turn, but the wall holds it, and it slides.
"""

from __future__ import annotations

import math

import numpy as np
from shapely.geometry import box as rect

from namo_bt.contact import ContactMode
from namo_bt.geometry import Pose2
from namo_bt.planning.box_raster import ObstacleRaster
from namo_bt.planning.grid import OccupancyGrid
from namo_bt.planning.namo import plan_namo
from namo_bt.planning.push_search import PushPlan, PushSearch, PushSearchParams
from namo_bt.planning.wall_slide import WallHold
from namo_bt.scene import scene_from_dict

SIZE = (0.8688, 0.8421, 0.7479)
#: the wall below the doorway (x 5.28-5.49, up to y 2.815) and the one above it (from y 3.952)
WALLS = [{"id": "wall_0", "center": [5.3854, 6.0876], "size": [0.206, 4.2719], "yaw": 0.0},
         {"id": "wall_1", "center": [5.3854, 1.4074], "size": [0.206, 2.8149], "yaw": 0.0}]


def scene():
    return scene_from_dict({
        "name": "against_wall-21000", "bounds": [0.0, 0.0, 11.4177, 8.2236],
        "robot": {"footprint": [0.9, 0.6], "start": [9.1315, 5.5595, -9.8544], "goal": [3.9156, 7.399, -126.1528]},
        "fixed": WALLS,
        "movable": [{"id": "wall_box", "center": [5.9248, 3.1767], "size": list(SIZE), "yaw": 0.0,
                     "mass": 9.2, "friction": 0.465}]})


def search_with_walls(world, hold: bool) -> PushSearch:
    polys = [f.polygon for f in world.fixed]
    raster = ObstacleRaster(world.bounds, polys, resolution=0.05)
    grid = OccupancyGrid.from_polygons(world.bounds, polys, resolution=0.05)
    search = PushSearch(SIZE, raster, world.robot.footprint, 0.03, 1.0, 1.0, 1.0,
                        PushSearchParams(exact_box_clearance=0.001), exact=grid)
    if hold:
        search.wall_hold = WallHold(polys, world.bounds)
    return search


def test_the_wall_holds_the_turn_toward_it_only_where_there_is_wall():
    world = scene()
    search = search_with_walls(world, hold=True)
    modes = search.table.modes
    box = world.movable_by_id("wall_box").pose
    held = dict(zip(modes, search.wall_hold.held(box.as_tuple(), search.slides).tolist(), strict=True))
    # pushed south from the north face at the anchor away from the wall (its left, looking south): the front
    # swings west, into the wall below the doorway, which holds it
    assert held[ContactMode("left", "L")]
    # pushed north at the anchor away from the wall: the front swings west over the doorway: not held
    assert not held[ContactMode("right", "R")]
    # centre pushes do not turn the box; anchors whose front swings away from the wall are not held
    assert not any(held[m] for m in modes if m.anchor == "C")
    assert not held[ContactMode("left", "R")]


def test_a_held_push_slides_the_box_along_the_wall_and_an_unheld_one_cannot_push_it():
    world = scene()
    box = world.movable_by_id("wall_box").pose
    target = Pose2(box.x, box.y - 0.75, 0.0)
    robot = world.robot.start
    plain = search_with_walls(world, hold=False).search(box, target, robot)
    assert not isinstance(plain, PushPlan) or all(m.anchor == "C" for m in plain.modes)
    slid = search_with_walls(world, hold=True).search(box, target, robot)
    assert isinstance(slid, PushPlan), slid
    assert {m.anchor for m in slid.modes} <= {"L", "R"}          # off-centre: the centre line is out of reach
    # a pure translation along the wall: x and heading kept, the box ends on the target
    assert max(abs(q.x - box.x) for q in slid.poses) < 1e-9
    assert max(abs(q.yaw) for q in slid.poses) < 1e-9
    assert slid.poses[-1].distance_to(target) <= PushSearchParams().pos_tol
    # every pose of it stays clear of the walls
    walls = rect(5.2824, 0.0, 5.4884, 2.8149).union(rect(5.2824, 3.9517, 5.4884, 8.2236))
    for q in slid.poses:
        poly = world.movable_by_id("wall_box").polygon_at(q)
        assert poly.intersection(walls).area < 1e-9


def test_against_wall_21000_plans_a_slide_along_the_wall_below_the_doorway():
    world = scene()
    plan = plan_namo(world)
    sel = plan.selected_hypothesis
    assert sel is not None, plan.table()
    (rel,) = sel.relocations
    assert rel.obstacle == "wall_box" and rel.target.y < 2.815 - SIZE[1] / 2 + 0.3     # slid south, off the doorway
    assert abs(rel.target.x - 5.9248) < 1e-6 and abs(math.degrees(rel.target.yaw)) < 1e-6
    assert np.all([m.anchor != "C" for m in rel.modes])
