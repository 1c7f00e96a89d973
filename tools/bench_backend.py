"""Benchmark the simulator backend over loopback Zenoh: lock-step speed, step round trip, state rate.

Usage: python tools/bench_backend.py [--sim-seconds 10] [--rtt-samples 2000] [--repeats 3]
Targets (issue 3): lock-step >= 20x real time at a 50 Hz control rate with the robot pushing 4 boxes;
step-query round trip < 1 ms median.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

from namo_bt.sim import demo_scenes

from namo_bt.transport.messages import Command
from namo_bt.transport.spawn import spawn_backend


def _percentile(values: list[float], q: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, int(q * len(s)))]


def bench_in_process(sim_seconds: float) -> float:
    """Physics alone (no Zenoh), same scene and commands: the ceiling for the lock-step figure."""
    from namo_bt.sim.world import SimWorld

    from namo_bt.scene import scene_from_dict

    world = SimWorld(scene_from_dict(demo_scenes.four_box_cluster()))
    try:
        n = round(0.02 / world.physics.dt)
        world.set_tracks(0.3, 0.3)
        periods = round(sim_seconds / 0.02)
        t0 = time.perf_counter()
        for i in range(periods):
            world.step(n)
            world.encoded_snapshot(i)      # what the backend does after every step
        wall = time.perf_counter() - t0
    finally:
        world.close()
    print(f"in process (no Zenoh): {sim_seconds:.1f} s simulated in {wall:.2f} s = {sim_seconds / wall:.1f}x real time")
    return sim_seconds / wall


def _cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process (Linux /proc), to give load-independent figures."""
    with open(f"/proc/{pid}/stat") as fh:
        fields = fh.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _timed_run(proc, c, observer, drive: Command, n: int, periods: int, period: float, label: str) -> float:
    """One lock-step drive of ``periods`` control steps from reset; prints and returns the speed-up."""
    c.reset(0)
    c.step(drive, n)
    time.sleep(0.2)
    seq0 = observer.latest_state().seq if observer is not None and observer.latest_state() else 0
    cpu_backend0, cpu_client0 = _cpu_seconds(proc.pid), time.process_time()
    t0 = time.perf_counter()
    for _ in range(periods):
        s = c.step(drive, n)
    wall = time.perf_counter() - t0
    cpu_backend = _cpu_seconds(proc.pid) - cpu_backend0
    cpu_client = time.process_time() - cpu_client0
    objs = c.object_poses()
    moved = sum(1 for b in demo_scenes.four_box_cluster()["movable"]
                if objs[b["id"]].position[0] - b["center"][0] > 0.5)
    speed = periods * period / wall
    print(f"  {label}: {periods * period:.1f} s simulated in {wall:.2f} s wall = {speed:.1f}x real time "
          f"({periods / wall:.0f} control steps/s); robot touches {', '.join(s.contacts) or 'none'}, "
          f"{moved}/4 boxes moved >0.5 m; CPU backend {cpu_backend:.2f} s + client {cpu_client:.2f} s "
          f"= {(cpu_backend + cpu_client) / periods * 1e3:.2f} ms per control step")
    if observer is not None:
        time.sleep(0.2)
        received = observer.latest_state().seq - seq0 if observer.latest_state() else 0
        print(f"    observer client received {received} of {periods} published states ({received / wall:.0f} states/s)")
    return speed


def bench_lockstep(sim_seconds: float, rtt_samples: int, repeats: int) -> None:
    """The executive's case (one stepping client that reads the replies), then the same with an observer."""
    with spawn_backend(demo_scenes.four_box_cluster(), timeout=60) as proc, proc.client() as c:
        info = c.require_backend(20)
        c.watch_state(False)        # the stepping client reads the replies (as the executive's link does)
        n = info.steps_per_control
        drive = Command(0.3, 0.3)
        periods = round(sim_seconds / info.control_period)
        print(f"lock-step, {info.physics_dt * 1e3:.2f} ms physics steps x {n} per 20 ms control period, "
              f"robot + 4 boxes in contact:")
        speeds: dict[bool, list[float]] = {True: [], False: []}
        for i in range(repeats):          # interleaved, so both codecs see the same machine load
            for binary in (True, False):
                c.binary_steps = binary
                speeds[binary].append(_timed_run(proc, c, None, drive, n, periods, info.control_period,
                                                 f"run {i + 1}, {'binary' if binary else 'JSON'} step queries"))
        for binary in (True, False):
            s = speeds[binary]
            print(f"  lock-step speed, {'binary' if binary else 'JSON'} step queries: median "
                  f"{statistics.median(s):.1f}x, best {max(s):.1f}x real time"
                  f"{' (target >= 20x)' if binary else ''}")

        for label, cmd, steps, binary in (("1 physics step", Command(0.0, 0.0), 1, True),
                                          ("1 physics step, JSON", Command(0.0, 0.0), 1, False),
                                          ("1 control period", drive, n, True)):
            c.binary_steps = binary
            c.reset(0)
            rtt = []
            for _ in range(rtt_samples):
                t = time.perf_counter()
                c.step(cmd, steps)
                rtt.append((time.perf_counter() - t) * 1e3)
            print(f"  step round trip ({label}, {rtt_samples} queries): median {statistics.median(rtt):.3f} ms, "
                  f"p90 {_percentile(rtt, 0.9):.3f} ms, p99 {_percentile(rtt, 0.99):.3f} ms")
        c.binary_steps = False          # the observer run below: the executive's default (JSON)

        with proc.client() as observer:   # every step is also published: a live viewer sees them all
            observer.require_backend(20)
            _timed_run(proc, c, observer, drive, n, periods, info.control_period,
                       "with an observer client in the same process")


def bench_realtime(seconds: float) -> None:
    with spawn_backend(demo_scenes.four_box_cluster(), realtime=True, timeout=60) as proc, proc.client() as c:
        info = c.require_backend(20)
        time.sleep(0.3)
        s0 = c.latest_state()
        t0 = time.perf_counter()
        time.sleep(seconds)
        s1 = c.latest_state()
        wall = time.perf_counter() - t0
        print(f"real time: state messages {(s1.seq - s0.seq) / wall:.1f} Hz received "
              f"(control rate {1 / info.control_period:g} Hz); backend time advanced "
              f"{(s1.time - s0.time) / wall:.3f} s per wall second")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sim-seconds", type=float, default=10.0)
    ap.add_argument("--rtt-samples", type=int, default=2000)
    ap.add_argument("--realtime-seconds", type=float, default=3.0)
    ap.add_argument("--repeats", type=int, default=3, help="timed lock-step runs (the machine may be shared)")
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs")
    bench_in_process(args.sim_seconds)
    bench_lockstep(args.sim_seconds, args.rtt_samples, args.repeats)
    bench_realtime(args.realtime_seconds)
    return 0


if __name__ == "__main__":
    sys.exit(main())
