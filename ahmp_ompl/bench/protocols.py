"""The paper's three experiments, each run in one process: Fig. 6 timing, Table I path errors and
the disturbance experiment (Buchholz et al., IROS 2025, arXiv:2507.14099, Sec. IV).

**Fig. 6 protocol** (:func:`fig6_run`, one task per ``(max_samples, seed)``): OMPL's ``og.PRM``
grows a roadmap of ``max_samples`` milestones (seeded, deterministic; its construction time is
reported separately). The goal sequence is the paper's "virtual goal" protocol (``W2`` of
:mod:`ahmp_ompl.bench.workloads`): the HMS is trained on the 10 tank goals cycled ``train_cycles``
times (untimed, reported as training time), then ``max(goal_counts)`` new goals are drawn
0.3-0.5 rad (joint space) from the trained ones, visited in the same order; every leg starts at
the previous goal, the first at the last training goal. ONE sequence of ``max(goal_counts)`` goals
is planned per ``(max_samples, seed, planner)``, and the total time for ``n`` goals is the
cumulative time of its first ``n`` legs (prefix sums at 1, 5, 10, 20, 50). Planners:

* ``ompl_prm``: OMPL's PRM answering from the ``og.PRM`` that grew the roadmap (``clearQuery`` +
  ``solve`` per leg; OMPL's A* on its graph; it adds start and goal as milestones and grows the
  roadmap in a background thread until the query is solved);
* ``ahmp``: AHMP on the same roadmap after its HMS training phase
  (:data:`~ahmp_ompl.bench.problem.AHMP_BENCH_OPTIONS`); the training legs are timed and
  reported as their own row, not added to the sequence's time;
* ``astar``: AHMP's ablation (the HMS off: our A* on the same roadmap, same connections), no
  training;
* ``ompl_rrt`` / ``ompl_rrtconnect``: OMPL's RRT and RRTConnect with a **matching iteration
  budget**: per leg at most ``max_samples`` iterations, i.e. as many samples as the PRM drew for
  its roadmap. Both planners evaluate their termination condition once per iteration, so the
  budget is enforced by a termination condition that counts its own calls; a planner that has not
  solved the leg when the budget is spent fails the leg (its time still counts). A wall-time cap
  per leg (``tree_time_cap_s``) is a safety net only; hitting it is recorded.

All paths are the planners' own (not simplified) and every returned path is re-checked densely
(:meth:`~ahmp_ompl.space.PlanningContext.path_is_valid`); failures are counted. Before the timed
sequences, one untimed warm-up query (:func:`~ahmp_ompl.bench.planners.warm_up`) builds the lazy
search structures. AHMP, its ablation and OMPL's PRM take turns leg by leg, their order running
through the six permutations (:func:`~ahmp_ompl.bench.planners.interleaved_legs`), so that machine load hits them alike; the
tree planners run first, before OMPL's PRM grows its roadmap in a thread, so that their random
streams follow only deterministic OMPL work. OMPL's planners get
``ob.timedPlannerTerminationCondition`` (``solve(seconds)`` adds about 0.9 ms per call).

**Table I protocol** (:func:`table1_run`): one roadmap of ``table_samples``; ``table_tests`` tests of
``table_goals`` consecutive goals (new goals near the tank goals, a fresh AHMP trained on the tank
goals per test); the paths of OMPL's PRM, AHMP and OMPL's RRT (same iteration budget) are
time-parameterized with Ruckig (:func:`~ahmp_ompl.trajectory.time_parameterize`, default limits),
resampled at ``table_points`` points of normalized time ``s = t / T`` in [0, 1], and compared:
mean and standard deviation of the absolute joint error |q_PRM(s) - q_X(s)| over the revolute
(arm) joints, all samples and all legs of the test, in rad; the heave error (m) separately. RRT is
reported raw and shortcut (OMPL's ``PathSimplifier.simplifyMax``).

**Disturbance** (:func:`disturbance_run`, per current level): AHMP with the Bayesian network, AHMP
without it and PRM's shortest roadmap path are trained on the same legs, then plan the same test
legs, each path executed ``trials`` times at the level's current. ONE random-number scheme, common
random numbers: the goals come from ``rng([seed, 0])``; each trained planner's executions from a
fresh ``rng([seed, 1])``; on test leg i every planner's executions from a fresh
``rng([seed, 2, i])`` — the same noise stream for every planner on the same leg and trial, so the
paired comparison is fair.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from ompl import geometric as og

from ..belief import Observation
from ..errors import OptionsError
from ..ompl_state import array_to_path
from ..planner import AHMP, AHMPOptions
from ..roadmap import RoadmapOptions
from ..sim import (
    DisturbanceOptions,
    DisturbanceSimulator,
    ExecutionOptions,
    execute_path,
    path_min_clearance,
)
from ..trajectory import TrajectoryOptions, time_parameterize
from .config import BenchConfig, pos_int
from .planners import (
    TreePlanner,
    interleaved_legs,
    legs_of,
    run_ahmp_sequence,
    run_ompl_prm_sequence,
    warm_up,
)
from .problem import (
    AHMP_BENCH_OPTIONS,
    Problem,
    bn_clearance_links,
    build_problem,
    make_ablation,
    make_ahmp,
)
from .records import AHMP as AHMP_KEY
from .records import ASTAR, OMPL_PRM, OMPL_RRT, OMPL_RRTCONNECT, Leg, Source, path_digest
from .workloads import sample_goals, workload_w2

logger = logging.getLogger(__name__)

__all__ = [
    "DIST_BN",
    "DIST_NOBN",
    "DIST_PLANNERS",
    "DIST_PRM",
    "DIST_TITLES",
    "FIG6_PLANNERS",
    "DisturbanceProtocolOptions",
    "DisturbanceRun",
    "Fig6Run",
    "Table1Test",
    "bench_ahmp_options",
    "disturbance_options",
    "disturbance_run",
    "fig6_run",
    "table1_run",
]

#: The Fig. 6 planners, in plotting order (``astar``: AHMP's ablation, the HMS off).
FIG6_PLANNERS = (OMPL_PRM, AHMP_KEY, ASTAR, OMPL_RRT, OMPL_RRTCONNECT)
#: The disturbance experiment's arms.
DIST_BN, DIST_NOBN, DIST_PRM = "ahmp_bn", "ahmp_no_bn", "prm"
DIST_PLANNERS = (DIST_BN, DIST_NOBN, DIST_PRM)
DIST_TITLES = {DIST_BN: "AHMP with BN", DIST_NOBN: "AHMP without BN", DIST_PRM: "PRM (shortest)"}
#: Table I's pairs: PRM's trajectory against AHMP's, RRT's and RRT's after shortcutting.
TABLE1_PAIRS = ("prm_vs_ahmp", "prm_vs_rrt", "prm_vs_rrt_shortcut")
#: Table I's trajectories: stop at every waypoint, with the limits its measured results used.
TABLE_TRAJECTORY = TrajectoryOptions(mode="exact", max_acceleration=1.0, max_jerk=5.0)
#: Clearance sampling step of the disturbance paths, in motion resolutions: 5 x 0.02 rad finds the
#: minimum to well under the clearances that matter (cm) at a fifth of the cost of every step.
CLEARANCE_STEP_RESOLUTIONS = 5
#: Joint-space separation (rad) between the disturbance experiment's random goals, so that every
#: leg is a real motion.
DISTURBANCE_GOAL_SEPARATION = 0.5


def bench_ahmp_options(cfg: BenchConfig) -> AHMPOptions:
    """:data:`~ahmp_ompl.bench.problem.AHMP_BENCH_OPTIONS` with the configuration's ``connect_k``."""
    return replace(AHMP_BENCH_OPTIONS, connect_k=cfg.connect_k)


