"""Soak: randomized AHMP queries with scene changes, every answer checked independently.

One run plans a long seeded sequence of queries on the UVMS in the tank with one AHMP planner
(its roadmap, HMS and network kept throughout, as in use) while the world changes under it:

* **repeated goals** (answered from memory when the world allows), goals **near known ones**
  (the shipped tank goals and earlier goals), and **new goals** (random valid configurations,
  some in pockets of free space the roadmap cannot reach: those end in ``timeout``);
* **obstacles dropped on cached paths**: a sphere where one of the arm's links is, part way along
  a primitive the planner holds; obstacles **removed** again and **moved**.

Every returned path is checked by an independent judge: the *other* collision backend
(python-fcl) on the *exact* geometry (no padding) with every non-adjacent self pair enabled,
sampled so that no point of the robot moves more than ``recheck_mm`` between checked states,
plus the joint limits and the exact endpoints. Statuses are judged too: ``invalid_start`` /
``invalid_goal`` only when the planning checker rejects that state, never ``crash`` or ``abort``.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..ahmp import AHMP, AHMPOptions
from ..collision import CollisionChecker
from ..errors import OptionsError
from ..results import Status
from ..scene import Obstacle, Pose
from ..space import Problem, load_problem
from .problem import load_tank_goals

logger = logging.getLogger(__name__)

#: Query mix (fractions of queries): repeat a known goal, a goal near a known one, a new goal.
P_REPEAT, P_NEAR = 0.4, 0.35
#: Chance that a scene change happens before a query, and the mix of changes.
P_SCENE_CHANGE = 0.12
P_DROP_ON_PATH, P_REMOVE = 0.6, 0.25  # the rest: move an added obstacle
#: Radius range (m) of the spheres dropped on cached paths: from a 2 cm fitting to a 6 cm rock.
SPHERE_RADIUS_M = (0.02, 0.06)
#: Spread (rad) of a goal "near" a known one.
NEAR_GOAL_SIGMA = 0.08
#: Obstacles the soak keeps at most (older ones are removed first).
MAX_ADDED_OBSTACLES = 6
#: Attempts to draw a random valid configuration before giving up on a query.
SAMPLE_ATTEMPTS = 500


@dataclass(frozen=True)
class SoakOptions:
    """Options of a soak run.

    Attributes:
        queries: number of queries.
        seed: seed of everything random (goals, scene changes, the roadmap).
        max_samples: roadmap milestones.
        time_limit: budget of each query (s); growth past the roadmap stops there.
        recheck_mm: largest motion of any robot point between two states the judge checks (mm).
    """

    queries: int = 300
    seed: int = 0
    max_samples: int = 1000
    time_limit: float = 1.0
    recheck_mm: float = 1.0

    def __post_init__(self) -> None:
        if self.queries < 1 or self.max_samples < 1:
            raise OptionsError("SoakOptions.queries and max_samples must be >= 1")
        if not (math.isfinite(self.time_limit) and self.time_limit > 0):
            raise OptionsError(f"SoakOptions.time_limit must be > 0 s, got {self.time_limit}")
        if not (math.isfinite(self.recheck_mm) and self.recheck_mm > 0):
            raise OptionsError(f"SoakOptions.recheck_mm must be > 0, got {self.recheck_mm}")


@dataclass
class SoakReport:
    """What a soak run saw. ``invalid``, ``crashes`` and ``wrong_status`` must be 0."""

    queries: int = 0
    solved: int = 0
    timeouts: int = 0
    invalid_start: int = 0
    invalid_goal: int = 0
    invalid: int = 0
    crashes: int = 0
    wrong_status: int = 0
    scene_changes: int = 0
    rechecked: int = 0
    sources: dict[str, int] = field(default_factory=dict)
    failures: list[str] = field(default_factory=list)
    seconds: float = 0.0

    @property
    def ok(self) -> bool:
        """True when no path collided, no query crashed and every status was right."""
        return self.invalid == 0 and self.crashes == 0 and self.wrong_status == 0

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary."""
        return {k: v for k, v in self.__dict__.items()}


