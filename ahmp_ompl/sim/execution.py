"""Run a planned joint-space path in the disturbance simulator: Ruckig time parameterization,
uniform sampling at a control rate, simulated executions; and the path's minimum clearance.

These are the two measurements the disturbance protocol (:mod:`ahmp_ompl.bench.protocols`) takes
of every path; they live here, public, so that every caller uses the same ones.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..belief import Observation
from ..errors import OptionsError
from ..space import PlanningContext
from ..trajectory import TrajectoryOptions, time_parameterize
from .disturbance import DisturbanceSimulator

__all__ = ["ExecutionOptions", "execute_path", "path_min_clearance"]


@dataclass(frozen=True)
class ExecutionOptions:
    """How a path is executed in the simulator.

    Attributes:
        goal_tolerance: final tracking error (norm, joint space) allowed at the goal (> 0).
        control_rate_hz: sampling rate of the executed Ruckig trajectory, Hz (> 0).
        trajectory: Ruckig time-parameterization options.
    """

    goal_tolerance: float = 0.05
    control_rate_hz: float = 100.0
    trajectory: TrajectoryOptions = field(default_factory=TrajectoryOptions)

    def __post_init__(self) -> None:
        for name in ("goal_tolerance", "control_rate_hz"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not (math.isfinite(v) and v > 0):
                raise OptionsError(f"{name} must be a finite positive number, got {v!r}")


def execute_path(
    ctx: PlanningContext,
    sim: DisturbanceSimulator,
    path: np.ndarray,
    observation: Observation,
    n: int,
    options: ExecutionOptions,
) -> list[bool]:
    """Time-parameterize ``path`` (N, d) with Ruckig, sample it at ``options.control_rate_hz`` and
    execute it ``n`` times in ``sim`` under ``observation``; the success of each execution.

    Every execution draws from ``sim``'s generator, so ``n`` executions on a fresh simulator seeded
    alike see the same noise whichever planner's path they run (common random numbers)."""
    robot = ctx.robot
    traj = time_parameterize(path, robot.joint_names, robot.velocity_limits, options.trajectory,
                             position_limits=(robot.lower, robot.upper))
    times, pos, _, _ = traj.sample_uniform(options.control_rate_hz)
    checker = ctx.checker

    def valid(q: np.ndarray) -> bool:
        return not checker.in_collision(q)

    return [sim.execute(times, pos, observation, valid, options.goal_tolerance).success for _ in range(n)]


def path_min_clearance(ctx: PlanningContext, path: np.ndarray, step: float) -> float:
    """Smallest clearance (m) along ``path`` (N, d), sampled every ``step`` (> 0) in joint space
    (each segment's endpoints included)."""
    if not (math.isfinite(step) and step > 0):
        raise OptionsError(f"step must be a finite positive joint-space distance, got {step!r}")
    best = math.inf
    for a, b in zip(path[:-1], path[1:], strict=True):
        k = max(1, int(math.ceil(np.linalg.norm(b - a) / step)))
        for t in np.linspace(0.0, 1.0, k + 1):
            best = min(best, float(ctx.checker.clearance(a + t * (b - a))))
    return best
