"""Pictures of a mission run: every plan (``plan-1.png``, ``plan-2.png``, ... and ``plan.png`` for the
executed one), the executed trajectories (``run.png``), and an animation (``run.gif``, 800 px wide).

``run.png`` is a top-down view: fixed obstacles grey; each box at its initial pose (light, dotted), its
planned target (dashed red) and its final pose (solid orange), with the path its centre took; the
route of each executed plan thin and dashed from where that plan started, the executed robot path solid blue with a footprint every metre; start
(green) and goal (red) footprints. ``run.gif`` replays the run: robot footprint and boxes moving, trails
behind them, backend time in the title.
"""

from __future__ import annotations

import math
import shutil
import textwrap
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from namo_bt.geometry import Pose2, footprint_polygon  # noqa: E402
from namo_bt.planning.plot import add_polygon, draw_static_map  # noqa: E402
from namo_bt.report import executed_plan_index  # noqa: E402
from namo_bt.scene import Scene  # noqa: E402
from namo_bt.world_source import Trajectory  # noqa: E402

ROBOT_COLOR = "#1d4ed8"
BOX_COLOR = "#f4a261"
TARGET_COLOR = "#e76f51"
GIF_WIDTH_IN, GIF_DPI = 8.0, 100


def plot_plans(plans: list[Any], out_dir: Path) -> dict[str, str]:
    """``plan-1.png``, ``plan-2.png``, ... (one per plan of the run) and ``plan.png`` (the executed one, or
    the last one when none was executable); returns the files written by name."""
    from namo_bt.planning.plot import plot_plan

    files: dict[str, str] = {}
    executed = executed_plan_index(plans)
    for i, plan in enumerate(plans):
        sel = plan.selected_hypothesis
        note = "executed" if i == executed else ("not executed" if sel is not None else "nothing feasible")
        title = f"{plan.scene.name} — plan {i + 1} of {len(plans)}: selected {sel.label if sel else 'none'} ({note})"
        plot_plan(plan, out_dir / f"plan-{i + 1}.png", title=title)
        files[f"plan_{i + 1}_png"] = str(out_dir / f"plan-{i + 1}.png")
    if plans:
        main = executed if executed is not None else len(plans) - 1
        shutil.copyfile(out_dir / f"plan-{main + 1}.png", out_dir / "plan.png")
        files["plan_png"] = str(out_dir / "plan.png")
    return files


def _frame_axes(ax: Any, scene: Scene) -> None:
    draw_static_map(ax, scene)
    ax.tick_params(labelsize=7)


def _targets(plans: list[Any]) -> dict[str, Pose2]:
    out: dict[str, Pose2] = {}
    for plan in plans:
        hyp = plan.selected_hypothesis
        for rel in getattr(hyp, "relocations", None) or []:
            out[rel.obstacle] = rel.target
    return out


def _executed_routes(plans: list[Any]) -> list[tuple[int, list[Pose2]]]:
    """(plan number, route) of every plan that selected something, each from where that plan started."""
    out = []
    for i, plan in enumerate(plans):
        hyp = plan.selected_hypothesis
        if hyp is not None and hyp.route:
            out.append((i + 1, [plan.scene.robot.start] + list(hyp.route)))
    return out


def _pose_marker(ax: Any, scene: Scene, pose: Pose2, color: str, **kw: Any) -> None:
    add_polygon(ax, footprint_polygon(pose, scene.robot.footprint), fill=False, ec=color, lw=1.2, **kw)
    ax.arrow(pose.x, pose.y, 0.4 * math.cos(pose.yaw), 0.4 * math.sin(pose.yaw), head_width=0.12, color=color)


