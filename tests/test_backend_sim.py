"""The lock-step simulator backend, driven over loopback Zenoh by the real client (one backend per module)."""

from __future__ import annotations

import dataclasses
import math
import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest
from namo_bt.sim import demo_scenes

from namo_bt.geometry import Pose2
from namo_bt.robot_model import CAMERA, ROBOT
from namo_bt.transport import keys
from namo_bt.transport.client import BackendClient, BackendError
from namo_bt.transport.conformance import Conformance
from namo_bt.transport.messages import PROTOCOL_VERSION, Command, ObjectPose, ObjectPoses, StepRequest
from namo_bt.transport.spawn import spawn_backend
from namo_bt.transport.step_codec import encode_step_request


@pytest.fixture(scope="module")
def backend():
    with spawn_backend(demo_scenes.push_test(), timeout=60) as proc:
        yield proc
        assert proc.running(), proc.log_tail()


@pytest.fixture(scope="module")
def client(backend):
    with backend.client() as c:
        assert c.wait_for_backend(10)
        yield c


def _drive(client: BackendClient, cmd: Command, seconds: float):
    info = client.info()
    state = None
    for _ in range(round(seconds / info.control_period)):
        state = client.step(cmd, info.steps_per_control)
    return state


@pytest.fixture
def open_floor(client):
    client.load_scene(demo_scenes.open_floor())
    yield client
    client.load_scene(demo_scenes.push_test())


@pytest.fixture
def push_scene(client):
    client.reset(0)
    return client


def test_straight_drive_follows_the_kinematics(open_floor):
    s0 = open_floor.reset(0)
    s = _drive(open_floor, Command(0.3, 0.3), 2.0)
    assert s.base.x - s0.base.x == pytest.approx(0.6, abs=0.02)
    assert s.base.y == pytest.approx(s0.base.y, abs=0.005)
    assert s.base.yaw == pytest.approx(0.0, abs=0.01)
    assert s.velocity[0] == pytest.approx(0.3, abs=0.01)
    assert s.tracks == pytest.approx((0.3, 0.3), abs=0.01)


def test_in_place_turn_follows_the_kinematics(open_floor):
    s0 = open_floor.reset(0)
    s = _drive(open_floor, Command(-0.2, 0.2), 2.0)
    expected = 2.0 * 0.4 / ROBOT.track_width   # omega = (vr - vl) / B
    assert s.base.yaw == pytest.approx(expected, abs=0.04)
    assert math.hypot(s.base.x - s0.base.x, s.base.y - s0.base.y) < 0.01
    assert s.velocity[1] == pytest.approx(0.4 / ROBOT.track_width, abs=0.02)


def test_arm_reaches_commanded_joint_targets(open_floor):
    s0 = open_floor.reset(0)
    target = (0.4, 1.0, -1.1, 0.2, 0.3, -0.2)
    s = _drive(open_floor, Command(0.0, 0.0, target), 2.0)
    assert s.arm_q == pytest.approx(target, abs=0.01)
    assert s.arm_target == target
    assert math.dist(s.tcp[:3], s0.tcp[:3]) > 0.1           # the pad moved with the arm


def test_base_pushes_a_light_box(push_scene):
    before = push_scene.object_poses()["light"]
    s = _drive(push_scene, Command(0.3, 0.3), 5.0)
    after = push_scene.object_poses()["light"]
    assert after.position[0] - before.position[0] > 0.5
    assert abs(after.position[1] - before.position[1]) < 0.05
    assert "light" in s.contacts
    assert s.base.x > 5.0


def test_heavy_box_stalls_the_base(push_scene):
    before = push_scene.object_poses()["heavy"]
    s = _drive(push_scene, Command(-0.3, -0.3), 4.0)   # free motion would reach x = 2.8
    after = push_scene.object_poses()["heavy"]
    front_of_heavy = before.position[0] + 0.4
    assert s.base.x - ROBOT.footprint[0] / 2 == pytest.approx(front_of_heavy, abs=0.03)
    assert abs(after.position[0] - before.position[0]) < 0.01
    assert abs(s.velocity[0]) < 0.02 and "heavy" in s.contacts


FIELDS = ("base", "velocity", "arm_q", "arm_dq", "tcp", "time", "steps", "contacts")


def _scripted_run(c: BackendClient):
    c.reset(7)
    _drive(c, Command(0.3, 0.25, (0.2, 0.8, -0.8, 0.0, 0.2, 0.0)), 1.0)
    reply = c.step_full(Command(0.3, 0.3), 400)
    return tuple(getattr(reply.state, f) for f in FIELDS), reply.objects.poses


def test_same_seed_and_commands_give_the_same_final_state(push_scene):
    (s1, o1), (s2, o2) = _scripted_run(push_scene), _scripted_run(push_scene)
    assert s1 == s2 and o1 == o2
    assert o1["light"].position[0] > 5.6                     # the run did push the box


