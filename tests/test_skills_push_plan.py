"""The pushing executive's use of the relocation plan: face segments, switch fallbacks, plan deviation.

Geometry and decision logic only (no physics): the PushPhase ticks here read hand-made observations, so
only decisions taken before any controller step are checked (see test_pushing_skills.py for the
physical pushes).
"""

from __future__ import annotations

import math

from namo_bt.skills.link import Observation
from namo_bt.skills.push_config import PushConfig
from namo_bt.skills.push_geometry import path_deviation, switch_alternatives
from namo_bt.skills.push_phase import PushPhase
from namo_bt.skills.push_phases import ApproachPhase
from namo_bt.skills.push_task import PushTask
from py_trees.common import Status

from namo_bt.contact import ContactMode
from namo_bt.control.factory import make_controller
from namo_bt.geometry import Pose2
from namo_bt.robot_model import ARM_STOW
from namo_bt.scene import scene_from_dict
from namo_bt.segments import face_segments, online_segment
from namo_bt.transport.messages import RobotState

SCENE = {
    "name": "push-plan",
    "bounds": [0.0, 0.0, 10.0, 7.0],
    "robot": {"footprint": [0.9, 0.6], "start": [1.5, 3.0, 0.0], "goal": [9.0, 3.0, 0.0]},
    "fixed": [],
    "movable": [{"id": "b", "center": [3.0, 3.0], "size": [0.8, 0.6, 0.5], "yaw": 0.0}],
}


def task(contact: str = "lcr") -> PushTask:
    return PushTask(scene_from_dict(SCENE), "b", make_controller("analytic"), PushConfig(contact=contact,
                                                                                        async_planning=False))


def observation(base: Pose2, box: Pose2, t: float = 0.0) -> Observation:
    state = RobotState(seq=0, time=t, base=base, velocity=(0.0, 0.0), tracks=(0.0, 0.0), tracks_cmd=(0.0, 0.0),
                       arm_q=tuple(ARM_STOW), arm_dq=(0.0,) * len(ARM_STOW), arm_target=tuple(ARM_STOW),
                       tcp=(base.x + 0.6, base.y, 0.3, 0.0, 0.0, 0.0, 1.0))
    return Observation(state, {"b": box})


def test_face_segments_group_steps_by_face_and_keep_the_first_planned_mode():
    path = [Pose2(0.2 * k, 0.0, 0.0) for k in range(1, 7)]
    modes = [ContactMode("back", "C"), ContactMode("back", "R"), ContactMode("right", "L"),
             ContactMode("right", "C"), ContactMode("right", "C"), ContactMode("back", "C")]
    segs = face_segments(path, modes)
    assert [(s.face, str(s.mode), len(s.poses)) for s in segs] == [("back", "back/C", 2), ("right", "right/L", 3),
                                                                  ("back", "back/C", 1)]
    assert segs[1].poses[-1] == path[4]
    assert [(s.index, s.count, s.final) for s in segs] == [(0, 3, False), (1, 3, False), (2, 3, True)]
    assert face_segments(path, modes[:-1]) == []                 # modes that do not match the path: no plan


def test_switch_alternatives_rank_the_face_anchors_by_eq14_then_other_faces():
    box, target = Pose2(3.0, 3.0, 0.0), Pose2(3.0, 3.8, math.radians(-20.0))   # +y, and turn clockwise
    alts = switch_alternatives(task(), box, target, ContactMode("right", "C"), leaving="back", other_faces=False)
    assert [m.face for m in alts] == ["right", "right"] and ContactMode("right", "C") not in alts
    assert alts[0] == ContactMode("right", "L")                  # L on the right face turns the box clockwise
    more = switch_alternatives(task(), box, target, ContactMode("right", "C"), leaving="back", other_faces=True)
    assert more[:2] == alts and {m.face for m in more[2:]} == {"front", "left"}   # never the face being left
    body = switch_alternatives(task("body"), box, target, ContactMode("right", "C"), leaving="back",
                               other_faces=True)
    assert all(m.anchor == "C" for m in body) and all(m.face != "right" for m in body)


