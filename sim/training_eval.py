"""Evaluate whole-body controllers on the kinematic pushing model through the controller interface.

Every controller (learned, analytic, ablations) is driven only through
:class:`~namo_bt.control.interface.WholeBodyController` -- one instance per episode, fed a
:class:`~namo_bt.control.interface.ControlInput` built from the model state each control period -- so the
comparison is the same code path the skills use. Episodes come from a fixed seed, so every controller
sees the same boxes, goals, speed profiles, slip and latency.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from namo_bt.sim.kinematic_model import KinematicWBCModel, world_to_base

from namo_bt.control.interface import ControlInput, WholeBodyController
from namo_bt.control.observation import POLICY_DT, PREVIEW_TIMES
from namo_bt.geometry import Pose2

#: Contact counts as kept while the TCP stays within this distance of the reference (after settling).
CONTACT_TOLERANCE = 0.10
#: A push counts as completed when the final TCP error is below this and contact was kept throughout.
FINAL_TOLERANCE = 0.05
#: Time allowed to reach the first target from the (perturbed) start before errors count (s).
SETTLE_S = 2.0
#: The initial approach counts as done once the TCP is this close to the reference.
SETTLE_TOLERANCE = 0.02
#: After an anchor switch (the reference jumps along the face by more than JUMP_M) errors do not count for
#: RESETTLE_S: no controller can follow a step in the reference instantly.
JUMP_M = 0.05
RESETTLE_S = 1.0


@dataclass
class EpisodeMetrics:
    mean_err: float        # mean TCP error after settling, outside anchor-switch transients (m)
    rms_err: float
    max_err: float         # after settling
    final_err: float
    completed: bool
    collision_frac: float  # fraction of steps with the footprint overlapping the box or obstacle
    reach_dev: float       # mean distance of the reference from the nominal pushing TCP (base frame)
    all_mean_err: float = float("nan")  # mean TCP error over the whole episode, transients included (m)
    settle_time: float = float("nan")   # s until the TCP first comes within SETTLE_TOLERANCE of the target
    errors: np.ndarray | None = None    # TCP error per control period (m), for plots


@dataclass
class Summary:
    name: str
    episodes: int
    mean_err: float
    rms_err: float
    p95_max_err: float
    final_err: float
    completion: float
    collision_frac: float
    reach_dev: float
    all_mean_err: float
    settle_time: float

    def row(self) -> str:
        return (f"{self.name:<16} {self.episodes:>4} {self.mean_err * 100:>8.2f} {self.rms_err * 100:>8.2f} "
                f"{self.p95_max_err * 100:>9.2f} {self.final_err * 100:>8.2f} {self.completion * 100:>7.1f} "
                f"{self.collision_frac * 100:>7.2f} {self.reach_dev * 100:>8.2f} {self.all_mean_err * 100:>7.2f} "
                f"{self.settle_time:>8.2f}")

    @staticmethod
    def header() -> str:
        return (f"{'controller':<16} {'eps':>4} {'mean cm':>8} {'rms cm':>8} {'p95max cm':>9} {'final cm':>8} "
                f"{'compl %':>7} {'coll %':>7} {'reach cm':>8} {'all cm':>7} {'settle s':>8}")


def control_input(model: KinematicWBCModel, i: int, refs: np.ndarray, vel: np.ndarray, previews: np.ndarray,
                  tcp: np.ndarray, occupancy: np.ndarray) -> ControlInput:
    """The ControlInput of environment ``i`` (world frame, base-frame occupancy)."""
    b = model.base[i]
    return ControlInput(
        base=Pose2(float(b[0]), float(b[1]), float(b[2])),
        base_twist=(float(model.twist[i, 0]), float(model.twist[i, 1])),
        track_speeds=(float(model.tracks[i, 0]), float(model.tracks[i, 1])),
        arm_q=model.q[i].copy(), arm_qd=model.qd[i].copy(), tcp=tcp[i].copy(),
        tcp_target=refs[i].copy(), tcp_target_vel=vel[i].copy(), preview=previews[i].copy(),
        occupancy=occupancy[i], dt=model.dt)


def run_episodes(make: Callable[[], WholeBodyController], episodes: int = 24, seed: int = 1234,
                 horizon: int = 150) -> list[EpisodeMetrics]:
    """Run ``episodes`` pushing references (same seed -> same episodes) with fresh controllers."""
    steps = tuple(int(round(t / POLICY_DT)) for t in PREVIEW_TIMES)
    model = KinematicWBCModel(episodes, dt=POLICY_DT, horizon=horizon, seed=seed, preview_steps=steps)
    controllers = [make() for _ in range(episodes)]
    for c in controllers:
        c.reset()
    settle = int(round(SETTLE_S / model.dt))
    resettle = int(round(RESETTLE_S / model.dt))
    counted = np.ones((horizon, episodes), dtype=bool)
    counted[:settle] = False
    errs = np.zeros((horizon, episodes))
    cols = np.zeros((horizon, episodes), dtype=bool)
    reach = np.zeros((horizon, episodes))
    nominal = np.array([0.62, 0.0, 0.28])
    for t in range(horizon):
        refs, vel, previews = model.reference(), model.reference_velocity(), model.previews()
        tcp, occ = model.tcp_world(), model.occupancy()
        cmds = np.zeros((episodes, 2))
        q_targets = model.q.copy()
        for i, ctrl in enumerate(controllers):
            out = ctrl.compute(control_input(model, i, refs, vel, previews, tcp, occ))
            cmds[i] = (out.v_left, out.v_right)
            q_targets[i] = out.arm_q_target
        model.step(cmds, q_targets)
        ref = model.reference()
        jumped = np.linalg.norm(ref - refs, axis=1) > JUMP_M
        counted[t:t + resettle, jumped] = False
        errs[t] = np.linalg.norm(model.tcp_world() - ref, axis=1)
        cols[t] = model.collisions()
        reach[t] = np.linalg.norm(world_to_base(model.base, ref[:, None, :])[:, 0] - nominal, axis=1)
    out = []
    for i in range(episodes):
        e = errs[counted[:, i], i]
        kept = bool(np.all(e < CONTACT_TOLERANCE))
        out.append(EpisodeMetrics(mean_err=float(e.mean()), rms_err=float(np.sqrt((e**2).mean())),
                                  max_err=float(e.max()), final_err=float(errs[-1, i]),
                                  completed=kept and bool(errs[-1, i] < FINAL_TOLERANCE),
                                  collision_frac=float(cols[:, i].mean()), reach_dev=float(reach[counted[:, i], i].mean()),
                                  all_mean_err=float(errs[:, i].mean()),
                                  settle_time=_settle_time(errs[:, i], model.dt),
                                  errors=errs[:, i].copy()))
    return out


def _settle_time(errors: np.ndarray, dt: float) -> float:
    below = np.flatnonzero(errors < SETTLE_TOLERANCE)
    return float((below[0] + 1) * dt) if below.size else float("inf")


def summarise(name: str, metrics: list[EpisodeMetrics]) -> Summary:
    """Aggregate episode metrics into one table row."""
    return Summary(
        name=name, episodes=len(metrics),
        mean_err=float(np.mean([m.mean_err for m in metrics])),
        rms_err=float(np.sqrt(np.mean([m.rms_err**2 for m in metrics]))),
        p95_max_err=float(np.percentile([m.max_err for m in metrics], 95)),
        final_err=float(np.mean([m.final_err for m in metrics])),
        completion=float(np.mean([m.completed for m in metrics])),
        collision_frac=float(np.mean([m.collision_frac for m in metrics])),
        reach_dev=float(np.mean([m.reach_dev for m in metrics])),
        all_mean_err=float(np.mean([m.all_mean_err for m in metrics])),
        settle_time=float(np.median([m.settle_time for m in metrics])))


def plot_comparison(results: dict[str, list[EpisodeMetrics]], path, dt: float = POLICY_DT) -> None:
    """PNG: TCP error over time (median and 90th percentile over episodes) and per-episode mean errors."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(12, 3.8))
    for name, metrics in results.items():
        errs = np.stack([m.errors for m in metrics]) * 100.0
        t = np.arange(errs.shape[1]) * dt
        line = ax0.plot(t, np.median(errs, axis=0), label=f"{name} (median)")[0]
        ax0.plot(t, np.percentile(errs, 90, axis=0), color=line.get_color(), alpha=0.5, ls="--")
    ax0.set_yscale("log")
    ax0.set_xlabel("time (s)")
    ax0.set_ylabel("TCP error (cm)")
    ax0.set_title("TCP tracking error (dashed: 90th percentile)")
    ax0.grid(alpha=0.3)
    ax0.legend()
    names = list(results)
    ax1.boxplot([[m.mean_err * 100.0 for m in results[n]] for n in names], tick_labels=names)
    ax1.set_yscale("log")
    ax1.set_ylabel("per-episode mean TCP error (cm)")
    ax1.set_title("after settling, outside anchor-switch transients")
    ax1.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
