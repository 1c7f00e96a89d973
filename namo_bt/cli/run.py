"""`namo-bt run SCENE`: plan and execute a NAMO mission against a backend, then report.

Starts the embedded PyBullet backend as a child process on loopback Zenoh (lock-step unless
``--realtime``) or uses ``--connect ENDPOINT``; writes ``report.json``, ``plan.png``, ``run.png``,
``run.gif``, ``tree.jsonl`` (replay with `namo-bt replay` or `namo-bt view`), ``tree.btlog`` (Groot2's
replay format) and ``trajectory.json`` into ``--out``.
Exit codes: 0 mission succeeded, 1 mission failed or stopped by --timeout / --sim-timeout (status LIMIT;
reason printed and in the report), 2 bad input or backend unreachable, 130 / 143 stopped by Ctrl-C /
SIGTERM (partial report written).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from namo_bt.cli.tree import add_substitution_arguments, substitution_from_args
from namo_bt.config import CONFIG_HELP, load_config
from namo_bt.mission import Mission, MissionConfig
from namo_bt.mission_input import CONTROLLERS, PLANNERS
from namo_bt.pushers import PUSHERS
from namo_bt.report import executed_plan_index
from namo_bt.sim.physics import PHYSICS_PRESETS
from namo_bt.view.attach import add_run_arguments, attach_from_args, write_groot2_log
from namo_bt.world_source import PERCEPTION_MODES


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", metavar="SCENE", help="built-in scene name (e.g. paper-scene-1) or a scene YAML file")
    parser.add_argument("--report", metavar="FILE.json", help="also write the report to FILE.json")
    parser.add_argument("--out", metavar="DIR", help="output directory (default runs/<scene>-<timestamp>/); "
                                                      "must be empty or new unless --force")
    parser.add_argument("--force", action="store_true", help="clear a non-empty --out directory first")
    parser.add_argument("--tree", metavar="FILE", default="mission",
                        help="mission tree: a BT.CPP v4 XML file or a built-in tree name (default mission; "
                             "also plan_then_execute, two_attempts)")
    parser.add_argument("--main-tree", metavar="ID", help="the BehaviorTree of FILE to run (default: its "
                                                           "main_tree_to_execute)")
    parser.add_argument("--dry-run", action="store_true",
                        help="run the real tree and planner with every skill leaf scripted and no backend "
                             "(a scripted skill moves the world as planned; see --swap for other outcomes)")
    parser.add_argument("--connect", metavar="ENDPOINT",
                        help="use the backend running at ENDPOINT (e.g. tcp/127.0.0.1:7447) instead of starting one")
    parser.add_argument("--ros2", nargs="?", const="", metavar="FILE",
                        help="drive a ROS 2 robot over rmw_zenoh, mapped by robot file FILE (default: the built-in "
                             "one); with --connect the robot's router, else a simulator started with --ros2")
    parser.add_argument("--realtime", action="store_true", help="run the started simulator in real time (default lock-step)")
    parser.add_argument("--controller", choices=CONTROLLERS, default="analytic",
                        help="whole-body controller of the pushing skills (default analytic)")
    parser.add_argument("--pusher", choices=PUSHERS, default="lcr",
                        help="pushing method: lcr (arm, L/C/R anchors; default), center (arm, centre anchor only), "
                             "body (no arm: the base front pushes)")
    parser.add_argument("--plan-pusher", choices=PUSHERS,
                        help="plan the relocations for this pusher instead of --pusher (e.g. execute an L/C/R "
                             "plan with body pushing, as in the paper's Fig. 8)")
    parser.add_argument("--hypothesis", metavar="LABEL",
                        help="execute this hypothesis of the plan table (e.g. NAMO-B, as `namo-bt plan SCENE` "
                             "lists them) instead of the cheapest; a label the scene's plan lacks is an error")
    parser.add_argument("--perception", choices=PERCEPTION_MODES, default="ground-truth",
                        help="box poses from the backend (ground-truth) or from AprilTags in camera images")
    parser.add_argument("--planner", choices=PLANNERS, default="hybrid-astar", help="navigation planner (default hybrid-astar)")
    parser.add_argument("--seed", type=int, default=0, help="planner and simulator seed (default 0)")
    parser.add_argument("--physics", choices=tuple(PHYSICS_PRESETS), default="default",
                        help="physics preset of the started simulator (see `namo-bt sim --help`; "
                             "default: the preset named default)")
    parser.add_argument("--no-dependency-expansion", action="store_true",
                        help="never try auxiliary relocations (the LLM fallback branch fails at once)")
    parser.add_argument("--config", metavar="FILE", help=CONFIG_HELP + "; report.json holds the effective one")
    parser.add_argument("--timeout", type=float, metavar="S",
                        help="stop the mission after S seconds of wall-clock time (status LIMIT, exit 1)")
    parser.add_argument("--sim-timeout", type=float, metavar="S",
                        help="stop the mission after S seconds of backend (simulated) time (status LIMIT, exit 1)")
    parser.add_argument("--robot", default="namo", help="robot name in the key space namo/<robot>/... (default namo)")
    parser.add_argument("--no-pictures", action="store_true", help="skip plan.png, run.png and run.gif")
    parser.add_argument("--no-gif", action="store_true", help="skip the run.gif animation")
    talk = parser.add_mutually_exclusive_group()
    talk.add_argument("--verbose", "-v", action="store_true", help="show the live tree view instead of the status line")
    talk.add_argument("--quiet", "-q", action="store_true", help="no progress output, only the summary")
    add_substitution_arguments(parser)
    add_run_arguments(parser)


def run(args: argparse.Namespace) -> int:
    config = MissionConfig(
        scene=args.scene, out_dir=Path(args.out) if args.out else None,
        report_path=Path(args.report) if args.report else None, connect=args.connect, ros2=args.ros2, realtime=args.realtime, physics=args.physics,
        controller=args.controller, pusher=args.pusher, plan_pusher=args.plan_pusher, hypothesis=args.hypothesis, perception=args.perception, planner=args.planner, seed=args.seed,
        substitution=substitution_from_args(args), dependency_expansion=not args.no_dependency_expansion,
        timeout_s=args.timeout, sim_timeout_s=args.sim_timeout, robot=args.robot, quiet=args.quiet, verbose=args.verbose,
        pictures=not args.no_pictures, animation=not (args.no_pictures or args.no_gif),
        tree=args.tree, main_tree=args.main_tree, dry_run=args.dry_run, force=args.force,
        configuration=load_config(args.config),
    )
    views = attach_from_args(args)          # --view / --view-listen: live viewers of this mission
    config.hooks += views.hooks
    mission = Mission(config)
    try:
        report = mission.run()
    finally:
        views.close()
    write_groot2_log(report)                # tree.btlog next to tree.jsonl, for Groot2's log replay
    plans = list(getattr(mission.planning, "plans", []) or [])
    executed = executed_plan_index(plans)
    if executed is not None:       # the same table `namo-bt plan SCENE` prints, for the plan that was executed
        note = f" (plan {executed + 1} of {len(plans)})" if len(plans) > 1 else ""
        print(f"executed plan{note}:\n{plans[executed].table()}")
    print(report.summary())
    print(f"report: {report.files.get('report')}")
    if not report.success:
        print(f"namo-bt run: mission {report.status.lower()}: {report.reason}", file=sys.stderr)
    # no forced exit: halting the tree cancelled any planning call still running in a worker thread
    # (namo_bt.planning.cancel), so the interpreter's exit does not wait on it
    return report.exit_code
