"""A key blocker that cannot be relocated: when nothing is feasible, the planner routes round it.

The reference paths run with every movable removed, so their route may cross a box that no push can clear
while a free way passes beside it; and when a single doorway leads on, the alternative reference paths
(a wall along the previous ones) find nothing. Here the box ``u`` beyond the doorway is declared
unrelocatable (the relocation stage is swapped for one that refuses it and plans every other list for
real), as a box in a cluttered corner of a large room is (generated scene large_room-11000)."""

from __future__ import annotations

from namo_bt.geometry import footprint_polygon
from namo_bt.planning import stages
from namo_bt.planning.namo import plan_namo
from namo_bt.planning.sequence import RelocationFailure
from namo_bt.scene import scene_from_dict

SCENE = {
    "name": "doorway-then-stuck-box", "bounds": [0, 0, 11, 7],
    "robot": {"footprint": [0.9, 0.6], "start": [1.5, 3.5, 0], "goal": [9.5, 3.5, 0]},
    "fixed": [{"id": "wall_s", "center": [4.0, 1.4], "size": [0.2, 2.8]},
              {"id": "wall_n", "center": [4.0, 5.6], "size": [0.2, 2.8]}],
    "movable": [{"id": "door", "center": [4.0, 3.5], "size": [0.6, 1.35, 0.5]},
                {"id": "u", "center": [6.8, 3.5], "size": [0.9, 0.9, 0.5]}],
}


def test_a_route_round_a_box_that_cannot_be_relocated(monkeypatch):
    real = stages.relocate_blockers

    def refuse_u(world, blockers, ctx, **kw):
        if "u" in blockers:
            return RelocationFailure("key blocker u cannot be relocated (swapped stage)", blocker="u",
                                     blockers=list(blockers))
        return real(world, blockers, ctx, **kw)

    monkeypatch.setattr(stages, "relocate_blockers", refuse_u)
    scene = scene_from_dict(SCENE)
    plan = plan_namo(scene)
    failed = [h for h in plan.hypotheses if h.strategy == "namo" and not h.feasible]
    assert failed and "u" in failed[0].blockers                  # the route through u came first
    assert plan.selected is not None
    chosen = plan.hypotheses[plan.selected]
    assert chosen.strategy == "namo" and chosen.blockers == ["door"]
    u = scene.movable_by_id("u").polygon
    assert not any(footprint_polygon(p, scene.robot.footprint).intersects(u) for p in chosen.route)
