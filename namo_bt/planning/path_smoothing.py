"""Shortening a lattice path into straight drives joined by in-place turns (string pulling).

A lattice search returns a path of short lattice motions. :func:`tighten` shortcuts it: from each vertex it
links straight (rotate, drive, rotate) to the farthest vertex it can reach, tried in halving steps. Two
rules make the result depend on the path's *shape*, not on which of many near-equal lattice paths the
search happened to finish with:

- **It never gives up.** Where no link leaves a vertex (a robot reversing through a tight spot cannot turn
  to face the next vertex), it turns back to the heading the lattice path had there and follows the
  lattice motion to the next vertex, which is known free. A link only lands where that turn back is free,
  so this way out always exists. (Before, one such vertex discarded the whole shortcut, and the route kept
  every lattice corner: rotated-7000's route came out 10.79 m or 9.43 m depending on 0.5 mm of noise.)
- **It repeats to a fixed point.** A greedy shortcut keeps corners where the lattice path had vertices. Its
  result, taken every 0.1 m (its straight samples), is shortcut again until it shortens by less than
  :data:`TIGHTEN_TOL`. Two lattice paths of one homotopy class then pull to nearly the same path.

The linking and collision checks are the caller's (:class:`Linker`); this module only decides which
links to take.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from namo_bt.planning.cancel import CancelChecker, check_cancel

Pose3 = tuple[float, float, float]
#: Rounds of shortcutting at most (the first on the lattice vertices, the others on the previous result).
TIGHTEN_ROUNDS = 3
#: A round that shortens the path by less than this (m) ends the tightening.
TIGHTEN_TOL = 1e-3
#: Link targets tried from one vertex before bisecting (see :func:`candidates`).
SCAN_STEPS = 16
#: Raw samples match a vertex within this (m, rad): lattice positions are sums of floats.
MATCH_TOL = 1e-6


@dataclass(frozen=True)
class Linker:
    """The motions the smoother may use, all collision-checked by the caller.

    ``link(cur, target, final)``: samples of a rotate-drive(-rotate) motion from ``cur`` to ``target``'s
    position (``final``: ending at its heading as well), or None when blocked. ``turn(cur, yaw)``: samples of
    an in-place turn to ``yaw`` (either way round), or None when blocked.
    """

    link: Callable[[Pose3, Pose3, bool], np.ndarray | None]
    turn: Callable[[Pose3, float], np.ndarray | None]
    cancel: CancelChecker | None = None


def tighten(raw: np.ndarray, verts: list[Pose3], linker: Linker) -> np.ndarray:
    """The shortest of the raw path and its repeated shortcuts (see module docstring); ``verts``: the
    lattice vertices along ``raw`` (their poses appear in ``raw`` in order)."""
    best = raw
    vertices = verts
    for _ in range(TIGHTEN_ROUNDS):
        out = shortcut(best, vertices, linker)
        if out is None or path_length(out) > path_length(best) - TIGHTEN_TOL:
            if out is not None and path_length(out) <= path_length(best) + 1e-9:
                best = out
            break
        best = out
        vertices = [tuple(p) for p in distinct_positions(best)]
    return best


def shortcut(raw: np.ndarray, verts: list[Pose3], linker: Linker) -> np.ndarray | None:
    """One greedy any-angle shortcut of ``verts`` (see module docstring); None only when a vertex cannot
    be found in ``raw`` and no link leaves it."""
    verts = [tuple(v) for v in distinct_positions(verts)]
    n = len(verts)
    index = raw_indices(raw, verts)
    cur = verts[0]
    out = [np.array([cur])]
    i = 0
    while i < n - 1:      # bounded work (O(n log n) links): no deadline, so the result is reproducible
        check_cancel(linker.cancel, "path shortcutting")
        step = _farthest_link(cur, verts, i, linker)
        if step is None:
            step = _lattice_step(cur, verts, i, raw, index, linker)
            if step is None:
                return None
        j, samples = step
        if len(samples):
            out.append(samples)
            cur = tuple(samples[-1])
        i = j
    return np.concatenate(out)


def _farthest_link(cur: Pose3, verts: list[Pose3], i: int, linker: Linker) -> tuple[int, np.ndarray] | None:
    """The link from ``cur`` (at vertex ``i``) to the farthest vertex found: the first of :func:`candidates`
    that can be reached, then bisection towards the nearest farther one that cannot."""
    n = len(verts)
    found = None
    failed_after = n
    for j in candidates(i, n):
        seg = _landing(cur, verts, j, linker)
        if seg is not None:
            found = (j, seg)
            break
        failed_after = j
    if found is None:
        return None
    j, seg = found
    while failed_after - j > 1:     # bisect towards the nearest farther vertex that failed
        k = (j + failed_after) // 2
        seg2 = _landing(cur, verts, k, linker)
        if seg2 is None:
            failed_after = k
        else:
            j, seg = k, seg2
    return j, seg


def _landing(cur: Pose3, verts: list[Pose3], j: int, linker: Linker) -> np.ndarray | None:
    """A link to vertex ``j`` that ends where the robot can still turn to the lattice path's heading there
    (the last vertex: the exact goal pose)."""
    final = j == len(verts) - 1
    seg = linker.link(cur, verts[j], final)
    if seg is None or final:
        return seg
    end = tuple(seg[-1]) if len(seg) else cur
    return seg if linker.turn(end, verts[j][2]) is not None else None


def _lattice_step(cur: Pose3, verts: list[Pose3], i: int, raw: np.ndarray, index: list[int] | None,
                  linker: Linker) -> tuple[int, np.ndarray] | None:
    """Turn back to vertex ``i``'s heading and follow the raw motion to vertex ``i + 1``."""
    if index is None:
        return None
    turn = linker.turn(cur, verts[i][2])
    if turn is None:
        return None
    return i + 1, np.concatenate([turn, raw[index[i] + 1: index[i + 1] + 1]])


