"""One robot geometry, from the scene (issue 16, cause 3): the scene's ``robot.footprint`` sets the planning
footprint, the pushers' contact poses, the body pusher's front, the controllers and the simulator's base;
a robot too small for the Z1 arm is told so and pushes with its base front."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from namo_bt.cli.main import main
from namo_bt.contact import ALL_MODES, ContactMode, anchor_world, contact_base_pose, push_heading
from namo_bt.geometry import Pose2, footprint_polygon
from namo_bt.planning.relocation import RelocationParams, plan_relocation
from namo_bt.pushers import Pusher, PusherUnavailable, body_contact_pose, pusher_capability
from namo_bt.robot_model import ARM_FOLD_BEHIND_MOUNT, ARM_STOW, ROBOT, robot_geometry_for
from namo_bt.scene import load_scene, scene_from_dict

#: namosim's minimal_stilman_2005 (../shared/namosim, converted by svg_to_scene.py), trimmed: two rooms of a
#: 1.52 x 1.47 m world joined by a door, a 0.15 m box in the upper room, a 0.10 m square robot.
STILMAN = """
name: minimal_stilman_2005
bounds: [0.0, 0.0, 1.5186, 1.4725]
robot:
  footprint: [0.1033, 0.1033]
  start: [0.1675, 1.1919, 0.0]
  goal: [1.2758, 0.2091, 0.0]
fixed:
- id: wall_top
  center: [0.7593, 1.4446]
  size: [1.5186, 0.0559]
- id: wall_bottom
  polygon: [[0.0584, 0.8756], [0.0584, 0.0541], [1.4574, 0.0541], [1.4574, 0.8787], [0.936, 0.8787],
            [0.936, 0.9251], [1.5186, 0.9251], [1.5186, 0.0], [0.0028, 0.0], [0.0028, 0.9266],
            [0.5797, 0.9266], [0.5798, 0.8756]]
movable:
- id: movable_box
  center: [0.5547, 1.1892]
  size: [0.1512, 0.1512, 0.5]
planner:
  safety_margin: 0.03
