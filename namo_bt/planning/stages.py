"""The NAMO planner as separately callable stages (paper Sec. III-B); :func:`plan_namo` composes them.

Each stage is a pure function of its arguments (the world, the blockers, the reference path, a failure)
and a :class:`PlanningContext` (planner options, navigation-query cache, relocation parameters, optional
dependency expander, progress sink and cancel checker). No stage keeps or reads a plan of another call,
so a caller may run a stage on inputs of its own (e.g. other blockers than the inferred ones):

1. :func:`decide_detour_or_interact` — the hypotheses of Eq. 2 and the selection of Eq. 3: the
   navigation-only hypothesis (:func:`navigation_hypothesis`), the reference paths, and for each one that
   can still beat the best plan in hand (``prune``, :func:`hypothesis_lower_bound`) its key blockers
   (stage 2) relocated along it (stage 3, with the expander of stage 4 when the context has one);
2. :func:`key_blockers_of` — the initial (Eq. 4) and key (Eq. 5) blockers of one reference path;
3. :func:`relocate_blockers` — a given blocker list relocated in a given world, in order, keeping the
   reference corridor clear (Eq. 6-9); a failure records where the sequence stopped;
4. :func:`expand_dependencies` — the dependency expansion (Eq. 10) for the blocker and failure of stage 3,
   then the rest of the sequence.

Every stage polls the context's cancel checker (:mod:`namo_bt.planning.cancel`) and raises
:class:`~namo_bt.planning.cancel.PlanningCancelled` once it is set.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from namo_bt.planning.blockers import ReferencePath, fill_blockers, reference_paths
from namo_bt.planning.box_raster import densify, path_length
from namo_bt.planning.cancel import CancelChecker, check_cancel
from namo_bt.planning.hypotheses import Hypothesis, NamoPlan
from namo_bt.planning.relocation import RelocationParams
from namo_bt.planning.sequence import (
    BlockerSequencer,
    Expander,
    Progress,
    RelocationFailure,
    RelocationSequence,
)
from namo_bt.planning.settings import PlanningSettings
from namo_bt.planning.ties import COST_TIE, rank_with_ties
from namo_bt.planning.world_nav import NavContext
from namo_bt.pushers import Pusher
from namo_bt.scene import Scene

#: Route density of the output contract.
ROUTE_STEP = 0.25
ROUTE_TURN = math.radians(15.0)
#: Reference routes are planned by a lattice search, not exactly shortest: a route in any world with the
#: movables back may be this much shorter than the reference route it follows.
ROUTE_BOUND_FACTOR = 0.9
#: Rounds of reference paths round the key blockers that cannot be relocated (see _route_round_unmovable).
REROUTE_ROUNDS = 3


def _quiet(_msg: str) -> None:
    """The default progress sink: say nothing."""


@dataclass
class PlanningContext:
    """What every stage needs besides its inputs: navigation queries (``nav``, with its grid cache and the
    cancel checker), relocation parameters for the executing pusher, the optional dependency expander and
    a progress sink."""

    nav: NavContext
    params: RelocationParams
    expander: Expander | None = None
    progress: Progress = _quiet

    @property
    def cancel(self) -> CancelChecker | None:
        return self.nav.cancel


def planning_context(scene: Scene, *, planner: str = "hybrid-astar", seed: int = 0,
                     params: RelocationParams | None = None, pusher: str | Pusher | None = None,
                     nav_time_limit: float | None = None, expander: Expander | None = None,
                     progress: Progress | None = None, cancel: CancelChecker | None = None,
                     settings: PlanningSettings | None = None) -> PlanningContext:
    """A context for planning in ``scene``: ``pusher`` (``lcr`` | ``center`` | ``body`` or a Pusher) replaces
    the pusher of ``params``, fitted to the scene's robot; ``nav_time_limit`` (s) is only a safety net per
    navigation query (every search is bounded by effort). ``settings`` (default: the planner's defaults)
    gives the navigation options, the search passes, and the relocation parameters unless ``params`` is
    given; ``nav_time_limit`` when given overrides its time limit."""
    settings = settings or PlanningSettings()
    navp = settings.navigation
    limit = navp.time_limit if nav_time_limit is None else nav_time_limit
    nav = NavContext(planner=planner, seed=seed, time_limit=limit, resolution=navp.grid_resolution,
                     cancel=cancel, search=settings.search.passes)
    params = (params or settings.relocation).for_pusher(pusher)
    params = params.for_pusher(params.pusher.on(scene.robot.geometry))   # the scene's robot pushes
    return PlanningContext(nav, params, expander, progress or _quiet)


# ======================================================================================================
# Stage 1: hypotheses and the detour-or-interact decision
# ======================================================================================================

def hypothesis_lower_bound(scene: Scene, ref: ReferencePath) -> float:
    """A lower bound on J_total of any NAMO plan along ``ref``: w_nav x its route (the movables removed give
    the shortest world; ROUTE_BOUND_FACTOR for the lattice planner's slack). Used to skip hypotheses that
    cannot beat a plan already in hand."""
    return scene.planner.w_nav * ROUTE_BOUND_FACTOR * ref.length


def navigation_hypothesis(scene: Scene, ctx: PlanningContext) -> Hypothesis:
    """The navigation-only hypothesis: the robot route start -> goal in the full environment."""
    ctx.progress("navigation-only: planning in the full environment")
    nav_only = ctx.nav.plan(scene, scene.robot.start, scene.robot.goal)
    if nav_only.ok:
        route = densify(nav_only.path, ROUTE_STEP, ROUTE_TURN)
        j_nav = path_length(route)
        return Hypothesis("navigation-only", "navigation-only", True, J_nav=j_nav, J_man=0.0,
                          J_total=scene.planner.w_nav * j_nav, route=route, world_after=scene)
    reason = "no collision-free path" if nav_only.status == "no_path" else \
        f"no collision-free path ({nav_only.status}{': ' + nav_only.reason if nav_only.reason else ''})"
    return Hypothesis("navigation-only", "navigation-only", False, reason=reason, J_man=0.0)


def namo_hypothesis(world: Scene, ref: ReferencePath | None, blockers: list[str],
                    outcome: RelocationSequence | RelocationFailure) -> Hypothesis:
    """The NAMO hypothesis of a stage-3/4 outcome: its costs J_nav (route after the relocations), J_man
    (sum over the relocations) and J_total = w_n J_nav + w_m J_man, or the failure's reason."""
    initial = list(ref.initial_blockers) if ref is not None else []
    if isinstance(outcome, RelocationFailure):
        return Hypothesis("NAMO", "namo", False, reason=outcome.reason, blockers=list(blockers),
                          initial_blockers=initial, reference=ref)
    pl = world.planner
    route = densify(outcome.route, ROUTE_STEP, ROUTE_TURN)
    j_nav = path_length(route)
    j_man = sum(r.J_man for r in outcome.relocations)
    return Hypothesis("NAMO", "namo", True, J_nav=j_nav, J_man=j_man, J_total=pl.w_nav * j_nav + pl.w_man * j_man,
                      route=route, blockers=list(blockers), auxiliary=outcome.auxiliary,
                      dependencies=outcome.dependencies, relocations=outcome.relocations, initial_blockers=initial,
                      reference=ref, world_after=outcome.world)


def _no_namo_reason(scene: Scene, nav: NavContext, refs: list[ReferencePath]) -> str:
    """Why no NAMO hypothesis exists, naming the real cause."""
    if refs:
        return "no key blockers found on any reference path"
    bare = nav.plan(scene.without_movables(), scene.robot.start, scene.robot.goal)
    why = bare.reason or bare.status
    return f"no route even with all movables removed ({why})"


def decide_detour_or_interact(scene: Scene, ctx: PlanningContext, *, prune: bool = True,
                              max_reference_paths: int = 3) -> NamoPlan:
    """All hypotheses of Eq. 2 and the selection of Eq. 3 (``timing_s`` is left empty: see plan_namo).

    ``prune``: skip hypotheses, and stop relocation searches, whose lower bound on J_total cannot beat the
    best plan found so far (``False`` expands everything)."""
    say = ctx.progress
    hyps = [navigation_hypothesis(scene, ctx)]
    check_cancel(ctx.cancel, "planning")
    if scene.movable:
        say("reference paths with all movables removed")
        refs = reference_paths(scene, ctx.nav, max_paths=max_reference_paths, progress=say)
    else:          # nothing to push: the navigation-only hypothesis is the whole answer
        say("no movable boxes: no NAMO hypothesis")
        refs = []
    seen: set[frozenset[str]] = set()
    namo_hyps: list[Hypothesis] = []
    best = hyps[0].J_total if hyps[0].feasible else math.inf
    unmovable: list[str] = []       # key blockers that could not be relocated, as the hypotheses failed
    best = _expand_references(scene, ctx, refs, seen, namo_hyps, best, prune, unmovable)
    if not math.isfinite(best) and refs:
        # nothing feasible: the alternative reference paths had a bounded search effort; look again
        # without that bound before giving up (a scene whose only solution lies on a hard-to-find way)
        say("no feasible hypothesis: alternative reference paths with the full search")
        more = reference_paths(scene, ctx.nav, max_paths=max_reference_paths, progress=say,
                               alternative_expansions=None)
        fresh = [r for r in more if all(r.path != old.path for old in refs)]
        for i, r in enumerate(fresh):
            r.index = len(refs) + i
        best = _expand_references(scene, ctx, fresh, seen, namo_hyps, best, prune, unmovable)
        refs = refs + fresh
    if not math.isfinite(best) and unmovable:
        refs = refs + _route_round_unmovable(scene, ctx, refs, seen, namo_hyps, prune, unmovable)
    if not namo_hyps and not hyps[0].feasible:
        namo_hyps.append(Hypothesis("NAMO", "namo", False, reason=_no_namo_reason(scene, ctx.nav, refs)))
    if len(namo_hyps) > 1:
        for k, h in enumerate(namo_hyps):
            h.label = f"NAMO-{chr(ord('A') + k)}" if k < 26 else f"NAMO-{k + 1}"
    hyps += namo_hyps
    feasible = [i for i, h in enumerate(hyps) if h.feasible and h.J_total is not None]
    # the cheapest, where J_total within COST_TIE is a tie won by the earlier hypothesis (no flip on noise)
    selected = rank_with_ties(feasible, [hyps[i].J_total for i in feasible], feasible)[0] if feasible else None
    return NamoPlan(scene, hyps, selected, {}, refs, ctx.nav.queries, ctx.params.pusher.kind)


def _route_round_unmovable(scene: Scene, ctx: PlanningContext, refs: list[ReferencePath],
                           seen: set[frozenset[str]], namo_hyps: list[Hypothesis], prune: bool,
                           unmovable: list[str]) -> list[ReferencePath]:
    """Nothing is feasible and some key blockers cannot be relocated: plan reference paths on which boxes
    stay where they are (obstacles the route goes round) and expand them. The usual reference paths run
    where the movables are (all removed), so a route through a cluttered area is never compared with a
    free one beside it, and the alternatives (a wall along the previous paths) find nothing when a single
    doorway leads on. First every box stays except the failed hypotheses' other key blockers (the route
    crosses as few boxes as it can); then only the boxes that could not be relocated stay, adding the ones
    that fail next, for up to REROUTE_ROUNDS rounds. Returns the new reference paths."""
    crossable = {b for h in namo_hyps if not h.feasible for b in h.blockers} - set(unmovable)
    keeps = [[m for m in scene.movable_ids if m not in crossable]]
    kept: list[str] = []
    added: list[ReferencePath] = []
    best = math.inf
    for _ in range(1 + REROUTE_ROUNDS):
        if math.isfinite(best):
            break
        if keeps:
            keep = keeps.pop(0)
        else:
            new = [b for b in dict.fromkeys(unmovable) if b not in kept]
            if not new:
                break
            kept += new
            keep = list(kept)
        ctx.progress(f"no feasible hypothesis: a reference path round {len(keep)} box(es) that stay "
                     f"({', '.join(keep[:6])}{', ...' if len(keep) > 6 else ''})")
        more = reference_paths(scene, ctx.nav, max_paths=1, progress=ctx.progress, keep=keep)
        more = [r for r in more if all(r.path != old.path for old in refs + added)]
        for i, r in enumerate(more):
            r.index = len(refs) + len(added) + i
        best = _expand_references(scene, ctx, more, seen, namo_hyps, best, prune, unmovable)
        added += more
    return added


def _expand_references(scene: Scene, ctx: PlanningContext, refs: list[ReferencePath], seen: set[frozenset[str]],
                       namo_hyps: list[Hypothesis], best: float, prune: bool,
                       unmovable: list[str] | None = None) -> float:
    """NAMO hypotheses of ``refs`` (appended to ``namo_hyps``; key-blocker sets in ``seen`` are not
    expanded again); returns the best J_total so far. A key blocker that could not be relocated is
    appended to ``unmovable``."""
    pl, say = scene.planner, ctx.progress
    for k, ref in enumerate(refs):
        bound = hypothesis_lower_bound(scene, ref)
        # a hypothesis that could tie the best (within COST_TIE) is expanded: the tie is decided by index
        if prune and bound >= best + COST_TIE:
            say(f"reference path {ref.index + 1}: not expanded (lower bound {bound:.2f} >= best J_total {best:.2f})")
            continue
        ref = refs[k] = key_blockers_of(scene, ref, ctx)
        if not ref.key_blockers:
            continue
        key = frozenset(ref.key_blockers)
        if key in seen:
            continue
        seen.add(key)
        say(f"NAMO on reference path {ref.index + 1}: blockers {', '.join(ref.key_blockers)}")
        budget = (best + COST_TIE - bound) / pl.w_man if prune and pl.w_man > 0 else math.inf
        outcome = relocate_blockers(scene, list(ref.key_blockers), ctx, reference=ref, budget=budget)
        hyp = namo_hypothesis(scene, ref, list(ref.key_blockers), outcome)
        if unmovable is not None and isinstance(outcome, RelocationFailure) and outcome.blocker is not None:
            unmovable.append(outcome.blocker)
        if hyp.feasible and hyp.J_total is not None:
            best = min(best, hyp.J_total)
        namo_hyps.append(hyp)
    return best


# ======================================================================================================
# Stages 2-4: key blockers, relocation, dependency expansion
# ======================================================================================================

def key_blockers_of(world: Scene, ref: ReferencePath, ctx: PlanningContext) -> ReferencePath:
    """A copy of ``ref`` with its initial (Eq. 4) and key (Eq. 5) blockers in ``world`` filled in."""
    check_cancel(ctx.cancel, "key blockers")
    fresh = dataclasses.replace(ref, initial_blockers=[], key_blockers=[])
    return fill_blockers(world, fresh, ctx.nav, ctx.progress)


def default_reference(world: Scene, ctx: PlanningContext) -> ReferencePath | None:
    """The shortest reference path of ``world`` (all movables removed), or None when there is none."""
    refs = reference_paths(world, ctx.nav, max_paths=1, progress=ctx.progress)
    return refs[0] if refs else None


def relocate_blockers(world: Scene, blockers: list[str], ctx: PlanningContext, *,
                      reference: ReferencePath | None = None, budget: float = math.inf
                      ) -> RelocationSequence | RelocationFailure:
    """Relocate ``blockers`` (in this order) in ``world`` from its robot start, then route to its goal.

    The boxes' targets keep ``reference``'s corridor clear (default: :func:`default_reference`).
    ``budget``: relocation searches stop at this total J_man (a plan that costs more is of no use to the
    caller). With ``ctx.expander`` a blocker that cannot be relocated directly is expanded at once
    (stage 4 inline); without one, the failure says where to resume (:func:`expand_dependencies`).
    """
    check_cancel(ctx.cancel, "relocation")
    missing = [b for b in blockers if b not in world.movable_ids]
    if missing:
        return RelocationFailure(f"unknown blocker(s) {', '.join(missing)}: not movable in this world",
                                 blockers=list(blockers))
    if reference is None:
        reference = default_reference(world, ctx)
    seq = BlockerSequencer(world, blockers, ctx.nav, ctx.params, reference=reference, expander=ctx.expander,
                           progress=ctx.progress, budget=budget)
    return seq.run()


def expand_dependencies(failure: RelocationFailure, ctx: PlanningContext) -> RelocationSequence | RelocationFailure:
    """Dependency expansion (Eq. 10) for ``failure.blocker`` in the world and from the robot pose where
    ``failure`` stopped (``ctx.expander`` proposes and verifies auxiliary relocations), then the remaining
    blockers of ``failure.blockers``, keeping the same reference corridor clear as stage 3 did."""
    check_cancel(ctx.cancel, "dependency expansion")
    if ctx.expander is None:
        return RelocationFailure("no dependency expander configured", failure.blocker, failure.result)
    world = failure.world
    if world is None or failure.blocker is None:
        return RelocationFailure(f"nothing to expand: {failure.reason}")
    seq = BlockerSequencer(world, failure.blockers, ctx.nav, ctx.params, reference=failure.reference,
                           expander=ctx.expander, progress=ctx.progress)
    return seq.resume(failure)
