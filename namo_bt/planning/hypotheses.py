"""The plan document of a NAMO planning call: hypotheses H = (pi, B, sigma, G) with their costs (Eq. 2) and
the selected one (Eq. 3). Plain data shared by the planning stages (:mod:`namo_bt.planning.stages`), the
CLI (``namo-bt plan --json``), the plots and the mission report."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from namo_bt.geometry import Pose2
from namo_bt.planning.blockers import ReferencePath
from namo_bt.planning.relocation import Relocation
from namo_bt.scene import Scene


@dataclass
class Hypothesis:
    """H = (pi, B, sigma, G) of Eq. 2 with its costs; ``relocations`` are in execution order."""

    label: str
    strategy: str                                   # "navigation-only" | "namo"
    feasible: bool
    reason: str | None = None
    J_nav: float | None = None
    J_man: float = 0.0
    J_total: float | None = None
    route: list[Pose2] = field(default_factory=list)
    blockers: list[str] = field(default_factory=list)
    auxiliary: list[str] = field(default_factory=list)
    dependencies: list[tuple[str, str]] = field(default_factory=list)
    relocations: list[Relocation] = field(default_factory=list)
    initial_blockers: list[str] = field(default_factory=list)
    reference: ReferencePath | None = None
    world_after: Scene | None = None

    def to_json(self) -> dict:
        out: dict[str, Any] = {"label": self.label, "strategy": self.strategy, "feasible": self.feasible}
        if not self.feasible:
            out["reason"] = self.reason or "infeasible"
        out["J_nav"] = _r(self.J_nav)
        out["J_man"] = _r(self.J_man)
        out["J_total"] = _r(self.J_total)
        if self.feasible:
            out["route"] = [p.as_deg_list() for p in self.route]
        if self.strategy == "namo" or self.feasible:
            out["blockers"] = list(self.blockers)
            out["auxiliary"] = list(self.auxiliary)
            out["dependencies"] = [list(d) for d in self.dependencies]
            out["relocations"] = [r.to_json() for r in self.relocations]
        return out


def _r(v: float | None) -> float | None:
    return None if v is None else round(float(v), 4)


@dataclass
class NamoPlan:
    scene: Scene
    hypotheses: list[Hypothesis]
    selected: int | None
    timing_s: dict[str, float]
    reference_paths: list[ReferencePath] = field(default_factory=list)
    nav_queries: int = 0
    pusher: str = "lcr"                     # the pusher the relocations were planned for
    margin_relaxed_from: float | None = None    # the scene's safety margin, when no route kept it (scene has the used one)

    def _pusher_note(self) -> str:
        return "" if self.pusher == "lcr" else f" (pusher {self.pusher})"

    @property
    def selected_hypothesis(self) -> Hypothesis | None:
        return None if self.selected is None else self.hypotheses[self.selected]

    def to_json(self) -> dict:
        """The plan document (README: `namo-bt plan --json`); a ``pusher`` entry is added when it is not the default ``lcr``."""
        out: dict[str, Any] = {
            "scene": self.scene.name,
            "selected": self.selected,
            "hypotheses": [h.to_json() for h in self.hypotheses],
            "timing_s": {k: round(v, 4) for k, v in self.timing_s.items()},
        }
        if self.pusher != "lcr":
            out["pusher"] = self.pusher
        if self.margin_relaxed_from is not None:
            out["safety_margin"] = {"scene": self.margin_relaxed_from, "used": self.scene.planner.safety_margin}
        return out

    def margin_note(self) -> str:
        """One line saying that (and how far) the safety margin was relaxed, or ''."""
        if self.margin_relaxed_from is None:
            return ""
        return (f"safety margin relaxed from {self.margin_relaxed_from:g} m to {self.scene.planner.safety_margin:g} m: "
                "no plan keeps the scene's margin (the fixed obstacles leave no route that does, or the start "
                "is cornered inside it)")

    def table(self) -> str:
        """A Table-I-like summary: one row per hypothesis, the selected one marked with '*'."""
        def num(v: float | None, feasible: bool = True) -> str:
            return "-" if v is None or not feasible else f"{v:.2f}"
        rows = [f"scene: {self.scene.name}{self._pusher_note()}",
                f"  {'':1} {'#':>2}  {'Strategy':<16} {'Feasible':<8} {'J_nav':>8} {'J_man':>8} {'J_total':>8}  "
                f"{'Blockers':<12} Note"]
        for i, h in enumerate(self.hypotheses):
            mark = "*" if i == self.selected else " "
            blockers = ",".join(h.auxiliary + h.blockers) or "-"
            note = h.reason if not h.feasible else (
                f"{len(h.relocations)} relocation(s), {sum(r.switches for r in h.relocations)} switch(es)"
                if h.relocations else "")
            ok = h.feasible
            rows.append(f"  {mark} {i:>2}  {h.label:<16} {'yes' if ok else 'no':<8} {num(h.J_nav, ok):>8} "
                        f"{num(h.J_man, ok):>8} {num(h.J_total, ok):>8}  {blockers:<12} {note}")
        sel = self.selected_hypothesis
        if sel is None:
            reasons = "; ".join(f"{h.label}: {h.reason}" for h in self.hypotheses)
            rows.append(f"no feasible hypothesis ({reasons})")
        else:
            rows.append(f"selected: {sel.label} (J_total {sel.J_total:.2f})")
        if self.margin_relaxed_from is not None:
            rows.append(self.margin_note())
        rows.append(f"planning time: {self.timing_s.get('total', 0.0):.2f} s")
        return "\n".join(rows)
