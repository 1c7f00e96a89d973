"""A loaded tree as Groot2 sees a BehaviorTree.CPP tree: node UIDs, subtree instances and the XML.

Our loader inlines every ``<SubTree>``; BT.CPP keeps a SubTree node whose child is the subtree's
root, in a subtree instance of its own. This module rebuilds that shape from the tree file, so Groot2
draws the tree as the file declares it:

* UIDs are given in BT.CPP's creation order, from 1: pre-order, a subtree's nodes right after its
  SubTree node;
* instances are listed main tree first, then in the order their SubTree nodes appear; an instance is
  named as BT.CPP names it (``Plan::3`` for a SubTree without a name, ``parent/child`` when nested);
* a SubTree node shows the status of the subtree's root (as BT.CPP's SubTreeNode does).

The XML is what ``WriteTreeToXML(tree, add_metadata=true)`` writes: ``<BehaviorTree ID _fullpath>``
per instance, ``name`` then ``_uid`` then the ports on every node, and the file's ``<TreeNodesModel>``.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from namo_bt.bt.loader import Element, parse_xml
from namo_bt.errors import UserError

GENERIC_TAGS = ("Action", "Condition", "Control", "Decorator", "SubTree")


@dataclass
class GrootNode:
    uid: int
    tag: str                         # BT.CPP registration name (SubTree for subtree nodes)
    name: str
    attrs: dict[str, str]            # the file's attributes (ports), without name/ID
    behaviour: Any                   # py_trees behaviour whose status it shows
    path: str                        # our node path (the inlined root's, for a SubTree node)
    subtree_id: str = ""             # SubTree nodes: the BehaviorTree ID
    fullpath: str = ""               # SubTree nodes: the instance it opens
    children: list[GrootNode] = field(default_factory=list)


@dataclass
class GrootInstance:
    """One subtree instance: BT.CPP's ``Tree::Subtree``."""

    tree_id: str
    fullpath: str
    root: GrootNode
    nodes: list[GrootNode] = field(default_factory=list)    # creation order

    @property
    def blackboard_name(self) -> str:
        """The name Groot2 asks the blackboard by (the instance name, the tree ID for the main tree)."""
        return self.fullpath or self.tree_id


@dataclass
class GrootTree:
    instances: list[GrootInstance]
    models: ET.Element | None        # the file's <TreeNodesModel>, port descriptions included

    @property
    def nodes(self) -> list[GrootNode]:
        """Every node in status-buffer order (instance by instance)."""
        return [n for inst in self.instances for n in inst.nodes]

    def to_xml(self) -> str:
        root = ET.Element("root", {"BTCPP_format": "4"})
        for inst in self.instances:
            bt = ET.SubElement(root, "BehaviorTree", {"ID": inst.tree_id, "_fullpath": inst.fullpath})
            _node_xml(bt, inst.root)
        models = ET.SubElement(root, "TreeNodesModel")
        if self.models is not None:
            models.extend(list(self.models))
        return ET.tostring(root, encoding="unicode")


def _node_xml(parent: ET.Element, node: GrootNode) -> None:
    if node.tag == "SubTree":
        attrs = {"ID": node.subtree_id, "_fullpath": node.fullpath, "_uid": str(node.uid)}
    else:
        attrs = {"name": node.name, "_uid": str(node.uid)}
    attrs.update(node.attrs)
    el = ET.SubElement(parent, node.tag, attrs)
    if node.tag != "SubTree":
        for child in node.children:
            _node_xml(el, child)


@dataclass
class _Builder:
    trees: dict[str, Element]
    infos: list[Any]                 # the loaded tree's NodeInfo, pre-order
    next_info: int = 0
    next_uid: int = 1
    instances: list[GrootInstance] = field(default_factory=list)

    def take_info(self, el: Element, tag: str) -> Any:
        if self.next_info >= len(self.infos):
            raise ValueError(f"line {el.line}: <{el.tag}> has no loaded node")
        info = self.infos[self.next_info]
        if info.node_id != tag:
            raise ValueError(f"line {el.line}: <{tag}> does not match the loaded node {info.path} <{info.node_id}>")
        self.next_info += 1
        return info

    def instance(self, tree_id: str, fullpath: str, root_el: Element) -> GrootInstance:
        inst = GrootInstance(tree_id, fullpath, root=None)  # type: ignore[arg-type]
        self.instances.append(inst)
        inst.root = self.node(root_el, inst)
        return inst

    def node(self, el: Element, inst: GrootInstance) -> GrootNode:
        uid, self.next_uid = self.next_uid, self.next_uid + 1
        if el.tag == "SubTree":
            return self.subtree_node(el, inst, uid)
        tag = el.attrs.get("ID", el.tag) if el.tag in GENERIC_TAGS else el.tag
        info = self.take_info(el, tag)
        attrs = {k: v for k, v in el.attrs.items() if k not in ("name", "ID")}
        node = GrootNode(uid, tag, el.attrs.get("name", tag), attrs, info.behaviour, info.path)
        inst.nodes.append(node)
        node.children = [self.node(child, inst) for child in el.children]
        return node

    def subtree_node(self, el: Element, inst: GrootInstance, uid: int) -> GrootNode:
        tree_id = el.attrs.get("ID", "")
        if tree_id not in self.trees:
            raise ValueError(f"line {el.line}: no BehaviorTree {tree_id!r}")
        prefix = f"{inst.fullpath}/" if inst.fullpath else ""
        fullpath = prefix + (el.attrs["name"] if "name" in el.attrs else f"{tree_id}::{uid}")
        node = GrootNode(uid, "SubTree", el.attrs.get("name", tree_id),
                         {k: v for k, v in el.attrs.items() if k not in ("name", "ID")}, None, "", tree_id, fullpath)
        inst.nodes.append(node)
        body = self.trees[tree_id].children
        if len(body) != 1:
            raise ValueError(f"BehaviorTree {tree_id!r} must have one root node")
        sub = self.instance(tree_id, fullpath, body[0])
        node.behaviour, node.path = sub.root.behaviour, sub.root.path
        return node


def groot_tree(tree: Any) -> GrootTree:
    """The Groot2 view of a :class:`~namo_bt.bt.loader.LoadedTree` (UserError if the file changed since)."""
    try:
        data = Path(tree.file).read_bytes()
    except OSError as exc:
        raise UserError(f"{tree.file}: cannot read the tree file for Groot2 ({exc.strerror})") from None
    doc = parse_xml(data, tree.file)             # refuses DOCTYPE/entities: ElementTree may then read it
    trees = {el.attrs.get("ID", ""): el for el in doc.children if el.tag == "BehaviorTree"}
    models = ET.fromstring(data).find("TreeNodesModel")
    main = trees.get(tree.main_tree)
    if main is None or len(main.children) != 1:
        raise UserError(f"{tree.file}: no BehaviorTree {tree.main_tree!r} with one root node")
    builder = _Builder(trees, list(tree.nodes))
    try:
        builder.instance(tree.main_tree, "", main.children[0])
    except ValueError as exc:
        raise UserError(f"{tree.file}: cannot map the loaded tree onto the file for Groot2 ({exc})") from None
    if builder.next_info != len(builder.infos):
        raise UserError(f"{tree.file}: {len(builder.infos) - builder.next_info} loaded node(s) not found in the file")
    return GrootTree(builder.instances, models)
