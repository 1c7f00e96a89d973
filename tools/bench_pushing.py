"""Table II of the paper in our simulator: pushing robustness under heading offsets and floor friction.

Each trial loads a scene into one lock-step PyBullet backend (spawned on loopback, driven over the real
Zenoh client): a 0.6 x 0.6 x 0.5 m box (10 kg by default, ``--box-mass``) with the robot 1.5 m behind it, and the target 2.0 m ahead of
the box along +x with heading 0. The box starts rotated by the setting's heading offset; every trial adds
seeded random perturbations (box position +-5 cm and heading +-3 deg, robot position +-5 cm and heading
+-5 deg). The robot runs the full skill chain (approach, make contact, push with online mode selection and
contact switching) until the box is within the stated tolerance of the target (success) or the timeout.

Methods: (a) ``lcr`` discrete L/C/R contact with the chosen whole-body controller, (b) ``center``:
centre-only contact (same controller and switching), (c) ``body``: robot-body pushing without the arm
(arm stowed, the front of the base pushes the face centre).

Why 10 kg: the Z1's joints are effort limited (30 Nm, joint 2 60 Nm) in the simulator as in the URDF; a
20 kg box at mu = 0.5 needs ~100 N at the pad, more than the extended arm holds, so the arm yields and the
pad slides down the face. ``--box-mass 20`` runs the heavier box.

    .venv/bin/python tools/bench_pushing.py --trials 25 --out bench_out/pushing
    .venv/bin/python tools/bench_pushing.py --controller learned --methods lcr --out runs/table2_learned --resume
    .venv/bin/python tools/bench_pushing.py --controller learned --checkpoint namo_bt/control/checkpoints/wbc_gru_rho0.pt ...
    .venv/bin/python tools/bench_pushing.py --methods lcr --compare analytic=DIR1 learned=DIR2 --out DIR3

Besides success and completion time, every trial records the TCP tracking error of the whole-body controller
(reference given to it vs measured TCP, every control step of the contact and push phases, see
:mod:`namo_bt.control.recorder`): the cross-track part (along the face and vertical: where the pad sits on the
face relative to the commanded anchor) and the full 3-D error (which also holds the press into the face the
push skill commands on purpose). Body pushing does not use the whole-body controller and has no TCP error.
Results are saved after every trial, so ``--resume`` continues an interrupted run where it stopped.
"""

from __future__ import annotations

import argparse
import json
import math
import random
import statistics
import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

from namo_bt.sim.physics import PHYSICS_PRESETS
from namo_bt.skills.link import BackendLink
from namo_bt.skills.push_executor import PushConfig, PushExecutor, PushTask, stow_command
from py_trees.common import Status

from namo_bt.control.factory import CONTROLLERS, make_controller
from namo_bt.control.interface import WholeBodyController
from namo_bt.control.recorder import TrackingRecorder, TrackingStats
from namo_bt.geometry import Pose2
from namo_bt.pushers import PUSHERS
from namo_bt.scene import scene_from_dict
from namo_bt.transport.client import BackendError
from namo_bt.transport.spawn import spawn_backend

BOX_SIZE = [0.6, 0.6, 0.5]
BOX_START = (3.0, 3.0)
ROBOT_START = (1.5, 3.0)
TARGET = Pose2(5.0, 3.0, 0.0)
POSITION_TOL = 0.10
YAW_TOL_DEG = 10.0
TIMEOUT = 15.0
METHOD_LABELS = {"lcr": "(a) LCR contact", "center": "(b) centre-only", "body": "(c) robot body"}


@dataclass(frozen=True)
class Setting:
    group: str
    label: str
    heading_deg: float = 0.0
    friction: float = 0.5
    nonuniform: bool = False


