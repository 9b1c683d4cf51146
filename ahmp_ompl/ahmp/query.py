"""What one AHMP query's phases share: :class:`QueryContext`, built once per query.

:meth:`AHMP._answer <ahmp_ompl.ahmp.planner.AHMP>` reads the world's version once, builds the
query's :class:`~ahmp_ompl.ahmp.cost.CostModel` (which holds the clearance oracle and the
evidence) and wraps them, with the termination condition and the growth cap, in one frozen
value that every phase (reuse, direct, highway, search) takes instead of a loose ``world``
number, cost model and stop callable. A phase that needs the cautious cost (no cached motion
clears the success floor) gets a copy with that cost model (:meth:`QueryContext.with_cost`); the
world never changes within a query: a change made while a query runs is seen by the next one.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

from ..belief import Observation
from ..errors import OptionsError
from .cost import ClearanceOracle, CostModel


@dataclass(frozen=True)
class QueryContext:
    """One query's world, cost model, clearance oracle and termination condition.

    Attributes:
        world: the world version the query is answered in (read once, when it starts).
        cost: the query's cost model (measured in ``world``; it holds the evidence and the
            clearance oracle).
        stop: the termination condition (``True``: stop now).
        objective: the problem's OMPL optimization objective, or ``None`` (path length or the
            composite cost).
        growth_cap: the most milestones the roadmap may grow to while start and goal are not
            connected (``None``: no cap).
    """

    world: int
    cost: CostModel
    stop: Callable[[], bool]
    objective: Any = None
    growth_cap: int | None = None

    def __post_init__(self) -> None:
        if self.cost.world != self.world:
            raise OptionsError(
                f"the query's cost model measures clearances in world {self.cost.world}, the query runs in "
                f"world {self.world}: build both from one world version"
            )

    @property
    def observation(self) -> Observation:
        """The evidence the query is planned under (the cost model's)."""
        return self.cost.observation

    @property
    def clearance(self) -> ClearanceOracle:
        """The clearance oracle (memoized per world; asked in :attr:`world`)."""
        return self.cost.clearance

    def with_cost(self, cost: CostModel) -> QueryContext:
        """This context with another cost model of the same world (the cautious one)."""
        return replace(self, cost=cost)


__all__ = ["QueryContext"]
