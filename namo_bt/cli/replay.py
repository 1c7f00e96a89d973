"""`namo-bt replay LOG`: step through a tree snapshot log (JSONL written during a run).

A Groot2 ``.btlog`` (written next to it by `namo-bt run`) prints its transitions and final tree.
Without options it prints one line per tick (status and blackboard changes) and the final tree;
``--at N`` shows the tree and blackboard after tick N (``--svg``/``--png`` draw it); ``--step`` shows
every tick's tree and waits for Enter (``q`` quits).
"""

from __future__ import annotations

import argparse
import json
import sys

from namo_bt.bt.render import png_tree, text_tree, write_svg
from namo_bt.bt.snapshot import ReplayState, read_log, replay_states
from namo_bt.errors import UserError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("log", metavar="LOG", help="snapshot log (tree.jsonl) or Groot2 log (.btlog)")
    parser.add_argument("--step", action="store_true", help="show each tick, wait for Enter (q quits)")
    parser.add_argument("--at", type=int, metavar="N", help="show the state after tick N")
    parser.add_argument("--ascii", action="store_true", help="ASCII instead of unicode")
    parser.add_argument("--svg", metavar="OUT", help="with --at: write the tree state as SVG")
    parser.add_argument("--png", metavar="OUT", help="with --at: write the tree state as PNG")


def _short(name: str) -> str:
    return name.rsplit("/", 1)[-1]


def tick_line(state: ReplayState) -> str:
    changes = ", ".join(f"{_short(p)}={s}" for p, s in state.changed.items())
    line = f"tick {state.tick:>4}  t={state.t:9.3f}  root={state.root:<8} {changes}"
    for fault in state.faults:
        line += f"\n           fault: {fault}"
    return line


def frame(header: dict, state: ReplayState, ascii_only: bool) -> str:
    bb = "\n".join(f"  {k}: {json.dumps(v)[:120]}" for k, v in sorted(state.blackboard.items()))
    return f"tick {state.tick}  root {state.root}\n{text_tree(header['nodes'], state.status, ascii_only)}\nblackboard:\n{bb}"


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
    if args.svg or args.png:
        raise UserError("--svg/--png need --at N")
    if args.step:
        interactive = sys.stdin.isatty()
        for state in states:
            print(frame(header, state, args.ascii))
            if interactive:
                answer = input("-- Enter: next tick, q: quit -- ")
                if answer.strip().lower() == "q":
                    break
            else:
                print()
        return 0
    for state in states:
        print(tick_line(state))
    print()
    print(frame(header, states[-1], args.ascii))
    return 0
