"""Generalisation benchmark (issue 16): `namo-bt plan` (and `run`) on procedurally generated scenes.

Scenes come from ``tools/gen_scenes.py`` (solvable by construction, so every failure is the planner's or
the executor's). Each scene is planned with ``namo-bt plan SCENE --json`` in a child process; with
``--run`` the full simulated mission ``namo-bt run`` follows. Measured per scene: outcome, the plan's own
``timing_s.total``, wall time, and the peak resident memory of the child (``os.wait4`` rusage: the largest
process of the child's tree, e.g. `namo-bt run` or its spawned simulator). For runs: the report's status,
reason, sim time, ``collisions_with_fixed``, and every box the executed plans did not relocate (no
``target`` in the report) that still moved more than 5 cm ("distractor moved").

Output (``--out``): ``scenes/*.yaml``, ``plans/*.json``, ``runs/<scene>/`` (reports), ``results.jsonl``
(one raw record per scene) and ``summary.md`` (the tables printed at the end): success per family,
failure taxonomy (stage, node, normalised reason), plan time median / p95, detour decisions and the
``large_room`` scale curve (10, 50, 100, 200 scattered boxes in 30 x 30 m).

    .venv/bin/python tools/bench_generalization.py --per-family 2 [--run] [--physics faithful] [--jobs 2]

``--robot L,W`` plans and runs every scene with a robot of that footprint instead of the default 0.9 x 0.6
(no larger: the scenes stay solvable by construction, see ``gen_scenes.with_robot``), for robots that are
not ours; a base shorter than 0.62 m cannot carry the arm, so add ``--plan-arg=--pusher=body`` for one.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

import gen_scenes  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
NAMO_BT = ROOT / ".venv" / "bin" / "namo-bt"
DISTRACTOR_MOVE_M = 0.05
SCALE_COUNTS = (10, 50, 100, 200)
SCALE_SIZE = 30.0


# ======================================================================================================
# Child processes
# ======================================================================================================

@dataclass
class Proc:
    """A finished child: exit code (None when killed at the timeout), wall time, peak RSS, output."""

    rc: int | None
    wall_s: float
    peak_mb: float | None
    stdout: str
    stderr: str

    @property
    def timed_out(self) -> bool:
        return self.rc is None


def _stop_group(pid: int, fired: threading.Event) -> None:
    """Timeout: SIGTERM the child's process group (namo-bt run then writes a partial report), then SIGKILL."""
    fired.set()
    for sig, pause in ((signal.SIGTERM, 15.0), (signal.SIGKILL, 0.0)):
        try:
            os.killpg(pid, sig)
        except ProcessLookupError:
            return
        time.sleep(pause)


def run_cli(argv: list[str], timeout: float) -> Proc:
    """Run ``argv`` in its own session; reap it with ``os.wait4`` to get this child's own peak memory."""
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        t0 = time.perf_counter()
        proc = subprocess.Popen(argv, stdout=out, stderr=err, stdin=subprocess.DEVNULL, start_new_session=True,
                                cwd=ROOT)
        fired = threading.Event()
        timer = threading.Timer(timeout, _stop_group, (proc.pid, fired))
        timer.daemon = True
        timer.start()
        _, status, usage = os.wait4(proc.pid, 0)
        timer.cancel()
        wall = time.perf_counter() - t0
        proc.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0)
        err.seek(0)
        rc = None if fired.is_set() else proc.returncode
        return Proc(rc, wall, usage.ru_maxrss / 1024.0, out.read().decode(errors="replace"),
                    err.read().decode(errors="replace"))


# ======================================================================================================
# Reasons
# ======================================================================================================

def normalise_reason(text: str, box_ids: list[str] | tuple[str, ...] = ()) -> str:
    """A reason string with box ids, numbers and rejection counts taken out, so alike failures group.

    ``(in_route_corridor 193, placement_occupied 108)`` becomes ``(mostly in_route_corridor)``: the counts
    and the order of the minor categories vary from scene to scene.
    """
    s = text.strip()
    for bid in sorted(box_ids, key=len, reverse=True):
        s = re.sub(rf"(?<![\w-]){re.escape(bid)}(?![\w-])", "<box>", s)
    s = re.sub(r"\(([a-z_]+) \d+(?:, [a-z_]+ \d+)*\)", r"(mostly \1)", s)
    s = re.sub(r"[-+]?\d+(?:\.\d+)?", "#", s)
    return re.sub(r"\s+", " ", s)[:200]


