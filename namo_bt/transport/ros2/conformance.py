"""Conformance checks of a ROS 2 robot against a robot file (the ROS 2 mode of the conformance suite).

What the link relies on: the robot's node and endpoint tokens with matching type hashes, odometry and
joint states at the control rate, the TF frames of the pusher pad (and camera), the base following twists,
the arm following joint targets, the e-stop, the stop after ``command_timeout`` without twists, camera
images with CameraInfo, box poses. Motions are short and slow (0.2 m/s for half a second).
"""

from __future__ import annotations

import time

from namo_bt.transport.client import BackendError
from namo_bt.transport.conformance import CheckResult, Skip
from namo_bt.transport.messages import Command, RobotState
from namo_bt.transport.ros2 import msgtypes
from namo_bt.transport.ros2.client import Ros2Client
from namo_bt.transport.ros2.names import EntityKind, Flavour, fully_qualified
from namo_bt.transport.ros2.robot_file import RobotFile


class Ros2Conformance:
    def __init__(self, client: Ros2Client):
        self.c, self.rf = client, client.rf

    def _run_for(self, seconds: float, cmd: Command | None = None) -> RobotState:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            if cmd is not None:
                self.c.send_command(cmd)
            time.sleep(1.0 / self.rf.control_hz)
        state = self.c.wait_for_state()
        assert state is not None, "no odometry"
        return state

    def check_graph(self) -> str:
        if self.rf.flavour is Flavour.BRIDGE or self.c.graph is None:
            raise Skip("zenoh-bridge-ros2dds: no rmw_zenoh liveliness tokens")
        g, rf, own = self.c.graph, self.rf, self.c.node.name.zid
        seen = []
        for topic, kind in ((rf.odom, EntityKind.PUBLISHER), (rf.joint_states, EntityKind.PUBLISHER),
                            (rf.tf, EntityKind.PUBLISHER), (rf.cmd_vel, EntityKind.SUBSCRIPTION),
                            (rf.arm_command, EntityKind.SUBSCRIPTION)):
            fq = fully_qualified(rf.namespace, topic.name)
            ends = [t for t in g.endpoints(fq, kind) if t.zid != own]
            assert ends, f"no {kind.name.lower()} token on {fq}"
            want = msgtypes.type_hash(topic.type)
            assert all(t.type_hash == want for t in ends), f"{fq}: hash {ends[0].type_hash} != {want}"
            seen.append(f"{kind.value} {fq}")
        return "; ".join(seen)

    def check_state_stream(self) -> str:
        s = self._run_for(0.1)
        seq0 = s.seq
        time.sleep(0.5)
        s2 = self.c.wait_for_state()
        rate = (s2.seq - seq0) / 0.5  # type: ignore[union-attr]
        assert rate >= 0.5 * self.rf.control_hz, f"odometry at {rate:.1f} Hz < half of {self.rf.control_hz:g} Hz"
        return f"odometry {rate:.0f} Hz"

    def check_tf(self) -> str:
        tcp = self.c.tf.lookup(self.rf.world_frame, self.rf.tcp_frame)
        assert tcp is not None, f"no TF from {self.rf.world_frame} to {self.rf.tcp_frame}"
        return f"{self.rf.world_frame} -> {self.rf.tcp_frame} at ({tcp[0]:.2f}, {tcp[1]:.2f}, {tcp[2]:.2f})"

    def check_drive(self) -> str:
        s0 = self._run_for(0.3, Command(0.0, 0.0))
        s1 = self._run_for(0.5, Command(0.2, 0.2))
        self._run_for(0.5, Command(0.0, 0.0))
        moved = s1.base.distance_to(s0.base)
        assert s1.velocity[0] > 0.1 and moved > 0.03, f"base did not follow the twist (v={s1.velocity[0]:.3f})"
        return f"v={s1.velocity[0]:.2f} m/s, moved {moved:.3f} m"

    def check_arm(self) -> str:
        s = self._run_for(0.1)
        target = list(s.arm_q)
        target[0] = max(self.rf.arm_lower[0], min(self.rf.arm_upper[0], s.arm_q[0] + 0.1))
        self.c.send_command(Command(0.0, 0.0, tuple(target)))
        s2 = self._run_for(1.0, Command(0.0, 0.0))
        err = abs(s2.arm_q[0] - target[0])
        assert err < 0.05, f"joint {self.rf.arm_joints[0]} {err:.3f} rad from its target after 1 s"
        self.c.send_command(Command(0.0, 0.0, tuple(s.arm_q)))
        self._run_for(0.5, Command(0.0, 0.0))
        return f"{self.rf.arm_joints[0]} within {err:.3f} rad of its target"

    def check_estop(self) -> str:
        self._run_for(0.5, Command(0.2, 0.2))
        self.c.estop(True)
        v = abs(self._run_for(0.5, Command(0.2, 0.2)).velocity[0])
        self.c.estop(False)
        self._run_for(0.3, Command(0.0, 0.0))
        assert v < 0.02, f"base still moving at {v:.3f} m/s 0.5 s after the e-stop"
        return f"v={v:.3f} m/s 0.5 s after engaging ({self.rf.estop_mode})"

    def check_command_timeout(self) -> str:
        self._run_for(0.3, Command(0.2, 0.2))
        v = abs(self._run_for(self.rf.command_timeout + 0.5).velocity[0])
        assert v < 0.02, f"base still at {v:.3f} m/s {self.rf.command_timeout + 0.5:g} s after the last twist"
        return f"stopped within {self.rf.command_timeout + 0.5:g} s without twists"

    def check_camera(self) -> str:
        if self.rf.image is None:
            raise Skip("no camera in the robot file")
        img = self.c.request_image(timeout=max(3.0, 3.0 / self.rf.camera_hz))
        return f"{img.width}x{img.height}, fx {img.intrinsics[0]:.0f} px, camera at z {img.T_wc[2][3]:.2f} m"

    def check_boxes(self) -> str:
        if self.rf.boxes is None:
            raise Skip("no box poses in the robot file")
        poses = self.c.object_poses()
        assert set(poses) == set(self.c.box_ids), f"box poses for {sorted(poses)}, expected {sorted(self.c.box_ids)}"
        return f"{len(poses)} boxes"

    CHECKS = ("graph", "state_stream", "tf", "drive", "arm", "estop", "command_timeout", "camera", "boxes")

    def run(self) -> list[CheckResult]:
        results = []
        for name in self.CHECKS:
            try:
                results.append(CheckResult(name, "PASS", getattr(self, f"check_{name}")() or ""))
            except Skip as exc:
                results.append(CheckResult(name, "SKIP", str(exc)))
            except (AssertionError, BackendError) as exc:
                results.append(CheckResult(name, "FAIL", str(exc)))
            try:
                self.c.stop()
            except Exception:  # noqa: BLE001 - never leave the robot moving
                pass
        return results


def run_ros2_conformance(endpoint: str, rf: RobotFile, box_ids: tuple[str, ...] = (),
                         timeout: float = 5.0) -> list[CheckResult]:
    with Ros2Client.connect(endpoint, rf, box_ids) as client:
        try:
            client.require_backend(timeout)
        except BackendError as exc:
            return [CheckResult("reachable", "FAIL", str(exc))]
        return Ros2Conformance(client).run()
