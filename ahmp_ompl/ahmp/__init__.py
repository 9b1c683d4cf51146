"""The AHMP planner: options, one query's cost model, the world its caches belong to, its store.

``planner`` (the ``ob.Planner`` subclass and its phases), ``options`` (:class:`AHMPOptions`),
``cost`` (:class:`CostModel`, one per query; the world version and tagged caches are
:mod:`ahmp_ompl.world`), ``persistence`` (the planner's side of the experience
store), ``result`` (:class:`QueryResult`), ``ompl_benchmark`` (AHMP's graph size in
``ompl.tools.Benchmark`` logs).
"""

from __future__ import annotations

from .ompl_benchmark import BenchmarkGraphRecorder
from .options import AHMPOptions
from .planner import AHMP, PlannerContext, make_ahmp
from .result import QueryResult

__all__ = ["AHMP", "AHMPOptions", "BenchmarkGraphRecorder", "PlannerContext", "QueryResult", "make_ahmp"]
