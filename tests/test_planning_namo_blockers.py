"""Reference paths, corridors, initial blockers (Eq. 4) and key blockers (Eq. 5)."""

from __future__ import annotations

from namo_bt.geometry import Pose2, footprint_polygon
from namo_bt.planning.blockers import (
    infer_blockers,
    initial_blockers,
    key_blockers,
    reference_paths,
    sweep_corridor,
)
from namo_bt.planning.world_nav import NavContext
from namo_bt.scene import load_scene, scene_from_dict


def open_room(movable: list[dict]):
    """An empty 10 x 6 m room; the robot drives along y = 3 from x = 1 to x = 9."""
    return scene_from_dict({
        "name": "room", "bounds": [0, 0, 10, 6],
        "robot": {"footprint": [0.9, 0.6], "start": [1.0, 3.0, 0], "goal": [9.0, 3.0, 0]},
        "movable": movable,
    })


def test_corridor_contains_every_footprint_with_margin():
    path = [Pose2(1.0 + 0.2 * k, 3.0 + 0.05 * k, 0.05 * k) for k in range(20)]
    corridor = sweep_corridor(path, (0.9, 0.6), 0.1)
    for p in path:
        assert corridor.buffer(1e-6).contains(footprint_polygon(p, (0.9, 0.6), 0.1))
    assert not corridor.contains(footprint_polygon(Pose2(1.0, 4.5, 0.0), (0.9, 0.6)))


def test_initial_blockers_are_the_boxes_meeting_the_corridor_in_path_order():
    scene = open_room([
        {"id": "far", "center": [7.0, 3.1], "size": [0.8, 0.6, 0.5]},
        {"id": "near", "center": [4.0, 2.9], "size": [0.8, 0.6, 0.5]},
        {"id": "aside", "center": [5.5, 5.0], "size": [0.8, 0.6, 0.5]},
    ])
    path = [Pose2(1.0 + 0.25 * k, 3.0, 0.0) for k in range(33)]
    corridor = sweep_corridor(path, scene.robot.footprint, scene.planner.safety_margin)
    assert initial_blockers(scene, corridor, path) == ["near", "far"]


def test_key_blockers_exclude_boxes_the_route_can_pass():
    # "wall" fills the room's width except a gap that the box "plug" closes; "graze" only touches the
    # corridor's edge in the open part of the room, so restoring it alone leaves the route feasible.
    scene = scene_from_dict({
        "name": "gap", "bounds": [0, 0, 10, 6],
        "robot": {"footprint": [0.9, 0.6], "start": [1.0, 3.0, 0], "goal": [9.0, 3.0, 0]},
        "fixed": [{"id": "wall_s", "center": [5.0, 1.2], "size": [0.2, 2.4]},
                  {"id": "wall_n", "center": [5.0, 4.8], "size": [0.2, 2.4]}],
        "movable": [{"id": "plug", "center": [5.0, 3.0], "size": [0.8, 0.6, 0.5]},
                    {"id": "graze", "center": [2.8, 3.65], "size": [0.8, 0.6, 0.5]}],
    })
    nav = NavContext()
    refs = reference_paths(scene, nav)
    ref = refs[0]
    ref.initial_blockers = initial_blockers(scene, ref.corridor, ref.path)
    assert set(ref.initial_blockers) == {"plug", "graze"}
    assert key_blockers(scene, ref, nav) == ["plug"]


def test_reference_paths_are_distinct_routes():
    # with all movables removed, scene 2 has a short corridor route and a long upper route
    scene = load_scene("paper-scene-2")
    refs = infer_blockers(scene, NavContext())
    assert len(refs) >= 2
    assert refs[0].length < refs[1].length
    assert refs[0].key_blockers == ["o2"] and refs[1].key_blockers == ["o1"]
    assert max(p.y for p in refs[0].path) < 3.0 < max(p.y for p in refs[1].path)


def test_no_reference_path_when_fixed_walls_close_the_map():
    scene = scene_from_dict({
        "name": "closed", "bounds": [0, 0, 8, 4],
        "robot": {"footprint": [0.9, 0.6], "start": [1.0, 2.0, 0], "goal": [7.0, 2.0, 0]},
        "fixed": [{"id": "wall", "center": [4.0, 2.0], "size": [0.2, 4.0]}],
    })
    assert reference_paths(scene, NavContext()) == []


def test_a_kept_movable_stays_an_obstacle_of_the_reference_path():
    scene = open_room([{"id": "u", "center": [5.0, 3.0], "size": [0.8, 0.8, 0.5]}])
    box = scene.movable_by_id("u").polygon
    through = reference_paths(scene, NavContext(), max_paths=1)[0]
    around = reference_paths(scene, NavContext(), max_paths=1, keep=["u"])[0]
    assert through.corridor.intersects(box)
    assert not any(footprint_polygon(p, scene.robot.footprint).intersects(box) for p in around.path)
    assert around.length > through.length
