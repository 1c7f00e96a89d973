"""One configuration: every tunable of planning and execution, loaded from a namespaced YAML file.

``namo-bt plan|run|sim --config FILE`` (and the benchmarks) read a YAML file whose top-level keys are
namespaces, as Nav2's parameter files are: each namespace maps onto one existing parameter dataclass and
its keys onto that dataclass's fields (SI units and radians, as in the code, unless a name says ``_deg``).

====================  =====================================================================================
``planner``           the scene's cost weights and safety margin (:class:`~namo_bt.scene.PlannerParams`):
                      set keys override the scene file's own ``planner:`` section, the rest keep the scene's
``relocation``        candidate targets and their checks (:class:`~namo_bt.planning.relocation.RelocationParams`)
``push_search``       the object push-path search (:class:`~namo_bt.planning.push_search.PushSearchParams`)
``search.coarse``,    the two Hybrid A* passes of every navigation query, the planner's and the skills'
``search.fine``       (:class:`~namo_bt.planning.hybrid_astar.SearchConfig`)
``navigation``        the planner's navigation queries (:class:`~namo_bt.planning.settings.NavigationParams`)
``dependencies``      the effort of one dependency expansion
                      (:class:`~namo_bt.planning.dependencies.ExpansionParams`)
``push_execution``    the pushing skills (:class:`~namo_bt.skills.push_config.PushConfig`, with the nested
                      ``mode_params``: :class:`~namo_bt.contact.ModeSelectionParams`)
``path_following``    the base's path follower (:class:`~namo_bt.skills.drive.FollowParams`): approach,
                      repositioning and Navigate; goal tolerances are each caller's (ports, push_search)
``navigate``          the Navigate leaf's own planning and progress watch
                      (:class:`~namo_bt.skills.drive.NavigateParams`)
====================  =====================================================================================

A file may give any subset; the rest keeps its default. Validation is strict: an unknown key, a value
of the wrong type or one out of range (a number below zero where the default is not negative, zero or
less for the keys in :data:`POSITIVE`) is a :class:`ConfigError` (a :class:`~namo_bt.errors.UserError`:
exit code 2) naming the file, the dotted key and what is allowed. Fields that another option decides are not settable here:
the pusher (``--pusher``), the skills' planning mode (lock-step or not) and control period (the
backend's), and the push executor's stand-off and acceptance tolerances, which *are* the push search's
``standoff``, ``pos_tol`` and ``yaw_tol`` (one place for shared tolerances).

:meth:`NamoConfig.effective` is the whole effective configuration as plain data (every value, defaults
included); it goes into ``report.json`` and ``namo-bt plan --json`` under ``config``. The documented
example ``namo_bt/config_default.yaml`` is :func:`example_yaml` (a test keeps the two equal).
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import re
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import yaml

from namo_bt.errors import UserError
from namo_bt.planning.dependencies import ExpansionParams
from namo_bt.planning.hybrid_astar import COARSE, FINE
from namo_bt.planning.navigation import PLANNERS
from namo_bt.planning.push_search import PushSearchParams
from namo_bt.planning.relocation import RelocationParams
from namo_bt.planning.settings import NavigationParams, PlanningSettings, SearchPasses
from namo_bt.scene import PlannerParams, Scene
from namo_bt.skills.drive import FollowParams, NavigateParams
from namo_bt.skills.push_config import PushConfig
from namo_bt.yaml_file import read_yaml_file

EXAMPLE_FILE = Path(__file__).resolve().parent / "config_default.yaml"
#: the ``--config`` option's help, the same on every command that takes it
CONFIG_HELP = ("YAML file of tunables, namespaced planner, relocation, push_search, search, navigation, "
               "dependencies, push_execution, path_following, navigate (every key optional; defaults and "
               "documentation: "
               "namo_bt/config_default.yaml)")


class ConfigError(UserError, ValueError):
    """A configuration file is unreadable or invalid; the message names the file and the dotted key."""


@dataclass(frozen=True)
class Section:
    """One namespace: its dotted key, the dataclass instance its values merge over, and the fields it
    leaves out (``fixed``: field -> what sets it instead)."""

    key: str
    default: Any
    fixed: Mapping[str, str] = field(default_factory=dict)
    doc: str = ""


#: the namespaces, in file order
SECTIONS: tuple[Section, ...] = (
    Section("planner", PlannerParams(), doc="overrides the scene file's planner: section (keys set here win)"),
    Section("relocation", RelocationParams(), fixed={"push": "the push_search namespace"},
            doc="candidate targets of a relocation"),
    Section("push_search", PushSearchParams(), fixed={"pusher": "--pusher / --plan-pusher"},
            doc="object push-path search (the pusher is --pusher's)"),
    Section("search.coarse", COARSE, doc="first Hybrid A* pass of every navigation query (planner and skills)"),
    Section("search.fine", FINE, doc="second pass, when the coarse one fails"),
    Section("navigation", NavigationParams(), doc="the planner's navigation queries"),
    Section("dependencies", ExpansionParams(),
            doc="the effort of one dependency expansion (a key blocker that cannot be relocated directly)"),
    Section("push_execution", PushConfig(),
            fixed={"contact": "--pusher", "async_planning": "the backend (inline when lock-step)",
                   "control_dt": "the backend's control period", "standoff": "push_search.standoff",
                   "accept_position_tolerance": "push_search.pos_tol",
                   "accept_yaw_tolerance": "push_search.yaw_tol", "search": "the search namespace",
                   "follow": "the path_following namespace", "navigate": "the navigate namespace"},
            doc="the pushing skills (stand-off and acceptance tolerances are push_search's)"),
    Section("path_following", FollowParams(),
            fixed={"position_tolerance": "each caller (the Navigate leaf's ports, push_search.pos_tol)",
                   "yaw_tolerance": "each caller (the Navigate leaf's ports)"},
            doc="the base's path follower (approach, repositioning, Navigate)"),
    Section("navigate", NavigateParams(), doc="the Navigate leaf's own planning and progress watch"),
)

#: numbers that must be above zero: a spacing, step, resolution, speed or time limit of 0 never moves or
#: never ends, and a shot interval of 0 divides by zero. ``*`` stands for one namespace level (coarse, fine).
POSITIVE = frozenset({
    "relocation.candidate_spacing", "relocation.level_limits", "relocation.nav_time_limit",
    "push_search.step", "push_search.pos_tol", "push_search.yaw_tol", "push_search.lattice_xy",
    "push_search.lattice_yaw", "push_search.heuristic_weight",
    "search.*.lattice", "search.*.step", "search.*.heuristic_resolution", "search.*.heuristic_weight",
    "search.*.shot_every",
    "navigation.time_limit", "navigation.grid_resolution", "navigation.max_reference_paths",
    "dependencies.max_hypotheses", "dependencies.aux_options", "dependencies.max_blocker_retries",
    "dependencies.max_relocations",
    "push_execution.push_speed", "push_execution.min_push_speed", "push_execution.path_step",
    "push_execution.stall_time", "push_execution.contact_speed", "push_execution.contact_timeout",
    "push_execution.backoff_speed", "push_execution.backoff_timeout", "push_execution.retreat_timeout",
    "push_execution.plan_time_limit", "push_execution.slide_timeout", "push_execution.reverse_leg_step",
    "push_execution.position_tolerance", "push_execution.yaw_tolerance",
    "push_execution.mode_params.push_step", "push_execution.mode_params.position_tolerance",
    "push_execution.mode_params.yaw_tolerance",
    "path_following.lookahead", "path_following.max_speed", "path_following.max_turn_rate",
    "path_following.stall_time", "navigate.plan_time_limit", "navigate.progress_time",
})

#: string keys with a fixed set of values (dotted key -> the values)
CHOICES: dict[str, tuple[str, ...]] = {"push_execution.planner": PLANNERS,
                                       "push_execution.mode_params.effect": ("nominal", "sticking")}


@dataclass(frozen=True)
class NamoConfig:
    """A loaded configuration: what the file set (``explicit``) merged over each section's default."""

    source: str = "<defaults>"
    explicit: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)

    def section(self, key: str, base: Any = None) -> Any:
        """The effective dataclass of namespace ``key``: the file's values over ``base`` (default: its default)."""
        sec = _section(key)
        return _merge(sec.default if base is None else base, self.explicit.get(key, {}))

    # -- the typed views the planner and the skills take ------------------------------------------------
    @property
    def push_search(self) -> PushSearchParams:
        return self.section("push_search")

    @property
    def relocation(self) -> RelocationParams:
        return replace(self.section("relocation"), push=self.push_search)

    @property
    def dependencies(self) -> ExpansionParams:
        return self.section("dependencies")

    @property
    def planning(self) -> PlanningSettings:
        search = SearchPasses(self.section("search.coarse"), self.section("search.fine"))
        return PlanningSettings(self.relocation, self.section("navigation"), search)

    def push_config(self, contact: str = "lcr", async_planning: bool = True) -> PushConfig:
        """The pushing skills' tunables for pusher ``contact``, sharing the push search's tolerances."""
        ps = self.push_search
        return replace(self.section("push_execution"), contact=contact, async_planning=async_planning,
                       standoff=ps.standoff, accept_position_tolerance=ps.pos_tol, accept_yaw_tolerance=ps.yaw_tol,
                       search=self.planning.search.passes, follow=self.section("path_following"),
                       navigate=self.section("navigate"))

    def scene(self, scene: Scene) -> Scene:
        """``scene`` with the ``planner`` namespace's values over its own planner section."""
        if not self.explicit.get("planner"):
            return scene
        return replace(scene, planner=self.section("planner", scene.planner))

    def effective(self, scene: Scene | None = None) -> dict[str, Any]:
        """Every namespace's effective values as plain data (``planner``: resolved against ``scene``)."""
        out: dict[str, Any] = {}
        for sec in SECTIONS:
            base = scene.planner if sec.key == "planner" and scene is not None else None
            _nest(out, sec.key, _plain(self.section(sec.key, base), sec.fixed))
        return out


