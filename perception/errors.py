"""Exception raised for inputs perception cannot work with (bad image, bad intrinsics, bad transform)."""

from __future__ import annotations


class PerceptionError(ValueError):
    """Unusable perception input; the message says which input and why (one line)."""
