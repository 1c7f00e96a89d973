"""How robust is the planner's choice to sub-millimetre changes of its input, without reconciliation?

    .venv/bin/python tools/bench_plan_stability.py [--seeds 3] [--scenes paper-scene-1,paper-scene-4]

`namo-bt run` reconciles observations with the scene (poses within 5 mm / 0.5 deg of the scene's are the
scene's), so `plan` and `run` plan on the same world; tests/test_plan_stability.py checks that. This
benchmark asks the harder question: perturb the *scene itself* (every box and the robot's start, up to
±0.5 mm and ±0.05 deg, what a simulator reports back) and plan it; does the selected hypothesis, its
relocated boxes and their targets (within 1 cm / 1 deg) stay the same? It prints one row per scene.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import random
import sys
import time

from namo_bt.config import CONFIG_HELP, load_config
from namo_bt.geometry import Pose2
from namo_bt.planning.namo import plan_namo
from namo_bt.scene import builtin_scene_names, load_scene


def jitter(pose: Pose2, rng: random.Random) -> Pose2:
    return Pose2(pose.x + rng.uniform(-5e-4, 5e-4), pose.y + rng.uniform(-5e-4, 5e-4),
                 pose.yaw + math.radians(rng.uniform(-0.05, 0.05)))


def perturbed(scene, seed: int):
    rng = random.Random(seed)
    movable = tuple(dataclasses.replace(m, pose=jitter(m.pose, rng)) for m in scene.movable)
    robot = dataclasses.replace(scene.robot, start=jitter(scene.robot.start, rng))
    return dataclasses.replace(scene, movable=movable, robot=robot)


def choice(plan) -> tuple:
    hyp = plan.selected_hypothesis
    if hyp is None:
        return (None, ())
    return (hyp.label, tuple((r.obstacle, r.target) for r in hyp.relocations))


def same(a: tuple, b: tuple) -> bool:
    """The same hypothesis and boxes, targets within 1 cm and 1 deg."""
    if a[0] != b[0] or len(a[1]) != len(b[1]):
        return False
    for (ida, ta), (idb, tb) in zip(a[1], b[1], strict=True):
        if ida != idb or ta.distance_to(tb) > 0.01 or abs(math.degrees(ta.yaw - tb.yaw)) > 1.0:
            return False
    return True


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--scenes", help="comma-separated scene names (default: all built-in)")
    ap.add_argument("--config", metavar="FILE", help=CONFIG_HELP)
    args = ap.parse_args(argv)
    config = load_config(args.config)
    settings = config.planning
    names = args.scenes.split(",") if args.scenes else builtin_scene_names()
    print("| scene | reference choice | identical / perturbed | wall s |")
    print("|---|---|---|---|")
    flips = 0
    for name in names:
        scene = config.scene(load_scene(name))
        t0 = time.perf_counter()
        reference = choice(plan_namo(scene, settings=settings))
        kept = sum(same(choice(plan_namo(perturbed(scene, seed), settings=settings)), reference)
                   for seed in range(args.seeds))
        flips += args.seeds - kept
        label = reference[0] or "none"
        boxes = ", ".join(f"{b} -> ({t.x:.2f}, {t.y:.2f})" for b, t in reference[1]) or "-"
        print(f"| {name} | {label}: {boxes} | {kept} / {args.seeds} | {time.perf_counter() - t0:.0f} |", flush=True)
    print(f"\n{flips} choice(s) changed over {len(names) * args.seeds} perturbed plans")
    return 0


if __name__ == "__main__":
    sys.exit(main())
