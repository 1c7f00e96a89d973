"""Discrete-contact pushing in real PyBullet over the real Zenoh client (one spawned backend per module).

Straight, side and corner pushing all run the same executor (approach, contact, push with online mode
selection, contact switching); only the object path differs. The last test reproduces the paper's Fig. 6
d/e: with an initial heading offset, straight pushing with centre-only contact cannot correct the heading,
while L/C/R contact can.
"""

from __future__ import annotations

import math

import pytest
from namo_bt.skills.link import BackendLink
from namo_bt.skills.push_executor import PushConfig, PushExecutor, PushTask, stow_command
from py_trees.common import Status

from namo_bt.contact import ContactMode
from namo_bt.control.factory import make_controller
from namo_bt.geometry import Pose2, wrap_angle
from namo_bt.scene import scene_from_dict
from namo_bt.transport.spawn import spawn_backend


def box_scene(yaw_deg: float = 0.0, friction: float = 0.5) -> dict:
    return {
        "name": "pushing-test",
        "bounds": [0.0, 0.0, 10.0, 7.0],
        "robot": {"footprint": [0.9, 0.6], "start": [1.5, 3.0, 0.0], "goal": [9.0, 3.0, 0.0]},
        "fixed": [],
        "movable": [{"id": "b", "center": [3.0, 3.0], "size": [0.6, 0.6, 0.5], "yaw": yaw_deg, "mass": 20.0,
                     "friction": friction}],
    }


@pytest.fixture(scope="module")
def client():
    with spawn_backend(box_scene(), timeout=90) as backend, backend.client() as c:
        assert c.wait_for_backend(20)
        yield c
        assert backend.running(), backend.log_tail()


class Run:
    """One executor run on a freshly loaded scene, recording what the tests check."""

    def __init__(self, client, scene: dict, path: list[Pose2], config: PushConfig,
                 first: ContactMode | None = None, timeout: float = 40.0,
                 modes: list[ContactMode] | None = None):
        sc = scene_from_dict(scene)
        client.load_scene(scene)
        self.link = BackendLink(client, sc)
        self.task = PushTask(sc, "b", make_controller("analytic"), config)
        self.executor = PushExecutor(self.task, path, first, modes=modes)
        self.touched_while_repositioning = False
        obs = self.link.exchange(stow_command())
        self.start_box = obs.boxes["b"]
        while self.executor.status == Status.RUNNING and obs.time < timeout:
            obs = self.link.exchange(self.executor.tick(obs))
            if self.executor.repositioning:
                self.touched_while_repositioning |= "b" in obs.state.contacts
        self.box = obs.boxes["b"]
        self.time = obs.time

    @property
    def ok(self) -> bool:
        return self.executor.status == Status.SUCCESS

    def error_to(self, target: Pose2) -> tuple[float, float]:
        return self.box.distance_to(target), abs(math.degrees(wrap_angle(target.yaw - self.box.yaw)))

    def __repr__(self) -> str:
        return (f"status={self.executor.status} reason={self.executor.reason!r} t={self.time:.1f}s "
                f"box={self.box} switches={self.task.switches} log={self.task.log}")


def test_straight_push_reaches_a_target_1_5_m_ahead(client):
    target = Pose2(4.5, 3.0, 0.0)
    run = Run(client, box_scene(), [target], PushConfig(async_planning=False))
    assert run.ok, run
    dist, yaw_err = run.error_to(target)
    assert dist <= 0.08 and yaw_err <= 6.0, run
    assert run.box.x - run.start_box.x >= 1.4, run
    assert run.task.switches == 0, run


def test_side_push_moves_the_box_laterally_through_a_face_switch(client):
    target = Pose2(3.0, 4.2, 0.0)                       # 1.2 m to the left of the box, robot behind it
    run = Run(client, box_scene(), [target], PushConfig(async_planning=False), first=ContactMode("back", "C"))
    assert run.ok, run
    assert run.task.switches >= 1, run
    assert any("-> right/" in line for line in run.task.log), run.task.log
    assert run.box.y - run.start_box.y >= 1.1, run
    assert not run.touched_while_repositioning, "the robot touched the box while driving around it"


def test_corner_push_turns_the_box_through_90_degrees_with_two_switches(client):
    # successive targets (paper Fig. 6c): straight ahead to the corner, then a sharp turn to the left that
    # cannot be pushed from the back face alone: side push on the right face, then straight again from the
    # back face once the box has turned
    path = [Pose2(4.2, 3.0, 0.0), Pose2(4.2, 3.6, math.pi / 4), Pose2(4.3, 4.8, math.pi / 2)]
    config = PushConfig(async_planning=False, position_tolerance=0.10, yaw_tolerance=math.radians(10.0))
    run = Run(client, box_scene(), path, config, timeout=60.0)
    assert run.ok, run
    dist, yaw_err = run.error_to(path[-1])
    assert dist <= 0.15 and yaw_err <= 12.0, run
    assert run.task.switches >= 2, run
    assert not run.touched_while_repositioning, "the robot touched the box while driving around it"


