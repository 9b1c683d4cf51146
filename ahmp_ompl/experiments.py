"""Reusable experiment building blocks: AHMP vs OMPL's PRM on the UVMS tank.

Used by ``scripts/bench_queries.py`` and by the paper-reproduction harness. The experiments follow
Buchholz et al., "Context-Aware Behavior Learning with Heuristic Motion Memory for Underwater
Manipulation" (IROS 2025, arXiv:2507.14099), Sec. IV, with the consistent algorithm of
``shared/DESIGN.md``:

* one roadmap grown once by OMPL's ``og.PRM`` (:class:`SharedRoadmap`); AHMP, our A* with the HMS
  off (the ablation, which also gives the *roadmap optimum*) and OMPL's PRM all answer from it —
  OMPL's PRM from the very ``og.PRM`` object that grew it (its ``solve`` adds every start and goal
  as a permanent milestone and keeps growing the roadmap in a background thread until the query is
  solved: that is OMPL's behaviour and it is reported, not hidden);
* workloads of goal sequences (each leg starts at the previous goal):
  W1 repeated goals (:func:`workload_w1`), W2 the paper's protocol — an HMS training phase over
  "virtual" goals, then new goals near the trained ones (:func:`workload_w2`) — and W3 new goals
  far from anything cached (:func:`workload_w3`);
* per-leg records (:class:`LegRecord`) from :func:`run_ahmp_sequence` and
  :func:`run_ompl_prm_sequence`, summarized by :func:`summarize_legs`;
* the value of the Bayesian network: :func:`disturbance_experiment` executes the Ruckig
  trajectories of AHMP's (BN on) and of PRM's shortest paths in the
  :class:`~ahmp_ompl.belief.DisturbanceSimulator` at high current.

Randomness is injected (``rng`` / ``seed`` arguments, recorded in results); the library logs and
never prints.
"""

from __future__ import annotations

import logging
import math
import statistics
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from ompl import base as ob
from ompl import geometric as og

from .belief import DisturbanceOptions, DisturbanceSimulator, Observation
from .errors import InputError, OptionsError, PlanningError
from .ompl_planners import status_name
from .planner import AHMP, AHMPOptions, QueryResult
from .resources import data_dir, default_robot, default_scene
from .roadmap import Roadmap, RoadmapOptions, astar, build_roadmap, connect
from .robot import RobotModel
from .scene import Scene
from .space import PlanningContext, SpaceOptions, path_length
from .trajectory import TrajectoryOptions, time_parameterize

logger = logging.getLogger(__name__)

__all__ = [
    "AHMP_BENCH_OPTIONS",
    "DisturbanceExperimentOptions",
    "DisturbanceResult",
    "LegRecord",
    "SharedRoadmap",
    "Workload",
    "WorkloadResult",
    "ablation_options",
    "cached_configurations",
    "disturbance_experiment",
    "load_tank_goals",
    "load_uvms_problem",
    "make_ablation",
    "make_ahmp",
    "relative_costs",
    "run_ahmp_sequence",
    "run_ompl_prm_sequence",
    "run_workload",
    "sample_goals",
    "summarize_legs",
    "warm_up",
    "workload_w1",
    "workload_w2",
    "workload_w3",
]

# --- named constants -------------------------------------------------------------------------
#: Goal file shipped next to the tank scene (home + 10 goals, joint order of ``uvms.urdf``).
TANK_GOALS_FILE = "tank_goals.yaml"
#: Attempts per requested goal before :func:`sample_goals` gives up (rejection sampling).
MAX_ATTEMPTS_PER_GOAL = 2000
#: Roadmap vertices tried when checking that a sampled goal joins the roadmap (as the planners do).
REACH_CONNECT_K = 10
#: Budget (s) of one OMPL PRM query: generous, a connected query on a grown roadmap takes ms.
OMPL_QUERY_TIME_LIMIT_S = 10.0
#: Planner labels used in the records.
AHMP_LABEL, ABLATION_LABEL, OMPL_PRM_LABEL = "ahmp", "astar", "ompl_prm"

#: AHMP options of the benchmarks (tuned on the UVMS tank at 30k milestones, see
#: docs/benchmarks.md): an off-ramp radius tau of 0.5 rad keeps highway detours short (the
#: default 1.5 gives W2 paths up to 2.1x the roadmap optimum, 0.75 up to 1.6x; at <= 0.35 no
#: highway is taken at all); connecting starts and goals to the 5 nearest vertices instead of 10
#: halves the validity checks, which dominate a query's time, at no cost in path length on W1-W3.
AHMP_BENCH_OPTIONS = AHMPOptions(tau=0.5, connect_k=5)