DEFAULTS = NamoConfig()


def load_config(path: str | Path | None) -> NamoConfig:
    """The configuration in the YAML file ``path`` (None: the defaults); ConfigError when invalid."""
    if path is None:
        return DEFAULTS
    data = read_yaml_file(path, ConfigError, "configuration file")
    return NamoConfig(str(path), parse_config(data, str(path)))


def parse_config(data: Any, source: str = "<config>") -> dict[str, dict[str, Any]]:
    """The validated, converted values of a configuration document, by dotted namespace."""
    if data is None:
        return {}
    namespaces = _namespace_tree()
    explicit: dict[str, dict[str, Any]] = {}
    _walk(data, namespaces, "", source, explicit)
    return explicit


def _namespace_tree() -> dict[str, Any]:
    """Top-level keys -> Section, or a dict of sub-keys -> Section (``search``)."""
    tree: dict[str, Any] = {}
    for sec in SECTIONS:
        _nest(tree, sec.key, sec)
    return tree


def _nest(out: dict[str, Any], key: str, value: Any) -> None:
    """``out[key] = value``, a dotted key ("search.fine") one level down (``out["search"]["fine"]``)."""
    head, _, tail = key.partition(".")
    if tail:
        out.setdefault(head, {})[tail] = value
    else:
        out[head] = value


