"""Timing and tracking figures of the Z1 DLS IK and the analytic whole-body controller.

Run: ``.venv/bin/python tools/bench_control.py`` (prints a small table; no files written).
Closed loop = kinematic base (unicycle from the track speeds, optionally lagging and slipping) plus an
arm that reaches its joint targets instantly (or through a first-order lag), TCP target moving at
0.2 m/s, 50 Hz. Wall-clock figures depend on machine load (the CPU-time column much less so).
"""

from __future__ import annotations

import math
import time

import numpy as np

from namo_bt.control.analytic import AnalyticWholeBodyController
from namo_bt.control.ik import ArmIK, nominal_push_posture
from namo_bt.control.interface import ControlInput
from namo_bt.control.kinematics import integrate_unicycle, twist_from_tracks
from namo_bt.geometry import Pose2
from namo_bt.robot_model import ARM_STOW, ROBOT

DT = 0.02


def time_ik(n: int = 300) -> None:
    ik = ArmIK()
    rng = np.random.default_rng(0)
    nominal = nominal_push_posture()
    centre = ik.fk(nominal)
    level = np.array([1.0, 0.0, 0.0])
    cases = {
        "cold, position only (seed = stow, +-10 cm around the push point)": (np.array(ARM_STOW), None, 0.10),
        "warm, position only (seed = nominal, +-2 cm)": (nominal, None, 0.02),
        "warm, position + level pad (seed = nominal, +-2 cm)": (nominal, level, 0.02),
    }
    for name, (seed, axis, spread) in cases.items():
        times, iters, ok = [], [], 0
        cpu0 = time.process_time()
        for _ in range(n):
            target = centre + rng.uniform(-spread, spread, 3)
            t0 = time.perf_counter()
            res = ik.solve(target, seed, axis)
            times.append(time.perf_counter() - t0)
            iters.append(res.iterations)
            ok += res.converged
        cpu = (time.process_time() - cpu0) / n * 1e3
        t = np.array(times) * 1e3
        print(f"IK {name}: {np.median(t):.3f} ms median, {np.percentile(t, 95):.3f} ms p95, {cpu:.3f} ms CPU, "
              f"{np.mean(iters):.1f} iterations, {ok}/{n} converged (< 1 mm)")


def closed_loop(name: str, traj, arm_tau: float = 0.0, duration: float = 10.0, track_tau: float = 0.0,
                slip: float = 0.0) -> None:
    ctl = AnalyticWholeBodyController()
    base, q, tracks = Pose2(0.0, 0.0, 0.0), nominal_push_posture(), (0.0, 0.0)
    errors, times, cpu = [], [], 0.0
    for k in range(int(duration / DT)):
        target, vel = traj(k * DT)
        inp = ControlInput(base=base, base_twist=twist_from_tracks(*tracks), track_speeds=tracks, arm_q=q,
                           arm_qd=np.zeros(6), tcp=ctl.ik.fk_world(q, base), tcp_target=target,
                           tcp_target_vel=vel, dt=DT)
        t0, c0 = time.perf_counter(), time.process_time()
        out = ctl.compute(inp)
        times.append(time.perf_counter() - t0)
        cpu += time.process_time() - c0
        beta = 1.0 if track_tau <= 0 else min(1.0, DT / track_tau)
        tracks = (tracks[0] + beta * (out.v_left - tracks[0]), tracks[1] + beta * (out.v_right - tracks[1]))
        base = integrate_unicycle(base, *twist_from_tracks((1 - slip) * tracks[0], (1 - slip) * tracks[1]), DT)
        q = q + (1.0 if arm_tau <= 0 else min(1.0, DT / arm_tau)) * (out.arm_q_target - q)
        errors.append(np.linalg.norm(ctl.ik.fk_world(q, base) - traj((k + 1) * DT)[0]))
    steady = np.array(errors[int(2.0 / DT):]) * 100
    t = np.array(times) * 1e3
    print(f"controller {name}: compute {np.median(t):.3f} ms median / {np.percentile(t, 95):.3f} ms p95 / "
          f"{cpu / len(times) * 1e3:.3f} ms CPU mean; "
          f"steady TCP error (t > 2 s) mean {steady.mean():.2f} cm, max {steady.max():.2f} cm")


def main() -> None:
    time_ik()
    h, v = ROBOT.push_tcp_height, 0.2

    def straight(t: float):
        return np.array([ROBOT.push_tcp_forward + v * t, 0.08, h]), np.array([v, 0.0, 0.0])

    def curve(t: float, r: float = 1.2):
        a = v * t / r
        return (np.array([ROBOT.push_tcp_forward + r * math.sin(a), r * (1 - math.cos(a)), h]),
                np.array([v * math.cos(a), v * math.sin(a), 0.0]))

    closed_loop("straight 0.2 m/s (8 cm lateral start offset)", straight)
    closed_loop("arc r = 1.2 m at 0.2 m/s", curve)
    closed_loop("arc r = 1.2 m, arm lag tau = 50 ms", curve, arm_tau=0.05)
    closed_loop("arc r = 1.2 m, arm lag 50 ms, track lag 100 ms, 10 % slip", curve, arm_tau=0.05,
                track_tau=0.1, slip=0.1)


if __name__ == "__main__":
    main()
