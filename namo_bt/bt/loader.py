"""Load BehaviorTree.CPP v4 XML tree files into py_trees behaviours.

Supported format (what Groot2 and BT.CPP write)::

    <root BTCPP_format="4" main_tree_to_execute="MainTree">
      <include path="common.xml"/>                       (optional, relative to this file)
      <BehaviorTree ID="MainTree"> ...one root node... </BehaviorTree>
      <TreeNodesModel> <Action ID="Navigate"> <input_port name="route" type="list[Pose2]"/> </Action> ...
      </TreeNodesModel>                                   (optional)
    </root>

Nodes are written compactly (``<Navigate route="{route}"/>``) or explicitly (``<Action ID="Navigate"/>``).
Every node type resolves through the :class:`~namo_bt.bt.registry.Registry` only: ports and their types
come from the registry, and a ``<TreeNodesModel>`` entry, when there is one, must agree with it (kind, port
names, directions and types), or the file is a load error naming both.

SubTrees follow BT.CPP: ``<SubTree ID="X" target="{goal}" speed="0.3" _autoremap="true"/>`` maps the
subtree's key ``target`` to the caller's ``goal`` and its ``speed`` to a literal; with ``_autoremap`` every
other key is the caller's key of the same name, without it the subtree's other keys are private to that
instance. A ``<SubTree ID="X">`` model may give port defaults (used when the instance does not remap the
port) and types. Blackboard keys that are not built in (:mod:`namo_bt.bt.keys`) are declared by the tree:
typed on first use by the port that names them, and checked on every later use.

BT.CPP scripting attributes (``_skipIf``, ``_onSuccess``, ...) are refused: a tree file never runs code.
Every problem is a :class:`LoadError` naming file, line and node.
"""

from __future__ import annotations

import xml.parsers.expat
from dataclasses import dataclass, field
from pathlib import Path

import py_trees

from namo_bt.bt.ports import (
    IN,
    INOUT,
    OUT,
    TYPE_ALIASES,
    KeyTable,
    PortBinding,
    PortError,
    bind_ports,
    blackboard_ref,
    in_port,
)
from namo_bt.bt.registry import (
    LEAF_KINDS,
    NodeType,
    Registry,
    RegistryError,
)
from namo_bt.bt.safety import Guard
from namo_bt.bt.substitution import Substitution
from namo_bt.errors import UserError

MAX_DEPTH = 64
MAX_ELEMENTS = 20000
MAX_INCLUDE_DEPTH = 8
SUBTREE_META = ("ID", "name", "_autoremap", "_description", "_uid", "_fullpath")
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
    file: str = ""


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
    rule: str | None = None        # the substitution rule that chose ``impl`` (None: the default)


@dataclass
class LoadedTree:
    """Result of loading: the root behaviour, node table and the safety guard's records."""

    file: str
    main_tree: str
    root: py_trees.behaviour.Behaviour
    nodes: list[NodeInfo]
    guard: Guard
    keys: KeyTable = field(default_factory=KeyTable)
    files: list[str] = field(default_factory=list)     # the file and every file it includes
    subtree_models: dict[str, list] = field(default_factory=dict)   # SubTree id -> its model's ports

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
        el = Element(tag, dict(attrs), line, file=file)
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
    except LookupError as exc:          # an XML declaration naming an encoding Python does not know
        raise LoadError(file, 1, None, f"malformed XML: {exc}") from None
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
    keys: KeyTable = field(default_factory=KeyTable)
    subtree_models: dict[str, dict[str, _ModelPort]] = field(default_factory=dict)
    files: list[str] = field(default_factory=list)
    instances: int = 0


@dataclass(frozen=True)
class _ModelPort:
    """A port of a ``<TreeNodesModel>`` entry."""

    name: str
    direction: str
    type: str | None
    default: str | None
    line: int


@dataclass
class _Scope:
    """How the keys written inside one SubTree instance map onto the blackboard (BT.CPP remapping)."""

    remap: dict[str, str] = field(default_factory=dict)   # local key -> the SubTree attribute's text
    parent: _Scope | None = None
    autoremap: bool = True
    private: str = ""                                      # prefix of this instance's private keys

    def resolve(self, key: str) -> tuple[str | None, str | None]:
        """``(blackboard key, None)`` or ``(None, literal text)`` for ``{key}`` written in this scope."""
        if self.parent is None:
            return key, None
        if key in self.remap:
            text = self.remap[key]
            ref = blackboard_ref(text, in_port(key, "any"))
            return self.parent.resolve(ref) if ref is not None else (None, text)
        if self.autoremap:
            return self.parent.resolve(key)
        return f"{self.private}{key}", None


