"""`namo-bt run --perception apriltag --connect`: box poses from tags in rendered camera images of an already
running backend (the mission loads its scene there), replanning when a box
moved unexpectedly (here: the simulator reloads the scene mid-approach with the box 0.5 m further into the
niche, which opens a detour: the replan drives around it instead of pushing)."""

from __future__ import annotations

from mission_helpers import TAGS

from namo_bt.bt.snapshot import read_log, replay_states
from namo_bt.geometry import Pose2
from namo_bt.mission import Mission, MissionConfig
from namo_bt.scene import load_scene
from namo_bt.transport.spawn import spawn_backend

MOVED = Pose2(4.3, 1.8, 0.0)


def test_apriltag_world_model_and_replan_when_box_moved(tmp_path):
    holder: dict = {}

    def move_box_during_approach(executive):
        mission = holder["mission"]
        if "moved" not in holder and mission.sim_time() > 1.0:
            robot = mission.link.last.base
            moved = load_scene(TAGS).with_movable_pose("door", MOVED).with_robot(start=robot)
            mission.session.client.load_scene(moved)  # someone moved the box (and nobody told the robot)
            holder["moved"] = robot

    with spawn_backend("l-corridor-door-open") as backend:          # some other scene is loaded there
        mission = Mission(MissionConfig(scene=TAGS, out_dir=tmp_path, perception="apriltag", quiet=True,
                                        connect=backend.endpoint, animation=False, timeout_s=300,
                                        hooks=[move_box_during_approach]))
        holder["mission"] = mission
        report = mission.run()
        assert backend.running()                   # a backend we connected to is not ours to stop
    assert "moved" in holder
    assert report.success, report.reason
    assert report.replans >= 1 and report.plans >= 2
    assert mission.source.frames >= 3                                   # images were really used

    header, ticks = read_log(tmp_path / "tree.jsonl")
    states = list(replay_states(header, ticks))
    deviation = next(s.blackboard["last_deviation"] for s in states if "last_deviation" in s.blackboard)
    assert "door" in deviation and "AprilTag" in deviation
    worlds = [t["bb"]["world"] for t in ticks if "world" in t["bb"]]
    first, later = (Pose2.from_deg(*worlds[0]["objects"]["door"]), Pose2.from_deg(*worlds[-1]["objects"]["door"]))
    assert 1e-4 < first.distance_to(Pose2(3.8, 1.8, 0.0)) < 0.05        # perceived, not copied from the file
    assert later.distance_to(MOVED) < 0.05                              # the replan saw the moved box
    assert report.hypothesis["strategy"] == "navigation-only"           # the replan's choice
    door = {o.id: o for o in report.obstacles}["door"]
    assert door.final.distance_to(MOVED) < 0.05                         # left where it was moved to
