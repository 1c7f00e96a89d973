"""Reasoner interface for dependency inference (A_i, D_i) = R(X_fail) and validation of its replies.

A reasoner names auxiliary obstacles A_i and precedence pairs o_j < o_i ("relocate o_j before o_i"); it never
gives poses or paths. Every reply, from any provider, goes through :func:`validate_hypothesis`: schema, known
movable ids only, not the blocker itself, dependencies only among A_i and the blocker, no cycles. Invalid
replies raise :class:`ProposalError` with the reason; provider failures raise :class:`ReasonerError`.
"""

from __future__ import annotations

import json
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

from namo_bt.llm.context import FailureContext

#: At most this many hypotheses are taken from one reply.
MAX_HYPOTHESES = 4
#: At most this many auxiliary obstacles per hypothesis.
MAX_AUXILIARY = 4

#: JSON schema of a reply (also shown to the LLM in the prompt).
REPLY_SCHEMA: dict[str, Any] = {
    "type": "object",
    "required": ["hypotheses"],
    "additionalProperties": False,
    "properties": {
        "hypotheses": {
            "type": "array",
            "minItems": 1,
            "maxItems": MAX_HYPOTHESES,
            "items": {
                "type": "object",
                "required": ["auxiliary", "dependencies"],
                "additionalProperties": False,
                "properties": {
                    "auxiliary": {"type": "array", "items": {"type": "string"}, "minItems": 1,
                                  "maxItems": MAX_AUXILIARY},
                    "dependencies": {
                        "type": "array",
                        "items": {"type": "array", "items": {"type": "string"}, "minItems": 2, "maxItems": 2},
                    },
                    "rationale": {"type": "string"},
                },
            },
        }
    },
}


class ReasonerError(Exception):
    """The provider could not produce a reply (timeout, unreachable, HTTP error, empty answer)."""


class ProposalError(ValueError):
    """A reply or hypothesis is invalid (malformed, off-schema, unknown ids, cycle, names the blocker)."""


@dataclass(frozen=True)
class DependencyHypothesis:
    """One validated hypothesis: auxiliary obstacles in execution order and the pairs (before, after)."""

    blocker: str
    auxiliary: tuple[str, ...]
    dependencies: tuple[tuple[str, str], ...]
    source: str = ""
    rationale: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {"blocker": self.blocker, "auxiliary": list(self.auxiliary),
                "dependencies": [list(d) for d in self.dependencies], "source": self.source,
                "rationale": self.rationale}


@dataclass
class ReasonerReply:
    """What one reasoner call produced: valid hypotheses (ranked) and the reasons others were rejected."""

    hypotheses: list[DependencyHypothesis] = field(default_factory=list)
    rejected: list[str] = field(default_factory=list)


class Reasoner(Protocol):
    """A provider of dependency hypotheses. ``name`` identifies it in logs, cache keys and reports."""

    name: str

    def propose(self, context: FailureContext) -> ReasonerReply:
        """Ranked hypotheses for ``context``; raises :class:`ReasonerError` if no reply could be obtained."""
        ...


_FENCE = re.compile(r"^\s*```(?:json)?\s*(.*?)\s*```\s*$", re.DOTALL)


def parse_reply_text(text: str | None) -> Any:
    """Decode a reply body as JSON (a surrounding Markdown code fence is tolerated)."""
    if text is None or not text.strip():
        raise ProposalError("empty answer")
    m = _FENCE.match(text)
    body = m.group(1) if m else text
    try:
        return json.loads(body)
    except json.JSONDecodeError as exc:
        raise ProposalError(f"malformed JSON: {exc.msg} at line {exc.lineno} column {exc.colno}") from None


def _string_list(value: Any, where: str, max_items: int | None = None) -> list[str]:
    if not isinstance(value, list):
        raise ProposalError(f"schema: '{where}' must be a list, got {type(value).__name__}")
    if max_items is not None and len(value) > max_items:
        raise ProposalError(f"schema: '{where}' has {len(value)} entries (at most {max_items})")
    for i, v in enumerate(value):
        if not isinstance(v, str):
            raise ProposalError(f"schema: '{where}[{i}]' must be a string, got {type(v).__name__}")
    return list(value)


def topological_order(nodes: Sequence[str], edges: Sequence[tuple[str, str]]) -> list[str]:
    """Nodes ordered so each edge (a, b) has a before b; ties keep ``nodes`` order. Raises on a cycle."""
    remaining = list(dict.fromkeys(nodes))
    preds: dict[str, set[str]] = {n: set() for n in remaining}
    for a, b in edges:
        preds.setdefault(b, set()).add(a)
        preds.setdefault(a, set())
        if a not in remaining:
            remaining.append(a)
        if b not in remaining:
            remaining.append(b)
    order: list[str] = []
    while remaining:
        ready = [n for n in remaining if not (preds[n] - set(order))]
        if not ready:
            raise ProposalError(f"dependency cycle among {', '.join(sorted(remaining))}")
        order.append(ready[0])
        remaining.remove(ready[0])
    return order


