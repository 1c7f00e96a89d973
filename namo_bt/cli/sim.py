"""`namo-bt sim SCENE`: start the PyBullet backend and serve it over Zenoh until SIGINT/SIGTERM."""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
import time
from pathlib import Path

from namo_bt.errors import UserError
from namo_bt.sim.physics import PHYSICS_PRESETS, physics_preset
from namo_bt.transport.session import DEFAULT_ENDPOINT, check_endpoint


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", metavar="SCENE", help="built-in scene name or scene YAML file")
    parser.add_argument("--listen", default=DEFAULT_ENDPOINT, metavar="ENDPOINT",
                        help=f"Zenoh endpoint to listen on (default {DEFAULT_ENDPOINT})")
    parser.add_argument("--realtime", action="store_true",
                        help="advance in real time and publish state at the control rate (default: lock-step)")
    parser.add_argument("--gui", action="store_true", help="open the PyBullet GUI (implies visual meshes)")
    parser.add_argument("--seed", type=int, default=0, help="simulation seed (default 0)")
    parser.add_argument("--robot", default="namo", help="robot name in the key space namo/<robot>/... (default namo)")
    parser.add_argument("--control-hz", type=float, default=50.0, help="control / state rate in real time (default 50)")
    parser.add_argument("--command-timeout", type=float, default=0.5,
                        help="seconds without a command after which the tracks stop (default 0.5)")
    parser.add_argument("--poll-ms", type=float, default=2.0,
                        help="lock-step: keep the CPU awake this long after each step reply, for the client's "
                             "next step (default 2; 0 = sleep at once)")
    parser.add_argument("--physics", choices=tuple(PHYSICS_PRESETS), default="default",
                        help="physics preset: default (dt 10 ms, 20 iterations, PyBullet's contact ERP; the "
                             "settings every published figure was measured on) or faithful (contact ERP 0.4, "
                             "rigid-body boxes: closer to a converged reference and cheaper; "
                             "tools/bench_physics.py)")
    parser.add_argument("--ros2", nargs="?", const="", metavar="FILE",
                        help="also serve the world as a ROS 2 robot over rmw_zenoh (robot file FILE, default: the "
                             "built-in one; implies --realtime at the file's control rate)")
    parser.add_argument("--config", metavar="FILE",
                        help="the tunables file of plan/run (namo_bt/config_default.yaml), checked here so that one "
                             "file serves every command; none of its namespaces concerns the simulator")
    parser.add_argument("--quiet", action="store_true", help="log warnings only")


def run(args: argparse.Namespace) -> int:
    from namo_bt.scene import load_scene
    from namo_bt.transport.keys import check_robot_name

    try:
        check_endpoint(args.listen)
        check_robot_name(args.robot)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    if args.control_hz <= 0 or args.command_timeout <= 0:
        raise UserError("--control-hz and --command-timeout must be positive")
    if not 0 <= args.poll_ms <= 1000:
        raise UserError("--poll-ms must be between 0 and 1000")
    if args.gui and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise UserError("--gui needs a display (DISPLAY is not set); run without --gui")
    if args.config is not None:
        from namo_bt.config import load_config

        load_config(args.config)          # bad tunables fail here, as in plan and run (exit 2)
    scene = load_scene(args.scene)
    logging.basicConfig(level=logging.WARNING if args.quiet else logging.INFO, stream=sys.stderr,
                        format="%(asctime)s %(name)s %(levelname)s: %(message)s")

    from namo_bt.sim.server import BackendServer, ServerOptions

    rf = None
    if args.ros2 is not None:
        from namo_bt.transport.ros2.launch import robot_file_for_sim

        rf = robot_file_for_sim(args.ros2)
        args.realtime, args.control_hz = True, rf.control_hz
    opts = ServerOptions(robot=args.robot, listen=args.listen, realtime=args.realtime,
                         control_period=1.0 / args.control_hz, command_timeout=args.command_timeout,
                         seed=args.seed, gui=args.gui, poll_s=args.poll_ms / 1e3,
                         physics=physics_preset(args.physics))
    server = BackendServer(scene, opts)
    try:
        server.start()
    except Exception as exc:  # zenoh.ZError: port in use, bad endpoint
        server.close()
        raise UserError(f"cannot listen on {args.listen}: {exc}") from None
    adapter = None
    if rf is not None:
        from namo_bt.transport.ros2.launch import attach_robot_adapter

        adapter = attach_robot_adapter(server, rf)

    stopped_by: list[int] = []

    def on_signal(signum, _frame):
        stopped_by.append(signum)
        server.stop()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    _watch_parent(server)
    print(f"namo-bt sim: serving '{scene.name}' for robot '{args.robot}' on {args.listen} "
          f"({'real time' if args.realtime else 'lock-step'}, {args.physics} physics); Ctrl-C to stop", file=sys.stderr, flush=True)
    try:
        server.serve()
    finally:
        if adapter is not None:
            adapter.close()
        server.close()
    if stopped_by:
        name = signal.Signals(stopped_by[0]).name
        print(f"namo-bt sim: stopped ({name})", file=sys.stderr)
        return 128 + stopped_by[0]          # 130 Ctrl-C, 143 SIGTERM, as shells report a signal
    print("namo-bt sim: stopped", file=sys.stderr)
    return 0


def _watch_parent(server) -> None:
    """If started by ``spawn_backend`` (parent pid in the environment), stop when that parent is gone."""
    import threading

    from namo_bt.transport.spawn import ORPHAN_REMOVES_ENV, PARENT_PID_ENV

    raw = os.environ.get(PARENT_PID_ENV, "")
    if not raw.isdigit():
        return
    parent = int(raw)
    leftovers = [p for p in os.environ.get(ORPHAN_REMOVES_ENV, "").split(os.pathsep) if p]

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        print(f"namo-bt sim: parent process {parent} is gone; stopping", file=sys.stderr, flush=True)
        for path in leftovers:          # the parent's temporary files: it cannot remove them any more
            Path(path).unlink(missing_ok=True)
        server.stop()

    threading.Thread(target=watch, name="namo-sim-parent-watch", daemon=True).start()
