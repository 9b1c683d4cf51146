"""The outcome of one AHMP query (one leg of a goal sequence): :class:`QueryResult`."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..results import Source, Status

#: Queries :attr:`AHMP.history <ahmp_ompl.ahmp.AHMP.history>` keeps (the newest; older ones are
#: dropped): a long-running planner answers millions of queries, ~1 kB each.
HISTORY_LIMIT = 1000


@dataclass(frozen=True)
class QueryResult:
    """One AHMP query (one leg of a goal sequence).

    Attributes:
        status: :class:`~ahmp_ompl.results.Status` (``exact_solution``, ``timeout``,
            ``invalid_start``, ``invalid_goal``, ...).
        source: :class:`~ahmp_ompl.results.Source`: ``reuse`` (exact reuse, no search),
            ``direct`` (the straight motion is valid: optimal for path length, no search),
            ``highway`` (via a cached primitive) or ``search`` (A* on the roadmap); ``None``
            when unsolved.
        path: (N, d) waypoints, start first.
        cost: cost of the path under the query's cost model (path length by default).
        expansions: A* node expansions spent on this query.
        time_s: wall time of the query.
        primitive_id: the primitive returned (reuse) or created/updated for this path.
        checks: validity checks spent (connections, lazy re-validation, roadmap growth).
        details: source-specific facts (``p_success`` of a reuse, the ramps of a highway,
            ``grown`` milestones added past the roadmap to connect start and goal).
    """

    status: Status
    source: Source | None = None
    path: np.ndarray | None = None
    cost: float = math.inf
    expansions: int = 0
    time_s: float = 0.0
    primitive_id: int | None = None
    checks: int = 0
    details: dict[str, Any] = field(default_factory=dict)

    @property
    def solved(self) -> bool:
        """True for an exact solution."""
        return self.status is Status.EXACT_SOLUTION and self.path is not None

    @property
    def length(self) -> float:
        """Joint-space length of the path (``inf`` if none)."""
        if self.path is None:
            return math.inf
        return float(np.linalg.norm(np.diff(self.path, axis=0), axis=1).sum())

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (per-leg record of ``ahmp plan --planner ahmp``)."""
        return {
            "status": self.status.value,
            "source": None if self.source is None else self.source.value,
            "path": None if self.path is None else self.path.tolist(),
            "cost": self.cost if math.isfinite(self.cost) else None,
            "path_length": self.length if self.path is not None else None,
            "expansions": self.expansions,
            "planning_time_s": self.time_s,
            "primitive_id": self.primitive_id,
            **self.details,
        }


__all__ = ["HISTORY_LIMIT", "QueryResult"]
