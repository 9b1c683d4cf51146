"""Shortening paths, collision-checked: fewer detours, and a vehicle that does not wander.

A roadmap path (A* over milestones) or a sampling planner's path zigzags between its waypoints.
:func:`shorten` makes it cheaper under a given path cost (AHMP passes its query's cost model; a
plain caller the per-joint metric ``sum_j w_j |dq_j|`` of :func:`weighted_length`, whose default
weights, the energy weights of :mod:`ahmp_ompl.dofcost`, make a metre of vehicle travel weigh ~40
radians of arm motion on the whole-body UVMS). Its moves, each kept only when every new motion is
valid and the path's cost goes down (never up):

1. *direct*: the straight motion from the first waypoint to the last;
2. *vehicle line* (only with vehicle joints): the vehicle's coordinates along the whole path
   replaced by the straight line between its end poses, the arm's motion kept;
3. *waypoint drops* (as OMPL's ``PathSimplifier::reduceVertices``): an interior waypoint dropped
   when its neighbours join straight;
4. *shortcuts* (as OMPL's ``shortcutPath``): two random points along the path (not only waypoints)
   joined straight, alternating, with vehicle joints, with *vehicle shortcuts* (as OMPL's
   ``partialShortcutPath`` on the vehicle's joints together): between the two points only the
   vehicle's coordinates follow a straight line, the arm's keep their motion; a shortcut is
   checked only when it would save at least :data:`MIN_SHORTCUT_GAIN` of the cost, and the
   rounds stop after :data:`STALL_ROUNDS` in a row kept nothing;
5. waypoint drops once more.

The caller's motion check decides validity: :func:`shorten_path` uses the planning context's
checker (its safety margins) at the certified motion step (:attr:`PlanningContext.motion_step`,
the step with which the planner itself checks motions), AHMP its own certified motion check; so
the path stays valid over its whole continuous length. The endpoints never change, and linear
segments between within-limit waypoints stay within the limits. Roadmap vertex ids of kept
waypoints are kept; new waypoints get -1. Deterministic for a given seed.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .dofcost import dof_costs
from .errors import OptionsError
from .space import PlanningContext

logger = logging.getLogger(__name__)

#: Random shortcuts tried by default (half of them vehicle shortcuts on a robot with a vehicle).
#: On the whole-body goal set (``scripts/bench_vehicle_travel.py``, AHMP on 1,500 milestones) the
#: vehicle's travel over the straight line was 1.23 / 1.09 / 1.04 / 1.04 / 1.03 after 0 / 20 / 40 /
#: 80 / 160 shortcuts, at a cost that grows linearly with them: 40 is where the gain flattens.
DEFAULT_SHORTCUTS = 40
#: A move must lower the path cost by more than this (relative) to be kept: rounding noise of
#: a cost summed along a path never counts as a gain.
COST_RELATIVE_TOLERANCE = 1e-9
#: A random shortcut is checked only when it would save at least this share of the path's cost:
#: a motion check costs the same for a shortcut that saves 0.01 % as for one that saves 10 %.
MIN_SHORTCUT_GAIN = 2e-3
#: The random shortcuts stop after this many in a row found nothing to keep (the path is then
#: about as short as the random moves make it; most of the gain comes in the first rounds).
STALL_ROUNDS = 12

#: A straight-motion validity check ``valid(a, b)``.
MotionCheck = Callable[[np.ndarray, np.ndarray], bool]
#: The cost of an (N, dof) path.
PathCost = Callable[[np.ndarray], float]


@dataclass(frozen=True)
class ShortenOptions:
    """Options of :func:`shorten` and :func:`shorten_path`.

    Attributes:
        shortcuts: random shortcuts tried (>= 0; on a robot with vehicle joints every second
            one is a vehicle shortcut).
        seed: seed of the random points (>= 0).
    """

    shortcuts: int = DEFAULT_SHORTCUTS
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("shortcuts", "seed"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise OptionsError(f"ShortenOptions.{name} must be an int >= 0, got {v!r}")


@dataclass(frozen=True)
class Shortened:
    """A shortened path.

    Attributes:
        path: (M, dof) waypoints, same endpoints as the input.
        vertex_ids: (M,) the input's vertex id of each kept waypoint, -1 for a new one.
        checks: straight motions checked.
        cost_before, cost_after: the path cost before and after.
    """

    path: np.ndarray
    vertex_ids: np.ndarray
    checks: int
    cost_before: float
    cost_after: float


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
    """The moves of the module docstring on one path (``pts`` and ``vids`` change in place)."""

    def __init__(self, pts: np.ndarray, vids: np.ndarray, valid: MotionCheck, cost: PathCost,
                 vehicle: np.ndarray) -> None:
        self.pts, self.vids = pts, vids
        self._valid, self.cost, self.vehicle = valid, cost, vehicle
        self.checks = 0

    def valid(self, a: np.ndarray, b: np.ndarray) -> bool:
        self.checks += 1
        return bool(self._valid(a, b))

    def chain_valid(self, pts: np.ndarray) -> bool:
        return all(self.valid(pts[k], pts[k + 1]) for k in range(len(pts) - 1))

    def cheaper(self, new: np.ndarray, old: np.ndarray, *, strictly: bool = True, by: float = 0.0) -> bool:
        """``new`` costs less than ``old`` (``strictly=False``: not more; ``by``: at least that much less)."""
        before = self.cost(old)
        tol = COST_RELATIVE_TOLERANCE * max(abs(before), 1.0)
        after = self.cost(new)
        return after < before - max(tol, by) if strictly else after <= before + tol

    def replace(self, i: int, j: int, new: np.ndarray, new_ids: np.ndarray) -> None:
        """Waypoints ``i..j`` (inclusive) become ``new`` (consecutive duplicates dropped)."""
        pts = np.vstack([self.pts[:i], new, self.pts[j + 1 :]])
        vids = np.concatenate([self.vids[:i], new_ids, self.vids[j + 1 :]]).astype(np.int64)
        keep = [0]
        for k in range(1, len(pts)):
            if not np.array_equal(pts[k], pts[keep[-1]]):
                keep.append(k)
            elif k == len(pts) - 1:  # the end stays: it replaces an equal waypoint before it,
                if len(keep) > 1:    # or joins an equal start (a path back to where it began)
                    keep[-1] = k
                else:
                    keep.append(k)
        self.pts, self.vids = pts[keep], vids[keep]

    def vehicle_line(self, pts: np.ndarray) -> np.ndarray:
        """``pts`` with the vehicle's coordinates on the straight line between its ends, advancing
        with the motion's joint-space arc length."""
        steps = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        t = np.concatenate([[0.0], np.cumsum(steps)]) / max(float(steps.sum()), 1e-12)
        out = pts.copy()
        v = self.vehicle
        out[1:-1, v] = pts[0, v] + t[1:-1, None] * (pts[-1, v] - pts[0, v])  # the ends exactly as they were
        return out

    def direct(self) -> bool:
        p = self.pts
        new = p[[0, -1]]
        if self.cheaper(new, p, strictly=False) and self.valid(p[0], p[-1]):
            self.replace(0, len(p) - 1, new, self.vids[[0, -1]])
            return True
        return False

    def whole_vehicle_line(self) -> None:
        p = self.pts
        new = self.vehicle_line(p)
        if self.cheaper(new, p) and self.chain_valid(new):
            moved = np.any(new != p, axis=1)
            self.replace(0, len(p) - 1, new, np.where(moved, -1, self.vids))

    def drop_waypoints(self) -> None:
        k = 1
        while k < len(self.pts) - 1:
            p = self.pts
            if self.cheaper(p[[k - 1, k + 1]], p[k - 1 : k + 2], strictly=False) and self.valid(p[k - 1], p[k + 1]):
                self.replace(k - 1, k + 1, p[[k - 1, k + 1]], self.vids[[k - 1, k + 1]])
            else:
                k += 1

    def shortcut(self, gen: np.random.Generator, partial: bool) -> bool:
        """One random shortcut between two points along the path (``partial``: the vehicle's
        coordinates only); True when it was kept."""
        p = self.pts
        gain = MIN_SHORTCUT_GAIN * self.cost(p)
        cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
        t1, t2 = np.sort(gen.uniform(0.0, cum[-1], size=2))
        last = len(p) - 2
        i = min(int(np.searchsorted(cum, t1, side="right")) - 1, last)
        j = min(int(np.searchsorted(cum, t2, side="right")) - 1, last)
        if i == j:
            return False  # both points on one straight segment: nothing to gain
        a = p[i] + (p[i + 1] - p[i]) * ((t1 - cum[i]) / max(cum[i + 1] - cum[i], 1e-12))
        b = p[j] + (p[j + 1] - p[j]) * ((t2 - cum[j]) / max(cum[j + 1] - cum[j], 1e-12))
        old = np.vstack([p[i], a, p[i + 1 : j + 1], b, p[j + 1]])
        if partial:
            inner = self.vehicle_line(old[1:-1])  # a, the waypoints between, b
            new = np.vstack([p[i], inner, p[j + 1]])
            kept = np.where(np.all(inner[1:-1] == old[2:-2], axis=1), self.vids[i + 1 : j + 1], -1)
            ids = np.concatenate([[self.vids[i], -1], kept, [-1, self.vids[j + 1]]])
            if self.cheaper(new, old, by=gain) and self.chain_valid(new[1:-1]):
                self.replace(i, j + 1, new, ids)
                return True
        else:
            new = np.vstack([p[i], a, b, p[j + 1]])
            if self.cheaper(new, old, by=gain) and self.valid(a, b):
                self.replace(i, j + 1, new, np.array([self.vids[i], -1, -1, self.vids[j + 1]]))
                return True
        return False


