"""Physics settings against a converged reference: cost per control period, box sinkage, trajectory error.

Usage: python tools/bench_physics.py [--only NAME] [--only NAME ...]

Every candidate runs the same open-loop track commands in three scenes, in process (no transport):
``straight`` (the robot pushes four touching boxes 16 s straight across a friction tile, the backend
benchmark's scene), ``curve`` (the same cluster, 8 s straight then 4 s curving) and ``push`` (a 20 kg box
pushed, turned in contact, then the robot backs into a 500 kg box). The reference is dt 2.5 ms with 100
solver iterations (PyBullet's default contact ERP; the same reference at ERP 0.8 agrees with it within 2 cm). Printed per candidate: wall time per 20 ms control period in the straight scene, the median depth
pushed boxes sink into the floor, the robot's x after 16 s (the reference slides the cluster over the tile's
rim; a setting that jams there ends short), and the mean box position error against the reference in each
scene. The pushing benchmark (``tools/bench_pushing.py``) checks the settings in closed loop.

Measured 2026-12-13 (2-core VM): the defaults sink pushed boxes ~5 mm and jam the cluster at the tile's rim
for seconds (robot 5.86 m instead of the reference's 6.80 m after 16 s). ERP 0.4 with rigid-body boxes (the
``faithful`` preset of ``namo_bt.sim.physics``) sinks 0.8 mm, matches the reference's 6.79 m within 1 cm
(box errors 2.6 / 2.1 / 1.4 cm) and costs 88 % of the defaults (ERP 0.4 alone: 112 %; rigid boxes alone:
90 %, but they jam like the defaults). The cheaper candidate (ERP 0.4, rigid boxes, 10 iterations, 3
non-contact passes) sinks under 1 mm, matches the reference's 6.79 m and costs about 65 % of the defaults. It is not the default: under it, two pushing-skill tests change outcome
(the corner push turns the box 90 deg without a contact switch; the blocked-switch fallback does not finish
in 60 s), the Fig. 8 L/C/R mission passes at ERP 0.4 but not at 0.8 (more than 8 contact switches), and
Table II's centre-only row at 0 deg fell from 100 % to 60 % in a partial 25-trial run: adopting it means
re-validating the push executor and every published figure, not just flipping a flag. Speed does not call
for it: on a quiet host the defaults run the lock-step benchmark at 24-27x over Zenoh (this candidate gave
16.1x, best 18.5x, on a busy one, where the defaults give about 11x).
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from dataclasses import replace

import pybullet as p
from namo_bt.sim import demo_scenes
from namo_bt.sim.world import PhysicsSettings, SimWorld

from namo_bt.scene import scene_from_dict

DEFAULT = PhysicsSettings()
REFERENCE = replace(DEFAULT, dt=0.0025, solver_iterations=100)
CANDIDATE = replace(DEFAULT, solver_iterations=10, non_contact_iterations=3, contact_erp=0.4,
                    maximal_coordinate_boxes=True)

CANDIDATES: dict[str, PhysicsSettings] = {
    "reference (2.5 ms, 100 it)": REFERENCE,
    "reference at ERP 0.8": replace(REFERENCE, contact_erp=0.8),
    "default (10 ms, 20 it)": DEFAULT,
    "default at ERP 0.4": replace(DEFAULT, contact_erp=0.4),
    "default, rigid boxes": replace(DEFAULT, maximal_coordinate_boxes=True),
    "default at ERP 0.4, rigid boxes": replace(DEFAULT, contact_erp=0.4, maximal_coordinate_boxes=True),
    "candidate: ERP 0.4, rigid boxes, 10 it, 3 nc": CANDIDATE,
    "candidate at ERP 0.8": replace(CANDIDATE, contact_erp=0.8),
    "candidate, 1 non-contact pass": replace(CANDIDATE, non_contact_iterations=1),
    "default, 10 it": replace(DEFAULT, solver_iterations=10),
    "20 ms steps": replace(DEFAULT, dt=0.02),
}

# (left, right) track speeds and how many control periods each holds
SCENARIOS: dict[str, tuple[str, list[tuple[tuple[float, float], int]]]] = {
    "straight": ("four_box_cluster", [((0.3, 0.3), 800)]),
    "curve": ("four_box_cluster", [((0.3, 0.3), 400), ((0.15, 0.3), 200)]),
    "push": ("push_test", [((0.4, 0.4), 300), ((-0.1, 0.3), 150), ((0.0, 0.0), 50), ((-0.3, -0.3), 250)]),
}
PERIOD = 0.02
SINK_WINDOW = (50, 450)        # control periods of the straight scene in which the boxes are pushed on flat floor


def run(scenario: str, physics: PhysicsSettings) -> tuple[dict[str, tuple[float, float]], float, float]:
    """Final box and robot (x, y), wall ms per control period, median box sinkage in mm (straight only)."""
    scene_name, plan = SCENARIOS[scenario]
    world = SimWorld(scene_from_dict(getattr(demo_scenes, scene_name)()), physics=physics)
    try:
        n = round(PERIOD / physics.dt)
        sink: list[float] = []
        resting_z = {b.id: b.size[2] / 2 for b in world.scene.movable}   # box centre height resting on the floor
        wall, k = 0.0, 0
        for tracks, periods in plan:
            world.set_tracks(*tracks)
            for _ in range(periods):
                t = time.perf_counter()
                world.step(n)
                wall += time.perf_counter() - t
                k += 1
                if scenario == "straight" and SINK_WINDOW[0] < k < SINK_WINDOW[1]:
                    sink += [resting_z[oid] - z for oid, z in box_heights(world)]
        final = {oid: (pose.position[0], pose.position[1]) for oid, pose in world.objects(0).poses.items()}
        x, y, _ = world.base_pose_tuple()
        final["robot"] = (x, y)
        return final, wall / k * 1e3, (statistics.median(sink) * 1e3 if sink else math.nan)
    finally:
        world.close()


def box_heights(world: SimWorld) -> list[tuple[str, float]]:
    return [(oid, p.getBasePositionAndOrientation(body, physicsClientId=world.cid)[0][2])
            for oid, body in world.box_ids.items()]


def mean_error_cm(result: dict[str, tuple[float, float]], reference: dict[str, tuple[float, float]]) -> float:
    return statistics.mean(math.dist(result[k], reference[k]) for k in reference if k != "robot") * 100


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", action="append", default=[], metavar="NAME",
                    help="run only this candidate (repeatable; the reference always runs)")
    args = ap.parse_args()
    wanted = set(args.only)
    names = [n for n in CANDIDATES if not wanted or n in wanted or CANDIDATES[n] == REFERENCE]
    ref = {s: run(s, REFERENCE) for s in SCENARIOS}
    print(f"{'setting':46s} ms/period  sink mm  robot x 16 s  box error vs reference cm: straight / curve / push")
    for name in names:
        res = ref if CANDIDATES[name] == REFERENCE else {s: run(s, CANDIDATES[name]) for s in SCENARIOS}
        errs = " / ".join(f"{mean_error_cm(res[s][0], ref[s][0]):5.1f}" for s in SCENARIOS)
        print(f"{name:46s} {res['straight'][1]:9.3f}  {res['straight'][2]:7.2f}  {res['straight'][0]['robot'][0]:12.3f}"
              f"  {errs}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