def last_error_line(stderr: str) -> str:
    """The CLI's one-line error (``namo-bt plan: error: ...``), a traceback's exception line, else the last line."""
    lines = [ln.strip() for ln in stderr.splitlines() if ln.strip()]
    errors = [ln for ln in lines if ": error:" in ln]
    if errors:
        return errors[-1]
    if any(ln.startswith("Traceback") for ln in lines):
        return "uncaught " + lines[-1]
    return lines[-1] if lines else ""


def keep_stderr(proc: Proc, path: Path) -> None:
    """Keep a child's stderr next to its outputs (for tracebacks and warnings)."""
    if proc.stderr.strip():
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(proc.stderr)


def split_node(reason: str) -> tuple[str, str]:
    """``MainTree/.../Node: message`` -> (``Node``, ``message``); no tree path -> ("", reason)."""
    m = re.match(r"^((?:[\w.-]+/)+[\w.-]+|[A-Z]\w+): (.*)$", reason.strip(), re.S)
    if m is None:
        return "", reason.strip()
    return m.group(1).rsplit("/", 1)[-1], m.group(2)


# ======================================================================================================
# Plan and run records
# ======================================================================================================

@dataclass
class PlanResult:
    """`namo-bt plan` on one scene."""

    rc: int | None
    solved: bool
    selected: str | None = None              # hypothesis label
    strategy: str | None = None              # navigation-only | namo
    J_total: float | None = None
    boxes_moved: list[str] = field(default_factory=list)
    plan_time_s: float | None = None         # the plan's own timing_s.total
    wall_s: float = 0.0
    peak_mb: float | None = None
    node: str = ""                           # failing hypothesis label(s), "input", "timeout" or "crash"
    reason: str = ""


@dataclass
class RunResult:
    """`namo-bt run` on one scene (its report.json), or why it was not run."""

    rc: int | None
    success: bool
    status: str
    node: str = ""
    reason: str = ""
    sim_time_s: float | None = None
    wall_s: float = 0.0
    peak_mb: float | None = None
    replans: int | None = None
    collisions_with_fixed: int | None = None
    relocated: list[str] = field(default_factory=list)
    distractors_moved: dict[str, float] = field(default_factory=dict)   # id -> moved m (> 5 cm)
    goal_error_m: float | None = None
    plan_history: list[str] = field(default_factory=list)


@dataclass
class SceneResult:
    """One benchmark scene: what it is and what plan/run did with it."""

    name: str
    family: str
    seed: int
    params: dict[str, Any]
    path: str
    boxes: int
    witness: list[str]
    blocked: bool
    detour_extra_m: float | None
    plan: PlanResult | None = None
    run: RunResult | None = None

    @property
    def scale(self) -> bool:
        return bool(self.params)


def plan_failure(data: dict[str, Any]) -> tuple[str, str]:
    """(node, reason) of an infeasible plan: its NAMO hypotheses' reasons (else every hypothesis')."""
    hyps = data.get("hypotheses") or []
    failing = [h for h in hyps if h.get("strategy") == "namo"] or hyps
    labels = "+".join(h.get("label", "?") for h in failing) or "no hypotheses"
    reasons = "; ".join(dict.fromkeys(h.get("reason", "infeasible") for h in failing)) or "no hypotheses"
    return labels, reasons


def parse_plan(proc: Proc, json_path: Path) -> PlanResult:
    """PlanResult from the child's exit code, its plan JSON and its stderr."""
    res = PlanResult(proc.rc, False, wall_s=proc.wall_s, peak_mb=proc.peak_mb)
    if proc.timed_out:
        res.node, res.reason = "timeout", f"no plan within {proc.wall_s:.0f} s"
        return res
    data = json.loads(json_path.read_text()) if json_path.exists() else None
    if data is None:
        res.node = "input" if proc.rc == 2 else "crash"
        res.reason = re.sub(r"^namo-bt plan: error: \S+?: ", "", last_error_line(proc.stderr)) or f"exit {proc.rc}"
        return res
    res.plan_time_s = (data.get("timing_s") or {}).get("total")
    sel = data.get("selected")
    if sel is None:
        res.node, res.reason = plan_failure(data)
        return res
    h = data["hypotheses"][sel]
    res.solved, res.selected, res.strategy, res.J_total = proc.rc == 0, h.get("label"), h.get("strategy"), h.get("J_total")
    res.boxes_moved = list(dict.fromkeys(r["obstacle"] for r in h.get("relocations") or []))
    return res