def validate_hypothesis(raw: Any, context: FailureContext, source: str = "") -> DependencyHypothesis:
    """Check one hypothesis object against the schema and the world; return it normalised.

    Rules: ``auxiliary`` is a non-empty list of distinct known movable ids other than the blocker;
    ``dependencies`` pairs [before, after] name only auxiliaries or the blocker, never put the blocker first,
    and form no cycle. Every auxiliary implicitly precedes the blocker (Eq. 10: o_j < o_i for o_j in A_i).
    """
    if not isinstance(raw, dict):
        raise ProposalError(f"schema: a hypothesis must be an object, got {type(raw).__name__}")
    allowed = {"auxiliary", "dependencies", "rationale"}
    extra = sorted(str(k) for k in raw if k not in allowed)
    if extra:
        raise ProposalError(f"schema: unexpected key(s) {', '.join(extra)} (allowed: {', '.join(sorted(allowed))})")
    for key in ("auxiliary", "dependencies"):
        if key not in raw:
            raise ProposalError(f"schema: missing '{key}'")
    blocker = context.blocker
    aux = _string_list(raw["auxiliary"], "auxiliary", MAX_AUXILIARY)
    if not aux:
        raise ProposalError("schema: 'auxiliary' is empty")
    if len(set(aux)) != len(aux):
        raise ProposalError("schema: 'auxiliary' repeats an id")
    known = set(context.movable_ids)
    unknown = [a for a in aux if a not in known]
    if unknown:
        raise ProposalError(f"unknown or non-movable id(s) {', '.join(unknown)} (movable: {', '.join(sorted(known))})")
    if blocker in aux:
        raise ProposalError(f"the blocker {blocker} cannot be its own auxiliary obstacle")
    deps_raw = raw["dependencies"]
    if not isinstance(deps_raw, list):
        raise ProposalError(f"schema: 'dependencies' must be a list, got {type(deps_raw).__name__}")
    allowed_ids = set(aux) | {blocker}
    pairs: list[tuple[str, str]] = []
    for i, d in enumerate(deps_raw):
        pair = _string_list(d, f"dependencies[{i}]")
        if len(pair) != 2:
            raise ProposalError(f"schema: 'dependencies[{i}]' must be a pair [before, after]")
        a, b = pair
        for x in (a, b):
            if x not in known:
                raise ProposalError(f"unknown or non-movable id {x} in dependencies[{i}]")
            if x not in allowed_ids:
                raise ProposalError(f"dependencies[{i}] names {x}, which is neither auxiliary nor the blocker")
        if a == b:
            raise ProposalError(f"dependency cycle: {a} before itself")
        if a == blocker:
            raise ProposalError(f"dependencies[{i}] puts the blocker {blocker} before {b}; auxiliaries come first")
        pairs.append((a, b))
    for a in aux:
        if (a, blocker) not in pairs:
            pairs.append((a, blocker))
    order = topological_order([*aux, blocker], pairs)
    rationale = raw.get("rationale", "")
    if not isinstance(rationale, str):
        raise ProposalError("schema: 'rationale' must be a string")
    ordered_aux = tuple(n for n in order if n != blocker)
    return DependencyHypothesis(blocker=blocker, auxiliary=ordered_aux,
                                dependencies=tuple(dict.fromkeys(pairs)), source=source,
                                rationale=rationale[:500])


def validate_reply(data: Any, context: FailureContext, source: str = "") -> ReasonerReply:
    """Validate a decoded reply: ``{"hypotheses": [...]}`` (a bare single hypothesis is accepted too).

    Invalid hypotheses are dropped with their reason; if none is valid the whole reply is rejected.
    """
    if isinstance(data, dict) and "hypotheses" not in data and "auxiliary" in data:
        data = {"hypotheses": [data]}
    if not isinstance(data, dict):
        raise ProposalError(f"schema: reply must be a JSON object, got {type(data).__name__}")
    extra = sorted(str(k) for k in data if k != "hypotheses")
    if extra:
        raise ProposalError(f"schema: unexpected key(s) {', '.join(extra)} (expected 'hypotheses')")
    if "hypotheses" not in data:
        raise ProposalError("schema: missing 'hypotheses'")
    items = data["hypotheses"]
    if not isinstance(items, list):
        raise ProposalError(f"schema: 'hypotheses' must be a list, got {type(items).__name__}")
    if not items:
        raise ProposalError("empty answer: no hypotheses")
    reply = ReasonerReply()
    seen: set[tuple[str, ...]] = set()
    for i, item in enumerate(items[:MAX_HYPOTHESES]):
        try:
            hyp = validate_hypothesis(item, context, source)
        except ProposalError as exc:
            reply.rejected.append(f"hypothesis {i}: {exc}")
            continue
        if hyp.auxiliary not in seen:
            seen.add(hyp.auxiliary)
            reply.hypotheses.append(hyp)
    if not reply.hypotheses:
        raise ProposalError("; ".join(reply.rejected) or "no valid hypothesis")
    return reply
