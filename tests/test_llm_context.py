"""Failure context X_fail, reply validation, the geometric reasoner and the reply cache."""

from __future__ import annotations

import json

import pytest
from llm_fixtures import o2_context, o2_rejections, scene

from namo_bt.llm.cache import CachedReasoner
from namo_bt.llm.context import aggregate_rejections, build_failure_context
from namo_bt.llm.geometric import GeometricReasoner
from namo_bt.llm.prompt import build_messages
from namo_bt.llm.reasoner import (
    ProposalError,
    ReasonerError,
    ReasonerReply,
    parse_reply_text,
    validate_hypothesis,
    validate_reply,
)


def test_rejections_aggregate_per_kind_and_culprit():
    reasons = aggregate_rejections(o2_rejections())
    table = {(r.kind, r.culprit): r.count for r in reasons}
    assert table == {("placement_occupied", "o1"): 5, ("approach_blocked", "o1"): 1,
                     ("approach_blocked", "o3"): 1, ("push_path_blocked", "o3"): 1,
                     ("no_downstream_path", None): 1}
    assert reasons[0].kind == "placement_occupied" and len(reasons[0].examples) == 3


def test_context_is_json_and_holds_local_map_task_and_reasons():
    ctx = o2_context()
    data = json.loads(ctx.to_json())
    assert data["blocker"] == "o2" and data["key_blockers"] == ["o2"]
    assert data["task"]["start"] == [1.0, 2.0, 0.0] and data["task"]["goal"] == [7.0, 2.0, 0.0]
    ids = [o["id"] for o in data["local_map"]]
    assert {"o1", "o2", "o3", "wall"} <= set(ids) and "far" not in ids  # far lies beyond the local radius
    assert next(o for o in data["local_map"] if o["id"] == "wall")["movable"] is False
    assert data["candidates_rejected"] == 8
    assert data["movable_ids"] == ["far", "o1", "o2", "o3"]
    assert ctx.culprit_counts() == {"o1": 6, "o3": 2}


def test_context_digest_is_stable_and_sensitive():
    assert o2_context().digest() == o2_context().digest()
    other = build_failure_context(scene(), "o2", o2_rejections()[:3], key_blockers=["o2"])
    assert other.digest() != o2_context().digest()


def test_prompt_carries_context_and_schema():
    system, user = build_messages(o2_context())
    assert '"hypotheses"' in system["content"] and "o2" in user["content"]
    assert "placement_occupied" in user["content"] and '"far"' in user["content"]


def test_valid_hypothesis_is_normalised_in_execution_order():
    hyp = validate_hypothesis({"auxiliary": ["o3", "o1"], "dependencies": [["o1", "o3"]]}, o2_context())
    assert hyp.auxiliary == ("o1", "o3")
    assert set(hyp.dependencies) == {("o1", "o3"), ("o1", "o2"), ("o3", "o2")}


@pytest.mark.parametrize(("raw", "message"), [
    ({"auxiliary": ["o9"], "dependencies": []}, "unknown"),
    ({"auxiliary": ["wall"], "dependencies": []}, "non-movable"),
    ({"auxiliary": ["o2"], "dependencies": []}, "own auxiliary"),
    ({"auxiliary": ["o1", "o3"], "dependencies": [["o1", "o3"], ["o3", "o1"]]}, "cycle"),
    ({"auxiliary": ["o1"], "dependencies": [["o2", "o1"]]}, "blocker o2 before"),
    ({"auxiliary": [], "dependencies": []}, "empty"),
    ({"auxiliary": "o1", "dependencies": []}, "must be a list"),
    ({"auxiliary": ["o1"], "dependencies": [["o1"]]}, "pair"),
    ({"auxiliary": ["o1"]}, "missing 'dependencies'"),
    ({"auxiliary": ["o1"], "dependencies": [], "pose": [1, 2]}, "unexpected key"),
    ({"auxiliary": ["o1"], "dependencies": [["o1", "far"]]}, "neither auxiliary"),
])
def test_invalid_hypotheses_are_rejected_with_reason(raw, message):
    with pytest.raises(ProposalError, match=message):
        validate_hypothesis(raw, o2_context())


def test_reply_keeps_valid_hypotheses_and_reports_the_rest():
    reply = validate_reply({"hypotheses": [{"auxiliary": ["ghost"], "dependencies": []},
                                           {"auxiliary": ["o1"], "dependencies": [["o1", "o2"]]}]}, o2_context())
    assert [h.auxiliary for h in reply.hypotheses] == [("o1",)]
    assert len(reply.rejected) == 1 and "ghost" in reply.rejected[0]
    with pytest.raises(ProposalError, match="empty"):
        validate_reply({"hypotheses": []}, o2_context())
    with pytest.raises(ProposalError, match="must be a JSON object"):
        validate_reply(["o1"], o2_context())


def test_reply_text_parsing():
    assert parse_reply_text('```json\n{"a": 1}\n```') == {"a": 1}
    with pytest.raises(ProposalError, match="malformed JSON"):
        parse_reply_text('{"hypotheses": [')
    with pytest.raises(ProposalError, match="empty answer"):
        parse_reply_text("  ")


def test_geometric_reasoner_ranks_culprits():
    reasoner = GeometricReasoner()
    ctx = o2_context()
    assert reasoner.rank(ctx) == ["o1", "o3"]
    reply = reasoner.propose(ctx)
    assert [h.auxiliary for h in reply.hypotheses] == [("o1",), ("o1", "o3"), ("o3",)]
    assert reply.hypotheses[0].dependencies == (("o1", "o2"),)
    assert reasoner.propose(ctx) == reply  # deterministic


def test_geometric_reasoner_without_named_culprits_uses_neighbours():
    ctx = build_failure_context(scene(), "o2", [r for r in o2_rejections() if not r.culprits])
    assert GeometricReasoner().rank(ctx) == ["o1", "o3"]


class CountingReasoner:
    name = "counting"

    def __init__(self, fail: bool = False):
        self.calls, self.fail = 0, fail

    def propose(self, context):
        self.calls += 1
        if self.fail:
            raise ReasonerError("scripted failure")
        return ReasonerReply()


def test_cache_answers_identical_context_without_calling_again():
    inner = CountingReasoner()
    cached = CachedReasoner(inner)
    cached.propose(o2_context())
    cached.propose(o2_context())
    assert inner.calls == 1 and cached.calls == 1 and cached.cache_hits == 1
    cached.propose(build_failure_context(scene(), "o2", o2_rejections()[:2]))
    assert inner.calls == 2


def test_cache_remembers_failures_and_enforces_budget():
    failing = CachedReasoner(CountingReasoner(fail=True))
    for _ in range(2):
        with pytest.raises(ReasonerError, match="scripted failure"):
            failing.propose(o2_context())
    assert failing.calls == 1
    budget = CachedReasoner(CountingReasoner(), max_calls=1)
    budget.propose(o2_context())
    with pytest.raises(ReasonerError, match="budget"):
        budget.propose(build_failure_context(scene(), "o2", []))
