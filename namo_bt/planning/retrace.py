"""The robot's own way back after a push: a witness for Phi_nav when the next goal is where it came from.

A relocation whose robot must afterwards return to where it started (an auxiliary box moved out of the
way, after which the robot goes back to the blocker) is checked like any other, by a navigation query from
the pose after the push. In a cluttered room that query can exhaust its search budget although a way back
plainly exists: the one the robot just came by. Its approach and repositioning paths and its contact poses
along the push were all collision-free with the box where it was; with the box moved on they stay free,
except where they now meet the box at its target (the last contact poses, just behind it, or an approach
that ran where the box was pushed to). So the way back is that trajectory reversed, checked against the
world after the push with the full safety margin: if it is free it is a path, and the query's failure was
the search's, not the world's.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from namo_bt.contact import ContactMode
from namo_bt.geometry import Pose2
from namo_bt.planning.box_raster import densify
from namo_bt.planning.grid import OccupancyGrid
from namo_bt.planning.navigation import MAX_PATH_ROT, MAX_PATH_STEP

ContactPose = Callable[..., Pose2]


def forward_trajectory(push_poses: Sequence[Pose2], segments: Sequence[tuple[int, int, ContactMode]],
                       contact_pose: ContactPose, size: tuple[float, ...], standoff: float,
                       approach: Sequence[Pose2], repositions: Sequence[Sequence[Pose2]]) -> list[Pose2]:
    """The robot's poses from its start to its stand-off after the push, in order: the approach path, then
    per segment (start index, end index, mode) its contact poses, and between two segments the stand-off,
    the repositioning path and the next mode's stand-off; last the stand-off behind the final box pose."""
    out = list(approach)
    for k, (start, end, mode) in enumerate(segments):
        out += [contact_pose(q, size, mode) for q in push_poses[start:end + 1]]
        if k + 1 < len(segments):
            out += list(repositions[k])
    last = segments[-1][2]
    out.append(contact_pose(push_poses[-1], size, last, standoff))
    return out


def way_back(trajectory: Sequence[Pose2], grid: OccupancyGrid, footprint: tuple[float, float],
             margin: float) -> list[Pose2] | None:
    """``trajectory`` reversed, from its last pose (the stand-off after the push) to its first, when it is
    free on ``grid`` (the world after the push) with ``margin``; None when it is not. The contact poses
    right behind the stand-off, where the robot stood against the box's last poses, are left out when they
    touch the box at its target (the robot backs straight away from it instead). The path is densified to
    the navigation paths' contract (steps of at most MAX_PATH_STEP and MAX_PATH_ROT)."""
    back = list(trajectory)[::-1]
    if len(back) < 2 or not grid.footprint_free(back[0], footprint, margin):
        return None
    keep = 1
    while keep < len(back) - 1 and not grid.footprint_free(back[keep], footprint, margin):
        keep += 1
    path = densify([back[0]] + back[keep:], MAX_PATH_STEP, MAX_PATH_ROT)
    return path if grid.path_free(path, footprint, margin) else None