SETTINGS = (
    Setting("Initial heading", "-40 deg", heading_deg=-40.0),
    Setting("Initial heading", "-20 deg", heading_deg=-20.0),
    Setting("Initial heading", "0 deg", heading_deg=0.0),
    Setting("Initial heading", "20 deg", heading_deg=20.0),
    Setting("Initial heading", "45 deg", heading_deg=45.0),
    Setting("Friction", "mu=0.3", friction=0.3),
    Setting("Friction", "mu=0.5", friction=0.5),
    Setting("Friction", "mu=0.7", friction=0.7),
    Setting("Friction", "Nonuniform", nonuniform=True),
)


@dataclass
class TrialOutcome:
    """One trial: success, sim time used, contact switches, failure reason, TCP tracking statistics."""

    ok: bool
    time: float
    switches: int
    reason: str
    tracking: TrackingStats = field(default_factory=TrackingStats)


@dataclass
class Result:
    successes: int = 0
    trials: int = 0
    times: list[float] = field(default_factory=list)
    switches: list[int] = field(default_factory=list)
    failures: list[str] = field(default_factory=list)
    tcp: list[dict[str, float]] = field(default_factory=list)    # TrackingStats per trial (metres)
    outcomes: list[dict] = field(default_factory=list)           # per trial, in trial order

    @property
    def rate(self) -> float:
        return 100.0 * self.successes / self.trials if self.trials else 0.0

    def add(self, index: int, outcome: TrialOutcome) -> None:
        self.trials += 1
        self.switches.append(outcome.switches)
        if outcome.ok:
            self.successes += 1
            self.times.append(outcome.time)
        else:
            self.failures.append(outcome.reason)
        stats = outcome.tracking.as_dict()
        self.tcp.append(stats)
        self.outcomes.append({"trial": index, "ok": outcome.ok, "time": round(outcome.time, 3),
                              "switches": outcome.switches, "reason": outcome.reason,
                              **{k: round(v, 5) for k, v in stats.items()}})

    def time_text(self) -> str:
        if not self.times:
            return "-"
        sd = statistics.pstdev(self.times) if len(self.times) > 1 else 0.0
        return f"{statistics.mean(self.times):.1f} ± {sd:.1f}"

    def tcp_mean(self, key: str) -> float | None:
        """Mean over trials (with TCP data) of one per-trial statistic, in metres."""
        values = [t[key] for t in self.tcp if t.get("steps", 0) > 0 and key in t]
        return statistics.mean(values) if values else None

    def tcp_text(self) -> str:
        """Cross-track TCP error 'median / p95' in cm (means of the per-trial statistics)."""
        med, p95 = self.tcp_mean("cross_median"), self.tcp_mean("cross_p95")
        return "-" if med is None or p95 is None else f"{100 * med:.2f} / {100 * p95:.2f}"

    def tcp_norm_text(self) -> str:
        med = self.tcp_mean("norm_median")
        return "-" if med is None else f"{100 * med:.1f}"


def nonuniform_floor(rng: random.Random) -> list[dict]:
    """0.5 m tiles over the pushing area, each with a random friction in [0.25, 0.85] (box coefficient 1)."""
    tiles = []
    for i in range(10):
        for j in range(6):
            tiles.append({"id": f"tile_{i}_{j}", "center": [1.75 + 0.5 * i, 1.75 + 0.5 * j], "size": [0.5, 0.5],
                          "yaw": 0.0, "friction": round(rng.uniform(0.25, 0.85), 3)})
    return tiles


def trial_scene(setting: Setting, rng: random.Random, mass: float = 20.0) -> dict:
    bx = BOX_START[0] + rng.uniform(-0.05, 0.05)
    by = BOX_START[1] + rng.uniform(-0.05, 0.05)
    yaw = setting.heading_deg + rng.uniform(-3.0, 3.0)
    rx = ROBOT_START[0] + rng.uniform(-0.05, 0.05)
    ry = ROBOT_START[1] + rng.uniform(-0.05, 0.05)
    ryaw = rng.uniform(-5.0, 5.0)
    scene = {
        "name": "bench-pushing",
        "bounds": [0.0, 0.0, 10.0, 6.0],
        "robot": {"footprint": [0.9, 0.6], "start": [rx, ry, ryaw], "goal": [8.0, 3.0, 0.0]},
        "fixed": [],
        "movable": [{"id": "box", "center": [bx, by], "yaw": yaw, "size": BOX_SIZE, "mass": mass,
                     "friction": 1.0 if setting.nonuniform else setting.friction}],
    }
    if setting.nonuniform:
        scene["floor"] = nonuniform_floor(rng)
    return scene


