"""Leaf substitution: swap any leaf, by node type, instance name, path glob or category, for another
registered implementation — without editing the tree file.

Rules file (YAML)::

    swap:
      - match: PushWithSwitching        # node type id, instance name or path (fnmatch glob)
        impl: scripted
      - match: "MainTree/*/NavigateToGoal"
        impl: failure
      - category: skill                 # every skill leaf
        impl: scripted

The short form ``swap: {PushWithSwitching: scripted}`` and the CLI forms ``--swap NODE=IMPL`` and
``--swap category:skill=IMPL`` are equivalent. The first matching rule wins. A rule that matches no leaf, or names an implementation
the node type does not have, is a load error.
"""

from __future__ import annotations

import fnmatch
from dataclasses import dataclass, field
from pathlib import Path

from namo_bt.errors import UserError
from namo_bt.yaml_file import read_yaml_file

#: the leaf categories a rule may name (registry node categories)
CATEGORIES = ("skill", "decision", "builtin")


class SubstitutionError(UserError):
    """A malformed rules file or ``--swap`` option."""


@dataclass(frozen=True)
class Rule:
    """Swap leaves matching ``match`` (type id / name / path glob) or ``category`` to ``impl``."""

    impl: str
    match: str | None = None
    category: str | None = None
    origin: str = "rule"
    required: bool = True          # a rule that matches no leaf is an error (not so for built-in rules)

    def matches(self, node_id: str, name: str, path: str, category: str) -> bool:
        if self.category is not None and self.category != category:
            return False
        if self.match is None:
            return True
        return any(fnmatch.fnmatchcase(s, self.match) for s in (node_id, name, path))


@dataclass
class Substitution:
    """An ordered list of rules; tracks which were used so unused ones can be reported."""

    rules: list[Rule] = field(default_factory=list)
    used: set[int] = field(default_factory=set)

    def impl_for(self, node_id: str, name: str, path: str, category: str) -> tuple[str, Rule] | None:
        for i, rule in enumerate(self.rules):
            if rule.matches(node_id, name, path, category):
                self.used.add(i)
                return rule.impl, rule
        return None

    def unused(self) -> list[Rule]:
        return [r for i, r in enumerate(self.rules) if i not in self.used and r.required]

    def extend(self, other: Substitution) -> Substitution:
        return Substitution(self.rules + other.rules)


def parse_swap(option: str) -> Rule:
    """``NODE=IMPL`` or ``category:CATEGORY=IMPL`` from the command line."""
    node, sep, impl = option.partition("=")
    if not sep or not node.strip() or not impl.strip():
        raise SubstitutionError(f"--swap {option!r}: expected NODE=IMPL or category:CATEGORY=IMPL")
    node = node.strip()
    if node.startswith("category:"):
        category = node[len("category:"):].strip()
        if category not in CATEGORIES:
            raise SubstitutionError(f"--swap {option!r}: unknown category {category!r} "
                                    f"(expected one of {', '.join(CATEGORIES)})")
        return Rule(impl=impl.strip(), category=category, origin=f"--swap {option}")
    return Rule(impl=impl.strip(), match=node, origin=f"--swap {option}")


def from_swaps(options: list[str] | None) -> Substitution:
    return Substitution([parse_swap(o) for o in options or []])


def from_data(data: object, origin: str) -> Substitution:
    """Rules from parsed YAML data (see module docstring)."""
    if not isinstance(data, dict) or set(data) - {"swap"}:
        raise SubstitutionError(f"{origin}: expected a mapping with one key 'swap'")
    swap = data.get("swap") or []
    rules: list[Rule] = []
    if isinstance(swap, dict):
        for node, impl in swap.items():
            if not isinstance(node, str) or not isinstance(impl, str):
                raise SubstitutionError(f"{origin}: swap entry {node!r}: expected NODE: IMPL strings")
            rules.append(Rule(impl=impl, match=node, origin=f"{origin}: {node}"))
        return Substitution(rules)
    if not isinstance(swap, list):
        raise SubstitutionError(f"{origin}: 'swap' must be a list of rules or a mapping")
    for i, entry in enumerate(swap):
        where = f"{origin}: swap[{i}]"
        if not isinstance(entry, dict) or set(entry) - {"match", "category", "impl"}:
            raise SubstitutionError(f"{where}: expected keys match/category and impl")
        impl, match, category = entry.get("impl"), entry.get("match"), entry.get("category")
        if not isinstance(impl, str) or not impl:
            raise SubstitutionError(f"{where}: 'impl' must be a non-empty string")
        if match is None and category is None:
            raise SubstitutionError(f"{where}: give 'match' or 'category'")
        if (match is not None and not isinstance(match, str)) or (category is not None and not isinstance(category, str)):
            raise SubstitutionError(f"{where}: 'match' and 'category' must be strings")
        rules.append(Rule(impl=impl, match=match, category=category, origin=where))
    return Substitution(rules)


def load_rules(path: str | Path) -> Substitution:
    """Read a YAML rules file."""
    data = read_yaml_file(path, SubstitutionError, "substitution rules file")
    return from_data(data, str(path))
