"""Registers the real robot skills (over the backend) as the default implementations of the mission's
skill node types; the composition root (:func:`namo_bt.nodes.default_registry`) calls :func:`register`.
The scripted implementations stay available under ``scripted`` for substitution. ``ObserveWorld`` and
``WorldConsistent`` have one implementation each, over the mission's world source
(:mod:`namo_bt.world_source`: ground truth or AprilTags, reconciled with the scene).

| node type | implementation |
|---|---|
| Navigate | :class:`~namo_bt.skills.navigate.NavigateSkill` |
| Approach | :class:`~namo_bt.skills.approach.ApproachSkill` |
| MakeContact | :class:`~namo_bt.skills.contact_skill.MakeContactSkill` |
| PushWithSwitching | :class:`~namo_bt.skills.push.PushWithSwitchingSkill` |
| SwitchContact | :class:`~namo_bt.skills.switch_contact.SwitchContactSkill` |
| Retreat | :class:`~namo_bt.skills.retreat.RetreatSkill` |
"""

from __future__ import annotations

from namo_bt.bt.registry import Registry

IMPL = "robot"


def skill_classes() -> dict[str, type]:
    from namo_bt.skills.approach import ApproachSkill
    from namo_bt.skills.contact_skill import MakeContactSkill
    from namo_bt.skills.navigate import NavigateSkill
    from namo_bt.skills.push import PushWithSwitchingSkill
    from namo_bt.skills.retreat import RetreatSkill
    from namo_bt.skills.switch_contact import SwitchContactSkill

    return {
        "Navigate": NavigateSkill,
        "Approach": ApproachSkill,
        "MakeContact": MakeContactSkill,
        "PushWithSwitching": PushWithSwitchingSkill,
        "SwitchContact": SwitchContactSkill,
        "Retreat": RetreatSkill,
    }


def register(registry: Registry, default: bool = True) -> None:
    """Add the real skills as implementation ``robot`` (the default unless ``default=False``)."""
    for node_id, cls in skill_classes().items():
        if node_id in registry.types:
            registry.add_leaf_impl(node_id, IMPL, cls, default=default)
