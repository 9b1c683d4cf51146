"""Simulated execution: the disturbance *model* (a floating base pushed around by the current,
plus arm tracking error; ``ahmp simulate --engine model``) and the helpers that run a planned path
in it. The physical simulator, a MuJoCo UVMS (``ahmp simulate --engine mujoco``), is
:mod:`ahmp_ompl.sim.mujoco_uvms`; it is not imported here (it needs the optional ``mujoco``)."""

from __future__ import annotations

from .disturbance import (
    BASE_AXES,
    DisturbanceOptions,
    DisturbanceSimulator,
    ExecutionOutcome,
    RobotUnderTest,
    base_transform,
)
from .execution import (
    GOAL_TOLERANCE_M,
    ExecutionOptions,
    execute_path,
    path_min_clearance,
    robot_under_test,
    sample_path,
)

__all__ = [
    "BASE_AXES",
    "GOAL_TOLERANCE_M",
    "DisturbanceOptions",
    "DisturbanceSimulator",
    "ExecutionOptions",
    "ExecutionOutcome",
    "RobotUnderTest",
    "base_transform",
    "execute_path",
    "path_min_clearance",
    "robot_under_test",
    "sample_path",
]