class _Judge:
    """The independent re-check: python-fcl, exact geometry, every non-adjacent self pair.

    Each segment is sampled so that no point of the robot moves more than ``recheck_mm`` between
    checked states: relative to the world by at most ``max_g sum_k r_gk |dq_k|`` (the per-joint
    speed bounds of :class:`~ahmp_ompl.collision.MotionBounds`) and relative to another link by
    at most ``L_self |dq|``. Verdicts are memoized per segment and world (roadmap edges recur).
    """

    def __init__(self, problem: Problem, recheck_mm: float) -> None:
        ctx = problem.context
        self.robot = ctx.robot
        self.checker = CollisionChecker(ctx.robot, ctx.scene, ctx.checker.options.verifier("fcl"))
        self.delta = recheck_mm * 1e-3
        bounds = self.checker._bounds
        self.per_joint = np.array([bounds.vector(g) for g in range(self.checker.n_robot_geoms)])
        self.self_bound = float(self.checker.self_speed_bound)
        self._memo: dict[tuple[bytes, bytes, int], bool] = {}

    def states(self, a: np.ndarray, b: np.ndarray) -> int:
        """States checked on the segment a -> b (end included)."""
        d = np.abs(np.asarray(b) - np.asarray(a))
        move = max(float((self.per_joint @ d).max(initial=0.0)), self.self_bound * float(np.linalg.norm(d)))
        return max(1, math.ceil(move / self.delta))

    def path_ok(self, path: np.ndarray, version: int) -> bool:
        if not all(self.robot.within_limits(q) for q in path) or self.checker.in_collision(path[0]):
            return False
        for a, b in zip(path[:-1], path[1:], strict=True):
            key = (a.tobytes(), b.tobytes(), version)
            if key not in self._memo:
                self._memo[key] = self.checker.segment_free(a, b, self.states(a, b))
            if not self._memo[key]:
                return False
        return True


def recheck_step(checker: CollisionChecker, recheck_mm: float) -> float:
    """Joint-space step (rad / m) between re-checked states such that no point of the robot moves
    more than ``recheck_mm`` relative to the world or to another link of the robot."""
    bound = max(checker.obstacle_speed_bound, checker.self_speed_bound)
    return recheck_mm * 1e-3 / bound if bound > 0 else math.inf


def run_soak(options: SoakOptions, *, progress: Callable[[int, int, SoakReport], None] | None = None) -> SoakReport:
    """Run one soak (see the module docstring) and return what it saw."""
    t0 = time.perf_counter()
    problem = load_problem()
    ctx = problem.context
    scene = ctx.scene
    rng = np.random.default_rng(options.seed)
    judge = _Judge(problem, options.recheck_mm)
    planner = AHMP(ctx.si, AHMPOptions(max_samples=options.max_samples, seed=options.seed), context=ctx)
    planner.ensure_roadmap()
    start = np.asarray(problem.home, dtype=float)
    known: list[np.ndarray] = [np.asarray(g, dtype=float) for g in load_tank_goals()[1]]
    added: list[str] = []
    report = SoakReport()
    for n in range(options.queries):
        if rng.random() < P_SCENE_CHANGE:
            report.scene_changes += _change_scene(planner, ctx, rng, added, start)
        goal = _next_goal(ctx, rng, known)
        if goal is None:
            continue
        res = planner.query(start, goal, ptc=_deadline(options.time_limit))
        report.queries += 1
        _judge(report, res, start, goal, ctx, judge, scene.version)
        if res.solved:
            if not any(np.array_equal(goal, k) for k in known):
                known.append(goal)
            start = goal
        if progress is not None:
            report.seconds = time.perf_counter() - t0
            progress(n + 1, options.queries, report)
    report.seconds = time.perf_counter() - t0
    return report


def _deadline(seconds: float) -> Callable[[], bool]:
    end = time.perf_counter() + seconds
    return lambda: time.perf_counter() >= end


