"""Inverse kinematics for end-effector position goals G = (x, y, z) (the AHMP paper's goal form).

Damped least squares on the position error of a link origin:

    dq = J^T (J J^T + mu^2 I)^-1 (x* - x(q)),   q <- clip(q + step * dq)

from several seeds (the reference configuration first, then uniform random ones), keeping the
solutions that converge within tolerance, respect the joint limits and are collision-free. They are
returned nearest to the reference first; if none is found the error says how many seeds were
tried and the smallest error reached (a failed search does not prove the position unreachable).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from .collision import CollisionChecker
from .errors import OptionsError, UnreachableGoalError

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class IKOptions:
    """Options of :func:`solve_position_ik`.

    Attributes:
        tolerance: position error (m) accepted as converged; 1 mm by default.
        damping: DLS damping mu (m); keeps steps bounded near singularities.
        max_iterations: iterations per seed.
        max_step: largest joint step (rad or m) per iteration.
        seeds: number of seeds tried (the reference counts as one).
        max_solutions: stop once this many distinct solutions are found.
    """

    tolerance: float = 1e-3
    damping: float = 1e-2
    max_iterations: int = 200
    max_step: float = 0.2
    seeds: int = 32
    max_solutions: int = 4

    def __post_init__(self) -> None:
        for name in ("tolerance", "damping", "max_step"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise OptionsError(f"IKOptions.{name} must be a positive number, got {v}")
        for name in ("max_iterations", "seeds", "max_solutions"):
            if getattr(self, name) < 1:
                raise OptionsError(f"IKOptions.{name} must be >= 1, got {getattr(self, name)}")


def solve_position_ik(
    checker: CollisionChecker,
    link: str,
    target: np.ndarray,
    *,
    reference: np.ndarray | None = None,
    options: IKOptions | None = None,
    rng: np.random.Generator | int | None = 0,
) -> list[np.ndarray]:
    """Collision-free, within-limits configurations placing ``link``'s origin at ``target``.

    Args:
        checker: collision checker of the robot and scene (its robot gives kinematics).
        link: the end-effector link (see :attr:`RobotModel.link_names`).
        target: (3,) position in the robot root frame (m).
        reference: first seed and the configuration solutions are sorted by distance to.
        options: solver options.
        rng: seed or generator for the random seeds.

    Raises:
        UnreachableGoalError: no seed converged to a valid configuration; the message gives the
            smallest position error reached.
    """
    opts = options or IKOptions()
    robot = checker.robot
    robot.frame_id(link)  # raises UnknownNameError listing the links
    x_star = np.asarray(target, dtype=float).reshape(-1)
    if x_star.size != 3 or not np.all(np.isfinite(x_star)):
        raise UnreachableGoalError(f"target position must be three finite numbers, got {target}")
    gen = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    ref = robot.home() if reference is None else np.asarray(reference, dtype=float)
    lo, hi = robot.lower, robot.upper
    seeds = [np.clip(ref, lo, hi)] + [gen.uniform(lo, hi) for _ in range(opts.seeds - 1)]
    solutions: list[np.ndarray] = []
    best_err = math.inf
    mu2 = opts.damping**2
    for q in seeds:
        q = q.copy()
        err_norm = math.inf
        for _ in range(opts.max_iterations):
            err = x_star - robot.link_position(q, link)
            err_norm = float(np.linalg.norm(err))
            if err_norm < opts.tolerance:
                break
            jac = robot.position_jacobian(q, link)
            dq = jac.T @ np.linalg.solve(jac @ jac.T + mu2 * np.eye(3), err)
            n = float(np.linalg.norm(dq))
            if n > opts.max_step:
                dq *= opts.max_step / n
            q = robot.wrap(np.clip(q + dq, lo, hi))
        best_err = min(best_err, err_norm)
        if err_norm >= opts.tolerance or checker.in_collision(q):
            continue
        if any(np.linalg.norm(q - s) < 1e-2 for s in solutions):
            continue
        solutions.append(q)
        if len(solutions) >= opts.max_solutions:
            break
    if not solutions:
        where = f"position ({x_star[0]:.3f}, {x_star[1]:.3f}, {x_star[2]:.3f}) of link {link!r}"
        if best_err < opts.tolerance:
            raise UnreachableGoalError(
                f"{where}: no collision-free solution found in {len(seeds)} tries: the arm reaches it within "
                "the limits, but every solution found from these seeds is in collision"
            )
        raise UnreachableGoalError(
            f"{where}: no solution within the limits found in {len(seeds)} tries "
            f"(smallest position error reached {best_err:.3f} m): the target is likely unreachable"
        )
    solutions.sort(key=lambda s: float(np.linalg.norm(s - ref)))
    logger.debug("IK for %s at %s: %d solutions", link, x_star, len(solutions))
    return solutions
