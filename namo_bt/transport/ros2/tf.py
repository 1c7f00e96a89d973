"""A small TF buffer: the transforms of ``/tf`` and ``/tf_static`` by child frame, composed up the tree.

Each child frame keeps its last few stamped transforms, so a camera frame can be looked up at an image's
stamp. Poses are (x, y, z, qx, qy, qz, qw); ``lookup(world, frame)`` returns the pose of ``frame`` in ``world``.
"""

from __future__ import annotations

import bisect
import threading
from collections import deque
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

Pose7 = tuple[float, float, float, float, float, float, float]
HISTORY = 64


@dataclass(frozen=True)
class Stamped:
    parent: str
    stamp: float
    pose: Pose7


def compose(a: Pose7, b: Pose7) -> Pose7:
    """a * b for poses given as translation + quaternion (x, y, z, w)."""
    ra, rb = Rotation.from_quat(a[3:]), Rotation.from_quat(b[3:])
    t = np.asarray(a[:3]) + ra.apply(b[:3])
    q = (ra * rb).as_quat()
    return (*map(float, t), *map(float, q))  # type: ignore[return-value]


def inverse(a: Pose7) -> Pose7:
    r = Rotation.from_quat(a[3:]).inv()
    t = -r.apply(a[:3])
    return (*map(float, t), *map(float, r.as_quat()))  # type: ignore[return-value]


class TfBuffer:
    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._frames: dict[str, deque[Stamped]] = {}
        self._static: dict[str, Stamped] = {}

    def add(self, parent: str, child: str, stamp: float, pose: Pose7, static: bool = False) -> None:
        item = Stamped(parent.lstrip("/"), stamp, pose)
        with self._lock:
            if static:
                self._static[child.lstrip("/")] = item
                return
            hist = self._frames.setdefault(child.lstrip("/"), deque(maxlen=HISTORY))
            if hist and stamp < hist[-1].stamp:       # keep the history sorted (late samples are rare)
                items = sorted([*hist, item], key=lambda s: s.stamp)
                hist.clear()
                hist.extend(items[-HISTORY:])
            else:
                hist.append(item)

    def _at(self, child: str, stamp: float | None) -> Stamped | None:
        if child in self._static:
            return self._static[child]
        hist = self._frames.get(child)
        if not hist:
            return None
        if stamp is None:
            return hist[-1]
        stamps = [s.stamp for s in hist]
        i = bisect.bisect_left(stamps, stamp)
        near = [j for j in (i - 1, i) if 0 <= j < len(hist)]
        return hist[min(near, key=lambda j: abs(stamps[j] - stamp))]

    def lookup(self, world: str, frame: str, stamp: float | None = None) -> Pose7 | None:
        """Pose of ``frame`` in ``world`` (newest, or nearest to ``stamp`` per link); None if not connected."""
        pose: Pose7 = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)
        cur = frame.lstrip("/")
        with self._lock:
            for _ in range(32):
                if cur == world:
                    return pose
                link = self._at(cur, stamp)
                if link is None:
                    return None
                pose = compose(link.pose, pose)
                cur = link.parent
        return None

    def stamp_of(self, frame: str) -> float | None:
        with self._lock:
            hist = self._frames.get(frame)
            return hist[-1].stamp if hist else None
