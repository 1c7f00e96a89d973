"""Hook the viewer (and remote viewers on Zenoh) into a mission that is about to run.

``namo-bt run`` calls :func:`add_run_arguments` on its parser and :func:`attach_from_args` before the
mission starts; the returned :class:`LiveViews` carries the executive hooks to add and is closed after
the run. ``--view [PORT]`` serves the page in-process (the hook only appends records to the store: the
HTTP threads do the rest); ``--view-listen ENDPOINT`` opens a Zenoh session listening there and
publishes the snapshots (rate-limited) for ``namo-bt view ENDPOINT`` on another machine.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass, field
from typing import Any

from namo_bt.bt.snapshot import SnapshotLogger
from namo_bt.errors import UserError
from namo_bt.view.server import DEFAULT_HOST, DEFAULT_PORT, ViewServer
from namo_bt.view.store import SnapshotStore


@dataclass
class LiveViewOptions:
    port: int | None = None              # serve the page on this port (None: no page)
    host: str = DEFAULT_HOST
    listen: str | None = None            # Zenoh endpoint for remote viewers (None: none)
    robot: str = "namo"


@dataclass
class LiveViews:
    """What :func:`attach_live_views` started: hooks for the executive, and how to stop it all."""

    hooks: list[Any] = field(default_factory=list)
    server: ViewServer | None = None
    store: SnapshotStore | None = None
    session: Any = None
    publisher: Any = None

    @property
    def url(self) -> str | None:
        return self.server.url if self.server is not None else None

    def close(self) -> None:
        if self.publisher is not None:
            self.publisher.close()
        if self.session is not None:
            self.session.close()
        if self.server is not None:
            self.server.stop()


def attach_live_views(options: LiveViewOptions, stream: Any = None) -> LiveViews:
    """Start what ``options`` ask for and return the hooks to run with (none when nothing is asked)."""
    views = LiveViews()
    sinks: list[Any] = []
    try:
        if options.port is not None:
            views.store = SnapshotStore(meta={"source": "this mission", "live": True, "report": None})
            views.server = ViewServer(views.store, options.host, options.port).start()
            sinks.append(views.store)
            print(f"[run] viewer: {views.url}", file=stream or sys.stderr, flush=True)
        if options.listen is not None:
            from namo_bt.bt.publish import ZenohSnapshotPublisher
            from namo_bt.transport.session import open_session

            try:
                views.session = open_session(listen=[options.listen])
            except Exception as exc:  # noqa: BLE001 - zenoh's own error type
                raise UserError(f"--view-listen {options.listen}: cannot listen there ({exc})") from None
            views.publisher = ZenohSnapshotPublisher(views.session, options.robot)
            sinks.append(views.publisher)
            print(f"[run] snapshots for `namo-bt view {options.listen}`", file=stream or sys.stderr, flush=True)
    except UserError:
        views.close()
        raise
    if sinks:
        views.hooks.append(SnapshotLogger(sinks))
    return views


def _port(text: str) -> int:
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a port number: {text!r}") from None
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"port out of range: {port}")
    return port


def add_run_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--view", nargs="?", type=_port, const=DEFAULT_PORT, metavar="PORT",
                        help=f"serve the live viewer page for this mission (default port {DEFAULT_PORT})")
    parser.add_argument("--view-listen", metavar="ENDPOINT",
                        help="publish tree snapshots on a Zenoh session listening at ENDPOINT, for "
                             "`namo-bt view ENDPOINT` on another machine")


def attach_from_args(args: argparse.Namespace) -> LiveViews:
    return attach_live_views(LiveViewOptions(port=getattr(args, "view", None), listen=getattr(args, "view_listen", None),
                                             robot=getattr(args, "robot", "namo")))
