"""The composition root: the one place that assembles the node registry (as BT.CPP's factory or Nav2's
plugin list do).

Each package exposes ``register(registry)``; :func:`default_registry` calls them in order:

1. the BT core (:func:`namo_bt.bt.registry.core_registry`): controls, decorators, built-in leaves, the
   decision behaviours, and the skill node types (declared without an implementation);
2. the generic leaf implementations ``instant``, ``failure`` and ``scripted`` (:mod:`namo_bt.skills.scripted`),
   usable for any leaf but only through substitution (``--swap``, rules files, ``--dry-run``, tests);
3. the real robot skills (:mod:`namo_bt.skills.robot`), implementation ``robot``, the defaults;
4. the world-source leaves ``ObserveWorld`` and ``WorldConsistent`` (:mod:`namo_bt.world_source`),
   implementation ``observe``, the defaults for those two.

A skill that nothing implements is a load error naming it. The BT core imports nothing of this.
"""

from __future__ import annotations

from namo_bt.bt.registry import Registry, core_registry


def default_registry() -> Registry:
    """The registry of `namo-bt run`, `namo-bt tree` and the tests (see the module docstring)."""
    from namo_bt import world_source
    from namo_bt.skills import robot, scripted

    registry = core_registry()
    scripted.register(registry)
    robot.register(registry)
    world_source.register(registry, observe_default=True, consistent_default=True)
    return registry
