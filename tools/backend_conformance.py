"""Check a running backend (simulator or real-robot bridge) against the namo-bt Zenoh protocol.

Usage: python tools/backend_conformance.py tcp/127.0.0.1:7447 [--robot namo]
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
    args = ap.parse_args()
    try:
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