def _problem(cfg: BenchConfig, samples: int, seed: int) -> Problem:
    return build_problem(RoadmapOptions(max_samples=samples, seed=seed, k_neighbors=cfg.k_neighbors,
                                        connect_k=cfg.connect_k), robot=cfg.robot)


# --- Fig. 6 ---------------------------------------------------------------------------------------
@dataclass(frozen=True, kw_only=True)
class Fig6Run:
    """Every leg of the Fig. 6 sequence of one ``(max_samples, seed)``, for each planner."""

    samples: int
    seed: int
    build_time_s: float
    n_vertices: int
    n_edges: int
    n_components: int
    goals_digest: str
    train_time_s: float
    train_legs: int
    legs: dict[str, list[Leg]]
    ompl_milestones_before: int
    ompl_milestones_after: int
    task_time_s: float = 0.0


def _checked(problem: Problem, legs: list[Leg]) -> list[Leg]:
    """Legs with their paths re-checked densely, the waypoints dropped (the digest stays)."""
    return [(leg if leg.path is None else leg.checked(problem.ctx.path_is_valid(leg.path))).without_path()
            for leg in legs]


def fig6_run(cfg: BenchConfig, samples: int, seed: int) -> Fig6Run:
    """The Fig. 6 protocol for one roadmap size and seed (module docstring), in this process."""
    t_task = time.perf_counter()
    problem = _problem(cfg, samples, seed)
    ctx, shared, home, tank = problem.ctx, problem.shared, problem.home, problem.tank
    work = workload_w2(ctx, shared, home, tank, seed, train_cycles=cfg.train_cycles, radius=cfg.goal_radius,
                       rounds=math.ceil(cfg.n_goals / len(tank)))
    goals, start = work.goals[: cfg.n_goals], work.test_start
    legs: dict[str, list[Leg]] = {}
    # the tree planners first: their random streams then follow only deterministic OMPL work
    for kind in (OMPL_RRT, OMPL_RRTCONNECT):
        tree = TreePlanner(ctx, kind, samples, cfg.tree_time_cap_s)
        legs[kind] = [tree.leg(i, s, g).without_path() for i, (s, g) in enumerate(legs_of(start, goals))]
    warm_up(ctx, shared, home, tank[2])
    planner = make_ahmp(ctx, shared, bench_ahmp_options(cfg))
    ablation = make_ablation(ctx, shared, bench_ahmp_options(cfg))
    train = run_ahmp_sequence(planner, work.start, work.train_goals)
    before = shared.milestones
    ahmp, abl, prm = interleaved_legs(planner, ablation, shared, ctx, start, goals,
                                      time_limit=cfg.ompl_query_time_limit_s)
    legs[AHMP_KEY], legs[ASTAR], legs[OMPL_PRM] = (_checked(problem, x) for x in (ahmp, abl, prm))
    rm = shared.roadmap
    return Fig6Run(samples=samples, seed=seed, build_time_s=shared.build_time_s, n_vertices=rm.n_vertices,
                   n_edges=rm.n_edges, n_components=rm.n_components, goals_digest=path_digest(goals),
                   train_time_s=float(sum(r.time_s for r in train)), train_legs=len(train),
                   legs={p: legs[p] for p in FIG6_PLANNERS}, ompl_milestones_before=before,
                   ompl_milestones_after=shared.milestones, task_time_s=time.perf_counter() - t_task)


