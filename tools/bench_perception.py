"""Benchmark AprilTag box-pose perception against PyBullet ground truth.

Renders a tagged box (real PyBullet, ER_TINY_RENDERER) from the robot's base camera
(``namo_bt.robot_model.CAMERA``) over distances x viewing angles x box headings, runs the perception world
model on each frame alone, and reports single-frame pose error (translation mm, yaw deg), detection rate
and time per frame (render / perception).

    .venv/bin/python tools/bench_perception.py [--size 640x480] [--json out.json] [--plot out.png]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import time

import numpy as np
import pybullet as p
import pybullet_data
from namo_bt.perception.box_pose import BoxSpec
from namo_bt.perception.camera import camera_pose_from_base
from namo_bt.perception.world_model import AprilTagWorldModel
from namo_bt.sim.tags import add_tagged_box, forget_tag_plates, intrinsics_for, move_box, render_camera

from namo_bt.geometry import Pose2, wrap_angle
from namo_bt.robot_model import CAMERA

SIZE = (0.8, 0.6, 0.5)
TAGS = {"front": 11, "back": 12, "left": 13, "right": 14}


def parse_args(argv: list[str]) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", default="640x480", help="image size WxH (default 640x480)")
    ap.add_argument("--distances", default="1.0,1.5,2.0,2.5,3.0", help="camera-to-face distances (m)")
    ap.add_argument("--angles", default="0,15,30,45", help="viewing angles off the face normal (deg), +/- each")
    ap.add_argument("--headings", type=int, default=3,
                    help="box headings per view, each with another aim offset (box left/centre/right in the image)")
    ap.add_argument("--nominal-intrinsics", action="store_true",
                    help="use CAMERA.intrinsics scaled to the size, i.e. c = (W/2, H/2), instead of the render's "
                         "measured (W/2 + 0.5, H/2 - 0.5)")
    ap.add_argument("--pitch-error-deg", type=float, default=0.0,
                    help="tell perception a camera pitch off by this much (extrinsic calibration error)")
    ap.add_argument("--json", help="write every sample and the summary to this JSON file")
    ap.add_argument("--plot", help="write error-vs-distance plot to this PNG")
    return ap.parse_args(argv)


def robot_base_facing(box: Pose2, distance: float, angle: float, aim_offset: float = 0.0) -> Pose2:
    """Base pose whose camera sits ``distance`` from the front face, ``angle`` off its normal, aimed at the
    box centre turned by ``aim_offset`` (rad) so the box also appears off the image centre."""
    a = box.yaw + angle
    reach = SIZE[0] / 2 + distance + CAMERA.position[0]
    return Pose2(box.x + reach * math.cos(a), box.y + reach * math.sin(a), wrap_angle(a + math.pi + aim_offset))


def run(args: argparse.Namespace) -> dict:
    w, h = (int(v) for v in args.size.lower().split("x"))
    distances = [float(v) for v in args.distances.split(",")]
    angles = sorted({s * float(v) for v in args.angles.split(",") for s in (1, -1)})
    n = max(1, args.headings)
    headings = [0.15 + k * 2 * math.pi / n for k in range(n)]
    aims = [math.radians(12.0) * (k - (n - 1) / 2) / max(1.0, (n - 1) / 2) for k in range(n)]
    client = p.connect(p.DIRECT)
    p.loadURDF(os.path.join(pybullet_data.getDataPath(), "plane.urdf"), physicsClientId=client)
    body, _ = add_tagged_box(client, SIZE, 0.0, 0.0, 0.0, TAGS)
    K = intrinsics_for(width=w, height=h)
    if args.nominal_intrinsics:
        K = (K[0], K[1], w / 2.0, h / 2.0)
    e = math.radians(args.pitch_error_deg)
    pitch_error = np.eye(4)                      # rotation about the optical frame's x (right) axis
    pitch_error[1:3, 1:3] = [[math.cos(e), -math.sin(e)], [math.sin(e), math.cos(e)]]
    samples = []
    total = len(distances) * len(angles) * len(headings)
    try:
        views = [(d, a, y, aim) for d in distances for a in angles for y, aim in zip(headings, aims, strict=True)]
        for i, (d, a_deg, yaw, aim) in enumerate(views):
            box = Pose2(4.0 + 0.3 * math.cos(3 * yaw), 1.0, wrap_angle(yaw))
            move_box(client, body, box.x, box.y, box.yaw, SIZE[2] / 2)
            T = camera_pose_from_base(robot_base_facing(box, d, math.radians(a_deg), aim))
            t0 = time.perf_counter()
            rgb, _ = render_camera(client, T, width=w, height=h)
            t_render = time.perf_counter() - t0
            wm = AprilTagWorldModel([BoxSpec("box", SIZE, TAGS)])
            report = wm.update(rgb, K, T @ pitch_error, 0.0)
            est = wm.estimates().get("box")
            sample = {"distance": d, "angle_deg": a_deg, "box_yaw_deg": math.degrees(box.yaw),
                      "aim_offset_deg": math.degrees(aim),
                      "render_ms": 1e3 * t_render, "perception_ms": 1e3 * report.seconds,
                      "detected": est is not None, "tags": [t.tag_id for t in report.detections]}
            if est is not None:
                sample["trans_err_mm"] = 1e3 * est.pose.distance_to(box)
                sample["yaw_err_deg"] = abs(math.degrees(wrap_angle(est.pose.yaw - box.yaw)))
                sample["sigma_xy_mm"] = 1e3 * est.sigma_xy
            samples.append(sample)
            print(f"\r[{i + 1}/{total}] d={d:.1f} m angle={a_deg:+.0f} deg", end="", file=sys.stderr, flush=True)
    finally:
        print(file=sys.stderr)
        forget_tag_plates(client)
        p.disconnect(client)
    return {"image": f"{w}x{h}", "intrinsics": list(K), "pitch_error_deg": args.pitch_error_deg, "samples": samples, "summary": summarise(samples, distances, angles)}


def _median(values: list[float]) -> float | None:
    return statistics.median(values) if values else None


def summarise(samples: list[dict], distances: list[float], angles: list[float]) -> dict:
    def stats(rows: list[dict]) -> dict:
        hit = [r for r in rows if r["detected"]]
        te = [r["trans_err_mm"] for r in hit]
        ye = [r["yaw_err_deg"] for r in hit]
        return {"n": len(rows), "detection_rate": len(hit) / len(rows) if rows else 0.0,
                "trans_median_mm": _median(te), "trans_p90_mm": float(np.percentile(te, 90)) if te else None,
                "trans_max_mm": max(te) if te else None, "yaw_median_deg": _median(ye),
                "yaw_max_deg": max(ye) if ye else None}
    by_distance = {f"{d:.1f}": stats([s for s in samples if s["distance"] == d]) for d in distances}
    by_angle = {f"{abs(a):.0f}": stats([s for s in samples if abs(s["angle_deg"]) == abs(a)])
                for a in sorted({abs(a) for a in angles})}
    near = stats([s for s in samples if 1.0 <= s["distance"] <= 2.0])
    return {"all": stats(samples), "by_distance_m": by_distance, "by_abs_angle_deg": by_angle, "1-2m": near,
            "render_ms_median": _median([s["render_ms"] for s in samples]),
            "perception_ms_median": _median([s["perception_ms"] for s in samples]),
            "perception_ms_max": max(s["perception_ms"] for s in samples)}


def _fmt(v: float | None, spec: str = ".1f") -> str:
    return "-" if v is None else format(v, spec)


def print_summary(result: dict) -> None:
    s = result["summary"]
    print(f"AprilTag box pose benchmark, {result['image']} frames, box {SIZE[0]}x{SIZE[1]}x{SIZE[2]} m, "
          f"single-frame estimates, robot base camera, intrinsics {tuple(round(v, 2) for v in result['intrinsics'])}, "
          f"pitch error {result['pitch_error_deg']} deg")
    print(f"{'group':>14} {'n':>4} {'det%':>6} {'t med mm':>9} {'t p90':>7} {'t max':>7} {'yaw med':>8} {'yaw max':>8}")
    rows = [(f"d={k} m", v) for k, v in s["by_distance_m"].items()]
    rows += [(f"|angle|={k}", v) for k, v in s["by_abs_angle_deg"].items()]
    rows += [("1-2 m", s["1-2m"]), ("all", s["all"])]
    for name, v in rows:
        print(f"{name:>14} {v['n']:>4} {100 * v['detection_rate']:>6.1f} {_fmt(v['trans_median_mm']):>9} "
              f"{_fmt(v['trans_p90_mm']):>7} {_fmt(v['trans_max_mm']):>7} {_fmt(v['yaw_median_deg'], '.2f'):>8} "
              f"{_fmt(v['yaw_max_deg'], '.2f'):>8}")
    print(f"time per frame: render {s['render_ms_median']:.1f} ms median, perception (detect + fit + fuse) "
          f"{s['perception_ms_median']:.1f} ms median, {s['perception_ms_max']:.1f} ms max")
    near = s["1-2m"]
    ok = (near["trans_median_mm"] is not None and near["trans_median_mm"] < 20.0
          and near["yaw_median_deg"] < 2.0)
    print(f"target at 1-2 m (median < 20 mm and < 2 deg): {'met' if ok else 'NOT met'}")


def plot(result: dict, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    hit = [s for s in result["samples"] if s["detected"]]
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, key, label in ((axes[0], "trans_err_mm", "translation error (mm)"),
                           (axes[1], "yaw_err_deg", "yaw error (deg)")):
        sc = ax.scatter([s["distance"] for s in hit], [s[key] for s in hit],
                        c=[abs(s["angle_deg"]) for s in hit], cmap="viridis", s=18)
        ax.set_xlabel("camera-to-face distance (m)")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    fig.colorbar(sc, ax=axes, label="|viewing angle| (deg)")
    fig.suptitle(f"AprilTag box pose error, {result['image']} single frames")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    result = run(args)
    print_summary(result)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(result, fh, indent=1)
    if args.plot:
        plot(result, args.plot)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
