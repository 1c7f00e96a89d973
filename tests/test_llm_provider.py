"""The OpenAI-compatible provider against a real loopback chat-completions server, good and bad replies."""

from __future__ import annotations

import json
import logging
import socket

import pytest
from chat_server import ChatServer, Reply
from llm_fixtures import Result, o2_context, o2_rejections, scene

from namo_bt.geometry import Pose2
from namo_bt.llm.cache import CachedReasoner
from namo_bt.llm.geometric import GeometricReasoner
from namo_bt.llm.openai_provider import LLMConfig, OpenAIReasoner
from namo_bt.llm.reasoner import ProposalError, ReasonerError
from namo_bt.planning.dependencies import DependencyExpander

GOOD = json.dumps({"hypotheses": [{"auxiliary": ["o3"], "dependencies": [["o3", "o2"]], "rationale": "test"}]})


@pytest.fixture
def server():
    srv = ChatServer()
    yield srv
    srv.close()


def reasoner_for(srv: ChatServer, timeout_s: float = 5.0) -> OpenAIReasoner:
    return OpenAIReasoner(LLMConfig(base_url=srv.base_url, model="test-model", api_key="k123", timeout_s=timeout_s))


def test_good_reply_is_parsed_and_request_follows_protocol(server):
    server.replies = [Reply(GOOD)]
    r = reasoner_for(server)
    reply = r.propose(o2_context())
    r.close()
    assert [h.auxiliary for h in reply.hypotheses] == [("o3",)]
    req = server.requests[0]
    assert req["path"] == "/v1/chat/completions" and req["authorization"] == "Bearer k123"
    assert req["body"]["model"] == "test-model" and req["body"]["messages"][0]["role"] == "system"
    assert "o2" in req["body"]["messages"][1]["content"]


BAD_REPLIES = [
    (Reply('{"hypotheses": [{"auxiliary": ["o1"], '), ProposalError, "malformed JSON"),
    (Reply('{"answer": "move o1"}'), ProposalError, "schema"),
    (Reply('{"hypotheses": [{"auxiliary": ["o7"], "dependencies": [["o7", "o2"]]}]}'), ProposalError, "unknown"),
    (Reply('{"hypotheses": [{"auxiliary": ["o1", "o3"], "dependencies": [["o1", "o3"], ["o3", "o1"]]}]}'),
     ProposalError, "cycle"),
    (Reply('{"hypotheses": [{"auxiliary": ["o2"], "dependencies": [["o2", "o2"]]}]}'), ProposalError,
     "own auxiliary"),
    (Reply(""), ProposalError, "empty answer"),
    (Reply(None), ReasonerError, "empty answer"),
    (Reply(status=500), ReasonerError, "HTTP error 500"),
    (Reply(status=401), ReasonerError, "HTTP error 401"),
    (Reply(raw_body="<html>not json</html>"), ReasonerError, "bad response body"),
]


@pytest.mark.parametrize(("reply", "error", "message"), BAD_REPLIES,
                         ids=["malformed", "schema", "unknown-id", "cycle", "self-auxiliary", "empty",
                              "no-choices", "http500", "http401", "non-json-body"])
def test_bad_reply_raises_typed_error(server, reply, error, message):
    server.replies = [reply]
    r = reasoner_for(server)
    with pytest.raises(error, match=message):
        r.propose(o2_context())
    r.close()
    assert len(server.requests) == 1  # one call, never retried


def test_slow_endpoint_times_out(server):
    server.replies = [Reply(GOOD, delay_s=10.0)]
    r = reasoner_for(server, timeout_s=0.4)
    with pytest.raises(ReasonerError, match="timeout"):
        r.propose(o2_context())
    r.close()


def test_unreachable_endpoint():
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    r = OpenAIReasoner(LLMConfig(base_url=f"http://127.0.0.1:{port}/v1", model="m", timeout_s=2.0))
    with pytest.raises(ReasonerError, match="unreachable"):
        r.propose(o2_context())
    r.close()


class FakeRelocate:
    """Relocation planner stand-in for these provider tests: ``movable`` ids relocate, others never do;
    the blocker relocates once all of ``needs`` were moved (the real planner is tested in the scene tests)."""

    def __init__(self, movable: set[str], needs: set[str]):
        self.movable, self.needs, self.calls = movable, needs, []

    def __call__(self, world, obstacle_id, robot_pose, next_goal, **kwargs):
        from dataclasses import dataclass

        @dataclass
        class Relocation:
            obstacle: str
            target: Pose2

        self.calls.append(obstacle_id)
        moved = {m.id for m in world.movable if m.pose.y > 10}
        ok = obstacle_id in self.movable or (obstacle_id == "o2" and self.needs <= moved)
        box = world.movable_by_id(obstacle_id)
        if not ok:
            return Result(None, o2_rejections())
        # "relocate" far away in y (outside the test scene, but the fake only needs a distinct pose)
        return Result(Relocation(obstacle_id, Pose2(box.pose.x, box.pose.y + 20.0)), [])


