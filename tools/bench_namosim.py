"""Head-to-head with the peer planner namosim (issue 16) on its scenarios converted to our schema.

``DIR`` holds ``X.yaml`` (the peer's robot size and margin) and ``X.fp-default.yaml`` (our 0.9 x 0.6 robot)
plus ``README.md`` with the peer's figures. Every ``*.yaml`` is planned with ``namo-bt plan --json`` in a
child process; with ``--run`` every ``*.fp-default.yaml`` is also executed with ``namo-bt run`` (spawned
PyBullet backend). The peer's table is parsed from ``DIR/README.md`` (never retyped here) and printed
beside ours: solved or exit code with a one-line reason, plan time (the plan's ``timing_s.total``), the
boxes the selected plan moves, and the time against the peer's first-plan time.

    .venv/bin/python tools/bench_namosim.py ../shared/namosim [--run] [--out DIR] [--timeout S] [--jobs J]
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_generalization as bg  # noqa: E402

FP_SUFFIX = ".fp-default"


@dataclass
class PeerFigure:
    """One row of the peer's table in DIR/README.md."""

    scene: str
    world: str
    text: str                      # the namosim cell as written
    solved: bool
    first_plan_s: float | None
    total_s: float | None          # all thinking during execution (parentheses)
    moved: int | None
    earlier_ours: str              # the README's namo-bt column (measured the same day as the peer)


@dataclass
class Result:
    """Our plan (and run) of one scene file."""

    file: str
    scene: str                     # the peer's scene name (file stem without .fp-default)
    variant: str                   # "peer robot" or "fp-default"
    plan: bg.PlanResult
    run: bg.RunResult | None = None
    pusher: str = "lcr"            # "body" when the scene's robot cannot carry the arm (see bench_file)
    refused: str = ""              # the lcr refusal that made us fall back to body pushing


def _cell(text: str) -> str:
    return re.sub(r"\*\*|`", "", text).strip()


def parse_peer_cell(scene: str, world: str, text: str, earlier: str) -> PeerFigure:
    """``solved, 6.86 s (7.67), 1 moved`` and the like -> a PeerFigure."""
    t = re.search(r"([\d.]+) s\b", text)
    total = re.search(r"\(([\d.]+)\)", text)
    moved = re.search(r"(\d+) moved", text)
    return PeerFigure(scene, world, text, text.lower().startswith("solved"), float(t.group(1)) if t else None,
                      float(total.group(1)) if total else None, int(moved.group(1)) if moved else None, earlier)


def parse_peer_table(readme: Path) -> dict[str, PeerFigure]:
    """The peer's figures: the README table whose header names a ``namosim`` column."""
    lines = readme.read_text(encoding="utf-8").splitlines()
    out: dict[str, PeerFigure] = {}
    cols: list[str] | None = None
    for line in lines:
        if not line.startswith("|"):
            cols = None if out else cols
            continue
        cells = [_cell(c) for c in line.strip().strip("|").split("|")]
        if cols is None:
            if any(c == "namosim" for c in cells):
                cols = [c.lower() for c in cells]
            continue
        if set(line) <= set("|-: "):
            continue
        row = dict(zip(cols, cells, strict=False))
        ours = next((v for k, v in row.items() if k.startswith("namo-bt")), "")
        out[row["scene"]] = parse_peer_cell(row["scene"], row.get("world m, boxes", ""), row["namosim"], ours)
    return out


def scene_name(path: Path) -> str:
    stem = path.name[: -len(".yaml")]
    return stem[: -len(FP_SUFFIX)] if stem.endswith(FP_SUFFIX) else stem


def plan_file(path: Path, opt: bg.Options, extra: list[str]) -> bg.PlanResult:
    json_path = opt.out / "plans" / f"{path.name[: -len('.yaml')]}.json"
    json_path.unlink(missing_ok=True)
    argv = [str(bg.NAMO_BT), "plan", str(path), "--json", str(json_path), "--quiet", *opt.plan_args, *extra]
    proc = bg.run_cli(argv, opt.timeout)
    bg.keep_stderr(proc, json_path.with_suffix(".stderr.txt"))
    return bg.parse_plan(proc, json_path)