def make_config(method: str, overrides: dict[str, float]) -> PushConfig:
    """The benchmark's PushConfig; ``overrides`` set PushConfig fields, ``mode.<field>`` the mode-selection ones."""
    top = {k: v for k, v in overrides.items() if not k.startswith("mode.")}
    mode = {k[5:]: v for k, v in overrides.items() if k.startswith("mode.")}
    mode_params = replace(PushConfig().mode_params, **mode)
    return PushConfig(contact=method, async_planning=False, position_tolerance=POSITION_TOL,
                      yaw_tolerance=math.radians(YAW_TOL_DEG), mode_params=mode_params, **top)


@dataclass(frozen=True)
class ControllerSpec:
    """Which whole-body controller the trials use: a factory name plus its keyword arguments."""

    name: str
    checkpoint: Path | None = None

    @property
    def label(self) -> str:
        return self.name if self.checkpoint is None else f"{self.name} ({self.checkpoint.name})"

    def make(self) -> WholeBodyController:
        kwargs = {} if self.checkpoint is None else {"checkpoint": self.checkpoint}
        return make_controller(self.name, **kwargs)


def run_trial(client, scene_dict: dict, method: str, controller: ControllerSpec, overrides: dict | None = None
              ) -> TrialOutcome:
    scene = scene_from_dict(scene_dict, "bench-pushing")
    client.load_scene(scene_dict)
    link = BackendLink(client, scene)
    config = make_config(method, overrides or {})
    recorder = TrackingRecorder(controller.make())
    task = PushTask(scene, "box", recorder, config)
    executor = PushExecutor(task, [TARGET])
    obs = link.exchange(stow_command())
    t0 = obs.time
    while executor.status == Status.RUNNING and obs.time - t0 < TIMEOUT:
        obs = link.exchange(executor.tick(obs))
    link.exchange(stow_command())
    ok = executor.status == Status.SUCCESS
    reason = executor.reason if executor.status != Status.RUNNING else "timeout"
    return TrialOutcome(ok, obs.time - t0, task.switches, reason, recorder.summary())


class BackendRunner:
    """One lock-step backend for all trials; respawned (and the trial rerun once) if it dies."""

    def __init__(self, physics: str = "default") -> None:
        self.backend = None
        self.client = None
        self.physics = physics

    def _start(self) -> None:
        self.backend = spawn_backend(trial_scene(SETTINGS[2], random.Random(0)), timeout=120,
                                     extra_args=("--physics", self.physics))
        self.client = self.backend.client()
        self.client.require_backend(20)

    def close(self) -> None:
        if self.client is not None:
            self.client.close()
        if self.backend is not None:
            self.backend.stop()
        self.backend = self.client = None

    def trial(self, scene: dict, method: str, controller: ControllerSpec, overrides: dict) -> TrialOutcome:
        for attempt in (1, 2):
            if self.client is None:
                self._start()
            try:
                return run_trial(self.client, scene, method, controller, overrides)
            except BackendError as exc:
                tail = self.backend.log_tail(5) if self.backend is not None else ""
                print(f"bench_pushing: backend failed ({exc}); restarting it (attempt {attempt})\n{tail}",
                      file=sys.stderr, flush=True)
                self.close()
        raise BackendError("the backend failed twice on the same trial")


def save_results(results: dict[tuple[str, str], Result], path: Path) -> None:
    path.write_text(json.dumps({
        f"{label}|{m}": {"success_pct": r.rate, "trials": r.trials, "successes": r.successes, "times": r.times,
                         "switches": r.switches, "failures": r.failures, "tcp": r.tcp, "outcomes": r.outcomes}
        for (label, m), r in results.items()}, indent=1), encoding="utf-8")