def parse_run(proc: Proc, report_path: Path) -> RunResult:
    """RunResult from `namo-bt run`'s report.json (or its stderr when no report was written)."""
    if not report_path.exists():
        node = "timeout" if proc.timed_out else "input" if proc.rc == 2 else "crash"
        return RunResult(proc.rc, False, "NO REPORT", node, last_error_line(proc.stderr) or f"exit {proc.rc}",
                         wall_s=proc.wall_s, peak_mb=proc.peak_mb)
    rep = json.loads(report_path.read_text())
    node, reason = split_node(rep.get("reason") or "")
    obstacles = rep.get("obstacles") or {}
    moved = {k: o["moved_m"] for k, o in obstacles.items()
             if o.get("target") is None and (o.get("moved_m") or 0.0) > DISTRACTOR_MOVE_M}
    return RunResult(
        proc.rc, bool(rep.get("success")), rep.get("status", "?"), node, reason, rep.get("sim_time_s"),
        proc.wall_s, proc.peak_mb, rep.get("replans"), rep.get("collisions_with_fixed"),
        [k for k, o in obstacles.items() if o.get("target") is not None], moved, rep.get("goal_error_m"),
        list(rep.get("plan_history") or []))


# ======================================================================================================
# Benchmark
# ======================================================================================================

@dataclass
class Options:
    out: Path
    timeout: float
    run: bool
    run_all: bool
    physics: str
    plan_args: list[str]


def plan_scene(s: SceneResult, opt: Options) -> PlanResult:
    json_path = opt.out / "plans" / f"{s.name}.json"
    json_path.unlink(missing_ok=True)
    argv = [str(NAMO_BT), "plan", s.path, "--json", str(json_path), "--quiet", *opt.plan_args]
    proc = run_cli(argv, opt.timeout)
    keep_stderr(proc, json_path.with_suffix(".stderr.txt"))
    return parse_plan(proc, json_path)


def run_scene(s: SceneResult, opt: Options) -> RunResult:
    run_dir = opt.out / "runs" / s.name
    report = run_dir / "report.json"
    report.unlink(missing_ok=True)
    argv = [str(NAMO_BT), "run", s.path, "--out", str(run_dir), "--no-pictures",
            "--quiet", "--physics", opt.physics, "--timeout", f"{opt.timeout:g}", *opt.plan_args]
    proc = run_cli(argv, opt.timeout + 60.0)
    keep_stderr(proc, run_dir / "stderr.txt")
    return parse_run(proc, report)


def bench_scene(s: SceneResult, opt: Options) -> SceneResult:
    """Plan, and with ``--run`` execute, one scene (runs skipped after a failed plan unless --run-all)."""
    s.plan = plan_scene(s, opt)
    if opt.run and not s.scale:
        if s.plan.solved or opt.run_all:
            s.run = run_scene(s, opt)
        else:
            s.run = RunResult(None, False, "NOT RUN", "plan", "not run: `namo-bt plan` found no plan")
    return s


def progress_line(i: int, n: int, s: SceneResult) -> str:
    p = s.plan
    t = "-" if p.plan_time_s is None else f"{p.plan_time_s:.2f} s"
    what = f"{p.selected} moves {','.join(p.boxes_moved) or '-'}" if p.solved else f"FAIL {p.node}: {p.reason[:90]}"
    line = f"[{i:>3}/{n}] {s.name:<32} plan {t:>8} {p.peak_mb or 0:6.0f} MB  {what}"
    if s.run is not None:
        r = s.run
        sim = "-" if r.sim_time_s is None else f"{r.sim_time_s:.0f} s"
        line += f" | run {r.status} sim {sim}" + ("" if r.success else f" {r.node}: {r.reason[:80]}")
    return line


def detour_extra(description: str) -> float | None:
    m = re.search(r"\(\+([\d.]+) m\)", description)
    return float(m.group(1)) if m else None


def make_scene(out: Path, family: str, seed: int, params: dict[str, Any],
               robot: tuple[float, float] | None = None) -> SceneResult:
    """Generate one scene (with ``robot``'s footprint instead of the default, :func:`gen_scenes.with_robot`),
    write it under out/scenes and describe it."""
    g = gen_scenes.generate_detailed(family, seed, validate=False, **params)
    scene = g.scene if robot is None else gen_scenes.with_robot(g.scene, robot)
    path = gen_scenes.write_scene(scene, out / "scenes")
    return SceneResult(scene["name"], family, seed, params, str(path), len(scene["movable"]),
                       [p.box for p in g.witness.pushes], g.blocked, detour_extra(scene["description"]))


