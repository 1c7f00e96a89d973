"""Default offline reasoner: proposes the movables named in the failure reasons, ranked deterministically.

It reads the aggregated rejection reasons of X_fail: each movable that occupied a candidate's placement,
approach or pushing space scores the number of candidates it spoiled, weighted by kind. The ranking is by score,
then distance to the blocker, then id; hypotheses are the best single culprits and the sets of the best two and
three. When no reason names an obstacle, the nearest movables of the local map are proposed instead.
"""

from __future__ import annotations

from dataclasses import dataclass

from namo_bt.llm.context import FailureContext
from namo_bt.llm.reasoner import (
    MAX_HYPOTHESES,
    DependencyHypothesis,
    ReasonerReply,
    validate_hypothesis,
)

#: How strongly a rejection kind implicates its culprit (space occupation is direct evidence).
KIND_WEIGHTS: dict[str, float] = {
    "placement_occupied": 1.0,
    "approach_blocked": 1.0,
    "push_path_blocked": 1.0,
    "switch_unreachable": 0.8,
    "no_downstream_path": 0.5,
}
DEFAULT_WEIGHT = 0.5
#: Without named culprits, movables at most this far (m) from the blocker are proposed.
NEARBY_GAP = 1.5


@dataclass
class GeometricReasoner:
    """Offline, deterministic provider of dependency hypotheses (never fails)."""

    name: str = "geometric"
    max_culprits: int = 3

    def rank(self, context: FailureContext) -> list[str]:
        """Candidate auxiliary obstacles, best first."""
        movable = set(context.movable_ids) - {context.blocker}
        distance = {o.id: o.distance for o in context.local_map}
        score: dict[str, float] = {}
        for f in context.failures:
            if f.culprit in movable:
                score[f.culprit] = score.get(f.culprit, 0.0) + KIND_WEIGHTS.get(f.kind, DEFAULT_WEIGHT) * f.count
        if not score:
            score = {o.id: 0.0 for o in context.local_map
                     if o.movable and o.id in movable and o.distance <= NEARBY_GAP}
        ranked = sorted(score, key=lambda oid: (-score[oid], distance.get(oid, float("inf")), oid))
        return ranked[: self.max_culprits]

    def propose(self, context: FailureContext) -> ReasonerReply:
        ranked = self.rank(context)
        sets: list[list[str]] = []
        if ranked:
            sets.append(ranked[:1])
        if len(ranked) >= 2:
            sets += [ranked[:2], ranked[1:2]]
        if len(ranked) >= 3:
            sets.append(ranked[:3])
        reply = ReasonerReply()
        for aux in sets[:MAX_HYPOTHESES]:
            raw = {"auxiliary": aux, "dependencies": [[a, context.blocker] for a in aux],
                   "rationale": "named in the failure reasons of " + context.blocker}
            hyp: DependencyHypothesis = validate_hypothesis(raw, context, source=self.name)
            reply.hypotheses.append(hyp)
        if not reply.hypotheses:
            reply.rejected.append(f"no movable obstacle is implicated in the failure of {context.blocker}")
        return reply
