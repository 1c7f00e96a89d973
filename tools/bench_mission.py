"""Mission benchmark: `namo-bt run` on every built-in scene, plus the paper's Fig. 8 comparison.

Per scene (spawned lock-step PyBullet backend, default options): success, executed hypothesis, sim time,
wall time, replans, contact switches, goal error. Fig. 8 (Simulation Scene 2): discrete-contact pushing
(L/C/R arm contact) on the planner's choice; robot-body pushing (no arm) executing that same L/C/R plan, as
in the paper; then the centre-anchor-only arm ablation and robot-body pushing on plans made for them (the
planner plans each relocation for the pusher's modes and contact base poses, ``namo_bt.pushers``), and
robot-body pushing forced onto the longer NAMO-B; with
completion (sim) times, how close each relocated box came to its planned target and the first execution
failure (what made the executive replan). Every run's full output (report.json, pictures, tree log) lands
in ``--out``.

    .venv/bin/python tools/bench_mission.py [--scenes a,b] [--skip-fig8] [--markdown FILE.md]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from namo_bt.sim.physics import PHYSICS_PRESETS

from namo_bt.config import CONFIG_HELP, DEFAULTS, NamoConfig, load_config
from namo_bt.errors import UserError
from namo_bt.mission import Mission, MissionConfig
from namo_bt.report import MissionReport
from namo_bt.scene import builtin_scene_names

FIG8_SCENE = "paper-scene-2"
#: (pusher, pusher the relocations are planned for, forced hypothesis, label)
FIG8_RUNS = (("lcr", "lcr", None, "discrete contact (L/C/R), planner's choice"),
             ("body", "lcr", None, "robot-body pushing on the L/C/R plan (the paper's setting)"),
             ("center", "center", None, "arm, centre anchor only, planned for it"),
             ("body", "body", None, "robot-body pushing, planned for it"),
             ("body", "body", "NAMO-B", "robot-body pushing, planned for it, NAMO-B forced"))


def run_one(scene: str, out: Path, *, controller: str, pusher: str = "lcr", plan_pusher: str | None = None,
            hypothesis: str | None = None, timeout_s: float, pictures: bool,
            physics: str = "default", configuration: NamoConfig = DEFAULTS) -> MissionReport:
    planned = f", planned for {plan_pusher}" if plan_pusher and plan_pusher != pusher else ""
    print(f"[bench] {scene} (pusher {pusher}{planned}{', ' + hypothesis if hypothesis else ''}) ...",
          file=sys.stderr, flush=True)
    config = MissionConfig(scene=scene, out_dir=out, controller=controller, pusher=pusher, plan_pusher=plan_pusher,
                           hypothesis=hypothesis, quiet=True, pictures=pictures, animation=False, timeout_s=timeout_s,
                           physics=physics, configuration=configuration)
    report = Mission(config).run()
    if report.exit_code in (130, 143):              # Ctrl-C / SIGTERM: stop the whole benchmark
        raise SystemExit(report.exit_code)
    print(f"[bench]   {'ok' if report.success else report.status + ': ' + report.reason[:160]}", file=sys.stderr,
          flush=True)
    return report


def _f(v: float | None, fmt: str = ".1f") -> str:
    return "-" if v is None else f"{v:{fmt}}"


def scene_table(reports: list[MissionReport]) -> str:
    lines = ["| scene | success | executed hypothesis (plans) | sim time s | wall time s | replans | contact switches "
             "| goal error m / deg |",
             "|---|---|---|---|---|---|---|---|"]
    for r in reports:
        hyp = (r.hypothesis or {}).get("label", "-")
        history = " → ".join(r.plan_history) if len(r.plan_history) > 1 else hyp
        lines.append(f"| {r.scene} | {'yes' if r.success else 'NO'} | {history} | {_f(r.sim_time_s)} | "
                     f"{_f(r.wall_time_s)} | {r.replans} | {r.contact_switches} | "
                     f"{_f(r.goal_error_m, '.2f')} / {_f(r.goal_error_deg, '.0f')} |")
    return "\n".join(lines)


def fig8_table(rows: list[tuple[str, MissionReport]]) -> str:
    lines = ["| pushing | executed hypothesis (plans) | success | completion (sim) s | wall s | replans | "
             "contact switches | relocated boxes: error to target m / deg | first execution failure |",
             "|---|---|---|---|---|---|---|---|---|"]
    for label, r in rows:
        history = " → ".join(r.plan_history) or "-"
        failures = list(r.execution_failures) or ([r.reason] if not r.success and r.reason else [])
        why = failures[0].replace("|", "/")[:140] if failures else ""
        boxes = ", ".join(f"{o.id} {_f(o.error_m, '.2f')} / {_f(o.error_deg, '.0f')}"
                          for o in r.obstacles if o.target is not None) or "-"
        lines.append(f"| {label} | {history} | {'yes' if r.success else 'NO'} | "
                     f"{_f(r.sim_time_s) if r.success else '-'} | {_f(r.wall_time_s)} | {r.replans} | "
                     f"{r.contact_switches} | {boxes} | {why} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", help="comma-separated scene names (default: every built-in scene)")
    ap.add_argument("--skip-scenes", action="store_true", help="only the Fig. 8 comparison")
    ap.add_argument("--skip-fig8", action="store_true", help="no Fig. 8 comparison")
    ap.add_argument("--controller", default="analytic", choices=("analytic", "learned"))
    ap.add_argument("--timeout", type=float, default=900.0, help="wall-clock limit per mission (s)")
    ap.add_argument("--out", default="runs/bench-mission", help="output directory (one sub-directory per run)")
    ap.add_argument("--no-pictures", action="store_true")
    ap.add_argument("--markdown", metavar="FILE.md", help="also write the tables to FILE.md")
    ap.add_argument("--physics", default="default", choices=tuple(PHYSICS_PRESETS),
                    help="physics preset of the spawned simulator (default default)")
    ap.add_argument("--config", metavar="FILE", help=CONFIG_HELP)
    args = ap.parse_args(argv)
    try:
        tunables = load_config(args.config)
    except UserError as exc:
        print(f"bench_mission: {exc}", file=sys.stderr)
        return 2
    out = Path(args.out)
    scenes = args.scenes.split(",") if args.scenes else builtin_scene_names()
    t0 = time.monotonic()
    parts = []
    if not args.skip_scenes:
        reports = [run_one(s, out / s, controller=args.controller, timeout_s=args.timeout,
                           pictures=not args.no_pictures, physics=args.physics, configuration=tunables)
                   for s in scenes]
        parts.append(f"### Built-in scenes (controller {args.controller}, lock-step PyBullet, {args.physics} physics)"
                     f"\n\n" + scene_table(reports))
    if not args.skip_fig8:
        rows = []
        for pusher, plan_pusher, hyp, label in FIG8_RUNS:
            name = f"fig8-{pusher}-plan-{plan_pusher}-{hyp or 'auto'}"
            rows.append((label, run_one(FIG8_SCENE, out / name, controller=args.controller, pusher=pusher,
                                        plan_pusher=plan_pusher, hypothesis=hyp, timeout_s=args.timeout,
                                        pictures=not args.no_pictures, physics=args.physics,
                                        configuration=tunables)))
        parts.append(f"### Fig. 8: {FIG8_SCENE}, discrete contact vs robot-body pushing\n\n" + fig8_table(rows))
    text = "\n\n".join(parts) + f"\n\n(total wall time {time.monotonic() - t0:.0f} s)\n"
    print(text)
    if args.markdown:
        Path(args.markdown).write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
