"""Load BehaviorTree.CPP v4 XML tree files into py_trees behaviours.

Supported format (what Groot2 writes)::

    <root BTCPP_format="4" main_tree_to_execute="MainTree">
      <BehaviorTree ID="MainTree"> ...one root node... </BehaviorTree>
      <TreeNodesModel> <Action ID="Navigate"> <input_port name="route" type="list[Pose2]"/> </Action> ...
      </TreeNodesModel>
    </root>

Nodes are written compactly (``<Navigate route="{route}"/>``) or explicitly (``<Action ID="Navigate"/>``);
``<SubTree ID="X" _autoremap="true"/>`` inlines BehaviorTree X (one global blackboard). Every node
type resolves through the :class:`~namo_bt.bt.registry.Registry` only; ports are typed and checked here;
every custom (decision/skill) node must be declared in ``<TreeNodesModel>`` with the registered ports.
BT.CPP scripting attributes (``_skipIf``, ``_onSuccess``, ...) and ``<include>`` are refused: a tree
file never runs code. Every problem is a :class:`LoadError` naming file, line and node.
"""

from __future__ import annotations

import xml.parsers.expat
from dataclasses import dataclass, field
from pathlib import Path

import py_trees

from namo_bt.bt.ports import IN, INOUT, OUT, PortBinding, PortError, bind_ports
from namo_bt.bt.registry import (
    LEAF_KINDS,
    NodeType,
    Registry,
    RegistryError,
    default_registry,
)
from namo_bt.bt.safety import Guard
from namo_bt.bt.substitution import Substitution
from namo_bt.errors import UserError

MAX_DEPTH = 64
MAX_ELEMENTS = 20000
GENERIC_TAGS = ("Action", "Condition", "Control", "Decorator")
ALLOWED_META = ("name", "_description", "_autoremap", "_uid", "_fullpath")
PORT_TAGS = {"input_port": IN, "output_port": OUT, "inout_port": INOUT}


class LoadError(UserError):
    """A tree file problem: ``file:line: <node> message``."""

    def __init__(self, file: str, line: int, node: str | None, message: str):
        self.file, self.line, self.node, self.message = file, line, node, message
        where = f"{file}:{line}" if line else file
        super().__init__(f"{where}: {node}: {message}" if node else f"{where}: {message}")


@dataclass
class Element:
    """A parsed XML element with its line number."""

    tag: str
    attrs: dict[str, str]
    line: int
    children: list[Element] = field(default_factory=list)


@dataclass
class NodeInfo:
    """One behaviour of a loaded tree (pre-order)."""

    path: str
    parent: str | None
    node_id: str
    name: str
    kind: str
    category: str
    impl: str
    line: int
    behaviour: py_trees.behaviour.Behaviour


@dataclass
class LoadedTree:
    """Result of loading: the root behaviour, node table and the safety guard's records."""

    file: str
    main_tree: str
    root: py_trees.behaviour.Behaviour
    nodes: list[NodeInfo]
    guard: Guard

    def by_path(self, path: str) -> NodeInfo:
        for info in self.nodes:
            if info.path == path:
                return info
        raise KeyError(path)

    def find(self, name: str) -> list[NodeInfo]:
        return [n for n in self.nodes if n.name == name or n.node_id == name]

    def leaves(self) -> list[NodeInfo]:
        return [n for n in self.nodes if n.kind in LEAF_KINDS]


def parse_xml(data: bytes, file: str) -> Element:
    """Parse XML with expat, keeping line numbers; DOCTYPE/entities are refused."""
    parser = xml.parsers.expat.ParserCreate()
    stack: list[Element] = []
    result: list[Element] = []
    count = [0]

    def start(tag: str, attrs: dict[str, str]) -> None:
        count[0] += 1
        line = parser.CurrentLineNumber
        if len(stack) >= MAX_DEPTH:
            raise LoadError(file, line, None, f"elements nested deeper than {MAX_DEPTH}")
        if count[0] > MAX_ELEMENTS:
            raise LoadError(file, line, None, f"more than {MAX_ELEMENTS} elements")
        el = Element(tag, dict(attrs), line)
        if stack:
            stack[-1].children.append(el)
        else:
            result.append(el)
        stack.append(el)

    def end(tag: str) -> None:
        stack.pop()

    def doctype(*args: object) -> None:
        raise LoadError(file, parser.CurrentLineNumber, None, "DOCTYPE declarations are not allowed")

    parser.StartElementHandler = start
    parser.EndElementHandler = end
    parser.StartDoctypeDeclHandler = doctype
    parser.EntityDeclHandler = doctype
    try:
        parser.Parse(data, True)
    except xml.parsers.expat.ExpatError as exc:
        raise LoadError(file, exc.lineno, None, f"malformed XML: {xml.parsers.expat.errors.messages[exc.code]}") from None
    except RecursionError:
        raise LoadError(file, parser.CurrentLineNumber, None, "document too deeply nested") from None
    if not result:
        raise LoadError(file, 0, None, "empty document")
    return result[0]


