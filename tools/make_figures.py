"""Make the README's figures and their captions from real runs, so that neither can go stale.

    .venv/bin/python tools/make_figures.py            # hero run + plan of paper-scene-1, the mission tree
    .venv/bin/python tools/make_figures.py --benches  # also re-run the pushing and controller benchmarks
    .venv/bin/python tools/make_figures.py --check    # only check that every figure the README names exists

The hero figures come from one `namo-bt run paper-scene-1` (spawned PyBullet backend, lock-step): its
``run.png`` and its executed plan's ``plan.png``. Their captions in README.md sit between
``<!-- figure:NAME -->`` and ``<!-- /figure -->`` markers and are rewritten from that run's report.json
(time, replans, switches, costs, where each box went). The mission tree is drawn by `namo-bt tree
mission --png`. ``--benches`` re-runs the commands that make the pushing and controller figures (about
an hour on two cores) and copies their plots.
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
FIGURES = ROOT / "tools" / "figures"
IMAGE = re.compile(r"!\[[^\]]*\]\(([^)]+\.(?:png|gif|svg))\)")
CAPTION = re.compile(r"(<!-- figure:(?P<name>[\w-]+) -->\n)(?P<body>.*?)(\n<!-- /figure -->)", re.S)
SCENE = "paper-scene-1"

#: benchmark figures: (figure file, command that makes it, the plot it writes)
BENCHES = [
    ("bench-pushing.png", ["tools/bench_pushing.py", "--out", "bench_out/pushing"], "bench_out/pushing/plot.png"),
    ("table2-controllers.png", ["tools/eval_wbc.py", "--episodes", "48", "--plot", "bench_out/wbc.png"],
     "bench_out/wbc.png"),
]


def readme_images(text: str) -> list[str]:
    """Every image path the README shows (relative to the repository root)."""
    return IMAGE.findall(text)


def missing_images(text: str) -> list[str]:
    return [p for p in readme_images(text) if not (ROOT / p).is_file() or (ROOT / p).stat().st_size == 0]


def namo_bt(*args: str) -> None:
    cmd = [sys.executable, "-m", "namo_bt.cli.main", *args]
    print("$", " ".join(["namo-bt", *args]), flush=True)
    subprocess.run(cmd, cwd=ROOT, check=True)


def _box_moves(report: dict) -> str:
    moves = []
    for box_id, o in sorted(report["obstacles"].items()):
        if o["target"] is not None and o["moved_m"] is not None:
            moves.append(f"{box_id} {o['moved_m']:.2f} m to ({o['target'][0]:.2f}, {o['target'][1]:.2f})")
    return ", ".join(moves) or "no box moved"


def captions(report: dict) -> dict[str, str]:
    """The hero captions, written from the run's report."""
    hyp = report["hypothesis"] or {}
    cost = (f"J_nav {hyp.get('J_nav', 0):.2f}, J_man {hyp.get('J_man', 0):.2f}, J_total {hyp.get('J_total', 0):.2f}"
            if hyp.get("feasible") else "nothing feasible")
    verdict = "succeeds" if report["success"] else f"ends {report['status']}: {report['reason']}"
    return {
        f"{SCENE}-run": (
            f"*`namo-bt run {SCENE}` ({report['settings']['backend']}): the mission {verdict} in "
            f"{report['sim_time_s']:.1f} s of simulated time with {report['replans']} replan(s) and "
            f"{report['contact_switches']} contact switch(es); {_box_moves(report)}. Initial poses dotted, "
            f"targets dashed red, box paths brown, the executed robot path blue.*"),
        f"{SCENE}-plan": (
            f"*The plan that run executed (`namo-bt plan {SCENE} --plot` draws the same one): hypothesis "
            f"{hyp.get('label', '-')}, {cost}; one panel per hypothesis, push paths orange, targets dashed.*"),
    }


def write_captions(text: str, new: dict[str, str]) -> str:
    def replace(m: re.Match) -> str:
        body = new.get(m.group("name"), m.group("body"))
        return m.group(1) + body + m.group(4)
    return CAPTION.sub(replace, text)


def hero(out: Path) -> None:
    run_dir = out / SCENE
    namo_bt("run", SCENE, "--out", str(run_dir), "--force", "--quiet")
    FIGURES.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(run_dir / "run.png", FIGURES / f"{SCENE}-run.png")
    shutil.copyfile(run_dir / "plan.png", FIGURES / f"{SCENE}-plan.png")
    report = json.loads((run_dir / "report.json").read_text(encoding="utf-8"))
    README.write_text(write_captions(README.read_text(encoding="utf-8"), captions(report)), encoding="utf-8")
    namo_bt("tree", "mission", "--png", str(FIGURES / "mission-tree.png"))


def benches() -> None:
    for figure, cmd, plot in BENCHES:
        print("$", " ".join(cmd), flush=True)
        subprocess.run([sys.executable, *cmd], cwd=ROOT, check=True)
        shutil.copyfile(ROOT / plot, FIGURES / figure)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="only check that the README's figures exist")
    ap.add_argument("--benches", action="store_true", help="also re-run the benchmark figures (slow)")
    ap.add_argument("--out", type=Path, default=ROOT / "runs" / "figures", help="where the runs are written")
    args = ap.parse_args(argv)
    if not args.check:
        hero(args.out)
        if args.benches:
            benches()
    missing = missing_images(README.read_text(encoding="utf-8"))
    for path in missing:
        print(f"missing figure: {path}", file=sys.stderr)
    print(f"{len(readme_images(README.read_text(encoding='utf-8')))} figures named in README.md, "
          f"{len(missing)} missing")
    return 1 if missing else 0


if __name__ == "__main__":
    sys.exit(main())
