"""How long can a planning call run between two polls of its cancel checker? (issue 17: a halted planning
leaf must stop within 50 ms of CPU.)

Plans each scene with a checker that never cancels but records the CPU time of every poll, and prints the
longest gaps with the code that polled at the end of each gap, so the sections that poll too rarely can be
found. The worst gap bounds the CPU a cancel can take (plus the unwinding).

    .venv/bin/python tools/bench_cancel_latency.py paper-scene-1 tools/../some.yaml --top 5
"""

from __future__ import annotations

import argparse
import time
import traceback

from namo_bt.planning.namo import plan_namo
from namo_bt.scene import load_scene


class PollRecorder:
    """A cancel checker that never cancels and remembers the longest CPU gaps between its polls."""

    def __init__(self, top: int) -> None:
        self.top = top
        self.last = time.process_time()
        self.polls = 0
        self.gaps: list[tuple[float, str]] = []
        self.last_where = "start"

    def __call__(self) -> bool:
        now = time.process_time()
        gap = now - self.last
        self.polls += 1
        frames = traceback.extract_stack(limit=4)[:-2]
        where = " <- ".join(f"{f.name} ({f.filename.rsplit('/', 1)[-1]}:{f.lineno})" for f in reversed(frames))
        if len(self.gaps) < self.top or gap > self.gaps[-1][0]:
            self.gaps = sorted([*self.gaps, (gap, f"from {self.last_where}\n              to   {where}")],
                               reverse=True)[: self.top]
        self.last_where = where
        self.last = time.process_time()
        return False


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenes", nargs="+", help="built-in scene names or scene YAML files")
    ap.add_argument("--top", type=int, default=3, help="longest gaps to print per scene (default 3)")
    args = ap.parse_args()
    for name in args.scenes:
        scene = load_scene(name)
        rec = PollRecorder(args.top)
        t0 = time.process_time()
        plan_namo(scene, cancel=rec)
        cpu = time.process_time() - t0
        print(f"{name}: {rec.polls} polls in {cpu:.2f} s CPU; longest gaps:")
        for gap, where in rec.gaps:
            print(f"  {gap * 1000:7.1f} ms  {where}")


if __name__ == "__main__":
    main()