def shorten(
    path: np.ndarray,
    valid: MotionCheck,
    cost: PathCost,
    *,
    vehicle: np.ndarray | None = None,
    vertex_ids: np.ndarray | None = None,
    options: ShortenOptions | None = None,
) -> Shortened:
    """A cheaper valid path with the same endpoints (the moves of the module docstring).

    Args:
        path: (N, dof) waypoints of a valid path.
        valid: the straight-motion check (a motion's start is valid; it checks the rest).
        cost: the path cost the moves must lower.
        vehicle: (dof,) bool mask of the vehicle's joints (``None``: no vehicle moves).
        vertex_ids: (N,) roadmap vertex ids of the waypoints (default -1 each).
        options: how many shortcuts to try, and their seed.

    Raises:
        OptionsError: the shapes do not match.
    """
    opts = options or ShortenOptions()
    pts = np.array(path, dtype=float)
    if pts.ndim != 2 or len(pts) < 1:
        raise OptionsError(f"path must be an (N, dof) array, got shape {pts.shape}")
    vids = np.full(len(pts), -1, dtype=np.int64) if vertex_ids is None else np.array(vertex_ids, dtype=np.int64)
    veh = np.zeros(pts.shape[1], dtype=bool) if vehicle is None else np.asarray(vehicle, dtype=bool)
    if vids.shape != (len(pts),) or veh.shape != (pts.shape[1],):
        raise OptionsError(f"vertex_ids must be ({len(pts)},) and vehicle ({pts.shape[1]},), "
                           f"got {vids.shape} and {veh.shape}")
    before = float(cost(pts)) if len(pts) > 1 else 0.0
    sh = _Shortener(pts, vids, valid, cost, veh)
    if len(pts) > 2 and not sh.direct():
        if veh.any():
            sh.whole_vehicle_line()
        sh.drop_waypoints()
        gen = np.random.default_rng(opts.seed)
        stalled = 0
        for r in range(opts.shortcuts):
            if len(sh.pts) <= 2 or stalled >= STALL_ROUNDS:
                break
            stalled = 0 if sh.shortcut(gen, partial=bool(veh.any() and r % 2 == 1)) else stalled + 1
        sh.drop_waypoints()
    after = float(cost(sh.pts)) if len(sh.pts) > 1 else 0.0
    logger.debug("shortened a path of %d waypoints to %d: cost %.4g -> %.4g (%d motion checks)",
                 len(pts), len(sh.pts), before, after, sh.checks)
    return Shortened(sh.pts, sh.vids, sh.checks, before, after)


