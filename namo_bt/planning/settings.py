"""The planner's tunables besides the relocation parameters, bundled for one call of the planner.

:class:`PlanningSettings` is what :func:`~namo_bt.planning.namo.plan_namo` and
:func:`~namo_bt.planning.stages.planning_context` take from a configuration (``namo_bt.config``): the
relocation parameters (with their push search), the navigation queries' options and the two Hybrid A*
passes. The defaults are the values every published figure was measured with, so a planner called without
settings plans exactly as before. The search passes are passed down to every navigation query of the
context (:class:`~namo_bt.planning.world_nav.NavContext`), never written into module globals.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from namo_bt.planning.hybrid_astar import COARSE, FINE, SearchConfig
from namo_bt.planning.relocation import RelocationParams


@dataclass(frozen=True)
class NavigationParams:
    """Options of the planner's navigation queries."""

    time_limit: float = 30.0          # wall-clock safety net per query (s); effort budgets decide the answer
    grid_resolution: float = 0.05     # occupancy grid cell size (m)
    max_reference_paths: int = 3      # reference paths (all movables removed) tried for NAMO hypotheses
    relaxed_margins: tuple[float, ...] = (0.5, 0.25, 0.0)  # fractions of the safety margin tried, in order, when the fixed obstacles leave no route that keeps it ([]: never)


@dataclass(frozen=True)
class SearchPasses:
    """The Hybrid A* passes of every navigation query: coarse first, fine when the coarse one fails."""

    coarse: SearchConfig = COARSE
    fine: SearchConfig = FINE

    @property
    def passes(self) -> tuple[SearchConfig, ...]:
        return (self.coarse, self.fine)


@dataclass(frozen=True)
class PlanningSettings:
    """Everything tunable about one planner call (the scene's own ``planner:`` weights aside)."""

    relocation: RelocationParams = field(default_factory=RelocationParams)
    navigation: NavigationParams = field(default_factory=NavigationParams)
    search: SearchPasses = field(default_factory=SearchPasses)
