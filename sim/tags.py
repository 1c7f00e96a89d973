"""AprilTag plates on PyBullet boxes, and rendering of the robot's camera.

Each tagged face gets a visual-only, massless quad (``GEOM_MESH``) textured with a tag36h11 image from
OpenCV. A textured ``GEOM_BOX`` scrambles the texture, hence the quad; a wrong UV mapping mirrors the tag and
makes it undetectable (see ``_plate_visual``). Plate geometry comes from ``namo_bt.perception.tag_layout``
so perception inverts exactly what is drawn here.

The plates are separate static bodies without collision shapes, so they never touch the physics; they are
moved onto their box by :func:`sync_tag_plates`, which :func:`render_camera` calls before every render.
A backend that renders by itself (or shows a GUI) must call ``sync_tag_plates`` before it draws, and
``forget_tag_plates`` after ``resetSimulation`` or ``disconnect`` (PyBullet reuses body ids).
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pybullet as p
from namo_bt.perception.camera import validate_pose_matrix
from namo_bt.perception.tag_layout import (
    DEFAULT_PLATE_FRACTION,
    TAG_PIXELS,
    TEXTURE_PIXELS,
    tag_placements,
)

from namo_bt.robot_model import CAMERA, CameraMount

TAG_FAMILY = "tag36h11"
TAG36H11_COUNT = 587


@dataclass(frozen=True)
class _Plate:
    body_id: int
    pos_in_box: tuple[float, float, float]
    quat_in_box: tuple[float, float, float, float]


# client id -> box body id -> plates on that box
_PLATES: dict[int, dict[int, list[_Plate]]] = {}
# (client id, tag id) -> PyBullet texture id
_TEXTURES: dict[tuple[int, int], int] = {}


def tag_image(tag_id: int) -> np.ndarray:
    """Grey TEXTURE_PIXELS^2 image of the upright tag (as the official AprilTag images and the detector's
    corner order have it): the tag36h11 black square (TAG_PIXELS wide) on a white margin.

    OpenCV's ``generateImageMarker`` draws DICT_APRILTAG_36h11 rotated by 180 degrees relative to the
    official images (checked against AprilRobotics' tag36_11_00000 in the tests), so it is rotated back.
    """
    if not 0 <= int(tag_id) < TAG36H11_COUNT:
        raise ValueError(f"tag36h11 ids are 0..{TAG36H11_COUNT - 1}, got {tag_id}")
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)
    marker = cv2.rotate(cv2.aruco.generateImageMarker(dictionary, int(tag_id), TAG_PIXELS, borderBits=1),
                        cv2.ROTATE_180)
    margin = (TEXTURE_PIXELS - TAG_PIXELS) // 2
    return cv2.copyMakeBorder(marker, margin, margin, margin, margin, cv2.BORDER_CONSTANT, value=255)


def tag_texture_path(tag_id: int) -> Path:
    """PNG of ``tag_image(tag_id)`` in a per-user cache directory (written once)."""
    folder = Path(tempfile.gettempdir()) / f"namo_bt_tags_{os.getuid()}"
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{TAG_FAMILY}_{int(tag_id):03d}_upright.png"
    if not path.exists():
        tmp = path.with_suffix(f".{os.getpid()}.png")
        cv2.imwrite(str(tmp), cv2.cvtColor(tag_image(tag_id), cv2.COLOR_GRAY2RGB))
        os.replace(tmp, path)
    return path


def _texture(client: int, tag_id: int) -> int:
    key = (client, int(tag_id))
    if key not in _TEXTURES:
        _TEXTURES[key] = p.loadTexture(str(tag_texture_path(tag_id)), physicsClientId=client)
    return _TEXTURES[key]


def _plate_visual(client: int, edge: float) -> int:
    """A square quad in the tag frame (x right, y down, z into the box), facing -z.

    UVs follow OpenGL: (0, 0) is the image's bottom-left. (The note "v=0 is the top row" holds only for
    OpenCV's upside-down marker image.) Verified by rendering: the detected tag frame matches the placed
    one to 0.1 degree; a mirrored mapping is never detected.
    """
    h = edge / 2.0
    vertices = [[-h, -h, 0.0], [h, -h, 0.0], [h, h, 0.0], [-h, h, 0.0]]   # TL, TR, BR, BL seen from outside
    uvs = [[0.0, 1.0], [1.0, 1.0], [1.0, 0.0], [0.0, 0.0]]
    normals = [[0.0, 0.0, -1.0]] * 4
    indices = [0, 2, 1, 0, 3, 2]   # counter-clockwise seen from outside (from -z)
    return p.createVisualShape(p.GEOM_MESH, vertices=vertices, indices=indices, uvs=uvs, normals=normals,
                               physicsClientId=client)


def _matrix_to_pos_quat(T: np.ndarray) -> tuple[tuple[float, float, float], tuple[float, float, float, float]]:
    R = T[:3, :3]
    # rotation matrix -> quaternion (x, y, z, w), robust branch on the largest diagonal term
    tr = np.trace(R)
    if tr > 0.0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = ((R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, 0.25 * s)
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
        q3 = [0.0, 0.0, 0.0]
        q3[i] = 0.25 * s
        q3[j] = (R[j, i] + R[i, j]) / s
        q3[k] = (R[k, i] + R[i, k]) / s
        q = (q3[0], q3[1], q3[2], (R[k, j] - R[j, k]) / s)
    n = float(np.linalg.norm(q))
    return tuple(float(v) for v in T[:3, 3]), tuple(float(v) / n for v in q)  # type: ignore[return-value]


def attach_tag_plates(physics_client_id: int, body_id: int, box_size: tuple[float, float, float],
                      tags: Mapping[str, int], *, plate_fraction: float = DEFAULT_PLATE_FRACTION,
                      box_id: str = "") -> list[int]:
    """Put a tag36h11 plate on each face of ``body_id`` named in ``tags`` (face -> id); returns plate body ids.

    ``box_size`` is (length x, width y, height z); the body's base frame must be the box centre (as for a
    ``GEOM_BOX`` multibody). Faces: front +x, back -x, left +y, right -y; each tag reads upright from outside.
    """
    client = int(physics_client_id)
    placements = tag_placements(box_id or str(body_id), tuple(float(v) for v in box_size), tags, plate_fraction)
    plates: list[_Plate] = []
    for placement in placements:
        visual = _plate_visual(client, placement.plate_edge)
        plate_body = p.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=-1, baseVisualShapeIndex=visual,
                                       physicsClientId=client)
        p.changeVisualShape(plate_body, -1, textureUniqueId=_texture(client, placement.tag_id),
                            rgbaColor=[1, 1, 1, 1], physicsClientId=client)
        pos, quat = _matrix_to_pos_quat(placement.T_box_tag)
        plates.append(_Plate(plate_body, pos, quat))
    _PLATES.setdefault(client, {}).setdefault(int(body_id), []).extend(plates)
    sync_tag_plates(client)
    return [pl.body_id for pl in plates]


def sync_tag_plates(physics_client_id: int) -> None:
    """Move every plate of this client onto its box's current pose (cheap; call before rendering)."""
    client = int(physics_client_id)
    for box_body, plates in _PLATES.get(client, {}).items():
        box_pos, box_quat = p.getBasePositionAndOrientation(box_body, physicsClientId=client)
        for plate in plates:
            pos, quat = p.multiplyTransforms(box_pos, box_quat, plate.pos_in_box, plate.quat_in_box)
            p.resetBasePositionAndOrientation(plate.body_id, pos, quat, physicsClientId=client)


