"""Where the AprilTag of each box face sits, shared by the simulator (which draws it) and perception.

The simulator (``sim/tags.py``) puts one square plate per tagged face; perception inverts the same
geometry to go from a tag pose to a box pose. Both read it from here so they cannot disagree.

Frames
------
* *Box frame*: origin at the box's geometric centre (PyBullet's base frame for a ``GEOM_BOX``), x along
  the length, y along the width, z up. Faces: ``front`` +x, ``back`` -x, ``left`` +y, ``right`` -y.
* *Tag frame* (the pupil-apriltags / AprilTag 3 convention): origin at the tag centre, x to the viewer's
  right, y down, z into the tag (here: into the box), for a viewer standing outside the face.

The plate is a white square of edge ``plate_edge`` centred on the face; the tag36h11 black square inside
it has edge ``tag_size`` = ``plate_edge * TAG_FRACTION`` (the detector's ``tag_size``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

FACES = ("front", "back", "left", "right")

#: Pixels of the black tag square in the texture and of the whole texture (white margin around it).
TAG_PIXELS = 200
TEXTURE_PIXELS = 256
#: Black-square edge / plate edge.
TAG_FRACTION = TAG_PIXELS / TEXTURE_PIXELS
#: Default plate edge as a fraction of the smaller face dimension.
DEFAULT_PLATE_FRACTION = 0.9
#: The plate floats this far outside the face so it never z-fights with the box surface (m).
PLATE_STANDOFF = 0.002

_UP = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class TagPlacement:
    """One tag on one face of a box: its id, size and rigid pose in the box frame."""

    box_id: str
    face: str
    tag_id: int
    tag_size: float          # black-square edge (m), as pupil-apriltags wants it
    plate_edge: float        # white plate edge (m)
    T_box_tag: np.ndarray    # 4x4, tag frame in the box frame

    def corners_in_box(self) -> np.ndarray:
        """The black square's 4 corners (4x3) in the box frame, in tag-frame order
        (-,-), (+,-), (+,+), (-,+) i.e. top-left, top-right, bottom-right, bottom-left seen from outside."""
        h = self.tag_size / 2.0
        local = np.array([[-h, -h, 0.0, 1.0], [h, -h, 0.0, 1.0], [h, h, 0.0, 1.0], [-h, h, 0.0, 1.0]])
        return (self.T_box_tag @ local.T).T[:, :3]


def face_normal(face: str) -> np.ndarray:
    """Outward unit normal of ``face`` in the box frame."""
    normals = {"front": (1.0, 0.0, 0.0), "back": (-1.0, 0.0, 0.0), "left": (0.0, 1.0, 0.0), "right": (0.0, -1.0, 0.0)}
    if face not in normals:
        raise ValueError(f"unknown face {face!r} (expected one of {FACES})")
    return np.array(normals[face])


def face_dimensions(box_size: tuple[float, float, float], face: str) -> tuple[float, float]:
    """(horizontal extent, height) of ``face`` for a box of size (length, width, height)."""
    length, width, height = box_size
    return (width, height) if face in ("front", "back") else (length, height)


def plate_edge_for(box_size: tuple[float, float, float], face: str,
                   plate_fraction: float = DEFAULT_PLATE_FRACTION) -> float:
    """Edge of the square tag plate drawn on ``face``: a fraction of the face's smaller dimension."""
    if not 0.0 < plate_fraction <= 1.0:
        raise ValueError(f"plate_fraction must be in (0, 1], got {plate_fraction}")
    return plate_fraction * min(face_dimensions(box_size, face))


def tag_pose_in_box(box_size: tuple[float, float, float], face: str,
                    standoff: float = PLATE_STANDOFF) -> np.ndarray:
    """4x4 pose of the tag frame (x right, y down, z into the box) centred on ``face``."""
    n = face_normal(face)
    half_depth = box_size[0] / 2.0 if face in ("front", "back") else box_size[1] / 2.0
    x_axis = np.cross(_UP, n)          # viewer's right, for a viewer outside looking along -n
    y_axis = -_UP
    z_axis = -n
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2] = x_axis, y_axis, z_axis
    T[:3, 3] = n * (half_depth + standoff)
    return T


def tag_placements(box_id: str, box_size: tuple[float, float, float], tags: Mapping[str, int],
                   plate_fraction: float = DEFAULT_PLATE_FRACTION) -> list[TagPlacement]:
    """All tag placements of one box, in the order of ``FACES``."""
    if len(box_size) != 3 or min(box_size) <= 0.0:
        raise ValueError(f"box {box_id!r}: size must be three positive numbers, got {box_size!r}")
    out: list[TagPlacement] = []
    for face in FACES:
        if face not in tags:
            continue
        edge = plate_edge_for(box_size, face, plate_fraction)
        out.append(TagPlacement(box_id=box_id, face=face, tag_id=int(tags[face]), tag_size=edge * TAG_FRACTION,
                                plate_edge=edge, T_box_tag=tag_pose_in_box(box_size, face)))
    unknown = set(tags) - set(FACES)
    if unknown:
        raise ValueError(f"box {box_id!r}: unknown tag face(s) {sorted(unknown)} (expected {FACES})")
    return out
