"""Typed node parameters and blackboard ports.

A node type declares :class:`PortSpec` s. In a tree file each port attribute is either a literal
(``timeout_ms="500"``, parsed and checked against the port type at load time) or a blackboard
reference ``{key}`` (``{=}`` means "the key named like the port"), whose declared type in
:mod:`namo_bt.bt.keys` must match the port type. At run time a behaviour reads and writes its ports
through a :class:`PortBinding`, never by key name, so a tree can remap keys without code changes.

The binding's blackboard client is attached to its behaviour (:meth:`PortBinding.attach`, done by the
loader), so py_trees' blackboard display, activity stream and visitors see every key the node reads or
writes. Reading an input whose key is unset raises :class:`PortUnset` (the loaded tree turns it into the
leaf's FAILURE naming port and key) unless the caller passes the value to use instead, as BT.CPP's
``getInput(...)`` returns an error the caller must handle.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import py_trees

from namo_bt.bt.keys import KEYS, KeySpec

IN, OUT, INOUT = "input", "output", "inout"
SCALAR_TYPES = ("int", "float", "bool", "str")
_REF = re.compile(r"^\{([A-Za-z_][A-Za-z0-9_]*|=)\}$")
_NO_DEFAULT = object()


class PortError(ValueError):
    """A port value that does not fit its declaration (the loader adds file, line and node)."""


class PortUnset(PortError):
    """An input port read at run time whose blackboard key holds no value (a missing producer)."""

    def __init__(self, owner: str, port: str, key: str):
        super().__init__(f"{owner}: input port '{port}' reads blackboard key '{key}', which is unset")
        self.owner, self.port, self.key = owner, port, key


@dataclass(frozen=True)
class PortSpec:
    """One declared port: name, type name, direction, default (a literal or ``{key}``), meaning.

    ``choices`` restricts a ``str`` literal; ``minimum`` bounds an ``int``/``float`` literal.
    """

    name: str
    type: str
    direction: str = IN
    default: Any = _NO_DEFAULT
    doc: str = ""
    choices: tuple[str, ...] = ()
    minimum: float | None = None

    @property
    def required(self) -> bool:
        return self.default is _NO_DEFAULT


def in_port(name: str, type: str, default: Any = _NO_DEFAULT, doc: str = "", **kw: Any) -> PortSpec:
    return PortSpec(name, type, IN, default, doc, **kw)


def out_port(name: str, type: str, default: Any = _NO_DEFAULT, doc: str = "") -> PortSpec:
    """An output port; ``default=None`` makes it optional and unbound unless the tree names a key."""
    return PortSpec(name, type, OUT, default, doc)


def inout_port(name: str, type: str, default: Any = _NO_DEFAULT, doc: str = "") -> PortSpec:
    return PortSpec(name, type, INOUT, default, doc)


@dataclass(frozen=True)
class BoundValue:
    """A port after load-time checking: either a parsed literal or a blackboard key."""

    literal: Any = None
    key: str | None = None


def reregister_client(client: py_trees.blackboard.Client) -> None:
    """Put ``client`` and its key registrations back into py_trees' blackboard registry after
    ``Blackboard.clear()`` (which forgets every client), so display and activity stream still see them."""
    py_trees.blackboard.Blackboard.clients[client.unique_identifier] = client.name
    for key in sorted(client.read):
        client.register_key(key, access=py_trees.common.Access.READ)
    for key in sorted(client.write):
        client.register_key(key, access=py_trees.common.Access.WRITE)


def blackboard_ref(text: str, port: PortSpec) -> str | None:
    """The key of a ``{key}`` / ``{=}`` reference, or None when ``text`` is a literal."""
    m = _REF.match(text.strip())
    if not m:
        return None
    return port.name if m.group(1) == "=" else m.group(1)


def parse_literal(text: str, port: PortSpec) -> Any:
    """Parse a literal attribute value for ``port`` (raises :class:`PortError`)."""
    t, s = port.type, text.strip()
    if t == "int":
        try:
            value: Any = int(s)
        except ValueError:
            raise PortError(f"port '{port.name}' expects an int, got {text!r}") from None
    elif t == "float":
        try:
            value = float(s)
        except ValueError:
            raise PortError(f"port '{port.name}' expects a float, got {text!r}") from None
        if not math.isfinite(value):
            raise PortError(f"port '{port.name}' expects a finite float, got {text!r}")
    elif t == "bool":
        low = s.lower()
        if low not in ("true", "false", "1", "0"):
            raise PortError(f"port '{port.name}' expects true/false, got {text!r}")
        value = low in ("true", "1")
    elif t == "str":
        value = text
        if port.choices and value not in port.choices:
            raise PortError(f"port '{port.name}' must be one of {', '.join(port.choices)}, got {text!r}")
    else:
        raise PortError(f"port '{port.name}' of type {t} must be a blackboard reference like {{key}}, got {text!r}")
    if port.minimum is not None and t in ("int", "float") and value < port.minimum:
        raise PortError(f"port '{port.name}' must be >= {port.minimum:g}, got {text!r}")
    return value


#: type names a model (e.g. one Groot2 or BT.CPP wrote) may use for ours
TYPE_ALIASES = {"std::string": "str", "string": "str", "double": "float", "float": "float", "int": "int",
                "unsigned": "int", "uint": "int", "long": "int", "bool": "bool", "boolean": "bool"}

#: ``resolve(key) -> (key, None)`` for a blackboard key or ``(None, text)`` for a literal (SubTree remapping)
Resolver = Callable[[str], tuple[str | None, str | None]]


@dataclass
class KeyTable:
    """The blackboard keys one loaded tree may use: the built-in ones and those the tree declares.

    A key a tree names that is not built in is typed on first use, as BT.CPP's blackboard types an entry
    when a port first creates it: the port's type (or a SubTree model port's ``type``) becomes the key's;
    every later port on that key must agree.
    """

    specs: dict[str, KeySpec] = field(default_factory=lambda: dict(KEYS))
    origin: dict[str, str] = field(default_factory=dict)     # declared key -> where it was first typed
    written: set[str] = field(default_factory=set)           # keys some output port sets
    current: str = ""                                        # the node being bound, for messages
    current_at: tuple[str, int, str] = ("", 0, "")           # (file, line, node label) of that node
    origin_at: dict[str, tuple[str, int, str]] = field(default_factory=dict)

    def declared(self) -> dict[str, KeySpec]:
        """The keys this tree added to the built-in ones."""
        return {k: v for k, v in self.specs.items() if k not in KEYS}

    def unwritten(self) -> list[str]:
        """Declared keys that ports read but nothing writes (a typo, or a missing producer)."""
        return [k for k in self.declared() if k not in self.written]

    def check(self, key: str, type_name: str, where: str, direction: str = IN) -> None:
        """Type ``key`` on first use, or check ``type_name`` against its type (raises :class:`PortError`)."""
        if direction != IN:
            self.written.add(key)
        spec = self.specs.get(key)
        if spec is None:
            here = f"{self.current} {where}".strip()
            self.specs[key] = KeySpec(key, type_name, f"declared by the tree ({here})")
            self.origin[key] = here
            self.origin_at[key] = self.current_at
            return
        if type_name == "any" or spec.type == "any":
            if spec.type == "any" and type_name != "any" and key in self.origin:
                self.specs[key] = KeySpec(key, type_name, spec.doc)      # an untyped declaration gets typed
            return
        if type_name != spec.type:
            first = f" (typed {spec.type} by {self.origin[key]})" if key in self.origin else ""
            raise PortError(f"{where} has type {type_name} but key '{key}' holds {spec.type}{first}")


def bind_port(port: PortSpec, text: str | None, keys: KeyTable | None = None,
              resolve: Resolver | None = None) -> BoundValue:
    """Check one port's attribute (None: not given, use the default) and bind it.

    ``keys`` types and checks blackboard keys (default: the built-in keys only); ``resolve`` maps a key
    written inside a SubTree to the key (or literal) it is remapped to.
    """
    if text is None:
        if port.required:
            raise PortError(f"missing required port '{port.name}' ({port.type})")
        default = port.default
        if isinstance(default, str) and blackboard_ref(default, port):
            text = default
        else:
            return BoundValue(literal=default)
    key = blackboard_ref(text, port)
    if key is not None and resolve is not None:
        key, literal = resolve(key)
        if key is None:
            if port.direction != IN:
                raise PortError(f"{port.direction} port '{port.name}' is remapped to the literal {literal!r}; "
                                f"it needs a blackboard key")
            return BoundValue(literal=parse_literal(literal or "", port))
    if key is None:
        if port.direction != IN:
            raise PortError(f"{port.direction} port '{port.name}' needs a blackboard reference like {{key}}, got {text!r}")
        return BoundValue(literal=parse_literal(text, port))
    if keys is None:
        spec = KEYS.get(key)
        if spec is None:
            raise PortError(f"port '{port.name}' references unknown blackboard key '{key}' (see namo_bt.bt.keys)")
        if port.type not in ("any", spec.type):
            raise PortError(f"port '{port.name}' has type {port.type} but key '{key}' holds {spec.type}")
    else:
        keys.check(key, port.type, f"port '{port.name}'", port.direction)
    return BoundValue(key=key)


def bind_ports(specs: tuple[PortSpec, ...], attrs: dict[str, str], keys: KeyTable | None = None,
               resolve: Resolver | None = None) -> dict[str, BoundValue]:
    """Bind every declared port; unknown attributes are errors."""
    names = {p.name for p in specs}
    unknown = sorted(set(attrs) - names)
    if unknown:
        allowed = ", ".join(sorted(names)) or "none"
        raise PortError(f"unknown port(s) {', '.join(unknown)} (declared: {allowed})")
    return {p.name: bind_port(p, attrs.get(p.name), keys, resolve) for p in specs}


@dataclass
class PortBinding:
    """Run-time access to a node's ports; blackboard keys are registered with the right access.

    :meth:`attach` creates the client with py_trees' ``Behaviour.attach_blackboard_client``, so
    ``behaviour.blackboards`` lists it; a binding used on its own (tests) makes its client on first use.
    """

    owner: str
    values: dict[str, BoundValue] = field(default_factory=dict)
    specs: dict[str, PortSpec] = field(default_factory=dict)
    _client: py_trees.blackboard.Client | None = field(default=None, init=False, repr=False)

    def _register(self, client: py_trees.blackboard.Client) -> py_trees.blackboard.Client:
        for name, bound in self.values.items():
            if bound.key is None:
                continue
            direction = self.specs[name].direction if name in self.specs else IN
            if direction in (IN, INOUT):
                client.register_key(bound.key, access=py_trees.common.Access.READ)
            if direction in (OUT, INOUT):
                client.register_key(bound.key, access=py_trees.common.Access.WRITE)
        return client

    @classmethod
    def create(cls, owner: str, specs: tuple[PortSpec, ...], values: dict[str, BoundValue]) -> PortBinding:
        return cls(owner, dict(values), {p.name: p for p in specs})

    @property
    def client(self) -> py_trees.blackboard.Client:
        """The blackboard client holding this node's keys (made on first use when not attached)."""
        if self._client is None:
            self._client = self._register(py_trees.blackboard.Client(name=self.owner))
        return self._client

    def attach(self, behaviour: py_trees.behaviour.Behaviour) -> None:
        """Register this binding's client with ``behaviour`` (py_trees ``attach_blackboard_client``)."""
        if self._client is None:
            self._client = self._register(behaviour.attach_blackboard_client(name=self.owner))
        elif all(c is not self._client for c in behaviour.blackboards):
            behaviour.blackboards.append(self._client)

    def key(self, name: str) -> str | None:
        return self.values[name].key

    def bound(self, name: str) -> bool:
        """Whether port ``name`` is declared and bound to a blackboard key."""
        return name in self.values and self.values[name].key is not None

    def get(self, name: str, default: Any = _NO_DEFAULT) -> Any:
        """The port's value: the literal, or the blackboard value.

        An unset key raises :class:`PortUnset` naming port and key, unless ``default`` is given: then the
        key may be unset and ``default`` is returned (the caller says what "unset" means for it).
        """
        bound = self.values[name]
        if bound.key is None:
            return bound.literal
        try:
            return self.client.get(bound.key)
        except KeyError:
            if default is _NO_DEFAULT:
                raise PortUnset(self.owner, name, bound.key) from None
            return default

    def set(self, name: str, value: Any) -> None:
        """Write an output port's blackboard key."""
        bound = self.values[name]
        if bound.key is None:
            raise PortError(f"{self.owner}: port '{name}' is not bound to a blackboard key")
        self.client.set(bound.key, value)

    def set_if_bound(self, name: str, value: Any) -> None:
        """Write an optional output port (e.g. ``error_code``) when the tree bound it to a key."""
        if self.bound(name):
            self.client.set(self.values[name].key, value)