def _walk(data: Any, tree: dict[str, Any], prefix: str, source: str, out: dict[str, dict[str, Any]]) -> None:
    where = prefix.rstrip(".") or "the top level"
    if not isinstance(data, Mapping):
        raise ConfigError(f"{source}: {where}: expected a mapping of {_allowed(tree)}, got {_kind(data)}")
    for key, value in data.items():
        node = tree.get(key) if isinstance(key, str) else None
        if node is None:
            raise ConfigError(f"{source}: {prefix}{key}: unknown key (allowed at {where}: {_allowed(tree)})")
        if isinstance(node, Section):
            out[node.key] = _fields(value if value is not None else {}, node.default, node.fixed,
                                    f"{prefix}{key}", source)
        else:
            _walk(value if value is not None else {}, node, f"{prefix}{key}.", source, out)


def _fields(data: Any, default: Any, fixed: Mapping[str, str], where: str, source: str) -> dict[str, Any]:
    """The converted values of one dataclass's mapping (nested dataclasses as nested dicts)."""
    names = [f.name for f in dataclasses.fields(default) if f.name not in fixed]
    if not isinstance(data, Mapping):
        raise ConfigError(f"{source}: {where}: expected a mapping of {', '.join(names)}, got {_kind(data)}")
    hints = typing.get_type_hints(type(default))
    out: dict[str, Any] = {}
    for key, value in data.items():
        if key not in names:
            why = f" here: it is set by {fixed[key]}" if key in fixed else ""
            raise ConfigError(f"{source}: {where}.{key}: unknown key{why} (allowed: {', '.join(names)})")
        out[key] = _convert(value, hints[key], getattr(default, key), f"{where}.{key}", source)
    try:
        _merge(default, out)           # the dataclass's own checks (e.g. PushConfig's)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{source}: {where}: {exc}") from None
    return out