def _judge(report: SoakReport, res: Any, start: np.ndarray, goal: np.ndarray, ctx: Any, judge: _Judge,
           version: int) -> None:
    status = res.status
    start_ok, goal_ok = ctx.checker.is_valid(start), ctx.checker.is_valid(goal)
    if status is Status.EXACT_SOLUTION:
        report.solved += 1
        report.sources[str(res.source)] = report.sources.get(str(res.source), 0) + 1
        path = np.ascontiguousarray(res.path, dtype=float)
        ends = np.allclose(path[0], start, atol=1e-9) and np.allclose(path[-1], goal, atol=1e-9)
        report.rechecked += 1
        if not (ends and judge.path_ok(path, version)):
            report.invalid += 1
            report.failures.append(f"query {report.queries}: {res.source} path invalid (ends ok: {ends})")
    elif status is Status.TIMEOUT:
        report.timeouts += 1
    elif status is Status.INVALID_START:
        report.invalid_start += 1
        if start_ok:
            report.wrong_status += 1
            report.failures.append(f"query {report.queries}: invalid_start for a valid start")
    elif status is Status.INVALID_GOAL:
        report.invalid_goal += 1
        if goal_ok:
            report.wrong_status += 1
            report.failures.append(f"query {report.queries}: invalid_goal for a valid goal")
    elif status in (Status.CRASH, Status.ABORT):
        report.crashes += 1
        report.failures.append(f"query {report.queries}: {status}")
    else:
        report.wrong_status += 1
        report.failures.append(f"query {report.queries}: unexpected status {status}")


def _random_valid(ctx: Any, rng: np.random.Generator) -> np.ndarray | None:
    lo, hi = np.asarray(ctx.robot.lower, dtype=float), np.asarray(ctx.robot.upper, dtype=float)
    for _ in range(SAMPLE_ATTEMPTS):
        q = lo + (hi - lo) * rng.random(lo.size)
        if ctx.checker.is_valid(q):
            return q
    return None


def _next_goal(ctx: Any, rng: np.random.Generator, known: list[np.ndarray]) -> np.ndarray | None:
    u = rng.random()
    if known and u < P_REPEAT:
        return known[int(rng.integers(len(known)))]
    if known and u < P_REPEAT + P_NEAR:
        base = known[int(rng.integers(len(known)))]
        q = np.clip(base + rng.normal(0.0, NEAR_GOAL_SIGMA, base.size), ctx.robot.lower, ctx.robot.upper)
        if ctx.checker.is_valid(q):
            return np.asarray(q, dtype=float)
    return _random_valid(ctx, rng)


def _change_scene(planner: AHMP, ctx: Any, rng: np.random.Generator, added: list[str], start: np.ndarray) -> int:
    """One scene change; returns 1 when the scene changed."""
    scene = ctx.scene
    u = rng.random()
    if added and (u >= P_DROP_ON_PATH or len(added) >= MAX_ADDED_OBSTACLES):
        name = added[int(rng.integers(len(added)))]
        if u < P_DROP_ON_PATH + P_REMOVE or len(added) >= MAX_ADDED_OBSTACLES:
            scene.remove(name)
            added.remove(name)
            return 1
        old = scene[name]
        x, y, z = (float(v) for v in np.asarray(old.pose.xyz) + rng.normal(0.0, 0.05, 3))
        scene.move(name, Pose((x, y, z), old.pose.rpy))
        if not ctx.checker.is_valid(start):
            scene.move(name, old.pose)
        return 1
    prims = list(planner.hms)
    if not prims:
        return 0
    prim = prims[int(rng.integers(len(prims)))]
    wp = prim.waypoints
    k = int(rng.integers(len(wp) - 1))
    q = wp[k] + rng.random() * (wp[k + 1] - wp[k])
    arm = ctx.robot.link_names
    link = arm[int(rng.integers(len(arm)))]
    p = scene.robot_pose.matrix() @ np.append(ctx.robot.link_position(q, link), 1.0)
    name = f"soak_{scene.version}_{len(added)}"
    radius = float(rng.uniform(*SPHERE_RADIUS_M))
    centre = (float(p[0]), float(p[1]), float(p[2]))
    scene.add(Obstacle(name, "sphere", Pose(centre, (0.0, 0.0, 0.0)), radius=radius))
    if not ctx.checker.is_valid(start):  # never trap the robot where it stands
        scene.remove(name)
        return 1
    added.append(name)
    return 1


__all__ = ["SoakOptions", "SoakReport", "recheck_step", "run_soak"]
