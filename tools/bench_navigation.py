"""Benchmark navigation queries (Hybrid A* and OMPL) on synthetic 15-20 m routes at 5 cm resolution.

Usage: .venv/bin/python tools/bench_navigation.py [--repeats N] [--planners hybrid-astar,ompl] [--plot DIR]

Per scenario it prints the median/min/max query time (every repeat on a fresh grid, so the distance
transform and heuristic are rebuilt and counted), the same on a warm grid (caches reused, as when the NAMO
layer asks many queries in one world), the median CPU time (robust against other load on a shared
machine), the path length and the straight-line distance.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from shapely.geometry import box

from namo_bt.geometry import Pose2, rectangle_polygon
from namo_bt.planning.grid import OccupancyGrid
from namo_bt.planning.navigation import PLANNERS, plan_path, time_queries
from namo_bt.robot_model import ROBOT

MARGIN = 0.1


@dataclass
class Scenario:
    name: str
    grid: OccupancyGrid
    start: Pose2
    goal: Pose2


def scenarios(resolution: float = 0.05) -> list[Scenario]:
    """Reproducible query set: offices with doors, clutter, a long L corridor, a zigzag."""
    out = []
    walls = [box(0, 5.9, 7, 6.1), box(8.2, 5.9, 13, 6.1), box(14.2, 5.9, 20, 6.1),
             box(6.9, 0, 7.1, 2.5), box(6.9, 3.7, 7.1, 12), box(12.9, 0, 13.1, 4.5), box(12.9, 5.9, 13.1, 12)]
    out.append(Scenario("office", OccupancyGrid.from_polygons((0, 0, 20, 12), walls, resolution),
                        Pose2(1.5, 1.5, 0.0), Pose2(17.5, 10.0, math.pi / 2)))
    rng = np.random.default_rng(7)
    boxes = []
    while len(boxes) < 28:
        cx, cy = rng.uniform(2.5, 17.5), rng.uniform(0.5, 9.5)
        b = rectangle_polygon(cx, cy, rng.uniform(0.4, 1.2), rng.uniform(0.4, 1.2), rng.uniform(-np.pi, np.pi))
        if all(b.distance(o) > 1.1 for o in boxes):
            boxes.append(b)
    out.append(Scenario("clutter", OccupancyGrid.from_polygons((0, 0, 20, 10), boxes, resolution),
                        Pose2(1.0, 5.0, 0.0), Pose2(19.0, 5.0, 0.0)))
    free = box(0, 0, 14, 1.4).union(box(12.6, 0, 14, 10))
    out.append(Scenario("L-corridor", OccupancyGrid.from_polygons((0, 0, 14, 10), [box(0, 0, 14, 10).difference(free)],
                                                                  resolution),
                        Pose2(1.0, 0.7, 0.0), Pose2(13.3, 9.0, math.pi / 2)))
    zig = [box(5, 0, 5.2, 7), box(10, 3, 10.2, 10), box(15, 0, 15.2, 7)]
    out.append(Scenario("zigzag", OccupancyGrid.from_polygons((0, 0, 20, 10), zig, resolution),
                        Pose2(1.0, 1.0, 0.0), Pose2(19.0, 9.0, math.pi / 2)))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=9)
    ap.add_argument("--planners", default=",".join(PLANNERS))
    ap.add_argument("--plot", type=Path, default=None, help="write one PNG per scenario into this folder")
    args = ap.parse_args(argv)
    planners = [p.strip() for p in args.planners.split(",") if p.strip()]
    fp = ROBOT.footprint
    print(f"footprint {fp[0]}x{fp[1]} m, margin {MARGIN} m, resolution 0.05 m, {args.repeats} repeats")
    print(f"{'scenario':<11} {'planner':<13} {'status':<8} {'median ms':>9} {'min':>7} {'max':>7} "
          f"{'cpu ms':>7} {'warm ms':>8} {'length m':>8} {'direct m':>8} {'exp':>5}")
    for sc in scenarios():
        direct = sc.start.distance_to(sc.goal)
        for planner in planners:
            cold = time_queries(sc.grid, sc.start, sc.goal, fp, MARGIN, planner=planner, repeats=args.repeats)
            warm = time_queries(sc.grid, sc.start, sc.goal, fp, MARGIN, planner=planner, repeats=args.repeats,
                                fresh_grid=False)
            print(f"{sc.name:<11} {planner:<13} {cold.status:<8} {cold.median_s * 1e3:9.1f} {cold.min_s * 1e3:7.1f} "
                  f"{cold.max_s * 1e3:7.1f} {cold.cpu_median_s * 1e3:7.1f} {warm.median_s * 1e3:8.1f} {cold.length:8.2f} {direct:8.2f} "
                  f"{cold.expansions:5d}")
            sys.stdout.flush()
        if args.plot:
            _plot(sc, planners, fp, args.plot)
    return 0


def _plot(sc: Scenario, planners: list[str], fp, folder: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from namo_bt.geometry import footprint_polygon

    folder.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(10, 6))
    xmin, ymin, xmax, ymax = sc.grid.bounds
    ax.imshow(sc.grid.occupied, origin="lower", extent=(xmin, xmax, ymin, ymax), cmap="Greys", alpha=0.8)
    for planner, colour in zip(planners, ("tab:blue", "tab:orange"), strict=False):
        res = plan_path(sc.grid, sc.start, sc.goal, fp, MARGIN, planner=planner)
        if not res.ok:
            continue
        xs = [p.x for p in res.path]
        ys = [p.y for p in res.path]
        ax.plot(xs, ys, color=colour, label=f"{planner} {res.length:.2f} m")
        for p in res.path[:: max(1, len(res.path) // 25)]:
            poly = footprint_polygon(p, fp, MARGIN)
            ax.plot(*poly.exterior.xy, color=colour, lw=0.5, alpha=0.6)
    ax.set_aspect("equal")
    ax.set_title(sc.name)
    ax.legend(loc="upper left")
    fig.savefig(folder / f"nav_{sc.name}.png", dpi=110, bbox_inches="tight")
    plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(main())
