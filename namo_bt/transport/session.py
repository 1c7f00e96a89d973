"""Zenoh session configuration for the backend protocol: loopback-friendly peer mode, no scouting.

Peers find each other only through explicit endpoints (``tcp/127.0.0.1:7447``); multicast and gossip
scouting are off, and the link lease is 1 s so a hung or killed peer is noticed within about a second.
"""

from __future__ import annotations

import json
import re

import zenoh

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
LEASE_MS = 1000
_ENDPOINT = re.compile(r"^(tcp|udp|quic|tls|unixsock-stream)/.+")


def check_endpoint(endpoint: str) -> str:
    """Return ``endpoint`` if it looks like a Zenoh locator (``tcp/HOST:PORT``), else raise ValueError."""
    if not isinstance(endpoint, str) or not _ENDPOINT.match(endpoint):
        raise ValueError(f"invalid endpoint {endpoint!r}: expected e.g. tcp/127.0.0.1:7447")
    return endpoint


def make_config(listen: list[str] | None = None, connect: list[str] | None = None) -> zenoh.Config:
    """A peer-mode config that listens/connects only on the given endpoints."""
    cfg = zenoh.Config()
    cfg.insert_json5("mode", '"peer"')
    cfg.insert_json5("listen/endpoints", json.dumps([check_endpoint(e) for e in (listen or [])]))
    cfg.insert_json5("connect/endpoints", json.dumps([check_endpoint(e) for e in (connect or [])]))
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("scouting/gossip/enabled", "false")
    cfg.insert_json5("transport/link/tx/lease", str(LEASE_MS))
    # Keep retrying the connect endpoint so a client may start before its backend.
    cfg.insert_json5("connect/timeout_ms", "-1")
    cfg.insert_json5("connect/exit_on_failure", "false")
    return cfg


def open_session(listen: list[str] | None = None, connect: list[str] | None = None) -> zenoh.Session:
    """Open a Zenoh session; the caller must ``close()`` it (callbacks otherwise keep the process alive)."""
    return zenoh.open(make_config(listen, connect))