def raw_indices(raw: np.ndarray, verts: list[Pose3]) -> list[int] | None:
    """Where each vertex lies in ``raw`` (the first matching sample after the previous vertex's), or None."""
    out = []
    k = 0
    for v in verts:
        hit = _first_match(raw, k, np.asarray(v, dtype=float), 64)
        if hit is None:
            hit = _first_match(raw, k, np.asarray(v, dtype=float), len(raw))
            if hit is None:
                return None
        k = hit
        out.append(k)
    return out


def _first_match(raw: np.ndarray, k: int, v: np.ndarray, window: int) -> int | None:
    d = np.abs(raw[k:k + window] - v)
    d[:, 2] = np.abs((d[:, 2] + math.pi) % (2.0 * math.pi) - math.pi)
    hit = np.flatnonzero(np.all(d < MATCH_TOL, axis=1))
    return k + int(hit[0]) if len(hit) else None


def distinct_positions(verts) -> list:
    """Drop repeated positions (in-place rotations; links rotate in place anyway); keep first and last."""
    out = [verts[0]]
    for k in range(1, len(verts) - 1):
        v = verts[k]
        if abs(v[0] - out[-1][0]) > 1e-9 or abs(v[1] - out[-1][1]) > 1e-9:
            out.append(v)
    if len(verts) > 1:
        out.append(verts[-1])
    return out


def candidates(i: int, n: int) -> list[int]:
    """Link targets from vertex ``i`` of ``n``, farthest first: the last and at most SCAN_STEPS - 1 more at
    even steps back towards ``i``, down to the next vertex. (Halving steps, tried before, stop at the first
    vertex hidden behind a corner and never see the visible ones beyond it.)"""
    last = n - 1
    step = max(1, math.ceil((last - i) / SCAN_STEPS))
    out = list(range(last, i, -step))
    if out[-1] != i + 1:
        out.append(i + 1)
    return out


def path_length(poses: np.ndarray) -> float:
    """Length of the positions' polyline (m)."""
    if len(poses) < 2:
        return 0.0
    return float(np.sum(np.hypot(np.diff(poses[:, 0]), np.diff(poses[:, 1]))))