def _convert(value: Any, hint: Any, default: Any, where: str, source: str) -> Any:
    """``value`` as type ``hint`` (int -> float allowed, bool never a number), or ConfigError."""
    if dataclasses.is_dataclass(hint):
        return _fields(value if value is not None else {}, default, {}, where, source)
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        return _convert(value, next(a for a in args if a is not type(None)), default, where, source)
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise ConfigError(f"{source}: {where}: expected a list of {_type_name(args[0])}, got {_kind(value)}")
        if not (len(args) == 2 and args[1] is Ellipsis) and len(value) != len(args):
            raise ConfigError(f"{source}: {where}: expected a list of {len(args)} values, got {len(value)}")
        item_types = [args[0]] * len(value) if args[-1] is Ellipsis else list(args)
        items = tuple(_convert(v, t, None, f"{where}[{i}]", source)
                      for i, (v, t) in enumerate(zip(value, item_types, strict=True)))
        for i, v in enumerate(items):
            _check_range(v, where, default, f"{where}[{i}]", source)
        return items
    ok = {float: isinstance(value, int | float) and not isinstance(value, bool),
          int: isinstance(value, int) and not isinstance(value, bool),
          bool: isinstance(value, bool), str: isinstance(value, str)}.get(hint)
    if ok is None:
        raise ConfigError(f"{source}: {where}: this key cannot be configured (type {hint})")
    if not ok:
        raise ConfigError(f"{source}: {where}: expected {_type_name(hint)}, got {_kind(value)}")
    if hint is float and not math.isfinite(value):
        raise ConfigError(f"{source}: {where}: expected a finite number, got {value!r}")
    choices = CHOICES.get(where)
    if choices is not None and value not in choices:
        raise ConfigError(f"{source}: {where}: expected one of {', '.join(choices)}, got {value!r}")
    if default is not None:
        _check_range(value, where, default, where, source)
    return float(value) if hint is float else value


