"""A published tag36h11 sample made by nobody on the team: AprilRobotics' official tag36_11_00000 image
(see tests/data/tag36h11_official_README.md for provenance and what was searched for a real photograph).

The 10x10 reference bitmap is printed into a synthetic "photo" (perspective, blur, uneven light, sensor
noise, JPEG) and must decode as id 0 through our detector wrapper.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from namo_bt.perception.detector import TagDetector
from namo_bt.sim.tags import tag_image

DATA = Path(__file__).parent / "data" / "tag36_11_00000.pgm"


def official_tag() -> np.ndarray:
    img = cv2.imread(str(DATA), cv2.IMREAD_UNCHANGED)
    assert img is not None and img.shape == (10, 10) and img.dtype == np.uint8
    return img


def photograph(tag: np.ndarray, seed: int, tilt: float) -> np.ndarray:
    """Print ``tag`` at 30 px/cell onto white paper and 'photograph' it at 640x480."""
    rng = np.random.default_rng(seed)
    paper = cv2.resize(tag, (300, 300), interpolation=cv2.INTER_NEAREST)
    src = np.float32([[0, 0], [299, 0], [299, 299], [0, 299]])
    dst = np.float32([[200 + 40 * tilt, 110], [430, 130 + 30 * tilt], [420 - 20 * tilt, 360], [190, 340 - 25 * tilt]])
    H = cv2.getPerspectiveTransform(src, dst)
    frame = cv2.warpPerspective(paper, H, (640, 480), flags=cv2.INTER_LINEAR, borderValue=235).astype(np.float32)
    ramp = np.linspace(0.7, 1.05, 640, dtype=np.float32)[None, :]       # uneven lighting
    frame = cv2.GaussianBlur(frame * ramp, (0, 0), 1.2) + rng.normal(0.0, 6.0, frame.shape)
    frame = np.clip(frame, 0, 255).astype(np.uint8)
    ok, jpg = cv2.imencode(".jpg", frame, [cv2.IMWRITE_JPEG_QUALITY, 70])
    assert ok
    return cv2.imdecode(jpg, cv2.IMREAD_GRAYSCALE)


def test_official_bitmap_differs_from_our_generator() -> None:
    """Independence: OpenCV's marker equals the official one only after a 180 degree turn, and our
    texture generator (which turns it back) reproduces the official image."""
    cells = official_tag()[1:9, 1:9]
    opencv = cv2.aruco.generateImageMarker(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11),
                                           0, 8, borderBits=1)
    assert not np.array_equal(opencv, cells)
    assert np.array_equal(np.rot90(opencv, 2), cells)
    ours = cv2.resize(tag_image(0)[28:228, 28:228], (8, 8), interpolation=cv2.INTER_AREA)
    assert np.array_equal(ours > 127, cells > 127)


@pytest.mark.parametrize("seed, tilt", [(0, 0.0), (1, 1.0), (2, -1.0)])
def test_published_tag36h11_sample_decodes_as_id_0(seed: int, tilt: float) -> None:
    frame = photograph(official_tag(), seed, tilt)
    dets = TagDetector(tag_size=0.16).detect(frame, (500.0, 500.0, 320.0, 240.0))
    assert [d.tag_id for d in dets] == [0]
    # the official image's top edge (row 0) is the tag's top: our TL/TR corners are the upper ones
    tl, tr, br, bl = dets[0].corners
    assert tl[1] < bl[1] and tr[1] < br[1] and tl[0] < tr[0]
