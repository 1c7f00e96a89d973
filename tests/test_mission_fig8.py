"""The paper's Fig. 8 scene end to end: L/C/R pushing executes NAMO-A (the compound relocation of o2)
as planned — no replan, o2 at its target — over a real lock-step PyBullet backend process."""

from __future__ import annotations

from namo_bt.mission import Mission, MissionConfig


def test_lcr_pushing_executes_namo_a_in_scene_2_without_a_replan(tmp_path):
    config = MissionConfig(scene="paper-scene-2", out_dir=tmp_path, quiet=True, pictures=False, animation=False,
                           timeout_s=600.0)
    report = Mission(config).run()
    assert report.success, report.reason
    assert report.plan_history == ["NAMO-A"], (report.plan_history, report.execution_failures)
    assert report.replans == 0 and not report.execution_failures, report.execution_failures
    o2 = {o.id: o for o in report.obstacles}["o2"]
    assert o2.target is not None and o2.moved_m > 1.0
    assert o2.error_m <= 0.08 and o2.error_deg <= 8.0, (o2.error_m, o2.error_deg)
    assert report.contact_switches >= 1                   # a compound relocation: push out, switch, push aside