def forget_tag_plates(physics_client_id: int) -> None:
    """Drop the plate and texture bookkeeping of a client (after ``resetSimulation`` or ``disconnect``)."""
    client = int(physics_client_id)
    _PLATES.pop(client, None)
    for key in [k for k in _TEXTURES if k[0] == client]:
        del _TEXTURES[key]


def render_camera(physics_client_id: int, camera_pose_world: np.ndarray, camera: CameraMount = CAMERA,
                  *, width: int | None = None, height: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Render (rgb HxWx3 uint8, depth HxW float32 metres along the optical axis) from ``camera_pose_world``.

    ``camera_pose_world`` is T_wc of the OpenCV optical frame (x right, y down, z forward), e.g. from
    ``namo_bt.perception.camera.camera_pose_from_base``. Intrinsics: ``camera.intrinsics`` (scaled by
    ``height / camera.height`` if another size is asked for: the vertical field of view is kept).
    """
    client = int(physics_client_id)
    T = validate_pose_matrix(camera_pose_world, "camera_pose_world")
    w = int(width or camera.width)
    h = int(height or camera.height)
    sync_tag_plates(client)
    eye = T[:3, 3]
    forward, down = T[:3, 2], T[:3, 1]
    view = p.computeViewMatrix(eye.tolist(), (eye + forward).tolist(), (-down).tolist())
    proj = p.computeProjectionMatrixFOV(camera.fov_deg, w / h, camera.near, camera.far)
    _, _, rgba, zbuf, _ = p.getCameraImage(w, h, view, proj, renderer=p.ER_TINY_RENDERER,
                                           flags=p.ER_NO_SEGMENTATION_MASK, shadow=0,
                                           physicsClientId=client)
    rgb = np.asarray(rgba, dtype=np.uint8).reshape(h, w, 4)[:, :, :3].copy()
    zb = np.asarray(zbuf, dtype=np.float32).reshape(h, w)
    near, far = camera.near, camera.far
    depth = (far * near / (far - (far - near) * zb)).astype(np.float32)
    return rgb, depth


def intrinsics_for(camera: CameraMount = CAMERA, width: int | None = None,
                   height: int | None = None) -> tuple[float, float, float, float]:
    """(fx, fy, cx, cy) of an image rendered by :func:`render_camera`, in the detector's pixel coordinates.

    f = (H/2)/tan(fov/2). The principal point is (W/2 + 0.5, H/2 - 0.5), not (W/2, H/2): measured by
    projecting rendered tag corners (ER_TINY_RENDERER vs pupil-apriltags), the half-pixel shift is
    constant over the image and removing it cut box position errors at 3 m from ~25 mm to ~2 mm.
    """
    import math

    w = int(width or camera.width)
    h = int(height or camera.height)
    f = (h / 2.0) / math.tan(math.radians(camera.fov_deg) / 2.0)
    return (f, f, w / 2.0 + 0.5, h / 2.0 - 0.5)


def add_tagged_box(physics_client_id: int, size: tuple[float, float, float], x: float, y: float, yaw: float,
                   tags: Mapping[str, int], *, mass: float = 20.0,
                   rgba: tuple[float, float, float, float] = (0.62, 0.45, 0.25, 1.0)) -> tuple[int, list[int]]:
    """A box standing on the floor at (x, y, yaw) with tag plates: (box body id, plate body ids).

    A reference for backends and the body used by perception tests and benchmarks.
    """
    client = int(physics_client_id)
    half = [s / 2.0 for s in size]
    col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=client)
    vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=list(rgba), physicsClientId=client)
    body = p.createMultiBody(mass, col, vis, [x, y, half[2]], p.getQuaternionFromEuler([0.0, 0.0, yaw]),
                             physicsClientId=client)
    return body, attach_tag_plates(client, body, size, tags)


def move_box(physics_client_id: int, body_id: int, x: float, y: float, yaw: float, z: float) -> None:
    """Teleport a box (tests, benchmarks); plates follow at the next sync or render."""
    p.resetBasePositionAndOrientation(body_id, [x, y, z], p.getQuaternionFromEuler([0.0, 0.0, yaw]),
                                      physicsClientId=int(physics_client_id))