def test_path_deviation_is_the_distance_to_the_polyline():
    path = [Pose2(0.0, 0.0, 0.0), Pose2(1.0, 0.0, 0.0), Pose2(1.0, 1.0, 0.0)]
    assert math.isclose(path_deviation(Pose2(0.5, 0.2, 0.0), path), 0.2)
    assert math.isclose(path_deviation(Pose2(1.3, 0.5, 0.0), path), 0.3)
    assert math.isclose(path_deviation(Pose2(2.0, 2.0, 0.0), [Pose2(2.0, 1.0, 0.0)]), 1.0)


def test_a_box_far_off_its_planned_path_fails_the_push_for_a_replan():
    path = [Pose2(3.0 + 0.2 * k, 3.0, 0.0) for k in range(1, 6)]
    modes = [ContactMode("back", "C")] * 5
    phase = PushPhase(task(), face_segments(path, modes)[0], ContactMode("back", "C"))
    out = phase.tick(observation(Pose2(2.0, 3.0, 0.0), Pose2(3.0, 3.0, 0.0)))
    assert out.status != Status.FAILURE
    out = phase.tick(observation(Pose2(2.0, 3.5, 0.0), Pose2(3.4, 3.45, 0.0), t=0.5))
    assert out.status == Status.FAILURE and "left the planned push path" in out.reason


def test_a_planned_segment_never_changes_face_online():
    # the target lies to the box's left (+y) and behind it: online, Eq. 12 would leave the back face at once
    path = [Pose2(2.9, 3.5, 0.0)]
    online = PushPhase(task(), online_segment(path), ContactMode("back", "C"))
    planned = PushPhase(task(), face_segments(path, [ContactMode("back", "C")])[0], ContactMode("back", "C"))
    obs = observation(Pose2(2.0, 3.0, 0.0), Pose2(3.0, 3.0, 0.0))
    online.tick(obs)
    planned.tick(obs)
    assert online.switch is not None and online.mode.face != "back"
    assert planned.switch is None and planned.mode.face == "back"


def test_approach_falls_back_to_another_anchor_when_the_chosen_pre_contact_pose_is_walled_in():
    # a wall right behind the box's back face, below its centre line: only the L pre-contact pose (pusher
    # looking +x, L at +y) leaves room for the base
    robot = dict(SCENE["robot"], start=[1.0, 4.5, 0.0])
    scene = dict(SCENE, robot=robot, fixed=[{"id": "wall", "center": [1.6, 2.55], "size": [1.2, 0.5], "yaw": 0.0}])
    t = PushTask(scene_from_dict(scene), "b", make_controller("analytic"), PushConfig(async_planning=False))
    phase = ApproachPhase(t, ContactMode("back", "R"), alternatives=[ContactMode("back", "C"),
                                                                      ContactMode("back", "L")])
    start, box = Pose2(1.0, 4.5, 0.0), Pose2(3.0, 3.0, 0.0)
    for k in range(3):
        out = phase.tick(observation(start, box, t=0.02 * k))
        assert out.status == Status.RUNNING, out
    assert any("approach back/R: no path" in line for line in t.log), t.log
    assert any("approach back/C: no path" in line for line in t.log), t.log
    assert phase.mode == ContactMode("back", "L") and phase.follower is not None
    assert abs(phase.goal.y - 3.18) < 1e-6                       # the L anchor's pre-contact pose


def test_the_planned_heading_bounds_the_box_on_the_last_leg_too():
    # the box is within line_lookahead of the final pose (the pursuit point is the target itself) and 15 deg
    # clockwise off the planned heading; aiming at the point alone keeps the centre anchor (the target lies
    # only 5 deg off the pushing direction) and the heading error grows, as in goal_covered-10009 where an
    # over-turned box ended against a wall. Past segment_yaw_tolerance the final yaw is regulated too: the
    # right anchor turns the box back counter-clockwise.
    path = [Pose2(3.0 + 0.3 * k, 3.0, 0.0) for k in range(1, 5)]
    segment = face_segments(path, [ContactMode("back", "C")] * 4)[0]
    phase = PushPhase(task(), segment, ContactMode("back", "C"), start=Pose2(3.0, 3.0, 0.0))
    box = Pose2(3.75, 3.08, math.radians(-15.0))
    base = box.compose(-1.0, 0.0)
    out = phase.tick(observation(Pose2(base.x, base.y, box.yaw), box))
    assert out.status != Status.FAILURE
    assert phase.mode == ContactMode("back", "R")