# --- the problem ------------------------------------------------------------------------------
def load_tank_goals(path: str | Path | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Home configuration (d,) and the goal configurations (n, d) of the tank scene.

    ``path`` defaults to the shipped ``urdf/scenes/tank_goals.yaml``.
    """
    file = Path(path) if path is not None else data_dir() / "scenes" / TANK_GOALS_FILE
    with open(file, encoding="utf-8") as fh:
        data = yaml.safe_load(fh)
    try:
        home = np.asarray(data["home"], dtype=float)
        goals = np.asarray(data["goals"], dtype=float)
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"{file}: needs 'home' (a configuration) and 'goals' (a list): {exc}") from None
    if goals.ndim != 2 or goals.shape[1] != home.size:
        raise InputError(f"{file}: goals must be a list of {home.size}-vectors, got shape {goals.shape}")
    return home, goals


def load_uvms_problem(resolution: float = 0.02) -> PlanningContext:
    """The shipped UVMS (BlueROV2 Heavy + Alpha 5) in the tank scene, home as the reference.

    Args:
        resolution: joint-space motion-check step (rad / m), see :class:`SpaceOptions`.
    """
    home, _ = load_tank_goals()
    robot = RobotModel.from_urdf(default_robot())
    scene = Scene.from_yaml(default_scene())
    return PlanningContext(robot, scene, options=SpaceOptions(motion_resolution=resolution), reference=home)


# --- the shared roadmap -----------------------------------------------------------------------
class SharedRoadmap:
    """A roadmap grown once by OMPL's PRM and shared by every planner of an experiment.

    Attributes:
        roadmap: the exported :class:`Roadmap` (fixed: AHMP and the ablation search these arrays).
        prm: the ``og.PRM`` that grew it; OMPL's queries run on it and grow it further.
        build_time_s: wall time of growth + export.
        options: the roadmap options (``max_samples``, ``seed``...).
    """

    def __init__(self, roadmap: Roadmap, prm: og.PRM, build_time_s: float, options: RoadmapOptions) -> None:
        self.roadmap = roadmap
        self.prm = prm
        self.build_time_s = float(build_time_s)
        self.options = options
        self.initial_milestones = int(prm.milestoneCount())
        self._setup: og.SimpleSetup | None = None
        self._setup_si: ob.SpaceInformation | None = None

    @classmethod
    def build(cls, ctx: PlanningContext, options: RoadmapOptions) -> SharedRoadmap:
        """Grow the roadmap on ``ctx.si`` (seeded, deterministic) and time it."""
        t0 = time.perf_counter()
        with ctx.batched_motion_validation():
            roadmap, prm = build_roadmap(ctx.si, options)
        elapsed = time.perf_counter() - t0
        logger.info("shared roadmap: %d vertices, %d edges, %d components in %.2f s",
                    roadmap.n_vertices, roadmap.n_edges, roadmap.n_components, elapsed)
        return cls(roadmap, prm, elapsed, options)

    @property
    def milestones(self) -> int:
        """Current milestone count of the OMPL PRM (grows with its queries)."""
        return int(self.prm.milestoneCount())

    def simple_setup(self, ctx: PlanningContext) -> og.SimpleSetup:
        """The ``og.SimpleSetup`` with this PRM as its planner (created once per context)."""
        if self._setup is None or self._setup_si is not ctx.si:
            ss = og.SimpleSetup(ctx.si)
            ss.setPlanner(self.prm)
            self._setup, self._setup_si = ss, ctx.si
        return self._setup

    def home_component(self, ctx: PlanningContext, home: np.ndarray, k: int = REACH_CONNECT_K) -> int:
        """Component label of the roadmap part ``home`` connects to (PlanningError if none)."""
        conns = connect(self.roadmap, ctx.si, home, k)
        if not conns:
            raise PlanningError(f"home {np.round(home, 3).tolist()} does not connect to the roadmap")
        return int(self.roadmap.component[conns[0][0]])


def warm_up(ctx: PlanningContext, shared: SharedRoadmap, start: np.ndarray, goal: np.ndarray) -> None:
    """One untimed query of each planner, so that no timed query pays a one-off cost: the
    roadmap's k-d tree and A* lists (built lazily, ~0.5 s at 30k milestones) and OMPL's
    ``SimpleSetup.setup``. The OMPL query adds its start and goal milestones, as any query does."""
    shared.roadmap.nearest(np.asarray(start, dtype=float), 1)
    astar(shared.roadmap, [(0, 0.0)], [(0, 0.0)])  # start == goal: builds the search lists only
    make_ablation(ctx, shared).query(start, goal)
    run_ompl_prm_sequence(shared, ctx, start, np.asarray(goal, dtype=float)[None, :])


def make_ahmp(ctx: PlanningContext, shared: SharedRoadmap, options: AHMPOptions | None = None) -> AHMP:
    """A fresh AHMP planner (empty HMS, prior network) on the shared roadmap."""
    opts = options if options is not None else AHMP_BENCH_OPTIONS
    opts = replace(opts, max_samples=shared.options.max_samples, seed=shared.options.seed, store=None)
    planner = AHMP(ctx.si, opts, context=ctx)
    planner.use_roadmap(shared.roadmap, shared.prm)
    return planner


def ablation_options(options: AHMPOptions | None = None) -> AHMPOptions:
    """The ablation of ``options``: HMS off, nothing cached, plain path length (the roadmap
    optimum: A* with start and goal connected exactly as AHMP connects them)."""
    opts = options if options is not None else AHMP_BENCH_OPTIONS
    return replace(opts, use_hms=False, cache_paths=False, w_distance=1.0, w_uncertainty=0.0,
                   w_energy=0.0, w_time=0.0)


def make_ablation(ctx: PlanningContext, shared: SharedRoadmap, options: AHMPOptions | None = None) -> AHMP:
    """Our A* with the HMS off on the shared roadmap (see :func:`ablation_options`)."""
    return make_ahmp(ctx, shared, ablation_options(options))


# --- goals ------------------------------------------------------------------------------------
def _radius_range(radius: float | tuple[float, float] | None) -> tuple[float, float]:
    if radius is None:
        raise OptionsError("sample_goals: 'near' needs a 'radius' (r or (r_min, r_max))")
    lo, hi = (0.0, float(radius)) if isinstance(radius, int | float) else (float(radius[0]), float(radius[1]))
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo <= hi and hi > 0.0):
        raise OptionsError(f"sample_goals: radius must satisfy 0 <= r_min <= r_max, r_max > 0; got {radius!r}")
    return lo, hi


def sample_goals(
    ctx: PlanningContext,
    n: int,
    rng: np.random.Generator | int | None,
    *,
    near: np.ndarray | Sequence[Sequence[float]] | None = None,
    radius: float | tuple[float, float] | None = None,
    far_from: np.ndarray | Sequence[Sequence[float]] | None = None,
    min_dist: float = 0.0,
    min_separation: float = 0.0,
    roadmap: Roadmap | None = None,
    home: np.ndarray | Sequence[float] | None = None,
    detour_from: np.ndarray | Sequence[float] | None = None,
) -> np.ndarray:
    """``n`` collision-free goal configurations (n, d), within the joint limits.

    Two modes:

    * ``near`` given: goal i perturbs ``near[i % len(near)]`` by ``r u``, ``u`` a uniform random
      direction in joint space and ``r`` uniform in ``radius`` (``(r_min, r_max)``, or ``r`` for
      ``(0, r)``): new goals near trained ones (W2);
    * otherwise: uniform in the joint limits, at least ``min_dist`` (Euclidean, joint space) from
      every configuration of ``far_from`` (W3).

    In both modes each goal is at least ``min_separation`` from the goals drawn before it, and,
    with ``roadmap`` and ``home``, reachable from home on the roadmap: it joins the roadmap (straight
    valid motions to some of its nearest vertices, as the planners connect it) in the component
    home joins. With ``detour_from``, the goals form a sequence from it in which the straight
    motion from each goal's predecessor collides (every leg needs a roadmap search).

    Raises:
        OptionsError: bad arguments; PlanningError: no goal found after
        ``MAX_ATTEMPTS_PER_GOAL * n`` draws (the constraints are too tight).
    """
    if isinstance(n, bool) or not isinstance(n, int) or n < 0:
        raise OptionsError(f"sample_goals: n must be an int >= 0, got {n!r}")
    if not (math.isfinite(min_dist) and min_dist >= 0 and math.isfinite(min_separation) and min_separation >= 0):
        raise OptionsError("sample_goals: min_dist and min_separation must be finite and >= 0")
    if (roadmap is None) != (home is None):
        raise OptionsError("sample_goals: give both 'roadmap' and 'home' (reachability) or neither")
    gen = np.random.default_rng(rng)
    robot = ctx.robot
    dof = ctx.dof
    lower = np.where(np.isfinite(robot.lower), robot.lower, -math.pi)
    upper = np.where(np.isfinite(robot.upper), robot.upper, math.pi)
    centres = None if near is None else np.asarray(near, dtype=float).reshape(-1, dof)
    if centres is not None and len(centres) == 0:
        raise OptionsError("sample_goals: 'near' is empty")
    lo_r, hi_r = _radius_range(radius) if centres is not None else (0.0, 0.0)
    avoid = None if far_from is None else np.asarray(far_from, dtype=float).reshape(-1, dof)
    home_comp = None
    if roadmap is not None and home is not None:
        conns = connect(roadmap, ctx.si, np.asarray(home, dtype=float), REACH_CONNECT_K)
        if not conns:
            raise PlanningError("sample_goals: home does not connect to the roadmap")
        home_comp = int(roadmap.component[conns[0][0]])
    out: list[np.ndarray] = []
    attempts = 0
    budget = MAX_ATTEMPTS_PER_GOAL * max(n, 1)
    while len(out) < n:
        attempts += 1
        if attempts > budget:
            raise PlanningError(
                f"sample_goals: found {len(out)} of {n} goals in {budget} draws; relax radius/min_dist/"
                "min_separation"
            )
        if centres is not None:
            c = centres[len(out) % len(centres)]
            u = gen.normal(size=dof)
            u /= np.linalg.norm(u)
            q = c + gen.uniform(lo_r, hi_r) * u
        else:
            q = gen.uniform(lower, upper)
        if not robot.within_limits(q):
            continue
        if avoid is not None and len(avoid) and float(np.min(np.linalg.norm(avoid - q, axis=1))) < min_dist:
            continue
        if out and min_separation > 0 and float(np.min(np.linalg.norm(np.array(out) - q, axis=1))) < min_separation:
            continue
        if ctx.checker.in_collision(q):
            continue
        if detour_from is not None:
            prev = out[-1] if out else np.asarray(detour_from, dtype=float)
            if ctx.si.checkMotion(ctx.state(prev), ctx.state(q)):
                continue
        if roadmap is not None:
            conns = connect(roadmap, ctx.si, q, REACH_CONNECT_K, reverse=True)
            if not conns or int(roadmap.component[conns[0][0]]) != home_comp:
                continue
        out.append(q)
    logger.debug("sample_goals: %d goals in %d draws", n, attempts)
    return np.array(out, dtype=float).reshape(n, dof)


def cached_configurations(planner: AHMP) -> np.ndarray:
    """Every waypoint of every primitive cached in ``planner``'s HMS, (m, d)."""
    prims = list(planner.hms)
    if not prims:
        return np.zeros((0, planner.dim))
    return np.vstack([p.waypoints for p in prims])


# --- workloads --------------------------------------------------------------------------------
@dataclass(frozen=True)
class Workload:
    """A goal sequence: from ``start``, visit ``train_goals`` (HMS training, not scored), then
    ``goals`` (scored legs); each leg starts at the previous goal.

    Attributes:
        name: ``W1``, ``W2``, ``W3``...
        start: (d,) first start.
        train_goals: (m, d) training goals (the paper's "virtual" goals), possibly empty.
        goals: (n, d) scored goals.
        description: one line for reports.
        seed: seed that generated it (None if deterministic by construction).
    """

    name: str
    start: np.ndarray
    train_goals: np.ndarray
    goals: np.ndarray
    description: str = ""
    seed: int | None = None

    @property
    def test_start(self) -> np.ndarray:
        """Start of the first scored leg (the last training goal, or ``start``)."""
        return self.train_goals[-1] if len(self.train_goals) else self.start

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description."""
        return {
            "name": self.name,
            "description": self.description,
            "seed": self.seed,
            "start": self.start.tolist(),
            "n_train_legs": len(self.train_goals),
            "n_legs": len(self.goals),
            "train_goals": self.train_goals.tolist(),
            "goals": self.goals.tolist(),
        }


def _as_goals(goals: np.ndarray | Sequence[Sequence[float]]) -> np.ndarray:
    arr = np.asarray(goals, dtype=float)
    if arr.ndim != 2 or len(arr) == 0:
        raise OptionsError(f"goals must be a non-empty (n, d) array, got shape {arr.shape}")
    return arr


def workload_w1(start: np.ndarray, goals: np.ndarray | Sequence[Sequence[float]], cycles: int = 10) -> Workload:
    """W1, repeated goals: ``goals`` cycled ``cycles`` times from ``start``."""
    g = _as_goals(goals)
    if cycles < 1:
        raise OptionsError(f"cycles must be >= 1, got {cycles}")
    return Workload(
        "W1", np.asarray(start, dtype=float), np.zeros((0, g.shape[1])), np.tile(g, (cycles, 1)),
        f"{len(g)} goals cycled {cycles} times, start = previous goal",
    )


def workload_w2(
    ctx: PlanningContext,
    shared: SharedRoadmap,
    start: np.ndarray,
    train_goals: np.ndarray | Sequence[Sequence[float]],
    seed: int,
    *,
    train_cycles: int = 2,
    radius: tuple[float, float] = (0.3, 0.5),
    rounds: int = 3,
) -> Workload:
    """W2, the paper's protocol: train the HMS on ``train_goals`` cycled ``train_cycles`` times,
    then ``rounds`` rounds of new goals, one near each trained goal (at ``radius`` in joint space),
    visited in the same order. Goals are reachable from ``start`` on the roadmap."""
    tg = _as_goals(train_goals)
    if train_cycles < 1 or rounds < 1:
        raise OptionsError(f"train_cycles and rounds must be >= 1, got {train_cycles}, {rounds}")
    st = np.asarray(start, dtype=float)
    new = sample_goals(ctx, rounds * len(tg), seed, near=tg, radius=radius, roadmap=shared.roadmap, home=st)
    return Workload(
        "W2", st, np.tile(tg, (train_cycles, 1)), new,
        f"train {len(tg)} goals x {train_cycles}, then {rounds} x {len(tg)} new goals "
        f"{radius[0]}-{radius[1]} rad from the trained ones, same order",
        seed,
    )


def workload_w3(
    ctx: PlanningContext,
    shared: SharedRoadmap,
    start: np.ndarray,
    train_goals: np.ndarray | Sequence[Sequence[float]],
    seed: int,
    *,
    n: int = 10,
    train_cycles: int = 2,
    min_dist: float = 1.0,
    options: AHMPOptions | None = None,
) -> Workload:
    """W3, new goals far from anything cached: after the same training phase as W2, ``n`` goals
    at least ``min_dist`` from every waypoint the HMS cached during training (and from each other),
    each one's straight motion from the previous goal in collision, so that no leg is answered by
    a cached highway or by the direct motion: the worst case, AHMP's overhead over plain search.

    The cache is found by running the training on a scratch AHMP planner with ``options``: AHMP is
    deterministic on a fixed roadmap, so the planner that later runs the workload caches the same.
    """
    tg = _as_goals(train_goals)
    st = np.asarray(start, dtype=float)
    train = np.tile(tg, (train_cycles, 1))
    scratch = make_ahmp(ctx, shared, options)
    run_ahmp_sequence(scratch, st, train)
    avoid = np.vstack([cached_configurations(scratch), tg, st[None, :]])
    new = sample_goals(ctx, n, seed, far_from=avoid, min_dist=min_dist, min_separation=min_dist,
                       roadmap=shared.roadmap, home=st, detour_from=tg[-1])
    return Workload(
        "W3", st, train, new,
        f"train {len(tg)} goals x {train_cycles}, then {n} new goals >= {min_dist} rad from every "
        f"cached waypoint ({len(avoid)}) and from each other, straight motion from the previous "
        "goal in collision",
        seed,
    )


# --- per-leg records --------------------------------------------------------------------------
@dataclass(frozen=True)
class LegRecord:
    """One answered leg of a goal sequence.

    Attributes:
        planner: ``ahmp``, ``astar`` (the ablation) or ``ompl_prm``.
        index: leg index within the sequence.
        time_s: wall time of the query (AHMP: ``query``; OMPL: clear + set start/goal + ``solve``).
        solved: an exact solution with a path.
        status: planner status name.
        cost: path cost under the planner's search cost (path length for OMPL's PRM).
        length: joint-space length of the path (``inf`` when unsolved).
        source: AHMP leg source (``reuse``/``direct``/``highway``/``search``); ``None`` for OMPL.
        expansions: A* node expansions (AHMP); ``None`` for OMPL.
        checks: validity checks during the query (AHMP's count; OMPL: ``None``).
        primitive_id: AHMP primitive returned or created.
        milestones: OMPL PRM milestone count after the query (it grows); ``None`` for AHMP.
        path: (N, d) waypoints, or None.
    """

    planner: str
    index: int
    time_s: float
    solved: bool
    status: str
    cost: float
    length: float
    source: str | None = None
    expansions: int | None = None
    checks: int | None = None
    primitive_id: int | None = None
    milestones: int | None = None
    path: np.ndarray | None = field(default=None, repr=False, compare=False)

    def to_dict(self, with_path: bool = False) -> dict[str, Any]:
        """JSON-ready summary (``inf`` becomes ``None``)."""
        out: dict[str, Any] = {
            "planner": self.planner,
            "index": self.index,
            "time_s": self.time_s,
            "solved": self.solved,
            "status": self.status,
            "cost": self.cost if math.isfinite(self.cost) else None,
            "length": self.length if math.isfinite(self.length) else None,
            "source": self.source,
            "expansions": self.expansions,
            "checks": self.checks,
            "primitive_id": self.primitive_id,
            "milestones": self.milestones,
        }
        if with_path:
            out["path"] = None if self.path is None else self.path.tolist()
        return out


def _from_query(label: str, index: int, res: QueryResult, wall: float) -> LegRecord:
    return LegRecord(
        label, index, wall, res.solved, res.status, res.cost,
        res.length if res.solved else math.inf, res.source, res.expansions, res.checks,
        res.primitive_id, None, res.path,
    )


def _ahmp_leg(planner: AHMP, label: str, index: int, start: np.ndarray, goal: np.ndarray,
              observation: Observation | None) -> LegRecord:
    t0 = time.perf_counter()
    res = planner.query(start, goal, observation=observation)
    return _from_query(label, index, res, time.perf_counter() - t0)


def _ompl_leg(shared: SharedRoadmap, ctx: PlanningContext, index: int, start: np.ndarray, goal: np.ndarray,
              time_limit: float) -> LegRecord:
    ss = shared.simple_setup(ctx)
    prm = shared.prm
    s_state, g_state = ctx.state(start), ctx.state(goal)
    t0 = time.perf_counter()
    ss.getProblemDefinition().clearSolutionPaths()
    prm.clearQuery()
    ss.setStartAndGoalStates(s_state, g_state)
    status = ss.solve(time_limit)
    wall = time.perf_counter() - t0
    name = status_name(status)
    path = None
    if name == "exact_solution" and ss.haveExactSolutionPath():
        path = ctx.path_array(ss.getSolutionPath())
    length = path_length(path) if path is not None else math.inf
    return LegRecord(OMPL_PRM_LABEL, index, wall, path is not None, name, length, length,
                     milestones=int(prm.milestoneCount()), path=path)


def _legs(start: np.ndarray | Sequence[float], goals: np.ndarray | Sequence[Sequence[float]]
          ) -> list[tuple[np.ndarray, np.ndarray]]:
    """(start, goal) of each leg: leg i starts at goal i-1."""
    gs = np.asarray(goals, dtype=float)
    starts = [np.asarray(start, dtype=float), *gs[:-1]] if len(gs) else []
    return list(zip(starts, gs, strict=True))


def run_ahmp_sequence(
    planner: AHMP,
    start: np.ndarray | Sequence[float],
    goals: np.ndarray | Sequence[Sequence[float]],
    observation: Observation | None = None,
    *,
    label: str | None = None,
) -> list[LegRecord]:
    """Visit ``goals`` in order from ``start`` with ``planner.query`` (leg i starts at goal i-1,
    whether or not leg i-1 was solved, so every planner answers the same legs)."""
    name = label or (AHMP_LABEL if planner.options.use_hms else ABLATION_LABEL)
    return [_ahmp_leg(planner, name, i, s, g, observation) for i, (s, g) in enumerate(_legs(start, goals))]


def run_ompl_prm_sequence(
    shared: SharedRoadmap,
    ctx: PlanningContext,
    start: np.ndarray | Sequence[float],
    goals: np.ndarray | Sequence[Sequence[float]],
    time_limit: float = OMPL_QUERY_TIME_LIMIT_S,
) -> list[LegRecord]:
    """Visit ``goals`` with OMPL's PRM, on the ``og.PRM`` that grew the shared roadmap.

    Per leg, OMPL's multi-query sequence: ``pdef.clearSolutionPaths(); prm.clearQuery();
    ss.setStartAndGoalStates(s, g); ss.solve(time_limit)``, all inside the timed interval; the
    path is OMPL's roadmap path (not simplified). OMPL's ``solve`` adds start and goal as
    permanent milestones and grows the roadmap until the query is solved; the milestone count is
    recorded per leg.
    """
    if not (math.isfinite(time_limit) and time_limit > 0):
        raise OptionsError(f"time_limit must be a positive number of seconds, got {time_limit}")
    return [_ompl_leg(shared, ctx, i, s, g, time_limit) for i, (s, g) in enumerate(_legs(start, goals))]


# --- summaries --------------------------------------------------------------------------------
def relative_costs(records: Sequence[LegRecord], reference: Sequence[LegRecord]) -> list[float]:
    """Path length of each solved leg over the reference's (the roadmap optimum) on the same leg."""
    if len(records) != len(reference):
        raise InputError(f"{len(records)} records vs {len(reference)} reference legs")
    return [
        r.length / ref.length if ref.length > 0 else 1.0
        for r, ref in zip(records, reference, strict=True)
        if r.solved and ref.solved and math.isfinite(ref.length)
    ]


def _percentile(values: Sequence[float], q: float) -> float:
    return float(np.percentile(np.asarray(values, dtype=float), q)) if values else math.nan


def summarize_legs(records: Sequence[LegRecord], reference: Sequence[LegRecord] | None = None) -> dict[str, Any]:
    """Median / p95 / mean query time (s), success rate, sources, median expansions and, with a
    reference (the roadmap optimum), the relative path cost (median, max)."""
    times = [r.time_s for r in records]
    out: dict[str, Any] = {
        "n": len(records),
        "median_s": _percentile(times, 50),
        "p95_s": _percentile(times, 95),
        "mean_s": float(np.mean(times)) if times else math.nan,
        "total_s": float(np.sum(times)),
        "success_rate": (sum(r.solved for r in records) / len(records)) if records else math.nan,
    }
    if any(r.source is not None for r in records):
        out["sources"] = dict(Counter(r.source or "unsolved" for r in records))
    exp = [r.expansions for r in records if r.expansions is not None]
    if exp:
        out["median_expansions"] = float(statistics.median(exp))
        out["mean_expansions"] = float(np.mean(exp))
    if reference is not None:
        rel = relative_costs(records, reference)
        out["rel_cost_median"] = float(np.median(rel)) if rel else math.nan
        out["rel_cost_max"] = float(np.max(rel)) if rel else math.nan
    return out


@dataclass
class WorkloadResult:
    """Records of one workload: AHMP (training and scored legs), the ablation and OMPL's PRM on
    the scored legs, and OMPL PRM's milestone counts before and after."""

    workload: Workload
    train: list[LegRecord]
    ahmp: list[LegRecord]
    ablation: list[LegRecord]
    ompl: list[LegRecord]
    milestones_before: int
    milestones_after: int

    def summary(self) -> dict[str, Any]:
        """Per-planner summaries and the OMPL PRM / AHMP time ratios."""
        s_a = summarize_legs(self.ahmp, self.ablation)
        s_b = summarize_legs(self.ablation, self.ablation)
        s_o = summarize_legs(self.ompl, self.ablation)

        def ratio(a: float, b: float) -> float:
            return a / b if b > 0 else math.inf

        return {
            "workload": self.workload.name,
            "description": self.workload.description,
            "n_train_legs": len(self.train),
            "train_sources": dict(Counter(r.source or "unsolved" for r in self.train)),
            "ahmp": s_a,
            "astar": s_b,
            "ompl_prm": s_o,
            "speedup_median": ratio(s_o["median_s"], s_a["median_s"]),
            "speedup_p95": ratio(s_o["p95_s"], s_a["p95_s"]),
            "speedup_mean": ratio(s_o["mean_s"], s_a["mean_s"]),
            "ompl_milestones_before": self.milestones_before,
            "ompl_milestones_after": self.milestones_after,
        }


def run_workload(
    ctx: PlanningContext,
    shared: SharedRoadmap,
    workload: Workload,
    *,
    options: AHMPOptions | None = None,
    observation: Observation | None = None,
    ompl_time_limit: float = OMPL_QUERY_TIME_LIMIT_S,
) -> WorkloadResult:
    """Run a workload: a fresh AHMP planner trains on ``train_goals`` and answers ``goals``; a
    fresh ablation and OMPL's PRM (the shared ``og.PRM``) answer the same scored legs.

    The three planners take turns leg by leg (all three answer leg i, then leg i+1), so that a
    change of machine load during the run affects them alike, and who goes first rotates from leg
    to leg: the first query after another planner's (OMPL's solve grows its roadmap in a thread)
    meets cold CPU caches and measurably pays for it (up to ~2x on a 4,000-expansion A*). Each
    planner keeps its own state across its legs exactly as in a sequential run.
    """
    if not (math.isfinite(ompl_time_limit) and ompl_time_limit > 0):
        raise OptionsError(f"ompl_time_limit must be a positive number of seconds, got {ompl_time_limit}")
    planner = make_ahmp(ctx, shared, options)
    ablation_planner = make_ablation(ctx, shared, options)
    train = run_ahmp_sequence(planner, workload.start, workload.train_goals, observation)
    before = shared.milestones
    ahmp: list[LegRecord] = []
    ablation: list[LegRecord] = []
    ompl: list[LegRecord] = []
    for i, (s, g) in enumerate(_legs(workload.test_start, workload.goals)):
        turns = [
            lambda i=i, s=s, g=g: ahmp.append(_ahmp_leg(planner, AHMP_LABEL, i, s, g, observation)),
            lambda i=i, s=s, g=g: ablation.append(
                _ahmp_leg(ablation_planner, ABLATION_LABEL, i, s, g, observation)),
            lambda i=i, s=s, g=g: ompl.append(_ompl_leg(shared, ctx, i, s, g, ompl_time_limit)),
        ]
        for k in range(len(turns)):  # rotate who goes first: the first one meets cold CPU caches
            turns[(i + k) % len(turns)]()
    res = WorkloadResult(workload, train, ahmp, ablation, ompl, before, shared.milestones)
    logger.info("%s: AHMP median %.2f ms, OMPL PRM median %.2f ms", workload.name,
                1e3 * statistics.median(r.time_s for r in ahmp), 1e3 * statistics.median(r.time_s for r in ompl))
    return res


# --- the value of the Bayesian network --------------------------------------------------------
@dataclass(frozen=True)
class DisturbanceExperimentOptions:
    """Options of :func:`disturbance_experiment`.

    Attributes:
        w_uncertainty: weight of the BN uncertainty in AHMP's search cost (BN on).
        train_legs: legs between random goals planned and executed in the training phase.
        train_executions: simulated executions recorded per training leg.
        calm_current: current speed (m/s) of the calm half of the training executions; the other
            half runs at the experiment's high current.
        test_legs: test legs (between random reachable goals, none of them trained).
        goal_tolerance: final tracking error (norm, joint space) allowed at the goal.
        control_rate_hz: sampling rate of the executed Ruckig trajectory.
        disturbance: the simulator's tracking-error model.
        trajectory: Ruckig time-parameterization options.
        ahmp: base AHMP options (``w_uncertainty`` is set from above).
    """

    w_uncertainty: float = 5.0
    train_legs: int = 20
    train_executions: int = 4
    calm_current: float = 0.05
    test_legs: int = 10
    goal_tolerance: float = 0.05
    control_rate_hz: float = 100.0
    disturbance: DisturbanceOptions = field(default_factory=DisturbanceOptions)
    trajectory: TrajectoryOptions = field(default_factory=TrajectoryOptions)
    ahmp: AHMPOptions = AHMP_BENCH_OPTIONS

    def __post_init__(self) -> None:
        if not (math.isfinite(self.w_uncertainty) and self.w_uncertainty > 0):
            raise OptionsError(f"w_uncertainty must be > 0 (BN on), got {self.w_uncertainty}")
        for name in ("train_legs", "test_legs", "train_executions"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < (0 if name == "train_legs" else 1):
                raise OptionsError(f"{name} must be a non-negative int (test_legs, train_executions >= 1), got {v!r}")
        for name in ("calm_current", "goal_tolerance", "control_rate_hz"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0) or (name != "calm_current" and v == 0):
                raise OptionsError(f"{name} must be a finite positive number, got {v!r}")


@dataclass
class DisturbanceResult:
    """Outcome of :func:`disturbance_experiment` (per test leg: path lengths, clearances and the
    number of successful executions of each planner)."""

    current_speed: float
    n_trials: int
    seed: int
    ahmp_successes: list[int]
    prm_successes: list[int]
    ahmp_lengths: list[float]
    prm_lengths: list[float]
    ahmp_clearances: list[float]
    prm_clearances: list[float]
    ahmp_sources: list[str | None]
    train_outcomes: int
    train_success_rate: float
    time_s: float
    details: dict[str, Any] = field(default_factory=dict)

    @property
    def ahmp_success_rate(self) -> float:
        """Successful executions / all executions of AHMP's (BN on) paths."""
        return sum(self.ahmp_successes) / (self.n_trials * len(self.ahmp_successes))

    @property
    def prm_success_rate(self) -> float:
        """Successful executions / all executions of PRM's shortest paths."""
        return sum(self.prm_successes) / (self.n_trials * len(self.prm_successes))

    @property
    def length_overhead(self) -> float:
        """Total AHMP path length over total shortest-path length, minus 1."""
        return sum(self.ahmp_lengths) / sum(self.prm_lengths) - 1.0

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary."""
        return {
            "current_speed": self.current_speed,
            "n_trials": self.n_trials,
            "seed": self.seed,
            "test_legs": len(self.ahmp_successes),
            "ahmp_success_rate": self.ahmp_success_rate,
            "prm_success_rate": self.prm_success_rate,
            "length_overhead": self.length_overhead,
            "length_ratio_median": float(np.median(np.array(self.ahmp_lengths) / np.array(self.prm_lengths))),
            "ahmp_min_clearance_median": float(np.median(self.ahmp_clearances)),
            "prm_min_clearance_median": float(np.median(self.prm_clearances)),
            "ahmp_sources": dict(Counter(s or "unsolved" for s in self.ahmp_sources)),
            "ahmp_successes": self.ahmp_successes,
            "prm_successes": self.prm_successes,
            "ahmp_lengths": self.ahmp_lengths,
            "prm_lengths": self.prm_lengths,
            "train_outcomes": self.train_outcomes,
            "train_success_rate": self.train_success_rate,
            "time_s": self.time_s,
            **self.details,
        }


def _execute(
    ctx: PlanningContext,
    sim: DisturbanceSimulator,
    path: np.ndarray,
    observation: Observation,
    opts: DisturbanceExperimentOptions,
    n: int,
) -> list[bool]:
    """Time-parameterize ``path`` (Ruckig) and execute it ``n`` times in the simulator."""
    robot = ctx.robot
    traj = time_parameterize(path, robot.joint_names, robot.velocity_limits, opts.trajectory,
                             position_limits=(robot.lower, robot.upper))
    times, pos, _, _ = traj.sample_uniform(opts.control_rate_hz)
    checker = ctx.checker

    def valid(q: np.ndarray) -> bool:
        return not checker.in_collision(q)

    return [sim.execute(times, pos, observation, valid, opts.goal_tolerance).success for _ in range(n)]


def bn_clearance_links(ctx: PlanningContext) -> tuple[str, ...] | None:
    """The links whose clearance the Bayesian network sees: the ``clearance`` group of the SRDF
    next to the robot's URDF (the shipped UVMS lists its arm links there), else every link."""
    from .srdf import read_group_links

    srdf = ctx.robot.urdf_path.with_suffix(".srdf")
    return read_group_links(srdf, "clearance", ctx.robot) if srdf.is_file() else None


def _min_clearance(ctx: PlanningContext, path: np.ndarray, step: float) -> float:
    """Smallest clearance (m) along ``path`` sampled every ``step`` in joint space."""
    best = math.inf
    for a, b in zip(path[:-1], path[1:], strict=True):
        k = max(1, int(math.ceil(np.linalg.norm(b - a) / step)))
        for t in np.linspace(0.0, 1.0, k + 1):
            best = min(best, float(ctx.checker.clearance(a + t * (b - a))))
    return best


def disturbance_experiment(
    ctx: PlanningContext,
    shared: SharedRoadmap,
    current_speed: float,
    n_trials: int,
    seed: int,
    *,
    home: np.ndarray | None = None,
    options: DisturbanceExperimentOptions | None = None,
) -> DisturbanceResult:
    """AHMP with the Bayesian network on vs PRM's shortest paths under a strong current.

    1. Training: AHMP with ``w_uncertainty > 0`` plans ``train_legs`` legs between random reachable
       goals; each path's Ruckig trajectory is executed ``train_executions`` times in the
       :class:`DisturbanceSimulator`, half at ``calm_current`` and half at ``current_speed``, and
       every outcome is recorded with :meth:`AHMP.record_outcome` (the CPDs learn).
    2. Test: with the high-current observation set, AHMP (BN on) and the ablation (HMS off,
       ``w_uncertainty = 0``: the roadmap's shortest paths) plan ``test_legs`` new legs; each path is
       executed ``n_trials`` times at ``current_speed``. Reported: both success rates, the length
       overhead of AHMP's paths and the clearances.
    """
    opts = options if options is not None else DisturbanceExperimentOptions()
    if not (math.isfinite(current_speed) and current_speed >= 0):
        raise OptionsError(f"current_speed must be finite and >= 0 m/s, got {current_speed}")
    if n_trials < 1:
        raise OptionsError(f"n_trials must be >= 1, got {n_trials}")
    t0 = time.perf_counter()
    home_q = home if home is not None else load_tank_goals()[0]
    rng = np.random.default_rng(seed)
    sim = DisturbanceSimulator(opts.disturbance, rng=rng)
    high = Observation(current_speed=current_speed)
    calm = Observation(current_speed=opts.calm_current)
    n_train, n_test = opts.train_legs, opts.test_legs
    points = sample_goals(ctx, n_train + n_test + 2, rng, roadmap=shared.roadmap, home=home_q,
                          min_separation=0.5)
    bn_opts = replace(opts.ahmp, w_uncertainty=opts.w_uncertainty, use_belief=True,
                      clearance_links=bn_clearance_links(ctx))
    planner = make_ahmp(ctx, shared, bn_opts)
    outcomes: list[bool] = []
    for i in range(n_train):
        s, g = points[i], points[i + 1]
        for k in range(opts.train_executions):
            obs = calm if k % 2 == 0 else high
            res = planner.query(s, g, observation=obs)
            if not res.solved or res.primitive_id is None or res.path is None:
                continue
            ok = _execute(ctx, sim, res.path, obs, opts, 1)[0]
            planner.record_outcome(res.primitive_id, ok, observation=obs)
            outcomes.append(ok)
    planner.set_observation(high)
    shortest = make_ablation(ctx, shared, opts.ahmp)
    step = ctx.options.motion_resolution * 5
    a_succ: list[int] = []
    p_succ: list[int] = []
    a_len: list[float] = []
    p_len: list[float] = []
    a_clear: list[float] = []
    p_clear: list[float] = []
    sources: list[str | None] = []
    skipped = 0
    for i in range(n_test):
        s, g = points[n_train + 1 + i], points[n_train + 2 + i]
        ra = planner.query(s, g, observation=high)
        rp = shortest.query(s, g, observation=high)
        if not (ra.solved and rp.solved) or ra.path is None or rp.path is None:
            skipped += 1
            logger.warning("disturbance experiment: test leg %d unsolved (AHMP %s, PRM %s)", i, ra.status, rp.status)
            continue
        a_succ.append(sum(_execute(ctx, sim, ra.path, high, opts, n_trials)))
        p_succ.append(sum(_execute(ctx, sim, rp.path, high, opts, n_trials)))
        a_len.append(ra.length)
        p_len.append(rp.length)
        a_clear.append(_min_clearance(ctx, ra.path, step))
        p_clear.append(_min_clearance(ctx, rp.path, step))
        sources.append(ra.source)
    if not a_succ:
        raise PlanningError("disturbance experiment: no test leg was solved by both planners")
    return DisturbanceResult(
        current_speed, n_trials, seed, a_succ, p_succ, a_len, p_len, a_clear, p_clear, sources,
        len(outcomes), (sum(outcomes) / len(outcomes)) if outcomes else math.nan,
        time.perf_counter() - t0,
        details={"skipped_legs": skipped, "w_uncertainty": opts.w_uncertainty,
                 "goal_tolerance": opts.goal_tolerance, "calm_current": opts.calm_current},
    )