@dataclass
class _Context:
    file: str
    registry: Registry
    substitution: Substitution
    trees: dict[str, Element]
    model: dict[str, tuple[str, dict[str, str], int]]
    guard: Guard
    nodes: list[NodeInfo] = field(default_factory=list)
    subtree_stack: list[str] = field(default_factory=list)


def _fail(ctx: _Context, el: Element, message: str, label: str | None = None) -> LoadError:
    return LoadError(ctx.file, el.line, label or f"<{el.tag}>", message)


def _node_label(el: Element, node_id: str) -> str:
    name = el.attrs.get("name")
    return f"<{node_id}> '{name}'" if name and name != node_id else f"<{node_id}>"


def _read_model(ctx: _Context, model_el: Element) -> None:
    for decl in model_el.children:
        if decl.tag not in GENERIC_TAGS + ("SubTree",):
            raise _fail(ctx, decl, "unexpected element in TreeNodesModel")
        node_id = decl.attrs.get("ID")
        if not node_id:
            raise _fail(ctx, decl, "TreeNodesModel entry without ID")
        if decl.tag == "SubTree":
            continue
        ports: dict[str, str] = {}
        for port in decl.children:
            direction = PORT_TAGS.get(port.tag)
            if direction is None:
                if port.tag in ("description", "MetadataFields"):
                    continue
                raise _fail(ctx, port, f"unexpected element in the model of {node_id}")
            pname = port.attrs.get("name")
            if not pname:
                raise _fail(ctx, port, f"port without name in the model of {node_id}")
            ports[pname] = direction
        try:
            node_type = ctx.registry.node_type(node_id)
        except RegistryError as exc:
            raise _fail(ctx, decl, f"declared in TreeNodesModel but {exc}", f"<{node_id}>") from None
        kind = decl.tag
        if kind != node_type.kind:
            raise _fail(ctx, decl, f"declared as {kind} but registered as {node_type.kind}", f"<{node_id}>")
        registered = {p.name: p.direction for p in node_type.ports}
        if ports != registered:
            want = ", ".join(f"{n}({d})" for n, d in sorted(registered.items())) or "none"
            raise _fail(ctx, decl, f"model ports differ from the registered ports: {want}", f"<{node_id}>")
        ctx.model[node_id] = (kind, ports, decl.line)


def _unique_name(name: str, taken: set[str]) -> str:
    if name not in taken:
        taken.add(name)
        return name
    k = 2
    while f"{name}#{k}" in taken:
        k += 1
    taken.add(f"{name}#{k}")
    return f"{name}#{k}"


def _build(ctx: _Context, el: Element, parent_path: str, taken: set[str]) -> py_trees.behaviour.Behaviour:
    if el.tag == "SubTree":
        return _build_subtree(ctx, el, parent_path, taken)
    if el.tag in GENERIC_TAGS:
        node_id = el.attrs.get("ID")
        if not node_id:
            raise _fail(ctx, el, "generic node element needs an ID attribute")
        attrs = {k: v for k, v in el.attrs.items() if k != "ID"}
    else:
        node_id, attrs = el.tag, dict(el.attrs)
    label = _node_label(el, node_id)
    try:
        node_type: NodeType = ctx.registry.node_type(node_id)
    except RegistryError as exc:
        raise _fail(ctx, el, str(exc), label) from None
    if el.tag in GENERIC_TAGS and el.tag != node_type.kind:
        raise _fail(ctx, el, f"written as <{el.tag}> but registered as {node_type.kind}", label)
    if node_type.category != "builtin" and node_id not in ctx.model:
        raise _fail(ctx, el, "custom node is not declared in <TreeNodesModel> (Groot2 needs it)", label)
    for key in attrs:
        if key.startswith("_") and key not in ALLOWED_META:
            raise _fail(ctx, el, f"attribute {key} is BT.CPP scripting, which tree files may not use", label)
    name = attrs.get("name") or node_id
    path = f"{parent_path}/{_unique_name(name, taken)}"
    port_attrs = {k: v for k, v in attrs.items() if k not in ALLOWED_META}
    try:
        bound = bind_ports(node_type.ports, port_attrs)
    except PortError as exc:
        raise _fail(ctx, el, str(exc), label) from None
    n_children = len(el.children)
    if n_children < node_type.min_children or (node_type.max_children is not None and n_children > node_type.max_children):
        if node_type.max_children == 0:
            want = "no children"
        elif node_type.max_children == node_type.min_children:
            want = f"exactly {node_type.min_children} child"
        elif node_type.max_children is None:
            want = f"at least {node_type.min_children} child(ren)"
        else:
            want = f"{node_type.min_children} to {node_type.max_children} children"
        raise _fail(ctx, el, f"{node_type.kind} needs {want}, has {n_children}", label)
    impl: str | None = None
    if node_type.is_leaf:
        hit = ctx.substitution.impl_for(node_id, name, path, node_type.category)
        if hit is not None:
            impl = hit[0]
    try:
        factory = ctx.registry.factory(node_id, impl)
    except RegistryError as exc:
        raise _fail(ctx, el, f"substitution: {exc}", label) from None
    index = len(ctx.nodes)
    ctx.nodes.append(None)  # type: ignore[arg-type]  # placeholder keeps pre-order
    child_taken: set[str] = set()
    children = [_build(ctx, c, path, child_taken) for c in el.children]
    binding = PortBinding.create(path, node_type.ports, bound)
    behaviour = factory(node_type, name, binding, children)
    ctx.guard.protect(behaviour, path, node_type.is_leaf)
    ctx.nodes[index] = NodeInfo(path, parent_path or None, node_id, name, node_type.kind, node_type.category,
                                impl or ctx.registry.defaults[node_id], el.line, behaviour)
    return behaviour


