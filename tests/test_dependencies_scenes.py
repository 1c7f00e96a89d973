"""Dependency expansion end to end on the built-in dependency scenes with the real planner.

Scene 6: o1 occupies the space a robot needs to push the key blocker o2; scene 5: two key blockers, each
with an auxiliary (o1 < o2, o4 < o3). Geometry-only planning fails; with expansion the plan is feasible and the
JSON reports the auxiliary obstacles and dependencies. The LLM provider runs against the loopback server.
"""

from __future__ import annotations

import json
import logging

import pytest
from chat_server import ChatServer, Reply

from namo_bt.cli.main import main
from namo_bt.llm.cache import CachedReasoner
from namo_bt.llm.geometric import GeometricReasoner
from namo_bt.llm.openai_provider import LLMConfig, OpenAIReasoner
from namo_bt.planning.dependencies import DependencyExpander, default_expander
from namo_bt.planning.namo import plan_namo
from namo_bt.scene import load_scene


def selected(plan_json: dict) -> dict:
    assert plan_json["selected"] is not None, plan_json
    return plan_json["hypotheses"][plan_json["selected"]]


def test_scene6_cli_geometry_only_fails_and_expansion_succeeds(tmp_path, monkeypatch):
    for var in ("NAMO_LLM_BASE_URL", "NAMO_LLM_MODEL"):
        monkeypatch.delenv(var, raising=False)
    out = tmp_path / "plan.json"
    assert main(["plan", "paper-scene-6", "--no-dependency-expansion", "-q", "--json", str(out)]) == 1
    geometry_only = json.loads(out.read_text())
    assert geometry_only["selected"] is None
    assert any("o2 cannot be relocated" in (h.get("reason") or "") for h in geometry_only["hypotheses"])

    assert main(["plan", "paper-scene-6", "-q", "--json", str(out)]) == 0
    hyp = selected(json.loads(out.read_text()))
    assert hyp["blockers"] == ["o2"] and hyp["auxiliary"] == ["o1"]
    assert hyp["dependencies"] == [["o1", "o2"]]
    assert [r["obstacle"] for r in hyp["relocations"]] == ["o1", "o2"]  # execution order: o1 first


def test_scene5_two_blockers_each_with_an_auxiliary(tmp_path):
    out = tmp_path / "plan.json"
    assert main(["plan", "paper-scene-5", "--no-dependency-expansion", "-q", "--json", str(out)]) == 1
    assert json.loads(out.read_text())["selected"] is None
    scene = load_scene("paper-scene-5")
    expander = default_expander(use_env=False)
    plan = plan_namo(scene, expander=expander)
    hyp = plan.selected_hypothesis
    assert hyp is not None and hyp.strategy == "namo"
    assert hyp.blockers == ["o2", "o3"]
    assert sorted(hyp.auxiliary) == ["o1", "o4"]
    assert sorted(hyp.dependencies) == [("o1", "o2"), ("o4", "o3")]
    order = [r.obstacle for r in hyp.relocations]
    assert order.index("o1") < order.index("o2") < order.index("o4") < order.index("o3")
    # The expander only runs after direct relocation failed: it did, for both key blockers.
    assert {c.blocker for c in expander.contexts} == {"o2", "o3"}
    assert not plan.hypotheses[0].feasible  # navigation-only


@pytest.fixture
def server():
    srv = ChatServer()
    yield srv
    srv.close()


def llm_expander(srv: ChatServer) -> DependencyExpander:
    provider = OpenAIReasoner(LLMConfig(base_url=srv.base_url, model="loopback", timeout_s=5.0))
    return DependencyExpander([CachedReasoner(provider), GeometricReasoner()])


def test_scene6_llm_proposal_is_verified_and_used(server):
    server.replies = [Reply(json.dumps({"hypotheses": [
        {"auxiliary": ["o1"], "dependencies": [["o1", "o2"]], "rationale": "o1 fills the pushing space"}]}))]
    expander = llm_expander(server)
    plan = plan_namo(load_scene("paper-scene-6"), expander=expander)
    expander.close()
    hyp = plan.selected_hypothesis
    assert hyp is not None and hyp.auxiliary == ["o1"] and hyp.dependencies == [("o1", "o2")]
    accepted = [a for a in expander.attempts if a.reason is None]
    assert accepted and accepted[0].source.startswith("openai:loopback")
    assert len(server.requests) == expander.llm_calls == len({c.digest() for c in expander.contexts})
    prompt = server.requests[0]["body"]["messages"][1]["content"]
    assert "o2" in prompt and "o1" in prompt


def test_scene6_hallucinating_llm_falls_back_to_offline_reasoner(server, caplog):
    server.replies = [Reply(json.dumps({"hypotheses": [{"auxiliary": ["crate9"], "dependencies": []}]}))]
    expander = llm_expander(server)
    with caplog.at_level(logging.WARNING, logger="namo_bt"):
        plan = plan_namo(load_scene("paper-scene-6"), expander=expander)
    expander.close()
    hyp = plan.selected_hypothesis
    assert hyp is not None and hyp.auxiliary == ["o1"]
    assert [a.source for a in expander.attempts if a.reason is None] == ["geometric"]
    assert any("crate9" in r.getMessage() for r in caplog.records)
