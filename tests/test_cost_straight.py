"""Where a straight motion is optimal under AHMP's cost models (the planner then answers it directly)."""

from __future__ import annotations

from typing import Any

import numpy as np

from ahmp_ompl.ahmp.cost import ClearanceOracle, CostModel, CostWeights
from ahmp_ompl.belief import BayesianNetwork, Observation
from ahmp_ompl.planner import AHMP, AHMPOptions
from ahmp_ompl.results import Source


def _cost(w_energy: float, w_time: float, w_uncertainty: float = 0.0, dim: int = 5) -> CostModel:
    rng = np.random.default_rng(dim)
    weights = CostWeights(1.0, w_energy, w_time, rng.uniform(0.1, 40.0, dim), rng.uniform(0.2, 2.0, dim))
    return CostModel(weights, w_uncertainty=w_uncertainty, objective=None, belief=BayesianNetwork(),
                     observation=Observation(current_speed=0.3), clearance=ClearanceOracle(None), world=0,
                     to_state=lambda q: q)


def test_composite_cost_without_uncertainty_never_beats_the_straight_motion() -> None:
    """Distance + weighted L1 energy + weighted L-inf time is a norm: over 500 random paths none is
    cheaper than the straight motion between its ends, so the planner may answer it directly; with
    the uncertainty term (it depends on where a motion runs) the straight motion is not assumed optimal."""
    cost = _cost(w_energy=0.1, w_time=1.0)
    assert cost.kind == "composite" and cost.straight_is_optimal
    assert _cost(0.0, 0.0).straight_is_optimal  # plain length
    assert not _cost(0.1, 1.0, w_uncertainty=3.0).straight_is_optimal
    rng = np.random.default_rng(0)
    for _ in range(500):
        path = rng.uniform(-2.0, 2.0, size=(int(rng.integers(3, 8)), 5))
        straight = cost.path(path[[0, -1]])
        assert straight <= cost.path(path) + 1e-12


def test_whole_body_default_cost_answers_a_valid_straight_motion_directly(uvms_context: Any, tank_goals: Any) -> None:
    """With a vehicle-energy weight (the whole-body default) and no uncertainty weight, a query whose
    straight motion is valid is answered by that motion, without a search (it searched before)."""
    ctx = uvms_context
    planner = AHMP(ctx.si, AHMPOptions(max_samples=400, seed=0, w_energy=0.1, w_time=1.0, use_hms=False), context=ctx)
    home = np.asarray(tank_goals["home"])
    goal = next(np.asarray(g) for g in tank_goals["goals"] if ctx.path_is_valid(np.vstack([home, g])))
    res = planner.query(home, goal)
    assert res.solved and res.source == Source.DIRECT and res.expansions == 0
    assert res.path is not None and len(res.path) == 2 and ctx.path_is_valid(res.path)
