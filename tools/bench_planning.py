"""Benchmark the planning layer on every built-in scene.

Per scene: Hybrid A* query time (median of repeated start -> goal queries with the movables removed, i.e.
the reference-path query), OMPL time and path length on the same query, the full `plan` time (wall clock
and process CPU time, with the default dependency expander as `namo-bt plan` uses it), and the cost of
every hypothesis. The machine is shared: CPU time is the figure to compare.

    .venv/bin/python tools/bench_planning.py [--repeats N] [--plan-repeats M] [SCENE ...]
"""

from __future__ import annotations

import argparse
import statistics
import time

from namo_bt.cli.plan import build_expander
from namo_bt.config import CONFIG_HELP, load_config
from namo_bt.planning.grid import OccupancyGrid
from namo_bt.planning.namo import plan_namo
from namo_bt.planning.navigation import plan_path
from namo_bt.scene import builtin_scene_names, load_scene


def bench_query(scene, planner: str, repeats: int, search=None) -> tuple[float, float, str, float]:
    """Median query wall time (s), median path length (m), status and median CPU time (s) for start -> goal
    with all movables removed."""
    empty = scene.without_movables()
    grid = OccupancyGrid.from_scene(empty)
    times, cpus, lengths, status = [], [], [], ""
    for k in range(repeats):
        g = grid.fresh_copy()   # no warm planner caches
        t0, c0 = time.perf_counter(), time.process_time()
        res = plan_path(g, scene.robot.start, scene.robot.goal, scene.robot.footprint,
                        scene.planner.safety_margin, planner=planner, time_limit=30.0, seed=k, search=search)
        times.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
        status = res.status
        if res.ok:
            lengths.append(res.length)
    return (statistics.median(times), (statistics.median(lengths) if lengths else float("nan")), status,
            statistics.median(cpus))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenes", nargs="*", help="built-in scene names (default: all)")
    ap.add_argument("--repeats", type=int, default=7, help="navigation queries per planner (default 7)")
    ap.add_argument("--plan-repeats", type=int, default=1, help="full plans per scene (default 1)")
    ap.add_argument("--config", metavar="FILE", help=CONFIG_HELP)
    args = ap.parse_args()
    config = load_config(args.config)
    names = args.scenes or builtin_scene_names()
    print(f"{'scene':24s} {'HA* med ms':>10s} {'HA* cpu ms':>10s} {'HA* len':>8s} {'OMPL med ms':>11s} {'OMPL len':>9s} "
          f"{'plan wall s':>11s} {'plan cpu s':>10s} {'queries':>7s}  hypotheses (J_nav / J_man / J_total)")
    for name in names:
        scene = config.scene(load_scene(name))
        ha_t, ha_len, _, ha_cpu = bench_query(scene, "hybrid-astar", args.repeats, config.planning.search.passes)
        om_t, om_len, _, _ = bench_query(scene, "ompl", max(3, args.repeats // 2))
        walls, cpus, plan = [], [], None
        for _ in range(args.plan_repeats):
            w0, c0 = time.perf_counter(), time.process_time()
            plan = plan_namo(scene, expander=build_expander(False, config.dependencies), settings=config.planning)
            walls.append(time.perf_counter() - w0)
            cpus.append(time.process_time() - c0)
        hyps = []
        for i, h in enumerate(plan.hypotheses):
            mark = "*" if i == plan.selected else ""
            if h.feasible:
                hyps.append(f"{mark}{h.label} {h.J_nav:.2f}/{h.J_man:.2f}/{h.J_total:.2f}")
            else:
                hyps.append(f"{mark}{h.label} infeasible")
        print(f"{name:24s} {ha_t * 1e3:10.1f} {ha_cpu * 1e3:10.1f} {ha_len:8.2f} {om_t * 1e3:11.1f} {om_len:9.2f} "
              f"{statistics.median(walls):11.2f} {statistics.median(cpus):10.2f} {plan.nav_queries:7d}  "
              + "; ".join(hyps), flush=True)


if __name__ == "__main__":
    main()