# --- Table I --------------------------------------------------------------------------------------
@dataclass(frozen=True, kw_only=True)
class Table1Test:
    """One Table I test: the per-pair errors (PRM vs AHMP, PRM vs RRT, PRM vs RRT shortcut)."""

    test: int
    samples: int
    seed: int
    legs: int
    pairs: dict[str, dict[str, float]]
    digests: dict[str, list[str]]
    task_time_s: float = 0.0


def _trajectory_samples(problem: Problem, path: np.ndarray, points: int) -> np.ndarray:
    """Ruckig trajectory of ``path`` sampled at ``points`` instants of normalized time in [0, 1]."""
    robot = problem.ctx.robot
    traj = time_parameterize(path, robot.joint_names, robot.velocity_limits, TABLE_TRAJECTORY,
                             position_limits=(robot.lower, robot.upper))
    pos, _, _ = traj.sample_times(np.linspace(0.0, traj.duration, points))
    return np.asarray(pos, dtype=float)


def _shortcut(problem: Problem, simplifier: og.PathSimplifier, path: np.ndarray | None) -> np.ndarray | None:
    """OMPL's ``simplifyMax`` of ``path``; the planner's own path if shortcutting grazed an obstacle."""
    if path is None:
        return None
    geo = array_to_path(problem.ctx.si, path)
    simplifier.simplifyMax(geo)
    short = problem.ctx.path_array(geo)
    return short if problem.ctx.path_is_valid(short) else path


