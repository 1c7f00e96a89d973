"""Small scenes used by the backend tests, the benchmark and the conformance suite (as scene-file dicts)."""

from __future__ import annotations

from typing import Any


def open_floor() -> dict[str, Any]:
    """An empty 10 x 6 m room: robot at (2, 3) facing +x."""
    return {
        "name": "backend-open-floor",
        "bounds": [0.0, 0.0, 10.0, 6.0],
        "robot": {"footprint": [0.9, 0.6], "start": [2.0, 3.0, 0], "goal": [8.0, 3.0, 0]},
        "fixed": [],
        "movable": [],
    }


def push_test() -> dict[str, Any]:
    """A 20 kg box 1 m ahead of the robot (along +x) and a 500 kg box behind it (along -x)."""
    return {
        "name": "backend-push-test",
        "bounds": [0.0, 0.0, 12.0, 6.0],
        "robot": {"footprint": [0.9, 0.6], "start": [4.0, 3.0, 0], "goal": [10.0, 3.0, 0]},
        "fixed": [{"id": "pillar", "center": [11.0, 0.5], "size": [0.4, 0.4], "yaw": 0}],
        "movable": [
            {"id": "light", "center": [5.5, 3.0], "size": [0.6, 0.6, 0.5], "yaw": 0, "mass": 20.0, "friction": 0.5},
            {"id": "heavy", "center": [2.6, 3.0], "size": [0.8, 0.8, 0.6], "yaw": 0, "mass": 500.0, "friction": 0.5},
        ],
    }


def four_box_cluster() -> dict[str, Any]:
    """Robot touching two of four 10 kg boxes that touch each other (benchmark: pushing in contact)."""
    boxes = []
    for i, (dx, dy) in enumerate(((0.0, -0.26), (0.0, 0.26), (0.52, -0.26), (0.52, 0.26))):
        boxes.append({"id": f"b{i + 1}", "center": [2.76 + dx, 3.0 + dy], "size": [0.5, 0.5, 0.4], "yaw": 0,
                      "mass": 10.0, "friction": 0.5})
    return {
        "name": "backend-four-boxes",
        "bounds": [0.0, 0.0, 14.0, 6.0],
        "robot": {"footprint": [0.9, 0.6], "start": [2.0, 3.0, 0], "goal": [12.0, 3.0, 0]},
        "fixed": [{"id": "wall_block", "polygon": [[12.5, 0.5], [13.5, 0.5], [13.0, 1.5]]}],
        "movable": boxes,
        "floor": [{"id": "slippery", "center": [7.0, 3.0], "size": [2.0, 2.0], "yaw": 0, "friction": 0.3}],
    }
