"""Shortening returned paths, collision-checked: fewer detours, and a vehicle that does not wander.

A roadmap path (A* over milestones) or a sampling planner's path zigzags between its waypoints.
:func:`shorten_path` makes it shorter under a per-joint metric ``sum_j w_j |dq_j|`` whose weights
make a vehicle's motion cost more than an arm's (by default the energy weights of
:mod:`ahmp_ompl.dofcost`: a metre of vehicle travel weighs ~40 radians of arm motion on the
whole-body UVMS), in three moves, each kept only when every new segment is valid:

1. *direct*: the straight motion from the first waypoint to the last;
2. *shortcuts* (as OMPL's ``PathSimplifier::shortcutPath``): two random waypoints joined straight,
   the ones between dropped;
3. *vehicle shortcuts* (as OMPL's ``partialShortcutPath``, on the vehicle's joints together): between
   two random waypoints the vehicle's coordinates are replaced by a straight line, the arm's kept,
   when that lowers the weighted length.

Every new segment is checked with the planning context's checker (its safety margins) at the
certified motion step (:attr:`PlanningContext.motion_step`, the step with which the planner itself
checks motions), so the path stays valid over its whole continuous length; the endpoints never
change, and linear segments between within-limit waypoints stay within the limits. Deterministic for
a given seed.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from .dofcost import dof_costs
from .errors import OptionsError
from .space import PlanningContext

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class ShortenOptions:
    """Options of :func:`shorten_path`.

    Attributes:
        shortcuts: random full shortcuts tried (OMPL's simplifier tries a similar number per
            second of budget on paths of this size).
        vehicle_shortcuts: random vehicle-only shortcuts tried (only with vehicle joints).
        seed: seed of the random waypoint pairs.
    """

    shortcuts: int = 40
    vehicle_shortcuts: int = 40
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("shortcuts", "vehicle_shortcuts"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise OptionsError(f"ShortenOptions.{name} must be an int >= 0, got {v!r}")


def weighted_length(path: np.ndarray, weights: np.ndarray) -> float:
    """``sum over segments, joints of w_j |dq_j|`` of an (N, dof) path."""
    arr = np.asarray(path, dtype=float)
    if len(arr) < 2:
        return 0.0
    return float((np.abs(np.diff(arr, axis=0)) * weights).sum())


def vehicle_travel(path: np.ndarray, vehicle: np.ndarray) -> float:
    """Length (m) of the vehicle's translation along a path: the Euclidean length of its
    prismatic vehicle coordinates (``vehicle`` marks them)."""
    arr = np.asarray(path, dtype=float)[:, vehicle]
    return float(np.linalg.norm(np.diff(arr, axis=0), axis=1).sum()) if len(arr) > 1 else 0.0


class _Shortener:
    def __init__(self, ctx: PlanningContext, weights: np.ndarray) -> None:
        self.ctx = ctx
        self.weights = weights
        self.step = ctx.motion_step
        self.continuous = ctx.robot.continuous
        self.checks = 0

    def valid(self, a: np.ndarray, b: np.ndarray) -> bool:
        """The straight motion a -> b is valid (continuous joints: only when it is the short way
        round, where the checker's interpolation and OMPL's agree)."""
        if self.continuous.any() and np.any(np.abs((b - a)[self.continuous]) > math.pi):
            return False
        self.checks += 1
        return self.ctx.checker.check_motion(a, b, self.step)

    def chain_valid(self, pts: np.ndarray) -> bool:
        return all(self.valid(pts[k], pts[k + 1]) for k in range(len(pts) - 1))


def shorten_path(
    ctx: PlanningContext,
    path: np.ndarray,
    *,
    weights: np.ndarray | None = None,
    options: ShortenOptions | None = None,
) -> np.ndarray:
    """A shorter valid path with the same endpoints (see the module docstring).

    Args:
        ctx: the planning context the path was planned in (its checker and certified step).
        path: (N, dof) waypoints of a valid path.
        weights: per-joint metric weights (default: the energy weights of the context's vehicle
            joints, :func:`ahmp_ompl.dofcost.dof_costs`; 1 each without a vehicle).
        options: how many shortcuts to try, and their seed.

    Returns:
        (M, dof) waypoints, M <= N; weighted length never above the input's.
    """
    opts = options or ShortenOptions()
    pts = np.array(path, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != ctx.dof:
        raise OptionsError(f"path must be (N, {ctx.dof}), got shape {pts.shape}")
    if len(pts) <= 2:
        return pts
    w = dof_costs(ctx.robot, ctx.vehicle_joints).energy_weights() if weights is None else np.asarray(weights, float)
    sh = _Shortener(ctx, w)
    before = weighted_length(pts, w)
    if sh.valid(pts[0], pts[-1]):
        return pts[[0, -1]]
    gen = np.random.default_rng(opts.seed)
    for _ in range(opts.shortcuts):
        if len(pts) <= 2:
            break
        i, j = sorted(int(x) for x in gen.choice(len(pts), size=2, replace=False))
        if j - i >= 2 and sh.valid(pts[i], pts[j]):
            pts = np.vstack([pts[: i + 1], pts[j:]])
    veh = np.array([n in ctx.vehicle_joints for n in ctx.robot.joint_names], dtype=bool)
    if veh.any():
        for _ in range(opts.vehicle_shortcuts):
            if len(pts) <= 2:
                break
            i, j = sorted(int(x) for x in gen.choice(len(pts), size=2, replace=False))
            if j - i < 2:
                continue
            seg = pts[i : j + 1].copy()
            steps = np.linalg.norm(np.diff(seg, axis=0), axis=1)
            t = np.concatenate([[0.0], np.cumsum(steps)]) / max(float(steps.sum()), 1e-12)
            seg[:, veh] = seg[0, veh] + t[:, None] * (seg[-1, veh] - seg[0, veh])
            if weighted_length(seg, w) < weighted_length(pts[i : j + 1], w) - 1e-9 and sh.chain_valid(seg):
                pts = np.vstack([pts[:i], seg, pts[j + 1 :]])
    after = weighted_length(pts, w)
    logger.debug("shortened a path of %d waypoints to %d: weighted length %.3f -> %.3f (%d motion checks)",
                 len(path), len(pts), before, after, sh.checks)
    return pts


__all__ = ["ShortenOptions", "shorten_path", "vehicle_travel", "weighted_length"]
