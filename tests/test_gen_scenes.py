"""tools/gen_scenes.py: every family generates valid, deterministic scenes whose witness checks (no planning)."""

from __future__ import annotations

import functools
import sys
from pathlib import Path

import pytest
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))

import gen_scenes as gs  # noqa: E402

from namo_bt.scene import SceneError, load_scene, scene_from_dict  # noqa: E402

SEEDS = (0, 1, 2)
#: namo_bt.scene validates all box pairs (seconds for 100+ boxes), so the tests use small large rooms;
#: the family's default draw (10-200 boxes) is checked once, by the generator's own fast validation.
PARAMS = {"large_room": [{"n_boxes": 12, "size": 16.0}, {"n_boxes": 20, "size": 22.0},
                              {"n_boxes": 30, "size": 30.0}]}


@functools.cache
def generated(family: str, seed: int, params: tuple | None = None) -> gs.Generated:
    """One generation per (family, seed, params) for the whole module (default params: :data:`PARAMS`)."""
    if params is None:
        options = PARAMS.get(family)
        params = tuple(sorted(options[seed % len(options)].items())) if options else ()
    return gs.generate_detailed(family, seed, validate=False, **dict(params))


@pytest.mark.parametrize("family", list(gs.FAMILIES))
def test_family_loads_and_validates(family: str, tmp_path: Path) -> None:
    for seed in SEEDS:
        g = generated(family, seed)
        assert g.scene["name"].startswith(f"{family}-{seed}")
        path = gs.write_scene(g.scene, tmp_path)
        try:
            scene = load_scene(path)
        except SceneError as exc:
            # the one known rejection: a box standing on the goal (issue 16, cause 6)
            assert g.goal_box is not None and gs.goal_box_rejection(g.scene, g.goal_box), str(exc)
            rest = dict(g.scene, movable=[m for m in g.scene["movable"] if m["id"] != g.goal_box])
            scene_from_dict(rest)
            continue
        assert scene.robot.footprint == gs.FOOTPRINT
        assert len(scene.movable) == len(g.scene["movable"])


@pytest.mark.parametrize("family", list(gs.FAMILIES))
def test_witness_holds(family: str) -> None:
    for seed in SEEDS:
        g = generated(family, seed)
        assert gs.quick_problems(g.scene, g.goal_box) == []
        witness = gs.parse_witness(g.scene["description"])
        assert [p.box for p in witness.pushes] == [p.box for p in g.witness.pushes]
        check = gs.check_witness(g.scene, witness)
        assert check.ok, f"{g.name}: {check.stage}: {check.reason}"
        assert g.blocked or family == "detour", f"{g.name} has a route without pushing"
        assert witness.pushes, g.name
        assert not set(g.witness.distractors) & {p.box for p in witness.pushes}, g.name


def test_detour_is_solvable_both_ways() -> None:
    for seed in SEEDS:
        g = generated("detour", seed)
        assert g.witness.also_without_push
        assert gs.check_witness(g.scene, gs.Witness(lanes=g.witness.lanes)).ok


@pytest.mark.parametrize("family", list(gs.FAMILIES))
def test_deterministic_and_seed_dependent(family: str) -> None:
    again = gs.generate_detailed(family, 0, validate=False, **dict(PARAMS.get(family, [{}])[0]))
    assert yaml.safe_dump(again.scene) == yaml.safe_dump(generated(family, 0).scene)
    assert generated(family, 0).scene != generated(family, 1).scene


def test_large_room_default_draw() -> None:
    g = generated("large_room", 0, ())
    assert 10 <= len(g.scene["movable"]) - 1 <= 200 and g.blocked
    assert gs.quick_problems(g.scene) == []
    assert gs.check_witness(g.scene, gs.parse_witness(g.scene["description"])).ok


def test_broken_witness_is_caught() -> None:
    g = generated("doorway_tight", 0)
    push = g.witness.pushes[0]
    none = gs.check_witness(g.scene, gs.Witness(lanes=g.witness.lanes))
    short = gs.check_witness(g.scene, g.witness.with_distance(0, 0.1))
    wrong = gs.check_witness(g.scene, gs.Witness((gs.Push(push.box, push.direction_deg + 180, 1.5),)))
    assert not none.ok and not short.ok and not wrong.ok


def test_large_room_scale_parameters() -> None:
    g = generated("large_room", 0, (("n_boxes", 40), ("size", 30.0)))
    assert g.scene["bounds"][2:] == [30.0, 30.0]
    assert len(g.scene["movable"]) == 41                     # the doorway box + 40 scattered
    assert g.name == "large_room-0-nboxes40-size30"