def make_scenes(out: Path, families: list[str], per_family: int, seed: int, scale: bool,
                robot: tuple[float, float] | None = None) -> list[SceneResult]:
    scenes = [make_scene(out, f, seed + i, {}, robot) for f in families for i in range(per_family)]
    if scale:
        scenes += [make_scene(out, "large_room", seed, {"n_boxes": n, "size": SCALE_SIZE}, robot)
                   for n in SCALE_COUNTS]
    return scenes


def run_all(scenes: list[SceneResult], opt: Options, jobs: int) -> list[SceneResult]:
    """Benchmark every scene (``jobs`` at a time), printing one progress line each and appending JSONL."""
    lock, done = threading.Lock(), [0]
    raw = opt.out / "results.jsonl"
    raw.write_text("")

    def one(s: SceneResult) -> SceneResult:
        bench_scene(s, opt)
        with lock:
            done[0] += 1
            print(progress_line(done[0], len(scenes), s), flush=True)
            with raw.open("a") as fh:
                fh.write(json.dumps(asdict(s)) + "\n")
        return s

    with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        return list(pool.map(one, scenes))


# ======================================================================================================
# Markdown summary
# ======================================================================================================

def md_table(headers: list[str], rows: list[list[Any]]) -> str:
    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(str(c).replace("|", "\\|") for c in r) + " |" for r in rows]
    return "\n".join(lines)


