"""Benchmark the simulator backend over loopback Zenoh: lock-step speed, step round trip, state rate.

Usage: python tools/bench_backend.py [--sim-seconds 10] [--rtt-samples 2000] [--repeats 3] [--physics PRESET]
       python tools/bench_backend.py --compare-physics [--repeats 5]   (presets interleaved, binary + polled)
Targets (issue 3): lock-step >= 20x real time at a 50 Hz control rate with the robot pushing 4 boxes;
step-query round trip < 1 ms median. Also printed, to tell this code's costs from the machine's: physics
alone in process (the ceiling), both wire forms of the step query (interleaved runs) and the loopback
Zenoh round trip of an echo server (the transport floor).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time

from namo_bt.sim import demo_scenes

from namo_bt.transport.messages import Command
from namo_bt.transport.session import open_session
from namo_bt.transport.spawn import free_port, spawn_backend

ECHO_KEY = "bench/echo"


def _percentile(values: list[float], q: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, int(q * len(s)))]


def bench_in_process(sim_seconds: float, pause_s: float = 3e-4, physics: str = "default") -> None:
    """Physics and the binary state out, in process (no Zenoh), same scene and commands: the ceilings.

    Back to back, and with a short sleep between control periods, as a lock-step loop has while the step
    travels and the client works: on a VM the next step then runs on colder caches / a rescheduled CPU.
    The time of the pauses is not counted.
    """
    from namo_bt.sim.physics import physics_preset
    from namo_bt.sim.world import SimWorld

    from namo_bt.scene import scene_from_dict

    for pause in (0.0, pause_s):
        world = SimWorld(scene_from_dict(demo_scenes.four_box_cluster()), physics=physics_preset(physics))
        try:
            n = round(0.02 / world.physics.dt)
            world.set_tracks(0.3, 0.3)
            wall = 0.0
            for i in range(round(sim_seconds / 0.02)):
                if pause:
                    time.sleep(pause)
                t = time.perf_counter()
                world.step(n)
                world.binary_step_reply(i)     # what the backend does after every step (fastest wire form)
                wall += time.perf_counter() - t
        finally:
            world.close()
        how = f", {pause * 1e3:g} ms sleep between periods (not counted)" if pause else ", back to back"
        print(f"in process ({physics} physics + state encoding, no Zenoh{how}): {sim_seconds:.1f} s simulated in "
              f"{wall:.2f} s = {sim_seconds / wall:.1f}x real time")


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


def bench_lockstep(sim_seconds: float, rtt_samples: int, repeats: int, physics: str = "default") -> None:
    """The executive's case (one stepping client that reads the replies), then the same with an observer."""
    with spawn_backend(demo_scenes.four_box_cluster(), timeout=60, extra_args=("--physics", physics)) as proc, \
            proc.client() as c:
        info = c.require_backend(20)
        c.watch_state(False)        # the stepping client reads the replies (as the executive's link does)
        n = info.steps_per_control
        drive = Command(0.3, 0.3)
        periods = round(sim_seconds / info.control_period)
        print(f"lock-step, {info.physics} physics, {info.physics_dt * 1e3:.2f} ms physics steps x {n} per 20 ms "
              f"control period, robot + 4 boxes in contact:")
        # (binary wire form, reply polling) variants, interleaved so that all see the same machine load
        variants = ((True, True), (False, True), (True, False), (False, False))
        spin = c.step_spin_s

        def label(v: tuple[bool, bool]) -> str:
            return f"{'binary' if v[0] else 'JSON'} step queries, {'polled' if v[1] else 'blocking'} reply"

        def use(v: tuple[bool, bool]) -> None:
            c.binary_steps, c.step_spin_s = v[0], (spin if v[1] else 0.0)

        speeds: dict[tuple[bool, bool], list[float]] = {v: [] for v in variants}
        for i in range(repeats):
            for v in variants:
                use(v)
                speeds[v].append(_timed_run(proc, c, None, drive, n, periods, info.control_period,
                                            f"run {i + 1}, {label(v)}"))
        for v in variants:
            median = statistics.median(speeds[v])
            verdict = f" (target >= 20x: {'met' if median >= 20 else 'NOT met'})" if v == variants[0] else ""
            print(f"  lock-step speed, {label(v)}: median {median:.1f}x, best {max(speeds[v]):.1f}x real time{verdict}")

        for name, cmd, steps, v in (("1 physics step", Command(0.0, 0.0), 1, variants[0]),
                                    ("1 physics step", Command(0.0, 0.0), 1, variants[1]),
                                    ("1 physics step", Command(0.0, 0.0), 1, variants[3]),
                                    ("1 control period", drive, n, variants[0])):
            use(v)
            c.reset(0)
            rtt = []
            for _ in range(rtt_samples):
                t = time.perf_counter()
                c.step(cmd, steps)
                rtt.append((time.perf_counter() - t) * 1e3)
            median = statistics.median(rtt)
            verdict = f" (target < 1 ms: {'met' if median < 1.0 else 'NOT met'})" if v == variants[0] else ""
            print(f"  step round trip ({name}, {label(v)}, {rtt_samples} queries): median {median:.3f} ms, "
                  f"p90 {_percentile(rtt, 0.9):.3f} ms, p99 {_percentile(rtt, 0.99):.3f} ms{verdict}")
        use(variants[1])                # the observer run below: the executive's defaults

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


