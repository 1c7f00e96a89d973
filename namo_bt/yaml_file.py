"""Reading a user's YAML file (configuration, substitution rules, robot file) with one-line errors.

Each caller raises its own layer's error type (a :class:`~namo_bt.errors.UserError` subclass, so the CLI
exits 2), but the messages read the same everywhere: the file, what it was meant to be, and why it could not
be read, with the YAML parser's first line (which names the line and column).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml


def read_yaml_file(path: str | Path, error: type[Exception], what: str) -> Any:
    """The document in ``path`` (None for an empty file); ``error`` (``"<path>: ..."``) when the file cannot be
    read or is not YAML. ``what`` names the file's role in the message, e.g. ``"configuration file"``."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        why = getattr(exc, "strerror", None) or str(exc)
        raise error(f"{p}: cannot read the {what} ({why})") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise error(f"{p}: not valid YAML ({str(exc).splitlines()[0]}; {_where(exc)})") from None


def _where(exc: yaml.YAMLError) -> str:
    mark = getattr(exc, "problem_mark", None)
    return f"line {mark.line + 1}, column {mark.column + 1}" if mark is not None else "position unknown"