def p95(values: list[float]) -> float | None:
    """Nearest-rank 95th percentile (the largest value for fewer than 20 samples)."""
    if not values:
        return None
    v = sorted(values)
    return v[max(0, -(-95 * len(v) // 100) - 1)]


def median(values: list[float]) -> float | None:
    return statistics.median(values) if values else None


def fmt(v: float | None, spec: str = ".2f") -> str:
    return "-" if v is None else format(v, spec)


def frac(k: int, n: int) -> str:
    return f"{k}/{n} ({100 * k / n:.0f} %)" if n else "-"


def family_rows(scenes: list[SceneResult], with_run: bool) -> list[list[Any]]:
    """Per family and overall: plan/run success, plan time median/p95, wall and memory medians."""
    groups: dict[str, list[SceneResult]] = {}
    for s in scenes:
        groups.setdefault(s.family, []).append(s)
    rows = []
    for name, group in [*groups.items(), ("**all**", scenes)]:
        times = [s.plan.plan_time_s for s in group if s.plan.plan_time_s is not None]
        row = [name, len(group), frac(sum(s.plan.solved for s in group), len(group))]
        if with_run:
            row.append(frac(sum(bool(s.run and s.run.success) for s in group), len(group)))
        row += [fmt(median(times)), fmt(p95(times)), fmt(median([s.plan.wall_s for s in group]), ".1f"),
                fmt(median([s.plan.peak_mb for s in group if s.plan.peak_mb]), ".0f")]
        rows.append(row)
    return rows


def box_ids(s: SceneResult) -> list[str]:
    import yaml

    return [m["id"] for m in (yaml.safe_load(Path(s.path).read_text()).get("movable") or [])]


def failures(scenes: list[SceneResult]) -> list[tuple[str, str, str, str]]:
    """(stage, node, normalised reason, scene) for every failed plan and every failed run that ran."""
    out = []
    for s in scenes:
        ids = box_ids(s)
        if not s.plan.solved:
            out.append(("plan", s.plan.node, normalise_reason(s.plan.reason, ids), s.name))
        if s.run is not None and not s.run.success and s.run.status != "NOT RUN":
            out.append(("run", s.run.node or s.run.status, normalise_reason(s.run.reason, ids), s.name))
    return out


def taxonomy_rows(scenes: list[SceneResult]) -> list[list[Any]]:
    groups: dict[tuple[str, str, str], list[str]] = {}
    for stage, node, reason, name in failures(scenes):
        groups.setdefault((stage, node, reason), []).append(name)
    ordered = sorted(groups.items(), key=lambda kv: (kv[0][0], -len(kv[1])))
    return [[st, nd, rs, len(names), ", ".join(names[:6]) + (" …" if len(names) > 6 else "")]
            for (st, nd, rs), names in ordered]


def detour_rows(scenes: list[SceneResult]) -> list[list[Any]]:
    return [[s.name, fmt(s.detour_extra_m, ".1f"), s.plan.selected or f"fail ({s.plan.node})",
             fmt(s.plan.J_total), ",".join(s.plan.boxes_moved) or "-"]
            for s in scenes if s.family == "detour"]


def scale_rows(scenes: list[SceneResult]) -> list[list[Any]]:
    rows = []
    for s in scenes:
        p = s.plan
        outcome = f"solved ({p.selected})" if p.solved else f"fail: {p.node}: {p.reason[:80]}"
        rows.append([s.params.get("n_boxes"), outcome, fmt(p.plan_time_s), fmt(p.wall_s, ".1f"), fmt(p.peak_mb, ".0f")])
    return rows


def run_rows(scenes: list[SceneResult]) -> list[list[Any]]:
    """Per family: run success, sim time, distractors moved > 5 cm, collisions with fixed, replans."""
    groups: dict[str, list[SceneResult]] = {}
    for s in scenes:
        groups.setdefault(s.family, []).append(s)
    rows = []
    for name, group in [*groups.items(), ("**all**", scenes)]:
        ran = [s.run for s in group if s.run is not None and s.run.status not in ("NOT RUN",)]
        moved = [f"{s.name}:{k} {v:.2f} m" for s in group if s.run for k, v in s.run.distractors_moved.items()]
        rows.append([name, frac(sum(r.success for r in ran), len(group)), len(ran),
                     fmt(median([r.sim_time_s for r in ran if r.success and r.sim_time_s is not None]), ".1f"),
                     fmt(median([r.wall_s for r in ran]), ".1f"),
                     fmt(median([r.peak_mb for r in ran if r.peak_mb]), ".0f"), len(moved),
                     sum(r.collisions_with_fixed or 0 for r in ran), sum(r.replans or 0 for r in ran)])
    return rows


def targets_text(main: list[SceneResult], scale: list[SceneResult], with_run: bool) -> list[str]:
    """The issue's targets next to what this run measured."""
    times = [s.plan.plan_time_s for s in main if s.plan.plan_time_s is not None]
    lines = [f"- planning median {fmt(median(times))} s (target < 0.5), p95 {fmt(p95(times))} s (target < 2); "
             f"plan success {frac(sum(s.plan.solved for s in main), len(main))}"]
    if with_run:
        ok = sum(bool(s.run and s.run.success) for s in main)
        moved = sum(len(s.run.distractors_moved) for s in main if s.run)
        coll = sum(s.run.collisions_with_fixed or 0 for s in main if s.run)
        lines.append(f"- end-to-end success {frac(ok, len(main))} (target >= 95 % default physics, >= 90 % faithful, "
                     f"on >= 100 scenes); distractors moved > 5 cm: {moved} (target 0); collisions with fixed: "
                     f"{coll} (target 0)")
    big = [s for s in scale if s.params.get("n_boxes") == max(SCALE_COUNTS)]
    for s in big:
        lines.append(f"- {s.name}: plan {fmt(s.plan.plan_time_s)} s (target < 2), peak {fmt(s.plan.peak_mb, '.0f')} MB "
                     f"(target < 500), {'solved' if s.plan.solved else 'not solved'}")
    return lines


NOTES = """Notes. Plan time is the plan's own `timing_s.total` (planning only, without Python start-up and scene
loading); wall time is the whole child process. Peak memory is the child's `ru_maxrss` from `os.wait4`
(largest process of its tree). A failure's *node* is the failing hypothesis (plan) or the last node of the
tree path in the report's `reason` (run); reasons are normalised (box ids -> `<box>`, numbers -> `#`,
rejection counts -> the largest category). A *distractor* is a box that no executed plan relocated (no
`target` in the report); it counts when it ended > 5 cm from its start. `collisions_with_fixed` is the report's
own count (robot footprint > 2 cm inside a fixed obstacle). Not measurable from the report: contacts between
the robot and boxes it was not pushing, box-box collisions, and box-wall contacts."""


def summary_markdown(scenes: list[SceneResult], args: argparse.Namespace) -> str:
    """The whole Markdown summary of one benchmark run."""
    main = [s for s in scenes if not s.scale]
    scale = [s for s in scenes if s.scale]
    with_run = any(s.run is not None for s in main)
    head = ["family", "scenes", "plan solved"] + (["run success"] if with_run else []) + \
        ["plan s median", "plan s p95", "plan wall s median", "plan peak MB median"]
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    parts = [
        "# Generalisation benchmark",
        f"`{' '.join(sys.argv)}` — {time.strftime('%Y-%m-%d %H:%M')}, {os.cpu_count()} CPUs, load average "
        f"{load:.1f} at the end, jobs {args.jobs}, physics {args.physics}, seeds {args.seed}..{args.seed + args.per_family - 1}"
        + ("" if args.robot is None else f", robot {args.robot[0]:g} x {args.robot[1]:g} m"),
        "## Success per family", md_table(head, family_rows(main, with_run)),
        "## Targets (issue 16)", "\n".join(targets_text(main, scale, with_run)),
        "## Failure taxonomy", md_table(["stage", "node", "reason (normalised)", "count", "scenes"], taxonomy_rows(main))
        if failures(main) else "no failures",
    ]
    if with_run:
        parts += ["## Missions", md_table(["family", "run success", "runs", "sim s median (successes)", "run wall s median",
                                           "run peak MB median", "distractors moved > 5 cm", "collisions with fixed", "replans"], run_rows(main))]
        moved = [f"{s.name}: {k} {v:.2f} m" for s in main if s.run for k, v in s.run.distractors_moved.items()]
        parts += ["Distractors moved: " + ("; ".join(moved) if moved else "none")]
    if any(s.family == "detour" for s in main):
        parts += ["## Detour or interact", md_table(["scene", "detour extra m (straight lines)", "selected",
                                                     "J_total", "boxes moved"], detour_rows(main))]
    if scale:
        parts += [f"## Scale: large_room {SCALE_SIZE:g} x {SCALE_SIZE:g} m (seed {args.seed}), plan only",
                  md_table(["scattered boxes", "outcome", "plan s", "wall s", "peak MB"], scale_rows(scale))]
    parts.append(NOTES)
    return "\n\n".join(parts) + "\n"


def config_args(path: str | None) -> list[str]:
    """``--config FILE`` (absolute, the children run elsewhere) for `namo-bt plan`/`run`, or nothing."""
    return [] if path is None else ["--config", str(Path(path).resolve())]


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--per-family", type=int, default=10, help="scenes per family (default 10)")
    ap.add_argument("--seed", type=int, default=0, help="first seed (default 0)")
    ap.add_argument("--families", help=f"comma-separated subset of: {', '.join(gen_scenes.FAMILIES)}")
    ap.add_argument("--run", action="store_true", help="also execute each mission with `namo-bt run`")
    ap.add_argument("--run-all", action="store_true", help="with --run: run even where `namo-bt plan` failed")
    ap.add_argument("--physics", choices=("default", "faithful"), default="default", help="physics preset of runs")
    ap.add_argument("--jobs", type=int, default=1, help="scenes in parallel (default 1; timings suffer above the core count)")
    ap.add_argument("--out", default="runs/bench-generalization", help="output directory")
    ap.add_argument("--timeout", type=float, default=300.0, help="seconds per scene and command (default 300)")
    ap.add_argument("--no-scale", action="store_true", help="skip the large_room scale curve")
    ap.add_argument("--plan-arg", action="append", default=[], metavar="ARG",
                    help="extra argument for `namo-bt plan`/`run` (repeatable), e.g. --plan-arg=--pusher=body")
    ap.add_argument("--config", metavar="FILE", help="tunables file passed to `namo-bt plan`/`run` (--config)")
    ap.add_argument("--robot", type=gen_scenes.parse_footprint, metavar="L,W",
                    help="plan and run with this robot footprint (m) instead of the default 0.9 x 0.6; no larger "
                         "than it (the scenes stay solvable by construction)")
    return ap.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    out = Path(args.out)
    for sub in ("scenes", "plans", "runs"):
        (out / sub).mkdir(parents=True, exist_ok=True)
    families = gen_scenes.parse_families(args.families)
    try:
        scenes = make_scenes(out, families, args.per_family, args.seed, not args.no_scale, args.robot)
    except ValueError as exc:
        raise SystemExit(f"bench_generalization: {exc}") from None
    print(f"{len(scenes)} scenes in {out / 'scenes'}; planning" + (" and running" if args.run else ""), flush=True)
    opt = Options(out, args.timeout, args.run, args.run_all, args.physics, list(args.plan_arg) + config_args(args.config))
    results = run_all(scenes, opt, args.jobs)
    text = summary_markdown(results, args)
    (out / "summary.md").write_text(text)
    print("\n" + text)
    print(f"raw results: {out / 'results.jsonl'}; summary: {out / 'summary.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
