"""How robust is the planner's choice to sub-millimetre changes of its input, without reconciliation?

    .venv/bin/python tools/bench_plan_stability.py [--seeds 3] [--scenes paper-scene-1,DIR,file.yaml] [--jobs 2]

`namo-bt run` reconciles observations with the scene (poses within 5 mm / 0.5 deg of the scene's are the
scene's), so `plan` and `run` plan on the same world; tests/test_plan_stability.py checks that. This
benchmark asks the harder question: perturb the *scene itself* (every box and the robot's start, up to
±0.5 mm and ±0.05 deg, what a simulator reports back) and plan it; does the selected hypothesis, its
relocated boxes and their targets (within 1 cm / 1 deg) stay the same? It prints one row per scene.

Plans are made as `namo-bt plan` makes them: with the default (offline, deterministic) dependency expander,
so paper-scenes 5 and 6 are compared on their expanded plans; `--no-expand` plans without it. `--scenes`
takes built-in names, scene files and directories of scene files (e.g. from tools/gen_scenes.py).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import random
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from namo_bt.config import CONFIG_HELP, load_config
from namo_bt.geometry import Pose2
from namo_bt.planning.dependencies import default_expander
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


def scene_names(spec: str | None) -> list[str]:
    """Built-in names, files and directories (every *.yaml inside, sorted) of a comma-separated list."""
    if not spec:
        return builtin_scene_names()
    names: list[str] = []
    for item in spec.split(","):
        path = Path(item)
        names.extend(str(p) for p in sorted(path.glob("*.yaml"))) if path.is_dir() else names.append(item)
    return names


def scene_row(name: str, seeds: int, config_file: str | None, expand: bool) -> tuple[str, int, float]:
    """Plan one scene and its ``seeds`` perturbed copies; the table row and the count of identical plans."""
    config = load_config(config_file)
    scene = config.scene(load_scene(name))

    def select(s):
        return choice(plan_namo(s, settings=config.planning,
                                expander=default_expander(use_env=False) if expand else None))

    t0 = time.perf_counter()
    reference = select(scene)
    changed = [seed for seed in range(seeds) if not same(select(perturbed(scene, seed)), reference)]
    label = reference[0] or "none"
    boxes = ", ".join(f"{b} -> ({t.x:.2f}, {t.y:.2f})" for b, t in reference[1]) or "-"
    note = f" (changed: seeds {', '.join(map(str, changed))})" if changed else ""
    row = (f"| {Path(name).stem} | {label}: {boxes} | {seeds - len(changed)} / {seeds}{note} "
           f"| {time.perf_counter() - t0:.0f} |")
    return row, len(changed), time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--scenes", help="comma-separated built-in names, scene files or directories "
                                     "(default: all built-in)")
    ap.add_argument("--jobs", type=int, default=1, help="scenes planned in parallel (processes)")
    ap.add_argument("--no-expand", action="store_true", help="plan without the dependency expander")
    ap.add_argument("--config", metavar="FILE", help=CONFIG_HELP)
    args = ap.parse_args(argv)
    load_config(args.config)  # fail early on a bad file
    names = scene_names(args.scenes)
    print("| scene | reference choice | identical / perturbed | wall s |")
    print("|---|---|---|---|")
    flips = 0
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        rows = [pool.submit(scene_row, n, args.seeds, args.config, not args.no_expand) for n in names]
        for future in rows:
            row, changed, _ = future.result()
            flips += changed
            print(row, flush=True)
    print(f"\n{flips} choice(s) changed over {len(names) * args.seeds} perturbed plans")
    return 1 if flips else 0


if __name__ == "__main__":
    sys.exit(main())
