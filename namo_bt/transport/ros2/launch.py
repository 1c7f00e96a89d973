"""The two entry points the CLI calls: serve a simulator as a ROS 2 robot, and reach a ROS 2 robot."""

from __future__ import annotations

from typing import Any

from namo_bt.transport.client import BackendError
from namo_bt.transport.messages import BackendInfo
from namo_bt.transport.ros2.robot_file import RobotFile, load_robot_file


def robot_file_for_sim(path: str | None) -> RobotFile:
    """The robot file `namo-bt sim --ros2 [FILE]` serves (its ``control_hz`` sets the real-time rate)."""
    return load_robot_file(path or None)


def attach_robot_adapter(server: Any, rf: RobotFile) -> Any:
    """Play the started simulator ``server`` as the ROS 2 robot of ``rf`` on the server's own session."""
    from namo_bt.transport.ros2.robot_side import Ros2RobotAdapter

    return Ros2RobotAdapter(server.session, rf, server.robot, server.info())


def start_ros2_backend(robot_file: str, connect: str | None, scene: Any, seed: int = 0, robot: str = "namo",
                       timeout: float = 10.0) -> tuple[Any, Any, BackendInfo]:
    """(spawned simulator or None, :class:`Ros2Client`, its info) for ``namo-bt run --ros2 FILE``.

    With ``connect`` the robot (or its rmw_zenohd router) is at that endpoint; without it a simulator is
    started with ``--ros2 FILE`` on a loopback port and reached through the ROS 2 link all the same.
    """
    from namo_bt.transport.ros2.client import Ros2Client
    from namo_bt.transport.spawn import spawn_backend

    rf = load_robot_file(robot_file or None)
    box_ids = tuple(b.id for b in scene.movable)
    backend = None
    endpoint = connect
    if endpoint is None:
        backend = spawn_backend(scene, realtime=True, seed=seed, robot=robot,
                                extra_args=("--ros2", rf.path, "--quiet"))
        endpoint = backend.endpoint
    try:
        client = Ros2Client.connect(endpoint, rf, box_ids)
        info = client.require_backend(timeout=timeout)
    except BaseException:
        if backend is not None:
            backend.stop()
        raise
    if not box_ids and not info.objects:
        raise BackendError("no box ids: give 'boxes.ids' in the robot file")
    return backend, client, info
