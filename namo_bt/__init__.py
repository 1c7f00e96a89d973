"""namo-bt: a behaviour-tree task executive for navigation among movable obstacles (NAMO)."""

__version__ = "0.1.0"
