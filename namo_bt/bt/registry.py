"""The node registry: the only way a tree file's element names become behaviours.

A :class:`NodeType` is what a tree file names (``<PushWithSwitching .../>``): its kind, declared ports
and documentation. Each node type has one or more named *implementations* (``"scripted"``,
``"robot"``, ...) and a default one; *generic* implementations (``instant``, ``failure``, ``scripted``)
work for any leaf. Tree files can never import or evaluate code: an element that is not registered
here is a load error. Substitution (:mod:`namo_bt.bt.substitution`) picks another registered
implementation per node.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import py_trees

from namo_bt.bt.ports import PortBinding, PortSpec
from namo_bt.bt.safety import guarded

ACTION, CONDITION, CONTROL, DECORATOR = "Action", "Condition", "Control", "Decorator"
LEAF_KINDS = (ACTION, CONDITION)

#: factory(node_type, instance_name, port_binding, children) -> behaviour
Factory = Callable[["NodeType", str, PortBinding, list[py_trees.behaviour.Behaviour]], py_trees.behaviour.Behaviour]



class RegistryError(KeyError):
    """Unknown node type or implementation."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


@dataclass(frozen=True)
class NodeType:
    """A node type that tree files may name."""

    id: str
    kind: str
    ports: tuple[PortSpec, ...] = ()
    doc: str = ""
    category: str = "builtin"  # builtin | decision | skill
    min_children: int = 0
    max_children: int | None = 0

    @property
    def is_leaf(self) -> bool:
        return self.kind in LEAF_KINDS


def leaf_factory(cls: type) -> Factory:
    """Factory for a leaf class constructed as ``cls(name, ports)`` (its :func:`~namo_bt.bt.safety.guarded`
    subclass, so the loaded tree's safety guard wraps it)."""
    made = guarded(cls)

    def build(node_type: NodeType, name: str, ports: PortBinding, children: list) -> py_trees.behaviour.Behaviour:
        return made(name, ports)

    return build


@dataclass
class Registry:
    """Node types, their implementations, and generic leaf implementations."""

    types: dict[str, NodeType] = field(default_factory=dict)
    impls: dict[str, dict[str, Factory]] = field(default_factory=dict)
    defaults: dict[str, str] = field(default_factory=dict)
    generic: dict[str, Factory] = field(default_factory=dict)

    def add_type(self, node_type: NodeType, factory: Factory, impl: str = "default") -> None:
        """Declare a node type with its first (default) implementation."""
        if node_type.id in self.types:
            raise ValueError(f"node type {node_type.id} is already registered")
        self.types[node_type.id] = node_type
        self.impls[node_type.id] = {impl: factory}
        self.defaults[node_type.id] = impl

    def declare_type(self, node_type: NodeType) -> None:
        """Declare a node type without an implementation (a skill: the composition root adds one)."""
        if node_type.id in self.types:
            raise ValueError(f"node type {node_type.id} is already registered")
        self.types[node_type.id] = node_type
        self.impls[node_type.id] = {}

    def add_impl(self, node_id: str, impl: str, factory: Factory, *, default: bool = False) -> None:
        """Register another implementation of an existing node type (``default=True`` makes it the default)."""
        if node_id not in self.types:
            raise RegistryError(f"cannot add implementation {impl!r}: unknown node type {node_id}")
        self.impls[node_id][impl] = factory
        if default or node_id not in self.defaults:
            self.defaults[node_id] = impl

    def add_leaf_impl(self, node_id: str, impl: str, cls: type, *, default: bool = False) -> None:
        """Register a leaf class ``cls(name, ports)`` as an implementation of ``node_id``."""
        self.add_impl(node_id, impl, leaf_factory(cls), default=default)

    def add_generic(self, impl: str, factory: Factory) -> None:
        """An implementation usable for any leaf node type (e.g. ``instant``)."""
        self.generic[impl] = factory

    def node_type(self, node_id: str) -> NodeType:
        try:
            return self.types[node_id]
        except KeyError:
            raise RegistryError(f"unknown node type '{node_id}' (not in the registry)") from None

    def implementation_names(self, node_id: str) -> list[str]:
        names = list(self.impls.get(node_id, {}))
        if node_id in self.types and self.types[node_id].is_leaf:
            names += [g for g in self.generic if g not in names]
        return names

    def factory(self, node_id: str, impl: str | None = None) -> Factory:
        """The factory for ``node_id``'s implementation ``impl`` (None: its default)."""
        node_type = self.node_type(node_id)
        impl = impl or self.defaults.get(node_id)
        if impl is None:
            raise RegistryError(f"node type {node_id} has no implementation registered (only a substitution, "
                                f"e.g. --swap {node_id}=scripted, can give it one here)")
        if impl in self.impls[node_id]:
            return self.impls[node_id][impl]
        if node_type.is_leaf and impl in self.generic:
            return self.generic[impl]
        raise RegistryError(
            f"node type {node_id} has no implementation {impl!r} "
            f"(registered: {', '.join(self.implementation_names(node_id))})"
        )

    def build(self, node_id: str, name: str, ports: PortBinding, children: list, impl: str | None = None) -> Any:
        return self.factory(node_id, impl)(self.node_type(node_id), name, ports, children)


def core_registry() -> Registry:
    """The BT core's node types: controls, decorators and built-in leaves, the decision behaviours, and the
    skill node types without implementations. The composition root (:mod:`namo_bt.nodes`) adds the skills."""
    from namo_bt.bt import catalog, decorators

    registry = Registry()
    decorators.register(registry)
    catalog.register(registry)
    return registry


def tree_nodes_model_xml(registry: Registry, node_ids: list[str] | None = None, indent: str = "  ",
                         subtrees: dict[str, list[Any]] | None = None) -> str:
    """The ``<TreeNodesModel>`` block Groot2 needs for the given (default: all non-builtin) node types, after
    the tree's own SubTree models (``subtrees``: id -> ports with name, direction, type, default)."""
    from xml.sax.saxutils import escape, quoteattr

    from namo_bt.bt.ports import IN, OUT

    ids = node_ids if node_ids is not None else [i for i, t in registry.types.items() if t.category != "builtin"]
    tags = {IN: "input_port", OUT: "output_port"}
    lines = [f"{indent}<TreeNodesModel>"]
    for tree_id, ports in (subtrees or {}).items():
        lines.append(f"{indent * 2}<SubTree ID={quoteattr(tree_id)}>")
        for p in ports:
            typed = f" type={quoteattr(p.type)}" if p.type else ""
            default = f" default={quoteattr(p.default)}" if p.default is not None else ""
            lines.append(f"{indent * 3}<{tags.get(p.direction, 'inout_port')} name={quoteattr(p.name)}{typed}{default}/>")
        lines.append(f"{indent * 2}</SubTree>")
    for node_id in ids:
        t = registry.node_type(node_id)
        lines.append(f"{indent * 2}<{t.kind} ID={quoteattr(t.id)}>")
        for p in t.ports:
            tag = tags.get(p.direction, "inout_port")
            default = "" if p.required or p.default is None else f" default={quoteattr(str(p.default))}"
            head = f"{indent * 3}<{tag} name={quoteattr(p.name)} type={quoteattr(p.type)}{default}"
            lines.append(f"{head}>{escape(p.doc)}</{tag}>" if p.doc else f"{head}/>")
        lines.append(f"{indent * 2}</{t.kind}>")
    lines.append(f"{indent}</TreeNodesModel>")
    return "\n".join(lines)
