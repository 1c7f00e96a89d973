"""Hook the viewer (and remote viewers on Zenoh) into a mission that is about to run.

``namo-bt run`` calls :func:`add_run_arguments` on its parser and :func:`attach_from_args` before the
mission starts; the returned :class:`LiveViews` carries the executive hooks to add and is closed after
the run. Both options publish the tree snapshots (rate-limited and merged, see
:class:`~namo_bt.bt.publish.ZenohSnapshotPublisher`) on a Zenoh session that listens on an endpoint:

* ``--view-listen ENDPOINT``: for ``namo-bt view ENDPOINT`` on another machine;
* ``--view [PORT]``: on a free loopback endpoint, followed by a ``namo-bt view`` child process that
  serves the page. The HTTP work (and its Python GIL) stays in that process: the executive's cost is
  one snapshot diff per tick and one Zenoh put per 50 ms, however many tabs are open.
"""

from __future__ import annotations

import argparse
import socket
import subprocess
import sys
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from namo_bt.bt.snapshot import SnapshotLogger
from namo_bt.errors import UserError
from namo_bt.view.server import DEFAULT_HOST, DEFAULT_PORT


@dataclass
class LiveViewOptions:
    port: int | None = None              # serve the page on this port (None: no page)
    host: str = DEFAULT_HOST
    listen: str | None = None            # Zenoh endpoint for remote viewers (None: none)
    robot: str = "namo"
    groot2: int | None = None            # Groot2 monitoring on this port and the next (None: off)
    mcap: str | None = None              # write the mission as MCAP here (None: off)
    foxglove: int | None = None          # live Foxglove WebSocket server on this port (None: off)


@dataclass
class LiveViews:
    """What :func:`attach_live_views` started: hooks for the executive, and how to stop it all."""

    hooks: list[Any] = field(default_factory=list)
    url: str | None = None                # the page, with --view
    endpoint: str | None = None           # where the snapshots are published
    session: Any = None
    publisher: Any = None
    child: subprocess.Popen | None = None  # the `namo-bt view` process serving the page
    groot2: Any = None                     # the Groot2Server
    mcap: Any = None                       # the FoxgloveStream (MCAP file and/or live Foxglove server)

    def close(self) -> None:
        if self.groot2 is not None:
            self.groot2.close()
        if self.mcap is not None:
            self.mcap.close()
        if self.publisher is not None:
            self.publisher.close()
        if self.child is not None:
            self.child.terminate()
            try:
                self.child.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.child.kill()
                self.child.wait()
        if self.session is not None:
            self.session.close()


def attach_live_views(options: LiveViewOptions, stream: Any = None) -> LiveViews:
    """Start what ``options`` ask for and return the hooks to run with (none when nothing is asked)."""
    views = LiveViews()
    try:
        _attach(views, options, stream or sys.stderr)
    except UserError:
        views.close()
        raise
    return views


def _attach(views: LiveViews, options: LiveViewOptions, out: Any) -> None:
    sinks: list[Any] = []
    if options.groot2 is not None:
        from namo_bt.groot2.server import Groot2Server

        views.groot2 = Groot2Server(options.groot2)
        views.hooks.append(views.groot2)
        print(f"[run] Groot2 monitor: connect Groot2 to this machine, port {options.groot2}", file=out, flush=True)
    if options.mcap is not None or options.foxglove is not None:
        from namo_bt.view.mcap_log import FoxgloveLiveOutput, FoxgloveStream, McapOutput

        views.mcap = FoxgloveStream([])
        if options.mcap is not None:
            views.mcap.outputs.append(McapOutput(options.mcap))
        if options.foxglove is not None:
            live = FoxgloveLiveOutput(options.foxglove)
            views.mcap.outputs.append(live)
            print(f"[run] Foxglove: open ws://127.0.0.1:{live.port} in Foxglove/Lichtblick", file=out, flush=True)
        sinks.append(views.mcap)
    if options.port is not None or options.listen is not None:
        views.endpoint = options.listen or f"tcp/127.0.0.1:{_free_port()}"
        _publish(views, views.endpoint, options.robot)
        sinks.append(views.publisher)
        if options.listen is not None:
            print(f"[run] snapshots for `namo-bt view {options.listen}`", file=out, flush=True)
        if options.port is not None:
            views.url = _start_viewer(views, options)
            print(f"[run] viewer: {views.url}", file=out, flush=True)
            _open_in_browser(views.url)
    if sinks:
        views.hooks.append(SnapshotLogger(sinks))


