"""Typed node parameters and blackboard ports.

A node type declares :class:`PortSpec` s. In a tree file each port attribute is either a literal
(``timeout_ms="500"``, parsed and checked against the port type at load time) or a blackboard
reference ``{key}`` (``{=}`` means "the key named like the port"), whose declared type in
:mod:`namo_bt.bt.keys` must match the port type. At run time a behaviour reads and writes its ports
through a :class:`PortBinding`, never by key name, so a tree can remap keys without code changes.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Any

import py_trees

from namo_bt.bt.keys import KEYS

IN, OUT, INOUT = "input", "output", "inout"
SCALAR_TYPES = ("int", "float", "bool", "str")
_REF = re.compile(r"^\{([A-Za-z_][A-Za-z0-9_]*|=)\}$")
_NO_DEFAULT = object()


class PortError(ValueError):
    """A port value that does not fit its declaration (the loader adds file, line and node)."""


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
    return PortSpec(name, type, OUT, default, doc)


def inout_port(name: str, type: str, default: Any = _NO_DEFAULT, doc: str = "") -> PortSpec:
    return PortSpec(name, type, INOUT, default, doc)


@dataclass(frozen=True)
class BoundValue:
    """A port after load-time checking: either a parsed literal or a blackboard key."""

    literal: Any = None
    key: str | None = None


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


def bind_port(port: PortSpec, text: str | None) -> BoundValue:
    """Check one port's attribute (None: not given, use the default) and bind it."""
    if text is None:
        if port.required:
            raise PortError(f"missing required port '{port.name}' ({port.type})")
        default = port.default
        if isinstance(default, str) and blackboard_ref(default, port):
            text = default
        else:
            return BoundValue(literal=default)
    key = blackboard_ref(text, port)
    if key is None:
        if port.direction != IN:
            raise PortError(f"{port.direction} port '{port.name}' needs a blackboard reference like {{key}}, got {text!r}")
        return BoundValue(literal=parse_literal(text, port))
    spec = KEYS.get(key)
    if spec is None:
        raise PortError(f"port '{port.name}' references unknown blackboard key '{key}' (see namo_bt.bt.keys)")
    if port.type not in ("any", spec.type):
        raise PortError(f"port '{port.name}' has type {port.type} but key '{key}' holds {spec.type}")
    return BoundValue(key=key)


def bind_ports(specs: tuple[PortSpec, ...], attrs: dict[str, str]) -> dict[str, BoundValue]:
    """Bind every declared port; unknown attributes are errors."""
    names = {p.name for p in specs}
    unknown = sorted(set(attrs) - names)
    if unknown:
        allowed = ", ".join(sorted(names)) or "none"
        raise PortError(f"unknown port(s) {', '.join(unknown)} (declared: {allowed})")
    return {p.name: bind_port(p, attrs.get(p.name)) for p in specs}


@dataclass
class PortBinding:
    """Run-time access to a node's ports; blackboard keys are registered with the right access."""

    owner: str
    values: dict[str, BoundValue] = field(default_factory=dict)
    specs: dict[str, PortSpec] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self._client = py_trees.blackboard.Client(name=self.owner)
        for name, bound in self.values.items():
            if bound.key is None:
                continue
            direction = self.specs[name].direction if name in self.specs else IN
            if direction in (IN, INOUT):
                self._client.register_key(bound.key, access=py_trees.common.Access.READ)
            if direction in (OUT, INOUT):
                self._client.register_key(bound.key, access=py_trees.common.Access.WRITE)

    @classmethod
    def create(cls, owner: str, specs: tuple[PortSpec, ...], values: dict[str, BoundValue]) -> PortBinding:
        return cls(owner, dict(values), {p.name: p for p in specs})

    def key(self, name: str) -> str | None:
        return self.values[name].key

    def get(self, name: str, default: Any = None) -> Any:
        """The port's value: the literal, or the blackboard value (``default`` when the key is unset)."""
        bound = self.values[name]
        if bound.key is None:
            return bound.literal
        try:
            return self._client.get(bound.key)
        except KeyError:
            return default

    def set(self, name: str, value: Any) -> None:
        """Write an output port's blackboard key."""
        bound = self.values[name]
        if bound.key is None:
            raise PortError(f"{self.owner}: port '{name}' is not bound to a blackboard key")
        self._client.set(bound.key, value)
