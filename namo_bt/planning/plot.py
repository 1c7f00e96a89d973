"""Plan figures like the paper's Fig. 4: one panel per hypothesis (map, obstacles, route, push paths).

Fixed obstacles are dark grey, movable boxes orange at their initial pose, relocated boxes drawn ghosted
(dashed outline) at their target with the object push path, the robot route in blue with footprints at
start and goal; the selected hypothesis' title is bold.
"""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import Polygon as MplPolygon  # noqa: E402

from namo_bt.geometry import footprint_polygon  # noqa: E402
from namo_bt.planning.namo import Hypothesis, NamoPlan  # noqa: E402


def add_polygon(ax, poly, **kw):
    """Draw a shapely polygon on a matplotlib axis; returns the patch."""
    patch = MplPolygon(list(poly.exterior.coords), closed=True, **kw)
    ax.add_patch(patch)
    return patch


def draw_static_map(ax, scene) -> None:
    """Axis limits, map border and fixed obstacles of a scene (shared by plan and run pictures)."""
    xmin, ymin, xmax, ymax = scene.bounds
    ax.set_xlim(xmin, xmax)
    ax.set_ylim(ymin, ymax)
    ax.set_aspect("equal")
    ax.add_patch(plt.Rectangle((xmin, ymin), xmax - xmin, ymax - ymin, fill=False, ec="black", lw=1.0))
    for f in scene.fixed:
        add_polygon(ax, f.polygon, fc="0.35", ec="0.2", lw=0.5)


def _draw_hypothesis(ax, plan: NamoPlan, hyp: Hypothesis, selected: bool) -> None:
    scene = plan.scene
    draw_static_map(ax, scene)
    moved = {r.obstacle for r in hyp.relocations}
    for m in scene.movable:
        add_polygon(ax, m.polygon, fc="#f4a261" if m.id not in moved else "#f4a26166", ec="#9c4a1a", lw=0.8)
        ax.text(m.pose.x, m.pose.y, m.id, ha="center", va="center", fontsize=7)
    if hyp.reference is not None:
        ref = hyp.reference.path
        ax.plot([p.x for p in ref], [p.y for p in ref], ls=":", color="0.5", lw=0.8, label="reference path")
    for r in hyp.relocations:
        box = scene.movable_by_id(r.obstacle)
        xs, ys = [p.x for p in r.push_path], [p.y for p in r.push_path]
        ax.plot(xs, ys, color="#e76f51", lw=1.5, zorder=5)
        add_polygon(ax, box.polygon_at(r.target), fill=False, ec="#e76f51", ls="--", lw=1.2, zorder=5)
        ax.plot([p.x for p in r.approach_path], [p.y for p in r.approach_path], color="#2a9d8f", lw=0.8, ls="--")
        ax.annotate(f"{r.obstacle}'", (r.target.x, r.target.y), ha="center", va="center", fontsize=7,
                    color="#e76f51")
    if hyp.route:
        ax.plot([p.x for p in hyp.route], [p.y for p in hyp.route], color="#1d4ed8", lw=1.8, label="route")
    fp, margin = scene.robot.footprint, 0.0
    for pose, col in ((scene.robot.start, "#16a34a"), (scene.robot.goal, "#dc2626")):
        add_polygon(ax, footprint_polygon(pose, fp, margin), fill=False, ec=col, lw=1.2)
        ax.arrow(pose.x, pose.y, 0.4 * math.cos(pose.yaw), 0.4 * math.sin(pose.yaw), head_width=0.12, color=col)
    cost = "infeasible (J –)" if not hyp.feasible else (
        f"J_nav {hyp.J_nav:.2f}  J_man {hyp.J_man:.2f}  J_total {hyp.J_total:.2f}")
    ax.set_title(f"{'* ' if selected else ''}{hyp.label}: {cost}", fontsize=9,
                 fontweight="bold" if selected else "normal")
    if not hyp.feasible and hyp.reason:
        note = textwrap.fill(hyp.reason, width=70, max_lines=8, placeholder=" …")
        ax.text(0.5, 0.02, note, transform=ax.transAxes, ha="center", va="bottom", fontsize=6, color="#b91c1c",
                bbox={"fc": "white", "ec": "none", "alpha": 0.8})
    ax.tick_params(labelsize=7)


def _legend_handles() -> list:
    """One legend for every panel: what each colour and line style means."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    return [
        Patch(fc="0.35", ec="0.2", label="fixed obstacle"),
        Patch(fc="#f4a261", ec="#9c4a1a", label="movable box"),
        Line2D([], [], ls=":", color="0.5", label="reference path"),
        Line2D([], [], color="#1d4ed8", lw=1.8, label="route"),
        Line2D([], [], color="#e76f51", lw=1.5, label="push path"),
        Patch(fill=False, ec="#e76f51", ls="--", label="box target (id')"),
        Line2D([], [], color="#2a9d8f", ls="--", lw=0.8, label="approach"),
        Patch(fill=False, ec="#16a34a", label="start"),
        Patch(fill=False, ec="#dc2626", label="goal"),
    ]


def plot_plan(plan: NamoPlan, path: str | Path, title: str | None = None) -> Path:
    """Write a PNG with one panel per hypothesis (the selected one starred) and a legend."""
    n = max(1, len(plan.hypotheses))
    cols = min(n, 3)
    rows = int(math.ceil(n / cols))
    xmin, ymin, xmax, ymax = plan.scene.bounds
    aspect = (ymax - ymin) / max(xmax - xmin, 1e-6)
    fig, axes = plt.subplots(rows, cols, figsize=(5.2 * cols, 5.2 * aspect * rows + 1.3), squeeze=False)
    for k, ax in enumerate(axes.ravel()):
        if k < len(plan.hypotheses):
            _draw_hypothesis(ax, plan, plan.hypotheses[k], k == plan.selected)
        else:
            ax.axis("off")
    sel = plan.selected_hypothesis
    title = title or f"{plan.scene.name} — selected: {sel.label if sel else 'none'}"
    fig.suptitle(title, fontsize=11)
    fig.legend(handles=_legend_handles(), loc="lower center", ncol=5, fontsize=7, frameon=False)
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    out = Path(path)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
