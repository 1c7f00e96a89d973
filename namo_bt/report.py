"""The mission report of `namo-bt run` (README: Outputs): what was planned, what happened, how far off it ended.

:class:`MissionReport` is plain data; :func:`build_report` fills it from the scene, the executed plans,
the recorded trajectory and the executive's outcome; :meth:`MissionReport.to_json` is the file format
(poses as ``[x, y, yaw_deg]``, angles in degrees, lengths in metres).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from namo_bt.errors import UserError
from namo_bt.geometry import Pose2, wrap_angle

#: The robot counts as at the goal within these tolerances (matches the Navigate leaf's defaults, with slack).
GOAL_TOLERANCE_M = 0.25
GOAL_TOLERANCE_DEG = 15.0


@dataclass
class ObstacleReport:
    """One movable box: where it started, where the executed plan wanted it, where it ended."""

    id: str
    initial: Pose2
    final: Pose2 | None
    target: Pose2 | None = None

    @property
    def moved_m(self) -> float | None:
        return None if self.final is None else self.initial.distance_to(self.final)

    @property
    def error_m(self) -> float | None:
        if self.target is None or self.final is None:
            return None
        return self.target.distance_to(self.final)

    @property
    def error_deg(self) -> float | None:
        if self.target is None or self.final is None:
            return None
        return abs(math.degrees(wrap_angle(self.target.yaw - self.final.yaw)))

    def to_json(self) -> dict[str, Any]:
        return {
            "initial": _pose(self.initial),
            "target": _pose(self.target),
            "final": _pose(self.final),
            "moved_m": _num(self.moved_m),
            "error_m": _num(self.error_m),
            "error_deg": _num(self.error_deg),
        }


def llm_requests(planning: Any) -> int:
    """Requests the planning service's dependency expander sent to an LLM provider (cache hits and the
    offline geometric reasoner do not count): 0 without an LLM, however often the fallback branch ran."""
    return int(getattr(getattr(planning, "expander", None), "llm_calls", 0) or 0)


@dataclass
class MissionReport:
    """Everything `namo-bt run` reports; :meth:`to_json` is the report file."""

    scene: str
    status: str                                   # SUCCESS | FAILURE | PREEMPTED | LIMIT | ERROR
    success: bool
    reason: str
    goal: Pose2
    final_robot: Pose2 | None
    sim_time_s: float
    wall_time_s: float
    hypothesis: dict[str, Any] | None = None      # the executed hypothesis (last plan), NamoPlan JSON form
    obstacles: list[ObstacleReport] = field(default_factory=list)
    plan_history: list[str] = field(default_factory=list)   # selected hypothesis of every plan, in order
    contact_switches: int = 0
    replans: int = 0
    llm_requests: int = 0                         # requests sent to an LLM provider (cache hits excluded)
    llm_fallbacks: int = 0                        # activations of the LLM fallback branch of the tree
    collisions_with_fixed: int = 0
    plans: int = 0
    ticks: int = 0
    faults: list[str] = field(default_factory=list)
    execution_failures: list[str] = field(default_factory=list)   # skill leaf failures, in order
    errors: list[dict[str, Any]] = field(default_factory=list)    # every failed action leaf's error ports
    error_code: str = "NONE"                      # the last failed leaf's ErrorCode name on FAILURE
    robot_stopped: bool | None = None             # zero track speed confirmed by the backend at the end
    settings: dict[str, Any] = field(default_factory=dict)
    config: dict[str, Any] = field(default_factory=dict)    # the effective tunables (namo_bt.config)
    substitutions: list[dict[str, str]] = field(default_factory=list)   # leaves swapped from their default
    input_error: bool = False                     # the run stopped on bad input found while running (exit 2)
    files: dict[str, str] = field(default_factory=dict)

    @property
    def goal_error_m(self) -> float | None:
        return None if self.final_robot is None else self.goal.distance_to(self.final_robot)

    @property
    def goal_error_deg(self) -> float | None:
        if self.final_robot is None:
            return None
        return abs(math.degrees(wrap_angle(self.goal.yaw - self.final_robot.yaw)))

    @property
    def exit_code(self) -> int:
        """0 success, 2 bad input, 130 interrupted by Ctrl-C, 143 by SIGTERM, else 1 (mission failure or LIMIT)."""
        if self.success:
            return 0
        if self.input_error:
            return 2
        if self.status == "PREEMPTED" and "SIGTERM" in self.reason:
            return 143
        if self.status == "PREEMPTED" and ("SIGINT" in self.reason or "interrupted" in self.reason):
            return 130
        return 1

    def to_json(self) -> dict[str, Any]:
        return {
            "scene": self.scene,
            "success": self.success,
            "status": self.status,
            "reason": self.reason,
            "goal": _pose(self.goal),
            "final_robot": _pose(self.final_robot),
            "goal_error_m": _num(self.goal_error_m),
            "goal_error_deg": _num(self.goal_error_deg),
            "sim_time_s": _num(self.sim_time_s),
            "wall_time_s": _num(self.wall_time_s),
            "hypothesis": self.hypothesis,
            "plan_history": list(self.plan_history),
            "obstacles": {o.id: o.to_json() for o in self.obstacles},
            "contact_switches": self.contact_switches,
            "replans": self.replans,
            "llm_requests": self.llm_requests,
            "llm_fallbacks": self.llm_fallbacks,
            "collisions_with_fixed": self.collisions_with_fixed,
            "plans": self.plans,
            "ticks": self.ticks,
            "faults": list(self.faults),
            "execution_failures": list(self.execution_failures),
            "error_code": self.error_code,
            "errors": [dict(e) for e in self.errors],
            "robot_stopped": self.robot_stopped,
            "settings": dict(self.settings),
            "config": dict(self.config),
            "substitutions": [dict(x) for x in self.substitutions],
            "files": dict(self.files),
        }

    def write(self, path: str | Path) -> Path:
        """Write the report atomically: a reader (or a second Ctrl-C) never sees half a file."""
        return write_json_atomically(path, self.to_json(), "the report")

    def summary(self) -> str:
        """A few human lines for the terminal."""
        def f(v: float | None, unit: str, fmt: str = ".2f") -> str:
            return "-" if v is None else f"{v:{fmt}} {unit}"
        head = "SUCCESS" if self.success else f"{self.status}: {self.reason}"
        hyp = (self.hypothesis or {}).get("label", "-")
        lines = [
            f"mission {self.scene}: {head}",
            f"  hypothesis {hyp}, goal error {f(self.goal_error_m, 'm', '.3f')} / {f(self.goal_error_deg, 'deg', '.1f')}, "
            f"sim {self.sim_time_s:.1f} s, wall {self.wall_time_s:.1f} s",
            f"  replans {self.replans}, contact switches {self.contact_switches}, "
            f"LLM fallbacks {self.llm_fallbacks} ({self.llm_requests} LLM requests), "
            f"collisions with fixed {self.collisions_with_fixed}",
        ]
        for o in self.obstacles:
            if o.target is not None:
                lines.append(f"  {o.id}: target error {f(o.error_m, 'm', '.3f')} / {f(o.error_deg, 'deg', '.1f')}")
        return "\n".join(lines)


def executed_plan_index(plans: list[Any]) -> int | None:
    """Index of the plan whose selection was executed last (a later plan without one was not executed)."""
    chosen = [i for i, p in enumerate(plans) if p.selected_hypothesis is not None]
    return chosen[-1] if chosen else None


def write_json_atomically(path: str | Path, data: Any, what: str) -> Path:
    """``data`` as JSON in ``path``, through a temporary file in the same directory and a rename."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        tmp.write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
        os.replace(tmp, path)
    except OSError as exc:
        try:
            tmp.unlink()
        except OSError:
            pass
        raise UserError(f"{path}: cannot write {what} ({exc.strerror})") from None
    return path


