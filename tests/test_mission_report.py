"""Pure parts of the mission: report fields and exit codes, trajectory bookkeeping, collisions with fixed."""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

from mission_helpers import TINY

from namo_bt.geometry import Pose2
from namo_bt.report import MissionReport, ObstacleReport
from namo_bt.scene import load_scene
from namo_bt.world_source import Trajectory


def obs(t: float, x: float, y: float = 1.8, yaw: float = 0.0, door=(3.8, 1.8, 0.0)):
    return SimpleNamespace(time=t, base=Pose2(x, y, yaw), boxes={"door": Pose2(*door)})


def report(**kw) -> MissionReport:
    base = dict(scene="s", status="SUCCESS", success=True, reason="", goal=Pose2(5.0, 2.0, math.pi / 2),
                final_robot=Pose2(4.9, 2.0, math.radians(80.0)), sim_time_s=12.0, wall_time_s=3.0)
    base.update(kw)
    return MissionReport(**base)


def test_report_errors_and_json_contract():
    r = report(obstacles=[ObstacleReport("o1", Pose2(1, 1, 0), Pose2(2.0, 1.0, 0.1), Pose2(2.0, 1.03, 0.0))])
    assert abs(r.goal_error_m - 0.1) < 1e-9 and abs(r.goal_error_deg - 10.0) < 1e-6
    data = json.loads(json.dumps(r.to_json()))
    o1 = data["obstacles"]["o1"]
    assert o1["initial"] == [1.0, 1.0, 0.0] and o1["target"] == [2.0, 1.03, 0.0]
    assert abs(o1["error_m"] - 0.03) < 1e-4 and abs(o1["error_deg"] - math.degrees(0.1)) < 1e-3
    assert abs(o1["moved_m"] - 1.0) < 1e-9
    for key in ("success", "goal_error_m", "goal_error_deg", "sim_time_s", "wall_time_s", "hypothesis",
                "contact_switches", "replans", "llm_requests", "llm_fallbacks", "collisions_with_fixed"):
        assert key in data


def test_llm_requests_are_provider_calls_and_fallbacks_are_counted_apart():
    from llm_fixtures import o2_context

    from namo_bt.llm.cache import CachedReasoner
    from namo_bt.planning.dependencies import DependencyExpander, GeometricReasoner, default_expander
    from namo_bt.report import llm_requests

    # no LLM configured: the fallback branch may run, but no request is ever sent
    assert llm_requests(SimpleNamespace(expander=default_expander(None, use_env=False))) == 0
    assert llm_requests(SimpleNamespace(expander=None)) == 0 and llm_requests(None) == 0
    # a counted provider (the offline reasoner in the provider's slot): a cache hit is no request
    provider = CachedReasoner(GeometricReasoner())
    expander = DependencyExpander([provider, GeometricReasoner()])
    provider.propose(o2_context())
    provider.propose(o2_context())
    assert llm_requests(SimpleNamespace(expander=expander)) == 1
    data = report(llm_requests=1, llm_fallbacks=3).to_json()
    assert (data["llm_requests"], data["llm_fallbacks"]) == (1, 3) and "llm_calls" not in data
    assert "LLM fallbacks 3 (1 LLM requests)" in report(llm_requests=1, llm_fallbacks=3).summary()


def test_exit_codes():
    assert report().exit_code == 0
    assert report(success=False, status="FAILURE", reason="push stalled").exit_code == 1
    assert report(success=False, status="PREEMPTED", reason="SIGTERM received: stopping").exit_code == 143
    assert report(success=False, status="PREEMPTED", reason="SIGINT received: stopping").exit_code == 130
    assert report(success=False, status="LIMIT", reason="time limit 5 s reached").exit_code == 1


def test_trajectory_keeps_time_monotonic_across_a_backend_clock_restart():
    traj = Trajectory()
    assert traj.record(obs(0.0, 1.0)) and traj.record(obs(0.5, 1.2))
    assert not traj.record(obs(0.5, 1.2))                     # same instant: no new sample
    assert traj.record(obs(0.0, 1.3))                         # scene reloaded: backend time restarts
    assert traj.record(obs(0.2, 1.4))
    assert traj.times == sorted(traj.times) and len(set(traj.times)) == 4
    assert abs(traj.duration - 0.701) < 1e-9
    assert traj.box_at("door", 3) == Pose2(3.8, 1.8, 0.0)


def test_collisions_with_fixed_count_entries_into_walls():
    scene = load_scene(TINY)                                  # wall_below spans y in [0, 1]
    traj = Trajectory()
    ys = [1.8, 1.6, 1.2, 1.2, 1.6, 1.25, 1.8]                 # footprint half width 0.3: y < 1.28 overlaps
    for i, y in enumerate(ys):
        traj.record(obs(float(i), 1.5, y))
    assert traj.collisions_with_fixed(scene) == 2
    clear = Trajectory()
    for i in range(5):
        clear.record(obs(float(i), 1.0 + 0.4 * i))
    assert clear.collisions_with_fixed(scene) == 0


def test_switch_counter_ignores_a_push_context_left_by_an_earlier_mission_in_the_process():
    """Missions run one after another in one process (tools/bench_mission.py): the recorder's first call,
    before the new tree's blackboard exists, must not count the last mission's contact switches."""
    from types import SimpleNamespace

    import py_trees

    from namo_bt.bt import keys as K
    from namo_bt.mission_hooks import Recorder

    py_trees.blackboard.Blackboard.set(K.PUSH_CONTEXT, SimpleNamespace(task=SimpleNamespace(switches=3)))
    try:
        rec = Recorder(SimpleNamespace(last=None))
        rec()                                   # the mission's first pose: no executive yet
        assert rec.contact_switches == 0
        rec(executive=object())                 # a tick of this mission's tree: its context counts
        assert rec.contact_switches == 3
    finally:
        py_trees.blackboard.Blackboard.clear()