def context_motion_check(ctx: PlanningContext) -> MotionCheck:
    """The planning context's straight-motion check at its certified step (continuous joints:
    only the short way round, where the checker's interpolation and OMPL's agree)."""
    continuous = np.asarray(ctx.robot.continuous, dtype=bool)
    checker, step = ctx.checker, ctx.motion_step

    def valid(a: np.ndarray, b: np.ndarray) -> bool:
        if continuous.any() and np.any(np.abs((b - a)[continuous]) > math.pi):
            return False
        return bool(checker.check_motion(a, b, step))

    return valid


def vehicle_mask(ctx: PlanningContext) -> np.ndarray:
    """(dof,) True for the context's vehicle joints (its SRDF group ``vehicle``)."""
    return np.array([n in ctx.vehicle_joints for n in ctx.robot.joint_names], dtype=bool)


def shorten_path(
    ctx: PlanningContext,
    path: np.ndarray,
    *,
    weights: np.ndarray | None = None,
    options: ShortenOptions | None = None,
) -> np.ndarray:
    """A shorter valid path with the same endpoints under the metric :func:`weighted_length`
    (:func:`shorten` with the context's checker at its certified step).

    Args:
        ctx: the planning context the path was planned in (its checker and certified step).
        path: (N, dof) waypoints of a valid path.
        weights: per-joint metric weights (default: the energy weights of the context's vehicle
            joints, :func:`ahmp_ompl.dofcost.dof_costs`; 1 each without a vehicle).
        options: how many shortcuts to try, and their seed.

    Returns:
        (M, dof) waypoints; weighted length never above the input's.

    Raises:
        OptionsError: ``path`` is not (N, dof).
    """
    pts = np.asarray(path, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != ctx.dof:
        raise OptionsError(f"path must be (N, {ctx.dof}), got shape {pts.shape}")
    w = dof_costs(ctx.robot, ctx.vehicle_joints).energy_weights() if weights is None else np.asarray(weights, float)
    return shorten(pts, context_motion_check(ctx), lambda p: weighted_length(p, w), vehicle=vehicle_mask(ctx),
                   options=options).path


__all__ = [
    "DEFAULT_SHORTCUTS",
    "MIN_SHORTCUT_GAIN",
    "STALL_ROUNDS",
    "MotionCheck",
    "PathCost",
    "ShortenOptions",
    "Shortened",
    "context_motion_check",
    "shorten",
    "shorten_path",
    "vehicle_mask",
    "vehicle_travel",
    "weighted_length",
]