def _check_range(value: Any, key: str, default: Any, where: str, source: str) -> None:
    """Numbers of POSITIVE keys must be > 0; other numbers >= 0 unless the default (or one of a list's
    defaults) is negative: those keys are signed (e.g. a depth in front of a face, a yaw offset)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return
    defaults = default if isinstance(default, tuple | list) else (default,)
    signed = any(isinstance(d, int | float) and not isinstance(d, bool) and d < 0 for d in defaults)
    if _positive(key) and value <= 0:
        raise ConfigError(f"{source}: {where}: must be above zero, got {value!r}")
    if not signed and value < 0:
        raise ConfigError(f"{source}: {where}: must not be negative, got {value!r}")


def _positive(key: str) -> bool:
    parts = key.split(".")
    return key in POSITIVE or (len(parts) == 3 and f"{parts[0]}.*.{parts[2]}" in POSITIVE)


def _merge(base: Any, values: Mapping[str, Any]) -> Any:
    """``base`` with ``values`` (nested dicts merged into nested dataclasses)."""
    changes = {k: _merge(getattr(base, k), v) if isinstance(v, dict) else v for k, v in values.items()}
    return replace(base, **changes) if changes else base


def _plain(value: Any, fixed: Mapping[str, str] | tuple[str, ...] = ()) -> Any:
    """A dataclass (or value) as YAML/JSON data: mappings, lists, numbers, strings."""
    if dataclasses.is_dataclass(value):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value) if f.name not in fixed}
    if isinstance(value, tuple | list):
        return [_plain(v) for v in value]
    return value


def _section(key: str) -> Section:
    for sec in SECTIONS:
        if sec.key == key:
            return sec
    raise KeyError(key)


def _allowed(tree: Mapping[str, Any]) -> str:
    return ", ".join(tree)


def _type_name(t: Any) -> str:
    return {float: "a number", int: "an integer", bool: "true or false", str: "a string"}.get(t, str(t))


def _kind(value: Any) -> str:
    if isinstance(value, bool):
        return f"{str(value).lower()}"
    if isinstance(value, Mapping):
        return "a mapping"
    if isinstance(value, list):
        return "a list"
    return "nothing" if value is None else f"{type(value).__name__} {value!r}"


# ======================================================================================================
# The documented example file
# ======================================================================================================

_COMMENT = re.compile(r"^\s+(\w+)\s*:[^#]*#\s?(?P<text>.*)$")


def field_comments(cls: type) -> dict[str, str]:
    """The inline ``# ...`` comment of each field in ``cls``'s source (for the example file)."""
    try:
        lines = inspect.getsource(cls).splitlines()
    except (OSError, TypeError):
        return {}
    out = {}
    for line in lines:
        m = _COMMENT.match(line)
        if m and m.group(1) not in out:
            out[m.group(1)] = m.group("text").strip()
    return out


def example_yaml() -> str:
    """The documented example configuration: every settable key with its default and its comment."""
    head = [line.rstrip() for line in _EXAMPLE_HEAD.strip("\n").splitlines()]
    lines = [("# " + line).rstrip() for line in head] + [""]
    previous = ""
    for sec in SECTIONS:
        top, _, sub = sec.key.partition(".")
        if top != previous:
            lines += [""] if previous else []
            if sub:
                lines.append(f"{top}:")
        previous = top
        indent = "  " if sub else ""
        lines.append(f"{indent}{sub or top}:{'  # ' + sec.doc if sec.doc else ''}")
        lines += _value_lines(sec.default, tuple(sec.fixed), indent + "  ")
    return "\n".join(lines).rstrip() + "\n"


def _value_lines(obj: Any, fixed: tuple[str, ...], indent: str) -> list[str]:
    comments = field_comments(type(obj))
    out = []
    for f in dataclasses.fields(obj):
        if f.name in fixed:
            continue
        value = getattr(obj, f.name)
        text = "; ".join(t for t in (_degrees(value), comments.get(f.name, "")) if t)
        note = f"  # {text}" if text else ""
        if dataclasses.is_dataclass(value):
            out.append(f"{indent}{f.name}:{note}")
            out += _value_lines(value, (), indent + "  ")
            continue
        text = yaml.safe_dump(_plain(value), default_flow_style=True, width=1000).strip()
        text = text.removesuffix("\n...").removesuffix("...").strip()
        out.append(f"{indent}{f.name}: {text}{note}")
    return out


def _degrees(value: Any) -> str:
    """``"= N deg"`` for a float that is a whole number of degrees in radians (e.g. 0.1396... = 8 deg)."""
    if not isinstance(value, float) or value == 0.0 or round(value, 3) == value:
        return ""
    deg = math.degrees(value)
    return f"= {round(deg):g} deg" if abs(deg - round(deg)) < 1e-6 else ""


_EXAMPLE_HEAD = """
The namo-bt configuration with every default (namo-bt plan|run|sim SCENE --config FILE).

Generated by `python -m namo_bt.config > namo_bt/config_default.yaml`; a test keeps it equal to the code.
Copy the keys you want to change into your own file: every key is optional, an unknown key, a value of
the wrong type or out of range (negative where the default is not; zero for sizes, steps, speeds and
time limits) is an error (exit code 2). Lengths in metres, angles in radians (unless a name says _deg),
times in seconds. The effective configuration of a run is in its report.json under "config".
"""


if __name__ == "__main__":
    print(example_yaml(), end="")
