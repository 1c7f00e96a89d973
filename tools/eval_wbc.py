"""Compare whole-body controllers on the kinematic pushing model (TCP tracking error, completion).

    .venv/bin/python tools/eval_wbc.py                  # learned (rho=0.3) vs learned rho=0 vs analytic
    .venv/bin/python tools/eval_wbc.py --learned mine=runs/wbc/policy.pt --episodes 64 --plot out/wbc.png
    .venv/bin/python tools/eval_wbc.py --pybullet-mass 10      # plus a straight push in PyBullet

Every controller runs through the WholeBodyController interface on the same seeded episodes.
Columns: mean/rms TCP error after the first 2 s and outside 1 s windows after anchor switches; p95 of the
per-episode max of that error; final error; completion = contact kept (< 10 cm) and final error < 5 cm;
collision = share of steps with the footprint overlapping the box or the side obstacle; reach = distance of
the reference from the nominal pushing TCP in the base frame; all = mean error over the whole episode
(initial approach and switch transients included); settle = median time to first come within 2 cm.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from namo_bt.sim.training_eval import Summary, plot_comparison, run_episodes, summarise

from namo_bt.control.factory import make_controller
from namo_bt.control.policy import DEFAULT_CHECKPOINT

ABLATION_CHECKPOINT = DEFAULT_CHECKPOINT.with_name("wbc_gru_rho0.pt")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--episodes", type=int, default=32)
    ap.add_argument("--seed", type=int, default=1234)
    ap.add_argument("--learned", action="append", default=[], metavar="NAME=CHECKPOINT",
                    help="extra learned checkpoints to evaluate (repeatable)")
    ap.add_argument("--no-analytic", action="store_true")
    ap.add_argument("--no-default", action="store_true", help="skip the shipped checkpoints")
    ap.add_argument("--json", type=Path, help="write the table as JSON")
    ap.add_argument("--plot", type=Path, help="write a PNG of the TCP errors per controller")
    ap.add_argument("--pybullet-mass", type=float, action="append", default=[], metavar="KG",
                    help="also run a straight PyBullet push of a box of this mass per controller (repeatable)")
    args = ap.parse_args(argv)
    entries: list[tuple[str, str, dict]] = []
    if not args.no_default:
        entries.append(("learned", "learned", {"checkpoint": DEFAULT_CHECKPOINT}))
        if ABLATION_CHECKPOINT.is_file():
            entries.append(("learned rho=0", "learned", {"checkpoint": ABLATION_CHECKPOINT}))
    for spec in args.learned:
        name, sep, path = spec.partition("=")
        if not sep or not Path(path).is_file():
            print(f"error: --learned {spec!r}: expected NAME=CHECKPOINT with an existing file", file=sys.stderr)
            return 2
        entries.append((name, "learned", {"checkpoint": Path(path)}))
    if not args.no_analytic:
        entries.append(("analytic", "analytic", {}))
    rows: list[Summary] = []
    results = {}
    print(f"{args.episodes} episodes, seed {args.seed}, kinematic model (dt 0.1 s, 15 s, slip+latency randomised)")
    print(Summary.header())
    for label, kind, kwargs in entries:
        t0 = time.perf_counter()
        metrics = run_episodes(lambda kind=kind, kwargs=kwargs: make_controller(kind, **kwargs),
                               episodes=args.episodes, seed=args.seed)
        results[label] = metrics
        row = summarise(label, metrics)
        rows.append(row)
        print(row.row(), f"  ({time.perf_counter() - t0:.0f} s)", flush=True)
    if args.plot:
        args.plot.parent.mkdir(parents=True, exist_ok=True)
        plot_comparison(results, args.plot)
        print(f"wrote {args.plot}")
    if args.pybullet_mass:
        from namo_bt.sim.training_pybullet import describe, straight_push

        print("PyBullet straight push (0.6 m box, friction 0.5, 0.15 m/s for 1.2 m, 50 Hz):")
        for mass in args.pybullet_mass:
            for label, kind, kwargs in entries:
                result = straight_push(make_controller(kind, **kwargs), mass=mass)
                print(f"  {mass:>5.1f} kg  " + describe(label, result), flush=True)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps([r.__dict__ for r in rows], indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
