"""Failure-driven manipulation dependency expansion (paper Sec. III-B-3, Eq. 10).

When no candidate relocation of a key blocker o_i is feasible, the NAMO planner calls the expander built here.
It condenses the rejected candidates into X_fail, asks the reasoners in turn (an optional OpenAI-compatible LLM,
then the offline geometric reasoner) for auxiliary obstacles A_i and precedences o_j < o_i, and verifies each
hypothesis with the deterministic relocation planner: every auxiliary obstacle is relocated in order (the
world is updated after each), then the blocker itself must become relocatable. The first verified hypothesis
is returned; every rejected one is logged with its reason. One expansion spends at most
``ExpansionParams.max_relocations`` relocation searches over all its hypotheses, and reports each hypothesis
through the planning call's progress callback. Nothing unverified is ever returned, and no
provider failure propagates; a cancellation of the planning call (the ``cancel`` checker of the ``nav``
context in ``relocation_kwargs``) does, between reasoner calls and inside every verification.
"""

from __future__ import annotations

import argparse
import logging
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from shapely.geometry import Polygon

from namo_bt.geometry import Pose2
from namo_bt.llm.cache import CachedReasoner
from namo_bt.llm.context import FailureContext, build_failure_context
from namo_bt.llm.geometric import GeometricReasoner
from namo_bt.llm.openai_provider import LLMConfig, OpenAIReasoner
from namo_bt.llm.reasoner import DependencyHypothesis, Reasoner, ReasonerError
from namo_bt.planning.cancel import check_cancel
from namo_bt.scene import Scene

log = logging.getLogger(__name__)

#: plan_relocation(world, obstacle_id, robot_pose, next_goal, **kwargs) -> RelocationResult
RelocateFn = Callable[..., Any]
#: Attribute names under which a Relocation may carry the robot pose after the push (q_r^+).
#: Pre-contact standoff (m) assumed when the relocation parameters do not say (push_search default).
DEFAULT_STANDOFF = 0.3
_ROBOT_AFTER_NAMES = ("robot_after", "robot_end", "robot_final", "final_robot_pose", "robot_pose_after")


class BudgetExhausted(Exception):
    """The expansion in progress has spent its relocation searches (ExpansionParams.max_relocations)."""


def _short(reason: str | None, limit: int = 160) -> str:
    text = reason or "no verified relocation sequence"
    return text if len(text) <= limit else text[:limit - 1] + "…"


@dataclass(frozen=True)
class ExpansionParams:
    """The effort one dependency expansion (one blocker's failure) may spend."""

    max_hypotheses: int = 6          # hypotheses verified, over all reasoners
    aux_options: int = 2             # verified placements tried per auxiliary obstacle (depth first)
    max_blocker_retries: int = 3     # relocations of the blocker itself per hypothesis
    max_relocations: int = 8         # relocation searches per expansion, all hypotheses together


@dataclass
class DependencyExpansion:
    """A verified expansion: auxiliary relocations (execution order) and the world after them."""

    blocker: str
    auxiliary: list[str]
    dependencies: list[tuple[str, str]]
    auxiliary_relocations: list[Any]
    world: Scene
    robot_pose: Pose2
    blocker_relocation: Any = None          # the verified relocation of the blocker in ``world``
    blocker_result: Any = None              # the RelocationResult of that verification (alternatives)
    source: str = ""                        # which reasoner proposed the accepted hypothesis
    rejected: list[str] = field(default_factory=list)


@dataclass
class ExpansionAttempt:
    """Log entry: one hypothesis and what happened to it (``None`` reason: accepted)."""

    blocker: str
    auxiliary: tuple[str, ...]
    source: str
    reason: str | None


def _get(context: Any, name: str, default: Any = None) -> Any:
    if context is None:
        return default
    if isinstance(context, Mapping):
        return context.get(name, default)
    return getattr(context, name, default)