def _build_subtree(ctx: _Context, el: Element, parent_path: str, taken: set[str]) -> py_trees.behaviour.Behaviour:
    tree_id = el.attrs.get("ID")
    label = f"<SubTree> '{tree_id}'"
    if not tree_id:
        raise _fail(ctx, el, "SubTree needs an ID")
    extra = sorted(set(el.attrs) - {"ID", "name", "_autoremap", "_description"})
    if extra:
        raise _fail(ctx, el, f"subtree port remapping ({', '.join(extra)}) is not supported; the blackboard is global", label)
    if el.children:
        raise _fail(ctx, el, "SubTree element must be empty", label)
    if tree_id not in ctx.trees:
        raise _fail(ctx, el, f"no BehaviorTree with ID '{tree_id}' in this file", label)
    if tree_id in ctx.subtree_stack:
        cycle = " -> ".join(ctx.subtree_stack + [tree_id])
        raise _fail(ctx, el, f"recursive subtree: {cycle}", label)
    body = ctx.trees[tree_id]
    ctx.subtree_stack.append(tree_id)
    try:
        # the subtree's root node takes the SubTree element's place (its path has no extra level)
        return _build(ctx, body.children[0], parent_path, taken)
    finally:
        ctx.subtree_stack.pop()


def load_tree_bytes(
    data: bytes,
    file: str = "<string>",
    registry: Registry | None = None,
    substitution: Substitution | None = None,
    main_tree: str | None = None,
) -> LoadedTree:
    """Load a tree from XML bytes (see module docstring)."""
    registry = registry or default_registry()
    substitution = substitution or Substitution()
    substitution.used.clear()
    root_el = parse_xml(data, file)
    if root_el.tag != "root":
        raise LoadError(file, root_el.line, None, f"top element must be <root>, found <{root_el.tag}>")
    fmt = root_el.attrs.get("BTCPP_format")
    if fmt != "4":
        raise LoadError(file, root_el.line, "<root>", f'needs BTCPP_format="4" (found {fmt!r})')
    ctx = _Context(file, registry, substitution, {}, {}, Guard())
    for child in root_el.children:
        if child.tag == "BehaviorTree":
            tree_id = child.attrs.get("ID")
            if not tree_id:
                raise _fail(ctx, child, "BehaviorTree needs an ID")
            if tree_id in ctx.trees:
                raise _fail(ctx, child, f"duplicate BehaviorTree ID '{tree_id}'")
            if len(child.children) != 1:
                raise _fail(ctx, child, f"BehaviorTree '{tree_id}' must have exactly one root node, has {len(child.children)}")
            ctx.trees[tree_id] = child
        elif child.tag == "TreeNodesModel":
            _read_model(ctx, child)
        elif child.tag == "include":
            raise _fail(ctx, child, "<include> is not supported: one self-contained file per mission")
        else:
            raise _fail(ctx, child, "unexpected element under <root>")
    if not ctx.trees:
        raise LoadError(file, root_el.line, "<root>", "no <BehaviorTree> in the file")
    main = main_tree or root_el.attrs.get("main_tree_to_execute")
    if main is None:
        if len(ctx.trees) > 1:
            raise LoadError(file, root_el.line, "<root>", "several trees: set main_tree_to_execute")
        main = next(iter(ctx.trees))
    if main not in ctx.trees:
        raise LoadError(file, root_el.line, "<root>", f"main tree '{main}' is not defined")
    ctx.subtree_stack.append(main)
    root = _build(ctx, ctx.trees[main].children[0], main, set())
    unused = substitution.unused()
    if unused:
        raise LoadError(file, 0, None, f"substitution rule matched no leaf: {unused[0].origin}")
    return LoadedTree(file, main, root, ctx.nodes, ctx.guard)


def load_tree(
    path: str | Path,
    registry: Registry | None = None,
    substitution: Substitution | None = None,
    main_tree: str | None = None,
) -> LoadedTree:
    """Load a tree file; a bare name (``mission``) means a built-in tree from ``trees/``."""
    path = Path(path)
    if not path.exists() and path.parent == Path(".") and path.suffix in ("", ".xml"):
        from namo_bt.trees import tree_path

        builtin = tree_path(path.name)
        if builtin.exists():
            path = builtin
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise LoadError(str(path), 0, None, f"cannot read tree file: {exc.strerror}") from None
    return load_tree_bytes(data, str(path), registry, substitution, main_tree)