def test_centre_only_contact_fails_where_lcr_contact_recovers(client):
    # Fig. 6 d/e: straight pushing (no face switches) of a box that starts 20 deg off the target heading
    target = Pose2(4.5, 3.0, 0.0)
    runs = {}
    for contact in ("center", "lcr"):
        config = PushConfig(contact=contact, async_planning=False, position_tolerance=0.10,
                            yaw_tolerance=math.radians(10.0), max_switches=0)
        runs[contact] = Run(client, box_scene(yaw_deg=-20.0), [target], config, timeout=15.0)
    assert runs["lcr"].ok, runs["lcr"]
    assert not runs["center"].ok, runs["center"]
    dist, yaw_err = runs["center"].error_to(target)
    assert dist > 0.10 or yaw_err > 10.0, runs["center"]


# --------------------------------------------------------------------------------------------------
# planned face segments (the executive follows the relocation planner's modes)
# --------------------------------------------------------------------------------------------------

def corner_plan(right_anchor: str) -> tuple[list[Pose2], list[ContactMode]]:
    """A planned corner: 1.0 m straight from the back face, then 0.8 m sideways (+y) from the right face."""
    path = [Pose2(3.0 + 0.2 * k, 3.0, 0.0) for k in range(1, 6)] + [Pose2(4.0, 3.0 + 0.2 * k, 0.0) for k in range(1, 5)]
    modes = [ContactMode("back", "C")] * 5 + [ContactMode("right", right_anchor)] + [ContactMode("right", "C")] * 3
    return path, modes


def walled_scene() -> dict:
    """The box scene with a wall where the robot would stand to push the right face's R anchor at the
    corner of :func:`corner_plan` (the C and L pre-contact poses stay free)."""
    scene = box_scene()
    scene["fixed"] = [{"id": "wall", "center": [4.85, 1.6], "size": [0.9, 1.4], "yaw": 0.0}]
    return scene


def test_planned_corner_switches_face_only_where_the_plan_does(client):
    path, modes = corner_plan("C")
    run = Run(client, box_scene(), path, PushConfig(async_planning=False), timeout=60.0, modes=modes)
    assert run.ok, run
    dist, yaw_err = run.error_to(path[-1])
    assert dist <= 0.08 and yaw_err <= 8.0, run
    assert run.task.switches == 1, run                                   # exactly the planned back -> right
    assert any("segment 1/2 reached" in line for line in run.task.log), run.task.log
    assert any("segment 2/2: back/C -> right/C" in line for line in run.task.log), run.task.log
    assert not run.touched_while_repositioning, "the robot touched the box while driving around it"


def test_blocked_planned_switch_falls_back_to_another_anchor_of_the_face(client):
    path, modes = corner_plan("R")
    run = Run(client, walled_scene(), path, PushConfig(async_planning=False), timeout=60.0, modes=modes)
    assert run.ok, run
    assert any("switch to right/R impossible" in line for line in run.task.log), run.task.log
    assert any(line.endswith("switched to right/C") or line.endswith("switched to right/L")
               for line in run.task.log), run.task.log
    dist, yaw_err = run.error_to(path[-1])
    assert dist <= 0.08 and yaw_err <= 8.0, run
    assert run.task.switches == 1, run


def test_a_push_toward_a_box_that_stays_put_stops_before_shoving_it(client):
    """A target that lies beyond another box: the push stops within the bystander guard (FAILURE, so the
    tree replans) and the other box does not move."""
    scene = box_scene()
    scene["movable"].append({"id": "c", "center": [4.3, 3.0], "size": [0.6, 0.6, 0.5], "yaw": 0.0, "mass": 20.0,
                             "friction": 0.5})
    run = Run(client, scene, [Pose2(4.5, 3.0, 0.0)], PushConfig(async_planning=False))
    assert run.executor.status == Status.FAILURE, run
    assert "from c, a box that stays put" in run.executor.reason, run
    obs = run.link.exchange(stow_command())
    assert obs.boxes["c"].distance_to(Pose2(4.3, 3.0, 0.0)) < 0.005, obs.boxes["c"]
    gap = scene_from_dict(scene).movable_by_id("b").polygon_at(obs.boxes["b"]).distance(
        scene_from_dict(scene).movable_by_id("c").polygon_at(obs.boxes["c"]))
    assert gap > 0.0, gap


def test_the_bystander_watch_leaves_a_box_that_started_beside_the_pushed_one_alone():
    """Unit check of the watch (no physics): c starts 2.5 cm beside b (less than guard + tracking slack: a
    slide along it is planned), d 0.5 m away; closing on c is not a stop, coming within the guard of d is."""
    from namo_bt.skills.bystanders import BystanderWatch

    scene = box_scene()
    scene["movable"] += [{"id": "c", "center": [3.0, 3.625], "size": [0.6, 0.6, 0.5]},
                         {"id": "d", "center": [4.1, 3.0], "size": [0.6, 0.6, 0.5]}]
    sc = scene_from_dict(scene)
    poses = {"b": Pose2(3.0, 3.0, 0.0), "c": Pose2(3.0, 3.625, 0.0), "d": Pose2(4.1, 3.0, 0.0)}
    watch = BystanderWatch()
    assert watch.breach(sc, "b", poses["b"], poses, 0.02) is None          # the baseline
    assert watch.breach(sc, "b", Pose2(3.2, 3.015, 0.0), poses, 0.02) is None    # 1.0 cm from c
    oid, gap = watch.breach(sc, "b", Pose2(3.485, 3.0, 0.0), poses, 0.02)
    assert oid == "d" and abs(gap - 0.015) < 1e-6
