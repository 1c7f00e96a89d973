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

The planner is composed of the stages of :mod:`namo_bt.planning.stages` (hypotheses and the decision,
key blockers, relocation of a blocker list, dependency expansion); the expander hook is described in
:mod:`namo_bt.planning.sequence`.
"""

from __future__ import annotations

import dataclasses
import time

from namo_bt.planning.cancel import CancelChecker
from namo_bt.planning.hypotheses import Hypothesis, NamoPlan
from namo_bt.planning.relocation import RelocationParams
from namo_bt.planning.sequence import Expander, Progress
from namo_bt.planning.settings import PlanningSettings
from namo_bt.planning.stages import (
    ROUTE_BOUND_FACTOR,
    ROUTE_STEP,
    ROUTE_TURN,
    decide_detour_or_interact,
    hypothesis_lower_bound,
    planning_context,
)
from namo_bt.planning.world_nav import NavContext
from namo_bt.pushers import Pusher
from namo_bt.scene import Scene

__all__ = ["ROUTE_BOUND_FACTOR", "ROUTE_STEP", "ROUTE_TURN", "Expander", "Hypothesis", "NamoPlan", "Progress",
           "hypothesis_lower_bound", "plan_namo"]


def plan_namo(scene: Scene, *, planner: str = "hybrid-astar", seed: int = 0, expander: Expander | None = None,
              progress: Progress | None = None, max_reference_paths: int | None = None,
              params: RelocationParams | None = None, nav_time_limit: float | None = None,
              pusher: str | Pusher | None = None, prune: bool = True,
              cancel: CancelChecker | None = None, settings: PlanningSettings | None = None,
              relax_cornered: bool = True) -> NamoPlan:
    """Plan a NAMO mission: all hypotheses of Eq. 2 and the selection of Eq. 3 (see module docstring).

    ``pusher`` (``lcr`` | ``center`` | ``body`` or a :class:`~namo_bt.pushers.Pusher`) replaces the pusher of
    ``params`` (default: that of ``params``, i.e. L/C/R arm contact).

    ``prune``: skip hypotheses, and stop relocation searches, whose lower bound on J_total cannot beat the
    best plan found so far (``False`` expands everything, e.g. to check that pruning changes no selection).

    Every search is bounded by effort (expansion budgets), so the plan depends only on the scene, planner
    and seed; ``nav_time_limit`` (s) is only a safety net per navigation query (reported as ``timeout``).
    ``cancel``: polled by every search; once it returns True the call raises
    :class:`~namo_bt.planning.cancel.PlanningCancelled`.

    ``settings`` (:class:`~namo_bt.planning.settings.PlanningSettings`, e.g. from ``namo-bt plan --config``)
    supplies the relocation parameters, navigation options (time limit 30 s, 3 reference paths by default)
    and search passes; ``params``, ``nav_time_limit`` and ``max_reference_paths``, when given, override it.

    When nothing is feasible the plan is made again with a relaxed safety margin
    (``navigation.relaxed_margins``) if the fixed obstacles leave no route that keeps it, or if the start is
    cornered inside it and ``relax_cornered`` (:func:`start_cornered`).
    """
    t0 = time.perf_counter()
    settings = settings or PlanningSettings()
    ctx = planning_context(scene, planner=planner, seed=seed, params=params, pusher=pusher,
                           nav_time_limit=nav_time_limit, expander=expander, progress=progress, cancel=cancel,
                           settings=settings)
    refs = settings.navigation.max_reference_paths if max_reference_paths is None else max_reference_paths
    plan = decide_detour_or_interact(scene, ctx, prune=prune, max_reference_paths=refs)
    if plan.selected is None and (not plan.reference_paths or (relax_cornered and start_cornered(scene, ctx.nav))):
        for fraction in settings.navigation.relaxed_margins:
            relaxed = _relaxed_margin_plan(scene, fraction, settings, prune, refs,
                                           dict(planner=planner, seed=seed, params=params, pusher=pusher,
                                                nav_time_limit=nav_time_limit, expander=expander,
                                                progress=progress, cancel=cancel, settings=settings))
            if relaxed is not None:
                relaxed.nav_queries += plan.nav_queries
                plan = relaxed
                break
    total = time.perf_counter() - t0
    plan.timing_s = {"total": total}
    ctx.progress(f"done in {total:.2f} s ({plan.nav_queries} navigation queries)")
    return plan


def start_cornered(scene: Scene, nav: NavContext) -> bool:
    """True when the robot's start is collision-free (or pressed against what it pushed, up to the escape's
    tolerance) but inside the safety margin: a robot left in a pocket beside a box after a push, from which
    every way out may need the margin's width (the replan then relaxes it as for a too-narrow world). Reads
    the grid ``nav`` already holds for ``scene`` (the failed plan's navigation-only query built it)."""
    from namo_bt.planning.escape import STUCK_TOLERANCE, inside_margin

    return inside_margin(nav.grid(scene), scene.robot.start, scene.robot.footprint, scene.planner.safety_margin,
                         STUCK_TOLERANCE)


def _relaxed_margin_plan(scene: Scene, fraction: float, settings: PlanningSettings, prune: bool, refs: int,
                         context_args: dict) -> NamoPlan | None:
    """The plan of ``scene`` with its safety margin scaled by ``fraction``, or None when the fixed obstacles
    leave no route even with that margin (or it is no smaller than the scene's). Tried when nothing is
    feasible and either the fixed obstacles leave no route that keeps the margin, or the start is cornered
    (:func:`start_cornered`).

    A margin is a preference (the way Nav2's inflation is a cost around the lethal footprint); only an
    overlap is a collision. So a world whose only ways are narrower than footprint + margin is planned
    with the largest margin of ``navigation.relaxed_margins`` that lets a route through, and the plan
    records both margins (:attr:`NamoPlan.margin_relaxed_from`)."""
    margin = scene.planner.safety_margin
    relaxed = round(margin * fraction, 4)
    if relaxed >= margin:
        return None
    world = dataclasses.replace(scene, planner=dataclasses.replace(scene.planner, safety_margin=relaxed))
    ctx = planning_context(world, **context_args)
    ctx.progress(f"no plan keeps the {margin:g} m safety margin: trying {relaxed:g} m")
    if not ctx.nav.plan(world.without_movables(), world.robot.start, world.robot.goal).ok:
        return None
    plan = decide_detour_or_interact(world, ctx, prune=prune, max_reference_paths=refs)
    plan.margin_relaxed_from = margin
    return plan
