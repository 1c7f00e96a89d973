"""`namo-bt`: the command line of the NAMO behaviour-tree executive (one module per subcommand).

Each subcommand lives in ``namo_bt/cli/<name>.py`` and exposes ``add_arguments(parser)`` and
``run(args) -> int``. Modules are imported only when their subcommand runs, so a slow import (pybullet,
torch) never delays the others. User errors (:class:`~namo_bt.errors.UserError`, including bad scenes)
become one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence

from namo_bt.errors import UserError

#: subcommand -> (module, one-line help)
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "run": ("namo_bt.cli.run", "plan and execute a mission on a built-in scene or scene file"),
    "plan": ("namo_bt.cli.plan", "plan a NAMO mission (hypothesis table, JSON, plot)"),
    "sim": ("namo_bt.cli.sim", "start the PyBullet backend served over Zenoh"),
    "tree": ("namo_bt.cli.tree", "print or render a mission tree file"),
    "replay": ("namo_bt.cli.replay", "step through a tree snapshot log"),
    "view": ("namo_bt.cli.view", "watch a mission tree live or recorded in a browser"),
    "scenes": ("namo_bt.cli.scenes", "list or validate scenes"),
}


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    from namo_bt import __version__

    parser = argparse.ArgumentParser(prog="namo-bt", description="Navigation among movable obstacles: plan, "
                                     "run and inspect behaviour-tree missions that push boxes out of the way.")
    parser.add_argument("--version", action="version", version=f"namo-bt {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module_name, help_text) in SUBCOMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if name == only:
            module = importlib.import_module(module_name)
            module.add_arguments(p)
            p.set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    command = next((a for a in argv if not a.startswith("-")), None)
    parser = build_parser(only=command if command in SUBCOMMANDS else None)
    args = parser.parse_args(argv)
    if getattr(args, "_run", None) is None:
        parser.print_help()
        return 2
    try:
        return int(args._run(args) or 0)
    except UserError as exc:
        print(f"namo-bt {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"namo-bt {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # Output piped into e.g. `head` that closed early: not an error worth a traceback.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    sys.exit(main())