def load_results(path: Path) -> dict[tuple[str, str], Result]:
    """Results of an earlier (interrupted) run, for ``--resume``."""
    if not path.exists():
        return {}
    data = json.loads(path.read_text(encoding="utf-8"))
    out = {}
    for key, r in data.items():
        label, _, method = key.partition("|")
        out[(label, method)] = Result(int(r.get("successes", round(r["success_pct"] * r["trials"] / 100))),
                                      int(r["trials"]), list(r["times"]), list(r["switches"]), list(r["failures"]),
                                      list(r.get("tcp", [])), list(r.get("outcomes", [])))
    return out


def _table_lines(column_labels: list[str], result_at) -> list[str]:
    """Markdown lines of a Table II: one row per setting, success / T_comp / TCP error per labelled column.

    ``result_at(setting_label, column_index)`` gives that cell's :class:`Result` or None.
    """
    head = "| Test | Setting | " + " | ".join(f"{lab} success (%) | {lab} T_comp (s) | {lab} TCP err med / p95 (cm)"
                                              for lab in column_labels) + " |"
    lines = [head, "|---|---|" + "---:|---:|---:|" * len(column_labels)]
    last_group = None
    for s in SETTINGS:
        group = s.group if s.group != last_group else ""
        last_group = s.group
        cells = []
        for k in range(len(column_labels)):
            r = result_at(s.label, k)
            cells += [f"{r.rate:.0f}" if r else "-", r.time_text() if r else "-", r.tcp_text() if r else "-"]
        lines.append(f"| {group} | {s.label} | " + " | ".join(cells) + " |")
    return lines


def markdown_table(results: dict[tuple[str, str], Result], methods: list[str], trials: int, controller: str,
                   mass: float = 10.0, physics: str = "default") -> str:
    lines = _table_lines([METHOD_LABELS[m] for m in methods],
                         lambda setting, k: results.get((setting, methods[k])))
    notes = (f"\n{trials} trials per setting, {TIMEOUT:g} s timeout (sim time, from the robot's start 1.5 m behind "
             f"the box, approach and contact included). Success: box centre within {POSITION_TOL:.2f} m and heading "
             f"within {YAW_TOL_DEG:g} deg of the target 2.0 m ahead (heading 0). T_comp: mean ± std over the "
             f"successful trials. TCP err: cross-track TCP tracking error of the whole-body controller (reference "
             f"vs measured TCP across the pushing direction, every 50 Hz step of the contact and push phases): "
             f"per-trial median / 95th percentile, averaged over all trials. Controller: {controller}; box {mass:g} kg; {physics} physics. "
             f"Uniform-friction rows use the box-floor coefficient μ; "
             f"heading rows μ = 0.5; 'Nonuniform': 0.5 m floor tiles with μ uniform in [0.25, 0.85].\n")
    return "\n".join(lines) + "\n" + notes


def plot(results: dict[tuple[str, str], Result], methods: list[str], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = [s.label for s in SETTINGS]
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(11, 7), sharex=True)
    width = 0.8 / max(1, len(methods))
    for k, m in enumerate(methods):
        xs = [i + (k - (len(methods) - 1) / 2) * width for i in range(len(labels))]
        rates = [results[(s.label, m)].rate if (s.label, m) in results else 0 for s in SETTINGS]
        ax1.bar(xs, rates, width, label=METHOD_LABELS[m])
        means = [statistics.mean(results[(s.label, m)].times) if results.get((s.label, m)) and
                 results[(s.label, m)].times else 0 for s in SETTINGS]
        sds = [statistics.pstdev(results[(s.label, m)].times) if results.get((s.label, m)) and
               len(results[(s.label, m)].times) > 1 else 0 for s in SETTINGS]
        ax2.bar(xs, means, width, yerr=sds, capsize=2, label=METHOD_LABELS[m])
    ax1.set_ylabel("success (%)")
    ax1.set_ylim(0, 105)
    ax1.legend(loc="lower right", fontsize=8)
    ax1.set_title("Pushing robustness (paper Table II, PyBullet)")
    ax2.set_ylabel("completion time (s)")
    ax2.set_xticks(range(len(labels)), labels, rotation=20)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def comparison_table(runs: dict[str, dict[tuple[str, str], Result]], method: str) -> str:
    """Markdown: one row per setting, success / T_comp / TCP error of each labelled run (same method)."""
    labels = list(runs)
    lines = _table_lines(labels, lambda setting, k: runs[labels[k]].get((setting, method)))
    return "\n".join(lines) + f"\n\nMethod {METHOD_LABELS[method]}; columns as in each run's table.md.\n"


