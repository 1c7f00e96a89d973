"""Task-level NAMO planning: hypotheses, relocation sequences and selection (paper Eq. 1-3).

:func:`plan_namo` builds the navigation-only hypothesis and one NAMO hypothesis per distinct reference
path with key blockers (:mod:`namo_bt.planning.blockers`). For a NAMO hypothesis the key blockers are
relocated in the order the reference path meets them (:mod:`namo_bt.planning.relocation`); the world is
updated after each accepted relocation and the search backtracks over alternative relocations when a later
blocker, or the final route, fails. The feasible hypothesis with the lowest ``w_n J_nav + w_m J_man`` wins.
J_nav is the length of the robot route start -> goal in the world after all relocations; J_man is the sum
of the relocations' J_man (execution: approach and push each box in order, then drive that route).
Phi_nav for blocker i is checked from the robot pose after its push to the robot goal in the updated world
with the blockers not yet relocated left out (they will be moved next), so no box is parked where it cuts
the rest of the route; the boxes' targets must also stay out of the reference corridor (``protect``).
Relocations are planned for the pusher that will execute them (``pusher``: its contact modes and robot base
poses, :mod:`namo_bt.pushers`), so a hypothesis is only feasible when that pusher can carry it out.

Dependency-expansion hook (Eq. 10)
----------------------------------
When a key blocker cannot be relocated directly and ``expander`` is given, the planner calls
``expander(world, blocker_id, relocation_result, context)`` where ``relocation_result`` is the failed
:class:`~namo_bt.planning.relocation.RelocationResult` (its ``rejected`` list names the culprits) and
``context`` is a dict with ``robot_pose`` (robot pose before this blocker), ``next_goal`` (the robot goal),
``key_blockers`` (the hypothesis' blockers, in order), ``reference_path`` (list of Pose2) and
``relocation_kwargs`` (keyword arguments to pass on to ``plan_relocation``: ``protect``, ``ignore``,
``params``, ``nav``). It returns ``None`` (no verified expansion) or an object with
``auxiliary_relocations`` (list of verified Relocation, execution order), ``world`` (the Scene after them),
``dependencies`` (list of ``(o_j, o_i)`` precedences) and ``auxiliary`` (list of ids). The planner then
retries the blocker in the updated world, starting from the robot pose after the last auxiliary relocation.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from shapely.geometry import Polygon

from namo_bt.geometry import Pose2
from namo_bt.planning.blockers import ReferencePath, fill_blockers, reference_paths
from namo_bt.planning.box_raster import densify, path_length
from namo_bt.planning.relocation import Relocation, RelocationParams, RelocationResult, plan_relocation
from namo_bt.planning.world_nav import NavContext
from namo_bt.pushers import Pusher
from namo_bt.scene import Scene

Expander = Callable[[Scene, str, RelocationResult, dict], Any]
Progress = Callable[[str], None]

#: Route density of the output contract.
ROUTE_STEP = 0.25
ROUTE_TURN = math.radians(15.0)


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
        return out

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
        rows.append(f"planning time: {self.timing_s.get('total', 0.0):.2f} s")
        return "\n".join(rows)


# ======================================================================================================

@dataclass
class _SequenceResult:
    relocations: list[Relocation]
    route: list[Pose2]
    world: Scene
    auxiliary: list[str]
    dependencies: list[tuple[str, str]]


@dataclass
class _SequenceFailure:
    reason: str
    blocker: str | None = None
    result: RelocationResult | None = None


class _BlockerSequencer:
    """Depth-first relocation of the key blockers with backtracking over alternative relocations."""

    def __init__(self, scene: Scene, ref: ReferencePath, blockers: list[str], nav: NavContext,
                 params: RelocationParams, expander: Expander | None, progress: Progress | None,
                 max_options: int = 2, budget: float = math.inf):
        self.scene = scene
        #: J_man the whole sequence may cost and still beat the best plan in hand
        self.budget = budget
        self.ref = ref
        self.blockers = blockers
        self.nav = nav
        self.params = params
        self.expander = expander
        self.progress = progress
        self.max_options = max_options
        self.protect: Polygon = ref.corridor
        self.failure: _SequenceFailure | None = None

    def run(self) -> _SequenceResult | _SequenceFailure:
        out = self._rec(0, self.scene, self.scene.robot.start, [], [], [])
        return out if out is not None else (self.failure or _SequenceFailure("no feasible relocation sequence"))

    def _fail(self, failure: _SequenceFailure) -> None:
        if self.failure is None or failure.blocker is not None:
            self.failure = failure

    def _rec(self, i: int, world: Scene, robot: Pose2, done: list[Relocation], aux: list[str],
             deps: list[tuple[str, str]]) -> _SequenceResult | None:
        goal = self.scene.robot.goal
        if i == len(self.blockers):
            route = self.nav.plan(world, self.scene.robot.start, goal)
            if not route.ok:
                self._fail(_SequenceFailure(f"no route after relocations ({route.status})"))
                return None
            return _SequenceResult(list(done), list(route.path), world, list(aux), list(deps))
        oid = self.blockers[i]
        remaining = self.blockers[i + 1:]
        kwargs = dict(protect=self.protect, ignore=remaining, params=self.params, nav=self.nav)
        bound = self.budget - sum(r.J_man for r in done)
        res = plan_relocation(world, oid, robot, goal, progress=self.progress, cost_bound=bound, **kwargs)
        branches: list[tuple[Scene, list[Relocation], list[str], list[tuple[str, str]], Relocation]] = [
            (world, [], [], [], r) for r in res.alternatives[: self.max_options]]
        if not branches and self.expander is not None and not res.bounded:   # auxiliaries only add cost
            if self.progress:
                self.progress(f"relocate {oid}: direct relocation failed; dependency expansion")
            context = {"robot_pose": robot, "next_goal": goal, "key_blockers": list(self.blockers),
                       "reference_path": list(self.ref.path), "relocation_kwargs": kwargs}
            exp = self.expander(world, oid, res, context)
            if exp is not None:
                aux_rel = list(getattr(exp, "auxiliary_relocations", []) or [])
                world2 = exp.world
                robot2 = aux_rel[-1].robot_after if aux_rel else robot
                # the expander verified the blocker in exactly this world, from this pose, with these
                # kwargs: reuse that result instead of planning it again
                res2 = getattr(exp, "blocker_result", None)
                if not isinstance(res2, RelocationResult):
                    res2 = plan_relocation(world2, oid, robot2, goal, progress=self.progress, **kwargs)
                branches = [(world2, aux_rel, list(exp.auxiliary), [tuple(d) for d in exp.dependencies], r)
                            for r in res2.alternatives[: self.max_options]]
                if not branches:
                    res = res2
        if not branches and res.bounded and not res.alternatives:
            self._fail(_SequenceFailure(f"no relocation of {oid} lets this hypothesis beat the best plan in hand "
                                        f"(J_man budget {bound:.2f})", oid, res))
            return None
        if not branches:
            kinds: dict[str, int] = {}
            for rej in res.rejected:
                kinds[rej.kind] = kinds.get(rej.kind, 0) + 1
            summary = ", ".join(f"{k} {n}" for k, n in sorted(kinds.items(), key=lambda kv: -kv[1]))
            self._fail(_SequenceFailure(f"key blocker {oid} cannot be relocated ({summary or 'no candidates'})",
                                        oid, res))
            return None
        for w, aux_rel, aux_ids, new_deps, rel in branches:
            new_world = w.with_movable_pose(oid, rel.target)
            out = self._rec(i + 1, new_world, rel.robot_after, done + aux_rel + [rel], aux + aux_ids,
                            deps + new_deps)
            if out is not None:
                return out
        return None


#: Reference routes are planned by a lattice search, not exactly shortest: a route in any world with the
#: movables back may be this much shorter than the reference route it follows.
ROUTE_BOUND_FACTOR = 0.9


def hypothesis_lower_bound(scene: Scene, ref: ReferencePath) -> float:
    """A lower bound on J_total of any NAMO plan along ``ref``: w_nav x its route (the movables removed give
    the shortest world; ROUTE_BOUND_FACTOR for the lattice planner's slack). Used to skip hypotheses that
    cannot beat a plan already in hand."""
    return scene.planner.w_nav * ROUTE_BOUND_FACTOR * ref.length


def _no_namo_reason(scene: Scene, nav: NavContext, refs: list[ReferencePath]) -> str:
    """Why no NAMO hypothesis exists, naming the real cause."""
    if refs:
        return "no key blockers found on any reference path"
    bare = nav.plan(scene.without_movables(), scene.robot.start, scene.robot.goal)
    why = bare.reason or bare.status
    return f"no route even with all movables removed ({why})"


def plan_namo(scene: Scene, *, planner: str = "hybrid-astar", seed: int = 0, expander: Expander | None = None,
              progress: Progress | None = None, max_reference_paths: int = 3,
              params: RelocationParams | None = None, nav_time_limit: float = 30.0,
              pusher: str | Pusher | None = None, prune: bool = True) -> NamoPlan:
    """Plan a NAMO mission: all hypotheses of Eq. 2 and the selection of Eq. 3 (see module docstring).

    ``pusher`` (``lcr`` | ``center`` | ``body`` or a :class:`~namo_bt.pushers.Pusher`) replaces the pusher of
    ``params`` (default: that of ``params``, i.e. L/C/R arm contact).

    ``prune``: skip hypotheses, and stop relocation searches, whose lower bound on J_total cannot beat the
    best plan found so far (``False`` expands everything, e.g. to check that pruning changes no selection).

    Every search is bounded by effort (expansion budgets), so the plan depends only on the scene, planner
    and seed; ``nav_time_limit`` (s) is only a safety net per navigation query (reported as ``timeout``).
    """
    t0 = time.perf_counter()
    nav = NavContext(planner=planner, seed=seed, time_limit=nav_time_limit)
    params = (params or RelocationParams()).for_pusher(pusher)
    params = params.for_pusher(params.pusher.on(scene.robot.geometry))   # the scene's robot pushes
    pl = scene.planner
    start, goal = scene.robot.start, scene.robot.goal
    say = progress or (lambda _msg: None)

    hyps: list[Hypothesis] = []
    say("navigation-only: planning in the full environment")
    nav_only = nav.plan(scene, start, goal)
    if nav_only.ok:
        route = densify(nav_only.path, ROUTE_STEP, ROUTE_TURN)
        j_nav = path_length(route)
        hyps.append(Hypothesis("navigation-only", "navigation-only", True, J_nav=j_nav, J_man=0.0,
                               J_total=pl.w_nav * j_nav, route=route, world_after=scene))
    else:
        reason = "no collision-free path" if nav_only.status == "no_path" else \
            f"no collision-free path ({nav_only.status}{': ' + nav_only.reason if nav_only.reason else ''})"
        hyps.append(Hypothesis("navigation-only", "navigation-only", False, reason=reason, J_man=0.0))

    say("reference paths with all movables removed")
    refs = reference_paths(scene, nav, max_paths=max_reference_paths, progress=say)
    seen: set[frozenset[str]] = set()
    namo_hyps: list[Hypothesis] = []
    best = hyps[0].J_total if nav_only.ok else math.inf
    for ref in refs:
        bound = hypothesis_lower_bound(scene, ref)
        if prune and bound >= best:
            say(f"reference path {ref.index + 1}: not expanded (lower bound {bound:.2f} >= best J_total {best:.2f})")
            continue
        fill_blockers(scene, ref, nav, say)
        if not ref.key_blockers:
            continue
        key = frozenset(ref.key_blockers)
        if key in seen:
            continue
        seen.add(key)
        say(f"NAMO on reference path {ref.index + 1}: blockers {', '.join(ref.key_blockers)}")
        budget = (best - bound) / pl.w_man if prune and pl.w_man > 0 else math.inf
        seq = _BlockerSequencer(scene, ref, list(ref.key_blockers), nav, params, expander, say,
                                budget=budget).run()
        if isinstance(seq, _SequenceFailure):
            namo_hyps.append(Hypothesis("NAMO", "namo", False, reason=seq.reason, blockers=list(ref.key_blockers),
                                        initial_blockers=list(ref.initial_blockers), reference=ref))
            continue
        route = densify(seq.route, ROUTE_STEP, ROUTE_TURN)
        j_nav = path_length(route)
        j_man = sum(r.J_man for r in seq.relocations)
        best = min(best, pl.w_nav * j_nav + pl.w_man * j_man)
        namo_hyps.append(Hypothesis(
            "NAMO", "namo", True, J_nav=j_nav, J_man=j_man, J_total=pl.w_nav * j_nav + pl.w_man * j_man,
            route=route, blockers=list(ref.key_blockers), auxiliary=seq.auxiliary, dependencies=seq.dependencies,
            relocations=seq.relocations, initial_blockers=list(ref.initial_blockers), reference=ref,
            world_after=seq.world))
    if not namo_hyps and not nav_only.ok:
        namo_hyps.append(Hypothesis("NAMO", "namo", False, reason=_no_namo_reason(scene, nav, refs)))
    if len(namo_hyps) > 1:
        for k, h in enumerate(namo_hyps):
            h.label = f"NAMO-{chr(ord('A') + k)}" if k < 26 else f"NAMO-{k + 1}"
    hyps += namo_hyps

    feasible = [i for i, h in enumerate(hyps) if h.feasible and h.J_total is not None]
    selected = min(feasible, key=lambda i: (hyps[i].J_total, i)) if feasible else None
    total = time.perf_counter() - t0
    say(f"done in {total:.2f} s ({nav.queries} navigation queries)")
    return NamoPlan(scene, hyps, selected, {"total": total}, refs, nav.queries, params.pusher.kind)