def _open_in_browser(url: str) -> None:
    """Open the page in the desktop's browser, only on an interactive desktop session (never a text-mode
    browser in the terminal, never in CI)."""
    import os
    import webbrowser

    desktop = sys.platform in ("darwin", "win32") or bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    if desktop and sys.stdout.isatty():
        try:
            webbrowser.open(url, new=2)
        except webbrowser.Error:
            pass


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _publish(views: LiveViews, endpoint: str, robot: str) -> None:
    from namo_bt.bt.publish import ZenohSnapshotPublisher
    from namo_bt.transport.session import open_session

    try:
        views.session = open_session(listen=[endpoint])
    except Exception as exc:  # noqa: BLE001 - zenoh's own error type
        raise UserError(f"cannot publish tree snapshots on {endpoint} ({exc})") from None
    views.publisher = ZenohSnapshotPublisher(views.session, robot)


def _start_viewer(views: LiveViews, options: LiveViewOptions, timeout_s: float = 30.0) -> str:
    """Start `namo-bt view ENDPOINT` as a child and return the address it serves."""
    assert views.endpoint is not None
    cmd = [sys.executable, "-m", "namo_bt.cli.main", "view", views.endpoint, "--port", str(options.port),
           "--host", options.host, "--robot", options.robot, "--timeout", str(int(timeout_s))]
    views.child = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    first: list[str] = []
    reader = threading.Thread(target=lambda: first.append(views.child.stdout.readline()), daemon=True)  # type: ignore[union-attr]
    reader.start()
    reader.join(timeout_s)
    line = first[0] if first else ""
    if " at http" not in line:
        views.child.kill()
        _, err = views.child.communicate()
        why = (err.strip().splitlines() or ["no answer"])[-1].replace("namo-bt view: error: ", "")
        raise UserError(f"--view: the viewer did not start: {why}")
    threading.Thread(target=views.child.stdout.read, daemon=True).start()  # type: ignore[union-attr]
    threading.Thread(target=views.child.stderr.read, daemon=True).start()  # type: ignore[union-attr]
    return line.rsplit(" at ", 1)[1].split()[0]


def write_groot2_log(report: Any, stream: Any = None) -> Path | None:
    """After a run: ``tree.btlog`` (Groot2's replay format) next to the run's ``tree.jsonl``.
    A problem is a warning line, never a failed run."""
    from namo_bt.groot2.btlog import write_btlog

    log = (getattr(report, "files", None) or {}).get("tree_log")
    if not log or not Path(log).is_file():
        return None
    out = Path(log).with_suffix(".btlog")
    try:
        write_btlog(log, out)
    except UserError as exc:
        print(f"[run] warning: no Groot2 log: {exc}", file=stream or sys.stderr, flush=True)
        return None
    return out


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
    parser.add_argument("--groot2", nargs="?", type=_port, const=1667, metavar="PORT",
                        help="serve the Groot2 monitoring protocol (BehaviorTree.CPP 4.x) on PORT and PORT+1 "
                             "(default 1667)")
    parser.add_argument("--mcap", metavar="FILE",
                        help="also write the mission as MCAP for Foxglove/Lichtblick (scene, poses, tree, log)")
    parser.add_argument("--foxglove", nargs="?", type=_port, const=8766, metavar="PORT",
                        help="serve the mission live to Foxglove/Lichtblick on a WebSocket server (default 8766)")
    parser.add_argument("--view-listen", metavar="ENDPOINT",
                        help="publish tree snapshots on a Zenoh session listening at ENDPOINT, for "
                             "`namo-bt view ENDPOINT` on another machine")


def attach_from_args(args: argparse.Namespace) -> LiveViews:
    return attach_live_views(LiveViewOptions(port=getattr(args, "view", None), listen=getattr(args, "view_listen", None),
                                             robot=getattr(args, "robot", "namo"),
                                             groot2=getattr(args, "groot2", None), mcap=getattr(args, "mcap", None),
                                             foxglove=getattr(args, "foxglove", None)))