def plot_comparison(runs: dict[str, dict[tuple[str, str], Result]], method: str, path: Path) -> None:
    """Bars per setting for each labelled run: success, completion time, cross-track TCP error."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = [s.label for s in SETTINGS]
    fig, axes = plt.subplots(3, 1, figsize=(11, 9), sharex=True)
    width = 0.8 / max(1, len(runs))
    for k, (name, results) in enumerate(runs.items()):
        xs = [i + (k - (len(runs) - 1) / 2) * width for i in range(len(labels))]
        rows = [results.get((s.label, method)) for s in SETTINGS]
        axes[0].bar(xs, [r.rate if r else 0 for r in rows], width, label=name)
        axes[1].bar(xs, [statistics.mean(r.times) if r and r.times else 0 for r in rows], width,
                    yerr=[statistics.pstdev(r.times) if r and len(r.times) > 1 else 0 for r in rows], capsize=2)
        med = [100 * (r.tcp_mean("cross_median") or 0) if r else 0 for r in rows]
        p95 = [100 * (r.tcp_mean("cross_p95") or 0) if r else 0 for r in rows]
        bars = axes[2].bar(xs, med, width)
        axes[2].scatter(xs, p95, marker="_", s=80, color=bars.patches[0].get_facecolor() if bars.patches else None)
    axes[0].set_ylabel("success (%)")
    axes[0].set_ylim(0, 105)
    axes[0].legend(loc="lower right", fontsize=8)
    axes[0].set_title(f"Pushing robustness by controller, {METHOD_LABELS[method]} (paper Table II, PyBullet)")
    axes[1].set_ylabel("completion time (s)")
    axes[2].set_ylabel("TCP err (cm)\nbar median, tick p95")
    axes[2].set_xticks(range(len(labels)), labels, rotation=20)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def compare(specs: list[str], method: str, out: Path) -> int:
    """``--compare LABEL=DIR ...``: combine finished runs into OUT/comparison.md and OUT/comparison.png."""
    runs: dict[str, dict[tuple[str, str], Result]] = {}
    for spec in specs:
        label, sep, run = spec.rpartition("=")          # labels may hold '=' (rho=0), paths do not
        path = Path(run) / "results.json"
        if not sep or not label or not path.is_file():
            print(f"bench_pushing: --compare {spec!r}: expected LABEL=DIR with DIR/results.json", file=sys.stderr)
            return 2
        runs[label] = load_results(path)
    out.mkdir(parents=True, exist_ok=True)
    table = comparison_table(runs, method)
    (out / "comparison.md").write_text(table, encoding="utf-8")
    plot_comparison(runs, method, out / "comparison.png")
    print(table)
    print(f"wrote {out / 'comparison.md'}, {out / 'comparison.png'}")
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=25, help="trials per setting and method (default 25)")
    ap.add_argument("--controller", choices=CONTROLLERS, default="analytic")
    ap.add_argument("--checkpoint", type=Path, default=None,
                    help="policy checkpoint for --controller learned (default: the shipped wbc_gru.pt), "
                         "e.g. namo_bt/control/checkpoints/wbc_gru_rho0.pt for the rho = 0 ablation")
    ap.add_argument("--methods", default="lcr,center,body", help="comma list of lcr, center, body")
    ap.add_argument("--settings", default="", help="comma list of setting labels to run (default: all)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--physics", default="default", choices=tuple(PHYSICS_PRESETS),
                    help="physics preset of the simulator (namo-bt sim --physics; default default)")
    ap.add_argument("--resume", action="store_true", help="keep finished settings from OUT/results.json")
    ap.add_argument("--box-mass", type=float, default=10.0, help="box mass in kg (default 10, see the docstring)")
    ap.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                    help="override a PushConfig field for tuning (numbers only), e.g. --set push_speed=0.3")
    ap.add_argument("--out", default="bench_out/pushing", help="output directory (table.md, plot.png, results.json)")
    ap.add_argument("--compare", nargs="+", metavar="LABEL=DIR",
                    help="only combine finished runs (same method: the first of --methods) into OUT/comparison.md "
                         "and OUT/comparison.png, then exit")
    args = ap.parse_args(argv)
    if args.compare:
        method = args.methods.split(",")[0].strip()
        if method not in PUSHERS:
            print(f"bench_pushing: unknown method {method!r}; choose from {', '.join(PUSHERS)}", file=sys.stderr)
            return 2
        return compare(args.compare, method, Path(args.out))
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    bad = [m for m in methods if m not in PUSHERS]
    if bad or not methods:
        print(f"bench_pushing: unknown method(s) {', '.join(bad) or '(none)'}; choose from {', '.join(PUSHERS)}",
              file=sys.stderr)
        return 2
    if args.trials < 1:
        print("bench_pushing: --trials must be at least 1", file=sys.stderr)
        return 2
    wanted = {s.strip() for s in args.settings.split(",") if s.strip()}
    settings = [s for s in SETTINGS if not wanted or s.label in wanted]
    if args.checkpoint is not None and args.controller != "learned":
        print("bench_pushing: --checkpoint only applies to --controller learned", file=sys.stderr)
        return 2
    if args.checkpoint is not None and not args.checkpoint.is_file():
        print(f"bench_pushing: --checkpoint {args.checkpoint}: no such file", file=sys.stderr)
        return 2
    controller = ControllerSpec(args.controller, args.checkpoint)
    try:
        controller.make()
    except Exception as exc:  # noqa: BLE001 - report a broken checkpoint etc. in one line
        print(f"bench_pushing: controller '{controller.label}' is not available: {exc}", file=sys.stderr)
        return 2
    overrides: dict[str, float] = {}
    for item in args.set:
        key, _, value = item.partition("=")
        try:
            overrides[key.strip()] = float(value)
            make_config("lcr", overrides)
        except (TypeError, ValueError):
            print(f"bench_pushing: bad --set {item!r} (expected a numeric PushConfig field)", file=sys.stderr)
            return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    results: dict[tuple[str, str], Result] = load_results(out / "results.json") if args.resume else {}
    t_start = time.time()
    runner = BackendRunner(args.physics)
    try:
        for setting in settings:
            si = SETTINGS.index(setting)
            for method in methods:
                res = results.get((setting.label, method))
                if res is not None and res.trials >= args.trials:
                    continue
                if res is None or len(res.outcomes) != res.trials:   # none yet, or an old file without trials
                    res = results[(setting.label, method)] = Result()
                for k in range(res.trials, args.trials):
                    rng = random.Random(args.seed * 100_003 + si * 1000 + k)  # same starts for every method
                    scene = trial_scene(setting, rng, args.box_mass)
                    res.add(k, runner.trial(scene, method, controller, overrides))
                    save_results(results, out / "results.json")
                print(f"[{time.time() - t_start:6.0f}s] {setting.group:15s} {setting.label:10s} {method:6s} "
                      f"success {res.rate:5.1f}%  T {res.time_text():>11s} s  switches "
                      f"{statistics.mean(res.switches):.1f}  TCP err {res.tcp_text()} cm", flush=True)
    finally:
        runner.close()
    table = markdown_table(results, methods, args.trials, controller.label, args.box_mass, args.physics)
    (out / "table.md").write_text(table, encoding="utf-8")
    plot(results, methods, out / "plot.png")
    print()
    print(table)
    print(f"wrote {out / 'table.md'}, {out / 'plot.png'}, {out / 'results.json'} in {time.time() - t_start:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
