"""Answering legs with each planner under test, as :class:`~ahmp_ompl.bench.records.Leg` records:
AHMP (and its ablation), OMPL's PRM on the shared roadmap, OMPL's RRT / RRTConnect under an
iteration budget; goal sequences (leg i starts at goal i-1) and the untimed warm-up.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Sequence

import numpy as np
from ompl import base as ob
from ompl import geometric as og

from ..belief import Observation
from ..errors import OptionsError
from ..planner import AHMP
from ..roadmap import astar
from ..space import PlanningContext
from .problem import SharedRoadmap, make_ablation
from .records import AHMP as AHMP_LABEL
from .records import ASTAR, OMPL_PRM, OMPL_RRT, Leg, leg_from_ompl, leg_from_query

__all__ = [
    "OMPL_QUERY_TIME_LIMIT_S",
    "TreePlanner",
    "ahmp_leg",
    "interleaved_legs",
    "legs_of",
    "ompl_prm_leg",
    "run_ahmp_sequence",
    "run_ompl_prm_sequence",
    "warm_up",
]

#: Budget (s) of one OMPL PRM query: generous, a connected query on a grown roadmap takes ms.
OMPL_QUERY_TIME_LIMIT_S = 10.0
#: Orders of the three interleaved planners, one per leg in turn (see :func:`interleaved_legs`).
_TURN_ORDERS = tuple(itertools.permutations(range(3)))


def legs_of(start: np.ndarray | Sequence[float], goals: np.ndarray | Sequence[Sequence[float]]
            ) -> list[tuple[np.ndarray, np.ndarray]]:
    """(start, goal) of each leg: leg i starts at goal i-1."""
    gs = np.asarray(goals, dtype=float)
    starts = [np.asarray(start, dtype=float), *gs[:-1]] if len(gs) else []
    return list(zip(starts, gs, strict=True))


def ahmp_leg(planner: AHMP, label: str, index: int, start: np.ndarray, goal: np.ndarray,
             observation: Observation | None = None) -> Leg:
    """One timed ``planner.query`` (the wall time is measured around the call)."""
    t0 = time.perf_counter()
    res = planner.query(start, goal, observation=observation)
    return leg_from_query(label, index, res, time.perf_counter() - t0)


def ompl_prm_leg(shared: SharedRoadmap, ctx: PlanningContext, index: int, start: np.ndarray, goal: np.ndarray,
                 time_limit: float = OMPL_QUERY_TIME_LIMIT_S) -> Leg:
    """One OMPL PRM query on the shared ``og.PRM``: OMPL's multi-query sequence
    ``pdef.clearSolutionPaths(); prm.clearQuery(); ss.setStartAndGoalStates(s, g);
    ss.solve(ob.timedPlannerTerminationCondition(time_limit))``, all inside the timed interval
    (``ss.solve(seconds)`` would add about 0.9 ms per call: the termination condition is built
    without that per-call overhead, as a C++ user's ``solve(ptc)`` is); the path is OMPL's roadmap path (not
    simplified). OMPL's ``solve`` adds start and goal as permanent milestones and grows the roadmap
    until the query is solved; the milestone count after the query is recorded."""
    ss = shared.simple_setup(ctx)
    prm = shared.prm
    s_state, g_state = ctx.state(start), ctx.state(goal)
    t0 = time.perf_counter()
    ss.getProblemDefinition().clearSolutionPaths()
    prm.clearQuery()
    ss.setStartAndGoalStates(s_state, g_state)
    status = ss.solve(ob.timedPlannerTerminationCondition(time_limit))
    wall = time.perf_counter() - t0
    path = ctx.path_array(ss.getSolutionPath()) if ss.haveExactSolutionPath() else None
    return leg_from_ompl(OMPL_PRM, index, status, path, wall, milestones=int(prm.milestoneCount()))


def run_ahmp_sequence(
    planner: AHMP,
    start: np.ndarray | Sequence[float],
    goals: np.ndarray | Sequence[Sequence[float]],
    observation: Observation | None = None,
    *,
    label: str | None = None,
) -> list[Leg]:
    """Visit ``goals`` in order from ``start`` with ``planner.query`` (leg i starts at goal i-1,
    whether or not leg i-1 was solved, so every planner answers the same legs)."""
    name = label or (AHMP_LABEL if planner.options.use_hms else ASTAR)
    return [ahmp_leg(planner, name, i, s, g, observation) for i, (s, g) in enumerate(legs_of(start, goals))]


def run_ompl_prm_sequence(
    shared: SharedRoadmap,
    ctx: PlanningContext,
    start: np.ndarray | Sequence[float],
    goals: np.ndarray | Sequence[Sequence[float]],
    time_limit: float = OMPL_QUERY_TIME_LIMIT_S,
) -> list[Leg]:
    """Visit ``goals`` with OMPL's PRM on the ``og.PRM`` that grew the shared roadmap
    (:func:`ompl_prm_leg` per leg)."""
    if not (math.isfinite(time_limit) and time_limit > 0):
        raise OptionsError(f"time_limit must be a positive number of seconds, got {time_limit}")
    return [ompl_prm_leg(shared, ctx, i, s, g, time_limit) for i, (s, g) in enumerate(legs_of(start, goals))]


def interleaved_legs(
    planner: AHMP,
    ablation: AHMP,
    shared: SharedRoadmap,
    ctx: PlanningContext,
    start: np.ndarray | Sequence[float],
    goals: np.ndarray | Sequence[Sequence[float]],
    *,
    time_limit: float = OMPL_QUERY_TIME_LIMIT_S,
    observation: Observation | None = None,
) -> tuple[list[Leg], list[Leg], list[Leg]]:
    """AHMP, its ablation and OMPL's PRM answer the same legs taking turns leg by leg (all three
    answer leg i, then leg i+1), so that a change of machine load affects them alike. The order
    runs through the six permutations of the three planners, leg after leg: the query right after
    another planner's (OMPL's solve grows its roadmap in a thread) meets cold CPU caches and
    measurably pays for it (up to ~2x on a long search), and over six legs each planner follows
    each other one equally often (a cyclic rotation of three would put AHMP after OMPL's PRM on
    two legs in three). Each planner keeps its own state across its legs exactly as in a
    sequential run. Returns the (AHMP, ablation, OMPL PRM) legs."""
    if not (math.isfinite(time_limit) and time_limit > 0):
        raise OptionsError(f"time_limit must be a positive number of seconds, got {time_limit}")
    ahmp: list[Leg] = []
    abl: list[Leg] = []
    prm: list[Leg] = []
    for i, (s, g) in enumerate(legs_of(start, goals)):
        turns = [
            lambda i=i, s=s, g=g: ahmp.append(ahmp_leg(planner, AHMP_LABEL, i, s, g, observation)),
            lambda i=i, s=s, g=g: abl.append(ahmp_leg(ablation, ASTAR, i, s, g, observation)),
            lambda i=i, s=s, g=g: prm.append(ompl_prm_leg(shared, ctx, i, s, g, time_limit)),
        ]
        for k in _TURN_ORDERS[i % len(_TURN_ORDERS)]:
            turns[k]()
    return ahmp, abl, prm


def warm_up(ctx: PlanningContext, shared: SharedRoadmap, start: np.ndarray, goal: np.ndarray) -> None:
    """One untimed query of each planner, so that no timed query pays a one-off cost: the
    roadmap's k-d tree and compiled search (numba's kernels loaded, ~0.5 s) and OMPL's
    ``SimpleSetup.setup``. The OMPL query adds its start and goal milestones, as any query does."""
    shared.roadmap.nearest(np.asarray(start, dtype=float), 1)
    astar(shared.roadmap, [(0, 0.0)], [(0, 0.0)])  # start == goal: loads the compiled search only
    make_ablation(ctx, shared).query(start, goal)
    run_ompl_prm_sequence(shared, ctx, start, np.asarray(goal, dtype=float)[None, :])


class TreePlanner:
    """OMPL's RRT or RRTConnect answering legs under an iteration budget.

    Both planners evaluate their termination condition once per iteration, so the budget is
    enforced by a termination condition that counts its own calls; a leg not solved when the
    budget is spent fails (its time still counts). ``time_cap_s`` is a wall-time safety net only;
    hitting it is recorded (``capped``). One planner instance is reused (``clear`` per leg), so
    its random stream is one sequence."""

    def __init__(self, ctx: PlanningContext, kind: str, budget: int, time_cap_s: float) -> None:
        self.ctx = ctx
        self.planner = og.RRT(ctx.si) if kind == OMPL_RRT else og.RRTConnect(ctx.si)
        self.setup = og.SimpleSetup(ctx.si)
        self.setup.setPlanner(self.planner)
        self.label = kind
        self.budget = int(budget)
        self.time_cap_s = float(time_cap_s)

    def leg(self, index: int, start: np.ndarray, goal: np.ndarray) -> Leg:
        """Answer one leg; the record carries the path and its dense re-check."""
        ctx, ss = self.ctx, self.setup
        calls = [0]
        capped = [False]
        s_state, g_state = ctx.state(start), ctx.state(goal)
        t0 = time.perf_counter()
        deadline = t0 + self.time_cap_s

        def stop() -> bool:
            calls[0] += 1
            if calls[0] > self.budget:
                return True
            if time.perf_counter() > deadline:
                capped[0] = True
                return True
            return False

        self.planner.clear()
        ss.getProblemDefinition().clearSolutionPaths()
        ss.setStartAndGoalStates(s_state, g_state)
        status = ss.solve(ob.PlannerTerminationCondition(stop))
        wall = time.perf_counter() - t0
        path = ctx.path_array(ss.getSolutionPath()) if ss.haveExactSolutionPath() else None
        leg = leg_from_ompl(self.label, index, status, path, wall, iterations=min(calls[0], self.budget),
                            capped=capped[0])
        return leg.checked(True if leg.path is None else bool(ctx.path_is_valid(leg.path)))
