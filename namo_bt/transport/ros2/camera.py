"""Camera images from a ROS 2 robot: Image / CompressedImage + CameraInfo + the camera's TF pose.

The image topics are subscribed only while an image is wanted (a robot may render only while someone
listens, the simulator does, and images are the heaviest topic). :meth:`CameraFeed.request` returns the
first frame that arrives after the call, as our :class:`CameraImage` (RGB, intrinsics from CameraInfo's
``k``, camera-to-world transform from TF at the image stamp).
"""

from __future__ import annotations

import threading
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from namo_bt.transport.client import BackendError
from namo_bt.transport.messages import CameraImage
from namo_bt.transport.ros2 import convert
from namo_bt.transport.ros2.names import SENSOR_QOS
from namo_bt.transport.ros2.node import Ros2Node
from namo_bt.transport.ros2.robot_file import RobotFile
from namo_bt.transport.ros2.tf import TfBuffer


class CameraFeed:
    def __init__(self, node: Ros2Node, rf: RobotFile, tf: TfBuffer):
        self.node, self.rf, self.tf = node, rf, tf
        self._cond = threading.Condition()
        self._subs: list[Any] = []
        self._image: Any = None
        self._info: Any = None
        self.frames = 0

    def _on_image(self, msg: Any, _att: Any) -> None:
        with self._cond:
            self.frames += 1
            self._image = msg
            self._cond.notify_all()

    def _on_info(self, msg: Any, _att: Any) -> None:
        with self._cond:
            self._info = msg
            self._cond.notify_all()

    def _watch(self, on: bool) -> None:
        rf = self.rf
        assert rf.image is not None and rf.camera_info is not None
        if on and not self._subs:
            self._subs = [self.node.subscription(rf.image.name, rf.image.type, self._on_image, SENSOR_QOS),
                          self.node.subscription(rf.camera_info.name, rf.camera_info.type, self._on_info, SENSOR_QOS)]
        elif not on and self._subs:
            for sub in self._subs:
                self.node.undeclare(sub)
            self._subs = []

    def request(self, timeout: float = 3.0) -> CameraImage:
        """The next frame after this call; BackendError if none (with CameraInfo) within ``timeout``."""
        rf = self.rf
        if rf.image is None or rf.camera_info is None:
            raise BackendError(f"robot file {rf.path} has no camera")
        with self._cond:
            after = self.frames
        self._watch(True)
        try:
            with self._cond:
                ok = self._cond.wait_for(lambda: self.frames > after and self._info is not None, timeout)
                img, info, seq = self._image, self._info, self.frames
        finally:
            self._watch(False)
        if not ok or img is None:
            raise BackendError(f"camera image: nothing on {rf.image.name} (with camera info) within {timeout:g} s")
        try:
            width, height, rgb = convert.rgb_of(img)
        except ValueError as exc:
            raise BackendError(f"camera image: {exc}") from None
        t = convert.seconds(img.header.stamp)
        pose = self.tf.lookup(rf.world_frame, rf.camera_frame, stamp=t)
        if pose is None:
            raise BackendError(f"camera image: no TF from {rf.world_frame} to {rf.camera_frame}")
        T = np.eye(4)
        T[:3, :3] = Rotation.from_quat(pose[3:]).as_matrix()
        T[:3, 3] = pose[:3]
        return CameraImage(width, height, convert.intrinsics_of(info), tuple(tuple(map(float, r)) for r in T), t, rgb,
                           seq=seq)
