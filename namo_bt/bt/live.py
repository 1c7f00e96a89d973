"""Live status view in the terminal: an executive hook that redraws the tree after each tick.

On a terminal it clears the screen and redraws in place; otherwise (a pipe, a log) it prints a
frame only every ``every`` ticks and when the root status changes, so logs stay readable.
"""

from __future__ import annotations

import sys
from typing import IO, Any

from namo_bt.bt.render import text_tree

SHOWN_KEYS = ("strategy", "blockers", "relocation_index", "replans", "llm_calls", "failure", "last_error")


class LiveView:
    """Call with the executive after each tick (``Executive(hooks=[LiveView()])``)."""

    def __init__(self, stream: IO[str] | None = None, every: int = 1, ascii_only: bool = False):
        self.stream = stream or sys.stdout
        self.every = max(1, every)
        self.ascii_only = ascii_only
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.last_root = ""

    def frame(self, executive: Any) -> str:
        tree = executive.tree
        statuses = {n.path: n.behaviour.status.value for n in tree.nodes}
        lines = [f"tick {executive.ticks}  root {tree.root.status.value}", text_tree(tree.nodes, statuses, self.ascii_only)]
        values = executive.blackboard_copy()
        for key in SHOWN_KEYS:
            if key in values:
                lines.append(f"  {key}: {str(values[key])[:100]}")
        return "\n".join(lines)

    def __call__(self, executive: Any) -> None:
        root = executive.tree.root.status.value
        if not self.tty and executive.ticks % self.every and root == self.last_root:
            return
        self.last_root = root
        text = self.frame(executive)
        if self.tty:
            self.stream.write("\x1b[H\x1b[2J" + text + "\n")
        else:
            self.stream.write(text + "\n\n")
        self.stream.flush()
