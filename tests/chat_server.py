"""A loopback HTTP server speaking the OpenAI chat-completions protocol, for the LLM provider tests.

It stands in for a remote model server (which cannot run here): POST ``/v1/chat/completions`` answers with the
next scripted :class:`Reply` (content, HTTP status, delay). Requests are recorded so tests can count calls and
inspect prompts. Bound to 127.0.0.1 on an ephemeral port; ``close()`` stops it and releases slow handlers.
"""

from __future__ import annotations

import json
import threading
import time
from dataclasses import dataclass
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any


@dataclass
class Reply:
    """One scripted answer: ``content`` becomes the assistant message (``None``: no choices at all)."""

    content: str | None = ""
    status: int = 200
    delay_s: float = 0.0
    raw_body: str | None = None   # send this body verbatim instead of a completion object


class ChatServer:
    """Threaded chat-completions server; ``replies`` are served in order, the last one repeats."""

    def __init__(self, replies: list[Reply] | None = None):
        self.replies: list[Reply] = list(replies or [Reply("{}")])
        self.requests: list[dict[str, Any]] = []
        self._released = threading.Event()
        server = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *args: Any) -> None:  # keep test output clean
                pass

            def do_POST(self) -> None:  # noqa: N802 (http.server API)
                length = int(self.headers.get("Content-Length") or 0)
                body = json.loads(self.rfile.read(length) or b"{}")
                server.requests.append({"path": self.path, "body": body,
                                        "authorization": self.headers.get("Authorization")})
                reply = server.replies[min(len(server.requests) - 1, len(server.replies) - 1)]
                if reply.delay_s:
                    server._released.wait(reply.delay_s)
                if not self.path.rstrip("/").endswith("/chat/completions"):
                    self._send(404, {"error": {"message": f"no route {self.path}"}})
                elif reply.status != 200:
                    self._send(reply.status, {"error": {"message": f"scripted status {reply.status}",
                                                        "type": "server_error"}})
                elif reply.raw_body is not None:
                    self._send_text(200, reply.raw_body)
                else:
                    self._send(200, server.completion(body.get("model", "test"), reply.content))

            def _send(self, status: int, payload: dict[str, Any]) -> None:
                self._send_text(status, json.dumps(payload))

            def _send_text(self, status: int, text: str) -> None:
                data = text.encode("utf-8")
                try:
                    self.send_response(status)
                    self.send_header("Content-Type", "application/json")
                    self.send_header("Content-Length", str(len(data)))
                    self.end_headers()
                    self.wfile.write(data)
                except (BrokenPipeError, ConnectionResetError):  # the client gave up (timeout test)
                    pass

        self._httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self._httpd.daemon_threads = True
        self._thread = threading.Thread(target=self._httpd.serve_forever, args=(0.05,), name="chat-server", daemon=True)
        self._thread.start()

    @staticmethod
    def completion(model: str, content: str | None) -> dict[str, Any]:
        choices = [] if content is None else [
            {"index": 0, "finish_reason": "stop", "message": {"role": "assistant", "content": content}}]
        return {"id": "chatcmpl-test", "object": "chat.completion", "created": int(time.time()), "model": model,
                "choices": choices, "usage": {"prompt_tokens": 1, "completion_tokens": 1, "total_tokens": 2}}

    @property
    def base_url(self) -> str:
        host, port = self._httpd.server_address[:2]
        return f"http://{host}:{port}/v1"

    def close(self) -> None:
        self._released.set()
        self._httpd.shutdown()
        self._httpd.server_close()
        self._thread.join(timeout=5)
