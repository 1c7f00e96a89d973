"""The viewer's read-only HTTP server: the page, its static files and the log API, standard library only.

Routes (GET only; anything else is 405, the server never commands the robot):

* ``/`` and ``/static/<file>``: the page (plain HTML/JS/CSS shipped in the package's ``static/``);
* ``/api/meta``: what is on view (source, live or recorded, the run report's summary);
* ``/api/log?gen=G&since=N&events=E&wait=S``: records from index N (a long poll of at most ``S`` ≤ 2 s
  when there is nothing new; see :meth:`SnapshotStore.read`), with the timeline events from E.

Each request is handled in its own thread, serialises its answer outside the store's lock and never
touches the producer, so slow or many browser tabs cannot slow the mission.
"""

from __future__ import annotations

import json
import threading
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from typing import Any
from urllib.parse import parse_qs, urlparse

from namo_bt.errors import UserError
from namo_bt.view.store import SnapshotStore

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765
MAX_WAIT_S = 2.0
STATIC_TYPES = {".html": "text/html; charset=utf-8", ".js": "text/javascript; charset=utf-8",
                ".css": "text/css; charset=utf-8"}


def static_file(name: str) -> bytes | None:
    """A file of the package's ``static/`` folder (None for any other name: no path tricks)."""
    if "/" in name or "\\" in name or name.startswith(".") or not any(name.endswith(e) for e in STATIC_TYPES):
        return None
    try:
        return resources.files("namo_bt.view").joinpath("static", name).read_bytes()
    except (FileNotFoundError, IsADirectoryError):
        return None


def _int(query: dict[str, list[str]], name: str, default: int = 0) -> int:
    try:
        return int(query.get(name, [default])[0])
    except ValueError:
        return default


class ViewHandler(BaseHTTPRequestHandler):
    server: ViewHTTPServer
    server_version = "namo-bt-view"

    def log_message(self, format: str, *args: Any) -> None:  # noqa: A002 - the base class's name
        pass                                                 # quiet: the terminal shows the mission

    def _send(self, code: int, body: bytes, ctype: str = "application/json") -> None:
        self.send_response(code)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.end_headers()
        self.wfile.write(body)

    def do_GET(self) -> None:  # noqa: N802 - http.server's naming
        url = urlparse(self.path)
        try:
            if url.path in ("/", "/index.html"):
                self._send(200, static_file("index.html") or b"", STATIC_TYPES[".html"])
            elif url.path.startswith("/static/"):
                name = url.path[len("/static/"):]
                body = static_file(name)
                if body is None:
                    self._send(404, b'{"error": "no such file"}')
                else:
                    self._send(200, body, STATIC_TYPES["." + name.rsplit(".", 1)[-1]])
            elif url.path == "/api/meta":
                self._send(200, json.dumps(self.server.store.meta).encode())
            elif url.path == "/api/log":
                self._send(200, self._log(parse_qs(url.query)))
            else:
                self._send(404, b'{"error": "not found"}')
        except (BrokenPipeError, ConnectionResetError):
            pass                                             # the tab went away mid-answer

    def _log(self, query: dict[str, list[str]]) -> bytes:
        try:
            wait = min(MAX_WAIT_S, max(0.0, float(query.get("wait", ["0"])[0])))
        except ValueError:
            wait = 0.0
        result = self.server.store.read(_int(query, "gen"), _int(query, "since"), wait_s=wait,
                                        events_since=_int(query, "events"))
        return json.dumps(result.to_json(), separators=(",", ":")).encode()

    def _refuse(self) -> None:
        self._send(HTTPStatus.METHOD_NOT_ALLOWED, b'{"error": "read-only viewer"}')

    do_POST = do_PUT = do_DELETE = do_PATCH = _refuse


class ViewHTTPServer(ThreadingHTTPServer):
    daemon_threads = True

    def __init__(self, store: SnapshotStore, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT):
        self.store = store
        try:
            super().__init__((host, port), ViewHandler)
        except OSError as exc:
            raise UserError(f"cannot serve the viewer on {host}:{port}: {exc.strerror or exc}") from None

    @property
    def url(self) -> str:
        host, port = self.server_address[:2]
        return f"http://{host}:{port}/"


class ViewServer:
    """A :class:`ViewHTTPServer` serving in a daemon thread (``start``/``stop``)."""

    def __init__(self, store: SnapshotStore, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT):
        self.httpd = ViewHTTPServer(store, host, port)
        self.thread = threading.Thread(target=self.httpd.serve_forever, name="namo-bt-view", daemon=True)

    @property
    def url(self) -> str:
        return self.httpd.url

    def start(self) -> ViewServer:
        self.thread.start()
        return self

    def stop(self) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()