def _pair_stats(errs: list[np.ndarray], heave: list[np.ndarray]) -> dict[str, float]:
    e = np.concatenate(errs) if errs else np.zeros(0)
    h = np.concatenate(heave) if heave else np.zeros(0)
    return {"legs": float(len(errs)), "mean": float(e.mean()) if e.size else math.nan,
            "std": float(e.std()) if e.size else math.nan, "heave_mean": float(h.mean()) if h.size else math.nan}


def _table1_test(problem: Problem, cfg: BenchConfig, seed: int, t: int, tree: TreePlanner,
                 simplifier: og.PathSimplifier) -> Table1Test:
    """Test ``t`` of Table I: a fresh AHMP trained on the tank goals, then ``table_goals`` legs."""
    t0 = time.perf_counter()
    ctx, shared, home, tank = problem.ctx, problem.shared, problem.home, problem.tank
    revolute = np.array([ctx.robot.joints[n].type != "prismatic" for n in ctx.robot.joint_names])
    goals = sample_goals(ctx, cfg.table_goals, np.random.default_rng([seed, t]), near=tank,
                         radius=cfg.goal_radius, roadmap=shared.roadmap, home=home)
    planner = make_ahmp(ctx, shared, bench_ahmp_options(cfg))
    train = np.tile(tank, (cfg.train_cycles, 1))
    run_ahmp_sequence(planner, home, train)
    errs: dict[str, list[np.ndarray]] = {p: [] for p in TABLE1_PAIRS}
    heave: dict[str, list[np.ndarray]] = {p: [] for p in TABLE1_PAIRS}
    digests: dict[str, list[str]] = {"ahmp": [], "rrt": [], "rrt_shortcut": [], "prm": []}
    for i, (s, g) in enumerate(legs_of(train[-1], goals)):
        prm_path = run_ompl_prm_sequence(shared, ctx, s, g[None, :], cfg.ompl_query_time_limit_s)[0].path
        ahmp_path = run_ahmp_sequence(planner, s, g[None, :])[0].path
        rrt_path = tree.leg(i, s, g).path
        short = _shortcut(problem, simplifier, rrt_path)
        for key, p in (("prm", prm_path), ("ahmp", ahmp_path), ("rrt", rrt_path), ("rrt_shortcut", short)):
            digests[key].append(path_digest(p))
        if prm_path is None:
            continue
        ref = _trajectory_samples(problem, prm_path, cfg.table_points)
        for pair, other in zip(TABLE1_PAIRS, (ahmp_path, rrt_path, short), strict=True):
            if other is None:
                continue
            diff = np.abs(ref - _trajectory_samples(problem, other, cfg.table_points))
            errs[pair].append(diff[:, revolute].ravel())
            heave[pair].append(diff[:, ~revolute].ravel())
    return Table1Test(test=t, samples=cfg.table_samples, seed=seed, legs=len(goals),
                      pairs={p: _pair_stats(errs[p], heave[p]) for p in TABLE1_PAIRS}, digests=digests,
                      task_time_s=time.perf_counter() - t0)


def table1_run(cfg: BenchConfig, seed: int) -> list[Table1Test]:
    """The Table I protocol (module docstring), in this process: one roadmap, ``table_tests``
    tests of ``table_goals`` consecutive goals each."""
    t_task = time.perf_counter()
    problem = _problem(cfg, cfg.table_samples, seed)
    tree = TreePlanner(problem.ctx, OMPL_RRT, cfg.table_samples, cfg.tree_time_cap_s)
    simplifier = og.PathSimplifier(problem.ctx.si)
    warm_up(problem.ctx, problem.shared, problem.home, problem.tank[2])
    out = [_table1_test(problem, cfg, seed, t, tree, simplifier) for t in range(cfg.table_tests)]
    logger.info("table I: %d tests in %.1f s", len(out), time.perf_counter() - t_task)
    return out


