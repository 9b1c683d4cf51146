"""The one record of a planned leg, for every planner the benchmark runs, and the conversions
that build it (from the AHMP planner's :class:`~ahmp_ompl.planner.QueryResult`, from an OMPL
``PlannerStatus`` + path, and from the OMPL façade's :class:`~ahmp_ompl.ompl_planners.PlanResult`).

Outcomes use the vocabulary of :mod:`ahmp_ompl.results`: a leg's :class:`~ahmp_ompl.results.Status`
and, for AHMP, its :class:`~ahmp_ompl.results.Source`.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np
from ompl import base as ob

from ..ompl_planners import PlanResult
from ..planner import QueryResult
from ..results import Source, Status
from ..space import path_length

__all__ = [
    "ASTAR",
    "AHMP",
    "DIGEST_DECIMALS",
    "OMPL_PRM",
    "OMPL_RRT",
    "OMPL_RRTCONNECT",
    "Leg",
    "leg_from_ompl",
    "leg_from_plan_result",
    "leg_from_query",
    "path_digest",
    "source_of",
    "status_of",
]

# --- planner labels (one vocabulary for the records, the CSV files and the plots) ---------------
#: AHMP; the ablation (our A* with the HMS off: the roadmap optimum); OMPL's PRM on the shared
#: roadmap; OMPL's RRT and RRTConnect under an iteration budget.
AHMP, ASTAR, OMPL_PRM, OMPL_RRT, OMPL_RRTCONNECT = "ahmp", "astar", "ompl_prm", "ompl_rrt", "ompl_rrtconnect"

#: Decimals kept when hashing a path for the determinism comparison (float64 round-off is 1e-16).
DIGEST_DECIMALS = 10


def status_of(raw: str | Status) -> Status:
    """The :class:`Status` of a status string (anything unknown as ``unknown``)."""
    if isinstance(raw, Status):
        return raw
    try:
        return Status(raw)
    except ValueError:
        return Status.UNKNOWN


def source_of(raw: str | Source | None) -> Source | None:
    """The :class:`Source` of a source string, ``None`` for none."""
    return None if raw is None else Source(raw)


def path_digest(path: np.ndarray | None) -> str:
    """Short hash of a path's waypoints (rounded to :data:`DIGEST_DECIMALS`); ``""`` for none."""
    if path is None:
        return ""
    arr = np.ascontiguousarray(np.round(np.asarray(path, dtype=np.float64), DIGEST_DECIMALS))
    return hashlib.sha1(arr.tobytes()).hexdigest()[:16]


@dataclass(frozen=True, kw_only=True)
class Leg:
    """One planned leg of a goal sequence (leg i starts at goal i-1), for any planner.

    Attributes:
        planner: a planner label (:data:`AHMP`, :data:`ASTAR`, :data:`OMPL_PRM`, ...).
        index: leg index within the sequence.
        time_s: wall time of the query (AHMP: ``query``; OMPL: clear + set start/goal + solve).
        status: the outcome; the leg is solved when it is ``exact_solution``.
        length: joint-space path length (``inf`` when unsolved).
        cost: path cost under the planner's search cost (the length for OMPL's planners).
        source: AHMP's leg source, ``None`` for OMPL's planners and unsolved legs.
        expansions: AHMP's A* expansions, else ``None``.
        checks: AHMP's validity checks, else ``None``.
        iterations: RRT / RRTConnect iterations used, else ``None``.
        primitive_id: AHMP primitive returned or created, else ``None``.
        milestones: OMPL PRM's milestone count after the query (it grows), else ``None``.
        capped: the wall-time safety cap stopped a tree planner.
        digest: :func:`path_digest` of the path.
        valid: the path passed the dense re-check (``True`` when unsolved or not checked).
        path: (N, d) waypoints, or ``None`` (not compared, not in :meth:`to_dict` by default).
    """

    planner: str
    index: int
    time_s: float
    status: Status
    length: float = math.inf
    cost: float = math.inf
    source: Source | None = None
    expansions: int | None = None
    checks: int | None = None
    iterations: int | None = None
    primitive_id: int | None = None
    milestones: int | None = None
    capped: bool = False
    digest: str = ""
    valid: bool = True
    path: np.ndarray | None = field(default=None, repr=False, compare=False)

    @property
    def solved(self) -> bool:
        """An exact solution was returned."""
        return self.status.solved

    def without_path(self) -> Leg:
        """This record with the waypoints dropped (the digest stays): what results keep."""
        return replace(self, path=None)

    def checked(self, valid: bool) -> Leg:
        """This record with the outcome of the dense re-check of its path."""
        return replace(self, valid=bool(valid))

    def to_dict(self, with_path: bool = False) -> dict[str, Any]:
        """JSON-ready summary (``inf`` becomes ``None``; enums their strings)."""
        out: dict[str, Any] = {}
        for f in fields(self):
            if f.name == "path":
                continue
            v = getattr(self, f.name)
            if isinstance(v, Status | Source):
                v = v.value
            elif isinstance(v, float) and not math.isfinite(v):
                v = None
            out[f.name] = v
        out["solved"] = self.solved
        if with_path:
            out["path"] = None if self.path is None else self.path.tolist()
        return out


def leg_from_query(planner: str, index: int, res: QueryResult, wall_s: float) -> Leg:
    """The record of one AHMP query (``wall_s`` measured by the caller around ``query``)."""
    status = status_of(res.status)
    if status.solved and res.path is None:
        status = Status.UNKNOWN  # an exact status without a path is not a solution
    solved = status.solved
    return Leg(planner=planner, index=index, time_s=wall_s, status=status,
               length=res.length if solved else math.inf, cost=res.cost,
               source=source_of(res.source), expansions=res.expansions, checks=res.checks,
               primitive_id=res.primitive_id, digest=path_digest(res.path), path=res.path)


def leg_from_ompl(planner: str, index: int, status: ob.PlannerStatus, path: np.ndarray | None, wall_s: float,
                  **extra: Any) -> Leg:
    """The record of one OMPL ``solve``: ``path`` is the exact solution path, or ``None`` (then
    the leg is not solved whatever the status says, e.g. an approximate solution). ``extra``
    sets the OMPL-only fields (``milestones``, ``iterations``, ``capped``)."""
    st = Status.from_ompl(status)
    if path is None and st.solved:
        st = Status.UNKNOWN
    elif path is not None and not st.solved:
        path = None  # only an exact solution's path is the planner's answer
    length = path_length(path) if path is not None else math.inf
    return Leg(planner=planner, index=index, time_s=wall_s, status=st, length=length, cost=length,
               digest=path_digest(path), path=path, **extra)


def leg_from_plan_result(res: PlanResult, *, planner: str, index: int = 0) -> Leg:
    """The record of one OMPL-façade query (:meth:`~ahmp_ompl.space.PlanningContext.plan`)."""
    status = status_of(res.status)
    path = res.path if status.solved else None
    if path is None and status.solved:
        status = Status.UNKNOWN
    length = path_length(path) if path is not None else math.inf
    return Leg(planner=planner, index=index, time_s=res.planning_time_s, status=status, length=length,
               cost=length, digest=path_digest(path), path=path)
