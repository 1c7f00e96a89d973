"""The physics knobs of ``PhysicsSettings`` reach PyBullet: contact ERP stops pushed boxes sinking into the floor
(and jamming at a friction tile's rim), rigid-body boxes and fewer iterations stay deterministic and faithful."""

from __future__ import annotations

import statistics
from dataclasses import replace

import pybullet as p
import pytest
from namo_bt.sim import demo_scenes
from namo_bt.sim.physics import PHYSICS_PRESETS, physics_preset, preset_name
from namo_bt.sim.world import PhysicsSettings, SimWorld

from namo_bt.scene import scene_from_dict

CANDIDATE = PhysicsSettings(solver_iterations=10, non_contact_iterations=3, contact_erp=0.4,
                            maximal_coordinate_boxes=True)


def _push_cluster(physics: PhysicsSettings, periods: int = 800) -> tuple[float, float, dict[str, tuple]]:
    """Drive the four-box cluster straight over the friction tile: robot x, median box sink (m), box poses."""
    world = SimWorld(scene_from_dict(demo_scenes.four_box_cluster()), physics=physics)
    try:
        world.set_tracks(0.3, 0.3)
        sink = []
        for k in range(periods):
            world.step(round(0.02 / physics.dt))
            if 50 < k < 450:                      # pushed on flat floor, before the tile
                sink += [0.2 - p.getBasePositionAndOrientation(b, physicsClientId=world.cid)[0][2]
                         for b in world.box_ids.values()]
        poses = {o: p.getBasePositionAndOrientation(b, physicsClientId=world.cid) for o, b in world.box_ids.items()}
        return world.base_pose_tuple()[0], statistics.median(sink), poses
    finally:
        world.close()


def test_contact_erp_keeps_pushed_boxes_on_the_floor_and_over_the_tile_rim():
    x, sink, _ = _push_cluster(CANDIDATE)
    assert sink < 0.0015                         # PyBullet's default ERP: ~5 mm at dt 10 ms
    assert x == pytest.approx(2.0 + 0.3 * 16, abs=0.05)   # the cluster slid on at the commanded speed


def test_default_settings_sink_more_than_a_raised_contact_erp():
    _, sink_default, _ = _push_cluster(PhysicsSettings(), periods=300)
    _, sink_erp, _ = _push_cluster(replace(PhysicsSettings(), contact_erp=0.4), periods=300)
    assert sink_erp < sink_default / 3


def test_non_default_settings_are_deterministic():
    assert _push_cluster(CANDIDATE, periods=200) == _push_cluster(CANDIDATE, periods=200)


def test_non_contact_passes_let_the_arm_reach_its_targets_with_fewer_iterations():
    target = (0.4, 1.0, -1.1, 0.2, 0.3, -0.2)

    def arm_error(physics: PhysicsSettings) -> float:
        world = SimWorld(scene_from_dict(demo_scenes.open_floor()), physics=physics)
        try:
            world.set_arm_target(target)
            world.step(200)
            return max(abs(q - t) for q, t in zip(world.arm_positions(), target, strict=True))
        finally:
            world.close()

    assert arm_error(replace(CANDIDATE, non_contact_iterations=1)) > 0.01
    assert arm_error(CANDIDATE) < 0.002


def test_faithful_preset_keeps_pushed_boxes_on_the_floor_and_over_the_tile_rim():
    x, sink, _ = _push_cluster(PHYSICS_PRESETS["faithful"])
    assert sink < 0.0015
    assert x == pytest.approx(2.0 + 0.3 * 16, abs=0.05)
    x_default, sink_default, _ = _push_cluster(PHYSICS_PRESETS["default"])
    assert sink_default > 3 * sink and x_default < x - 0.5     # the defaults sink and jam at the rim


def test_physics_presets_by_name():
    assert physics_preset("default") == PhysicsSettings()
    assert preset_name(physics_preset("faithful")) == "faithful"
    assert preset_name(replace(PhysicsSettings(), dt=0.005)) == "custom"
    with pytest.raises(ValueError, match="default, faithful"):
        physics_preset("fast")