# --- disturbance ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class DisturbanceProtocolOptions:
    """Options of :func:`disturbance_run`.

    Attributes:
        w_uncertainty: weight of the BN uncertainty in the search cost of AHMP with BN (> 0).
        train_legs: legs between random goals planned and executed in the training phase (>= 0).
        train_executions: simulated executions recorded per training leg (>= 1), alternating
            calm and high current.
        calm_current: current speed (m/s) of the calm half of the training executions.
        test_legs: test legs (between random reachable goals, none of them trained) (>= 1).
        trials: executions of each test path at the level's current (>= 1).
        execution: how a path is executed (goal tolerance, control rate, Ruckig options).
        disturbance: the simulator's tracking-error model.
        ahmp: base AHMP options of the three arms.
    """

    w_uncertainty: float = 5.0
    train_legs: int = 20
    train_executions: int = 4
    calm_current: float = 0.05
    test_legs: int = 10
    trials: int = 30
    execution: ExecutionOptions = field(default_factory=ExecutionOptions)
    disturbance: DisturbanceOptions = field(default_factory=DisturbanceOptions)
    ahmp: AHMPOptions = AHMP_BENCH_OPTIONS

    def __post_init__(self) -> None:
        if not (math.isfinite(self.w_uncertainty) and self.w_uncertainty > 0):
            raise OptionsError(f"w_uncertainty must be > 0 (BN on), got {self.w_uncertainty}")
        pos_int("train_legs", self.train_legs, 0)
        for name in ("train_executions", "test_legs", "trials"):
            pos_int(name, getattr(self, name))
        if not (math.isfinite(self.calm_current) and self.calm_current >= 0):
            raise OptionsError(f"calm_current must be finite and >= 0 m/s, got {self.calm_current!r}")


def disturbance_options(cfg: BenchConfig) -> DisturbanceProtocolOptions:
    """The disturbance protocol's options of a benchmark configuration."""
    return DisturbanceProtocolOptions(ahmp=bench_ahmp_options(cfg), train_legs=cfg.disturbance_train_legs,
                                      train_executions=cfg.disturbance_train_executions,
                                      test_legs=cfg.disturbance_test_legs, trials=cfg.disturbance_trials)


@dataclass(frozen=True, kw_only=True)
class DisturbanceRun:
    """The disturbance experiment at one current level: per arm and solved test leg, the
    successful executions (of ``trials``), path length, minimum clearance, source and digest."""

    level: str
    current_speed: float
    samples: int
    seed: int
    trials: int
    successes: dict[str, list[int]]
    lengths: dict[str, list[float]]
    clearances: dict[str, list[float]]
    sources: dict[str, list[Source | None]]
    digests: dict[str, list[str]]
    train_outcomes: int
    skipped_legs: int
    task_time_s: float = 0.0

    def success_rate(self, planner: str) -> float:
        """Successful executions / executions of ``planner``'s test paths."""
        s = self.successes[planner]
        return sum(s) / (self.trials * len(s)) if s else math.nan

    def length_overhead(self, planner: str = DIST_BN) -> float:
        """Total path length of ``planner`` over PRM's shortest paths' total, minus 1."""
        return sum(self.lengths[planner]) / sum(self.lengths[DIST_PRM]) - 1.0

    def summary(self) -> dict[str, Any]:
        """JSON-ready per-arm summary (success rate, mean length, median clearance, sources)."""
        out: dict[str, Any] = {"level": self.level, "current_speed": self.current_speed, "trials": self.trials,
                               "seed": self.seed, "test_legs": len(self.successes[DIST_PRM]),
                               "skipped_legs": self.skipped_legs, "train_outcomes": self.train_outcomes,
                               "time_s": self.task_time_s}
        for p in DIST_PLANNERS:
            srcs = [s.value if s else "unsolved" for s in self.sources[p]]
            out[p] = {"success_rate": self.success_rate(p),
                      "length_mean": float(np.mean(self.lengths[p])) if self.lengths[p] else math.nan,
                      "length_overhead": self.length_overhead(p) if self.lengths[p] else math.nan,
                      "min_clearance_median": float(np.median(self.clearances[p])) if self.clearances[p] else math.nan,
                      "sources": {k: srcs.count(k) for k in sorted(set(srcs))}}
        return out


def _disturbance_arms(problem: Problem, opts: DisturbanceProtocolOptions) -> dict[str, AHMP]:
    base = opts.ahmp
    ctx, shared = problem.ctx, problem.shared
    return {
        DIST_BN: make_ahmp(ctx, shared, replace(base, w_uncertainty=opts.w_uncertainty, use_belief=True,
                                                 clearance_links=bn_clearance_links(ctx))),
        DIST_NOBN: make_ahmp(ctx, shared, replace(base, w_uncertainty=0.0, use_belief=False)),
        DIST_PRM: make_ablation(ctx, shared, base),
    }