def expander_with(server: ChatServer, relocate: FakeRelocate, timeout_s: float = 5.0) -> DependencyExpander:
    return DependencyExpander([CachedReasoner(reasoner_for(server, timeout_s)), GeometricReasoner()],
                              relocate=relocate)


@pytest.mark.parametrize("reply", [r for r, _, _ in BAD_REPLIES] + [Reply(GOOD, delay_s=10.0)],
                         ids=["malformed", "schema", "unknown-id", "cycle", "self-auxiliary", "empty",
                              "no-choices", "http500", "http401", "non-json-body", "slow"])
def test_bad_reply_is_logged_and_planning_falls_back_to_offline_reasoner(server, reply, caplog):
    server.replies = [reply]
    relocate = FakeRelocate(movable={"o1", "o3"}, needs={"o1"})
    expander = expander_with(server, relocate, timeout_s=0.4)
    with caplog.at_level(logging.INFO, logger="namo_bt"):
        expansion = expander(scene(), "o2", Result(None, o2_rejections()), {"robot_pose": Pose2(1, 2, 0)})
    expander.close()
    assert expansion is not None and expansion.source == "geometric" and expansion.auxiliary == ["o1"]
    assert expansion.dependencies == [("o1", "o2")]
    assert any("openai:test-model" in rec.getMessage() and rec.levelno == logging.WARNING
               for rec in caplog.records)
    assert expander.llm_calls == 1


def test_unreachable_endpoint_falls_back(caplog):
    relocate = FakeRelocate(movable={"o1", "o3"}, needs={"o1"})
    r = OpenAIReasoner(LLMConfig(base_url="http://127.0.0.1:9/v1", model="m", timeout_s=1.0))
    expander = DependencyExpander([CachedReasoner(r), GeometricReasoner()], relocate=relocate)
    with caplog.at_level(logging.WARNING, logger="namo_bt"):
        expansion = expander(scene(), "o2", Result(None, o2_rejections()), None)
    assert expansion is not None and expansion.source == "geometric"
    assert any("unreachable" in rec.getMessage() for rec in caplog.records)


def test_good_llm_proposal_is_verified_used_and_cached(server):
    # The LLM names o3 (the geometric reasoner would try o1 first); o2 needs o3 moved.
    server.replies = [Reply(GOOD)]
    relocate = FakeRelocate(movable={"o1", "o3"}, needs={"o3"})
    expander = expander_with(server, relocate)
    first = expander(scene(), "o2", Result(None, o2_rejections()), None)
    second = expander(scene(), "o2", Result(None, o2_rejections()), None)
    expander.close()
    assert first is not None and first.source.startswith("openai:") and first.auxiliary == ["o3"]
    assert first.world.movable_by_id("o3").pose.y == pytest.approx(21.0)
    assert second is not None and second.auxiliary == ["o3"]
    assert len(server.requests) == 1 and expander.llm_calls == 1
    assert expander.stats()["providers"][0]["cache_hits"] == 1


def test_valid_but_infeasible_llm_proposal_is_rejected_by_verification(server, caplog):
    # The LLM proposes o3, which the relocation planner cannot move: rejected, offline reasoner takes over.
    server.replies = [Reply(GOOD)]
    relocate = FakeRelocate(movable={"o1"}, needs={"o1"})
    expander = expander_with(server, relocate)
    with caplog.at_level(logging.INFO, logger="namo_bt"):
        expansion = expander(scene(), "o2", Result(None, o2_rejections()), None)
    expander.close()
    assert expansion is not None and expansion.auxiliary == ["o1"] and expansion.source == "geometric"
    assert any("auxiliary o3 cannot be relocated" in rec.getMessage() for rec in caplog.records)


def test_nothing_verifiable_returns_none(server):
    server.replies = [Reply(GOOD)]
    relocate = FakeRelocate(movable=set(), needs={"o1"})
    expander = expander_with(server, relocate)
    assert expander(scene(), "o2", Result(None, o2_rejections()), None) is None
    expander.close()
    assert all(a.reason for a in expander.attempts) and len(expander.attempts) >= 3


def test_config_from_env_and_cli_overrides():
    assert LLMConfig.from_env({}) is None
    cfg = LLMConfig.from_env({"NAMO_LLM_BASE_URL": "http://h:1/v1", "NAMO_LLM_MODEL": "m",
                              "NAMO_LLM_TIMEOUT": "3.5", "NAMO_LLM_JSON_MODE": "1"}, model="other")
    assert cfg == LLMConfig(base_url="http://h:1/v1", model="other", timeout_s=3.5, json_mode=True)
    from namo_bt.errors import UserError

    with pytest.raises(UserError, match="no model"):
        LLMConfig.from_env({"NAMO_LLM_BASE_URL": "http://h:1/v1"})
    with pytest.raises(UserError, match="timeout"):
        LLMConfig.from_env({"NAMO_LLM_BASE_URL": "u", "NAMO_LLM_MODEL": "m", "NAMO_LLM_TIMEOUT": "soon"})