def bench_file(path: Path, opt: bg.Options, body_fallback: bool = True) -> Result:
    """Plan one scene file (and run it when it is an fp-default one and --run is on).

    A scene whose robot is too small for the Z1 arm is refused for the default arm pusher (exit 2); as the
    issue asks, such a scene is then planned with ``--pusher body`` (the base front pushes).
    """
    name = path.name[: -len(".yaml")]
    variant = "fp-default" if name.endswith(FP_SUFFIX) else "peer robot"
    res = Result(path.name, scene_name(path), variant, plan_file(path, opt, []))
    if body_fallback and res.plan.rc == 2 and "cannot carry" in res.plan.reason and \
            not any(a.startswith("--pusher") for a in opt.plan_args):
        res.refused, res.pusher = res.plan.reason, "body"
        res.plan = plan_file(path, opt, ["--pusher", "body"])
    if opt.run and variant == "fp-default":
        run_dir = opt.out / "runs" / name
        (run_dir / "report.json").unlink(missing_ok=True)
        argv = [str(bg.NAMO_BT), "run", str(path), "--out", str(run_dir), "--no-pictures", "--quiet",
                "--physics", opt.physics, "--timeout", f"{opt.timeout:g}", *opt.plan_args]
        proc = bg.run_cli(argv, opt.timeout + 60.0)
        bg.keep_stderr(proc, run_dir / "stderr.txt")
        res.run = bg.parse_run(proc, run_dir / "report.json")
    return res


def ours_cell(p: bg.PlanResult) -> str:
    if p.solved:
        return f"solved ({p.selected})"
    if p.rc is None:
        return f"timeout ({p.wall_s:.0f} s)"
    return f"exit {p.rc}: {p.node}: {p.reason}"[:160] if p.node not in ("input", "crash") else \
        f"exit {p.rc}: {p.reason}"[:160]


def ratio_cell(p: bg.PlanResult, peer: PeerFigure | None) -> str:
    """Our plan time over the peer's first-plan time, where both solve."""
    if peer is None or not (peer.solved and p.solved) or not peer.first_plan_s or p.plan_time_s is None:
        return "-"
    r = p.plan_time_s / peer.first_plan_s
    return (f"{r:.0f}x" if r >= 10 else f"{r:.2g}x") + (" slower" if r > 1 else " faster")


def run_cells(r: bg.RunResult | None) -> list[str]:
    if r is None:
        return ["-", "-"]
    text = r.status if r.success else f"{r.status}: {r.node + ': ' if r.node else ''}{r.reason}"[:140]
    return [text, bg.fmt(r.sim_time_s, ".1f")]


def table_rows(results: list[Result], peers: dict[str, PeerFigure], with_run: bool) -> list[list[str]]:
    rows = []
    for res in results:
        peer = peers.get(res.scene)
        first = res.variant == "peer robot"
        p = res.plan
        robot = res.variant + (" (body pusher: arm refused)" if res.pusher == "body" else "")
        row = [res.scene if first else "", robot,
               (peer.text if peer else "-") if first else "", bg.fmt(peer.first_plan_s if peer else None, ".3g"),
               str(peer.moved) if peer and peer.moved is not None else "-", ours_cell(p), bg.fmt(p.plan_time_s),
               (f"{len(p.boxes_moved)} ({','.join(p.boxes_moved)})" if p.boxes_moved else "0") if p.solved else "-",
               ratio_cell(p, peer),
               (peer.earlier_ours if peer else "") if first else ""]
        if with_run:
            row += run_cells(res.run)
        rows.append(row)
    return rows


def order(files: list[Path], peers: dict[str, PeerFigure]) -> list[Path]:
    """README order, each scene's X.yaml before its X.fp-default.yaml; unknown scenes last."""
    rank = {name: i for i, name in enumerate(peers)}
    return sorted(files, key=lambda f: (rank.get(scene_name(f), len(rank)), scene_name(f), FP_SUFFIX in f.name))


