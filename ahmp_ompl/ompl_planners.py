"""OMPL's own planners on a :class:`~ahmp_ompl.space.PlanningContext`: one query, one result.

:func:`plan_with_ompl` plans from a start to a goal with an OMPL planner chosen by name
(:data:`OMPL_PLANNERS`) or given as an ``ob.Planner``, and returns a :class:`PlanResult`. Every
returned path is re-checked densely on the exact geometry (at a quarter of the motion
resolution); a path that fails that check is re-planned at half the resolution (at most
:data:`MAX_REPLANS` times) and otherwise reported as ``invalid_path``, never returned as a
solution.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from ompl import base as ob
from ompl import geometric as og

from .errors import OptionsError, UnknownNameError
from .results import Status
from .space import PlanningContext, path_length

logger = logging.getLogger(__name__)

#: OMPL planners selectable by name (the AHMP planner is "ahmp" in the CLI, not here).
OMPL_PLANNERS: dict[str, Callable[[ob.SpaceInformation], ob.Planner]] = {
    "rrt": og.RRT,
    "rrtconnect": og.RRTConnect,
    "prm": og.PRM,
    "prmstar": og.PRMstar,
}

#: Re-plans (each at half the previous motion resolution) after a path fails the dense re-check.
MAX_REPLANS = 3

#: Shortest time (s) given to OMPL's path simplifier, even when the planning budget is spent.
MIN_SIMPLIFY_TIME_S = 0.05
#: Longest time (s) given to OMPL's path simplifier.
MAX_SIMPLIFY_TIME_S = 1.0


def status_name(status: ob.PlannerStatus) -> Status:
    """The :class:`Status` of an OMPL planner status (a ``str``: ``"exact_solution"``, ...)."""
    return Status.from_ompl(status)


def make_ompl_planner(si: ob.SpaceInformation, name: str) -> ob.Planner:
    """An OMPL planner by name (see :data:`OMPL_PLANNERS`).

    Raises:
        UnknownNameError: listing the planner names that exist.
    """
    key = name.lower()
    if key not in OMPL_PLANNERS:
        raise UnknownNameError("planner", name, OMPL_PLANNERS)
    return OMPL_PLANNERS[key](si)


@dataclass(frozen=True)
class PlanResult:
    """Outcome of one planning query (an OMPL planner's, or one AHMP leg as the CLI reports it).

    Attributes:
        status: the outcome; a string is converted to :class:`Status`.
        planner: the planner's name (``"RRTConnect"``, ``"AHMP"``...).
        joint_names: planning joints, the columns of ``path``.
        path: (N, dof) waypoints, ``None`` when there is no path.
        planning_time_s: wall time of the query, s.
        extra: more JSON-ready fields merged into :meth:`to_dict` (AHMP's source, expansions...).
    """

    status: Status
    planner: str
    joint_names: list[str]
    path: np.ndarray | None
    planning_time_s: float
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "status", Status(self.status))

    @property
    def solved(self) -> bool:
        """True for an exact solution with a path."""
        return self.status.solved and self.path is not None

    @property
    def path_length(self) -> float | None:
        """Joint-space Euclidean length of the path, ``None`` when there is none."""
        if self.path is None:
            return None
        return path_length(self.path)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (the ``ahmp plan --json`` contract)."""
        out: dict[str, Any] = {
            "status": self.status.value,
            "planner": self.planner,
            "joint_names": list(self.joint_names),
            "path": None if self.path is None else self.path.tolist(),
            "planning_time_s": self.planning_time_s,
            "path_length": self.path_length,
        }
        out.update(self.extra)
        return out


def plan_with_ompl(
    context: PlanningContext,
    start: np.ndarray,
    goal: np.ndarray,
    *,
    planner: str | ob.Planner = "rrtconnect",
    time_limit: float = 5.0,
    simplify: bool = True,
) -> PlanResult:
    """Plan from ``start`` to ``goal`` with an OMPL planner (by name, or any ``ob.Planner``).

    Start and goal are validated first (:class:`ConfigurationError` on bad input). The returned
    path is simplified (OMPL's shortcutting) when ``simplify`` and re-checked densely; if only the
    simplified path fails that check, the planner's unsimplified path is returned.

    Raises:
        OptionsError: ``time_limit`` is not a positive number of seconds.
        UnknownNameError: an unknown planner name.
    """
    if not (math.isfinite(time_limit) and time_limit > 0):
        raise OptionsError(f"time limit must be a positive number of seconds, got {time_limit}")
    q0 = context.validate(start, "start")
    q1 = context.validate(goal, "goal")
    pl = make_ompl_planner(context.si, planner) if isinstance(planner, str) else planner
    ss = og.SimpleSetup(context.si)
    ss.setPlanner(pl)
    ss.setStartAndGoalStates(context.state(q0), context.state(q1))
    t0 = time.perf_counter()
    try:
        status, path = _solve_and_recheck(context, ss, pl, t0 + time_limit, simplify)
    finally:
        context.set_motion_resolution(None)
    elapsed = time.perf_counter() - t0
    logger.info("%s: %s in %.3f s", pl.getName(), status, elapsed)
    return PlanResult(status, pl.getName(), list(context.robot.joint_names), path, elapsed)


def _solve_and_recheck(
    context: PlanningContext, ss: og.SimpleSetup, pl: ob.Planner, deadline: float, simplify: bool
) -> tuple[Status, np.ndarray | None]:
    """The re-plan loop: solve, simplify, re-check densely; halve the resolution on a graze."""
    resolution = context.options.motion_resolution
    status = Status.TIMEOUT
    path: np.ndarray | None = None
    for attempt in range(MAX_REPLANS + 1):
        remaining = deadline - time.perf_counter()
        if remaining <= 0:
            break
        # a termination condition object: ss.solve(seconds) costs about 0.9 ms more per call
        status = status_name(ss.solve(ob.timedPlannerTerminationCondition(remaining)))
        path = None
        if status not in (Status.EXACT_SOLUTION, Status.APPROXIMATE_SOLUTION) or not ss.haveSolutionPath():
            break
        raw = None
        if simplify and status is Status.EXACT_SOLUTION:
            raw = context.path_array(ss.getSolutionPath())
            left = deadline - time.perf_counter()
            ss.simplifySolution(min(MAX_SIMPLIFY_TIME_S, max(MIN_SIMPLIFY_TIME_S, left)))
        path = context.path_array(ss.getSolutionPath())
        if context.path_is_valid(path):
            break
        # shortcutting pulls the path tight against obstacles, so a graze the planning
        # resolution missed is most often in the simplified path: fall back to the raw one
        if raw is not None and context.path_is_valid(raw):
            logger.info("%s simplified path fails the dense re-check; returning the unsimplified path", pl.getName())
            return status, raw
        # a thin obstacle slipped between two motion-check samples: halve the step, re-plan
        logger.warning(
            "%s path fails the dense re-check at resolution %.4f; re-planning at %.4f (attempt %d)",
            pl.getName(), resolution, resolution / 2, attempt + 1,
        )
        status, path = Status.INVALID_PATH, None
        resolution /= 2
        context.set_motion_resolution(resolution)
        pl.clear()
        ss.getProblemDefinition().clearSolutionPaths()
    return status, path


__all__ = ["MAX_REPLANS", "OMPL_PLANNERS", "PlanResult", "make_ompl_planner", "plan_with_ompl", "status_name"]
