"""The mission's report as a pure function of what happened, and the files of a run directory.

:func:`build_report` turns :class:`RunFacts` (the outcome of the tree, why it stopped, the trajectory, the
plans, the counters) into a :class:`~namo_bt.report.MissionReport`; no state is read from anywhere else.
:func:`write_outputs` writes ``trajectory.json``, the pictures and ``report.json`` (atomically).
"""

from __future__ import annotations

import json
import logging
import sys
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import Any

from namo_bt.report import MissionReport, ObstacleReport, goal_reached, hypothesis_json, relocation_targets
from namo_bt.scene import Scene
from namo_bt.world_source import Trajectory

log = logging.getLogger(__name__)


class StopKind(StrEnum):
    """Why a mission was stopped from outside the tree (None: the tree ended by itself)."""

    SIGNAL = "signal"                 # SIGINT / SIGTERM: PREEMPTED
    TIME_LIMIT = "time limit"         # --timeout / --sim-timeout: LIMIT
    BACKEND_LOST = "backend lost"     # the backend exited or stopped answering: FAILURE
    BAD_INPUT = "bad input"           # found while running (e.g. --hypothesis the plan lacks): ERROR, exit 2
    OTHER = "other"                   # a test hook or an embedding program: PREEMPTED


#: the report status of each stop kind
STOP_STATUS = {StopKind.SIGNAL: "PREEMPTED", StopKind.TIME_LIMIT: "LIMIT", StopKind.BACKEND_LOST: "FAILURE",
               StopKind.BAD_INPUT: "ERROR", StopKind.OTHER: "PREEMPTED"}


@dataclass
class RunFacts:
    """Everything the report is made of."""

    scene: Scene
    config: Any                                   # the MissionConfig
    outcome: Any                                  # the executive's Outcome, or None when it never ran
    error: str                                    # why there is no outcome
    wall_s: float
    stop: StopKind | None = None
    input_error: str = ""
    trajectory: Trajectory = field(default_factory=Trajectory)
    skill_failures: list[str] = field(default_factory=list)
    errors: list[Any] = field(default_factory=list)      # namo_bt.bt.failure.LeafError, in order
    contact_switches: int = 0
    plans: list[Any] = field(default_factory=list)
    executing: Any = None                         # the hypothesis on the blackboard at the end
    replans: int = 0
    llm_requests: int = 0
    llm_fallbacks: int = 0
    robot_stopped: bool | None = None
    backend_pid: int | None = None
    physics: str = "default"
    tree_file: str = ""
    main_tree: str | None = None
    substitutions: list[dict[str, str]] = field(default_factory=list)


def facts_of(mission: Any, outcome: Any, error: str, wall: float) -> RunFacts:
    """The facts of a finished :class:`~namo_bt.mission.Mission` (its recorder, planner, session, tree)."""
    from namo_bt.bt import keys as K
    from namo_bt.bt.executive import Executive
    from namo_bt.report import llm_requests

    value = Executive.blackboard_value
    rec, c = mission.recorder, mission.config
    return RunFacts(
        scene=mission.scene, config=c, outcome=outcome, error=error, wall_s=wall,
        stop=mission._stop_kind, input_error=mission._input_error,
        trajectory=rec.trajectory if rec is not None else Trajectory(),
        skill_failures=list(rec.skill_failures) if rec is not None else [],
        errors=list(rec.errors) if rec is not None else [],
        contact_switches=rec.contact_switches if rec is not None else 0,
        plans=list(getattr(mission.planning, "plans", []) or []),
        executing=value(K.HYPOTHESIS), replans=int(value(K.REPLANS) or 0),
        llm_requests=llm_requests(mission.planning), llm_fallbacks=int(value(K.LLM_CALLS) or 0),
        robot_stopped=mission.session.robot_stopped if mission.session is not None else None,
        backend_pid=mission.session.pid if mission.session is not None else None,
        physics=mission.link.info.physics if mission.link is not None else c.physics,
        tree_file=mission.tree.file if mission.tree is not None else str(c.tree),
        main_tree=mission.tree.main_tree if mission.tree is not None else c.main_tree,
        substitutions=substitutions_of(mission.tree))


def substitutions_of(tree: Any) -> list[dict[str, str]]:
    """Every leaf that does not run its registered default: node path, type, implementation, rule."""
    if tree is None:
        return []
    return [{"node": n.path, "type": n.node_id, "impl": n.impl, "rule": n.rule}
            for n in tree.nodes if n.rule is not None]


def outcome_status(facts: RunFacts) -> tuple[str, str]:
    """(status, reason) before the goal check: the tree's, unless the mission was stopped from outside."""
    if facts.input_error:
        return "ERROR", facts.input_error
    if facts.outcome is None:       # never ran, crashed, or a second Ctrl-C left the tree at once
        return ("PREEMPTED" if facts.stop is StopKind.SIGNAL else "ERROR"), facts.error
    status, reason = facts.outcome.status, facts.outcome.reason
    if status == "PREEMPTED" and facts.stop is not None:
        status = STOP_STATUS[facts.stop]
    failures = facts.skill_failures
    if status == "FAILURE" and failures:
        if failures[-1] not in reason:
            reason = f"{reason}; last execution failure: {failures[-1]}"
        if failures[0] != failures[-1]:
            reason = f"{reason}; first execution failure: {failures[0]}"
    return status, reason