def robot_pose_after(relocation: Any, fallback: Pose2) -> Pose2:
    """The robot pose after executing ``relocation`` (fallback when the relocation does not say)."""
    for name in _ROBOT_AFTER_NAMES:
        pose = getattr(relocation, name, None)
        if isinstance(pose, Pose2):
            return pose
    return fallback


def _default_relocate(*args: Any, **kwargs: Any) -> Any:
    from namo_bt.planning.relocation import plan_relocation

    return plan_relocation(*args, **kwargs)


def _failure_summary(result: Any, limit: int = 3) -> str:
    rejected = list(getattr(result, "rejected", None) or [])
    if not rejected:
        return "no candidate target"
    counts: dict[str, int] = {}
    for r in rejected:
        culprits = ",".join(getattr(r, "culprits", ()) or ()) or "-"
        key = f"{getattr(r, 'kind', 'unknown')}({culprits})"
        counts[key] = counts.get(key, 0) + 1
    top = sorted(counts.items(), key=lambda kv: (-kv[1], kv[0]))[:limit]
    return f"{len(rejected)} candidates rejected: " + ", ".join(f"{k} x{n}" for k, n in top)


class DependencyExpander:
    """Callable ``expander(world, blocker_id, relocation_result, context)`` for :func:`plan_namo`.

    ``context`` (mapping or object) may carry ``robot_pose``, ``next_goal``, ``key_blockers`` and
    ``relocation_kwargs`` (extra keyword arguments for the relocation planner, e.g. ``protect``).
    """

    def __init__(self, reasoners: Sequence[Reasoner] | None = None, *, relocate: RelocateFn | None = None,
                 params: ExpansionParams | None = None):
        self.reasoners: list[Reasoner] = list(reasoners) if reasoners else [GeometricReasoner()]
        self._relocate = relocate or _default_relocate
        self.params = params or ExpansionParams()
        #: relocation searches left to the expansion in progress (see ExpansionParams.max_relocations)
        self._relocations_left = self.params.max_relocations
        #: the planning call's progress callback during an expansion (None outside one)
        self._progress: Callable[[str], None] | None = None
        self.attempts: list[ExpansionAttempt] = []
        self.contexts: list[FailureContext] = []

    # --- accounting ----------------------------------------------------------------------------------
    @property
    def llm_calls(self) -> int:
        """Real calls made to non-offline providers (cache hits excluded)."""
        return sum(r.calls for r in self.reasoners if isinstance(r, CachedReasoner))

    def stats(self) -> dict[str, Any]:
        return {"llm_calls": self.llm_calls,
                "providers": [r.stats() if isinstance(r, CachedReasoner) else {"provider": r.name}
                              for r in self.reasoners],
                "hypotheses_tried": len(self.attempts),
                "hypotheses_rejected": sum(1 for a in self.attempts if a.reason is not None)}

    def close(self) -> None:
        for r in self.reasoners:
            inner = getattr(r, "inner", r)
            closer = getattr(inner, "close", None)
            if callable(closer):
                closer()

    def relocate(self, world: Scene, obstacle_id: str, robot_pose: Pose2, next_goal: Pose2, **kwargs: Any) -> Any:
        """One relocation search of the expansion, counted against its budget."""
        if self._relocations_left <= 0:
            raise BudgetExhausted(f"relocation budget of the expansion exhausted "
                                  f"({self.params.max_relocations} relocation searches)")
        self._relocations_left -= 1
        if self._progress is not None and "progress" not in kwargs:
            kwargs["progress"] = self._progress      # a relocation search takes seconds: show it working
        return self._relocate(world, obstacle_id, robot_pose, next_goal, **kwargs)

    # --- the expansion ---------------------------------------------------------------------------------
    def __call__(self, world: Scene, blocker_id: str, relocation_result: Any,
                 context: Any = None) -> DependencyExpansion | None:
        try:
            return self._expand(world, blocker_id, relocation_result, context)
        except Exception as exc:  # the planner must carry on without an expansion, never crash
            log.warning("dependency expansion: failed for %s: %s: %s", blocker_id, type(exc).__name__, exc)
            return None

    def _expand(self, world: Scene, blocker_id: str, relocation_result: Any,
                context: Any) -> DependencyExpansion | None:
        robot_pose: Pose2 = _get(context, "robot_pose") or world.robot.start
        next_goal: Pose2 = _get(context, "next_goal") or world.robot.goal
        key_blockers = list(_get(context, "key_blockers", ()) or ())
        extra = dict(_get(context, "relocation_kwargs", {}) or {})
        x_fail = build_failure_context(world, blocker_id, getattr(relocation_result, "rejected", []) or [],
                                       key_blockers=key_blockers, robot_pose=robot_pose)
        self.contexts.append(x_fail)
        self._progress = _get(context, "progress")
        progress: Callable[[str], None] = self._progress or (lambda _msg: None)
        self._relocations_left = self.params.max_relocations
        rejected: list[str] = []
        tried: set[tuple[str, ...]] = set()
        cancel = getattr(extra.get("nav"), "cancel", None)    # the planning call's cancel checker
        for reasoner in self.reasoners:
            if self._relocations_left <= 0:
                break
            check_cancel(cancel, "dependency expansion")
            for hyp in self._proposals(reasoner, x_fail, blocker_id, rejected):
                if hyp.auxiliary in tried or len(tried) >= self.params.max_hypotheses:
                    continue
                if self._relocations_left <= 0:
                    msg = (f"{hyp.source}: hypothesis {list(hyp.auxiliary)} for {blocker_id} not tried: the "
                           f"expansion's {self.params.max_relocations} relocation searches are spent")
                    rejected.append(msg)
                    progress(f"dependency expansion for {blocker_id}: budget of {self.params.max_relocations} "
                             "relocation searches spent")
                    break
                tried.add(hyp.auxiliary)
                check_cancel(cancel, "dependency expansion")
                progress(f"dependency expansion for {blocker_id}: hypothesis {len(tried)} from {hyp.source}: "
                         f"move {', '.join(hyp.auxiliary)} first")
                expansion, reason = self._verify(world, hyp, robot_pose, next_goal, extra)
                progress(f"dependency expansion for {blocker_id}: hypothesis {len(tried)} "
                         + ("verified" if expansion is not None else f"rejected ({_short(reason)})"))
                self.attempts.append(ExpansionAttempt(blocker_id, hyp.auxiliary, hyp.source, reason))
                if expansion is not None:
                    log.info("dependency expansion: accepted %s < %s from %s", ",".join(hyp.auxiliary),
                             blocker_id, hyp.source)
                    expansion.rejected = rejected
                    return expansion
                msg = f"{hyp.source}: hypothesis {list(hyp.auxiliary)} for {blocker_id} rejected: {reason}"
                log.info("dependency expansion: %s", msg)
                rejected.append(msg)
        log.info("dependency expansion: no verified hypothesis for %s (%d rejected)", blocker_id, len(rejected))
        return None

    @staticmethod
    def _proposals(reasoner: Reasoner, x_fail: FailureContext, blocker_id: str, rejected: list[str]
                   ) -> list[DependencyHypothesis]:
        """The reasoner's hypotheses for X_fail; what it could not give or got wrong goes to ``rejected``."""
        try:
            reply = reasoner.propose(x_fail)
        except ReasonerError as exc:
            msg = f"{reasoner.name}: no proposal for {blocker_id}: {exc}"
            log.warning("dependency expansion: %s", msg)
            rejected.append(msg)
            return []
        except Exception as exc:  # never let a reasoner crash planning
            msg = f"{reasoner.name}: failed for {blocker_id}: {type(exc).__name__}: {exc}"
            log.warning("dependency expansion: %s", msg)
            rejected.append(msg)
            return []
        for reason in reply.rejected:
            msg = f"{reasoner.name}: rejected reply part for {blocker_id}: {reason}"
            log.warning("dependency expansion: %s", msg)
            rejected.append(msg)
        return list(reply.hypotheses)

    def _verify(self, world: Scene, hyp: DependencyHypothesis, robot_pose: Pose2, next_goal: Pose2,
                extra: dict[str, Any]) -> tuple[DependencyExpansion | None, str | None]:
        """Relocate each auxiliary in order, then the blocker; (expansion, None) or (None, reason).

        An auxiliary is first placed outside the blocker's manipulation space (the room a robot needs
        behind any face of the blocker, see :func:`manipulation_space`); only if that is impossible may it
        stay closer. Up to ``aux_options`` verified placements per auxiliary are tried, depth first.
        """
        keep_out = manipulation_space(world, hyp.blocker, extra)
        budget = {"retries": self.params.max_blocker_retries}
        reasons: list[str] = []
        found = self._place(world, hyp, 0, robot_pose, robot_pose, next_goal, extra, keep_out, [], budget, reasons)
        if found is not None:
            return found, None
        return None, "; ".join(dict.fromkeys(reasons)) or "no verified relocation sequence"

    def _aux_options(self, world: Scene, aux: str, pose: Pose2, home: Pose2, extra: dict[str, Any],
                     keep_out: Polygon | None, reasons: list[str]) -> list[Any]:
        """Verified relocations of an auxiliary, those clear of the blocker's manipulation space first."""
        protect = extra.get("protect")
        attempts = []
        if keep_out is not None:
            attempts.append(keep_out if protect is None else protect.union(keep_out))
        attempts.append(protect)
        options: list[Any] = []
        for region in attempts:
            kwargs = {**extra, "protect": region}
            # The robot must afterwards still reach where it came from (the blocker's side of the world);
            # the blocker retry verifies the rest.
            try:
                result = self.relocate(world, aux, pose, home, **kwargs)
            except BudgetExhausted as exc:
                reasons.append(str(exc))
                return options
            except Exception as exc:
                reasons.append(f"relocation planner failed on {aux}: {type(exc).__name__}: {exc}")
                return options
            found = list(getattr(result, "alternatives", None) or [])
            if not found and getattr(result, "relocation", None) is not None:
                found = [result.relocation]
            for rel in found:
                if all(rel.target != o.target for o in options):
                    options.append(rel)
            if options:
                break
            reasons.append(f"auxiliary {aux} cannot be relocated ({_failure_summary(result)})")
        return options[: self.params.aux_options]

    def _place(self, world: Scene, hyp: DependencyHypothesis, k: int, pose: Pose2, home: Pose2, next_goal: Pose2,
               extra: dict[str, Any], keep_out: Polygon | None, done: list[Any], budget: dict[str, int],
               reasons: list[str]) -> DependencyExpansion | None:
        if k == len(hyp.auxiliary):
            if budget["retries"] <= 0:
                reasons.append("retry budget exhausted")
                return None
            budget["retries"] -= 1
            try:
                result = self.relocate(world, hyp.blocker, pose, next_goal, **extra)
            except BudgetExhausted as exc:
                reasons.append(str(exc))
                return None
            except Exception as exc:
                reasons.append(f"relocation planner failed on {hyp.blocker}: {type(exc).__name__}: {exc}")
                return None
            if getattr(result, "relocation", None) is None:
                moved = ", ".join(f"{r.obstacle} to {r.target.as_deg_list()}" for r in done)
                reasons.append(f"{hyp.blocker} still not relocatable after moving {moved} "
                               f"({_failure_summary(result)})")
                return None
            return DependencyExpansion(
                blocker=hyp.blocker, auxiliary=list(hyp.auxiliary),
                dependencies=[tuple(d) for d in hyp.dependencies], auxiliary_relocations=list(done), world=world,
                robot_pose=pose, blocker_relocation=result.relocation, blocker_result=result, source=hyp.source)
        aux = hyp.auxiliary[k]
        for rel in self._aux_options(world, aux, pose, home, extra, keep_out, reasons):
            out = self._place(world.with_movable_pose(aux, rel.target), hyp, k + 1, robot_pose_after(rel, pose),
                              home, next_goal, extra, keep_out, [*done, rel], budget, reasons)
            if out is not None or budget["retries"] <= 0:
                return out
        return None


