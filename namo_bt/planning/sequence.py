"""Relocating a list of key blockers in order, with backtracking and an optional dependency expansion.

The blockers are relocated in the given order (:func:`~namo_bt.planning.relocation.plan_relocation`); the
world is updated after each accepted relocation and the search backtracks over up to ``max_options``
alternative relocations per blocker when a later blocker, or the final route, fails, trying at most
``max_backtracks`` alternatives in all (n blockers with two options each would be 2^n sequences: a 9-box
route in a cluttered room took minutes to fail). Phi_nav for blocker i
is checked from the robot pose after its push to the robot goal in the updated world with the blockers not
yet relocated left out (they will be moved next), so no box is parked where it cuts the rest of the route;
the boxes' targets must also stay out of ``protect`` (the reference corridor).

Dependency-expansion hook (Eq. 10)
----------------------------------
When a blocker cannot be relocated directly and an ``expander`` is given, it is called as
``expander(world, blocker_id, relocation_result, context)`` where ``relocation_result`` is the failed
:class:`~namo_bt.planning.relocation.RelocationResult` (its ``rejected`` list names the culprits) and
``context`` is a dict with ``robot_pose`` (robot pose before this blocker), ``next_goal`` (the robot goal),
``key_blockers`` (the blockers, in order), ``reference_path`` (list of Pose2), ``progress`` (the planning
call's progress callback or None) and ``relocation_kwargs``
(keyword arguments to pass on to ``plan_relocation``: ``protect``, ``ignore``, ``params``, ``nav``). It
returns ``None`` (no verified expansion) or an object with ``auxiliary_relocations`` (list of verified
Relocation, execution order), ``world`` (the Scene after them), ``dependencies`` (list of ``(o_j, o_i)``
precedences) and ``auxiliary`` (list of ids). The sequencer then retries the blocker in the updated world,
starting from the robot pose after the last auxiliary relocation.

A failed sequence is a :class:`RelocationFailure` that also records where the sequence stood when its
blocker failed, so the expansion can be run later, as a stage of its own (:meth:`BlockerSequencer.resume`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

from shapely.geometry import Polygon

from namo_bt.geometry import Pose2
from namo_bt.planning.blockers import ReferencePath
from namo_bt.planning.cancel import check_cancel
from namo_bt.planning.relocation import (
    PLACEMENT_KINDS,
    Relocation,
    RelocationParams,
    RelocationResult,
    plan_relocation,
)
from namo_bt.planning.world_nav import NavContext
from namo_bt.scene import Scene

Expander = Callable[[Scene, str, RelocationResult, dict], Any]
#: Alternative relocations a sequence search tries in all after a first choice failed.
MAX_BACKTRACKS = 8
Progress = Callable[[str], None]


@dataclass
class RelocationSequence:
    """Verified relocations in execution order, the robot route after them and the world they leave."""

    relocations: list[Relocation]
    route: list[Pose2]
    world: Scene
    auxiliary: list[str] = field(default_factory=list)
    dependencies: list[tuple[str, str]] = field(default_factory=list)

    def __str__(self) -> str:
        moves = ", ".join(f"{r.obstacle} -> {r.target.as_deg_list()}" for r in self.relocations)
        return f"{len(self.relocations)} relocation(s): {moves or '-'}; J_man {sum(r.J_man for r in self.relocations):.2f}"


@dataclass
class RelocationFailure:
    """Why a blocker list could not be relocated; ``str()`` is the reason.

    When a blocker failed (``blocker`` set), the state the sequence was in is kept: ``index`` of the
    blocker in ``blockers``, the ``world`` and ``robot`` pose before it, and the relocations, auxiliaries
    and dependencies ``done`` until then; ``result`` is the failed relocation search and ``reference``
    the reference path whose corridor the sequence keeps clear.
    """

    reason: str
    blocker: str | None = None
    result: RelocationResult | None = None
    index: int = 0
    world: Scene | None = None
    robot: Pose2 | None = None
    blockers: list[str] = field(default_factory=list)
    done: list[Relocation] = field(default_factory=list)
    auxiliary: list[str] = field(default_factory=list)
    dependencies: list[tuple[str, str]] = field(default_factory=list)
    reference: ReferencePath | None = None

    def __str__(self) -> str:
        return self.reason

    def to_json(self) -> dict:
        """A compact view (tree logs): the reason and where the sequence stopped, not the worlds."""
        return {"reason": self.reason, "blocker": self.blocker, "index": self.index, "blockers": list(self.blockers),
                "done": [r.obstacle for r in self.done],
                "rejected": len(self.result.rejected) if self.result is not None else 0}


_Branch = tuple[Scene, list[Relocation], list[str], list[tuple[str, str]], Relocation]


class BlockerSequencer:
    """Depth-first relocation of ``blockers`` in ``scene`` with backtracking over alternative relocations.

    ``reference``: the reference path the blockers were found on; the boxes' targets keep its corridor
    clear (None: no corridor). ``budget``: the J_man the whole sequence may cost and still beat the best
    plan in hand (relocation searches stop at it).
    """

    def __init__(self, scene: Scene, blockers: list[str], nav: NavContext, params: RelocationParams, *,
                 reference: ReferencePath | None, expander: Expander | None = None, progress: Progress | None = None,
                 max_options: int = 2, budget: float = math.inf, max_backtracks: int = MAX_BACKTRACKS):
        self.scene = scene
        self.max_backtracks = max_backtracks
        #: alternatives tried after a first choice failed, over the whole search
        self.backtracks = 0
        self.backtrack_limited = False
        self.budget = budget
        self.blockers = list(blockers)
        self.nav = nav
        self.params = params
        self.expander = expander
        self.progress = progress
        self.max_options = max_options
        self.reference = reference
        self.protect: Polygon | None = reference.corridor if reference is not None else None
        self.reference_path = list(reference.path) if reference is not None else []
        self.failure: RelocationFailure | None = None

    def run(self) -> RelocationSequence | RelocationFailure:
        """Relocate all blockers from the scene's robot start."""
        out = self._rec(0, self.scene, self.scene.robot.start, [], [], [])
        return out if out is not None else self._final_failure()

    def resume(self, failure: RelocationFailure) -> RelocationSequence | RelocationFailure:
        """Expand dependencies for ``failure.blocker`` where ``failure`` left the sequence, then relocate the
        remaining blockers (the dependency-expansion stage; needs an ``expander``)."""
        if self.expander is None:
            return RelocationFailure("no dependency expander configured", failure.blocker, failure.result)
        if failure.blocker is None or failure.result is None or failure.world is None or failure.robot is None:
            return RelocationFailure(f"nothing to expand: {failure.reason}")
        i = failure.index
        kwargs = self._kwargs(i)
        branches, res = self._expanded(failure.world, failure.robot, failure.blocker, failure.result, kwargs)
        if not branches:
            self._fail(self._blocker_failure(i, failure.world, failure.robot, failure.done, failure.auxiliary,
                                             failure.dependencies, res, math.inf))
            return self._final_failure()
        out = self._branch(i, branches, failure.done, failure.auxiliary, failure.dependencies)
        return out if out is not None else self._final_failure()

    # --- the search -----------------------------------------------------------------------------------
    def _final_failure(self) -> RelocationFailure:
        out = self.failure or RelocationFailure("no feasible relocation sequence", blockers=self.blockers,
                                                reference=self.reference)
        if self.backtrack_limited:
            out = replace(out, reason=f"{out.reason}; gave up after {self.backtracks} backtracks over "
                                      "alternative relocations")
        return out

    def _fail(self, failure: RelocationFailure) -> None:
        if self.failure is None or failure.blocker is not None:
            self.failure = failure

    def _kwargs(self, i: int) -> dict[str, Any]:
        return dict(protect=self.protect, ignore=self.blockers[i + 1:], params=self.params, nav=self.nav)

    def _rec(self, i: int, world: Scene, robot: Pose2, done: list[Relocation], aux: list[str],
             deps: list[tuple[str, str]]) -> RelocationSequence | None:
        check_cancel(self.nav.cancel, "relocation sequence")
        if i == len(self.blockers):
            route = self._final_route(world, done)
            if isinstance(route, str):
                self._fail(RelocationFailure(f"no route after relocations ({route})", blockers=self.blockers,
                                             reference=self.reference))
                return None
            return RelocationSequence(list(done), route, world, list(aux), list(deps))
        oid = self.blockers[i]
        kwargs = self._kwargs(i)
        bound = self.budget - sum(r.J_man for r in done)
        res = plan_relocation(world, oid, robot, self.scene.robot.goal, progress=self.progress, cost_bound=bound,
                              **kwargs)
        branches: list[_Branch] = [(world, [], [], [], r) for r in res.alternatives[: self.max_options]]
        if not branches and self.expander is not None and not res.bounded:   # auxiliaries only add cost
            branches, res = self._expanded(world, robot, oid, res, kwargs)
        if not branches:
            self._fail(self._blocker_failure(i, world, robot, done, aux, deps, res, bound))
            return None
        return self._branch(i, branches, done, aux, deps)

    def _final_route(self, world: Scene, done: list[Relocation]) -> list[Pose2] | str:
        """The robot route start -> goal in the world after the relocations, or why there is none.

        A long query through a gap the push just opened may exhaust its search budget although the last
        relocation's downstream path (Phi_nav, verified in this very world) exists: then the route goes
        through the robot's pose after that push, start -> there -> goal. When that leg fails too (a long
        way through a cluttered world), it goes through the pose after every push in turn, the way the
        robot went, each leg a short query in the final world; only a proven no-path, or a failed leg of
        that chain, fails.
        """
        start, goal = self.scene.robot.start, self.scene.robot.goal
        route = self.nav.plan(world, start, goal)
        if route.ok:
            return list(route.path)
        last = done[-1] if done else None
        if route.status == "no_path" or last is None or len(last.downstream_path) < 2:
            return route.status
        legs = self._legs(world, [start, last.robot_after])
        via = f"the pose after pushing {last.obstacle}"
        if legs is None and len(done) > 1:
            legs = self._legs(world, [start] + [r.robot_after for r in done])
            via = f"the poses after the {len(done)} pushes"
        if legs is None:
            return route.status
        if self.progress:
            self.progress(f"route after relocations: the direct query failed ({route.status}); through {via}")
        return legs + list(last.downstream_path[1:])

    def _legs(self, world: Scene, stops: list[Pose2]) -> list[Pose2] | None:
        """One path through ``stops`` in ``world`` (consecutive queries), or None when a leg fails."""
        path: list[Pose2] = [stops[0]]
        for a, b in zip(stops, stops[1:], strict=False):
            if a.distance_to(b) < 1e-9 and abs(a.yaw - b.yaw) < 1e-9:
                continue
            leg = self.nav.plan(world, a, b)
            if not leg.ok:
                return None
            path += list(leg.path[1:])
        return path

    def _branch(self, i: int, branches: list[_Branch], done: list[Relocation], aux: list[str],
                deps: list[tuple[str, str]]) -> RelocationSequence | None:
        oid = self.blockers[i]
        for k, (w, aux_rel, aux_ids, new_deps, rel) in enumerate(branches):
            if k > 0:
                if self.backtracks >= self.max_backtracks:
                    if not self.backtrack_limited and self.progress:
                        self.progress(f"relocation sequence: {self.backtracks} backtracks tried, no more "
                                      "alternatives")
                    self.backtrack_limited = True
                    return None
                self.backtracks += 1
            new_world = w.with_movable_pose(oid, rel.target)
            out = self._rec(i + 1, new_world, rel.robot_after, done + aux_rel + [rel], aux + aux_ids,
                            deps + new_deps)
            if out is not None:
                return out
        return None

    def _expanded(self, world: Scene, robot: Pose2, oid: str, res: RelocationResult, kwargs: dict[str, Any]
                  ) -> tuple[list[_Branch], RelocationResult]:
        """Branches after a dependency expansion for ``oid`` (none: the expander found nothing verified),
        and the relocation result that explains a failure."""
        assert self.expander is not None
        if self.progress:
            self.progress(f"relocate {oid}: direct relocation failed; dependency expansion")
        goal = self.scene.robot.goal
        context = {"robot_pose": robot, "next_goal": goal, "key_blockers": list(self.blockers),
                   "reference_path": list(self.reference_path), "relocation_kwargs": kwargs,
                   "progress": self.progress}
        exp = self.expander(world, oid, res, context)
        check_cancel(self.nav.cancel, "dependency expansion")
        if exp is None:
            return [], res
        aux_rel = list(getattr(exp, "auxiliary_relocations", []) or [])
        world2 = exp.world
        robot2 = aux_rel[-1].robot_after if aux_rel else robot
        # the expander verified the blocker in exactly this world, from this pose, with these kwargs:
        # reuse that result instead of planning it again
        res2 = getattr(exp, "blocker_result", None)
        if not isinstance(res2, RelocationResult):
            res2 = plan_relocation(world2, oid, robot2, goal, progress=self.progress, **kwargs)
        branches = [(world2, aux_rel, list(exp.auxiliary), [tuple(d) for d in exp.dependencies], r)
                    for r in res2.alternatives[: self.max_options]]
        return branches, res2

    def _blocker_failure(self, i: int, world: Scene, robot: Pose2, done: list[Relocation], aux: list[str],
                         deps: list[tuple[str, str]], res: RelocationResult, bound: float) -> RelocationFailure:
        oid = self.blockers[i]
        if res.bounded and not res.alternatives:
            reason = (f"no relocation of {oid} lets this hypothesis beat the best plan in hand "
                      f"(J_man budget {bound:.2f})")
        else:
            reason = f"key blocker {oid} cannot be relocated ({_kinds(res.rejected) or 'no candidates'})"
            reason += _why_no_push(res)
        return RelocationFailure(reason, oid, res, i, world, robot, list(self.blockers), list(done), list(aux),
                                 list(deps), self.reference)


def _kinds(rejected: list) -> str:
    """'kind count, ...' of rejections, most frequent first."""
    kinds: dict[str, int] = {}
    for rej in rejected:
        kinds[rej.kind] = kinds.get(rej.kind, 0) + 1
    return ", ".join(f"{k} {n}" for k, n in sorted(kinds.items(), key=lambda kv: -kv[1]))


def _why_no_push(res: RelocationResult) -> str:
    """Which faces the robot can push from and what became of the pushes tried from them, e.g. ': the robot
    reaches only its west face; 12 pushes tried (no_downstream_path 8, push_path_blocked 4)'."""
    faces = res.reachable_faces
    if not faces:
        return ": the robot reaches none of its faces"
    where = f"only its {faces[0]} face" if len(faces) == 1 else f"its {', '.join(faces)} faces"
    pushed = [r for r in res.rejected if r.kind not in PLACEMENT_KINDS]
    tried = f"; {res.candidates_tried} pushes tried ({_kinds(pushed)})" if pushed else "; no target to push to"
    return f": the robot reaches {where}{tried}"