def test_a_fresh_backend_process_reproduces_the_run(push_scene):
    first = _scripted_run(push_scene)
    with spawn_backend(demo_scenes.push_test(), timeout=60) as other, other.client() as c:
        assert c.wait_for_backend(10)
        assert _scripted_run(c) == first
        pid = other.pid
    with pytest.raises(ProcessLookupError):                  # the context stopped and reaped it
        os.kill(pid, 0)


def test_binary_and_json_step_queries_drive_the_same_world(push_scene):
    """The codec is only the wire form: both give the same run, JSON rounded to 9 significant digits."""
    assert not push_scene.binary_steps                       # JSON is the default
    (s_json, o_json) = _scripted_run(push_scene)
    push_scene.binary_steps = True
    try:
        (s_bin, o_bin) = _scripted_run(push_scene)
    finally:
        push_scene.binary_steps = False
    for a, b in zip(s_bin, s_json, strict=True):
        if isinstance(a, tuple) and a and isinstance(a[0], float):
            assert a == pytest.approx(b, rel=1e-8, abs=1e-12)
        elif isinstance(a, Pose2):
            assert (a.x, a.y, a.yaw) == pytest.approx((b.x, b.y, b.yaw), rel=1e-8, abs=1e-12)
        else:
            assert a == b
    for k, pose in o_bin.items():
        assert (*pose.position, *pose.orientation) == pytest.approx(
            (*o_json[k].position, *o_json[k].orientation), rel=1e-8, abs=1e-12)


def test_malformed_binary_step_is_refused_and_the_world_stays(push_scene):
    s0 = push_scene.step(Command(0.0, 0.0), 1)
    good = encode_step_request(StepRequest(5, Command(0.2, 0.2, None, 10**9, push_scene.client_id)))
    for bad in (good[:-3], good + b"\x00", good[:6] + bytes([PROTOCOL_VERSION + 1]) + good[7:]):
        with pytest.raises(BackendError, match="refused"):
            push_scene._query(push_scene._step_key, bad, 2.0, "step")
    time.sleep(0.2)
    s1 = push_scene.step(None, 1)
    assert s1.steps == s0.steps + 1 and s1.tracks_cmd == (0.0, 0.0)
    reasons = [r.reason for r in push_scene.rejections()[-3:]]
    assert any("truncated" in r for r in reasons) and any("trailing" in r for r in reasons)
    assert any("protocol version" in r for r in reasons)


def test_high_friction_floor_patch_stalls_a_box_that_otherwise_slides(client):
    scene = demo_scenes.push_test()
    scene["floor"] = [{"id": "sticky", "center": [5.5, 3.0], "size": [1.2, 1.2], "friction": 5.0}]
    client.load_scene(scene)                                 # box mu 0.5 x patch mu 5: 490 N > 400 N traction
    try:
        before = client.object_poses()["light"]
        s = _drive(client, Command(0.3, 0.3), 5.0)
        after = client.object_poses()["light"]
        # only the impact nudges it (a few cm); then the base stalls against it
        assert abs(after.position[0] - before.position[0]) < 0.05 and "light" in s.contacts
        assert abs(s.velocity[0]) < 0.02
        assert after.position[2] == pytest.approx(0.25, abs=0.002)   # it rests on the patch, not in it
    finally:
        client.load_scene(demo_scenes.push_test())


def test_malformed_and_out_of_range_commands_leave_the_robot_unchanged(push_scene):
    s0 = push_scene.step(Command(0.0, 0.0), 1)
    with pytest.raises(BackendError, match="exceeds the limit"):
        push_scene.step(Command(5.0, 5.0), 10)
    with pytest.raises(BackendError, match="outside"):
        push_scene.step(Command(0.0, 0.0, (9.0, 0, 0, 0, 0, 0)), 10)
    push_scene.session.put("namo/namo/cmd", b'{"v": %d, "tracks": ["x", 0]}' % PROTOCOL_VERSION)
    push_scene.session.put("namo/namo/cmd", b"garbage")
    time.sleep(0.2)
    s1 = push_scene.step(None, 1)
    assert s1.steps == s0.steps + 1                  # the refused step queries did not advance the world
    assert s1.tracks_cmd == (0.0, 0.0) and s1.arm_target == s0.arm_target
    assert s1.base.x == pytest.approx(s0.base.x, abs=1e-4)
    reasons = [r.reason for r in push_scene.rejections()[-4:]]
    assert any("expected a number" in r for r in reasons) and any("not valid JSON" in r for r in reasons)


def test_stale_command_is_rejected(push_scene):
    push_scene.send_command(Command(0.0, 0.0))
    stale = Command(0.2, 0.2, None, 1, push_scene.client_id)   # seq 1 is long past for this client
    push_scene.session.put("namo/namo/cmd", stale.encode())
    time.sleep(0.2)
    assert push_scene.step(None, 1).tracks_cmd == (0.0, 0.0)
    assert "stale command" in push_scene.rejections()[-1].reason