def manipulation_space(world: Scene, obstacle_id: str, relocation_kwargs: Mapping[str, Any] | None = None
                       ) -> Polygon | None:
    """The region a robot may need to push ``obstacle_id`` from any face: its footprint grown by the robot's
    length behind the contact (the pusher's reach — arm TCP or base front — + standoff + base length +
    safety margin)."""
    try:
        box = world.movable_by_id(obstacle_id)
    except KeyError:
        return None
    params = (relocation_kwargs or {}).get("params")
    push = getattr(params, "push", None)
    standoff = getattr(push, "standoff", DEFAULT_STANDOFF)
    pusher_reach = getattr(getattr(push, "pusher", None), "reach", world.robot.geometry.push_tcp_forward)
    reach = pusher_reach + standoff + world.robot.footprint[0] / 2.0 + world.planner.safety_margin
    return box.polygon.buffer(reach, join_style="mitre")


# ======================================================================================================
# Construction (library and CLI)
# ======================================================================================================

def default_expander(llm: LLMConfig | None = None, *, use_env: bool = True, max_llm_calls: int = 8,
                     relocate: RelocateFn | None = None, params: ExpansionParams | None = None) -> DependencyExpander:
    """The expander ``namo-bt plan`` uses: LLM first when configured (``llm`` or ``NAMO_LLM_*``), then the
    offline geometric reasoner. Without configuration it is fully offline and deterministic."""
    if llm is None and use_env:
        llm = LLMConfig.from_env()
    reasoners: list[Reasoner] = []
    if llm is not None:
        reasoners.append(CachedReasoner(OpenAIReasoner(llm), max_calls=max_llm_calls))
    reasoners.append(GeometricReasoner())
    return DependencyExpander(reasoners, relocate=relocate, params=params)


