"""`namo-bt plan SCENE`: plan a NAMO mission and print the hypothesis table (the output contract in the README).

Exit codes: 0 a feasible plan was selected, 1 no feasible hypothesis (reason printed), 2 bad input (also an
arm pusher for a scene robot too small to carry the arm: use ``--pusher body``).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from namo_bt.config import CONFIG_HELP, load_config
from namo_bt.errors import UserError
from namo_bt.planning import dependencies
from namo_bt.pushers import PUSHERS, scene_pusher
from namo_bt.scene import load_scene


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", help="built-in scene name (e.g. paper-scene-1) or a scene YAML file")
    parser.add_argument("--json", metavar="FILE", help="write the plan as JSON to FILE")
    parser.add_argument("--plot", metavar="FILE.png", help="write a figure of all hypotheses to FILE.png")
    parser.add_argument("--planner", choices=("hybrid-astar", "ompl"), default="hybrid-astar",
                        help="navigation planner backend (default: hybrid-astar)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--pusher", choices=PUSHERS, default="lcr",
                        help="plan relocations for this pusher: lcr (arm, L/C/R anchors; default), center (arm, "
                             "centre anchor only), body (no arm: the base front pushes)")
    parser.add_argument("--no-dependency-expansion", action="store_true",
                        help="do not try auxiliary relocations (LLM/geometric dependency expansion)")
    parser.add_argument("--no-prune", action="store_true",
                        help="expand every hypothesis fully, even those whose lower bound on J_total cannot beat "
                             "the best plan found (slower; the selected plan is the same)")
    parser.add_argument("--config", metavar="FILE", help=CONFIG_HELP)
    parser.add_argument("--quiet", "-q", action="store_true", help="no progress messages on stderr")
    dependencies.add_llm_arguments(parser)


def build_expander(disabled: bool, params: dependencies.ExpansionParams | None = None
                   ) -> dependencies.DependencyExpander | None:
    """The default dependency expander (offline reasoner, LLM first when ``NAMO_LLM_*`` is set)."""
    return None if disabled else dependencies.default_expander(params=params)


def _check_writable(path: str | None, what: str) -> None:
    if path is None:
        return
    parent = Path(path).resolve().parent
    if not parent.is_dir():
        raise UserError(f"{what} {path}: directory {parent} does not exist")


def run(args: argparse.Namespace) -> int:
    config = load_config(args.config)
    scene = config.scene(load_scene(args.scene))
    scene_pusher(args.pusher, scene)      # a robot too small for the arm: refuse an arm pusher
    _check_writable(args.json, "--json")
    _check_writable(args.plot, "--plot")
    from namo_bt.planning.namo import plan_namo

    def progress(msg: str) -> None:
        if not args.quiet:
            print(f"[plan] {msg}", file=sys.stderr, flush=True)

    expander = dependencies.expander_from_args(args, config.dependencies)
    try:
        plan = plan_namo(scene, planner=args.planner, seed=args.seed, expander=expander, progress=progress,
                         pusher=args.pusher, prune=not args.no_prune, settings=config.planning)
    finally:
        if expander is not None and hasattr(expander, "close"):
            expander.close()
    print(plan.table())
    if args.json:
        try:
            data = {**plan.to_json(), "config_file": args.config, "config": config.effective(scene)}
            Path(args.json).write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
        except OSError as exc:
            raise UserError(f"--json {args.json}: cannot write ({exc})") from None
    if args.plot:
        from namo_bt.planning.plot import plot_plan

        try:
            plot_plan(plan, args.plot)
        except OSError as exc:
            raise UserError(f"--plot {args.plot}: cannot write ({exc})") from None
    return 0 if plan.selected is not None else 1