def test_cli_writes_one_file_per_scene(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert gs.main(["--out", str(tmp_path), "--families", "doorway_tight,goal_covered", "--per-family", "1"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["doorway_tight-0.yaml", "goal_covered-0.yaml"]
    assert len(capsys.readouterr().out.strip().splitlines()) == 2


def test_a_push_needs_room_for_the_pre_contact_pose() -> None:
    """A push pose with turning room but no room for the pre-contact pose behind it (the planner makes
    contact driving in from ``PUSH_STANDOFF`` behind) is no witness; with that room it is
    (goal_covered-16008: the robot's contact pose fitted between the box and the wall, its pre-contact pose not)."""
    def scene(box_x: float) -> dict:
        return {"name": "standoff", "bounds": [0.0, 0.0, 6.0, 6.0],
                "robot": {"footprint": list(gs.FOOTPRINT), "start": [3.0, 5.0, 0.0], "goal": [5.0, 1.0, 0.0]},
                "fixed": [], "movable": [{"id": "b", "center": [box_x, 3.0], "size": [1.0, 1.0, 0.5], "yaw": 0.0}]}
    witness = gs.Witness(pushes=(gs.Push("b", 0.0, 1.0),))
    pose_x = gs.TURN_RADIUS + 0.07                # the robot could turn right at its push pose
    tight = scene(pose_x + gs.PUSH_BACKOFF + 0.5)
    assert gs.push_pose(gs.World(tight), witness.pushes[0])[0] == pytest.approx(pose_x)
    res = gs.check_witness(tight, witness)
    assert not res.ok and res.reason == "no turning spot behind the pre-contact pose"
    assert gs.check_witness(scene(pose_x + gs.PUSH_STANDOFF + gs.PUSH_BACKOFF + 0.5), witness).ok


def test_an_off_centre_push_needs_a_wall_that_holds_the_box_on_the_side_it_turns_to() -> None:
    """against_wall-21000 (before): the witness pushed a box standing in front of a doorway north, off-centre
    away from the wall, so its front swings west, over the doorway, where nothing holds it (in PyBullet it
    turned 90 deg in 1.4 m). Pushed south the same way, the wall below the doorway holds it (it slid 1.2 m,
    turning 5.6 deg); a centred push needs no wall."""
    scene = {"name": "slide", "bounds": [0.0, 0.0, 11.4, 8.2],
             "robot": {"footprint": list(gs.FOOTPRINT), "start": [9.1, 5.6, 0.0], "goal": [3.9, 7.4, 0.0]},
             "fixed": [{"id": "wall_n", "center": [5.385, 6.088], "size": [0.206, 4.272], "yaw": 0.0},
                       {"id": "wall_s", "center": [5.385, 1.407], "size": [0.206, 2.815], "yaw": 0.0}],
             "movable": [{"id": "b", "center": [5.925, 3.177], "size": [0.869, 0.842, 0.75], "yaw": 0.0}]}
    world = gs.World(scene)
    north = gs.Push("b", 90.0, 1.4, -0.2637)       # robot line east of the centre: the front swings west
    south = gs.Push("b", -90.0, 0.9, 0.2637)       # left of -y is +x: the same line, the front swings west
    assert not gs.held_while_pushed(world, north)
    assert gs.held_while_pushed(world, south)
    assert not gs.held_while_pushed(world, gs.Push("b", -90.0, 0.9, -0.2637))   # front swings east: no wall
    res = gs.check_witness(scene, gs.Witness(pushes=(north,)))
    assert not res.ok and "no wall holds it" in res.reason


def test_the_nudge_family_stub_stops_the_box_soon_after_the_push_that_opens_the_doorway() -> None:
    for seed in SEEDS:
        g = generated("nudge", seed)
        (push,) = g.witness.pushes
        assert push.box == "nudge_box" and push.distance < 0.6
        # the witness's slide opens the doorway; a push 10 cm longer runs the box into the stub
        longer = g.witness.with_distance(0, push.distance + 0.1)
        check = gs.check_witness(g.scene, longer)
        assert not check.ok and check.reason == "box sweep hits an obstacle", (g.name, check)


def test_a_smaller_robot_replaces_the_default_one_and_a_larger_one_is_refused(tmp_path: Path) -> None:
    g = generated("doorway_tight", 0)
    small = gs.with_robot(g.scene, (0.7, 0.5))
    assert small["robot"]["footprint"] == [0.7, 0.5]
    assert small["name"] == f"{g.scene['name']}-robot0.7x0.5"
    assert small["robot"]["start"] == g.scene["robot"]["start"]
    assert g.scene["robot"]["footprint"] == list(gs.FOOTPRINT)        # the generated scene is not changed
    load_scene(gs.write_scene(small, tmp_path))
    with pytest.raises(ValueError, match="no larger than 0.9 x 0.6"):
        gs.with_robot(g.scene, (1.0, 0.6))
    with pytest.raises(ValueError):
        gs.with_robot(g.scene, (0.9, 0.0))
    assert gs.parse_footprint("0.7,0.5") == (0.7, 0.5)