def summary_lines(results: list[Result], peers: dict[str, PeerFigure]) -> list[str]:
    """Counts, the peer-solved scenes we miss, and the speed targets of issue 16."""
    own = {r.scene: r for r in results if r.variant == "peer robot"}
    fp = [r for r in results if r.variant == "fp-default"]
    solved_peer = [s for s, p in peers.items() if p.solved]
    lines = [f"- namosim solves {len(solved_peer)} of {len(peers)} scenes; `namo-bt plan` solves "
             f"{sum(r.plan.solved for r in own.values())} of {len(own)} `X.yaml` (peer's robot size) and "
             f"{sum(r.plan.solved for r in fp)} of {len(fp)} `X.fp-default.yaml`"]
    missed = [f"{s} ({ours_cell(own[s].plan)[:90]})" for s in solved_peer if s in own and not own[s].plan.solved]
    lines.append("- solved by namosim, not by us (`X.yaml`): " + ("; ".join(missed) if missed else "none"))
    both = [(s, own[s].plan.plan_time_s, peers[s].first_plan_s) for s in solved_peer
            if s in own and own[s].plan.solved and own[s].plan.plan_time_s is not None and peers[s].first_plan_s]
    slower = [f"{s} {t:.2f} s vs {q:.3g} s" for s, t, q in both if t > q]
    lines.append(f"- both solve {len(both)}; ours slower than the peer's first plan on {len(slower)}"
                 + (": " + "; ".join(slower) if slower else ""))
    if any(r.run is not None for r in fp):
        ok = sum(bool(r.run and r.run.success) for r in fp)
        lines.append(f"- missions (`namo-bt run` on fp-default): {ok} of {len(fp)} succeed")
    return lines


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("dir", help="directory of converted namosim scenes with README.md (e.g. ../shared/namosim)")
    ap.add_argument("--run", action="store_true", help="also execute the *.fp-default.yaml scenes with `namo-bt run`")
    ap.add_argument("--physics", choices=("default", "faithful"), default="default", help="physics preset of runs")
    ap.add_argument("--out", default="runs/bench-namosim", help="output directory (plans, runs, results, summary)")
    ap.add_argument("--timeout", type=float, default=300.0, help="seconds per scene and command (default 300)")
    ap.add_argument("--jobs", type=int, default=1, help="scenes in parallel (default 1)")
    ap.add_argument("--plan-arg", action="append", default=[], metavar="ARG",
                    help="extra argument for `namo-bt plan`/`run` (repeatable)")
    ap.add_argument("--config", metavar="FILE", help="tunables file passed to `namo-bt plan`/`run` (--config)")
    ap.add_argument("--no-body-fallback", action="store_true",
                    help="do not re-plan with --pusher body when the scene's robot cannot carry the arm")
    return ap.parse_args(argv)


def run_files(files: list[Path], opt: bg.Options, jobs: int, body_fallback: bool) -> list[Result]:
    """Bench every file, printing one progress line each and appending to results.jsonl."""
    lock, done = threading.Lock(), [0]
    raw = opt.out / "results.jsonl"
    raw.write_text("")

    def one(path: Path) -> Result:
        res = bench_file(path, opt, body_fallback)
        with lock:
            done[0] += 1
            extra = "" if res.run is None else f" | run {run_cells(res.run)[0][:80]}"
            tag = " [body]" if res.pusher == "body" else ""
            print(f"[{done[0]:>2}/{len(files)}] {path.name:<48} {ours_cell(res.plan)[:90] + tag:<60} "
                  f"{bg.fmt(res.plan.plan_time_s)} s{extra}", flush=True)
            with raw.open("a") as fh:
                fh.write(json.dumps(asdict(res)) + "\n")
        return res

    with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        return list(pool.map(one, files))


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    src, out = Path(args.dir), Path(args.out)
    readme = src / "README.md"
    if not readme.is_file():
        print(f"bench_namosim: {readme} not found", file=sys.stderr)
        return 2
    peers = parse_peer_table(readme)
    files = order(sorted(src.glob("*.yaml")), peers)
    for sub in ("plans", "runs"):
        (out / sub).mkdir(parents=True, exist_ok=True)
    print(f"{len(files)} scene files in {src}; peer figures for {len(peers)} scenes from {readme}", flush=True)
    opt = bg.Options(out, args.timeout, args.run, False, args.physics, list(args.plan_arg) + bg.config_args(args.config))
    results = run_files(files, opt, args.jobs, not args.no_body_fallback)
    head = ["scene", "robot", "namosim (peer)", "peer first plan s", "peer moved", "namo-bt plan (ours)", "plan s",
            "boxes moved", "ours vs peer", "namo-bt earlier (README)"] + (["run", "sim s"] if args.run else [])
    text = "\n\n".join([
        "# namo-bt vs namosim", f"`{' '.join(sys.argv)}`; peer figures parsed from `{readme}`",
        "\n".join(summary_lines(results, peers)), bg.md_table(head, table_rows(results, peers, args.run)),
        "Plan s: the plan's own `timing_s.total`; peer first plan s: namosim's first-plan time from the README "
        "(its 2-core machine; the same figure is set beside both of our robot variants). Boxes moved: distinct "
        "boxes the selected plan relocates. *body pusher: arm refused*: `namo-bt plan` refused the default arm "
        "pusher because the scene's robot is too small to carry the Z1 arm (exit 2), so it was planned with "
        "`--pusher body`; the refusal is kept in results.jsonl."]) + "\n"
    (out / "summary.md").write_text(text)
    print("\n" + text)
    print(f"raw results: {out / 'results.jsonl'}; summary: {out / 'summary.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
