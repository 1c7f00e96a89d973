"""Check a running backend (simulator or real-robot bridge) against the namo-bt Zenoh protocol.

Usage: python tools/backend_conformance.py tcp/127.0.0.1:7447 [--robot namo]
       python tools/backend_conformance.py tcp/127.0.0.1:7447 --ros2 [ROBOT.yaml] [--boxes o1,o2]   (ROS 2 mode)
Prints PASS/FAIL/SKIP per check; exits 1 if any check fails.
"""

from __future__ import annotations

import argparse
import sys

from namo_bt.transport.conformance import run_conformance


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("endpoint", help="Zenoh endpoint of the backend, e.g. tcp/127.0.0.1:7447")
    ap.add_argument("--robot", default="namo")
    ap.add_argument("--timeout", type=float, default=5.0, help="seconds to wait for the backend")
    ap.add_argument("--ros2", nargs="?", const="", metavar="FILE",
                    help="check a ROS 2 robot over rmw_zenoh against robot file FILE (default: the built-in one)")
    ap.add_argument("--boxes", default="", help="ROS 2 mode: comma-separated box ids of the PoseArray")
    args = ap.parse_args()
    try:
        if args.ros2 is not None:
            from namo_bt.transport.ros2.conformance import run_ros2_conformance
            from namo_bt.transport.ros2.robot_file import load_robot_file

            boxes = tuple(b for b in args.boxes.split(",") if b)
            results = run_ros2_conformance(args.endpoint, load_robot_file(args.ros2 or None), boxes, args.timeout)
        else:
            results = run_conformance(args.endpoint, args.robot, args.timeout)
    except ValueError as exc:
        print(f"backend_conformance: error: {exc}", file=sys.stderr)
        return 2
    for r in results:
        print(f"{r.status:4}  {r.name:24} {r.detail}")
    failed = [r for r in results if r.status == "FAIL"]
    print(f"{len(results) - len(failed)}/{len(results)} checks passed or skipped, {len(failed)} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
