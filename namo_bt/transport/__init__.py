"""The backend protocol over Zenoh: keys (``keys``), messages and codecs (``messages``), session settings
(``session``), the typed client used by skills (``client``), backend spawning (``spawn``) and the
conformance checks (``conformance``). The protocol is documented in ``PROTOCOL.md`` next to this file."""