def _train(problem: Problem, planner: AHMP, points: np.ndarray, seed: int, high: Observation,
           opts: DisturbanceProtocolOptions) -> int:
    """The training phase of one arm: executions alternate calm and ``high`` current, each outcome
    recorded in the planner's network; the number of recorded outcomes."""
    calm = Observation(current_speed=opts.calm_current)
    sim = DisturbanceSimulator(opts.disturbance, rng=np.random.default_rng([seed, 1]))
    recorded = 0
    for i in range(opts.train_legs):
        s, g = points[i], points[i + 1]
        for k in range(opts.train_executions):
            obs = calm if k % 2 == 0 else high
            res = planner.query(s, g, observation=obs)
            if not res.solved or res.primitive_id is None or res.path is None:
                continue
            ok = execute_path(problem.ctx, sim, res.path, obs, 1, opts.execution)[0].success
            planner.record_outcome(res.primitive_id, ok, observation=obs)
            recorded += 1
    planner.set_observation(high)
    return recorded


def disturbance_run(problem: Problem, level: str, current: float, seed: int,
                    options: DisturbanceProtocolOptions | None = None) -> DisturbanceRun:
    """The disturbance experiment at one current level (module docstring) on ``problem``."""
    opts = options if options is not None else DisturbanceProtocolOptions()
    if not (math.isfinite(current) and current >= 0):
        raise OptionsError(f"current must be finite and >= 0 m/s, got {current}")
    t_task = time.perf_counter()
    ctx = problem.ctx
    n_train = opts.train_legs
    points = sample_goals(ctx, n_train + opts.test_legs + 2, np.random.default_rng([seed, 0]),
                          roadmap=problem.shared.roadmap, home=problem.home,
                          min_separation=DISTURBANCE_GOAL_SEPARATION)
    high = Observation(current_speed=current)
    arms = _disturbance_arms(problem, opts)
    outcomes = _train(problem, arms[DIST_BN], points, seed, high, opts)  # the BN arm's are reported
    _train(problem, arms[DIST_NOBN], points, seed, high, opts)  # same legs, same noise; PRM does not learn
    step = ctx.options.motion_resolution * CLEARANCE_STEP_RESOLUTIONS
    cols: dict[str, dict[str, list[Any]]] = {k: {p: [] for p in DIST_PLANNERS}
                                             for k in ("succ", "len", "clear", "src", "dig")}
    skipped = 0
    for i in range(opts.test_legs):
        s, g = points[n_train + 1 + i], points[n_train + 2 + i]
        answers = {p: arms[p].query(s, g, observation=high) for p in DIST_PLANNERS}
        if not all(r.solved and r.path is not None for r in answers.values()):
            skipped += 1
            logger.warning("disturbance %s: test leg %d unsolved by one of the planners", level, i)
            continue
        for p, r in answers.items():
            assert r.path is not None
            sim = DisturbanceSimulator(opts.disturbance, rng=np.random.default_rng([seed, 2, i]))
            cols["succ"][p].append(sum(o.success for o in execute_path(ctx, sim, r.path, high, opts.trials, opts.execution)))
            cols["len"][p].append(float(r.length))
            cols["clear"][p].append(float(path_min_clearance(ctx, r.path, step)))
            cols["src"][p].append(None if r.source is None else Source(r.source))
            cols["dig"][p].append(path_digest(r.path))
    if skipped == opts.test_legs:
        logger.warning("disturbance %s: no test leg was solved by every planner", level)
    return DisturbanceRun(level=level, current_speed=float(current), samples=problem.shared.options.max_samples,
                          seed=seed, trials=opts.trials, successes=cols["succ"], lengths=cols["len"],
                          clearances=cols["clear"], sources=cols["src"], digests=cols["dig"],
                          train_outcomes=outcomes, skipped_legs=skipped, task_time_s=time.perf_counter() - t_task)


def disturbance_task(cfg: BenchConfig, level: str, current: float, seed: int) -> DisturbanceRun:
    """The disturbance experiment of a benchmark task: its own roadmap of ``disturbance_samples``."""
    t0 = time.perf_counter()
    problem = _problem(cfg, cfg.disturbance_samples, seed)
    run = disturbance_run(problem, level, current, seed, disturbance_options(cfg))
    return replace(run, task_time_s=time.perf_counter() - t0)
