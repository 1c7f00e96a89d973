"""Tick overhead of the mission tree (trees/mission.xml) with instant leaves, with and without the
snapshot logger.

Every skill is the scripted (instant) implementation and the planning service is scripted with two
relocations, so one mission passes the whole NAMO branch; the root is re-ticked after it finishes,
which restarts the mission. Prints µs per tick.

    .venv/bin/python tools/bench_tree.py [--ticks N] [--push-ticks K]
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from types import SimpleNamespace

from namo_bt.skills.scripted import LeafScript, RecordingRobot

from namo_bt.bt.executive import Executive
from namo_bt.bt.loader import load_tree
from namo_bt.bt.service import ScriptedPlanningService
from namo_bt.bt.snapshot import JsonlSink, SnapshotLogger
from namo_bt.bt.substitution import Rule, Substitution
from namo_bt.nodes import default_registry


def make(push_ticks: int, hooks: list) -> Executive:
    tree = load_tree("mission", default_registry(), substitution=Substitution([Rule(impl="scripted", category="skill")]))
    rel = [SimpleNamespace(obstacle=o, modes=[("back", "C")]) for o in ("o1", "o2")]
    planning = ScriptedPlanningService(strategies=["namo"], blockers=["o1"], relocations=[rel])
    script = LeafScript({"Push": ["R" * push_ticks + "S"] * 10**6})
    return Executive(tree, robot=RecordingRobot(), planning=planning, script=script, period_s=0, hooks=hooks)


def bench(ticks: int, push_ticks: int, log_dir: str | None) -> tuple[float, int]:
    hooks, sink = [], None
    if log_dir:
        sink = JsonlSink(os.path.join(log_dir, "bench.jsonl"), flush_every=200)
        hooks.append(SnapshotLogger([sink]))
    ex = make(push_ticks, hooks)
    ex.setup()
    for _ in range(50):  # warm-up
        ex.tick()
    t0 = time.perf_counter()
    for _ in range(ticks):
        ex.tick()
    dt = time.perf_counter() - t0
    if sink:
        sink.close()
    return dt / ticks * 1e6, len(ex.tree.nodes)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--ticks", type=int, default=3000)
    p.add_argument("--push-ticks", type=int, default=5, help="ticks each push stays RUNNING")
    p.add_argument("--repeats", type=int, default=3)
    args = p.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        for label, log_dir in (("no logging", None), ("snapshot log", tmp)):
            runs = [bench(args.ticks, args.push_ticks, log_dir) for _ in range(args.repeats)]
            us = [r[0] for r in runs]
            print(f"mission tree ({runs[0][1]} nodes), {label:<13}: median {statistics.median(us):7.1f} µs/tick "
                  f"(min {min(us):.1f}, max {max(us):.1f}; {args.ticks} ticks x {args.repeats})")


if __name__ == "__main__":
    main()
