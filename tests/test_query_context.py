"""The per-query context (ahmp/query.py): one world version for the cost model and the phases."""

from __future__ import annotations

import numpy as np
import pytest

from ahmp_ompl.ahmp.cost import ClearanceOracle, CostModel, CostWeights
from ahmp_ompl.ahmp.query import QueryContext
from ahmp_ompl.belief import BayesianNetwork, Observation
from ahmp_ompl.errors import OptionsError


def _cost(world: int, w_uncertainty: float = 0.0) -> CostModel:
    weights = CostWeights(1.0, 0.0, 0.0, np.ones(2), np.ones(2))
    return CostModel(weights, w_uncertainty=w_uncertainty, objective=None, belief=BayesianNetwork(),
                     observation=Observation(current_speed=0.3), clearance=ClearanceOracle(None), world=world,
                     to_state=lambda q: q)


def test_context_refuses_a_cost_model_of_another_world() -> None:
    """A context whose cost model measures in another world is refused, naming both worlds."""
    with pytest.raises(OptionsError, match=r"world 3.*world 4"):
        QueryContext(world=4, cost=_cost(3), stop=lambda: False)


def test_context_carries_the_cost_models_evidence_and_oracle() -> None:
    """The context's evidence and clearance oracle are its cost model's; with_cost swaps only the cost."""
    cost = _cost(2)
    qc = QueryContext(world=2, cost=cost, stop=lambda: True, growth_cap=7)
    assert qc.observation is cost.observation and qc.clearance is cost.clearance
    cautious = qc.with_cost(_cost(2, w_uncertainty=1.0))
    assert cautious.cost.kind == "composite" and qc.cost is cost
    assert (cautious.world, cautious.growth_cap, cautious.stop()) == (2, 7, True)
