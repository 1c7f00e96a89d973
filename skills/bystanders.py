"""Boxes that must stay put while another box is pushed: how near the pushed box comes to them.

The planner keeps a pushed box the push search's box clearance (3 cm) from every box that stays put, along
the whole push path. A push executed a centimetre or more off its plan may still close that gap; once the box
comes nearer than ``PushConfig.bystander_guard`` to a box it started farther from, the push stops (FAILURE)
before it shoves that box, and the tree replans from where everything really is. A box is watched only
against the boxes it starts at least ``guard + TRACKING_SLACK`` from, so a push on its plan has that slack
before it counts as pushed toward one. Nearer ones (two boxes side by side) are not watched: the plan
slides along them, a replan would only plan the same slide (the 100-scene benchmark stopped ten such
pushes with the box on its plan under stricter rules, and one mission then failed).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from namo_bt.geometry import Pose2
from namo_bt.scene import Scene

#: how far (m) a push on its plan may come toward a watched box before the guard: the path follower's
#: tracking error (the planner keeps 3 cm, so a box planned 3 cm clear is watched at the 2 cm guard)
TRACKING_SLACK = 0.01
#: only boxes whose gap could fall below the guard within this distance (m) are measured
REACH = 0.5


def bystander_gaps(scene: Scene, box_id: str, box: Pose2, poses: Mapping[str, Pose2],
                   reach: float = REACH) -> dict[str, float]:
    """Gap (m) between ``box_id`` at ``box`` and every other observed box at most ``reach`` from it."""
    moved = scene.movable_by_id(box_id)
    poly = moved.polygon_at(box)
    r0 = 0.5 * math.hypot(moved.size[0], moved.size[1])
    sizes = {m.id: m for m in scene.movable}
    out: dict[str, float] = {}
    for oid, pose in poses.items():
        other = sizes.get(oid)
        if oid == box_id or other is None:      # a box the scene does not describe has no known extent
            continue
        if math.hypot(pose.x - box.x, pose.y - box.y) - r0 - 0.5 * math.hypot(other.size[0], other.size[1]) > reach:
            continue
        out[oid] = poly.distance(other.polygon_at(pose))
    return out


@dataclass
class BystanderWatch:
    """The gaps to the other boxes when the current relocation's push began, and the check against them."""

    key: object = None
    baseline: dict[str, float] | None = None

    def restart(self, key: object) -> None:
        """A push of another relocation (``key``) begins: its gaps are measured at its first check."""
        if key != self.key:
            self.key, self.baseline = key, None

    def breach(self, scene: Scene, box_id: str, box: Pose2, poses: Mapping[str, Pose2],
               guard: float) -> tuple[str, float] | None:
        """(id, gap) of a box that the pushed box started at least ``guard + TRACKING_SLACK`` from and has
        now come nearer than ``guard`` to; None while every such gap holds."""
        gaps = bystander_gaps(scene, box_id, box, poses)
        if self.baseline is None:
            self.baseline = gaps
            return None
        for oid, gap in gaps.items():
            if gap < guard and self.baseline.get(oid, math.inf) >= guard + TRACKING_SLACK:
                return oid, gap
        return None
