"""`namo-bt view SOURCE`: the mission viewer in a browser, for a run directory, a tree.jsonl or a live
mission at a Zenoh endpoint (one started with `namo-bt run --view-listen ENDPOINT`, or reached through a
Zenoh router). Serves http://127.0.0.1:8765/ until Ctrl-C; the server is read-only.
"""

from __future__ import annotations

import argparse
import threading

from namo_bt.view.server import DEFAULT_HOST, DEFAULT_PORT, ViewServer
from namo_bt.view.sources import SourceKind, ZenohSource, classify, load_recorded
from namo_bt.view.store import SnapshotStore


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("source", metavar="SOURCE", help="run directory, tree.jsonl, or Zenoh endpoint (tcp/HOST:PORT)")
    parser.add_argument("--port", type=int, default=DEFAULT_PORT, help=f"HTTP port (default {DEFAULT_PORT}; 0: any free)")
    parser.add_argument("--host", default=DEFAULT_HOST, help=f"HTTP address (default {DEFAULT_HOST}; 0.0.0.0 for the LAN)")
    parser.add_argument("--robot", default="namo", help="robot name of a live mission (default namo)")
    parser.add_argument("--listen", action="store_true", help="live: listen on the endpoint instead of connecting to it")
    parser.add_argument("--timeout", type=float, default=5.0, metavar="S",
                        help="live: how long to wait for the mission to answer (default 5 s)")


def run(args: argparse.Namespace) -> int:
    store = SnapshotStore()
    live = None
    if classify(args.source) is SourceKind.ZENOH:
        live = ZenohSource(store, args.source, args.robot, args.listen)
        live.start(args.timeout)
    else:
        load_recorded(store, args.source)
    try:
        server = ViewServer(store, args.host, args.port).start()
        print(f"namo-bt view: serving {store.meta.get('source')} at {server.url} (Ctrl-C stops)", flush=True)
        try:
            threading.Event().wait()
        finally:
            server.stop()
    finally:
        if live is not None:
            live.close()
    return 0