"""
BOX = "movable_box"


def stilman(scale: float = 1.0, footprint: tuple[float, float] | None = None):
    """The Stilman world, every length times ``scale`` (box height and margin kept), optionally with
    another robot footprint."""
    data = yaml.safe_load(STILMAN)

    def s(values):
        return [s(v) for v in values] if isinstance(values, list) else values * scale

    data["bounds"] = s(data["bounds"])
    for key in ("start", "goal"):
        pose = data["robot"][key]
        data["robot"][key] = [*s(pose[:2]), pose[2]]
    data["robot"]["footprint"] = list(footprint) if footprint else s(data["robot"]["footprint"])
    for f in data["fixed"]:
        for key in ("center", "size", "polygon"):
            if key in f:
                f[key] = s(f[key])
    for m in data["movable"]:
        m["center"], m["size"] = s(m["center"]), [*s(m["size"][:2]), m["size"][2]]
    return scene_from_dict(data)


def write_scene(tmp_path, scene) -> str:
    path = tmp_path / f"{scene.name}.yaml"
    path.write_text(yaml.safe_dump(scene.to_dict()), encoding="utf-8")
    return str(path)


def front_point(base: Pose2, geometry) -> tuple[float, float]:
    return (base.x + geometry.front_x * math.cos(base.yaw), base.y + geometry.front_x * math.sin(base.yaw))


# --- the description -----------------------------------------------------------------------------------

def test_the_builtin_footprint_gives_exactly_the_builtin_robot():
    assert robot_geometry_for(ROBOT.footprint) == ROBOT
    assert load_scene("paper-scene-1").robot.geometry == ROBOT
    assert ROBOT.can_carry_arm and ROBOT.arm_problem == ""


def test_a_resized_robot_keeps_arm_and_pushing_point_relative_to_its_front():
    small = robot_geometry_for((0.4, 0.3))
    assert small.footprint == (0.4, 0.3) and small.front_x == pytest.approx(0.2)
    assert small.push_tcp_forward - small.front_x == pytest.approx(ROBOT.push_tcp_forward - ROBOT.front_x)
    assert small.front_x - small.arm_mount[0] == pytest.approx(ROBOT.front_x - ROBOT.arm_mount[0])
    assert small.arm_mount[1:] == ROBOT.arm_mount[1:]
    assert small.track_width / 0.3 == pytest.approx(ROBOT.track_width / ROBOT.footprint[1])
    assert (small.base_mass, small.base_height, small.push_tcp_height) == \
        (ROBOT.base_mass, ROBOT.base_height, ROBOT.push_tcp_height)
    with pytest.raises(ValueError, match="positive"):
        robot_geometry_for((0.0, 0.3))


def test_the_rule_for_carrying_the_arm():
    assert ROBOT.min_arm_footprint[0] == pytest.approx(0.62)      # 0.25 m mount + 0.37 m folded arm
    assert ROBOT.min_arm_footprint[1] == pytest.approx(0.19, abs=0.005)
    assert robot_geometry_for((0.62, 0.4)).can_carry_arm
    small = robot_geometry_for((0.4, 0.3))
    assert not small.can_carry_arm and "at least 0.62 m long" in small.arm_problem
    narrow = robot_geometry_for((0.8, 0.15))
    assert not narrow.can_carry_arm and "narrower than 0.19 m" in narrow.arm_problem


def test_the_folded_arm_reach_matches_the_z1_urdf():
    pin = pytest.importorskip("pinocchio")
    from namo_bt.robot_model import z1_urdf_path

    model = pin.buildModelFromUrdf(str(z1_urdf_path()))
    data = model.createData()
    q = pin.neutral(model)
    q[:6] = ARM_STOW
    pin.forwardKinematics(model, data, q)
    rearmost = min(data.oMi[i].translation[0] for i in range(1, model.njoints))   # the elbow
    assert -rearmost + 0.0325 == pytest.approx(ARM_FOLD_BEHIND_MOUNT, abs=0.005)   # + upper-arm radius


# --- contact poses ---------------------------------------------------------------------------------------

def test_default_robot_contact_poses_are_unchanged():
    """Regression: with the built-in footprint every contact pose is bit-identical to the fixed numbers of
    the built-in robot (TCP 0.62 m and front 0.45 m ahead of the base centre)."""
    geometry = load_scene("paper-scene-1").robot.geometry
    size = (0.8, 0.6, 0.5)
    for box in (Pose2(2.0, 1.0, 0.4), Pose2(-1.3, 4.2, -2.9)):
        for mode in ALL_MODES:
            ax, ay = anchor_world(box, size, mode)
            h = push_heading(box, mode.face)
            for standoff in (0.0, 0.3):
                arm = Pose2(ax - (0.62 + standoff) * math.cos(h), ay - (0.62 + standoff) * math.sin(h), h)
                body = Pose2(ax - (0.45 + standoff) * math.cos(h), ay - (0.45 + standoff) * math.sin(h), h)
                assert contact_base_pose(box, size, mode, standoff, geometry) == arm
                assert contact_base_pose(box, size, mode, standoff) == arm
                assert body_contact_pose(box, size, mode, standoff, geometry) == body
                for kind in ("lcr", "center"):
                    assert pusher_capability(kind, geometry).contact_pose(box, size, mode, standoff) == arm
                assert pusher_capability("body", geometry).contact_pose(box, size, mode, standoff) == body


def test_a_small_robot_in_a_small_world_pushes_from_its_own_front():
    scene = stilman()
    geometry = scene.robot.geometry
    box = scene.movable_by_id(BOX)
    pusher = pusher_capability("body", geometry)
    assert pusher.geometry == geometry and pusher.reach == pytest.approx(0.1033 / 2)
    for mode in pusher.modes:
        base = pusher.contact_pose(box.pose, box.size, mode)
        assert np.allclose(front_point(base, geometry), anchor_world(box.pose, box.size, mode))
        assert scene.bounds_polygon.contains(footprint_polygon(base, geometry.footprint))
    # the built-in robot's front (0.45 m) put two of these poses outside the world
    default = [Pusher("body").contact_pose(box.pose, box.size, m) for m in pusher.modes]
    assert not all(scene.bounds_polygon.contains(footprint_polygon(b, geometry.footprint)) for b in default)


def test_the_relocation_planner_uses_the_scenes_robot():
    """Was ``out_of_bounds 594``: the planner stood the small robot where the built-in one would stand."""
    scene = stilman()
    res = plan_relocation(scene, BOX, scene.robot.start, scene.robot.goal,
                          params=RelocationParams().for_pusher("body"))
    assert res.ok, res.rejected
    rel = res.relocation
    geometry = scene.robot.geometry
    for pose in (rel.approach_pose, rel.robot_after, *rel.contact_poses):
        assert scene.bounds_polygon.contains(footprint_polygon(pose, geometry.footprint))
    first = rel.segments[0][2]
    assert rel.contact_poses[0] == body_contact_pose(rel.start, scene.movable_by_id(BOX).size, first, 0.0, geometry)


def test_an_arm_pusher_needs_a_robot_that_carries_the_arm():
    small = robot_geometry_for((0.4, 0.3))
    for kind in ("lcr", "center"):
        with pytest.raises(PusherUnavailable, match="needs the Z1 arm.*0.4 x 0.3 m"):
            pusher_capability(kind, small)
    assert Pusher("body", small).reach == pytest.approx(0.2)
    assert pusher_capability(Pusher("body"), small).geometry == small        # a Pusher moved onto a robot
    assert pusher_capability(None, ROBOT) == pusher_capability(None)                 # the built-in L/C/R


# --- the command line -------------------------------------------------------------------------------------

def test_plan_refuses_the_arm_for_a_robot_too_small_to_carry_it(tmp_path, capsys):
    path = write_scene(tmp_path, stilman(3.0, (0.4, 0.3)))
    assert main(["plan", path, "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "--pusher lcr pushes with the Z1 arm" in err and "0.4 x 0.3 m" in err
    assert "at least 0.62 m long" in err and "use --pusher body" in err
    assert main(["plan", path, "--pusher", "center", "--quiet"]) == 2


def test_plan_with_the_body_pusher_plans_for_the_small_robot(tmp_path, capsys):
    path = write_scene(tmp_path, stilman())
    assert main(["plan", path, "--pusher", "body", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "(pusher body)" in out and "movable_box" in out


def test_run_refuses_the_arm_before_starting_a_backend(tmp_path, capsys):
    path = write_scene(tmp_path, stilman(3.0, (0.4, 0.3)))
    out_dir = tmp_path / "run"
    assert main(["run", path, "--out", str(out_dir), "--quiet"]) == 2
    assert "use --pusher body" in capsys.readouterr().err
    assert main(["run", path, "--pusher", "body", "--plan-pusher", "lcr", "--out", str(out_dir), "--quiet"]) == 2
    assert "use --plan-pusher body" in capsys.readouterr().err
    assert not out_dir.exists()


# --- controllers and the simulator ---------------------------------------------------------------------

def test_skills_and_controllers_follow_the_scenes_robot():
    from namo_bt.skills.drive import PathFollower

    from namo_bt.control.analytic import AnalyticWholeBodyController
    from namo_bt.control.ik import nominal_push_posture

    small = robot_geometry_for((0.4, 0.3))
    follower = PathFollower([Pose2(0, 0, 0), Pose2(0.0, 0.0, 2.0)], geometry=small)
    step = follower.command(Pose2(0, 0, 0))                       # turns on the spot
    assert step.right == pytest.approx(-step.left) and step.right > 0
    assert (step.right - step.left) / small.track_width == pytest.approx(2.0)   # max_turn_rate

    long_robot = robot_geometry_for((1.1, 0.7))                   # carries the arm 0.1 m further forward
    ctl = AnalyticWholeBodyController()
    ctl.use_robot(long_robot)
    assert ctl.params.tcp_forward == long_robot.push_tcp_forward
    assert ctl.params.track_width == long_robot.track_width
    base = Pose2(1.0, 2.0, 0.5)
    tcp = ctl.ik.fk_world(nominal_push_posture(long_robot), base)
    ahead = (base.x + long_robot.push_tcp_forward * math.cos(base.yaw),
             base.y + long_robot.push_tcp_forward * math.sin(base.yaw), long_robot.push_tcp_height)
    assert np.allclose(tcp, ahead, atol=2e-3)


def _base_box_and_arm_shapes(world):
    import pybullet as p

    body, c = world.robot.body, world.cid
    base = p.getCollisionShapeData(body, -1, physicsClientId=c)
    arm = sum(len(p.getCollisionShapeData(body, j, physicsClientId=c)) for j in (*world.robot.arm, world.robot.pad_link))
    return tuple(base[0][3]), arm


def test_the_simulator_builds_the_scenes_base():
    pytest.importorskip("pybullet")
    from namo_bt.sim.world import SimWorld

    small = stilman(3.0, (0.4, 0.3))
    world = SimWorld(small)
    try:
        dims, arm_shapes = _base_box_and_arm_shapes(world)
        assert dims[:2] == pytest.approx((0.4, 0.3))
        assert world.geom == small.robot.geometry and world.geom.track_width == pytest.approx(0.25)
        assert arm_shapes == 0                     # an arm the base cannot carry touches nothing
        builtin = load_scene("paper-scene-1")
        world.build(builtin)                       # a new scene brings its own robot
        dims, arm_shapes = _base_box_and_arm_shapes(world)
        assert dims[:2] == pytest.approx(ROBOT.footprint) and world.geom == ROBOT
        assert arm_shapes > 0
    finally:
        world.close()


def test_the_body_pusher_tracks_the_small_robots_front():
    from namo_bt.skills import push_executor

    scene = stilman(3.0, (0.4, 0.3))
    task = push_executor.PushTask(scene, BOX, None, push_executor.PushConfig(contact="body"))
    box = scene.movable_by_id(BOX)
    mode = ContactMode("back", "C")
    base = push_executor.pre_contact_pose(task, box.pose, mode, 0.0)
    assert np.allclose(push_executor.base_front(task, base), anchor_world(box.pose, box.size, mode))
    tracker = push_executor.PusherTracker(task)
    assert tracker.base_law.params.tcp_forward == pytest.approx(0.2)
    assert tracker.base_law.params.track_width == pytest.approx(0.25)
    with pytest.raises(PusherUnavailable):
        _ = push_executor.PushTask(scene, BOX, None, push_executor.PushConfig(contact="lcr")).pusher
