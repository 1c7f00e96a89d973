"""`namo-bt sim --ros2` driven through the ROS 2 link: base, arm, e-stop, camera, liveliness, and whole
missions (same outcome as over the native protocol; the robot killed mid-mission fails cleanly).

Real components: the PyBullet simulator in its own process serving the default robot file in real time,
the executive's :class:`Ros2Client` on a real Zenoh session over loopback.
"""

from __future__ import annotations

import time

import pytest
from mission_helpers import TINY

from namo_bt.mission import Mission, MissionConfig
from namo_bt.transport.client import BackendError
from namo_bt.transport.messages import Command
from namo_bt.transport.ros2.client import Ros2Client
from namo_bt.transport.ros2.names import EntityKind
from namo_bt.transport.ros2.robot_file import load_robot_file
from namo_bt.transport.spawn import spawn_backend


def drive(client: Ros2Client, cmd: Command, seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        client.send_command(cmd)
        time.sleep(0.02)


def test_sim_serves_a_ros2_robot_that_the_link_drives():
    rf = load_robot_file()
    with spawn_backend("paper-scene-1", realtime=True, extra_args=("--ros2", "")) as sim:
        client = Ros2Client.connect(sim.endpoint, rf, ("o1", "o2"))
        try:
            info = client.require_backend(timeout=10)
            assert info.kind == "robot" and info.mode == "realtime" and info.objects == ("o1", "o2")
            nodes = {t.node for t in client.graph.nodes()}
            assert {"namo_sim_robot", "namo_bt_executive"} <= nodes        # what `ros2 node list` shows
            odom_pubs = client.graph.endpoints("/odom", EntityKind.PUBLISHER)
            assert [t.node for t in odom_pubs] == ["namo_sim_robot"]
            assert odom_pubs[0].type_name == "nav_msgs::msg::dds_::Odometry_"

            s0 = client.wait_for_state()
            assert s0.base.x == pytest.approx(1.5, abs=0.02) and s0.base.y == pytest.approx(4.5, abs=0.02)
            assert s0.tcp[0] > s0.base.x + 0.2                            # pusher pad ahead of the base (TF)
            assert set(client.object_poses()) == {"o1", "o2"}
            assert client.object_poses()["o1"].position[0] == pytest.approx(4.5, abs=0.02)

            drive(client, Command(0.2, 0.2), 1.0)                          # 0.2 m/s for 1 s
            s1 = client.wait_for_state()
            assert 0.1 < s1.base.x - s0.base.x < 0.3 and abs(s1.base.y - s0.base.y) < 0.02
            assert s1.velocity[0] == pytest.approx(0.2, abs=0.06)

            arm = list(s1.arm_q)
            arm[0] = 0.3
            client.send_command(Command(0.0, 0.0, arm=tuple(arm)))
            drive(client, Command(0.0, 0.0), 1.0)
            assert client.wait_for_state().arm_q[0] == pytest.approx(0.3, abs=0.05), sim.log_tail()

            client.estop(True)                                             # std_msgs/Bool true
            drive(client, Command(0.3, 0.3), 0.6)                          # refused while engaged
            s2 = client.wait_for_state()
            assert abs(s2.velocity[0]) < 0.02 and s2.estop and s2.tracks_cmd == (0.0, 0.0)
            client.estop(False)

            img = client.request_image(timeout=10)
            assert (img.width, img.height) == (640, 480) and img.intrinsics[0] > 100
            assert img.array().std() > 1.0                                 # a rendered scene, not a blank
            cam_z = img.T_wc[2][3]
            assert 0.3 < cam_z < 2.0                                      # camera above the floor (TF)

            sim.kill()                                                     # the robot dies
            t0 = time.monotonic()
            while client.alive and time.monotonic() - t0 < 3.0:
                time.sleep(0.01)
            assert not client.alive
            time.sleep(0.6)
            with pytest.raises(BackendError, match="silent"):
                client.wait_for_state()
        finally:
            client.close()


def _mission(tmp_path, name: str, **kw) -> Mission:
    return Mission(MissionConfig(scene=TINY, out_dir=tmp_path / name, quiet=True, pictures=False, animation=False,
                                 timeout_s=240, **kw))


@pytest.mark.slow
def test_mission_over_ros2_has_the_native_outcome(tmp_path):
    native = _mission(tmp_path, "native").run()
    ros2 = _mission(tmp_path, "ros2", ros2="").run()
    assert native.success, native.reason
    assert ros2.success, ros2.reason
    assert ros2.exit_code == native.exit_code == 0
    n, r = native.hypothesis, ros2.hypothesis
    assert r["label"] == n["label"] and r["blockers"] == n["blockers"]
    assert [x["obstacle"] for x in r["relocations"]] == [x["obstacle"] for x in n["relocations"]]
    assert ros2.plan_history == native.plan_history


@pytest.mark.slow
def test_robot_killed_mid_mission_over_ros2_fails_cleanly(tmp_path):
    holder: dict = {}

    def kill_when_moving(executive):
        mission = holder["mission"]
        if mission.sim_time() > 2.0 and mission.session.backend.running():
            holder["killed_at"] = time.monotonic()
            mission.session.backend.kill()

    mission = _mission(tmp_path, "killed", ros2="", hooks=[kill_when_moving])
    holder["mission"] = mission
    report = mission.run()
    assert "killed_at" in holder
    assert time.monotonic() - holder["killed_at"] < 20.0
    assert not report.success and report.exit_code == 1 and report.status == "FAILURE"
    assert "backend lost" in report.reason


def test_conformance_ros2_mode_passes_against_sim():
    import subprocess
    import sys
    from pathlib import Path

    tool = Path(__file__).resolve().parents[1] / "tools" / "backend_conformance.py"
    with spawn_backend("paper-scene-1", realtime=True, extra_args=("--ros2", "", "--quiet")) as sim:
        proc = subprocess.run([sys.executable, str(tool), sim.endpoint, "--ros2", "--boxes", "o1,o2", "--timeout", "15"],
                              capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    lines = proc.stdout.splitlines()
    for check in ("graph", "state_stream", "tf", "drive", "arm", "estop", "command_timeout", "camera", "boxes"):
        assert any(line.startswith("PASS") and f" {check} " in line for line in lines), proc.stdout


@pytest.mark.slow
def test_silent_odometry_fails_the_running_skill(tmp_path):
    """The robot keeps its liveliness tokens but stops publishing odometry for 1 s: the skill running then
    fails on the stale odometry (and the mission carries on or ends cleanly)."""
    import threading

    import zenoh

    from namo_bt.transport.client import BackendClient
    from namo_bt.transport.ros2.node import session_config
    from namo_bt.transport.ros2.robot_side import Ros2RobotAdapter
    from namo_bt.transport.spawn import free_port

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with spawn_backend(TINY, realtime=True, extra_args=("--quiet",)) as sim:
        # the robot's ROS 2 side in this process, so the test can silence its odometry publisher
        session = zenoh.open(session_config("peer", connect=[sim.endpoint], listen=[endpoint]))
        probe = BackendClient(session, owns_session=False)
        info = probe.require_backend(timeout=10)
        probe.close()
        adapter = Ros2RobotAdapter(session, load_robot_file(), "namo", info)
        holder: dict = {}

        def silence_when_moving(executive):
            last = holder["mission"].link.last
            if "muted" not in holder and last is not None and abs(last.state.velocity[0]) > 0.05:
                publish = adapter.pub_odom.publish
                holder["muted"] = time.monotonic()
                adapter.pub_odom.publish = lambda msg: None
                threading.Timer(1.0, setattr, (adapter.pub_odom, "publish", publish)).start()

        mission = _mission(tmp_path, "silent", ros2="", connect=endpoint, hooks=[silence_when_moving])
        holder["mission"] = mission
        try:
            report = mission.run()
        finally:
            adapter.close()
            session.close()
    assert "muted" in holder
    failures = " | ".join(report.execution_failures) + " " + report.reason
    assert "odometry on /odom silent" in failures, failures
    assert report.exit_code in (0, 1)
