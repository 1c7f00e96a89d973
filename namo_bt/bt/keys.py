"""Blackboard key names shared by the mission tree, the decision behaviours and the skills.

Every key a tree file may reference (``{key}`` in a port) is declared here with its type name, so the
loader can check port/key type compatibility at load time. Type names are the strings used by
:mod:`namo_bt.bt.ports` (``"Pose2"``, ``"list[Relocation]"``, ...). Keys are stored by py_trees with a
leading slash (``/plan``); the names here are without it.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class KeySpec:
    """One blackboard key: its name, value type name and meaning."""

    name: str
    type: str
    doc: str


SCENE = "scene"
WORLD = "world"
GOAL = "goal"
PLAN = "plan"
HYPOTHESIS = "hypothesis"
STRATEGY = "strategy"
ROUTE = "route"
BLOCKERS = "blockers"
REFERENCE = "reference"
RELOCATIONS = "relocations"
RELOCATION = "relocation"
RELOCATION_INDEX = "relocation_index"
RELOCATION_FAILURE = "relocation_failure"
SEGMENT = "segment"
SEGMENT_INDEX = "segment_index"
CONTACT_MODE = "contact_mode"
REPLANS = "replans"
LLM_CALLS = "llm_calls"
LAST_ERROR = "last_error"
LAST_DEVIATION = "last_deviation"
PUSH_CONTEXT = "push_context"
#: the error ports of each stage of the shipped trees (Nav2 style: one ``*_error_code``/``*_error_msg`` pair)
ERROR_STAGES = {"observe": "ObserveWorld", "plan": "the planning leaves", "navigate": "Navigate",
                "push": "the relocation skills (Approach, MakeContact, SwitchContact, Push, Retreat)"}

KEYS: dict[str, KeySpec] = {
    k.name: k
    for k in (
        KeySpec(SCENE, "Scene", "the scene being executed (namo_bt.scene.Scene); given by the caller: Executive(blackboard=...)"),
        KeySpec(WORLD, "World", "observed world: {'robot': Pose2, 'objects': {id: Pose2}}; updated by ObserveWorld"),
        KeySpec(GOAL, "Pose2", "final base goal pose of the mission; given by the caller"),
        KeySpec(PLAN, "NamoPlan", "last plan returned by the planning service (all hypotheses)"),
        KeySpec(HYPOTHESIS, "Hypothesis", "the hypothesis being executed (plan.selected)"),
        KeySpec(STRATEGY, "str", "'navigation-only', 'namo' or 'blocked' (nothing feasible without relocation)"),
        KeySpec(ROUTE, "list[Pose2]", "base route to the goal, valid after all relocations are done"),
        KeySpec(BLOCKERS, "list[str]", "ids of key blockers inferred on the decided hypothesis' reference path"),
        KeySpec(REFERENCE, "ReferencePath", "the reference path the blockers block; relocations keep its corridor clear"),
        KeySpec(RELOCATIONS, "list[Relocation]", "planned relocations in execution order"),
        KeySpec(RELOCATION, "Relocation", "the relocation being executed (set by ForEachRelocation)"),
        KeySpec(RELOCATION_INDEX, "int", "index of the current relocation in `relocations`"),
        KeySpec(RELOCATION_FAILURE, "RelocationFailure",
                "why direct relocation planning failed (str() is the reason; the LLM branch resumes from it)"),
        KeySpec(SEGMENT, "FaceSegment", "the face segment being pushed (set by ForEachSegment)"),
        KeySpec(SEGMENT_INDEX, "int", "index of the current face segment of `relocation`"),
        KeySpec(CONTACT_MODE, "ContactMode", "current (face, anchor) contact mode of the pusher, or None"),
        KeySpec(REPLANS, "int", "number of replans done so far (written by RateLimitedReplan)"),
        KeySpec(LLM_CALLS, "int", "activations of the LLM dependency-expansion branch (with or without an LLM "
                                  "configured; report.json llm_fallbacks)"),
        KeySpec(LAST_ERROR, "str", "last exception caught by the safety guard, prefixed with its node path"),
        KeySpec(LAST_DEVIATION, "str", "why WorldConsistent last found the world away from the plan"),
        KeySpec(PUSH_CONTEXT, "PushContext", "pushing state shared by the skills of the current relocation "
                                             "(controller, contact mode, switch count, switch handover)"),
    )
}
for _stage, _who in ERROR_STAGES.items():
    KEYS[f"{_stage}_error_code"] = KeySpec(f"{_stage}_error_code", "int",
                                           f"error_code of {_who} (namo_bt.bt.failure.ErrorCode; 0: none)")
    KEYS[f"{_stage}_error_msg"] = KeySpec(f"{_stage}_error_msg", "str", f"error_msg of {_who} ('' on success)")
del _stage, _who


def describe_keys() -> str:
    """A table of all keys, for documentation and ``namo-bt tree --keys``."""
    width = max(len(k) for k in KEYS)
    return "\n".join(f"{k.name:<{width}}  {k.type:<17} {k.doc}" for k in KEYS.values())