def error_code_of(status: str, errors: list[Any]) -> str:
    """The mission's error code, as Nav2's navigator reports one: on FAILURE the code of the last leaf that
    failed (read from its error ports), else ``NONE``."""
    return errors[-1].code.name if status == "FAILURE" and errors else "NONE"


def settings_of(facts: RunFacts) -> dict[str, Any]:
    c = facts.config
    backend = "none (dry run)" if c.dry_run else c.connect or (
        "spawned, real time" if c.realtime or c.ros2 is not None else "spawned, lock-step")
    return {"controller": c.controller, "pusher": c.pusher, "plan_pusher": c.plan_pusher or c.pusher,
            "hypothesis": c.hypothesis, "perception": c.perception, "planner": c.planner, "seed": c.seed,
            "backend": backend, "ros2": c.ros2, "tree": facts.tree_file, "main_tree": facts.main_tree,
            "physics": facts.physics, "dependency_expansion": c.dependency_expansion,
            "backend_pid": facts.backend_pid, "config_file": _config(facts).source}


def _config(facts: RunFacts) -> Any:
    """The mission's NamoConfig (namo_bt.config; the defaults for a config object without one)."""
    from namo_bt.config import DEFAULTS

    return getattr(facts.config, "configuration", None) or DEFAULTS


def build_report(facts: RunFacts) -> MissionReport:
    """The mission report (see :class:`~namo_bt.report.MissionReport`); success needs the goal reached."""
    scene, traj = facts.scene, facts.trajectory
    status, reason = outcome_status(facts)
    executed = [p.selected_hypothesis for p in facts.plans if p.selected_hypothesis is not None]
    targets = relocation_targets(executed)
    last = len(traj) - 1
    obstacles = [ObstacleReport(box.id, box.pose, traj.box_at(box.id, last) if len(traj) else None,
                                targets.get(box.id)) for box in scene.movable]
    outcome = facts.outcome
    report = MissionReport(
        scene=scene.name, status=status, success=False, reason=reason, goal=scene.robot.goal,
        final_robot=traj.robot[-1] if len(traj) else None, sim_time_s=traj.duration, wall_time_s=facts.wall_s,
        hypothesis=hypothesis_json(facts.executing or (executed[-1] if executed else None)),
        obstacles=obstacles, plan_history=[h.label for h in executed], contact_switches=facts.contact_switches,
        replans=facts.replans, llm_requests=facts.llm_requests, llm_fallbacks=facts.llm_fallbacks,
        collisions_with_fixed=traj.collisions_with_fixed(scene), plans=len(facts.plans),
        ticks=outcome.ticks if outcome is not None else 0,
        faults=[str(f) for f in (outcome.faults if outcome is not None else [])],
        execution_failures=list(facts.skill_failures), errors=[e.to_json() for e in facts.errors],
        error_code=error_code_of(status, facts.errors), robot_stopped=facts.robot_stopped,
        settings=settings_of(facts), config=_config(facts).effective(scene),
        substitutions=list(facts.substitutions),
        input_error=bool(facts.input_error))
    if status == "SUCCESS":
        if goal_reached(report):
            report.success = True
        else:
            report.status = "FAILURE"
            report.reason = (f"the tree finished but the robot is {report.goal_error_m:.2f} m / "
                             f"{report.goal_error_deg:.0f} deg from the goal" if report.final_robot is not None
                             else "the tree finished but the robot pose is unknown")
    return report


def _pictures(report: MissionReport, out: Path, scene: Scene, traj: Trajectory, plans: list[Any],
              config: Any) -> dict[str, str]:
    from namo_bt.run_pictures import animate_run, draw_run, plot_plans

    files: dict[str, str] = {}
    try:
        files.update(plot_plans(plans, out))
        draw_run(scene, traj, report, plans, out / "run.png")
        files["run_png"] = str(out / "run.png")
        if config.animation and len(traj) > 1:
            animate_run(scene, traj, plans, out / "run.gif")
            files["run_gif"] = str(out / "run.gif")
    except Exception as exc:  # noqa: BLE001 - pictures must never lose the report
        log.warning("pictures: %s", exc)
        print(f"[run] warning: pictures not written: {exc}", file=sys.stderr)
    return files


def write_outputs(report: MissionReport, out: Path, scene: Scene, traj: Trajectory, plans: list[Any],
                  config: Any) -> None:
    """trajectory.json, the pictures (unless ``config.pictures`` is off) and report.json in ``out``."""
    files = {"tree_log": str(out / "tree.jsonl")}
    try:
        (out / "trajectory.json").write_text(json.dumps(traj.to_json()) + "\n", encoding="utf-8")
        files["trajectory"] = str(out / "trajectory.json")
    except OSError as exc:
        log.warning("trajectory.json: %s", exc)
    if config.pictures:
        files.update(_pictures(report, out, scene, traj, plans, config))
    if (out / "backend.log").exists():
        files["backend_log"] = str(out / "backend.log")
    report_path = Path(config.report_path) if config.report_path is not None else out / "report.json"
    files["report"] = str(report_path)
    report.files = files
    report.write(report_path)
    if report_path != out / "report.json":
        report.write(out / "report.json")
