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
from .robot import RobotModel

logger = logging.getLogger(__name__)


#: A seed is abandoned when its combined error (position + orientation_scale x angle) has not
#: fallen by :data:`STALL_RATIO` over the last :data:`STALL_WINDOW` iterations: it is stuck at a
#: joint limit or in a local minimum, and a fresh seed is cheaper than waiting out max_iterations.
STALL_WINDOW = 20
STALL_RATIO = 0.9
#: Iterations at most spent after convergence letting the null-space pull bring the vehicle back
#: towards the reference (each moves it by nullspace_gain of the rest: 30 leave 0.9^30 = 4 %).
SETTLE_ITERATIONS = 30
#: Pull (m or rad per iteration) below which the settling stops early.
SETTLE_TOLERANCE = 1e-4
#: Pool configurations examined (nearest first) per pool seed wanted: the invalid ones among them
#: are skipped, so the seeds near the target are collision-free themselves.
POOL_CHECK_FACTOR = 4


@dataclass(frozen=True)
class WholeBodyIKOptions:
    """Options of :func:`solve_wholebody_ik`.

    Attributes:
        position_tolerance: position error (m) accepted; 1 mm by default.
        orientation_tolerance: rotation error (rad, angle of the residual rotation) accepted for
            pose goals; 0.01 rad by default.
        damping: DLS damping mu.
        max_iterations: iterations per seed (a stalled seed stops earlier, see :data:`STALL_WINDOW`).
        max_step: largest joint step (rad or m, Euclidean) per iteration.
        nullspace_gain: k of the pull of the vehicle joints towards the reference, per iteration.
        seeds: seeds from the reference and uniform random configurations (the reference counts
            as one).
        pool_samples: random configurations drawn (forward kinematics only) to find seeds whose
            end effector is already near the target: the sampling fallback of a global IK.
        pool_seeds: seeds taken nearest to the target from those samples and from the caller's
            ``seed_pool`` (roadmap milestones).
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
    pool_samples: int = 2000
    pool_seeds: int = 24
    max_solutions: int = 3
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
        for name in ("pool_samples", "pool_seeds"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise OptionsError(f"WholeBodyIKOptions.{name} must be an int >= 0, got {v!r}")


def _error(current: np.ndarray, target: np.ndarray, with_rotation: bool) -> tuple[np.ndarray, float, float]:
    """Task error (root-frame position, and rotation vector), position and angle errors."""
    dp = target[:3, 3] - current[:3, 3]
    if not with_rotation:
        return dp, float(np.linalg.norm(dp)), 0.0
    dr = pin.log3(target[:3, :3] @ current[:3, :3].T)
    return np.concatenate([dp, dr]), float(np.linalg.norm(dp)), float(np.linalg.norm(dr))


def _task_distances(robot: RobotModel, link: str, configs: np.ndarray, target: np.ndarray, with_rotation: bool,
                    orientation_scale: float) -> np.ndarray:
    """Position distance (+ orientation_scale x rotation angle for poses) of ``link`` at each
    configuration from the target (forward kinematics only)."""
    out = np.empty(len(configs))
    for k, q in enumerate(configs):
        pose = robot.link_pose(q, link)
        d = float(np.linalg.norm(target[:3, 3] - pose[:3, 3]))
        if with_rotation:
            cos = (float(np.trace(target[:3, :3] @ pose[:3, :3].T)) - 1.0) / 2.0
            d += orientation_scale * math.acos(min(1.0, max(-1.0, cos)))
        out[k] = d
    return out


def _seed_plan(robot: RobotModel, link: str, tgt: np.ndarray, with_rotation: bool, ref: np.ndarray, veh: np.ndarray,
               opts: WholeBodyIKOptions, gen: np.random.Generator, seed_pool: np.ndarray | None,
               checker: CollisionChecker) -> list[tuple[np.ndarray, bool, np.ndarray]]:
    """The seeds in the order they are tried, each with whether the vehicle is locked and the
    configuration the vehicle is pulled towards: the arm alone from the reference and random arm
    configurations (no vehicle motion where that suffices), the reference with the vehicle free,
    the valid configurations nearest to the target among ``seed_pool`` and ``pool_samples``
    random ones (pulled towards themselves: a solution near a valid seed is likely valid), then
    random arm / whole configurations (pulled towards the reference)."""
    lo, hi = robot.lower, robot.upper
    arm_only = int(veh.any()) * (opts.seeds // 4)
    plan: list[tuple[np.ndarray, bool, np.ndarray]] = [(ref.copy(), True, ref)] if arm_only else []
    plan += [(np.where(veh, ref, gen.uniform(lo, hi)), True, ref) for _ in range(max(0, arm_only - 1))]
    plan.append((ref.copy(), False, ref))
    if opts.pool_seeds:
        pools = [gen.uniform(lo, hi, size=(opts.pool_samples, robot.dof))]
        if seed_pool is not None and len(seed_pool):
            pools.insert(0, np.asarray(seed_pool, dtype=float).reshape(-1, robot.dof))
        pool = np.vstack(pools)
        dist = _task_distances(robot, link, pool, tgt, with_rotation, opts.orientation_scale)
        taken = 0
        for k in np.argsort(dist, kind="stable")[: POOL_CHECK_FACTOR * opts.pool_seeds]:
            if taken >= opts.pool_seeds:
                break
            if checker.is_valid(pool[k]):
                plan.append((pool[k].copy(), False, pool[k].copy()))
                taken += 1
    n_random = len(plan) + max(0, opts.seeds - arm_only - 1)
    while len(plan) < n_random:
        k = len(plan)
        plan.append((np.where(veh, ref, gen.uniform(lo, hi)) if k % 2 else gen.uniform(lo, hi), False, ref))
    return plan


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
    seed_pool: np.ndarray | None = None,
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
        seed_pool: (N, dof) configurations to seed from when their end effector is near the
            target (a roadmap's milestones), ranked with ``options.pool_samples`` random ones.

    Raises:
        UnreachableGoalError: no seed converged to a valid configuration (the message says how
            many seeds were tried, the smallest errors reached, and whether only collisions were
            in the way; it does not prove the target unreachable).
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
    veh = np.array([n in vehicle_joints for n in robot.joint_names], dtype=bool)
    gen = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    lo, hi = robot.lower, robot.upper
    ref = np.clip(robot.home() if reference is None else np.asarray(reference, dtype=float), lo, hi)
    plan = _seed_plan(robot, link, tgt, with_rotation, ref, veh, opts, gen, seed_pool, checker)
    solver = _Descent(robot, link, tgt, with_rotation, ref, veh, 1.0 / w, opts)
    solutions: list[np.ndarray] = []
    best_pos = best_rot = math.inf
    colliding = tried = 0
    locked_phase = True
    for q0, locked, anchor in plan:
        if locked_phase and not locked:
            locked_phase = False
            if solutions:  # the arm alone reaches it: no vehicle motion is cheaper than any
                break
        tried += 1
        candidates, pos_err, rot_err = solver.run(q0, locked, anchor)
        best_pos, best_rot = min(best_pos, pos_err), min(best_rot, rot_err if with_rotation else 0.0)
        if not candidates:
            continue
        found = next((c for c in candidates if not checker.in_collision(c)), None)
        if found is None:
            colliding += 1
            continue
        if any(np.linalg.norm(found - s) < 1e-2 for s in solutions):
            continue
        solutions.append(found)
        if len(solutions) >= opts.max_solutions:
            break
    if not solutions:
        what = "pose" if with_rotation else "position"
        p = tgt[:3, 3]
        where = f"{what} ({p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}) of link {link!r}"
        if colliding:
            raise UnreachableGoalError(
                f"{where}: no collision-free solution found in {tried} tries ({colliding} reached it within the "
                "limits but in collision); try another goal or a scene with more room"
            )
        rot = f", rotation error {best_rot:.3f} rad" if with_rotation else ""
        raise UnreachableGoalError(
            f"{where}: no solution within the limits found in {tried} tries (smallest position error reached "
            f"{best_pos:.3f} m{rot}): the target is likely unreachable"
        )
    solutions.sort(key=lambda s: float(w @ np.abs(s - ref)))
    logger.debug("whole-body IK for %s: %d solutions from %d tries", link, len(solutions), tried)
    return solutions


class _Descent:
    """Weighted damped least squares from one seed (see the module docstring), with stall
    detection and a bounded null-space settling after convergence."""

    def __init__(self, robot: RobotModel, link: str, target: np.ndarray, with_rotation: bool, ref: np.ndarray,
                 veh: np.ndarray, w_inv: np.ndarray, opts: WholeBodyIKOptions) -> None:
        self.robot, self.link, self.target, self.rot = robot, link, target, with_rotation
        self.ref, self.veh, self.w_inv, self.opts = ref, veh, w_inv, opts
        n = 6 if with_rotation else 3
        self.task_scale = np.ones(n)
        if with_rotation:
            self.task_scale[3:] = opts.orientation_scale
        self.damp = opts.damping**2 * np.eye(n)

    def _score(self, pos_err: float, rot_err: float) -> float:
        return pos_err + self.opts.orientation_scale * rot_err

    def run(self, q0: np.ndarray, locked: bool, anchor: np.ndarray) -> tuple[list[np.ndarray], float, float]:
        """Converged configurations from ``q0`` (the settled one first, then the first one that
        converged; the vehicle pulled towards ``anchor``), and the last position and rotation
        errors."""
        robot, opts, veh = self.robot, self.opts, self.veh
        inv = np.where(veh, 0.0, self.w_inv) if locked else self.w_inv
        lo, hi = robot.lower, robot.upper
        q = q0.copy()
        history: list[float] = []
        first: np.ndarray | None = None
        settle = 0
        pos_err = rot_err = math.inf
        for _ in range(opts.max_iterations):
            pose, jac6 = robot.frame_pose_and_jacobian(q, self.link)
            e, pos_err, rot_err = _error(pose, self.target, self.rot)
            converged = pos_err < opts.position_tolerance and rot_err < opts.orientation_tolerance
            pull = np.where(veh, opts.nullspace_gain * (anchor - q), 0.0) if not locked else None
            if converged:
                if first is None:
                    first = q.copy()
                settle += 1
                if pull is None or settle > SETTLE_ITERATIONS or float(np.abs(pull).max(initial=0.0)) < SETTLE_TOLERANCE:
                    return [q, first], pos_err, rot_err
            else:
                history.append(self._score(pos_err, rot_err))
                if len(history) > STALL_WINDOW and history[-1] > STALL_RATIO * history[-1 - STALL_WINDOW]:
                    break
            jac = jac6[: e.size] * self.task_scale[:, None]
            jw = jac * inv  # J W^-1
            gain = jw.T @ np.linalg.solve(jw @ jac.T + self.damp, np.eye(e.size))
            dq = gain @ (e * self.task_scale)
            if pull is not None:
                dq += pull - gain @ (jac @ pull)
            n = float(np.linalg.norm(dq))
            if n > opts.max_step:
                dq *= opts.max_step / n
            q = robot.wrap(np.clip(q + dq, lo, hi))
        if first is not None:  # settled past max_iterations: the last one may have drifted off
            pose = robot.link_pose(q, self.link)
            _, pos_err, rot_err = _error(pose, self.target, self.rot)
            ok = pos_err < opts.position_tolerance and rot_err < opts.orientation_tolerance
            return ([q] if ok else []) + [first], pos_err, rot_err
        return [], pos_err, rot_err


__all__ = ["WholeBodyIKOptions", "pose_from_xyz_quat", "solve_wholebody_ik"]
