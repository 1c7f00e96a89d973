"""Pusher-aware planning: relocations are planned with the modes and contact base poses of the pusher that
executes them (namo_bt.pushers) — L/C/R arm contact, the centre-only arm ablation, or robot-body pushing."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from namo_bt.cli.main import main
from namo_bt.contact import ALL_MODES, ContactMode, anchor_world, contact_base_pose
from namo_bt.geometry import Pose2, wrap_angle
from namo_bt.mission import MissionPlanningService
from namo_bt.planning.box_raster import ObstacleRaster
from namo_bt.planning.namo import plan_namo
from namo_bt.planning.push_search import PushPlan, PushSearch, PushSearchFailure, PushSearchParams
from namo_bt.planning.relocation import (
    RejectedCandidate,
    Relocation,
    RelocationParams,
    admissible_modes,
    evaluate_target,
)
from namo_bt.pushers import LCR, Pusher, body_contact_pose, pusher_capability
from namo_bt.robot_model import ROBOT
from namo_bt.scene import load_scene, scene_from_dict

BOX = (0.8, 0.6, 0.5)


def walled_scene(gap: float):
    """A box whose back face (x = 4.6) is ``gap`` m in front of a wall: room behind it for a robot standing
    with its front edge on the face (body pusher) but not for one reaching it with the arm."""
    return scene_from_dict({
        "name": "t", "bounds": [0, 0, 10, 6],
        "robot": {"footprint": [0.9, 0.6], "start": [8.0, 3.0, 180], "goal": [9.0, 5.0, 0]},
        "fixed": [{"id": "wall", "center": [4.5 - gap, 3.0], "size": [0.2, 6.0]}],
        "movable": [{"id": "o1", "center": [5.0, 3.0], "size": list(BOX)}],
    })


def test_capabilities_mode_sets_and_base_poses():
    assert LCR.modes == ALL_MODES and pusher_capability(None) is LCR
    for kind in ("center", "body"):
        cap = pusher_capability(kind)
        assert {m.anchor for m in cap.modes} == {"C"}
        assert {m.face for m in cap.modes} == {"front", "back", "left", "right"}
        assert cap.restrict(ContactMode("left", "R")) == ContactMode("left", "C")
    with pytest.raises(ValueError, match="unknown pusher"):
        Pusher("tail")
    box, mode = Pose2(2.0, 1.0, 0.4), ContactMode("back", "C")
    for kind in ("lcr", "center"):        # arm pushers: the TCP on the anchor
        assert pusher_capability(kind).contact_pose(box, BOX, mode, 0.3) == contact_base_pose(box, BOX, mode, 0.3)
    base = pusher_capability("body").contact_pose(box, BOX, mode, 0.0)
    front = (base.x + ROBOT.front_x * math.cos(base.yaw), base.y + ROBOT.front_x * math.sin(base.yaw))
    assert np.allclose(front, anchor_world(box, BOX, mode))           # the base's front edge on the anchor


def test_push_executor_uses_the_shared_body_geometry():
    from namo_bt.skills import push_executor

    scene = walled_scene(1.0)
    box, mode = Pose2(2.0, 1.0, 0.4), ContactMode("back", "C")
    for kind in ("lcr", "center", "body"):
        task = push_executor.PushTask(scene, "o1", None, push_executor.PushConfig(contact=kind))
        assert push_executor.pre_contact_pose(task, box, mode, 0.3) == \
            pusher_capability(kind, scene.robot.geometry).contact_pose(box, BOX, mode, 0.3)
    assert push_executor.pre_contact_pose(task, box, mode, 0.3) == body_contact_pose(box, BOX, mode, 0.3)


def test_centre_only_search_pushes_straight_and_cannot_turn_the_box():
    raster = ObstacleRaster((0.0, 0.0, 10.0, 6.0), [], resolution=0.05)
    params = PushSearchParams(pusher=pusher_capability("body"))
    search = PushSearch(BOX, raster, (0.9, 0.6), 0.1, 1.0, 1.0, 1.0, params)
    assert len(search.table.modes) == 4 and not search.can_turn
    assert np.allclose(search.table.motion[:, 2], 0.0)
    start = Pose2(5.0, 3.0, 0.0)
    plan = search.search(start, Pose2(5.0, 4.2, 0.0))
    assert isinstance(plan, PushPlan)
    assert {str(m) for m in plan.modes} == {"right/C"}                # the -y face pushes the box to +y
    assert all(abs(q.yaw) < 1e-9 for q in plan.poses)
    turned = search.search(start, Pose2(6.0, 3.0, math.radians(25.0)))
    assert isinstance(turned, PushSearchFailure) and turned.reason == "cannot_turn"
    # ... so a centre-only pusher's relocation candidates all keep the box heading
    from namo_bt.planning.exact import ExactObstacles
    from namo_bt.planning.placements import CandidateGenerator
    from namo_bt.scene import MovableBox

    gen = CandidateGenerator(search, MovableBox("o1", start, tuple(BOX)), Pose2(2.0, 3.0, 0.0),
                             np.ones(len(search.table.modes), dtype=bool), ExactObstacles.of((0, 0, 10, 6), []),
                             (0, 0, 10, 6), spacing=0.25, yaw_offsets=(0.0, 25.0, -25.0), clearance=0.05,
                             protect=None)
    cands = gen.level(3.0).poses
    assert len(cands) > 50 and np.all(np.abs(cands[:, 2] - start.yaw) < 1e-9)


def test_body_pusher_fits_where_the_arm_pusher_does_not():
    world = walled_scene(1.45)
    assert not [m for m in admissible_modes(world, "o1") if m.face == "back"]
    assert [m for m in admissible_modes(world, "o1", pusher="body") if m.face == "back"] == [ContactMode("back", "C")]
    target, goal = Pose2(6.2, 3.0, 0.0), Pose2(9.0, 5.0, 0.0)
    arm = evaluate_target(world, "o1", world.robot.start, target, goal)
    assert isinstance(arm, RejectedCandidate)
    body = evaluate_target(world, "o1", world.robot.start, target, goal, params=RelocationParams().for_pusher("body"))
    assert isinstance(body, Relocation), body
    assert set(body.modes) == {ContactMode("back", "C")}
    assert body.approach_pose == body_contact_pose(body.start, BOX, body.modes[0], RelocationParams().push.standoff)


@pytest.fixture(scope="module")
def scene2_body():
    return plan_namo(load_scene("paper-scene-2"), seed=0, pusher="body")


def test_scene2_body_pushing_plans_centre_contacts_only(scene2_body):
    plan = scene2_body
    assert plan.pusher == "body" and plan.to_json()["pusher"] == "body"
    namo = [h for h in plan.hypotheses if h.strategy == "namo"]
    assert [h.label for h in namo] == ["NAMO-A", "NAMO-B"] and namo[0].feasible
    # NAMO-B cannot beat NAMO-A: the planner stops it on the lower bound instead of expanding it
    assert namo[1].feasible or "beat the best plan" in namo[1].reason
    for h in namo:
        for rel in h.relocations:
            assert {m.anchor for m in rel.modes} == {"C"}, (h.label, rel.modes)
            assert all(abs(wrap_angle(q.yaw - rel.start.yaw)) < 1e-9 for q in rel.push_path)   # no turning
            standoff = RelocationParams().push.standoff
            assert rel.approach_pose == body_contact_pose(rel.start, BOX, rel.modes[0], standoff)
    # regression: with centre-only body contact o2 still has a (longer, three-face) relocation out of the
    # corridor exit, so the short corridor NAMO-A stays the cheapest
    sel = plan.selected_hypothesis
    assert sel is not None and sel.label == "NAMO-A" and sel.blockers == ["o2"]
    assert [r.obstacle for r in sel.relocations] == ["o2"] and sel.relocations[0].switches >= 1
    lcr_a = next(h for h in plan_namo(load_scene("paper-scene-2"), seed=0).hypotheses if h.label == "NAMO-A")
    assert sel.J_man > lcr_a.J_man                      # centre-only pushing pays for more repositioning


def test_mission_planning_service_plans_for_its_pusher():
    service = MissionPlanningService(pusher="center")
    decision = service.decide(load_scene("paper-scene-2"), {})
    assert service.plans[-1].pusher == "center"
    assert decision.strategy == "namo"
    assert {m.anchor for r in decision.hypothesis.relocations for m in r.modes} == {"C"}


def test_cli_plan_pusher_option(tmp_path, capsys):
    out = tmp_path / "plan.json"
    rc = main(["plan", "l-corridor-door-closed", "--pusher", "body", "--json", str(out),
               "--no-dependency-expansion", "--quiet"])
    assert rc == 0
    stdout = capsys.readouterr().out
    assert "scene: l-corridor-door-closed (pusher body)" in stdout
    data = json.loads(out.read_text())
    assert data["pusher"] == "body"
    sel = data["hypotheses"][data["selected"]]
    assert sel["relocations"] and all(m[1] == "C" for r in sel["relocations"] for m in r["modes"])
    with pytest.raises(SystemExit) as err:
        main(["plan", "l-corridor-door-closed", "--pusher", "tail", "--quiet"])
    assert err.value.code == 2
