"""The paper's Fig. 8 scene end to end over a real lock-step PyBullet backend process: L/C/R pushing
executes NAMO-A (the compound relocation of o2) as planned — no replan, o2 at its target — and robot-body
pushing executes the NAMO-A the planner made for it (centre contacts, base-front geometry) as planned too."""

from __future__ import annotations

import pytest

from namo_bt.mission import Mission, MissionConfig


@pytest.fixture(scope="module")
def lcr_scene_2(tmp_path_factory):
    config = MissionConfig(scene="paper-scene-2", out_dir=tmp_path_factory.mktemp("lcr2"), quiet=True,
                           pictures=False, animation=False, timeout_s=600.0)
    return Mission(config).run()


def test_lcr_pushing_executes_namo_a_in_scene_2(lcr_scene_2):
    report = lcr_scene_2
    assert report.success, report.reason
    assert report.plan_history[0] == "NAMO-A", (report.plan_history, report.execution_failures)
    o2 = {o.id: o for o in report.obstacles}["o2"]
    assert o2.target is not None and o2.moved_m > 1.0
    assert report.contact_switches >= 1                   # a compound relocation: push out, switch, push aside


def test_lcr_pushing_in_scene_2_needs_no_replan_and_lands_the_box(lcr_scene_2):
    report = lcr_scene_2
    assert report.plan_history == ["NAMO-A"], (report.plan_history, report.execution_failures)
    assert report.replans == 0 and not report.execution_failures, report.execution_failures
    o2 = {o.id: o for o in report.obstacles}["o2"]
    assert o2.error_m <= 0.08 and o2.error_deg <= 8.0, (o2.error_m, o2.error_deg)


def test_body_pushing_executes_its_own_centre_contact_plan_in_scene_2(tmp_path):
    config = MissionConfig(scene="paper-scene-2", out_dir=tmp_path, quiet=True, pictures=False, animation=False,
                           timeout_s=600.0, pusher="body")
    mission = Mission(config)
    report = mission.run()
    assert report.success, report.reason
    assert report.settings["pusher"] == "body"
    first = mission.planning.plans[0]
    assert first.pusher == "body"
    rel = first.selected_hypothesis.relocations[0]
    assert rel.obstacle == "o2" and {m.anchor for m in rel.modes} == {"C"}
    assert report.plan_history == ["NAMO-A"], (report.plan_history, report.execution_failures)
    assert report.replans == 0 and not report.execution_failures, report.execution_failures
    o2 = {o.id: o for o in report.obstacles}["o2"]
    assert o2.error_m <= 0.08 and o2.error_deg <= 8.0, (o2.error_m, o2.error_deg)


def test_body_pushing_can_execute_a_plan_made_for_lcr_and_recovers(tmp_path):
    """``plan_pusher`` (the paper's Fig. 8 setting): body pushing is handed the L/C/R plan, whose o2 relocation
    uses off-centre anchors; whatever the body pusher makes of it, the mission ends at the goal."""
    config = MissionConfig(scene="paper-scene-2", out_dir=tmp_path, quiet=True, pictures=False, animation=False,
                           timeout_s=600.0, pusher="body", plan_pusher="lcr")
    mission = Mission(config)
    report = mission.run()
    assert report.settings["pusher"] == "body" and report.settings["plan_pusher"] == "lcr"
    first = mission.planning.plans[0]
    assert first.pusher == "lcr"
    rel = first.selected_hypothesis.relocations[0]
    assert rel.obstacle == "o2" and {m.anchor for m in rel.modes} - {"C"}   # anchors body pushing does not have
    assert report.plan_history[0] == "NAMO-A"
    assert report.success, report.reason
