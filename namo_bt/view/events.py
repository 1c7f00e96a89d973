"""Timeline events derived from snapshot tick records: plans, replans, relocations, contact switches,
failures, LLM calls, safety faults and the end of the mission.

The tree does not log events as such; they are read off the blackboard and status changes that the
snapshot records carry (``plan``, ``replans``, ``relocation``, ``contact_mode``, ``llm_calls`` keys, nodes
turning FAILURE, ``faults``). :class:`EventDeriver` works incrementally, so a live log is scanned once.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any


class EventKind(StrEnum):
    PLAN = "plan"
    REPLAN = "replan"
    RELOCATE = "relocate"
    CONTACT = "contact"
    FAILURE = "failure"
    LLM = "llm"
    FAULT = "fault"
    END = "end"


def _pose(p: Any) -> str:
    if isinstance(p, (list, tuple)) and len(p) >= 2:
        return f"({float(p[0]):.2f}, {float(p[1]):.2f})"
    return str(p)


def plan_text(plan: Any) -> str:
    """One line for a planning result: the selected hypothesis and how many were feasible."""
    if not isinstance(plan, dict):
        return str(plan)[:80]
    hyps = plan.get("hypotheses") or []
    sel = plan.get("selected")
    label = hyps[sel].get("label", "?") if isinstance(sel, int) and 0 <= sel < len(hyps) else "none feasible"
    feasible = sum(1 for h in hyps if isinstance(h, dict) and h.get("feasible"))
    return f"{label} ({feasible}/{len(hyps)} hypotheses feasible)"


def contact_mode(value: Any) -> dict[str, str] | None:
    """``{"face", "anchor"}`` from a logged contact mode (a ContactMode's fields or a [face, anchor] pair)."""
    if isinstance(value, dict) and "face" in value:
        return {"face": str(value["face"]), "anchor": str(value.get("anchor", "?"))}
    if isinstance(value, (list, tuple)) and len(value) == 2:
        return {"face": str(value[0]), "anchor": str(value[1])}
    return None


def _bb_events(prev: dict[str, Any], bb: dict[str, Any]) -> list[tuple[EventKind, str]]:
    out: list[tuple[EventKind, str]] = []
    if "plan" in bb and bb["plan"] is not None:
        out.append((EventKind.PLAN, plan_text(bb["plan"])))
    if isinstance(bb.get("replans"), int) and bb["replans"] > (prev.get("replans") or 0):
        out.append((EventKind.REPLAN, f"#{bb['replans']}"))
    rel = bb.get("relocation")
    if isinstance(rel, dict):
        out.append((EventKind.RELOCATE, f"{rel.get('obstacle', '?')} to {_pose(rel.get('target'))}"))
    mode = contact_mode(bb.get("contact_mode"))
    if mode is not None and mode != contact_mode(prev.get("contact_mode")):
        out.append((EventKind.CONTACT, f"{mode['face']} face, anchor {mode['anchor']}"))
    if isinstance(bb.get("llm_calls"), int) and bb["llm_calls"] > (prev.get("llm_calls") or 0):
        out.append((EventKind.LLM, f"call #{bb['llm_calls']}"))
    return out


@dataclass
class EventDeriver:
    """Events of records ``0..done`` of one log, each ``{"i", "tick", "t", "kind", "text"}``."""

    kinds: dict[str, str] = field(default_factory=dict)     # node path -> kind (header); failures of
    done: int = 0                                            # Conditions and composites are routine
    events: list[dict[str, Any]] = field(default_factory=list)
    _bb: dict[str, Any] = field(default_factory=dict)
    _msg: dict[str, str] = field(default_factory=dict)
    _root: str = ""

    def advance(self, records: list[dict[str, Any]], offset: int, upto: int) -> None:
        """Scan the records with global index ``done..upto`` (``records[0]`` has index ``offset``)."""
        for i in range(max(self.done, offset), upto):
            self._scan(i, records[i - offset])
        self.done = max(self.done, upto)

    def since(self, n: int) -> list[dict[str, Any]]:
        return self.events[n:]

    def _add(self, i: int, rec: dict[str, Any], kind: EventKind, text: str) -> None:
        self.events.append({"i": i, "tick": rec.get("tick"), "t": rec.get("t"), "kind": kind.value, "text": text})

    def _scan(self, i: int, rec: dict[str, Any]) -> None:
        bb = rec.get("bb") or {}
        self._msg.update(rec.get("msg") or {})
        for kind, text in _bb_events(self._bb, bb):
            self._add(i, rec, kind, text)
        self._bb.update({k: bb[k] for k in ("replans", "llm_calls", "contact_mode") if k in bb})
        for path, status in (rec.get("status") or {}).items():
            if status == "FAILURE" and self.kinds.get(path, "Action") == "Action":
                why = self._msg.get(path) or ""
                self._add(i, rec, EventKind.FAILURE, path.rsplit("/", 1)[-1] + (f": {why}" if why else ""))
        for fault in rec.get("faults") or []:
            self._add(i, rec, EventKind.FAULT, str(fault))
        root = str(rec.get("root", ""))
        if root in ("SUCCESS", "FAILURE") and root != self._root:
            self._add(i, rec, EventKind.END, f"mission tree {root}")
        self._root = root
