"""Prompt template for an LLM dependency reasoner: X_fail in, JSON matching REPLY_SCHEMA out."""

from __future__ import annotations

import json

from namo_bt.llm.context import FailureContext
from namo_bt.llm.reasoner import MAX_HYPOTHESES, REPLY_SCHEMA

SYSTEM_PROMPT = """\
You assist a robot planner for navigation among movable obstacles. The robot pushes large boxes.
A key blocker lies on the robot's route but cannot be relocated directly: every candidate target pose was
rejected because the placement, the robot's approach space or the pushing space is occupied, or the route
stays blocked. Infer which OTHER movable obstacles (auxiliary obstacles) must be relocated first, and the
order: a pair [a, b] means "relocate a before b". Do not give poses or paths: a deterministic planner
chooses and verifies them. Use only ids listed as movable. Never name the blocker as its own auxiliary.
Answer with one JSON object only, no prose, matching this JSON schema:
""" + json.dumps(REPLY_SCHEMA, separators=(",", ":"))

USER_TEMPLATE = """\
Blocker that cannot be relocated: {blocker}
Key blockers of the route: {key_blockers}
Task (poses are [x m, y m, yaw deg]): {task}
Movable obstacle ids: {movable_ids}
Local map around {blocker} (distance = gap to {blocker} in m): {local_map}
Why candidate relocations of {blocker} failed ({rejected} candidates; kind, culprit obstacle, count): {failures}
Give up to {max_hypotheses} hypotheses, most likely first, e.g.
{{"hypotheses": [{{"auxiliary": ["oA"], "dependencies": [["oA", "{blocker}"]], "rationale": "..."}}]}}"""


def build_messages(context: FailureContext) -> list[dict[str, str]]:
    """Chat messages (system + user) for ``context``; deterministic for equal contexts."""
    def compact(value: object) -> str:
        return json.dumps(value, separators=(",", ":"), sort_keys=True)

    local_map = [{"id": o.id, "movable": o.movable, "pose": o.pose, "size": o.size, "distance": o.distance}
                 for o in context.local_map]
    failures = [{"kind": f.kind, "culprit": f.culprit, "count": f.count} for f in context.failures]
    user = USER_TEMPLATE.format(
        blocker=context.blocker,
        key_blockers=compact(context.key_blockers),
        task=compact(context.task),
        movable_ids=compact(context.movable_ids),
        local_map=compact(local_map),
        rejected=context.candidates_rejected,
        failures=compact(failures),
        max_hypotheses=MAX_HYPOTHESES,
    )
    return [{"role": "system", "content": SYSTEM_PROMPT}, {"role": "user", "content": user}]
