"""`namo-bt replay LOG`: read a tree snapshot log (``tree.jsonl``, written during every run).

By default it prints one line per tick in which something changed (a node's status, a blackboard key,
a fault), with a legend, then the final tree. ``--all`` prints every tick. ``--at N`` shows the tree and
blackboard after tick N (``--svg``/``--png`` draw it). ``--step`` walks the log: Enter goes to the next
change, ``e`` to the next event (plan, replan, contact switch, failure, LLM call), ``q`` quits.

The time column is backend (simulated) time, the clock of the report and of the status line; logs from
before it was recorded show the mission clock instead.

A Groot2 ``.btlog`` (written next to it by `namo-bt run`) prints its transitions and final tree.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Iterator

from namo_bt.bt.render import png_tree, text_tree, write_svg
from namo_bt.bt.snapshot import ReplayState, read_log, replay_states
from namo_bt.errors import UserError

LEGEND = """\
legend: tick = executive tick; t = backend (simulated) time in s; root = the root's status;
        Node=STATUS for each node whose status changed (S SUCCESS, F FAILURE, R RUNNING, I INVALID);
        +key for each blackboard key written; [event] plan, replan, switch, failure, llm"""

SHORT = {"SUCCESS": "S", "FAILURE": "F", "RUNNING": "R", "INVALID": "I"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("log", metavar="LOG", help="snapshot log (tree.jsonl of a run directory) or Groot2 log (.btlog)")
    parser.add_argument("--step", action="store_true",
                        help="walk the log: Enter = next change, e = next event, q = quit")
    parser.add_argument("--all", action="store_true", help="print every tick, also those where nothing changed")
    parser.add_argument("--at", type=int, metavar="N", help="show the state after tick N")
    parser.add_argument("--ascii", action="store_true", help="ASCII instead of unicode")
    parser.add_argument("--svg", metavar="OUT", help="with --at: write the tree state as SVG")
    parser.add_argument("--png", metavar="OUT", help="with --at: write the tree state as PNG")


def _short(name: str) -> str:
    return name.rsplit("/", 1)[-1]


def clock(state: ReplayState) -> float:
    """Backend time when the log has it, else the mission clock."""
    return state.sim_t if state.sim_t is not None else state.t


def events(state: ReplayState, acting: frozenset[str] = frozenset()) -> list[str]:
    """What a person debugging looks for in this tick: plans, replans, contact switches (one mode to
    another), LLM calls, and failures of acting nodes (``acting``: paths of Actions and skill leaves; a
    condition such as IsStrategy answering no is not a failure) or faults."""
    bb, before = state.bb_changed, state.bb_before
    out = []
    if bb.get("plan") is not None:
        out.append("plan")
    if bb.get("replans"):
        out.append("replan")
    if bb.get("contact_mode") is not None and before.get("contact_mode") is not None:
        out.append("switch")
    if bb.get("llm_calls"):
        out.append("llm")
    if state.faults or any(s == "FAILURE" and p in acting for p, s in state.changed.items()):
        out.append("failure")
    return out


def acting_nodes(header: dict) -> frozenset[str]:
    """Paths whose FAILURE is an event: Action nodes and skill leaves (conditions of the plan are not)."""
    return frozenset(n["path"] for n in header["nodes"] if n.get("kind") == "Action" or n.get("category") == "skill")


def changed(state: ReplayState) -> bool:
    return bool(state.changed or state.bb_changed or state.faults)


def tick_line(state: ReplayState, acting: frozenset[str] = frozenset()) -> str:
    nodes = " ".join(f"{_short(p)}={SHORT.get(s, s)}" for p, s in state.changed.items())
    keys = " ".join(f"+{k}" for k in state.bb_changed)
    marks = "".join(f" [{e}]" for e in events(state, acting))
    line = f"tick {state.tick:>5}  t={clock(state):8.2f}  root={SHORT.get(state.root, state.root)}{marks}  {nodes}"
    if keys:
        line += f"  {keys}"
    for fault in state.faults:
        line += f"\n             fault: {fault}"
    return line.rstrip()


def frame(header: dict, state: ReplayState, ascii_only: bool) -> str:
    bb = "\n".join(f"  {'*' if k in state.bb_changed else ' '}{k}: {json.dumps(v)[:120]}"
                   for k, v in sorted(state.blackboard.items()))
    marks = "".join(f" [{e}]" for e in events(state, acting_nodes(header)))
    return (f"tick {state.tick}  t={clock(state):.2f} s  root {state.root}{marks}\n"
            f"{text_tree(header['nodes'], state.status, ascii_only)}\nblackboard (* = written this tick):\n{bb}")


def _show_at(args: argparse.Namespace, header: dict, states: list[ReplayState]) -> int:
    match = [s for s in states if s.tick == args.at]
    if not match:
        raise UserError(f"{args.log}: no tick {args.at} (ticks {states[0].tick}..{states[-1].tick})")
    state = match[0]
    print(frame(header, state, args.ascii))
    title = f"{header.get('file', '')} tick {state.tick}"
    if args.svg:
        write_svg(header["nodes"], args.svg, state.status, title)
        print(f"wrote {args.svg}")
    if args.png:
        png_tree(header["nodes"], args.png, state.status, title)
        print(f"wrote {args.png}")
    return 0


def next_index(states: list[ReplayState], i: int, want_event: bool,
               acting: frozenset[str] = frozenset()) -> int | None:
    """The next state after ``i`` with a change (or an event); None at the end."""
    for j in range(i + 1, len(states)):
        if (events(states[j], acting) if want_event else changed(states[j])):
            return j
    return None


def walk(states: list[ReplayState], answers: Iterator[str],
         acting: frozenset[str] = frozenset()) -> Iterator[ReplayState]:
    """The states ``--step`` shows, driven by the answers (Enter / e / q)."""
    i: int | None = 0
    while i is not None:
        yield states[i]
        answer = next(answers, "q").strip().lower()
        if answer == "q":
            return
        i = next_index(states, i, want_event=answer == "e", acting=acting)


def _step(args: argparse.Namespace, header: dict, states: list[ReplayState]) -> int:
    interactive = sys.stdin.isatty()

    def answers() -> Iterator[str]:
        while True:
            if not interactive:
                print()
                yield ""
                continue
            try:
                yield input("-- Enter: next change, e: next event, q: quit -- ")
            except EOFError:
                yield "q"

    for state in walk(states, answers(), acting_nodes(header)):
        print(frame(header, state, args.ascii))
    return 0


def run(args: argparse.Namespace) -> int:
    if str(args.log).endswith(".btlog"):
        from namo_bt.groot2.btlog import read_btlog, replay_text

        print(replay_text(read_btlog(args.log), args.ascii))
        return 0
    header, ticks = read_log(args.log)
    states = list(replay_states(header, ticks))
    if not states:
        raise UserError(f"{args.log}: no ticks recorded")
    if args.at is not None:
        return _show_at(args, header, states)
    if args.svg or args.png:
        raise UserError("--svg/--png need --at N")
    if args.step:
        return _step(args, header, states)
    print(LEGEND)
    shown = [s for s in states if args.all or changed(s)]
    acting = acting_nodes(header)
    for state in shown:
        print(tick_line(state, acting))
    if not args.all:
        print(f"({len(shown)} of {len(states)} ticks changed something; --all prints every tick)")
    print()
    print(frame(header, states[-1], args.ascii))
    return 0
