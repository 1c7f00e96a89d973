"""Built-in scenes reproduce the decisions of the paper's Table I, and every selected plan passes an
independent re-check with shapely (not the planner's own grid): relocated boxes and push paths overlap
nothing, the route is collision-free for the footprint in the world after the relocations, and the costs
add up (J_total = w_n J_nav + w_m J_man, J_nav = route length, J_man = alpha L_o + beta N_sw + gamma L_r)."""

from __future__ import annotations

import json
import math

import pytest

from namo_bt.cli.main import main
from namo_bt.geometry import footprint_polygon, wrap_angle
from namo_bt.planning.namo import NamoPlan, plan_namo
from namo_bt.scene import Scene, load_scene

TOUCH = 1e-6   # overlap area (m^2) that still counts as touching


@pytest.fixture(scope="module")
def plans() -> dict[str, NamoPlan]:
    cache: dict[str, NamoPlan] = {}

    def get(name: str) -> NamoPlan:
        if name not in cache:
            cache[name] = plan_namo(load_scene(name), seed=0)
        return cache[name]

    return get   # type: ignore[return-value]


def _obstacles(world: Scene, skip: str | None = None) -> list[tuple[str, object]]:
    out = [(f.id, f.polygon) for f in world.fixed]
    out += [(m.id, m.polygon) for m in world.movable if m.id != skip]
    return out


def recheck(plan: NamoPlan) -> None:
    """Independent verification of the selected hypothesis."""
    scene = plan.scene
    hyp = plan.selected_hypothesis
    assert hyp is not None and hyp.feasible
    pl = scene.planner
    bounds = scene.bounds_polygon.buffer(1e-9)
    world = scene
    j_man = 0.0
    for rel in hyp.relocations:
        box = world.movable_by_id(rel.obstacle)
        assert rel.push_path[0] == box.pose, "push path starts at the box's current pose"
        assert rel.push_path[-1] == rel.target
        assert len(rel.modes) == len(rel.push_path) - 1
        for q in rel.push_path[1:]:
            poly = box.polygon_at(q)
            assert bounds.contains(poly), f"{rel.obstacle} leaves the map at {q}"
            for oid, obst in _obstacles(world, skip=rel.obstacle):
                assert poly.intersection(obst).area <= TOUCH, f"{rel.obstacle} at {q} overlaps {oid}"
        expect = pl.alpha * rel.L_o + pl.beta * rel.switches + pl.gamma * rel.L_r
        assert rel.J_man == pytest.approx(expect, abs=1e-6)
        l_o = sum(a.distance_to(b) for a, b in zip(rel.push_path, rel.push_path[1:], strict=False))
        assert rel.L_o == pytest.approx(l_o, abs=1e-6)
        assert rel.switches == sum(1 for a, b in zip(rel.modes, rel.modes[1:], strict=False) if a != b)
        j_man += rel.J_man
        world = world.with_movable_pose(rel.obstacle, rel.target)
    # relocated boxes overlap nothing in the final world
    for m in world.movable:
        assert bounds.contains(m.polygon)
        for oid, obst in _obstacles(world, skip=m.id):
            assert m.polygon.intersection(obst).area <= TOUCH, f"{m.id} overlaps {oid} after relocation"
    # route: from start to goal, dense, collision-free for the footprint in the final world
    route = hyp.route
    assert route[0].distance_to(scene.robot.start) < 1e-6
    assert route[-1].distance_to(scene.robot.goal) < 1e-6
    assert abs(wrap_angle(route[-1].yaw - scene.robot.goal.yaw)) < 1e-6
    for a, b in zip(route, route[1:], strict=False):
        assert a.distance_to(b) <= 0.25 + 1e-6
        assert abs(wrap_angle(b.yaw - a.yaw)) <= math.radians(15.0) + 1e-6
    obstacles = _obstacles(world)
    for p in route:
        fp = footprint_polygon(p, scene.robot.footprint)
        assert bounds.contains(fp), f"route pose {p} leaves the map"
        for oid, obst in obstacles:
            assert fp.intersection(obst).area <= TOUCH, f"route pose {p.as_deg_list()} hits {oid}"
    j_nav = sum(a.distance_to(b) for a, b in zip(route, route[1:], strict=False))
    assert hyp.J_nav == pytest.approx(j_nav, abs=1e-6)
    assert hyp.J_man == pytest.approx(j_man, abs=1e-6)
    assert hyp.J_total == pytest.approx(pl.w_nav * hyp.J_nav + pl.w_man * hyp.J_man, abs=1e-6)
    # the selection of Eq. 3
    feasible = [h.J_total for h in plan.hypotheses if h.feasible]
    assert hyp.J_total == pytest.approx(min(feasible))


def by_label(plan: NamoPlan, label: str):
    return next(h for h in plan.hypotheses if h.label == label)


def test_scene1_no_navigation_path_two_key_blockers_relocated(plans):
    plan = plans("paper-scene-1")
    assert not by_label(plan, "navigation-only").feasible
    sel = plan.selected_hypothesis
    assert sel.strategy == "namo"
    assert sorted(sel.blockers) == ["o1", "o2"]
    assert [r.obstacle for r in sel.relocations] == ["o1", "o2"]   # the order the route meets them
    recheck(plan)


@pytest.fixture(scope="module")
def full_plans() -> dict[str, NamoPlan]:
    """Plans with every hypothesis expanded (prune=False): Table I reports the cost of each."""
    cache: dict[str, NamoPlan] = {}

    def get(name: str) -> NamoPlan:
        if name not in cache:
            cache[name] = plan_namo(load_scene(name), seed=0, prune=False)
        return cache[name]

    return get   # type: ignore[return-value]


