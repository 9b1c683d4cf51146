"""Run a planned joint-space path in the disturbance simulator: Ruckig time parameterization,
uniform sampling at a control rate, simulated executions of the displaced robot; and the path's
minimum clearance.

These are the measurements the disturbance protocols (:mod:`ahmp_ompl.bench.protocols`,
:mod:`ahmp_ompl.bench.bn`) take of every path; they live here, public, so that every caller uses
the same ones.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..belief import Observation
from ..errors import OptionsError
from ..space import PlanningContext
from ..trajectory import TrajectoryOptions, time_parameterize
from .disturbance import DisturbanceSimulator, ExecutionOutcome, RobotUnderTest

__all__ = ["GOAL_TOLERANCE_M", "ExecutionOptions", "execute_path", "path_min_clearance", "robot_under_test", "sample_path"]

#: The trajectory of an executed path: stops at every waypoint (the simulator's collision test is
#: its own, not the planning checker a blend needs) with the limits the measured results used.
EXECUTION_TRAJECTORY = TrajectoryOptions(mode="exact", max_acceleration=1.0, max_jerk=5.0)

#: Goal tolerance (m) on the tool position: an inspection or cleaning pose is reached when the
#: tool ends within 0.25 m of the planned point, where the Alpha 5 (about 0.4 m of reach) can
#: still close the rest with a local visual-servo correction; farther off the motion missed.
GOAL_TOLERANCE_M = 0.25


@dataclass(frozen=True)
class ExecutionOptions:
    """How a path is executed in the simulator.

    Attributes:
        goal_tolerance: distance (m, > 0) of the tool from its planned goal position allowed at
            the end (:data:`GOAL_TOLERANCE_M`).
        control_rate_hz: sampling rate of the executed Ruckig trajectory, Hz (> 0); 50 Hz is a
            typical ArduSub / Alpha 5 command rate.
        tool_link: the link whose final position is checked (``None``: the robot's default
            end-effector link).
        trajectory: Ruckig time-parameterization options.
    """

    goal_tolerance: float = GOAL_TOLERANCE_M
    control_rate_hz: float = 50.0
    tool_link: str | None = None
    trajectory: TrajectoryOptions = field(default_factory=lambda: EXECUTION_TRAJECTORY)

    def __post_init__(self) -> None:
        for name in ("goal_tolerance", "control_rate_hz"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not (math.isfinite(v) and v > 0):
                raise OptionsError(f"{name} must be a finite positive number, got {v!r}")


def robot_under_test(ctx: PlanningContext, tool_link: str | None = None) -> RobotUnderTest:
    """The simulator's view of ``ctx``: exact-geometry collision checks of the robot with a
    displaced root (:meth:`~ahmp_ompl.collision.CollisionChecker.in_collision_displaced`), the tool
    position, and the arm joints (every planning joint except the prismatic vehicle DOFs)."""
    robot, checker = ctx.robot, ctx.exact_checker
    link = tool_link if tool_link is not None else robot.default_ee_link()
    robot.frame_id(link)  # an unknown link raises here, listing the links
    vehicle = set(ctx.vehicle_joints)
    mask = np.array([robot.joints[n].type != "prismatic" and n not in vehicle for n in robot.joint_names], dtype=bool)
    return RobotUnderTest(
        collides=checker.in_collision_displaced,
        tool_position=lambda q: robot.link_position(q, link),
        arm_mask=mask,
    )


def sample_path(ctx: PlanningContext, path: np.ndarray, options: ExecutionOptions) -> tuple[np.ndarray, np.ndarray]:
    """Ruckig trajectory of ``path`` (N, d) sampled at ``options.control_rate_hz``: times (T,), positions (T, d)."""
    robot = ctx.robot
    traj = time_parameterize(path, robot.joint_names, robot.velocity_limits, options.trajectory,
                             position_limits=(robot.lower, robot.upper))
    times, pos, _, _ = traj.sample_uniform(options.control_rate_hz)
    return np.asarray(times, dtype=float), np.asarray(pos, dtype=float)


def execute_path(
    ctx: PlanningContext,
    sim: DisturbanceSimulator,
    path: np.ndarray,
    observation: Observation,
    n: int,
    options: ExecutionOptions,
    *,
    streams: Sequence[np.random.Generator] | None = None,
) -> list[ExecutionOutcome]:
    """Time-parameterize ``path`` (N, d), sample it and execute it ``n`` times in ``sim`` under
    ``observation``; the outcome of each execution.

    Execution k draws from ``streams[k]`` when given (``len(streams) == n``; equally seeded
    streams for every planner's path on a leg are common random numbers), else from ``sim``'s
    generator."""
    if streams is not None and len(streams) != n:
        raise OptionsError(f"streams has {len(streams)} generators for {n} executions")
    times, pos = sample_path(ctx, path, options)
    rut = robot_under_test(ctx, options.tool_link)
    return [sim.execute(times, pos, observation, rut, options.goal_tolerance,
                        rng=None if streams is None else streams[k]) for k in range(n)]


def path_min_clearance(ctx: PlanningContext, path: np.ndarray, step: float,
                       links: Sequence[str] | None = None) -> float:
    """Smallest clearance (m) of the robot (or its ``links``) along ``path`` (N, d), sampled every
    ``step`` (> 0) in joint space (each segment's endpoints included)."""
    if not (math.isfinite(step) and step > 0):
        raise OptionsError(f"step must be a finite positive joint-space distance, got {step!r}")
    best = math.inf
    checker = ctx.exact_checker
    for a, b in zip(path[:-1], path[1:], strict=True):
        k = max(1, int(math.ceil(np.linalg.norm(b - a) / step)))
        for t in np.linspace(0.0, 1.0, k + 1):
            best = min(best, float(checker.clearance(a + t * (b - a), links)))
    return best