def _pose(p: Pose2 | None) -> list[float] | None:
    return None if p is None else [round(v, 4) for v in p.as_deg_list()]


def _num(v: float | None) -> float | None:
    return None if v is None or not math.isfinite(v) else round(float(v), 4)


def hypothesis_json(hypothesis: Any) -> dict[str, Any] | None:
    """The executed hypothesis in the plan JSON form (without its dense route, which the PNG shows)."""
    if hypothesis is None:
        return None
    data = hypothesis.to_json() if callable(getattr(hypothesis, "to_json", None)) else {"label": str(hypothesis)}
    data = dict(data)
    route = data.pop("route", None)
    if route is not None:
        data["route_poses"] = len(route)
    for rel in data.get("relocations", []) or []:
        path = rel.pop("push_path", None)
        if path is not None:
            rel["push_path_poses"] = len(path)
    return data


def relocation_targets(hypotheses: list[Any]) -> dict[str, Pose2]:
    """Per obstacle, the target of the last executed hypothesis that relocates it."""
    out: dict[str, Pose2] = {}
    for hyp in hypotheses:
        for rel in getattr(hyp, "relocations", None) or []:
            out[rel.obstacle] = rel.target
    return out


def goal_reached(report: MissionReport) -> bool:
    err_m, err_deg = report.goal_error_m, report.goal_error_deg
    return err_m is not None and err_deg is not None and err_m <= GOAL_TOLERANCE_M and err_deg <= GOAL_TOLERANCE_DEG
