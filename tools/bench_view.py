"""What the browser viewer costs the mission: tick time without a viewer, with the `--view` server and no
tab, with 1 and with 5 open tabs (real headless Chromium), and the live latency from a tick to the page.

The mission tree (trees/mission.xml) runs with instant scripted skills, as in bench_tree.py, and always
logs to a JSONL file (as `namo-bt run` does); the viewer adds its hook (a second SnapshotLogger feeding
the store) and the HTTP server. "Pollers" are HTTP clients in their own processes that ask like the page
does, without drawing anything: the server's own cost. Tabs long-poll the server and redraw the page, competing for the same
CPU cores as the executive, so on a small machine the figure includes the browser's own load. The tabs
are tabs of one headless Chromium; the latency is measured in the first.
Latency: ticks are spaced ``--latency-gap`` apart; the page notes when each new tick was drawn.

    .venv/bin/python tools/bench_view.py [--ticks N] [--repeats R]
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path
from types import SimpleNamespace

from namo_bt.skills.scripted import LeafScript, RecordingRobot

from namo_bt.bt.executive import Executive
from namo_bt.bt.loader import load_tree
from namo_bt.bt.service import ScriptedPlanningService
from namo_bt.bt.snapshot import JsonlSink, SnapshotLogger
from namo_bt.bt.substitution import Rule, Substitution
from namo_bt.nodes import default_registry
from namo_bt.view.attach import LiveViewOptions, attach_live_views


def make(hooks: list) -> Executive:
    tree = load_tree("mission", default_registry(), substitution=Substitution([Rule(impl="scripted", category="skill")]))
    rel = [SimpleNamespace(obstacle=o, modes=[("back", "C")]) for o in ("o1", "o2")]
    planning = ScriptedPlanningService(strategies=["namo"], blockers=["o1"], relocations=[rel])
    script = LeafScript({"Push": ["R" * 5 + "S"] * 10**6})
    return Executive(tree, robot=RecordingRobot(), planning=planning, script=script, period_s=0, hooks=hooks)


def tick_us(ex: Executive, ticks: int) -> tuple[float, float]:
    """Wall and executive-thread CPU µs per tick (CPU time leaves out waiting for a busy machine)."""
    for _ in range(50):
        ex.tick()
    t0, c0 = time.perf_counter(), time.thread_time()
    for _ in range(ticks):
        ex.tick()
    return (time.perf_counter() - t0) / ticks * 1e6, (time.thread_time() - c0) / ticks * 1e6


#: a client polling like the page does (long poll, then 100 ms pause), in its own process
POLLER = """
import json, sys, time, urllib.request
url, gen, since, events = sys.argv[1], 0, 0, 0
while True:
    with urllib.request.urlopen(f"{url}api/log?gen={gen}&since={since}&events={events}&wait=1.5") as r:
        res = json.loads(r.read())
    gen, since, events = res["gen"], res["next"], events + len(res["events"])
    time.sleep(0.1)
"""


def run_case(tabs: int | None, ticks: int, log_dir: str, chromium: str | None,
             pollers: int = 0) -> tuple[tuple[float, float], list[float]]:
    """(wall, CPU) µs per tick (``tabs`` None: no viewer) and, with tabs, the tick-to-page latencies in ms."""
    import subprocess

    sink = JsonlSink(os.path.join(log_dir, "bench.jsonl"), flush_every=200)
    views = attach_live_views(LiveViewOptions(port=0), stream=open(os.devnull, "w")) if tabs is not None else None
    ex = make([SnapshotLogger([sink])] + (views.hooks if views else []))
    ex.setup()
    browsers = []
    procs = [subprocess.Popen([sys.executable, "-c", POLLER, views.url]) for _ in range(pollers)] if views else []
    try:
        if views is not None and tabs:
            sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))   # the tests' CDP driver
            from browser import Browser

            browsers = [Browser(chromium)]          # one browser, ``tabs`` tabs (as a person would open them)
            ex.tick()
            browsers[0].open(views.url)
            browsers[0].wait_for("document.body.dataset.loaded === '1'", timeout=60)
            for _ in range(tabs - 1):
                browsers[0].call("Target.createTarget", url=views.url, background=True)   # the measured tab stays in front
        us = tick_us(ex, ticks)
        latencies = latency_ms(ex, browsers[0]) if browsers else []
    finally:
        for proc in procs:
            proc.kill()
            proc.wait()
        for b in browsers:
            b.close()
        if views is not None:
            views.close()
        sink.close()
    return us, latencies


def latency_ms(ex: Executive, browser: object, samples: int = 20, gap_s: float = 0.25) -> list[float]:
    browser.eval("window.__seen = {}; new MutationObserver(() => { const t = document.body.dataset.tick; "  # type: ignore[attr-defined]
                 "if (!(t in window.__seen)) window.__seen[t] = Date.now(); })"
                 ".observe(document.body, {attributes: true, attributeFilter: ['data-tick']});")
    sent = {}
    for _ in range(samples):
        time.sleep(gap_s)
        ex.tick()
        sent[ex.ticks] = time.time() * 1000.0
    time.sleep(1.0)
    seen = browser.eval("JSON.stringify(window.__seen)")  # type: ignore[attr-defined]
    import json

    seen = {int(k): v for k, v in json.loads(seen).items()}
    return [seen[t] - sent[t] for t in sent if t in seen]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--ticks", type=int, default=3000)
    p.add_argument("--repeats", type=int, default=3)
    args = p.parse_args()
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    cases: list[tuple[str, int | None, int]] = [("no viewer", None, 0), ("--view, no tab", 0, 0),
                                                ("--view, 5 pollers", 0, 5)]
    if chromium:
        cases += [("--view, 1 tab", 1, 0), ("--view, 5 tabs", 5, 0)]
    else:
        print("chromium not installed: only the cases without a browser tab")
    with tempfile.TemporaryDirectory() as tmp:
        print(f"medians of {args.repeats} run(s) of {args.ticks} ticks, {os.cpu_count()} CPU(s)")
        print(f"{'case':<18} {'wall µs/tick':>13} {'CPU µs/tick':>12}   tick→page latency ms")
        for name, tabs, pollers in cases:
            runs = [run_case(tabs, args.ticks, tmp, chromium, pollers) for _ in range(args.repeats)]
            wall = statistics.median(r[0][0] for r in runs)
            cpu = statistics.median(r[0][1] for r in runs)
            lat = [x for r in runs for x in r[1]]
            lat_text = (f"median {statistics.median(lat):.0f}, max {max(lat):.0f} (n={len(lat)})" if lat else "-")
            print(f"{name:<18} {wall:>13.0f} {cpu:>12.0f}   {lat_text}", flush=True)


if __name__ == "__main__":
    main()
