"""Gentle motions are driven as biarcs (namo_bt.planning.biarc), and that curve is the one checked.

against_wall-23001 (``tests/data/against_wall_23001.yaml``, as the generator drew it): the box pressed
against the wall is pushed north from its south face, whose pre-contact pose stands 0.43 m from the wall,
where the 0.9 x 0.6 robot cannot turn. Hybrid A* runs out of budget and the OMPL fallback answers. Its last
motion ran 0.76 m along a line at 70 degrees while the heading was interpolated from 76 to 90 degrees: a
sideways slide no tracked base can drive. The base drove its own curve, arrived facing the wall, and could
not turn there; the approach timed out after 120 s, on every replan, in both physics presets.
"""

from __future__ import annotations

import math
import random
from pathlib import Path

from namo_bt.skills.push_config import PushConfig

from namo_bt.geometry import Pose2, wrap_angle
from namo_bt.planning.biarc import biarc_poses
from namo_bt.planning.grid import OccupancyGrid
from namo_bt.planning.navigation import plan_path
from namo_bt.scene import load_scene

SCENE = Path(__file__).resolve().parent / "data" / "against_wall_23001.yaml"
#: the pre-contact pose of the box's south face (centre anchor), facing north
PRECONTACT = Pose2(3.5529, 1.7472, math.pi / 2)


def tracked(a: Pose2, b: Pose2, tol: float = math.radians(1.0)) -> bool:
    """Whether a tracked base drives a -> b: a turn on the spot, or a move whose chord bisects the two
    headings (a circular arc, a straight line among them), forwards or backwards."""
    if math.hypot(b.x - a.x, b.y - a.y) < 1e-6:
        return True
    chord = math.atan2(b.y - a.y, b.x - a.x)
    mid = a.yaw + wrap_angle(b.yaw - a.yaw) / 2.0
    return min(abs(wrap_angle(chord - mid)), abs(wrap_angle(chord - mid - math.pi))) < tol


def test_a_biarc_ends_on_both_poses_and_every_step_is_an_arc_along_the_heading():
    rng = random.Random(3)
    for _ in range(300):
        a = Pose2(rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-math.pi, math.pi))
        back = rng.random() < 0.3
        ahead = a.yaw + rng.uniform(-0.35, 0.35) + (math.pi if back else 0.0)
        length = rng.uniform(0.1, 2.0)
        b = Pose2(a.x + length * math.cos(ahead), a.y + length * math.sin(ahead), a.yaw + rng.uniform(-0.6, 0.6))
        poses = biarc_poses(a, b, 0.05, backward=back)
        assert poses is not None and poses[-1] == b
        for p, q in zip([a, *poses[:-1]], poses, strict=True):
            assert tracked(p, q, 1e-6), (a, b, p, q)
            assert math.hypot(q.x - p.x, q.y - p.y) <= 0.05 + 1e-9
            travel = math.atan2(q.y - p.y, q.x - p.x)
            assert (math.cos(travel - p.yaw) < 0.0) == back        # forwards, or backwards throughout


def test_the_approach_beside_the_wall_is_a_path_a_tracked_base_drives():
    """Planned as the Approach skill plans it: its margin, then its fallback margin (PushConfig)."""
    scene = load_scene(SCENE)
    grid = OccupancyGrid.from_scene(scene)
    cfg = PushConfig()
    for margin in (cfg.nav_margin, cfg.nav_margin_fallback):
        res = plan_path(grid, scene.robot.start, PRECONTACT, scene.robot.footprint, margin)
        if res.ok:
            break
    assert res.ok, res.reason
    bad = [(p, q) for p, q in zip(res.path[:-1], res.path[1:], strict=True) if not tracked(p, q)]
    assert not bad, bad[:3]
    assert grid.path_free(res.path, scene.robot.footprint, margin)