def _echo_server(port: int, work_s: float) -> None:
    """Child process of :func:`bench_transport_floor`: a queryable that busy-waits ``work_s``, replies 1 KB."""
    session = open_session(listen=[f"tcp/127.0.0.1:{port}"])
    payload = b"x" * 1024

    def on_query(query) -> None:
        t = time.perf_counter()
        while time.perf_counter() - t < work_s:
            pass
        query.reply(query.key_expr, payload)

    queryable = session.declare_queryable(ECHO_KEY, on_query)
    print("ready", flush=True)
    sys.stdin.read()                      # serve until the parent closes our stdin
    queryable.undeclare()
    session.close()


def bench_transport_floor(samples: int, works_ms: tuple[float, ...] = (0.0, 1.0)) -> None:
    """What the machine's loopback Zenoh costs per round trip, with no physics or codec of ours.

    An echo queryable in another process, the same session settings as the backend; with a busy time in the
    server, the sleeping client and idle threads must be woken again, which costs more than a hot echo.
    """
    for work in works_ms:
        proc = subprocess.Popen([sys.executable, __file__, "--echo-server", str(port := free_port()), str(work / 1e3)],
                                stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        session = None
        try:
            if proc.stdout.readline().strip() != "ready":
                raise RuntimeError("echo server did not start")
            session = open_session(connect=[f"tcp/127.0.0.1:{port}"])
            deadline = time.monotonic() + 10
            while not list(session.get(ECHO_KEY, payload=b"y" * 100, timeout=0.5)):
                if time.monotonic() > deadline:
                    raise RuntimeError("echo server did not answer")
            rtt = []
            for i in range(samples + 50):
                t = time.perf_counter()
                for reply in session.get(ECHO_KEY, payload=b"y" * 100, timeout=2.0):
                    reply.ok.payload.to_bytes()
                if i >= 50:
                    rtt.append((time.perf_counter() - t) * 1e3 - work)
            print(f"  transport floor (loopback Zenoh query, 100 B out, 1 KB back, server busy {work:g} ms): "
                  f"median {statistics.median(rtt):.3f} ms on top of the busy time, p90 {_percentile(rtt, 0.9):.3f} ms")
        finally:
            if session is not None:
                session.close()
            proc.stdin.close()
            proc.wait(10)


def compare_physics(sim_seconds: float, repeats: int) -> None:
    """Lock-step speed of every physics preset over Zenoh (binary, polled), runs interleaved across one
    backend per preset so that all see the same machine load; in-process ceilings alongside."""
    from contextlib import ExitStack

    from namo_bt.sim.physics import PHYSICS_PRESETS

    with ExitStack() as stack:
        backends = {}
        for name in PHYSICS_PRESETS:
            proc = stack.enter_context(spawn_backend(demo_scenes.four_box_cluster(), timeout=60,
                                                     extra_args=("--physics", name)))
            c = stack.enter_context(proc.client())
            info = c.require_backend(20)
            c.watch_state(False)
            c.binary_steps = True
            backends[name] = (proc, c, info)
        speeds: dict[str, list[float]] = {name: [] for name in backends}
        for i in range(repeats):
            for name, (proc, c, info) in backends.items():
                periods = round(sim_seconds / info.control_period)
                speeds[name].append(_timed_run(proc, c, None, Command(0.3, 0.3), info.steps_per_control, periods,
                                               info.control_period, f"run {i + 1}, {name} physics"))
    for name in PHYSICS_PRESETS:
        bench_in_process(sim_seconds, physics=name)
    for name, v in speeds.items():
        print(f"  lock-step speed, {name} physics, binary + polled: median {statistics.median(v):.1f}x, "
              f"best {max(v):.1f}x real time (target >= 20x)")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sim-seconds", type=float, default=10.0)
    ap.add_argument("--rtt-samples", type=int, default=2000)
    ap.add_argument("--realtime-seconds", type=float, default=3.0)
    ap.add_argument("--repeats", type=int, default=3, help="timed lock-step runs (the machine may be shared)")
    ap.add_argument("--physics", default="default", help="physics preset of the backend (namo-bt sim --physics)")
    ap.add_argument("--compare-physics", action="store_true",
                    help="only the lock-step speed of every physics preset, runs interleaved")
    ap.add_argument("--echo-server", nargs=2, metavar=("PORT", "WORK_S"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.echo_server:
        _echo_server(int(args.echo_server[0]), float(args.echo_server[1]))
        return 0
    from namo_bt.sim.physics import PHYSICS_PRESETS

    if args.physics not in PHYSICS_PRESETS:
        ap.error(f"--physics {args.physics!r}: expected one of {', '.join(PHYSICS_PRESETS)}")
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs")
    if args.compare_physics:
        compare_physics(args.sim_seconds, args.repeats)
        return 0
    bench_in_process(args.sim_seconds, physics=args.physics)
    bench_lockstep(args.sim_seconds, args.rtt_samples, args.repeats, args.physics)
    bench_transport_floor(min(args.rtt_samples, 1000))
    bench_realtime(args.realtime_seconds)
    return 0


if __name__ == "__main__":
    sys.exit(main())
