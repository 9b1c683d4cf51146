"""Whole-body inverse kinematics: end-effector position or pose goals on a redundant robot (a vehicle
carrying an arm, or any arm), preferring the cheap joints.

Weighted damped least squares with a null-space pull towards the reference (the start: the vehicle's
hover point). With ``W = diag(w)`` the per-joint energy weights (:mod:`ahmp_ompl.dofcost`; vehicle
DOFs cost tens of times an arm joint) and ``e`` the task error (position, or position and rotation
vector, in the root frame):

    J# = W^-1 J^T (J W^-1 J^T + mu^2 I)^-1
    dq = J# e + (I - J# J) k (q_ref - q) [vehicle joints only]

so each step moves the arm first and the vehicle only as far as the arm cannot make up, and the
redundancy left over brings the vehicle back towards its hover point. Seeds: first with the vehicle
locked at the reference (the arm alone: no vehicle motion at all where it suffices), then free, from
the reference, random arm configurations with the vehicle at the reference, and random whole
configurations.
Every converged solution within the limits and collision-free is kept; they are returned cheapest
first by the weighted travel ``sum_j w_j |q_j - q_ref_j|`` from the reference. On a robot without
vehicle joints this is plain weighted-DLS pose IK.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .collision import CollisionChecker
from .dofcost import dof_costs
from .errors import OptionsError, UnreachableGoalError
from .octomap import pose_from_xyz_quat

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class WholeBodyIKOptions:
    """Options of :func:`solve_wholebody_ik`.

    Attributes:
        position_tolerance: position error (m) accepted; 1 mm by default.
        orientation_tolerance: rotation error (rad, angle of the residual rotation) accepted for
            pose goals; 0.01 rad by default.
        damping: DLS damping mu.
        max_iterations: iterations per seed.
        max_step: largest joint step (rad or m, Euclidean) per iteration.
        nullspace_gain: k of the pull of the vehicle joints towards the reference, per iteration.
        seeds: seeds tried (the reference counts as one).
        max_solutions: stop once this many distinct solutions are found (the cheapest is first).
        orientation_scale: metres per radian when position and rotation errors are combined in one
            least-squares step (0.3: a 0.1 rad error weighs as 3 cm).
    """

    position_tolerance: float = 1e-3
    orientation_tolerance: float = 1e-2
    damping: float = 1e-2
    max_iterations: int = 400
    max_step: float = 0.2
    nullspace_gain: float = 0.1
    seeds: int = 48
    max_solutions: int = 6
    orientation_scale: float = 0.3

    def __post_init__(self) -> None:
        for name in ("position_tolerance", "orientation_tolerance", "damping", "max_step", "orientation_scale"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise OptionsError(f"WholeBodyIKOptions.{name} must be a positive number, got {v!r}")
        if not (math.isfinite(self.nullspace_gain) and 0 <= self.nullspace_gain <= 1):
            raise OptionsError(f"WholeBodyIKOptions.nullspace_gain must lie in [0, 1], got {self.nullspace_gain}")
        for name in ("max_iterations", "seeds", "max_solutions"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise OptionsError(f"WholeBodyIKOptions.{name} must be an int >= 1, got {v!r}")


def _error(current: np.ndarray, target: np.ndarray, with_rotation: bool) -> tuple[np.ndarray, float, float]:
    """Task error (root-frame position, and rotation vector), position and angle errors."""
    dp = target[:3, 3] - current[:3, 3]
    if not with_rotation:
        return dp, float(np.linalg.norm(dp)), 0.0
    dr = pin.log3(target[:3, :3] @ current[:3, :3].T)
    return np.concatenate([dp, dr]), float(np.linalg.norm(dp)), float(np.linalg.norm(dr))


def solve_wholebody_ik(
    checker: CollisionChecker,
    link: str,
    target: np.ndarray,
    *,
    reference: np.ndarray | None = None,
    vehicle_joints: Sequence[str] = (),
    weights: np.ndarray | None = None,
    options: WholeBodyIKOptions | None = None,
    rng: np.random.Generator | int | None = 0,
) -> list[np.ndarray]:
    """Collision-free, within-limits configurations placing ``link`` at ``target``, cheapest first.

    Args:
        checker: collision checker of the robot and scene (its robot gives kinematics).
        link: the end-effector link.
        target: (3,) position or (4, 4) pose in the robot root frame (m).
        reference: the configuration to stay near (the start; the vehicle's hover point).
        vehicle_joints: planning joints of the vehicle (kept near the reference).
        weights: per-joint cost of travel (default: the energy weights of
            :func:`ahmp_ompl.dofcost.dof_costs` for these vehicle joints).
        options: solver options.
        rng: seed or generator for the random seeds.

    Raises:
        UnreachableGoalError: no seed converged to a valid configuration (the message gives the
            smallest errors reached, and whether only collisions were in the way).
    """
    opts = options or WholeBodyIKOptions()
    robot = checker.robot
    robot.frame_id(link)  # UnknownNameError listing the links
    tgt = np.asarray(target, dtype=float)
    with_rotation = tgt.shape == (4, 4)
    if not with_rotation:
        xyz = tgt.reshape(-1)
        if xyz.size != 3 or not np.all(np.isfinite(xyz)):
            raise UnreachableGoalError(f"target must be a position (3 numbers) or a 4x4 pose, got {target}")
        tgt = np.eye(4)
        tgt[:3, 3] = xyz
    w = dof_costs(robot, vehicle_joints).energy_weights() if weights is None else np.asarray(weights, dtype=float)
    if w.shape != (robot.dof,) or not np.all(np.isfinite(w) & (w > 0)):
        raise OptionsError(f"weights must be {robot.dof} positive numbers, got {w}")
    w_inv = 1.0 / w
    veh = np.array([n in vehicle_joints for n in robot.joint_names], dtype=bool)
    gen = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    lo, hi = robot.lower, robot.upper
    ref = np.clip(robot.home() if reference is None else np.asarray(reference, dtype=float), lo, hi)
    task_scale = np.ones(6 if with_rotation else 3)
    if with_rotation:
        task_scale[3:] = opts.orientation_scale
    mu2 = opts.damping**2
    solutions: list[np.ndarray] = []
    best_pos = best_rot = math.inf
    colliding = 0
    # seeds: (first configuration, vehicle locked at the reference?)
    arm_only = int(veh.any()) * (opts.seeds // 4)
    plan: list[tuple[np.ndarray, bool]] = [(ref.copy(), True)] if arm_only else []
    plan += [(np.where(veh, ref, gen.uniform(lo, hi)), True) for _ in range(max(0, arm_only - 1))]
    plan.append((ref.copy(), False))
    while len(plan) < opts.seeds:
        k = len(plan)
        plan.append((np.where(veh, ref, gen.uniform(lo, hi)) if k % 2 else gen.uniform(lo, hi), False))
    for q, locked in plan:
        inv = np.where(veh, 0.0, w_inv) if locked else w_inv
        pos_err = rot_err = math.inf
        first: np.ndarray | None = None  # the first converged configuration, before the null-space pull settles
        for _ in range(opts.max_iterations):
            e, pos_err, rot_err = _error(robot.link_pose(q, link), tgt, with_rotation)
            converged = pos_err < opts.position_tolerance and rot_err < opts.orientation_tolerance
            if converged and first is None:
                first = q.copy()
            pull = np.where(veh, opts.nullspace_gain * (ref - q), 0.0) if not locked else np.zeros(robot.dof)
            if converged and float(np.abs(pull).max(initial=0.0)) < 1e-5:
                break
            jac = robot.frame_jacobian(q, link)[: e.size] * task_scale[:, None]
            jw = jac * inv  # J W^-1
            gain = jw.T @ np.linalg.inv(jw @ jac.T + mu2 * np.eye(e.size))
            dq = gain @ (e * task_scale) + pull - gain @ (jac @ pull)
            n = float(np.linalg.norm(dq))
            if n > opts.max_step:
                dq *= opts.max_step / n
            q = robot.wrap(np.clip(q + dq, lo, hi))
        else:
            e, pos_err, rot_err = _error(robot.link_pose(q, link), tgt, with_rotation)
        best_pos, best_rot = min(best_pos, pos_err), min(best_rot, rot_err if with_rotation else 0.0)
        converged = pos_err < opts.position_tolerance and rot_err < opts.orientation_tolerance
        candidates = ([q] if converged else []) + ([first] if first is not None else [])
        if not candidates:
            continue
        found = next((c for c in candidates if not checker.in_collision(c)), None)
        if found is None:
            colliding += 1
            continue
        q = found
        if any(np.linalg.norm(q - s) < 1e-2 for s in solutions):
            continue
        solutions.append(q)
        if len(solutions) >= opts.max_solutions:
            break
    if not solutions:
        what = "pose" if with_rotation else "position"
        p = tgt[:3, 3]
        where = f"{what} ({p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}) of link {link!r}"
        if colliding:
            raise UnreachableGoalError(
                f"{where} is unreachable: {colliding} solution(s) within limits were found from {opts.seeds} "
                "seeds, but every one is in collision"
            )
        rot = f", rotation error {best_rot:.3f} rad" if with_rotation else ""
        raise UnreachableGoalError(
            f"{where} is unreachable: no solution within limits from {opts.seeds} seeds (smallest position "
            f"error reached {best_pos:.3f} m{rot})"
        )
    solutions.sort(key=lambda s: float(w @ np.abs(s - ref)))
    logger.debug("whole-body IK for %s: %d solutions", link, len(solutions))
    return solutions


__all__ = ["WholeBodyIKOptions", "pose_from_xyz_quat", "solve_wholebody_ik"]