def draw_run(scene: Scene, traj: Trajectory, report: Any, plans: list[Any], path: str | Path) -> Path:
    """``run.png``: plan and executed trajectories, top-down."""
    xmin, ymin, xmax, ymax = scene.bounds
    aspect = (ymax - ymin) / max(xmax - xmin, 1e-6)
    fig, ax = plt.subplots(figsize=(8.0, 8.0 * aspect + 0.9))
    _frame_axes(ax, scene)
    targets = _targets(plans)
    for box in scene.movable:
        add_polygon(ax, box.polygon, fc=BOX_COLOR + "40", ec="#9c4a1a", ls=":", lw=0.8)
        if box.id in targets:
            add_polygon(ax, box.polygon_at(targets[box.id]), fill=False, ec=TARGET_COLOR, ls="--", lw=1.2, zorder=4)
        track = traj.boxes.get(box.id) or []
        if track:
            ax.plot([p.x for p in track], [p.y for p in track], color="#9c4a1a", lw=1.0, zorder=5)
            add_polygon(ax, box.polygon_at(track[-1]), fc=BOX_COLOR, ec="#9c4a1a", lw=1.0, zorder=6)
            ax.text(track[-1].x, track[-1].y, box.id, ha="center", va="center", fontsize=7, zorder=7)
    routes = _executed_routes(plans)
    for k, (number, route) in enumerate(routes):
        last = k == len(routes) - 1
        ax.plot([p.x for p in route], [p.y for p in route], color=ROBOT_COLOR if last else "#7c3aed", lw=0.8,
                ls="--", alpha=0.7 if last else 0.45, label=f"plan {number} route" if len(routes) > 1 else
                "planned route")
        ax.plot([route[0].x], [route[0].y], marker="o", ms=3, color=ROBOT_COLOR if last else "#7c3aed")
    if traj.robot:
        ax.plot([p.x for p in traj.robot], [p.y for p in traj.robot], color=ROBOT_COLOR, lw=1.6,
                label="robot (executed)")
        travelled, last = 0.0, traj.robot[0]
        for pose in traj.robot[1:]:
            travelled += pose.distance_to(last)
            last = pose
            if travelled >= 1.0:
                travelled = 0.0
                add_polygon(ax, footprint_polygon(pose, scene.robot.footprint), fill=False, ec=ROBOT_COLOR, lw=0.4,
                       alpha=0.5)
    _pose_marker(ax, scene, scene.robot.start, "#16a34a")
    _pose_marker(ax, scene, scene.robot.goal, "#dc2626")
    if traj.robot:
        _pose_marker(ax, scene, traj.robot[-1], ROBOT_COLOR)
    verdict = "SUCCESS" if report.success else f"{report.status}"
    err = "" if report.goal_error_m is None else f", goal error {report.goal_error_m:.2f} m"
    ax.set_title(f"{scene.name}: {verdict}{err}, sim {report.sim_time_s:.1f} s, "
                 f"replans {report.replans}, switches {report.contact_switches}", fontsize=9)
    if not report.success and report.reason:
        note = textwrap.fill(report.reason, width=100, max_lines=6, placeholder=" …")
        ax.text(0.5, 0.01, note, transform=ax.transAxes, ha="center", va="bottom", fontsize=6, color="#b91c1c",
                bbox={"fc": "white", "ec": "none", "alpha": 0.8})
    ax.legend(loc="upper right", fontsize=7)
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def animate_run(scene: Scene, traj: Trajectory, plans: list[Any], path: str | Path, frames: int = 60,
                fps: int = 8) -> Path:
    """``run.gif``: the run replayed in about ``frames`` frames."""
    import imageio.v2 as imageio
    import numpy as np

    n = len(traj)
    idx = sorted({round(i * (n - 1) / max(1, frames - 1)) for i in range(frames)}) if n > 1 else [0]
    xmin, ymin, xmax, ymax = scene.bounds
    aspect = (ymax - ymin) / max(xmax - xmin, 1e-6)
    fig, ax = plt.subplots(figsize=(GIF_WIDTH_IN, GIF_WIDTH_IN * aspect + 0.6), dpi=GIF_DPI)   # >= 800 px wide
    _frame_axes(ax, scene)
    targets = _targets(plans)
    for box in scene.movable:
        add_polygon(ax, box.polygon, fc=BOX_COLOR + "30", ec="#9c4a1a", ls=":", lw=0.6)
        if box.id in targets:
            add_polygon(ax, box.polygon_at(targets[box.id]), fill=False, ec=TARGET_COLOR, ls="--", lw=1.0)
    _pose_marker(ax, scene, scene.robot.goal, "#dc2626")
    trail, = ax.plot([], [], color=ROBOT_COLOR, lw=1.2)
    dynamic: list[Any] = []
    images = []
    for i in idx:
        for artist in dynamic:
            artist.remove()
        dynamic = []
        trail.set_data([p.x for p in traj.robot[: i + 1]], [p.y for p in traj.robot[: i + 1]])
        for box in scene.movable:
            pose = traj.box_at(box.id, i)
            if pose is not None:
                dynamic.append(add_polygon(ax, box.polygon_at(pose), fc=BOX_COLOR, ec="#9c4a1a", lw=0.8))
        dynamic.append(add_polygon(ax, footprint_polygon(traj.robot[i], scene.robot.footprint), fc=ROBOT_COLOR + "80",
                              ec=ROBOT_COLOR, lw=1.0))
        ax.set_title(f"{scene.name}  t = {traj.times[i] - traj.times[0]:5.1f} s", fontsize=9)
        fig.canvas.draw()
        buf = np.asarray(fig.canvas.buffer_rgba())[:, :, :3].copy()
        images.append(buf)
    plt.close(fig)
    out = Path(path)
    durations = [1.0 / fps] * len(images)
    if durations:
        durations[-1] = 2.0
    imageio.mimsave(out, images, duration=durations, loop=0)
    return out
