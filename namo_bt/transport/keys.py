"""Every Zenoh key expression of the backend protocol, in one place (see PROTOCOL.md).

Nothing outside ``namo_bt.transport`` spells a key: build them with these functions. All keys live under
``namo/<robot>/``; ``<robot>`` is a single key chunk (no ``/``, ``*``, ``$``, ``?`` or ``#``).
"""

from __future__ import annotations

import re

ROOT = "namo"
_ROBOT_NAME = re.compile(r"^[A-Za-z0-9_\-.]+$")


def check_robot_name(robot: str) -> str:
    """Return ``robot`` if it is a valid single key chunk, else raise ValueError."""
    if not isinstance(robot, str) or not _ROBOT_NAME.match(robot):
        raise ValueError(f"invalid robot name {robot!r}: use letters, digits, '_', '-' or '.'")
    return robot


def key(robot: str, *parts: str) -> str:
    """``namo/<robot>/<part>/...``: the generic builder behind every key below."""
    return "/".join((ROOT, check_robot_name(robot), *parts))


# --- published by the backend ---------------------------------------------------------------------
def state_key(robot: str) -> str:
    """Robot state (JSON ``RobotState``), published every control period and after every lock-step step."""
    return key(robot, "state")


def objects_key(robot: str) -> str:
    """Poses of the movable boxes (JSON ``ObjectPoses``), published with the state."""
    return key(robot, "objects")


def rejected_key(robot: str) -> str:
    """Diagnostics: one JSON ``Rejection`` per rejected command / e-stop message (reason + sender)."""
    return key(robot, "diag", "rejected")


def alive_key(robot: str, backend_id: str) -> str:
    """Liveliness token of one backend instance."""
    return key(robot, "alive", backend_id)


def alive_pattern(robot: str) -> str:
    """Key expression matching every backend's liveliness token for ``robot``."""
    return key(robot, "alive", "*")


# --- sent by clients ----------------------------------------------------------------------------------
def command_key(robot: str) -> str:
    """Commands (JSON ``Command``: track speeds + optional arm joint targets), put by the executive."""
    return key(robot, "cmd")


def estop_key(robot: str) -> str:
    """Emergency stop (JSON ``EStop``): engage latches zero velocity until released or reset."""
    return key(robot, "estop")


# --- queryables served by the backend ----------------------------------------------------------------
def info_key(robot: str) -> str:
    """Query: backend description (JSON ``BackendInfo``: protocol version, kind, mode, rates, limits)."""
    return key(robot, "info")


def camera_key(robot: str) -> str:
    """Query: render one camera image (reply: binary ``CameraImage``)."""
    return key(robot, "camera", "image")


def step_key(robot: str) -> str:
    """Query (simulator, lock-step mode): apply a command, advance N physics steps, reply the state."""
    return key(robot, "sim", "step")


def reset_key(robot: str) -> str:
    """Query (simulator): rebuild the loaded scene from its initial state with a seed."""
    return key(robot, "sim", "reset")


def load_key(robot: str) -> str:
    """Query (simulator): load a new scene (YAML text or dict); the previous scene stays on failure."""
    return key(robot, "sim", "load")


# --- other publishers sharing the robot's namespace ---------------------------------------------------
def tree_snapshot_key(robot: str) -> str:
    """Executive behaviour-tree snapshots (published by the tree executive for live viewers)."""
    return key(robot, "tree", "snapshot")


def tree_latest_key(robot: str) -> str:
    """Query (served by the tree executive): the snapshot header and the full current tree state, so a
    viewer that starts after the mission catches up before following ``tree_snapshot_key``."""
    return key(robot, "tree", "latest")