def _fail(ctx: _Context, el: Element, message: str, label: str | None = None) -> LoadError:
    return LoadError(el.file or ctx.file, el.line, label or f"<{el.tag}>", message)


def _node_label(el: Element, node_id: str) -> str:
    name = el.attrs.get("name")
    return f"<{node_id}> '{name}'" if name and name != node_id else f"<{node_id}>"


def _model_ports(ctx: _Context, decl: Element, node_id: str) -> dict[str, _ModelPort]:
    ports: dict[str, _ModelPort] = {}
    for port in decl.children:
        direction = PORT_TAGS.get(port.tag)
        if direction is None:
            if port.tag in ("description", "MetadataFields"):
                continue
            raise _fail(ctx, port, f"unexpected element in the model of {node_id}")
        pname = port.attrs.get("name")
        if not pname:
            raise _fail(ctx, port, f"port without name in the model of {node_id}")
        ports[pname] = _ModelPort(pname, direction, port.attrs.get("type"), port.attrs.get("default"), port.line)
    return ports


def model_type(type_name: str | None) -> str | None:
    """Our type name for a model's ``type`` attribute (BT.CPP/Groot2 spellings accepted); None: untyped."""
    if not type_name:
        return None
    return TYPE_ALIASES.get(type_name, type_name)


def _check_model_against_registry(ctx: _Context, decl: Element, node_id: str, ports: dict[str, _ModelPort]) -> None:
    label = f"<{node_id}>"
    try:
        node_type = ctx.registry.node_type(node_id)
    except RegistryError as exc:
        raise _fail(ctx, decl, f"declared in TreeNodesModel but {exc}", label) from None
    if decl.tag != node_type.kind:
        raise _fail(ctx, decl, f"the model declares a {decl.tag}, the registry has a {node_type.kind}", label)
    registered = {p.name: p for p in node_type.ports}
    declared = {n: m.direction for n, m in ports.items()}
    # a model may leave out an optional output that is unbound by default (error_code, error_msg): a tree
    # that does not name it cannot use it, so models written before such a port existed stay valid
    expected = {n: p.direction for n, p in registered.items()
                if n in declared or not (p.direction == OUT and p.default is None)}
    if declared != expected:
        want = ", ".join(f"{n}({d})" for n, d in sorted(expected.items())) or "none"
        have = ", ".join(f"{n}({d})" for n, d in sorted(declared.items())) or "none"
        raise _fail(ctx, decl, f"the model's ports [{have}] differ from the registered ports [{want}]", label)
    for name, mport in ports.items():
        typed = model_type(mport.type)
        if typed is not None and typed != registered[name].type:
            raise LoadError(decl.file or ctx.file, mport.line, label,
                            f"port '{name}' is type {mport.type} in the model but {registered[name].type} "
                            f"in the registry")


def _read_model(ctx: _Context, model_el: Element) -> None:
    for decl in model_el.children:
        if decl.tag not in GENERIC_TAGS + ("SubTree",):
            raise _fail(ctx, decl, "unexpected element in TreeNodesModel")
        node_id = decl.attrs.get("ID")
        if not node_id:
            raise _fail(ctx, decl, "TreeNodesModel entry without ID")
        ports = _model_ports(ctx, decl, node_id)
        if decl.tag == "SubTree":
            ctx.subtree_models[node_id] = ports
            continue
        _check_model_against_registry(ctx, decl, node_id, ports)
        ctx.model[node_id] = (decl.tag, {n: m.direction for n, m in ports.items()}, decl.line)


def _unique_name(name: str, taken: set[str]) -> str:
    if name not in taken:
        taken.add(name)
        return name
    k = 2
    while f"{name}#{k}" in taken:
        k += 1
    taken.add(f"{name}#{k}")
    return f"{name}#{k}"