def same_selection(pruned: NamoPlan, full: NamoPlan) -> None:
    """Pruning changes the work, never the selected plan."""
    a, b = pruned.selected_hypothesis, full.selected_hypothesis
    assert a is not None and b is not None
    assert (a.label, a.strategy, a.J_total) == (b.label, b.strategy, b.J_total)
    assert [(r.obstacle, r.target) for r in a.relocations] == [(r.obstacle, r.target) for r in b.relocations]


def test_scene2_two_namo_alternatives_cheaper_short_corridor_chosen(plans, full_plans):
    plan = full_plans("paper-scene-2")
    same_selection(plans("paper-scene-2"), plan)
    assert not by_label(plan, "navigation-only").feasible
    a, b = by_label(plan, "NAMO-A"), by_label(plan, "NAMO-B")
    assert a.feasible and b.feasible
    assert a.blockers == ["o2"] and b.blockers == ["o1"]
    assert a.J_nav < b.J_nav                     # A is the shorter route ...
    assert a.relocations[0].switches >= 1        # ... with a compound relocation of o2
    assert plan.selected_hypothesis is a and a.J_total < b.J_total
    recheck(plan)


def test_scene3_detour_cheaper_than_interaction(plans, full_plans):
    plan = full_plans("paper-scene-3")
    same_selection(plans("paper-scene-3"), plan)
    nav, namo = by_label(plan, "navigation-only"), by_label(plan, "NAMO")
    assert nav.feasible and namo.feasible
    assert namo.blockers == ["o2"] and namo.J_nav < nav.J_nav
    assert plan.selected_hypothesis is nav
    recheck(plan)


def test_scene4_short_relocation_cheaper_than_detour(plans):
    plan = plans("paper-scene-4")
    nav, namo = by_label(plan, "navigation-only"), by_label(plan, "NAMO")
    assert nav.feasible and namo.feasible
    assert plan.selected_hypothesis is namo and namo.blockers == ["o2"]
    assert namo.relocations[0].L_o < 2.0
    recheck(plan)


def test_l_corridor_door_open_is_navigation_only(plans):
    plan = plans("l-corridor-door-open")
    assert plan.selected_hypothesis.strategy == "navigation-only"
    assert len(plan.hypotheses) == 1     # the box is off every reference corridor: no NAMO hypothesis
    recheck(plan)


def test_l_corridor_door_closed_is_a_short_push(plans):
    plan = plans("l-corridor-door-closed")
    assert not by_label(plan, "navigation-only").feasible
    sel = plan.selected_hypothesis
    assert sel.blockers == ["door"] and len(sel.relocations) == 1
    assert sel.relocations[0].L_o < 2.0
    recheck(plan)


def test_same_seed_same_plan():
    a = plan_namo(load_scene("l-corridor-door-open"), seed=3).to_json()
    b = plan_namo(load_scene("l-corridor-door-open"), seed=3).to_json()
    a.pop("timing_s")
    b.pop("timing_s")
    assert a == b


def test_cli_plan_contract(tmp_path, capsys):
    out_json, out_png = tmp_path / "plan.json", tmp_path / "plan.png"
    rc = main(["plan", "l-corridor-door-closed", "--json", str(out_json), "--plot", str(out_png),
               "--no-dependency-expansion", "--quiet"])
    assert rc == 0
    stdout = capsys.readouterr().out
    assert "navigation-only" in stdout and "NAMO" in stdout and "selected: NAMO" in stdout
    data = json.loads(out_json.read_text())
    assert set(data) == {"scene", "selected", "hypotheses", "timing_s", "config", "config_file"}
    assert data["config_file"] is None and data["config"]["planner"]["safety_margin"] > 0
    assert data["scene"] == "l-corridor-door-closed" and data["selected"] == 1
    nav, namo = data["hypotheses"]
    assert nav["feasible"] is False and nav["J_nav"] is None and nav["J_total"] is None and nav["reason"]
    assert namo["strategy"] == "namo" and namo["feasible"] is True
    assert {"label", "J_nav", "J_man", "J_total", "route", "blockers", "auxiliary", "dependencies",
            "relocations"} <= set(namo)
    rel = namo["relocations"][0]
    assert set(rel) == {"obstacle", "from", "target", "push_path", "modes", "switches", "L_o", "L_r", "J_man"}
    assert rel["modes"][0][0] in ("front", "back", "left", "right") and rel["modes"][0][1] in ("L", "C", "R")
    assert namo["route"][0] == [1.2, 1.8, 0.0] and namo["route"][-1] == [8.7, 8.8, 90.0]
    assert "total" in data["timing_s"]
    assert out_png.stat().st_size > 10_000 and out_png.read_bytes()[:4] == b"\x89PNG"


def test_cli_exit_code_1_when_nothing_is_feasible(tmp_path, capsys):
    scene = tmp_path / "walled.yaml"
    scene.write_text(
        "name: walled\nbounds: [0, 0, 8, 4]\n"
        "robot: {footprint: [0.9, 0.6], start: [1.0, 2.0, 0], goal: [7.0, 2.0, 0]}\n"
        "fixed:\n  - {id: wall, center: [4.0, 2.0], size: [0.2, 4.0]}\n")
    rc = main(["plan", str(scene), "--quiet"])
    assert rc == 1
    assert "no feasible hypothesis" in capsys.readouterr().out


def test_route_density_contract_holds_for_ompl_backend():
    plan = plan_namo(load_scene("l-corridor-door-open"), planner="ompl", seed=1)
    recheck(plan)
    assert plan.selected_hypothesis.J_nav == pytest.approx(
        sum(a.distance_to(b) for a, b in zip(plan.selected_hypothesis.route, plan.selected_hypothesis.route[1:], strict=False)))

