"""Small OMPL problems shared by several test modules (import them; fixtures live in conftest.py):
the unit box space and setting a query's start and goal."""

from __future__ import annotations

from ompl import base as ob
from ompl import geometric as og


def unit_box(dim: int) -> ob.RealVectorStateSpace:
    """R^dim bounded to [0, 1] in every coordinate."""
    space = ob.RealVectorStateSpace(dim)
    bounds = ob.RealVectorBounds(dim)
    bounds.setLow(0.0)
    bounds.setHigh(1.0)
    space.setBounds(bounds)
    return space


def set_query(ss: og.SimpleSetup, start: tuple[float, ...], goal: tuple[float, ...]) -> None:
    """Set ``ss``'s start and goal states from coordinates."""
    space = ss.getStateSpace()
    s, g = space.allocState(), space.allocState()
    for i, v in enumerate(start):
        s[i] = v
    for i, v in enumerate(goal):
        g[i] = v
    ss.setStartAndGoalStates(s, g)