def _build(ctx: _Context, el: Element, parent_path: str, taken: set[str],
           scope: _Scope, instance_name: str | None = None) -> py_trees.behaviour.Behaviour:
    """Build one element; ``instance_name`` is the name of the SubTree element this one stands for."""
    if el.tag == "SubTree":
        return _build_subtree(ctx, el, parent_path, taken, scope)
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
    for key in attrs:
        if key.startswith("_") and key not in ALLOWED_META:
            raise _fail(ctx, el, f"attribute {key} is BT.CPP scripting, which tree files may not use", label)
    name = instance_name or attrs.get("name") or node_id
    path = f"{parent_path}/{_unique_name(name, taken)}"
    port_attrs = {k: v for k, v in attrs.items() if k not in ALLOWED_META}
    try:
        ctx.keys.current = f"{label} at {Path(el.file or ctx.file).name}:{el.line}"
        ctx.keys.current_at = (el.file or ctx.file, el.line, label)
        bound = bind_ports(node_type.ports, port_attrs, ctx.keys, scope.resolve)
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
    rule: str | None = None
    if node_type.is_leaf:
        hit = ctx.substitution.impl_for(node_id, name, path, node_type.category)
        if hit is not None:
            impl, rule = hit[0], hit[1].origin
    try:
        factory = ctx.registry.factory(node_id, impl)
    except RegistryError as exc:
        raise _fail(ctx, el, f"substitution: {exc}", label) from None
    index = len(ctx.nodes)
    ctx.nodes.append(None)  # type: ignore[arg-type]  # placeholder keeps pre-order
    child_taken: set[str] = set()
    children = [_build(ctx, c, path, child_taken, scope) for c in el.children]
    binding = PortBinding.create(path, node_type.ports, bound)
    behaviour = factory(node_type, name, binding, children)
    if any(b.key is not None for b in bound.values()):
        binding.attach(behaviour)        # py_trees' display, activity stream and visitors see its keys
    try:
        ctx.guard.protect(behaviour, path, node_type.is_leaf, binding)
    except TypeError as exc:
        raise _fail(ctx, el, f"implementation {impl or ctx.registry.defaults[node_id]!r}: {exc}", label) from None
    ctx.nodes[index] = NodeInfo(path, parent_path or None, node_id, name, node_type.kind, node_type.category,
                                impl or ctx.registry.defaults[node_id], el.line, behaviour, rule)
    return behaviour


def _subtree_scope(ctx: _Context, el: Element, tree_id: str, parent: _Scope) -> _Scope:
    """The scope of one SubTree instance: its remapped ports, model defaults and ``_autoremap``."""
    auto = el.attrs.get("_autoremap", "false").strip().lower()
    if auto not in ("true", "false", "1", "0"):
        raise _fail(ctx, el, f"_autoremap must be true or false, got {el.attrs['_autoremap']!r}",
                    f"<SubTree> '{tree_id}'")
    remap = {k: v for k, v in el.attrs.items() if k not in SUBTREE_META}
    model = ctx.subtree_models.get(tree_id, {})
    if model:
        unknown = sorted(set(remap) - set(model))
        if unknown:
            raise _fail(ctx, el, f"remaps {', '.join(unknown)}, which the SubTree model of '{tree_id}' does "
                                 f"not declare (declared: {', '.join(sorted(model)) or 'none'})",
                        f"<SubTree> '{tree_id}'")
        for name, mport in model.items():
            if name not in remap and mport.default is not None:
                remap[name] = mport.default
    ctx.instances += 1
    scope = _Scope(remap, parent, auto in ("true", "1"), f"{tree_id}@{ctx.instances}.")
    for name, mport in model.items():
        typed = model_type(mport.type)
        key, _literal = scope.resolve(name)
        if typed is not None and key is not None:
            try:
                ctx.keys.check(key, typed, f"SubTree '{tree_id}' port '{name}'")
            except PortError as exc:
                raise _fail(ctx, el, str(exc), f"<SubTree> '{tree_id}'") from None
    return scope


def _build_subtree(ctx: _Context, el: Element, parent_path: str, taken: set[str],
                   parent_scope: _Scope) -> py_trees.behaviour.Behaviour:
    tree_id = el.attrs.get("ID")
    label = f"<SubTree> '{tree_id}'"
    if not tree_id:
        raise _fail(ctx, el, "SubTree needs an ID")
    if el.children:
        raise _fail(ctx, el, "SubTree element must be empty", label)
    if tree_id not in ctx.trees:
        known = ", ".join(sorted(ctx.trees))
        raise _fail(ctx, el, f"no BehaviorTree with ID '{tree_id}' (defined: {known})", label)
    if tree_id in ctx.subtree_stack:
        cycle = " -> ".join(ctx.subtree_stack + [tree_id])
        raise _fail(ctx, el, f"recursive subtree: {cycle}", label)
    scope = _subtree_scope(ctx, el, tree_id, parent_scope)
    body = ctx.trees[tree_id]
    ctx.subtree_stack.append(tree_id)
    try:
        # the subtree's root node takes the SubTree element's place (its path has no extra level)
        return _build(ctx, body.children[0], parent_path, taken, scope, el.attrs.get("name"))
    finally:
        ctx.subtree_stack.pop()


def _read_file(path: Path, el: Element | None, ctx: _Context | None) -> bytes:
    try:
        return path.read_bytes()
    except OSError as exc:
        if el is not None and ctx is not None:
            raise _fail(ctx, el, f"cannot read included file {path}: {exc.strerror}", "<include>") from None
        raise LoadError(str(path), 0, None, f"cannot read tree file: {exc.strerror}") from None


