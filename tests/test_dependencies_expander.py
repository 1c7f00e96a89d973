"""The expander's construction from CLI options/environment and its behaviour when parts fail."""

from __future__ import annotations

import argparse
import logging

import pytest
from llm_fixtures import Result, o2_rejections, scene

from namo_bt.errors import UserError
from namo_bt.llm.cache import CachedReasoner
from namo_bt.llm.geometric import GeometricReasoner
from namo_bt.planning.dependencies import (
    DependencyExpander,
    add_llm_arguments,
    default_expander,
    expander_from_args,
    manipulation_space,
)


def parse(argv: list[str], with_plan_flag: bool = False) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    if with_plan_flag:  # the plan CLI defines --no-dependency-expansion itself
        parser.add_argument("--no-dependency-expansion", action="store_true")
    add_llm_arguments(parser)
    return parser.parse_args(argv)


def test_cli_options_build_the_expander(monkeypatch):
    for var in ("NAMO_LLM_BASE_URL", "NAMO_LLM_MODEL", "NAMO_LLM_API_KEY", "NAMO_LLM_TIMEOUT"):
        monkeypatch.delenv(var, raising=False)
    assert expander_from_args(parse(["--no-dependency-expansion"])) is None
    offline = expander_from_args(parse([], with_plan_flag=True))
    assert [type(r) for r in offline.reasoners] == [GeometricReasoner]
    llm = expander_from_args(parse(["--llm-base-url", "http://127.0.0.1:1/v1", "--llm-model", "m",
                                    "--llm-timeout", "2", "--llm-max-calls", "3"]))
    assert isinstance(llm.reasoners[0], CachedReasoner) and llm.reasoners[0].max_calls == 3
    assert llm.reasoners[0].inner.config.timeout_s == 2.0
    assert isinstance(llm.reasoners[-1], GeometricReasoner)
    llm.close()
    with pytest.raises(UserError, match="no model"):
        expander_from_args(parse(["--llm-base-url", "http://127.0.0.1:1/v1"]))


def test_default_expander_reads_environment(monkeypatch):
    monkeypatch.setenv("NAMO_LLM_BASE_URL", "http://127.0.0.1:1/v1")
    monkeypatch.setenv("NAMO_LLM_MODEL", "env-model")
    exp = default_expander()
    assert exp.reasoners[0].name == "openai:env-model@http://127.0.0.1:1/v1"
    exp.close()
    assert [type(r) for r in default_expander(use_env=False).reasoners] == [GeometricReasoner]


def test_failing_relocation_planner_never_crashes_the_expander(caplog):
    def broken(*args, **kwargs):
        raise RuntimeError("planner bug")

    expander = DependencyExpander(relocate=broken)
    with caplog.at_level(logging.INFO, logger="namo_bt"):
        assert expander(scene(), "o2", Result(None, o2_rejections()), None) is None
        assert expander(scene(), "no-such-box", Result(None, []), None) is None
    assert any("planner bug" in r.getMessage() for r in caplog.records)
    assert all(a.reason for a in expander.attempts)


def test_manipulation_space_covers_the_robot_behind_each_face():
    region = manipulation_space(scene(), "o2")
    minx, miny, maxx, maxy = region.bounds
    # box half size 0.35 + TCP reach 0.62 + standoff 0.3 + half base length 0.45 + margin 0.1
    assert maxx - 4.0 == pytest.approx(1.82) and 2.0 - miny == pytest.approx(1.82)
    assert manipulation_space(scene(), "ghost") is None


def test_an_expansion_spends_at_most_its_relocation_searches_and_says_so():
    """willow_garage_multi_shape ran past 200 s inside one expansion (6 hypotheses, each up to 9 relocation
    searches of a dozen candidates). The searches of one expansion are now budgeted
    (ExpansionParams.max_relocations); progress names each hypothesis and its verdict."""
    from namo_bt.planning.dependencies import ExpansionParams

    calls: list[str] = []

    def hopeless(world, obstacle_id, robot_pose, next_goal, **kwargs):
        calls.append(obstacle_id)
        return Result(None, o2_rejections())

    messages: list[str] = []
    expander = DependencyExpander(relocate=hopeless, params=ExpansionParams(max_relocations=3))
    assert expander(scene(), "o2", Result(None, o2_rejections()), {"progress": messages.append}) is None
    assert len(calls) == 3
    assert any("hypothesis 1" in m and "move" in m for m in messages), messages
    assert any("rejected" in m for m in messages), messages
    spent = [a.reason for a in expander.attempts if "budget" in (a.reason or "")]
    assert spent or any("spent" in m for m in messages), (expander.attempts, messages)
    # the next expansion (another blocker's failure) has its own budget
    calls.clear()
    expander(scene(), "o2", Result(None, o2_rejections()), None)
    assert len(calls) == 3
