"""Where OMPL's PRM spends a query's time: connecting start and goal, growing, searching.

OMPL's ``PRM::solve`` (OMPL 2.0) first adds the start and the goal as permanent milestones on
the calling thread (each one's validity check, then motion checks to its k nearest milestones),
then starts a solution thread that runs A* (``maybeConstructSolution``, boost's A* in C++; it
sleeps 1 ms between attempts while start and goal are not connected) while the calling thread
keeps growing the roadmap (sampling new milestones and checking their motions) until the
solution thread reports a path. With a Python validity checker every check runs Python code.

:func:`ompl_prm_split_leg` runs one such query with the validity checker and the motion
validator wrapped, so that every check is timed and attributed to its phase:

* ``setup``: ``clearQuery`` + ``setStartAndGoalStates`` + entering ``solve``, up to the first check;
* ``connect``: from the first check to the end of the last check of the start and goal milestones
  (validity checks while at most the start has been added, motion checks while at most start and
  goal have been added); PRM connects each to its ``k`` nearest milestones (the roadmap's
  ``k_neighbors``);
* ``search``: from there to the return of ``solve``: OMPL's A* in its solution thread, while the
  calling thread grows the roadmap (the checks of that growth are counted and timed separately,
  as ``growth_s``, within this interval).

The wrappers add a Python call per check, so the instrumented query is somewhat slower than a
timed one; the split is run on its own pass, never in the timed legs.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from ompl import base as ob

from ..space import PlanningContext
from .problem import SharedRoadmap

__all__ = ["PrmSplit", "ompl_prm_split_leg", "summarize_splits"]

#: Milestones a query adds before growth starts: its start and its goal (one of each).
_QUERY_MILESTONES = 2


@dataclass(frozen=True)
class PrmSplit:
    """One instrumented OMPL PRM query (seconds; counts of checks)."""

    total_s: float
    setup_s: float
    connect_s: float
    search_s: float
    connect_checks: int
    connect_states: int
    growth_s: float
    growth_checks: int
    growth_states: int
    growth_milestones: int
    solved: bool


class _TimedMotionValidator(ob.MotionValidator):
    """Times the two-state ``checkMotion`` calls of an inner validator and tags them with the
    milestone count of the PRM at the time of the call."""

    def __init__(self, si: ob.SpaceInformation, inner: ob.MotionValidator, probe: _Probe) -> None:
        super().__init__(si)
        self._inner = inner
        self._probe = probe

    def checkMotion(self, s1: ob.State, s2: ob.State, *rest: object) -> bool:  # noqa: N802 - OMPL's name
        p = self._probe
        p.depth += 1
        c0 = p.states()
        t0 = time.perf_counter()
        try:
            return bool(self._inner.checkMotion(s1, s2))
        finally:
            p.depth -= 1
            p.record(t0, time.perf_counter(), p.states() - c0, motion=True)


class _Probe:
    """Accumulates the checks of one query by phase."""

    def __init__(self, milestones: Callable[[], int], states: Callable[[], int], n0: int) -> None:
        self._milestones = milestones
        self.states = states
        self._n0 = n0
        self.depth = 0
        self.first: float | None = None
        self.connect_end: float | None = None
        self.connect_checks = self.connect_states = 0
        self.growth_s = 0.0
        self.growth_checks = self.growth_states = 0

    def record(self, t0: float, t1: float, states: int, *, motion: bool) -> None:
        """One check from ``t0`` to ``t1`` that checked ``states`` states."""
        if self.first is None:
            self.first = t0
        added = int(self._milestones()) - self._n0
        connecting = added <= (_QUERY_MILESTONES if motion else _QUERY_MILESTONES - 1)
        if connecting and self.growth_checks == 0:
            self.connect_end = t1
            self.connect_checks += 1
            self.connect_states += states
        else:
            self.growth_s += t1 - t0
            self.growth_checks += 1
            self.growth_states += states


def ompl_prm_split_leg(shared: SharedRoadmap, ctx: PlanningContext, start: np.ndarray, goal: np.ndarray,
                       time_limit: float) -> PrmSplit:
    """One OMPL PRM query on the shared ``og.PRM`` (the sequence of
    :func:`~ahmp_ompl.bench.planners.ompl_prm_leg`), instrumented; the wrappers are removed
    afterwards."""
    ss = shared.simple_setup(ctx)
    prm, si = shared.prm, ctx.si
    n0 = int(prm.milestoneCount())
    checker = ctx.checker
    probe = _Probe(prm.milestoneCount, lambda: int(checker.checks), n0)
    validity = si.getStateValidityChecker()  # the context's own checker, restored below

    def timed_valid(state: ob.State) -> bool:
        if probe.depth:
            return bool(validity.isValid(state))
        c0 = probe.states()
        t0 = time.perf_counter()
        ok = bool(validity.isValid(state))
        probe.record(t0, time.perf_counter(), probe.states() - c0, motion=False)
        return ok

    inner = si.getMotionValidator()
    mv = _TimedMotionValidator(si, inner, probe)
    s_state, g_state = ctx.state(start), ctx.state(goal)
    si.setStateValidityChecker(timed_valid)
    si.setMotionValidator(mv)
    try:
        t0 = time.perf_counter()
        ss.getProblemDefinition().clearSolutionPaths()
        prm.clearQuery()
        ss.setStartAndGoalStates(s_state, g_state)
        ss.solve(ob.timedPlannerTerminationCondition(time_limit))
        t1 = time.perf_counter()
    finally:
        si.setStateValidityChecker(validity)
        si.setMotionValidator(inner)
    first = probe.first if probe.first is not None else t1
    connect_end = probe.connect_end if probe.connect_end is not None else first
    return PrmSplit(
        total_s=t1 - t0, setup_s=first - t0, connect_s=connect_end - first, search_s=t1 - connect_end,
        connect_checks=probe.connect_checks, connect_states=probe.connect_states, growth_s=probe.growth_s,
        growth_checks=probe.growth_checks, growth_states=probe.growth_states,
        growth_milestones=int(prm.milestoneCount()) - n0 - _QUERY_MILESTONES,
        solved=bool(ss.haveExactSolutionPath()),
    )


def summarize_splits(splits: Sequence[PrmSplit]) -> dict[str, float]:
    """Means over the legs (seconds, counts) and each phase's share of the mean total."""
    if not splits:
        return {}
    keys = ("total_s", "setup_s", "connect_s", "search_s", "growth_s", "connect_checks", "connect_states",
            "growth_checks", "growth_states", "growth_milestones")
    out = {k: float(np.mean([getattr(s, k) for s in splits])) for k in keys}
    for k in ("setup_s", "connect_s", "search_s", "growth_s"):
        out[k.replace("_s", "_share")] = out[k] / out["total_s"] if out["total_s"] > 0 else 0.0
    out["legs"] = float(len(splits))
    out["solved"] = float(sum(s.solved for s in splits))
    return out
