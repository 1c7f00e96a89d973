"""The mission's leaf node types: names, ports and meaning, shared by all implementations.

Skills (``category="skill"``) are declared here without an implementation; the composition root
(:mod:`namo_bt.nodes`) registers the real robot skills under the same names (implementation ``robot``)
and the world-source leaves (``observe``), which must accept these ports. Scripted implementations exist
only as generic ones, for substitution. Decision leaves get their implementation from :mod:`namo_bt.bt.decisions`.
"""

from __future__ import annotations

from dataclasses import replace

from namo_bt.bt import keys as K
from namo_bt.bt.failure import ERROR_PORTS
from namo_bt.bt.ports import in_port, inout_port, out_port
from namo_bt.bt.registry import ACTION, CONDITION, NodeType, Registry


def _ref(key: str) -> str:
    return "{" + key + "}"


RELOCATION_IN = in_port("relocation", "Relocation", _ref(K.RELOCATION), "the relocation being executed")
CONTEXT_INOUT = inout_port("context", "PushContext", _ref(K.PUSH_CONTEXT),
                           "pushing state shared by the skills of one relocation (made on first use)")
SEGMENT_IN = in_port("segment", "FaceSegment", _ref(K.SEGMENT),
                     "the face segment (unset: the whole relocation, or the next planned face)")

_SKILL_TYPES: tuple[NodeType, ...] = (
    NodeType("ObserveWorld", ACTION, (
        out_port("world", "World", _ref(K.WORLD), "observed robot and object poses"),
    ), "observe robot and object poses from the backend; SUCCESS once written", "skill"),
    NodeType("Navigate", ACTION, (
        in_port("route", "list[Pose2]", _ref(K.ROUTE), "base route to follow (last pose = target)"),
        in_port("goal", "Pose2", _ref(K.GOAL), "final pose when the route is empty"),
        in_port("position_tolerance_m", "float", 0.10, "goal position tolerance", minimum=0),
        in_port("yaw_tolerance_deg", "float", 10.0, "goal heading tolerance", minimum=0),
    ), "follow the route to its end; FAILURE when blocked/stalled or off the route", "skill"),
    NodeType("Approach", ACTION, (
        RELOCATION_IN,
        in_port("position_tolerance_m", "float", 0.05, "approach pose tolerance", minimum=0),
    ), "drive to relocation.approach_pose in front of the first contact face", "skill"),
    NodeType("MakeContact", ACTION, (
        RELOCATION_IN,
        out_port("contact_mode", "ContactMode", _ref(K.CONTACT_MODE), "established (face, anchor)"),
    ), "bring the pusher pad onto relocation.modes[0]; SUCCESS on contact", "skill"),
    NodeType("PushWithSwitching", ACTION, (
        RELOCATION_IN,
        SEGMENT_IN,
        inout_port("contact_mode", "ContactMode", _ref(K.CONTACT_MODE), "current contact mode"),
        in_port("position_tolerance_m", "float", 0.05, "object target position tolerance", minimum=0),
        in_port("yaw_tolerance_deg", "float", 5.0, "object target yaw tolerance", minimum=0),
    ), "push the object through the face segment (online mode selection on the last one)", "skill"),
    NodeType("SwitchContact", ACTION, (
        RELOCATION_IN,
        SEGMENT_IN,
        inout_port("contact_mode", "ContactMode", _ref(K.CONTACT_MODE), "mode to leave / mode reached"),
    ), "disengage, reposition and re-contact on the segment's planned mode", "skill"),
    NodeType("Retreat", ACTION, (
        RELOCATION_IN,
        in_port("distance_m", "float", 0.4, "how far to back off from the object", minimum=0),
        out_port("contact_mode", "ContactMode", _ref(K.CONTACT_MODE), "cleared (None)"),
    ), "stow the arm and back away from the pushed object", "skill"),
    NodeType("WorldConsistent", CONDITION, (
        in_port("relocations", "list[Relocation]", _ref(K.RELOCATIONS), "the plan being executed"),
        in_port("index", "int", _ref(K.RELOCATION_INDEX), "relocations done so far"),
        in_port("tolerance_m", "float", 0.15, "allowed deviation of not-yet-moved objects", minimum=0),
        in_port("strategy", "str", _ref(K.STRATEGY), "the decided strategy (navigation-only: no relocations)"),
        in_port("world", "World", _ref(K.WORLD), "the world observed when planning (expected poses)"),
        in_port("contact_mode", "ContactMode", _ref(K.CONTACT_MODE), "set while the current box is pushed"),
        out_port("deviation", "str", _ref(K.LAST_DEVIATION), "why the world deviates (written on FAILURE)"),
    ), "SUCCESS while observed objects match the plan; FAILURE when the world deviated", "skill"),
)