def test_scene_that_fails_to_load_keeps_the_previous_scene(client):
    name = client.info().scene
    with pytest.raises(BackendError, match="invalid YAML"):
        client.load_scene("name: x\nbounds: [0, 0\n")
    bad = demo_scenes.push_test()
    bad["movable"][0]["center"] = [2.6, 3.0]          # overlaps the heavy box
    with pytest.raises(BackendError, match="overlaps movable"):
        client.load_scene(bad)
    assert client.info().scene == name
    assert set(client.step(None, 1).contacts) <= {"light", "heavy"}
    assert set(client.object_poses()) == {"light", "heavy"}


def test_load_scene_returns_with_the_new_scenes_first_snapshot(client):
    """A watching client has the new scene's state and poses (one snapshot, the reply's ``state_seq``)
    in hand when ``load_scene`` returns: no stale boxes of the previous scene, no half-arrived pair."""
    client.step(Command(0.0, 0.0), 1)
    assert set(client.object_poses()) == {"light", "heavy"}
    try:
        info = client.load_scene(demo_scenes.four_box_cluster())
        state, poses = client.latest_snapshot()
        assert state.seq == info.state_seq and set(poses) == set(info.objects) == {"b1", "b2", "b3", "b4"}
    finally:
        client.load_scene(demo_scenes.push_test())


def test_load_scene_drops_the_previous_scene_even_messages_still_in_flight(backend, client):
    """A client that does not watch the published states forgets the old scene on ``load_scene``, and a
    message of the old scene that reaches it later (``seq`` below the reply's ``state_seq``) is ignored."""
    with backend.client() as stepper:
        assert stepper.wait_for_backend(5)
        stepper.watch_state(False)
        old = stepper.step(Command(0.0, 0.0), 1)
        assert set(stepper.object_poses()) == {"light", "heavy"}
        try:
            info = stepper.load_scene(demo_scenes.four_box_cluster())
            assert info.state_seq > old.seq
            assert stepper.latest_state() is None and stepper.object_poses() == {}
            stepper.watch_state(True)
            time.sleep(0.3)                                   # let the subscription reach the router
            late = ObjectPoses(info.state_seq - 1, old.time,
                               {"light": ObjectPose((1.0, 0.0, 0.2), (0.0, 0.0, 0.0, 1.0))})
            stepper.session.put(keys.objects_key(client.robot), late.encode())   # as if from the backend
            time.sleep(0.3)
            assert stepper.object_poses() == {}
            stepper.step(None, 1)
            assert set(stepper.object_poses()) == {"b1", "b2", "b3", "b4"}
        finally:
            client.load_scene(demo_scenes.push_test())


def test_link_senses_state_and_poses_of_one_instant(backend, client):
    """``BackendLink.sense`` on a lock-step backend never pairs a state with missing or older poses (the two
    are published one after the other): with only the state of a snapshot at hand it steps once instead."""
    from namo_bt.skills.link import BackendLink

    real = client.step(Command(0.0, 0.0), 1)
    with backend.client() as fresh:
        assert fresh.wait_for_backend(5)
        assert fresh.latest_state() is None and fresh.object_poses() == {}
        half = dataclasses.replace(real, seq=client.info().state_seq + 1)  # next state, its poses not yet here
        fresh.session.put(keys.state_key(client.robot), half.encode())      # as if from the backend
        deadline = time.monotonic() + 2
        while (fresh.latest_state() is None or fresh.latest_state().seq != half.seq) and time.monotonic() < deadline:
            time.sleep(0.01)
        assert fresh.latest_state().seq == half.seq and fresh.latest_snapshot() is None
        obs = BackendLink(fresh).sense()
        assert set(obs.boxes) == {"light", "heavy"} and obs.state.seq > real.seq


def test_physics_preset_reaches_the_backend_process(client):
    """``namo-bt sim --physics faithful``: the backend says so in its info, and a pushed box stays on the floor
    (the default contact ERP lets it sink about 5 mm at 10 ms steps)."""
    def sink_after_push(c: BackendClient) -> float:
        c.reset(0)
        _drive(c, Command(0.4, 0.4), 4.0)                      # the base pushes the light box ~0.8 m
        return 0.25 - c.object_poses()["light"].position[2]   # 0.5 m tall: centre at 0.25 m resting

    assert client.info().physics == "default"
    with spawn_backend(demo_scenes.push_test(), timeout=60, extra_args=("--physics", "faithful")) as proc, \
            proc.client() as faithful:
        assert faithful.require_backend(10).physics == "faithful"
        assert sink_after_push(faithful) < 0.0015 < sink_after_push(client)


