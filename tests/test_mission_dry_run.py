"""`namo-bt run --dry-run`: the real tree and planner with scripted skills and no backend process; user trees
(`--tree`, `--main-tree`) and `--swap category:...` run through the same mission; the report lists every
substitution."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
from mission_helpers import TINY

from namo_bt.bt.substitution import from_swaps
from namo_bt.errors import UserError
from namo_bt.mission import MissionConfig, run_mission


def child_pids() -> set[int]:
    """Direct children of this process (every thread's list)."""
    pids: set[int] = set()
    for task in Path(f"/proc/{os.getpid()}/task").iterdir():
        try:
            pids |= {int(p) for p in (task / "children").read_text().split()}
        except OSError:
            pass
    return pids


class ChildWatch:
    """Executive hook: remembers every child process seen while the tree ticks."""

    def __init__(self) -> None:
        self.seen: set[int] = set()

    def __call__(self, executive) -> None:
        self.seen |= child_pids()


def dry_run(tmp_path: Path, swaps: list[str] | None = None, **kw):
    watch = ChildWatch()
    before = child_pids()
    config = MissionConfig(scene=TINY, out_dir=tmp_path / "run", dry_run=True, quiet=True, pictures=False,
                           handle_signals=False, substitution=from_swaps(swaps), hooks=[watch], **kw)
    report = run_mission(config)
    return report, watch.seen - before


def test_dry_run_executes_the_plan_on_the_scripted_world_without_a_backend(tmp_path: Path):
    report, children = dry_run(tmp_path)
    assert children == set()                                     # no backend process was started
    assert report.success, report.reason
    assert report.settings["backend"] == "none (dry run)" and report.settings["backend_pid"] is None
    door = next(o for o in report.obstacles if o.id == "door")
    assert door.target is not None and door.error_m == pytest.approx(0.0, abs=1e-9)   # the box is on its target
    data = json.loads((tmp_path / "run" / "report.json").read_text())
    swapped = {s["type"]: s for s in data["substitutions"]}
    assert {"ObserveWorld", "Navigate", "Approach", "MakeContact", "PushWithSwitching", "Retreat"} <= set(swapped)
    assert all(s["impl"] == "scripted" and s["rule"] == "--dry-run" for s in data["substitutions"])
    log = (tmp_path / "run" / "dry_run.log").read_text()
    assert "PushWithSwitching: door at its target" in log and "Navigate: robot at (3.80, 5.00)" in log


def test_dry_run_exercises_replanning(tmp_path: Path):
    report, _ = dry_run(tmp_path, swaps=["WorldConsistent=failure"])
    assert report.status == "FAILURE" and report.replans == 3       # the guard's max_replans
    assert report.plans == 4
    assert {"node": "MainTree/ReplanGuard/PlanAndExecute/MonitoredExecution/WorldConsistent",
            "type": "WorldConsistent", "impl": "failure", "rule": "--swap WorldConsistent=failure"} \
        in report.substitutions


def test_a_user_tree_runs_and_its_second_attempt_takes_over(tmp_path: Path):
    report, _ = dry_run(tmp_path, swaps=["TwoAttempts/*/StrictAttempt/*/NavigateToGoal=failure"],
                        tree="two_attempts")
    assert report.success, report.reason
    assert report.settings["main_tree"] == "TwoAttempts" and report.settings["tree"].endswith("two_attempts.xml")
    assert report.plans == 2                                        # one plan per attempt


def test_plan_then_execute_does_not_replan(tmp_path: Path):
    report, _ = dry_run(tmp_path, swaps=["Retreat=failure"], tree="plan_then_execute")
    assert report.status == "FAILURE" and report.replans == 0 and report.plans == 1


def test_dry_run_refuses_skills_that_need_a_backend(tmp_path: Path):
    with pytest.raises(UserError, match="a dry run has no backend, so skill leaves can only be scripted"):
        dry_run(tmp_path, swaps=["Navigate=robot"])


def test_swap_takes_a_category():
    rule = from_swaps(["category:skill=scripted"]).rules[0]
    assert rule.category == "skill" and rule.match is None
    with pytest.raises(UserError, match="unknown category 'skills'"):
        from_swaps(["category:skills=scripted"])


def test_pictures_show_every_plan_and_a_wide_animation(tmp_path: Path):
    from PIL import Image

    config = MissionConfig(scene=TINY, out_dir=tmp_path, dry_run=True, quiet=True, handle_signals=False,
                           substitution=from_swaps(["Navigate=failure"]))      # pushes, then replans
    report = run_mission(config)
    assert report.plans == 4 and not report.success
    names = sorted(p.name for p in tmp_path.glob("plan*.png"))
    assert names == ["plan-1.png", "plan-2.png", "plan-3.png", "plan-4.png", "plan.png"]
    assert (tmp_path / "plan.png").read_bytes() == (tmp_path / "plan-4.png").read_bytes()   # the last executed
    assert all(report.files[f"plan_{k}_png"] for k in range(1, 5))
    with Image.open(tmp_path / "run.gif") as gif:
        assert gif.size[0] >= 800


def test_an_unknown_hypothesis_is_bad_input_naming_the_valid_ones(tmp_path: Path):
    with pytest.raises(UserError, match="--hypothesis 'NAMO-z': expected a label of the plan table"):
        dry_run(tmp_path, hypothesis="NAMO-z")
    report, _ = dry_run(tmp_path, hypothesis="NAMO-Z", force=True)
    assert report.exit_code == 2 and report.status == "ERROR"
    assert report.reason == ("--hypothesis NAMO-Z: the plan of mission-tiny has no such hypothesis "
                             "(its hypotheses: navigation-only, NAMO)")


def test_the_report_reads_each_failure_from_the_error_ports(tmp_path: Path):
    report, _ = dry_run(tmp_path, swaps=["Retreat=failure"], tree="plan_then_execute")
    assert report.status == "FAILURE" and report.error_code == "FAILED"
    last = report.errors[-1]
    assert last["node"] == "Retreat" and last["error_code"] == "FAILED" and last["from_ports"] is True
    assert report.execution_failures[-1] == f"Retreat: {last['error_msg']}"
    data = json.loads((tmp_path / "run" / "report.json").read_text())
    assert data["error_code"] == "FAILED" and data["errors"] == report.errors


def test_a_successful_run_reports_no_error_code(tmp_path: Path):
    report, _ = dry_run(tmp_path)
    assert report.success and report.error_code == "NONE" and report.errors == []
