"""OMPL's contract with a (near) zero budget on a fresh AHMP planner on the UVMS: ``ss.solve(0.0)``,
``solve(1e-6)`` and ``solve(1e-3)`` return TIMEOUT (nothing found in time), not an exact
solution after growing a whole batch; the roadmap grows at most one small first block. (How far
past its budget a solve returns is measured by scripts/bench_solve_budget.py, not asserted.)"""

from __future__ import annotations

import numpy as np
import pytest
from ompl import base as ob
from ompl import geometric as og

from ahmp_ompl.ahmp.planner import AHMP, AHMPOptions
from ahmp_ompl.bench.problem import load_uvms_problem
from ahmp_ompl.roadmap.batch import FIRST_BLOCK_MILESTONES

#: Seed of the query search (a start and goal whose straight motion is blocked).
QUERY_SEED = 3


def _blocked_query(ctx) -> tuple[np.ndarray, np.ndarray]:  # type: ignore[no-untyped-def]
    """Two valid configurations whose straight motion is not valid (no answer without a roadmap)."""
    rng = np.random.default_rng(QUERY_SEED)
    while True:
        a, b = (rng.uniform(ctx.robot.lower, ctx.robot.upper) for _ in range(2))
        if ctx.si.isValid(ctx.state(a)) and ctx.si.isValid(ctx.state(b)) and not ctx.si.checkMotion(
                ctx.state(a), ctx.state(b)):
            return a, b


@pytest.mark.parametrize("budget", [0.0, 1e-6, 1e-3])
def test_a_tiny_budget_on_a_fresh_planner_is_a_timeout(budget: float) -> None:
    """solve(budget) on a fresh planner: TIMEOUT, and at most the small first block was grown."""
    ctx = load_uvms_problem()
    start, goal = _blocked_query(ctx)
    planner = AHMP(ctx.si, AHMPOptions(seed=0), context=ctx)
    ss = og.SimpleSetup(ctx.si)
    ss.setPlanner(planner)
    ss.setStartAndGoalStates(ctx.state(start), ctx.state(goal))
    status = ss.solve(budget)
    assert status == ob.PlannerStatus.TIMEOUT
    grown = planner.roadmap.n_vertices if planner.roadmap is not None else 0
    assert grown <= FIRST_BLOCK_MILESTONES
    assert planner.options.max_samples > FIRST_BLOCK_MILESTONES  # a whole batch was asked for