def add_llm_arguments(parser: argparse.ArgumentParser) -> None:
    """CLI options of the LLM fallback (each defaults to its ``NAMO_LLM_*`` environment variable)."""
    g = parser.add_argument_group("dependency expansion (LLM fallback)")
    if "--no-dependency-expansion" not in parser._option_string_actions:  # the plan CLI may define it itself
        g.add_argument("--no-dependency-expansion", action="store_true",
                       help="geometry-only planning: never expand dependencies when a blocker cannot be relocated")
    g.add_argument("--llm-base-url", metavar="URL",
                   help="OpenAI-compatible endpoint, e.g. http://127.0.0.1:8080/v1 (env NAMO_LLM_BASE_URL); "
                        "unset: offline geometric reasoner only")
    g.add_argument("--llm-model", metavar="NAME", help="model name (env NAMO_LLM_MODEL)")
    g.add_argument("--llm-api-key", metavar="KEY", help="API key (env NAMO_LLM_API_KEY; local servers need none)")
    g.add_argument("--llm-timeout", metavar="S", type=float, help="seconds per LLM call (env NAMO_LLM_TIMEOUT, "
                                                                  "default 20)")
    g.add_argument("--llm-max-calls", metavar="N", type=int, default=8, help="LLM calls per plan (default 8)")
    g.add_argument("--llm-json-mode", action="store_true", default=None,
                   help="request response_format=json_object (env NAMO_LLM_JSON_MODE)")


def expander_from_args(args: argparse.Namespace, params: ExpansionParams | None = None) -> DependencyExpander | None:
    """The expander for parsed CLI options (None with ``--no-dependency-expansion``)."""
    if getattr(args, "no_dependency_expansion", False):
        return None
    llm = LLMConfig.from_env(base_url=getattr(args, "llm_base_url", None), model=getattr(args, "llm_model", None),
                             api_key=getattr(args, "llm_api_key", None), timeout_s=getattr(args, "llm_timeout", None),
                             json_mode=getattr(args, "llm_json_mode", None))
    return default_expander(llm, use_env=False, max_llm_calls=getattr(args, "llm_max_calls", 8) or 8,
                            params=params)
