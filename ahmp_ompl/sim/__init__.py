"""Simulated execution: the disturbance simulator and the helpers that run a planned path in it."""

from __future__ import annotations

from .disturbance import DisturbanceOptions, DisturbanceSimulator, ExecutionOutcome
from .execution import ExecutionOptions, execute_path, path_min_clearance

__all__ = [
    "DisturbanceOptions",
    "DisturbanceSimulator",
    "ExecutionOptions",
    "ExecutionOutcome",
    "execute_path",
    "path_min_clearance",
]