def _include(ctx: _Context, el: Element, including: str, depth: int) -> None:
    """``<include path="..."/>``: the file's BehaviorTrees and models join this tree (its main tree does not)."""
    if "ros_pkg" in el.attrs:
        raise _fail(ctx, el, "ros_pkg includes need ROS; give a path relative to this file", "<include>")
    rel = el.attrs.get("path")
    if not rel:
        raise _fail(ctx, el, "include needs a path attribute", "<include>")
    if depth >= MAX_INCLUDE_DEPTH:
        raise _fail(ctx, el, f"includes nested deeper than {MAX_INCLUDE_DEPTH}", "<include>")
    base = Path(including).parent if not including.startswith("<") else Path(".")
    path = (base / rel).resolve()
    if str(path) in ctx.files:
        raise _fail(ctx, el, f"{rel} is included twice (or includes itself)", "<include>")
    data = _read_file(path, el, ctx)
    _collect(ctx, parse_xml(data, str(path)), str(path), depth + 1)


def _collect(ctx: _Context, root_el: Element, file: str, depth: int) -> None:
    """Read one file's <root>: its includes, BehaviorTrees and TreeNodesModel."""
    ctx.files.append(str(Path(file).resolve()) if not file.startswith("<") else file)
    if root_el.tag != "root":
        raise LoadError(file, root_el.line, None, f"top element must be <root>, found <{root_el.tag}>")
    fmt = root_el.attrs.get("BTCPP_format")
    if fmt != "4":
        raise LoadError(file, root_el.line, "<root>", f'needs BTCPP_format="4" (found {fmt!r})')
    for child in root_el.children:
        if child.tag == "BehaviorTree":
            tree_id = child.attrs.get("ID")
            if not tree_id:
                raise _fail(ctx, child, "BehaviorTree needs an ID")
            if tree_id in ctx.trees:
                first = ctx.trees[tree_id]
                raise _fail(ctx, child, f"duplicate BehaviorTree ID '{tree_id}' (first at {first.file}:{first.line})")
            if len(child.children) != 1:
                raise _fail(ctx, child, f"BehaviorTree '{tree_id}' must have exactly one root node, has {len(child.children)}")
            ctx.trees[tree_id] = child
        elif child.tag == "TreeNodesModel":
            _read_model(ctx, child)
        elif child.tag == "include":
            _include(ctx, child, file, depth)
        else:
            raise _fail(ctx, child, "unexpected element under <root>")


def load_tree_bytes(
    data: bytes,
    file: str = "<string>",
    registry: Registry | None = None,
    substitution: Substitution | None = None,
    main_tree: str | None = None,
) -> LoadedTree:
    """Load a tree from XML bytes (see module docstring)."""
    if registry is None:
        raise TypeError("load_tree needs the node registry: namo_bt.nodes.default_registry() (the composition "
                        "root) or your own")
    substitution = substitution or Substitution()
    substitution.used.clear()
    root_el = parse_xml(data, file)
    ctx = _Context(file, registry, substitution, {}, {}, Guard())
    _collect(ctx, root_el, file, 0)
    if not ctx.trees:
        raise LoadError(file, root_el.line, "<root>", "no <BehaviorTree> in the file")
    main = main_tree or root_el.attrs.get("main_tree_to_execute")
    if main is None:
        own = [t for t, el in ctx.trees.items() if el.file == file]
        if len(own) > 1:
            raise LoadError(file, root_el.line, "<root>",
                            f"several trees ({', '.join(own)}): set main_tree_to_execute or --main-tree")
        main = own[0] if own else next(iter(ctx.trees))
    if main not in ctx.trees:
        raise LoadError(file, root_el.line, "<root>",
                        f"main tree '{main}' is not defined (defined: {', '.join(sorted(ctx.trees))})")
    ctx.subtree_stack.append(main)
    root = _build(ctx, ctx.trees[main].children[0], main, set(), _Scope())
    unwritten = ctx.keys.unwritten()
    if unwritten:
        key = unwritten[0]
        at_file, at_line, at_node = ctx.keys.origin_at[key]
        raise LoadError(at_file, at_line, at_node, f"reads blackboard key '{key}', which no node writes and "
                                                   f"which is not built in (see `namo-bt tree --keys`)")
    unused = substitution.unused()
    if unused:
        raise LoadError(file, 0, None, f"substitution rule matched no leaf: {unused[0].origin}")
    return LoadedTree(file, main, root, ctx.nodes, ctx.guard, ctx.keys, ctx.files,
                      {k: list(v.values()) for k, v in ctx.subtree_models.items()})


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
    data = _read_file(path, None, None)
    return load_tree_bytes(data, str(path), registry, substitution, main_tree)