_DECISION_TYPES: tuple[NodeType, ...] = (
    NodeType("DecideDetourOrInteract", ACTION, (
        in_port("scene", "Scene", _ref(K.SCENE)),
        in_port("world", "World", _ref(K.WORLD)),
        out_port("plan", "NamoPlan", _ref(K.PLAN)),
        out_port("strategy", "str", _ref(K.STRATEGY)),
        out_port("hypothesis", "Hypothesis", _ref(K.HYPOTHESIS)),
        out_port("route", "list[Pose2]", _ref(K.ROUTE)),
    ), "compare the navigation-only hypothesis with interaction", "decision"),
    NodeType("IsStrategy", CONDITION, (
        in_port("strategy", "str", _ref(K.STRATEGY)),
        in_port("expected", "str", "navigation-only", choices=("navigation-only", "namo", "blocked")),
    ), "SUCCESS when the decided strategy equals `expected`", "decision"),
    NodeType("InferBlockers", ACTION, (
        in_port("scene", "Scene", _ref(K.SCENE)),
        in_port("world", "World", _ref(K.WORLD)),
        in_port("plan", "NamoPlan", _ref(K.PLAN)),
        out_port("blockers", "list[str]", _ref(K.BLOCKERS)),
        out_port("reference", "ReferencePath", _ref(K.REFERENCE)),
    ), "find the key blockers of the decided hypothesis on its reference path (Eq. 4-5)", "decision"),
    NodeType("PlanRelocation", ACTION, (
        in_port("scene", "Scene", _ref(K.SCENE)),
        in_port("world", "World", _ref(K.WORLD)),
        in_port("blockers", "list[str]", _ref(K.BLOCKERS)),
        in_port("reference", "ReferencePath", _ref(K.REFERENCE)),
        out_port("relocations", "list[Relocation]", _ref(K.RELOCATIONS)),
        out_port("route", "list[Pose2]", _ref(K.ROUTE)),
        out_port("hypothesis", "Hypothesis", _ref(K.HYPOTHESIS)),
        out_port("failure", "RelocationFailure", _ref(K.RELOCATION_FAILURE)),
    ), "plan direct relocations of exactly the given blockers (Eq. 6-9)", "decision"),
    NodeType("ExpandDependenciesLLM", ACTION, (
        in_port("scene", "Scene", _ref(K.SCENE)),
        in_port("world", "World", _ref(K.WORLD)),
        in_port("blockers", "list[str]", _ref(K.BLOCKERS)),
        in_port("failure", "RelocationFailure", _ref(K.RELOCATION_FAILURE)),
        out_port("relocations", "list[Relocation]", _ref(K.RELOCATIONS)),
        out_port("route", "list[Pose2]", _ref(K.ROUTE)),
        out_port("hypothesis", "Hypothesis", _ref(K.HYPOTHESIS)),
        inout_port("llm_calls", "int", _ref(K.LLM_CALLS)),
    ), "LLM dependency expansion (Eq. 10), verified by the planner", "decision"),
)


def _with_error_ports(node_type: NodeType) -> NodeType:
    """Action leaves also declare ``error_code``/``error_msg`` (unbound unless the tree names keys)."""
    if node_type.kind != ACTION:
        return node_type
    return replace(node_type, ports=node_type.ports + ERROR_PORTS)


#: leaves of one relocation: they share the pushing context through the ``context`` port
RELOCATION_SKILLS = ("Approach", "MakeContact", "PushWithSwitching", "SwitchContact", "Retreat")


def _with_context_port(node_type: NodeType) -> NodeType:
    if node_type.id not in RELOCATION_SKILLS:
        return node_type
    return replace(node_type, ports=node_type.ports + (CONTEXT_INOUT,))


SKILL_TYPES: tuple[NodeType, ...] = tuple(_with_error_ports(_with_context_port(t)) for t in _SKILL_TYPES)
DECISION_TYPES: tuple[NodeType, ...] = tuple(_with_error_ports(t) for t in _DECISION_TYPES)


def register(registry: Registry) -> None:
    """Declare the skill and decision node types; decisions get their real implementation."""
    from namo_bt.bt import decisions

    for node_type in DECISION_TYPES:
        registry.add_type(node_type, decisions.factory_for(node_type.id), impl="planner")
    for node_type in SKILL_TYPES:
        registry.declare_type(node_type)      # implementations: namo_bt.nodes (the composition root)
