"""Compatibility path of the AHMP planner: the implementation lives in :mod:`ahmp_ompl.ahmp`."""

from __future__ import annotations

from .ahmp import AHMP, AHMPOptions, PlannerContext, QueryResult, make_ahmp

__all__ = ["AHMP", "AHMPOptions", "PlannerContext", "QueryResult", "make_ahmp"]
