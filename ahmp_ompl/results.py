"""One vocabulary for planning outcomes: :class:`Status` and :class:`Source`.

Every layer (the AHMP planner, the OMPL façade, the benchmark, the CLI's JSON) reports a leg's
outcome with these values. Both are ``str`` enums, so ``Status.TIMEOUT == "timeout"`` holds and
the JSON and CSV files keep their snake-case strings.
"""

from __future__ import annotations

from enum import StrEnum

from ompl import base as ob


class Status(StrEnum):
    """Outcome of one planning query: OMPL's ``PlannerStatus`` values in snake case, plus
    ``invalid_path`` for a path that a planner returned but that failed the dense re-check on
    the exact geometry (it is never handed out as a solution)."""

    EXACT_SOLUTION = "exact_solution"
    APPROXIMATE_SOLUTION = "approximate_solution"
    TIMEOUT = "timeout"
    INVALID_START = "invalid_start"
    INVALID_GOAL = "invalid_goal"
    UNRECOGNIZED_GOAL_TYPE = "unrecognized_goal_type"
    CRASH = "crash"
    ABORT = "abort"
    INFEASIBLE = "infeasible"
    INVALID_PATH = "invalid_path"
    UNKNOWN = "unknown"

    def __str__(self) -> str:
        return self.value

    @property
    def solved(self) -> bool:
        """True for an exact solution."""
        return self is Status.EXACT_SOLUTION

    @classmethod
    def from_ompl(cls, status: ob.PlannerStatus) -> Status:
        """The status of an OMPL ``PlannerStatus``."""
        return _FROM_OMPL.get(status.getStatus(), cls.UNKNOWN)

    def to_ompl(self) -> ob.PlannerStatus:
        """The OMPL ``PlannerStatus`` of this status (``invalid_path`` maps to ``TIMEOUT``: no
        valid path was found in time)."""
        return ob.PlannerStatus(_TO_OMPL[self])


class Source(StrEnum):
    """Where a solved leg's path came from."""

    #: exact reuse of a cached primitive, no search
    REUSE = "reuse"
    #: the straight motion between start and goal is valid (optimal for path length)
    DIRECT = "direct"
    #: via a cached primitive entered and left near start and goal (on-ramp / off-ramp)
    HIGHWAY = "highway"
    #: full A* on the roadmap
    SEARCH = "search"
    #: an OMPL planner (RRT, RRTConnect, PRM, ...)
    OMPL = "ompl"

    def __str__(self) -> str:
        return self.value


_PS = ob.PlannerStatus
_FROM_OMPL = {
    _PS.EXACT_SOLUTION: Status.EXACT_SOLUTION,
    _PS.APPROXIMATE_SOLUTION: Status.APPROXIMATE_SOLUTION,
    _PS.TIMEOUT: Status.TIMEOUT,
    _PS.INVALID_START: Status.INVALID_START,
    _PS.INVALID_GOAL: Status.INVALID_GOAL,
    _PS.UNRECOGNIZED_GOAL_TYPE: Status.UNRECOGNIZED_GOAL_TYPE,
    _PS.CRASH: Status.CRASH,
    _PS.ABORT: Status.ABORT,
    _PS.INFEASIBLE: Status.INFEASIBLE,
    _PS.UNKNOWN: Status.UNKNOWN,
}
_TO_OMPL = {v: k for k, v in _FROM_OMPL.items()}
_TO_OMPL[Status.INVALID_PATH] = _PS.TIMEOUT

__all__ = ["Source", "Status"]
