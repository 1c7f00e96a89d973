"""The robot's own way back after a push (namo_bt/planning/retrace.py)."""

from __future__ import annotations

from shapely.geometry import box as shapely_box

from namo_bt.contact import ContactMode
from namo_bt.geometry import Pose2
from namo_bt.planning.grid import OccupancyGrid
from namo_bt.planning.navigation import check_density
from namo_bt.planning.retrace import forward_trajectory, way_back
from namo_bt.pushers import LCR, Pusher

SIZE = (0.8, 0.6, 0.5)
FOOTPRINT = (0.9, 0.6)


BODY = Pusher("body")


def _two_segment_push(pusher: Pusher = LCR):
    # the box goes 0.6 m east from its back face, then 0.8 m north from its right face
    poses = [Pose2(5.0 + 0.2 * k, 3.0, 0.0) for k in range(4)] + [Pose2(5.6, 3.0 + 0.2 * k, 0.0) for k in (1, 2, 3, 4)]
    back, right = ContactMode("back", "C"), ContactMode("right", "C")
    segments = [(0, 3, back), (3, 7, right)]
    approach = [Pose2(1.5, 3.0, 0.0), pusher.contact_pose(poses[0], SIZE, back, 0.3)]
    reposition = [pusher.contact_pose(poses[3], SIZE, back, 0.3), Pose2(4.2, 2.0, 0.0),
                  pusher.contact_pose(poses[3], SIZE, right, 0.3)]
    return poses, segments, approach, [reposition], back, right


def test_the_forward_trajectory_is_the_way_the_robot_goes_in_order():
    poses, segments, approach, repositions, back, right = _two_segment_push()
    way = forward_trajectory(poses, segments, LCR.contact_pose, SIZE, 0.3, approach, repositions)
    contacts_a = [LCR.contact_pose(q, SIZE, back) for q in poses[0:4]]
    contacts_b = [LCR.contact_pose(q, SIZE, right) for q in poses[3:8]]
    assert way == approach + contacts_a + repositions[0] + contacts_b + [LCR.contact_pose(poses[-1], SIZE, right, 0.3)]


def test_the_way_back_leaves_out_the_contact_poses_against_the_box_and_keeps_the_margin():
    # the body pusher's front touches the box: its last contact pose is inside the margin of the box
    poses, segments, approach, repositions, _, _ = _two_segment_push(BODY)
    way = forward_trajectory(poses, segments, BODY.contact_pose, SIZE, 0.3, approach, repositions)
    bounds = (0.0, 0.0, 10.0, 6.0)
    after = shapely_box(5.2, 3.5, 6.0, 4.1)              # the box at its final pose (5.6, 3.8)
    grid = OccupancyGrid.from_polygons(bounds, [after])
    back = way_back(way, grid, FOOTPRINT, 0.1)
    assert back is not None
    assert back[0] == way[-1] and back[-1] == way[0]
    assert way[-2] not in back                          # the last contact pose touches the box
    assert check_density(back) and grid.path_free(back, FOOTPRINT, 0.1)
    # the same way with a wall across the approach: no way back
    wall = shapely_box(3.0, 0.0, 3.2, 6.0)
    assert way_back(way, OccupancyGrid.from_polygons(bounds, [after, wall]), FOOTPRINT, 0.1) is None