def test_two_clients_share_one_world(backend, push_scene):
    with backend.client() as other:
        assert other.wait_for_backend(5)
        other.send_command(Command(0.2, 0.2))            # seq 1 for `other`: not stale for anyone
        time.sleep(0.2)
        s = push_scene.step(None, 3)
        assert s.tracks_cmd == (0.2, 0.2)                 # last accepted command wins, whoever sent it
        s = push_scene.step(Command(0.0, 0.0), 3)
        assert s.tracks_cmd == (0.0, 0.0)
        deadline = time.monotonic() + 2
        while (other.latest_state() is None or other.latest_state().seq < s.seq) and time.monotonic() < deadline:
            time.sleep(0.01)
        assert other.latest_state().seq >= s.seq          # the observer sees the states of the shared world


def test_a_client_can_stop_watching_published_states(backend, push_scene):
    """``watch_state(False)``: a stepping client still gets its states from the replies, not from the puts."""
    with backend.client() as observer:
        assert observer.wait_for_backend(5)
        observer.watch_state(False)
        before = observer.latest_state()
        mine = push_scene.step(Command(0.0, 0.0), 2)
        assert push_scene.latest_state().seq == mine.seq   # the stepping client keeps its reply's state
        time.sleep(0.3)
        after = observer.latest_state()
        assert (after.seq if after else None) == (before.seq if before else None)
        observer.watch_state(True)
        time.sleep(0.3)                                    # let the new subscription reach the backend
        s = push_scene.step(None, 2)
        deadline = time.monotonic() + 2
        while (observer.latest_state() is None or observer.latest_state().seq < s.seq) and time.monotonic() < deadline:
            time.sleep(0.01)
        assert observer.latest_state().seq >= s.seq


def test_backend_survives_an_executive_crash(backend, client):
    script = textwrap.dedent(f"""
        import os, signal
        from namo_bt.transport.client import BackendClient
        from namo_bt.transport.messages import Command
        c = BackendClient.connect({backend.endpoint!r})
        assert c.wait_for_backend(10)
        for i in range(20):
            c.step(Command(0.3, 0.3), 3)
        c.send_command(Command(0.3, 0.3))
        os.kill(os.getpid(), signal.SIGKILL)
    """)
    proc = subprocess.run([sys.executable, "-c", script], timeout=60, capture_output=True)
    assert proc.returncode == -signal.SIGKILL, proc.stderr.decode()[-500:]
    assert backend.running()
    s = client.reset(0)
    assert s.base.x == pytest.approx(4.0, abs=1e-6) and s.tracks_cmd == (0.0, 0.0)
    assert client.step(Command(0.1, 0.1), 3).tracks_cmd == (0.1, 0.1)


def test_camera_image_carries_intrinsics_and_pose(push_scene):
    s = push_scene.step(None, 1)
    img = push_scene.request_image()
    assert (img.width, img.height) == (CAMERA.width, CAMERA.height)
    assert img.intrinsics == pytest.approx(CAMERA.intrinsics, abs=0.51)   # renderer's half-pixel principal point
    assert img.time == pytest.approx(s.time)
    cam = [img.T_wc[i][3] for i in range(3)]
    assert cam == pytest.approx([s.base.x + CAMERA.position[0], s.base.y, CAMERA.position[2]], abs=1e-3)
    rgb = img.array()
    assert rgb.shape == (CAMERA.height, CAMERA.width, 3) and rgb.std() > 5   # not a blank frame
    fut = push_scene.request_image_async()
    assert fut.result(timeout=5).width == CAMERA.width


def test_step_async_resolves_without_blocking(push_scene):
    fut = push_scene.step_async(Command(0.1, 0.1), 30)
    state = fut.result(timeout=5)
    assert state.tracks_cmd == (0.1, 0.1)


def test_lockstep_backend_passes_the_conformance_suite(client):
    results = Conformance(client).run()
    failed = [r for r in results if r.status == "FAIL"]
    assert not failed, failed
    assert {r.name for r in results if r.status == "PASS"} >= {"estop", "command_timeout", "bad_scene", "reset"}
    client.reset(0)




def test_tagged_box_shows_its_tag_in_the_camera_image(client):
    import cv2
    from pupil_apriltags import Detector

    scene = demo_scenes.open_floor()
    scene["movable"] = [{"id": "tagged", "center": [4.0, 3.0], "size": [0.6, 0.6, 0.5], "yaw": 180,
                         "tags": {"front": 5, "back": 6}}]       # yaw 180: its front (+x) face looks at the robot
    client.load_scene(scene)
    try:
        img = client.request_image()
        found = Detector(families="tag36h11").detect(cv2.cvtColor(img.array(), cv2.COLOR_RGB2GRAY))
        assert [d.tag_id for d in found] == [5]
    finally:
        client.load_scene(demo_scenes.push_test())
