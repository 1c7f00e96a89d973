"""The real skill leaves inside the mission's trees, against a spawned PyBullet backend over Zenoh.

The ``Relocate`` subtree of ``trees/mission.xml`` (Approach, MakeContact, then per face segment SwitchContact
when the pusher is on another face and PushWithSwitching, then Retreat) runs
with the default registry, where ``namo_bt.skills.robot`` makes the real skills the default
implementations; ``Navigate`` runs from a one-leaf tree. Preempting a running push cancels it and
commands zero track speed.
"""

from __future__ import annotations

import math

import py_trees
import pytest
from namo_bt.skills.link import BackendLink
from namo_bt.skills.push_config import PushConfig

from namo_bt.bt.executive import Executive
from namo_bt.bt.loader import load_tree, load_tree_bytes
from namo_bt.contact import ContactMode
from namo_bt.geometry import Pose2
from namo_bt.nodes import default_registry
from namo_bt.planning.relocation import Relocation
from namo_bt.scene import scene_from_dict
from namo_bt.transport.spawn import spawn_backend

SCENE = {
    "name": "skills-tree-test",
    "bounds": [0.0, 0.0, 10.0, 6.0],
    "robot": {"footprint": [0.9, 0.6], "start": [1.5, 3.0, 0.0], "goal": [8.0, 3.0, 0.0]},
    "fixed": [],
    "movable": [{"id": "o1", "center": [3.0, 3.0], "size": [0.6, 0.6, 0.5], "yaw": 0.0, "mass": 20.0,
                 "friction": 0.5}],
}


@pytest.fixture(scope="module")
def backend():
    with spawn_backend(SCENE, timeout=90) as proc:
        yield proc
        assert proc.running(), proc.log_tail()


@pytest.fixture
def link(backend):
    with backend.client() as client:
        assert client.wait_for_backend(20)
        client.load_scene(SCENE)
        yield BackendLink(client, scene_from_dict(SCENE))


def relocation(target: Pose2) -> Relocation:
    start = Pose2(3.0, 3.0, 0.0)
    return Relocation(obstacle="o1", start=start, target=target, push_path=[start, target],
                      modes=[ContactMode("back", "C")], switches=0, L_o=start.distance_to(target), L_r=0.4,
                      J_man=0.0, approach_pose=Pose2(2.08, 3.0, 0.0), robot_after=Pose2(3.0, 3.0, 0.0))


def executive(tree, link: BackendLink, **blackboard) -> Executive:
    return Executive(tree, robot=link, sleep=lambda _dt: None, period_s=0.0, blackboard=blackboard)


def test_real_skills_are_the_registry_defaults():
    registry = default_registry()
    for node in ("Approach", "MakeContact", "PushWithSwitching", "SwitchContact", "Retreat", "Navigate"):
        assert registry.defaults[node] == "robot", node
        assert "scripted" in registry.implementation_names(node)
    for node in ("ObserveWorld", "WorldConsistent"):                   # one each, over the world source
        assert registry.defaults[node] == "observe", node
        assert registry.implementation_names(node) == ["observe", "instant", "failure", "scripted"]


def test_relocate_subtree_pushes_the_box_to_its_target_and_retreats(link):
    target = Pose2(4.2, 3.0, 0.0)
    tree = load_tree("mission", default_registry(), main_tree="Relocate")
    ex = executive(tree, link, relocation=relocation(target), contact_mode=None)
    outcome = ex.run(max_ticks=3000)
    assert outcome.success, outcome
    box = link.sense().boxes["o1"]
    assert box.distance_to(target) <= 0.08, box
    assert abs(math.degrees(box.yaw - target.yaw)) <= 6.0, box
    import py_trees

    assert py_trees.blackboard.Blackboard.get("contact_mode") is None       # cleared by Retreat
    robot = link.sense()
    assert "o1" not in robot.state.contacts
    assert py_trees.blackboard.Blackboard.get("push_context").task.box_id == "o1"


def test_relocate_subtree_switches_contact_between_planned_segments_as_a_tree_visit(link):
    # a planned corner: 1.0 m from the back face, then 0.8 m sideways (+y) from the right face
    start = Pose2(3.0, 3.0, 0.0)
    path = [start] + [Pose2(3.0 + 0.2 * k, 3.0, 0.0) for k in range(1, 6)] + \
        [Pose2(4.0, 3.0 + 0.2 * k, 0.0) for k in range(1, 5)]
    modes = [ContactMode("back", "C")] * 5 + [ContactMode("right", "C")] * 4
    reloc = Relocation(obstacle="o1", start=start, target=path[-1], push_path=path, modes=modes, switches=1,
                       L_o=1.8, L_r=0.4, J_man=0.0, approach_pose=Pose2(2.08, 3.0, 0.0), robot_after=path[-1])
    link.push_config = PushConfig(async_planning=False)          # lock-step and reproducible
    tree = load_tree("mission", default_registry(), main_tree="Relocate")
    ex = executive(tree, link, relocation=reloc, contact_mode=None)
    outcome = ex.run(max_ticks=6000)
    assert outcome.success, (outcome, py_trees.blackboard.Blackboard.get("push_context").task.log)
    visits = tree.guard.activations
    assert visits.count("SwitchContact") == 1 and visits.count("Push") == 2, visits
    assert visits.index("Push") < visits.index("SwitchContact") < len(visits) - 1 - visits[::-1].index("Push")
    assert py_trees.blackboard.Blackboard.get("push_context").task.switches == 1
    box = link.sense().boxes["o1"]
    assert box.distance_to(path[-1]) <= 0.08, box


ONLINE_TREE = b"""<?xml version="1.0"?>
<root BTCPP_format="4" main_tree_to_execute="Online">
  <BehaviorTree ID="Online">
    <Sequence name="ContactThenPush">
      <Approach name="Approach" relocation="{relocation}"/>
      <MakeContact name="MakeContact" relocation="{relocation}" contact_mode="{contact_mode}"/>
      <PushWithSwitching name="Push" relocation="{relocation}" contact_mode="{contact_mode}"
                         position_tolerance_m="0.10" yaw_tolerance_deg="10"/>
    </Sequence>
  </BehaviorTree>
</root>
"""


def test_an_online_switch_inside_the_push_leaf_is_written_to_contact_mode(link):
    # no planned segments (one mode for two path poses names only the face to start on): the push leaf,
    # here without a segment (the whole relocation), selects faces online. A target 1.2 m to the left of
    # the box, pushed from behind, needs a switch to the right face (test_pushing_skills' side push)
    start, target = Pose2(3.0, 3.0, 0.0), Pose2(3.0, 4.2, 0.0)
    path = [start, Pose2(3.0, 3.6, 0.0), target]
    reloc = Relocation(obstacle="o1", start=start, target=target, push_path=path, modes=[ContactMode("back", "C")],
                       switches=0, L_o=1.2, L_r=0.4, J_man=0.0, approach_pose=Pose2(2.08, 3.0, 0.0),
                       robot_after=target)
    link.push_config = PushConfig(async_planning=False)          # lock-step and reproducible
    tree = load_tree_bytes(ONLINE_TREE, "online.xml", default_registry())
    push = tree.find("Push")[0].behaviour
    written = []

    def record(executive) -> None:      # contact_mode as the blackboard holds it while the push runs
        mode = py_trees.blackboard.Blackboard.get("contact_mode")
        if push.status.name == "RUNNING" and (not written or written[-1] != mode):
            written.append(mode)

    ex = Executive(tree, robot=link, sleep=lambda _dt: None, period_s=0.0, hooks=[record],
                   blackboard={"relocation": reloc, "contact_mode": None})
    outcome = ex.run(max_ticks=8000)
    task = py_trees.blackboard.Blackboard.get("push_context").task
    assert outcome.success, (outcome, task.log)
    switches = [line for line in task.log if " switch " in line]
    assert task.switches == len(switches) >= 1, task.log
    assert len(written) == len(switches) + 1, written     # the first face, then each face reached online
    assert [m.face for m in written[1:]] == [line.split(" -> ")[1].split("/")[0] for line in switches]


def test_preempting_a_push_cancels_it_and_stops_the_tracks(link):
    tree = load_tree("mission", default_registry(), main_tree="Relocate")
    ex = executive(tree, link, relocation=relocation(Pose2(5.0, 3.0, 0.0)), contact_mode=None)
    pushing = False
    for _ in range(1500):
        ex.tick()
        node = tree.find("Push")[0].behaviour
        if node.status.name == "RUNNING" and link.last is not None and link.last.state.tracks_cmd[0] > 0.05:
            pushing = True
            break
    assert pushing, "the push never started"
    ex.preempt("test")
    outcome = ex.run(max_ticks=5)
    assert outcome.status == "PREEMPTED"
    state = link.client.latest_state()
    assert state.tracks_cmd == (0.0, 0.0), state.tracks_cmd


NAV_TREE = b"""<?xml version="1.0"?>
<root BTCPP_format="4" main_tree_to_execute="Nav">
  <BehaviorTree ID="Nav">
    <Navigate name="Navigate" route="{route}" goal="{goal}" position_tolerance_m="0.10" yaw_tolerance_deg="10"/>
  </BehaviorTree>
</root>
"""


def test_navigate_drives_around_the_box_to_the_goal(link):
    goal = Pose2(4.6, 3.0, 0.0)                      # straight through the box: the path must go around it
    tree = load_tree_bytes(NAV_TREE, "nav.xml", default_registry())
    ex = executive(tree, link, route=[], goal=goal)
    outcome = ex.run(max_ticks=3000)
    assert outcome.success, outcome
    obs = link.sense()
    assert obs.base.distance_to(goal) <= 0.10
    assert obs.boxes["o1"].distance_to(Pose2(3.0, 3.0)) < 0.05, "navigation pushed the box"


SWITCH_TREE = b"""<?xml version="1.0"?>
<root BTCPP_format="4" main_tree_to_execute="Switch">
  <BehaviorTree ID="Switch">
    <Sequence name="ContactThenSwitch">
      <Approach name="Approach" relocation="{relocation}"/>
      <MakeContact name="MakeContact" relocation="{relocation}" contact_mode="{contact_mode}"/>
      <SwitchContact name="SwitchContact" relocation="{relocation}" contact_mode="{contact_mode}"/>
    </Sequence>
  </BehaviorTree>
</root>
"""


def test_switch_contact_leaf_moves_the_pad_to_the_next_planned_face_without_touching_the_box(link):
    reloc = relocation(Pose2(3.0, 4.2, 0.0))
    reloc.modes = [ContactMode("back", "C"), ContactMode("right", "C")]
    tree = load_tree_bytes(SWITCH_TREE, "switch.xml", default_registry())
    ex = executive(tree, link, relocation=reloc, contact_mode=None)
    outcome = ex.run(max_ticks=3000)
    assert outcome.success, outcome
    import py_trees

    assert py_trees.blackboard.Blackboard.get("contact_mode") == ContactMode("right", "C")
    obs = link.sense()
    assert "o1" in obs.state.contacts
    box = obs.boxes["o1"]
    assert box.distance_to(Pose2(3.0, 3.0)) < 0.10, box
    # the base now faces the right face (+y in the world for an unrotated box)
    assert abs(math.degrees(obs.base.yaw) - 90.0) < 15.0, obs.base
