"""Benchmark harness: the paper's experiments against OMPL's planners, in OMPL's log format.

Reproduces the experiments of Buchholz, Carlucho, Grimaldi, Koskinopoulou, Petillot,
"Context-Aware Behavior Learning with Heuristic Motion Memory for Underwater Manipulation"
(IROS 2025, arXiv:2507.14099), Sec. IV, on the shipped UVMS (BlueROV2 Heavy + Alpha 5) in the test
tank, with the building blocks of :mod:`ahmp_ompl.experiments`. ``ahmp bench --config paper|smoke``
and ``scripts/reproduce_paper.py`` run it.

**Fig. 6 protocol** (:func:`fig6_run`, one task per ``(max_samples, seed)``): OMPL's ``og.PRM``
grows a roadmap of ``max_samples`` milestones (seeded, deterministic; its construction time is
reported separately). The goal sequence is the paper's "virtual goal" protocol (``W2`` of
:mod:`ahmp_ompl.experiments`): the HMS is trained on the 10 tank goals cycled ``train_cycles``
times (untimed, reported as training time), then ``max(goal_counts)`` new goals are drawn
0.3-0.5 rad (joint space) from the trained ones, visited in the same order; every leg starts at
the previous goal, the first at the last training goal. ONE sequence of ``max(goal_counts)`` goals
is planned per ``(max_samples, seed, planner)``, and the total time for ``n`` goals is the
cumulative time of its first ``n`` legs (prefix sums at 1, 5, 10, 20, 50). Planners:

* ``ompl_prm``: OMPL's PRM answering from the ``og.PRM`` that grew the roadmap (``clearQuery`` +
  ``solve`` per leg; OMPL's A* on its graph; it adds start and goal as milestones and grows the
  roadmap in a background thread until the query is solved);
* ``ahmp``: AHMP on the same roadmap after its HMS training phase
  (:data:`~ahmp_ompl.experiments.AHMP_BENCH_OPTIONS`);
* ``ompl_rrt`` / ``ompl_rrtconnect``: OMPL's RRT and RRTConnect with a **matching iteration
  budget**: per leg at most ``max_samples`` iterations, i.e. as many samples as the PRM drew for
  its roadmap. Both planners evaluate their termination condition once per iteration, so the
  budget is enforced by a termination condition that counts its own calls; a planner that has not
  solved the leg when the budget is spent fails the leg (its time still counts). A wall-time cap
  per leg (``tree_time_cap_s``) is a safety net only; hitting it is recorded.

All paths are the planners' own (not simplified) and every returned path is re-checked densely
(:meth:`~ahmp_ompl.space.PlanningContext.path_is_valid`); failures are counted. Before the timed
sequences, one untimed warm-up query (:func:`~ahmp_ompl.experiments.warm_up`) builds the lazy
search structures. Timed blocks run one planner after another within the task.

**Table I protocol** (:func:`table1_run`): one roadmap of ``table_samples``; ``table_tests`` tests of
``table_goals`` consecutive goals (new goals near the tank goals, a fresh AHMP trained on the tank
goals per test); the paths of OMPL's PRM, AHMP and OMPL's RRT (same iteration budget) are
time-parameterized with Ruckig (:func:`~ahmp_ompl.trajectory.time_parameterize`, default limits),
resampled at ``table_points`` points of normalized time ``s = t / T`` in [0, 1], and compared:
mean and standard deviation of the absolute joint error |q_PRM(s) - q_X(s)| over the revolute
(arm) joints, all samples and all legs of the test, in rad; the heave error (m) separately. RRT is
reported raw and shortcut (OMPL's ``PathSimplifier.simplifyMax``).

**Disturbance experiment** (:func:`disturbance_run`, one task per current level): AHMP with the
Bayesian network (``w_uncertainty > 0``, ``use_belief``), AHMP without it (``use_belief=False``,
``w_uncertainty=0``: the HMS on path length) and PRM (the roadmap's shortest path: A* with the HMS
off, as PRM + A* answers on a fixed roadmap) are trained on the same random legs (each path's
Ruckig trajectory executed in the :class:`~ahmp_ompl.belief.DisturbanceSimulator`, half at calm
current and half at the level's current, every outcome recorded), then plan the same test legs;
each path is executed ``disturbance_trials`` times at the level's current with the same random
stream for the three planners (common random numbers). Reported: success rate, mean path length,
median minimum clearance.

**Determinism.** Every task runs in a fresh process (``spawn``, one task per process) that seeds
OMPL's RNG from the task key before any OMPL object exists, and builds its own problem; roadmaps
and goals come from numpy generators seeded from ``--seed``. So the results do not depend on
``--jobs``. The one exception is OMPL's PRM query: its background roadmap growth races the
solution check, so its milestone count (and, in principle, its path) depends on thread timing; it
is excluded from :func:`deterministic_view`. Timings depend on the machine and its load.

**Outputs** (:func:`write_outputs`): ``results.csv`` (Fig. 6, one row per planner, max_samples,
seed and goal count), ``legs.csv``, ``table1.csv``, ``disturbance.csv``, ``results.json``, OMPL
benchmark logs ``ompl_logs/*.log`` (one experiment per max_samples and goal count, the grammar of
``ompl::tools::Benchmark``; Planner Arena reads them), ``benchmark.db`` (those logs loaded with
``ompl.tools.readBenchmarkLog``), ``fig6.png``, ``disturbance.png`` and ``summary.md``.
"""

from __future__ import annotations

import atexit
import contextlib
import csv
import gc
import hashlib
import io
import json
import logging
import math
import multiprocessing as mp
import os
import pickle
import platform
import socket
import sys
import time
import zlib
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass, field, replace
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InputError, OptionsError
from .jsonutil import jsonable

logger = logging.getLogger(__name__)

__all__ = [
    "CONFIGS",
    "FIG6_PLANNERS",
    "LEGS_COLUMNS",
    "PAPER",
    "RESULTS_COLUMNS",
    "SMOKE",
    "BenchConfig",
    "BenchLeg",
    "BenchResult",
    "DisturbanceRun",
    "Fig6Run",
    "Table1Test",
    "Task",
    "deterministic_view",
    "disturbance_run",
    "fig6_rows",
    "fig6_run",
    "format_ompl_log",
    "get_config",
    "load_logs_into_sqlite",
    "load_result",
    "results_markdown",
    "make_tasks",
    "run_bench",
    "run_task",
    "table1_run",
    "write_outputs",
    "write_results_doc",
]

# --- the paper's numbers (shared/DESIGN.md, "What the paper claims") ------------------------
#: PRM + A* total time of the multi-goal sequence at 5k and 30k samples, AHMP's at 30k (s).
PAPER_PRM_5K_S, PAPER_PRM_30K_S, PAPER_AHMP_30K_S = 0.1613, 5.6457, 2.2045
#: The headline ratio PRM / AHMP at 30k samples (5.6457 / 2.2045).
PAPER_RATIO_30K = 2.56
#: Table I: mean absolute joint error over 10 goals (rad), PRM vs AHMP and PRM vs RRT.
PAPER_TABLE1_AHMP = (0.28, 0.39)
PAPER_TABLE1_RRT = (0.47, 0.55)

# --- planners ---------------------------------------------------------------------------------
PRM_KEY, AHMP_KEY, RRT_KEY, RRTC_KEY = "ompl_prm", "ahmp", "ompl_rrt", "ompl_rrtconnect"
#: The Fig. 6 planners, in plotting order.
FIG6_PLANNERS = (PRM_KEY, AHMP_KEY, RRT_KEY, RRTC_KEY)
PLANNER_TITLES = {PRM_KEY: "OMPL PRM + A*", AHMP_KEY: "AHMP", RRT_KEY: "OMPL RRT", RRTC_KEY: "OMPL RRTConnect"}
#: Planner names in the OMPL logs (``ompl::tools::Benchmark`` writes ``geometric_<name>``).
OMPL_LOG_NAMES = {PRM_KEY: "geometric_PRM", AHMP_KEY: "AHMP", RRT_KEY: "geometric_RRT", RRTC_KEY: "geometric_RRTConnect"}
#: Disturbance planners.
DIST_BN, DIST_NOBN, DIST_PRM = "ahmp_bn", "ahmp_no_bn", "prm"
DIST_PLANNERS = (DIST_BN, DIST_NOBN, DIST_PRM)
DIST_TITLES = {DIST_BN: "AHMP with BN", DIST_NOBN: "AHMP without BN", DIST_PRM: "PRM (shortest)"}

# --- named constants --------------------------------------------------------------------------
#: Decimals kept when hashing a path for the determinism comparison (float64 round-off is 1e-16).
DIGEST_DECIMALS = 10
#: OMPL's status enum line as ``ompl::tools::Benchmark`` writes it (value 6 = exact solution).
OMPL_STATUS_ENUM = ("status|Unknown status|Invalid start|Invalid goal|Unrecognized goal type|Timeout|"
                    "Approximate solution|Exact solution|Crash|Unknown status|Unknown status")
OMPL_STATUS_EXACT, OMPL_STATUS_TIMEOUT = 6, 4
#: Memory limit written into the logs (MB per run): informational, nothing enforces it.
OMPL_LOG_MEMORY_MB = 4096
#: File in which :func:`write_outputs` pickles the whole result (re-write with ``--rewrite``).
RESULT_PICKLE = "bench_result.pkl"
#: Seconds between progress polls of the pool.
POLL_S = 0.25
#: Columns of results.csv (Fig. 6; one row per planner, max_samples, seed and goal count).
RESULTS_COLUMNS = (
    "protocol", "planner", "max_samples", "seed", "goals", "time_s", "legs_solved", "success",
    "path_length", "expansions", "iterations", "roadmap_build_s", "roadmap_vertices", "roadmap_edges",
    "train_time_s", "ompl_milestones", "invalid_paths",
)
#: Columns of legs.csv (every Fig. 6 leg).
LEGS_COLUMNS = ("planner", "max_samples", "seed", "leg", "time_s", "solved", "length", "source",
                "expansions", "iterations", "milestones", "capped", "path_digest")
TABLE1_COLUMNS = ("test", "pair", "legs", "error_mean_rad", "error_std_rad", "heave_error_mean_m",
                  "paper_low_rad", "paper_high_rad")
DIST_COLUMNS = ("level", "current_speed", "planner", "legs", "trials", "success_rate", "path_length_mean",
                "min_clearance_median", "train_outcomes", "sources")


# --- configuration ----------------------------------------------------------------------------
def _pos_int(name: str, v: object, minimum: int = 1) -> None:
    if isinstance(v, bool) or not isinstance(v, int) or v < minimum:
        raise OptionsError(f"BenchConfig.{name} must be an int >= {minimum}, got {v!r}")


def _pos_float(name: str, v: object) -> None:
    if isinstance(v, bool) or not isinstance(v, int | float) or not (math.isfinite(v) and v > 0):
        raise OptionsError(f"BenchConfig.{name} must be a finite number > 0, got {v!r}")


@dataclass(frozen=True)
class BenchConfig:
    """One benchmark configuration (all validated; see the module docstring for the protocols).

    Attributes:
        name: ``paper``, ``smoke`` or a user name.
        samples: Fig. 6 roadmap sizes (milestones).
        goal_counts: Fig. 6 prefixes of the goal sequence (its length is the largest).
        seeds: seeded runs per roadmap size (seeds ``--seed`` .. ``--seed + seeds - 1``).
        seeds_at: reductions ``((max_samples, seeds), ...)`` overriding ``seeds`` for a size.
        train_cycles: cycles of the 10 tank goals in AHMP's training phase.
        goal_radius: (min, max) joint-space distance of the test goals from the trained ones.
        k_neighbors: PRM's k (OMPL default 10).
        connect_k: roadmap vertices tried when AHMP connects a start or goal.
        ompl_query_time_limit_s: budget of one OMPL PRM query.
        tree_time_cap_s: wall-time safety cap of one RRT / RRTConnect leg (the iteration budget
            is what limits them).
        table_samples, table_tests, table_goals, table_points: Table I roadmap size, number of
            tests, goals per test, samples of normalized time.
        disturbance_samples: roadmap size of the disturbance experiment.
        currents: ``((level, m/s), ...)`` current levels; the BN bins are < 0.15, < 0.35, >= 0.35.
        disturbance_train_legs, disturbance_train_executions, disturbance_test_legs,
        disturbance_trials: training legs, executions per training leg, test legs, executions
            per test path.
    """

    name: str
    samples: tuple[int, ...] = (1000, 5000, 10000, 30000)
    goal_counts: tuple[int, ...] = (1, 5, 10, 20, 50)
    seeds: int = 5
    seeds_at: tuple[tuple[int, int], ...] = ()
    train_cycles: int = 2
    goal_radius: tuple[float, float] = (0.3, 0.5)
    k_neighbors: int = 10
    connect_k: int = 5
    ompl_query_time_limit_s: float = 10.0
    tree_time_cap_s: float = 10.0
    table_samples: int = 10000
    table_tests: int = 5
    table_goals: int = 10
    table_points: int = 101
    disturbance_samples: int = 5000
    currents: tuple[tuple[str, float], ...] = (("low", 0.1), ("medium", 0.25), ("high", 0.6))
    disturbance_train_legs: int = 20
    disturbance_train_executions: int = 4
    disturbance_test_legs: int = 20
    disturbance_trials: int = 30

    def __post_init__(self) -> None:
        if not self.name or not isinstance(self.name, str):
            raise OptionsError("BenchConfig.name must be a non-empty string")
        for name in ("samples", "goal_counts"):
            vals = getattr(self, name)
            if not vals or any(isinstance(v, bool) or not isinstance(v, int) or v < 1 for v in vals):
                raise OptionsError(f"BenchConfig.{name} must be a non-empty tuple of ints >= 1, got {vals!r}")
            if list(vals) != sorted(set(vals)):
                raise OptionsError(f"BenchConfig.{name} must be strictly increasing, got {vals!r}")
        for name in ("seeds", "train_cycles", "k_neighbors", "connect_k", "table_samples", "table_tests",
                     "table_goals", "disturbance_samples", "disturbance_train_executions",
                     "disturbance_test_legs", "disturbance_trials"):
            _pos_int(name, getattr(self, name))
        _pos_int("table_points", self.table_points, 2)
        _pos_int("disturbance_train_legs", self.disturbance_train_legs, 0)
        for name in ("ompl_query_time_limit_s", "tree_time_cap_s"):
            _pos_float(name, getattr(self, name))
        lo, hi = self.goal_radius
        if not (0 <= lo <= hi and hi > 0 and math.isfinite(hi)):
            raise OptionsError(f"BenchConfig.goal_radius must satisfy 0 <= min <= max, max > 0; got {self.goal_radius!r}")
        for s, n in self.seeds_at:
            if s not in self.samples:
                raise OptionsError(f"BenchConfig.seeds_at names {s} samples; sizes are {self.samples}")
            _pos_int("seeds_at seeds", n)
        if not self.currents:
            raise OptionsError("BenchConfig.currents must name at least one level")
        levels = [lv for lv, _ in self.currents]
        if len(set(levels)) != len(levels):
            raise OptionsError(f"BenchConfig.currents: duplicate level names {levels}")
        for lv, c in self.currents:
            if not (isinstance(c, int | float) and math.isfinite(c) and c >= 0):
                raise OptionsError(f"BenchConfig.currents: level {lv!r} needs a current >= 0 m/s, got {c!r}")

    def seeds_for(self, samples: int) -> int:
        """Seeded runs at roadmap size ``samples`` (``seeds`` unless reduced by ``seeds_at``)."""
        return dict(self.seeds_at).get(samples, self.seeds)

    @property
    def n_goals(self) -> int:
        """Length of the Fig. 6 goal sequence."""
        return self.goal_counts[-1]


#: The full protocol of the paper (about 6 minutes of work per core on this machine's 2 cores at
#: no other load, see docs/results.md).
PAPER = BenchConfig("paper")
#: A small version for CI (well under 90 s with 2 jobs): 1k samples, goal counts 1 / 5, 2 seeds,
#: a small Table I and disturbance run.
SMOKE = BenchConfig(
    "smoke", samples=(1000,), goal_counts=(1, 5), seeds=2, table_samples=1000, table_tests=2,
    table_goals=5, table_points=51, disturbance_samples=1000, disturbance_train_legs=4,
    disturbance_train_executions=2, disturbance_test_legs=4, disturbance_trials=5,
)
CONFIGS: dict[str, BenchConfig] = {c.name: c for c in (PAPER, SMOKE)}


def get_config(name: str) -> BenchConfig:
    """A named configuration (:data:`CONFIGS`)."""
    try:
        return CONFIGS[name]
    except KeyError:
        raise InputError(f"unknown bench config {name!r}; available: {', '.join(CONFIGS)}") from None


# --- records ------------------------------------------------------------------------------------
def path_digest(path: np.ndarray | None) -> str:
    """Short hash of a path's waypoints (rounded to :data:`DIGEST_DECIMALS`); ``""`` for none."""
    if path is None:
        return ""
    arr = np.ascontiguousarray(np.round(np.asarray(path, dtype=np.float64), DIGEST_DECIMALS))
    return hashlib.sha1(arr.tobytes()).hexdigest()[:16]


@dataclass(frozen=True)
class BenchLeg:
    """One planned leg of a goal sequence.

    Attributes:
        planner: a :data:`FIG6_PLANNERS` label.
        index: leg index (leg i starts at goal i-1).
        time_s: wall time of the query (OMPL: clear + set start/goal + solve).
        solved: an exact solution was returned.
        length: joint-space path length (``inf`` when unsolved).
        source: AHMP's leg source (reuse / direct / highway / search), else ``None``.
        expansions: AHMP's A* expansions, else ``None``.
        iterations: RRT / RRTConnect iterations used, else ``None``.
        milestones: OMPL PRM's milestone count after the query, else ``None``.
        capped: the wall-time safety cap stopped the tree planner.
        digest: :func:`path_digest` of the path.
        valid: the path passed the dense re-check (``True`` when unsolved).
    """

    planner: str
    index: int
    time_s: float
    solved: bool
    length: float
    source: str | None = None
    expansions: int | None = None
    iterations: int | None = None
    milestones: int | None = None
    capped: bool = False
    digest: str = ""
    valid: bool = True


@dataclass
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
    legs: dict[str, list[BenchLeg]]
    ompl_milestones_before: int
    ompl_milestones_after: int
    task_time_s: float = 0.0


@dataclass
class Table1Test:
    """One Table I test: the per-pair errors (PRM vs AHMP, PRM vs RRT, PRM vs RRT shortcut)."""

    test: int
    samples: int
    seed: int
    legs: int
    pairs: dict[str, dict[str, float]]
    digests: dict[str, list[str]]
    task_time_s: float = 0.0


@dataclass
class DisturbanceRun:
    """The disturbance experiment at one current level."""

    level: str
    current_speed: float
    samples: int
    seed: int
    trials: int
    successes: dict[str, list[int]]
    lengths: dict[str, list[float]]
    clearances: dict[str, list[float]]
    sources: dict[str, list[str | None]]
    digests: dict[str, list[str]]
    train_outcomes: int
    skipped_legs: int
    task_time_s: float = 0.0

    def success_rate(self, planner: str) -> float:
        """Successful executions / executions of ``planner``'s test paths."""
        s = self.successes[planner]
        return sum(s) / (self.trials * len(s)) if s else math.nan


# --- tasks ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Task:
    """One independent unit of work for the pool (a fresh process each).

    Attributes:
        kind: ``fig6``, ``table1`` or ``disturbance``.
        seed: roadmap / goal seed.
        samples: roadmap size.
        level: current level name (disturbance).
        current: current speed, m/s (disturbance).
    """

    kind: str
    seed: int
    samples: int
    level: str = ""
    current: float = 0.0

    @property
    def key(self) -> str:
        """Stable name of the task (also the seed of OMPL's RNG in its process)."""
        if self.kind == "disturbance":
            return f"disturbance/{self.level}/samples={self.samples}/seed={self.seed}"
        return f"{self.kind}/samples={self.samples}/seed={self.seed}"

    @property
    def ompl_seed(self) -> int:
        """Seed of OMPL's global RNG in the task's process (derived from :attr:`key`)."""
        return zlib.crc32(self.key.encode()) & 0x7FFFFFFF

    @property
    def weight(self) -> float:
        """Rough relative cost (milestones to grow), for longest-first scheduling."""
        return float(self.samples)


def make_tasks(cfg: BenchConfig, seed: int) -> list[Task]:
    """The tasks of a configuration, longest first (so two workers finish together)."""
    tasks = [Task("fig6", seed + r, s) for s in cfg.samples for r in range(cfg.seeds_for(s))]
    tasks.append(Task("table1", seed, cfg.table_samples))
    tasks.extend(Task("disturbance", seed, cfg.disturbance_samples, lv, float(c)) for lv, c in cfg.currents)
    return sorted(tasks, key=lambda t: -t.weight)


# --- shared helpers ----------------------------------------------------------------------------------
def _problem(samples: int, seed: int, cfg: BenchConfig) -> tuple[Any, Any, np.ndarray, np.ndarray]:
    from . import experiments as ex
    from .roadmap import RoadmapOptions

    ctx = ex.load_uvms_problem()
    home, tank = ex.load_tank_goals()
    shared = ex.SharedRoadmap.build(
        ctx, RoadmapOptions(max_samples=samples, seed=seed, k_neighbors=cfg.k_neighbors, connect_k=cfg.connect_k))
    # the roadmap's search lists live for the whole task: keep them out of the cyclic collector
    gc.collect()
    gc.freeze()
    return ctx, shared, home, tank


def _ahmp_options(cfg: BenchConfig) -> Any:
    from .experiments import AHMP_BENCH_OPTIONS

    return replace(AHMP_BENCH_OPTIONS, connect_k=cfg.connect_k, k_neighbors=cfg.k_neighbors)


def _from_record(ctx: Any, rec: Any, planner: str) -> BenchLeg:
    valid = True if rec.path is None else bool(ctx.path_is_valid(rec.path))
    return BenchLeg(planner, rec.index, rec.time_s, bool(rec.solved), float(rec.length), rec.source,
                    rec.expansions if planner == AHMP_KEY else None, None, rec.milestones, False,
                    path_digest(rec.path), valid)


class _TreePlanner:
    """OMPL's RRT or RRTConnect answering legs under an iteration budget (see module docstring).

    One planner instance is reused (``clear`` per leg), so its random stream is one sequence."""

    def __init__(self, ctx: Any, kind: str, budget: int, time_cap_s: float) -> None:
        from ompl import geometric as og

        self.ctx = ctx
        self.planner = og.RRT(ctx.si) if kind == RRT_KEY else og.RRTConnect(ctx.si)
        self.setup = og.SimpleSetup(ctx.si)
        self.setup.setPlanner(self.planner)
        self.label = kind
        self.budget = int(budget)
        self.time_cap_s = float(time_cap_s)

    def leg(self, index: int, start: np.ndarray, goal: np.ndarray) -> tuple[BenchLeg, np.ndarray | None]:
        from ompl import base as ob

        ctx, ss = self.ctx, self.setup
        calls = [0]
        capped = [False]
        s_state, g_state = ctx.state(start), ctx.state(goal)
        t0 = time.perf_counter()
        deadline = t0 + self.time_cap_s

        def stop() -> bool:
            calls[0] += 1
            if calls[0] > self.budget:
                return True
            if time.perf_counter() > deadline:
                capped[0] = True
                return True
            return False

        self.planner.clear()
        ss.getProblemDefinition().clearSolutionPaths()
        ss.setStartAndGoalStates(s_state, g_state)
        ss.solve(ob.PlannerTerminationCondition(stop))
        wall = time.perf_counter() - t0
        path = ctx.path_array(ss.getSolutionPath()) if ss.haveExactSolutionPath() else None
        from .space import path_length

        length = path_length(path) if path is not None else math.inf
        valid = True if path is None else bool(ctx.path_is_valid(path))
        iters = min(calls[0], self.budget)
        return BenchLeg(self.label, index, wall, path is not None, length, iterations=iters, capped=capped[0],
                        digest=path_digest(path), valid=valid), path


def _legs(start: np.ndarray, goals: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    starts = [np.asarray(start, dtype=float), *np.asarray(goals, dtype=float)[:-1]]
    return list(zip(starts, np.asarray(goals, dtype=float), strict=True))


# --- Fig. 6 ---------------------------------------------------------------------------------------------
def fig6_run(cfg: BenchConfig, samples: int, seed: int) -> Fig6Run:
    """The Fig. 6 protocol for one roadmap size and seed (module docstring), in this process."""
    from . import experiments as ex

    t_task = time.perf_counter()
    ctx, shared, home, tank = _problem(samples, seed, cfg)
    rounds = math.ceil(cfg.n_goals / len(tank))
    work = ex.workload_w2(ctx, shared, home, tank, seed, train_cycles=cfg.train_cycles,
                          radius=cfg.goal_radius, rounds=rounds)
    goals = work.goals[: cfg.n_goals]
    start = work.test_start
    legs: dict[str, list[BenchLeg]] = {}
    # the tree planners first: their random streams then follow only deterministic OMPL work
    for kind in (RRT_KEY, RRTC_KEY):
        tree = _TreePlanner(ctx, kind, samples, cfg.tree_time_cap_s)
        legs[kind] = [tree.leg(i, s, g)[0] for i, (s, g) in enumerate(_legs(start, goals))]
    ex.warm_up(ctx, shared, home, tank[2])
    planner = ex.make_ahmp(ctx, shared, _ahmp_options(cfg))
    train = ex.run_ahmp_sequence(planner, work.start, work.train_goals)
    legs[AHMP_KEY] = [_from_record(ctx, r, AHMP_KEY) for r in ex.run_ahmp_sequence(planner, start, goals)]
    before = shared.milestones
    prm = ex.run_ompl_prm_sequence(shared, ctx, start, goals, cfg.ompl_query_time_limit_s)
    legs[PRM_KEY] = [_from_record(ctx, r, PRM_KEY) for r in prm]
    rm = shared.roadmap
    return Fig6Run(samples, seed, shared.build_time_s, rm.n_vertices, rm.n_edges, rm.n_components,
                   path_digest(goals), float(sum(r.time_s for r in train)), len(train),
                   {p: legs[p] for p in FIG6_PLANNERS}, before, shared.milestones,
                   time.perf_counter() - t_task)


def fig6_rows(runs: Sequence[Fig6Run], cfg: BenchConfig) -> list[dict[str, Any]]:
    """results.csv rows: per run, planner and goal count, the cumulative time of the first
    ``goals`` legs and what those legs achieved."""
    rows: list[dict[str, Any]] = []
    for run in sorted(runs, key=lambda r: (r.samples, r.seed)):
        for planner in FIG6_PLANNERS:
            legs = run.legs[planner]
            for n in cfg.goal_counts:
                pre = legs[:n]
                solved = [leg for leg in pre if leg.solved]
                exp = [leg.expansions for leg in pre if leg.expansions is not None]
                its = [leg.iterations for leg in pre if leg.iterations is not None]
                rows.append({
                    "protocol": "fig6",
                    "planner": planner,
                    "max_samples": run.samples,
                    "seed": run.seed,
                    "goals": n,
                    "time_s": float(sum(leg.time_s for leg in pre)),
                    "legs_solved": len(solved),
                    "success": len(solved) == len(pre),
                    "path_length": float(sum(leg.length for leg in solved)),
                    "expansions": int(sum(exp)) if exp else "",
                    "iterations": int(sum(its)) if its else "",
                    "roadmap_build_s": run.build_time_s,
                    "roadmap_vertices": run.n_vertices,
                    "roadmap_edges": run.n_edges,
                    "train_time_s": run.train_time_s if planner == AHMP_KEY else "",
                    "ompl_milestones": pre[-1].milestones if planner == PRM_KEY and pre else "",
                    "invalid_paths": sum(not leg.valid for leg in pre),
                })
    return rows


# --- Table I --------------------------------------------------------------------------------------------
def _trajectory_samples(ctx: Any, path: np.ndarray, points: int) -> np.ndarray:
    """Ruckig trajectory of ``path`` sampled at ``points`` instants of normalized time in [0, 1]."""
    from .trajectory import time_parameterize

    robot = ctx.robot
    traj = time_parameterize(path, robot.joint_names, robot.velocity_limits,
                             position_limits=(robot.lower, robot.upper))
    times = np.linspace(0.0, traj.duration, points)
    pos, _, _ = traj.sample_times(times)
    return np.asarray(pos, dtype=float)


def table1_run(cfg: BenchConfig, seed: int) -> list[Table1Test]:
    """The Table I protocol (module docstring), in this process: one roadmap, ``table_tests``
    tests of ``table_goals`` consecutive goals each."""
    from ompl import geometric as og

    from . import experiments as ex
    from .roadmap import array_to_path

    t_task = time.perf_counter()
    ctx, shared, home, tank = _problem(cfg.table_samples, seed, cfg)
    tree = _TreePlanner(ctx, RRT_KEY, cfg.table_samples, cfg.tree_time_cap_s)
    simplifier = og.PathSimplifier(ctx.si)
    revolute = np.array([ctx.robot.joints[n].type != "prismatic" for n in ctx.robot.joint_names])
    ex.warm_up(ctx, shared, home, tank[2])
    out: list[Table1Test] = []
    pair_names = ("prm_vs_ahmp", "prm_vs_rrt", "prm_vs_rrt_shortcut")
    for t in range(cfg.table_tests):
        t0 = time.perf_counter()
        goals = ex.sample_goals(ctx, cfg.table_goals, np.random.default_rng([seed, t]), near=tank,
                                radius=cfg.goal_radius, roadmap=shared.roadmap, home=home)
        planner = ex.make_ahmp(ctx, shared, _ahmp_options(cfg))
        train = np.tile(tank, (cfg.train_cycles, 1))
        ex.run_ahmp_sequence(planner, home, train)
        start = train[-1]
        errs: dict[str, list[np.ndarray]] = {p: [] for p in pair_names}
        heave: dict[str, list[np.ndarray]] = {p: [] for p in pair_names}
        digests: dict[str, list[str]] = {"ahmp": [], "rrt": [], "rrt_shortcut": [], "prm": []}
        for i, (s, g) in enumerate(_legs(start, goals)):
            prm_rec = ex.run_ompl_prm_sequence(shared, ctx, s, g[None, :], cfg.ompl_query_time_limit_s)[0]
            ahmp_rec = ex.run_ahmp_sequence(planner, s, g[None, :])[0]
            _, rrt_path = tree.leg(i, s, g)
            short = None
            if rrt_path is not None:
                geo = array_to_path(ctx.si, rrt_path)
                simplifier.simplifyMax(geo)
                short = ctx.path_array(geo)
                if not ctx.path_is_valid(short):
                    short = rrt_path  # shortcutting grazed an obstacle: keep the planner's path
            digests["prm"].append(path_digest(prm_rec.path))
            digests["ahmp"].append(path_digest(ahmp_rec.path))
            digests["rrt"].append(path_digest(rrt_path))
            digests["rrt_shortcut"].append(path_digest(short))
            if prm_rec.path is None:
                continue
            ref = _trajectory_samples(ctx, prm_rec.path, cfg.table_points)
            for pair, other in zip(pair_names, (ahmp_rec.path, rrt_path, short), strict=True):
                if other is None:
                    continue
                diff = np.abs(ref - _trajectory_samples(ctx, other, cfg.table_points))
                errs[pair].append(diff[:, revolute].ravel())
                heave[pair].append(diff[:, ~revolute].ravel())
        pairs: dict[str, dict[str, float]] = {}
        for pair in pair_names:
            e = np.concatenate(errs[pair]) if errs[pair] else np.zeros(0)
            h = np.concatenate(heave[pair]) if heave[pair] else np.zeros(0)
            pairs[pair] = {
                "legs": float(len(errs[pair])),
                "mean": float(e.mean()) if e.size else math.nan,
                "std": float(e.std()) if e.size else math.nan,
                "heave_mean": float(h.mean()) if h.size else math.nan,
            }
        out.append(Table1Test(t, cfg.table_samples, seed, len(goals), pairs, digests, time.perf_counter() - t0))
    logger.info("table I: %d tests in %.1f s", len(out), time.perf_counter() - t_task)
    return out


# --- disturbance ----------------------------------------------------------------------------------------
def disturbance_run(cfg: BenchConfig, level: str, current: float, seed: int) -> DisturbanceRun:
    """The disturbance experiment at one current (module docstring), in this process."""
    from . import experiments as ex
    from .belief import DisturbanceSimulator, Observation

    t_task = time.perf_counter()
    ctx, shared, home, _ = _problem(cfg.disturbance_samples, seed, cfg)
    base = _ahmp_options(cfg)
    opts = ex.DisturbanceExperimentOptions(ahmp=base, train_legs=cfg.disturbance_train_legs,
                                           train_executions=cfg.disturbance_train_executions,
                                           test_legs=cfg.disturbance_test_legs)
    n_train, n_test = opts.train_legs, opts.test_legs
    points = ex.sample_goals(ctx, n_train + n_test + 2, np.random.default_rng([seed, 0]),
                             roadmap=shared.roadmap, home=home, min_separation=0.5)
    high = Observation(current_speed=current)
    calm = Observation(current_speed=opts.calm_current)
    planners = {
        DIST_BN: ex.make_ahmp(ctx, shared, replace(base, w_uncertainty=opts.w_uncertainty, use_belief=True,
                                                    clearance_links=ex.bn_clearance_links(ctx))),
        DIST_NOBN: ex.make_ahmp(ctx, shared, replace(base, w_uncertainty=0.0, use_belief=False)),
        DIST_PRM: ex.make_ablation(ctx, shared, base),
    }
    outcomes = 0
    for name in (DIST_BN, DIST_NOBN):
        planner = planners[name]
        sim = DisturbanceSimulator(opts.disturbance, rng=np.random.default_rng([seed, 1]))
        for i in range(n_train):
            s, g = points[i], points[i + 1]
            for k in range(opts.train_executions):
                obs = calm if k % 2 == 0 else high
                res = planner.query(s, g, observation=obs)
                if not res.solved or res.primitive_id is None or res.path is None:
                    continue
                ok = ex._execute(ctx, sim, res.path, obs, opts, 1)[0]
                planner.record_outcome(res.primitive_id, ok, observation=obs)
                outcomes += name == DIST_BN
        planner.set_observation(high)
    step = ctx.options.motion_resolution * 5
    succ: dict[str, list[int]] = {p: [] for p in DIST_PLANNERS}
    lengths: dict[str, list[float]] = {p: [] for p in DIST_PLANNERS}
    clear: dict[str, list[float]] = {p: [] for p in DIST_PLANNERS}
    sources: dict[str, list[str | None]] = {p: [] for p in DIST_PLANNERS}
    digests: dict[str, list[str]] = {p: [] for p in DIST_PLANNERS}
    skipped = 0
    for i in range(n_test):
        s, g = points[n_train + 1 + i], points[n_train + 2 + i]
        answers = {p: planners[p].query(s, g, observation=high) for p in DIST_PLANNERS}
        if not all(r.solved and r.path is not None for r in answers.values()):
            skipped += 1
            logger.warning("disturbance %s: test leg %d unsolved by one of the planners", level, i)
            continue
        for p, r in answers.items():
            assert r.path is not None
            sim = DisturbanceSimulator(opts.disturbance, rng=np.random.default_rng([seed, 2, i]))
            succ[p].append(sum(ex._execute(ctx, sim, r.path, high, opts, cfg.disturbance_trials)))
            lengths[p].append(float(r.length))
            clear[p].append(float(ex._min_clearance(ctx, r.path, step)))
            sources[p].append(r.source)
            digests[p].append(path_digest(r.path))
    return DisturbanceRun(level, float(current), cfg.disturbance_samples, seed, cfg.disturbance_trials, succ,
                          lengths, clear, sources, digests, outcomes, skipped, time.perf_counter() - t_task)


# --- the pool ---------------------------------------------------------------------------------------------
_EVENTS: Any = None


def _silence_stderr_at_exit() -> None:
    """Point fd 2 at /dev/null just before interpreter teardown: nanobind's 'leaked instance'
    lines about OMPL objects (harmless) are printed after atexit handlers run."""
    with contextlib.suppress(OSError):
        sys.stderr.flush()
        fd = os.open(os.devnull, os.O_WRONLY)
        os.dup2(fd, 2)


def _init_worker(events: Any, log_level: int) -> None:
    global _EVENTS
    _EVENTS = events
    logging.basicConfig(level=log_level, format="%(levelname)s %(name)s [worker]: %(message)s")
    atexit.register(_silence_stderr_at_exit)


def run_task(task: Task, cfg: BenchConfig) -> Any:
    """Run one task in this process (the pool calls it in a fresh process; OMPL's RNG must not
    have drawn yet for the tree planners' paths to be reproducible)."""
    from ompl import util as ou

    from .space import seed_ompl

    seed_ompl(task.ompl_seed)
    ou.setLogLevel(ou.LOG_ERROR)
    if _EVENTS is not None:
        _EVENTS.put(("start", task.key, os.getpid()))
    if task.kind == "fig6":
        return fig6_run(cfg, task.samples, task.seed)
    if task.kind == "table1":
        return table1_run(cfg, task.seed)
    if task.kind == "disturbance":
        return disturbance_run(cfg, task.level, task.current, task.seed)
    raise InputError(f"unknown task kind {task.kind!r}; kinds: fig6, table1, disturbance")


@dataclass
class BenchResult:
    """Everything one ``ahmp bench`` run measured."""

    config: BenchConfig
    seed: int
    jobs: int
    fig6: list[Fig6Run] = field(default_factory=list)
    table1: list[Table1Test] = field(default_factory=list)
    disturbance: list[DisturbanceRun] = field(default_factory=list)
    wall_time_s: float = 0.0
    machine: dict[str, Any] = field(default_factory=dict)
    command: str = ""
    task_times: dict[str, float] = field(default_factory=dict)


def _source_digest() -> str:
    """SHA-1 over the package's Python sources and the shipped robot and scene files: which code a
    run measured (the working tree may differ from any commit)."""
    from .resources import data_dir

    h = hashlib.sha1()
    root = Path(__file__).parent
    files = sorted(root.glob("*.py")) + sorted(p for p in data_dir().rglob("*") if p.is_file())
    for p in files:
        h.update(p.name.encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:12]


def _machine_info() -> dict[str, Any]:
    info: dict[str, Any] = {"cpus": os.cpu_count(), "hostname": socket.gethostname(),
                            "python": platform.python_version(), "platform": platform.platform()}
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                info["cpu"] = line.split(":", 1)[1].strip()
                break
    with contextlib.suppress(OSError):
        info["load_start"] = [round(x, 2) for x in os.getloadavg()]
    info["source_sha1"] = _source_digest()
    import importlib.metadata as md

    for pkg in ("ompl", "pin", "coal", "ruckig", "numpy"):
        with contextlib.suppress(md.PackageNotFoundError):
            info[pkg] = md.version(pkg)
    return info


#: ``on_event(kind, key, done, total, running)``: ``kind`` is ``start`` or ``done``.
EventCallback = Callable[[str, str, int, int, list[str]], None]


def run_bench(cfg: BenchConfig, *, seed: int = 0, jobs: int = 1, on_event: EventCallback | None = None,
              command: str = "") -> BenchResult:
    """Run every task of ``cfg`` in a process pool of ``jobs`` workers (``spawn``, one task per
    process, also for ``jobs=1``, so the results do not depend on ``jobs``)."""
    _pos_int("jobs", jobs)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise OptionsError(f"seed must be an int >= 0, got {seed!r}")
    t0 = time.perf_counter()
    tasks = make_tasks(cfg, seed)
    result = BenchResult(cfg, seed, jobs, machine=_machine_info(), command=command)
    mpctx = mp.get_context("spawn")
    events = mpctx.Queue()
    running: dict[str, int] = {}
    done = 0
    outputs: dict[Task, Any] = {}

    def drain() -> None:
        while True:
            try:
                kind, key, pid = events.get_nowait()
            except Exception:  # queue.Empty
                return
            if kind == "start":
                running[key] = pid
                if on_event is not None:
                    on_event("start", key, done, len(tasks), sorted(running))

    with ProcessPoolExecutor(max_workers=jobs, mp_context=mpctx, max_tasks_per_child=1,
                             initializer=_init_worker,
                             initargs=(events, logging.getLogger().getEffectiveLevel())) as pool:
        futures: dict[Future[Any], Task] = {pool.submit(run_task, t, cfg): t for t in tasks}
        pending = set(futures)
        while pending:
            finished, pending = wait(pending, timeout=POLL_S, return_when=FIRST_COMPLETED)
            drain()
            for fut in finished:
                task = futures[fut]
                outputs[task] = fut.result()  # a worker's exception propagates here
                running.pop(task.key, None)
                done += 1
                if on_event is not None:
                    on_event("done", task.key, done, len(tasks), sorted(running))
    for task in sorted(outputs, key=lambda t: (t.kind, t.samples, t.seed, t.level)):
        out = outputs[task]
        if task.kind == "fig6":
            result.fig6.append(out)
            result.task_times[task.key] = out.task_time_s
        elif task.kind == "table1":
            result.table1.extend(out)
            result.task_times[task.key] = sum(t.task_time_s for t in out)
        else:
            result.disturbance.append(out)
            result.task_times[task.key] = out.task_time_s
    order = {lv: i for i, (lv, _) in enumerate(cfg.currents)}
    result.disturbance.sort(key=lambda d: order[d.level])
    result.wall_time_s = time.perf_counter() - t0
    with contextlib.suppress(OSError):
        result.machine["load_end"] = [round(x, 2) for x in os.getloadavg()]
    return result


def deterministic_view(result: BenchResult) -> dict[str, Any]:
    """Everything in ``result`` that must not depend on ``--jobs``: no timings, and none of OMPL
    PRM's timing-dependent output (its background growth races its solution check)."""
    fig6 = []
    for run in sorted(result.fig6, key=lambda r: (r.samples, r.seed)):
        legs: dict[str, list[Any]] = {}
        for p, ls in run.legs.items():
            if p == PRM_KEY:
                legs[p] = [leg.solved for leg in ls]
            else:
                legs[p] = [(leg.solved, round(leg.length, 9), leg.digest, leg.source, leg.expansions,
                            leg.iterations, leg.valid) for leg in ls]
        fig6.append({"samples": run.samples, "seed": run.seed, "vertices": run.n_vertices,
                     "edges": run.n_edges, "components": run.n_components, "goals": run.goals_digest,
                     "train_legs": run.train_legs, "legs": legs})
    table1 = [{"test": t.test, "legs": t.legs,
               "digests": {k: v for k, v in t.digests.items() if k != "prm"}} for t in result.table1]
    dist = [{"level": d.level, "successes": d.successes, "lengths": {k: [round(x, 9) for x in v]
             for k, v in d.lengths.items()}, "digests": d.digests, "sources": d.sources,
             "train_outcomes": d.train_outcomes, "skipped": d.skipped_legs} for d in result.disturbance]
    return {"fig6": fig6, "table1": table1, "disturbance": dist}


# --- summaries ------------------------------------------------------------------------------------------
def _mean_std(values: Iterable[float]) -> tuple[float, float]:
    v = np.asarray(list(values), dtype=float)
    if v.size == 0:
        return math.nan, math.nan
    return float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else 0.0


def fig6_table(rows: Sequence[Mapping[str, Any]]) -> dict[tuple[str, int, int], dict[str, float]]:
    """Per (planner, max_samples, goals): mean / std of the total time over seeds, success."""
    groups: dict[tuple[str, int, int], list[Mapping[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["planner"], r["max_samples"], r["goals"]), []).append(r)
    out = {}
    for key, rs in groups.items():
        m, s = _mean_std(r["time_s"] for r in rs)
        out[key] = {"mean": m, "std": s, "runs": float(len(rs)),
                    "success": sum(r["legs_solved"] for r in rs) / sum(r["goals"] for r in rs)}
    return out


def ratio_prm_ahmp(rows: Sequence[Mapping[str, Any]], samples: int, goals: int) -> dict[str, float]:
    """OMPL PRM / AHMP total-time ratio at one (samples, goals): of the means and per-seed median."""
    by = {(r["planner"], r["seed"]): r["time_s"] for r in rows if r["max_samples"] == samples and r["goals"] == goals}
    seeds = sorted({s for (_, s) in by})
    per = [by[(PRM_KEY, s)] / by[(AHMP_KEY, s)] for s in seeds if (PRM_KEY, s) in by and by.get((AHMP_KEY, s), 0) > 0]
    prm = [by[(PRM_KEY, s)] for s in seeds if (PRM_KEY, s) in by]
    ahmp = [by[(AHMP_KEY, s)] for s in seeds if (AHMP_KEY, s) in by]
    mean_ratio = float(np.mean(prm) / np.mean(ahmp)) if prm and ahmp and np.mean(ahmp) > 0 else math.nan
    return {"ratio_of_means": mean_ratio, "median_per_seed": float(np.median(per)) if per else math.nan,
            "min_per_seed": float(np.min(per)) if per else math.nan,
            "max_per_seed": float(np.max(per)) if per else math.nan,
            "prm_mean_s": float(np.mean(prm)) if prm else math.nan,
            "ahmp_mean_s": float(np.mean(ahmp)) if ahmp else math.nan}


def table1_rows(tests: Sequence[Table1Test]) -> list[dict[str, Any]]:
    """table1.csv rows (one per test and pair), with the paper's range next to them."""
    rows = []
    for t in tests:
        for pair, v in t.pairs.items():
            lo, hi = PAPER_TABLE1_AHMP if pair == "prm_vs_ahmp" else PAPER_TABLE1_RRT
            rows.append({"test": t.test + 1, "pair": pair, "legs": int(v["legs"]), "error_mean_rad": v["mean"],
                         "error_std_rad": v["std"], "heave_error_mean_m": v["heave_mean"],
                         "paper_low_rad": lo, "paper_high_rad": hi})
    return rows


def disturbance_rows(runs: Sequence[DisturbanceRun]) -> list[dict[str, Any]]:
    """disturbance.csv rows (one per level and planner)."""
    rows = []
    for d in runs:
        for p in DIST_PLANNERS:
            src: dict[str, int] = {}
            for s in d.sources[p]:
                src[s or "none"] = src.get(s or "none", 0) + 1
            rows.append({"level": d.level, "current_speed": d.current_speed, "planner": p,
                         "legs": len(d.successes[p]), "trials": d.trials, "success_rate": d.success_rate(p),
                         "path_length_mean": float(np.mean(d.lengths[p])) if d.lengths[p] else math.nan,
                         "min_clearance_median": float(np.median(d.clearances[p])) if d.clearances[p] else math.nan,
                         "train_outcomes": d.train_outcomes,
                         "sources": " ".join(f"{k}={v}" for k, v in sorted(src.items()))})
    return rows


def leg_rows(runs: Sequence[Fig6Run]) -> list[dict[str, Any]]:
    """legs.csv rows."""
    rows = []
    for run in sorted(runs, key=lambda r: (r.samples, r.seed)):
        for p in FIG6_PLANNERS:
            for leg in run.legs[p]:
                rows.append({"planner": p, "max_samples": run.samples, "seed": run.seed, "leg": leg.index,
                             "time_s": leg.time_s, "solved": leg.solved,
                             "length": leg.length if math.isfinite(leg.length) else "",
                             "source": leg.source or "", "expansions": "" if leg.expansions is None else leg.expansions,
                             "iterations": "" if leg.iterations is None else leg.iterations,
                             "milestones": "" if leg.milestones is None else leg.milestones,
                             "capped": leg.capped, "path_digest": leg.digest})
    return rows


# --- OMPL benchmark log -------------------------------------------------------------------------------
@dataclass(frozen=True)
class OmplLogPlanner:
    """One planner block of an OMPL benchmark log: its settings and one value list per run, in the
    order of the log's run properties (``None`` / ``nan`` / ``inf`` are written as OMPL does)."""

    name: str
    settings: tuple[tuple[str, str], ...]
    runs: tuple[tuple[Any, ...], ...]


def _log_value(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool | np.bool_):
        return "1" if v else "0"
    if isinstance(v, float | np.floating):
        return "inf" if math.isinf(v) else "nan" if math.isnan(v) else repr(float(v))
    return str(v)


def format_ompl_log(
    experiment: str,
    properties: Sequence[tuple[str, str]],
    planners: Sequence[OmplLogPlanner],
    *,
    experiment_properties: Sequence[tuple[str, str, Any]] = (),
    setup: str = "",
    seed: int = 0,
    time_limit_s: float = 0.0,
    total_time_s: float = 0.0,
    run_count: int | None = None,
    hostname: str | None = None,
    date: str | None = None,
    version: str | None = None,
    cpuinfo: str | None = None,
) -> str:
    """An OMPL benchmark log (the grammar of ``ompl::tools::Benchmark::saveResultsToStream``, OMPL's
    ``doc/markdown/benchmark.md``), which ``ompl.tools.readBenchmarkLog`` loads into SQLite.

    Args:
        experiment: experiment name.
        properties: run properties ``(name, TYPE)``, TYPE one of BOOLEAN, INTEGER, REAL, ENUM.
        planners: the planner blocks.
        experiment_properties: ``(name, TYPE, value)`` added as columns of the experiments table
            (readBenchmarkLog drops spaces from these names: use underscores).
        setup: the multi-line setup description.
    """
    for name, typ in properties:
        if typ not in ("BOOLEAN", "INTEGER", "REAL", "ENUM") or not name:
            raise InputError(f"bad OMPL log property {name!r} {typ!r}; types: BOOLEAN, INTEGER, REAL, ENUM")
    if version is None:
        import importlib.metadata as md

        try:
            version = md.version("ompl")
        except md.PackageNotFoundError:
            version = "0.0.0"
    lines = [f"OMPL version {version}", f"Experiment {experiment}"]
    if experiment_properties:
        lines.append(f"{len(experiment_properties)} experiment properties")
        lines += [f"{n} {t} = {_log_value(v)}" for n, t, v in experiment_properties]
    lines.append(f"Running on {hostname or socket.gethostname()}")
    lines.append(f"Starting at {date or datetime.now().strftime('%Y-%m-%d %H:%M:%S')}")
    lines += ["<<<|", setup.rstrip("\n"), "|>>>"]
    if cpuinfo:
        lines += ["<<<|", cpuinfo.rstrip("\n"), "|>>>"]
    n_runs = run_count if run_count is not None else max((len(p.runs) for p in planners), default=0)
    lines += [f"{seed} is the random seed", f"{time_limit_s!r} seconds per run",
              f"{OMPL_LOG_MEMORY_MB} MB per run", f"{n_runs} runs per planner",
              f"{total_time_s!r} seconds spent to collect the data"]
    if any(t == "ENUM" for _, t in properties):
        lines += ["1 enum type", OMPL_STATUS_ENUM]
    lines.append(f"{len(planners)} planners")
    for p in planners:
        lines.append(p.name)
        lines.append(f"{len(p.settings)} common properties")
        lines += [f"{k} = {v}" for k, v in p.settings]
        lines.append(f"{len(properties)} properties for each run")
        lines += [f"{n} {t}" for n, t in properties]
        lines.append(f"{len(p.runs)} runs")
        for run in p.runs:
            if len(run) != len(properties):
                raise InputError(f"{p.name}: a run has {len(run)} values for {len(properties)} properties")
            lines.append("".join(f"{_log_value(v)}; " for v in run))
        lines.append(".")
    return "\n".join(lines) + "\n"


#: Run properties of the Fig. 6 logs (``time`` and ``solved`` are what Planner Arena plots first).
FIG6_LOG_PROPERTIES = (
    ("time", "REAL"), ("solved", "BOOLEAN"), ("status", "ENUM"), ("legs solved", "INTEGER"),
    ("solution length", "REAL"), ("graph states", "INTEGER"), ("roadmap construction time", "REAL"),
    ("training time", "REAL"), ("expansions", "INTEGER"), ("iterations", "INTEGER"), ("seed", "INTEGER"),
)


def fig6_logs(result: BenchResult) -> dict[str, str]:
    """One OMPL log per (max_samples, goals): an experiment whose runs are the seeds and whose
    ``time`` is the total time of the goal sequence."""
    cfg = result.config
    rows = fig6_rows(result.fig6, cfg)
    cpu = result.machine.get("cpu")
    out: dict[str, str] = {}
    for samples in cfg.samples:
        for goals in cfg.goal_counts:
            sel = [r for r in rows if r["max_samples"] == samples and r["goals"] == goals]
            blocks = []
            for p in FIG6_PLANNERS:
                runs = []
                for r in sorted((r for r in sel if r["planner"] == p), key=lambda r: r["seed"]):
                    runs.append((
                        r["time_s"], r["success"], OMPL_STATUS_EXACT if r["success"] else OMPL_STATUS_TIMEOUT,
                        r["legs_solved"], r["path_length"],
                        r["roadmap_vertices"] if p in (PRM_KEY, AHMP_KEY) else None,
                        r["roadmap_build_s"] if p in (PRM_KEY, AHMP_KEY) else None,
                        r["train_time_s"] if p == AHMP_KEY else None,
                        r["expansions"] if r["expansions"] != "" else None,
                        r["iterations"] if r["iterations"] != "" else None,
                        r["seed"],
                    ))
                settings: list[tuple[str, str]] = [("max_samples", str(samples))]
                if p == PRM_KEY:
                    settings += [("max_nearest_neighbors", str(cfg.k_neighbors)),
                                 ("query_time_limit", repr(cfg.ompl_query_time_limit_s))]
                elif p == AHMP_KEY:
                    o = _ahmp_options(cfg)
                    settings += [("tau", repr(o.tau)), ("connect_k", str(o.connect_k)), ("lam", repr(o.lam)),
                                 ("alpha", repr(o.alpha)), ("train_cycles", str(cfg.train_cycles))]
                else:
                    settings += [("iteration_budget", str(samples)), ("time_cap", repr(cfg.tree_time_cap_s))]
                blocks.append(OmplLogPlanner(OMPL_LOG_NAMES[p], tuple(settings), tuple(runs)))
            setup = (f"ahmp bench --config {cfg.name}: Fig. 6 protocol of Buchholz et al. (IROS 2025) on the UVMS "
                     f"tank; {goals} consecutive goals (prefix of a {cfg.n_goals}-goal sequence, start = previous "
                     f"goal); roadmap of {samples} milestones grown by OMPL PRM; one run per seed; 'time' is the "
                     "total planning time of the sequence (roadmap construction excluded).")
            out[f"fig6_s{samples}_g{goals}.log"] = format_ompl_log(
                f"ahmp_fig6_samples{samples}_goals{goals}", FIG6_LOG_PROPERTIES, blocks,
                experiment_properties=[("max_samples", "INTEGER", samples), ("goals", "INTEGER", goals)],
                setup=setup, seed=result.seed, time_limit_s=cfg.ompl_query_time_limit_s * goals,
                total_time_s=sum(r["time_s"] for r in sel), run_count=max((len(b.runs) for b in blocks), default=0),
                cpuinfo=cpu,
            )
    return out


def load_logs_into_sqlite(db: Path, logs: Sequence[Path]) -> None:
    """Load OMPL logs into an SQLite database with ``ompl.tools.readBenchmarkLog`` (Planner Arena's
    format); its console chatter is swallowed."""
    from ompl import tools as ot

    with contextlib.redirect_stdout(io.StringIO()):
        ot.readBenchmarkLog(str(db), [str(p) for p in logs], False)


# --- outputs ----------------------------------------------------------------------------------------------
def _write_csv(path: Path, columns: Sequence[str], rows: Sequence[Mapping[str, Any]]) -> None:
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=list(columns))
        w.writeheader()
        for r in rows:
            w.writerow({c: r.get(c, "") for c in columns})


def plot_fig6(rows: Sequence[Mapping[str, Any]], cfg: BenchConfig, path: Path) -> None:
    """The paper's Fig. 6: total time vs number of goals, one colour per max_samples, one marker
    per planner (mean over seeds, error bars one standard deviation)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    table = fig6_table(rows)
    colours = plt.get_cmap("viridis")(np.linspace(0.0, 0.85, len(cfg.samples)))
    markers = {PRM_KEY: "o", AHMP_KEY: "s", RRT_KEY: "^", RRTC_KEY: "v"}
    styles: dict[str, Any] = {PRM_KEY: "-", AHMP_KEY: "--", RRT_KEY: ":", RRTC_KEY: "-."}
    fig, ax = plt.subplots(figsize=(8, 5.5))
    for ci, s in enumerate(cfg.samples):
        for p in FIG6_PLANNERS:
            xs = list(cfg.goal_counts)
            m = np.array([table[(p, s, g)]["mean"] for g in xs])
            sd = np.array([table[(p, s, g)]["std"] for g in xs])
            ax.errorbar(xs, m, yerr=sd, color=colours[ci], marker=markers[p], linestyle=styles[p],
                        markersize=6, capsize=2, linewidth=1.2)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xticks(list(cfg.goal_counts))
    ax.set_xticklabels([str(g) for g in cfg.goal_counts])
    ax.set_xlabel("number of goals in the sequence")
    ax.set_ylabel("total planning time (s)")
    ax.set_title(f"Fig. 6 protocol, UVMS tank (mean of seeded runs, config '{cfg.name}')")
    ax.grid(True, which="both", alpha=0.3)
    size_handles = [Line2D([], [], color=colours[i], linewidth=3, label=f"{s:,} samples")
                    for i, s in enumerate(cfg.samples)]
    planner_handles = [Line2D([], [], color="k", marker=markers[p], linestyle=styles[p], label=PLANNER_TITLES[p])
                       for p in FIG6_PLANNERS]
    leg1 = ax.legend(handles=size_handles, loc="upper left", fontsize=8, title="max_samples")
    ax.add_artist(leg1)
    ax.legend(handles=planner_handles, loc="lower right", fontsize=8, title="planner")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_disturbance(runs: Sequence[DisturbanceRun], path: Path) -> None:
    """Success rate per current level and planner (bars) with mean path length annotated."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    width = 0.8 / len(DIST_PLANNERS)
    x = np.arange(len(runs))
    for k, p in enumerate(DIST_PLANNERS):
        rates = [100 * d.success_rate(p) for d in runs]
        bars = ax.bar(x + (k - 1) * width, rates, width, label=DIST_TITLES[p])
        for b, d in zip(bars, runs, strict=True):
            mean_len = float(np.mean(d.lengths[p])) if d.lengths[p] else math.nan
            ax.annotate(f"{mean_len:.2f}", (b.get_x() + b.get_width() / 2, b.get_height()), ha="center",
                        va="bottom", fontsize=7)
    ax.set_xticks(x)
    ax.set_xticklabels([f"{d.level}\n{d.current_speed:g} m/s" for d in runs])
    ax.set_ylabel("execution success (%)")
    ax.set_ylim(0, 110)
    ax.set_title("Disturbance simulator: success (bars), mean path length (labels)")
    ax.legend(fontsize=8, loc="lower left")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _fmt(x: float, digits: int = 3) -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.{digits}f}"


def summary_markdown(result: BenchResult, *, figures: str = "", title: str | None = None) -> str:
    """summary.md: the definitions, the Fig. 6 table and ratios, Table I and the disturbance table,
    each next to the paper's numbers. ``figures`` prefixes the image paths (e.g. ``results/``)."""
    cfg = result.config
    rows = fig6_rows(result.fig6, cfg)
    table = fig6_table(rows)
    m = result.machine
    out = [title or f"# ahmp bench --config {cfg.name}", ""]
    out += [f"Command: `{result.command or f'ahmp bench --config {cfg.name} --seed {result.seed} --jobs {result.jobs}'}`",
            "",
            f"Machine: {m.get('cpus')} cores ({m.get('cpu', 'unknown CPU')}), host {m.get('hostname')}; "
            f"Python {m.get('python')}, OMPL {m.get('ompl')}, pinocchio {m.get('pin')}, coal {m.get('coal')}, "
            f"ruckig {m.get('ruckig')}; source digest {m.get('source_sha1')} (ahmp_ompl/*.py + urdf/). Load average (1/5/15 min) at start {m.get('load_start')}, at end "
            f"{m.get('load_end')}. {result.jobs} worker process(es); wall time {result.wall_time_s:.0f} s. "
            "All numbers are from this one run.", ""]
    red = ", ".join(f"{n} seeds at {s:,}" for s, n in cfg.seeds_at)
    out += ["## Fig. 6: total planning time of a goal sequence", "",
            f"Roadmap sizes {', '.join(f'{s:,}' for s in cfg.samples)}; {cfg.seeds} seeded runs per size"
            + (f" (reduced: {red})" if red else "") + f"; goal counts {', '.join(map(str, cfg.goal_counts))} "
            f"(prefixes of one {cfg.n_goals}-goal sequence per size, seed and planner; start = previous goal). "
            f"AHMP is trained first on the 10 tank goals x {cfg.train_cycles} (untimed); the test goals lie "
            f"{cfg.goal_radius[0]}-{cfg.goal_radius[1]} rad from them. RRT / RRTConnect: at most max_samples "
            "iterations per leg (an unsolved leg fails; its time counts). Mean ± std over seeds, seconds; "
            "roadmap construction is not included (table below).", "",
            f"![Fig. 6]({figures}fig6.png)", ""]
    head = "| max_samples | goals | " + " | ".join(PLANNER_TITLES[p] for p in FIG6_PLANNERS) + " | PRM / AHMP |"
    out += [head, "|" + "---|" * (3 + len(FIG6_PLANNERS))]
    for s in cfg.samples:
        for g in cfg.goal_counts:
            cells = []
            for p in FIG6_PLANNERS:
                v = table[(p, s, g)]
                fail = "" if v["success"] == 1.0 else f" ({100 * v['success']:.0f}% solved)"
                cells.append(f"{_fmt(v['mean'], 4)} ± {_fmt(v['std'], 4)}{fail}")
            r = ratio_prm_ahmp(rows, s, g)
            out.append(f"| {s:,} | {g} | " + " | ".join(cells) + f" | {_fmt(r['ratio_of_means'], 2)}x |")
    out.append("")
    s_top, g_top = cfg.samples[-1], cfg.n_goals
    r = ratio_prm_ahmp(rows, s_top, g_top)
    out += [f"**Ratio OMPL PRM / AHMP at {s_top:,} samples, {g_top} goals: {_fmt(r['ratio_of_means'], 2)}x** "
            f"(ratio of the means; per seed median {_fmt(r['median_per_seed'], 2)}x, range "
            f"{_fmt(r['min_per_seed'], 2)}-{_fmt(r['max_per_seed'], 2)}x; PRM {_fmt(r['prm_mean_s'], 4)} s, AHMP "
            f"{_fmt(r['ahmp_mean_s'], 4)} s). Paper at 30,000 samples: {PAPER_RATIO_30K}x (PRM {PAPER_PRM_30K_S} s, "
            f"AHMP {PAPER_AHMP_30K_S} s; PRM {PAPER_PRM_5K_S} s at 5,000).", ""]
    out += ["Roadmap construction (OMPL PRM growth + export, seconds, mean ± std over seeds) and AHMP's "
            "training phase:", "", "| max_samples | build s | vertices | edges | AHMP training s | OMPL PRM milestones after the sequence |",
            "|---|---|---|---|---|---|"]
    for s in cfg.samples:
        runs = [x for x in result.fig6 if x.samples == s]
        bm, bs = _mean_std(x.build_time_s for x in runs)
        tm, ts = _mean_std(x.train_time_s for x in runs)
        out.append(f"| {s:,} | {bm:.2f} ± {bs:.2f} | {np.mean([x.n_vertices for x in runs]):.0f} | "
                   f"{np.mean([x.n_edges for x in runs]):.0f} | {tm:.3f} ± {ts:.3f} | "
                   f"{np.mean([x.ompl_milestones_after for x in runs]):.0f} |")
    n_legs = sum(len(ls) for run in result.fig6 for ls in run.legs.values())
    invalid = {p: sum(not leg.valid for run in result.fig6 for leg in run.legs[p]) for p in FIG6_PLANNERS}
    capped = sum(leg.capped for run in result.fig6 for ls in run.legs.values() for leg in ls)
    per = ", ".join(f"{PLANNER_TITLES[p]} {n}" for p, n in invalid.items())
    out += ["", f"Returned paths failing the dense re-check (a quarter of the 0.02 rad motion resolution) "
            f"among the {n_legs} legs: {sum(invalid.values())} ({per}). Tree-planner legs stopped by the "
            f"wall-time cap ({cfg.tree_time_cap_s:g} s): {capped}.", ""]
    out += ["## Table I: PRM's trajectories vs AHMP's and RRT's", "",
            f"{len(result.table1)} tests of {cfg.table_goals} consecutive goals on a {cfg.table_samples:,}-milestone "
            f"roadmap; Ruckig trajectories resampled at {cfg.table_points} points of normalized time; mean ± std "
            "of |q_PRM - q_X| over the 4 arm joints (rad), heave (m) separately.", "",
            "| test | PRM vs AHMP (rad) | PRM vs RRT (rad) | PRM vs RRT shortcut (rad) | heave AHMP / RRT (m) |",
            "|---|---|---|---|---|"]
    for t in result.table1:
        a, b, c = t.pairs["prm_vs_ahmp"], t.pairs["prm_vs_rrt"], t.pairs["prm_vs_rrt_shortcut"]
        out.append(f"| {t.test + 1} | {_fmt(a['mean'])} ± {_fmt(a['std'])} | {_fmt(b['mean'])} ± {_fmt(b['std'])} | "
                   f"{_fmt(c['mean'])} ± {_fmt(c['std'])} | {_fmt(a['heave_mean'])} / {_fmt(b['heave_mean'])} |")
    if result.table1:
        means = {k: [t.pairs[k]["mean"] for t in result.table1]
                 for k in ("prm_vs_ahmp", "prm_vs_rrt", "prm_vs_rrt_shortcut")}
        out.append("| range over tests | " + " | ".join(
            f"{_fmt(float(np.nanmin(v)), 2)}-{_fmt(float(np.nanmax(v)), 2)}" for v in means.values()) + " | |")
    out.append(f"| paper | {PAPER_TABLE1_AHMP[0]}-{PAPER_TABLE1_AHMP[1]} | {PAPER_TABLE1_RRT[0]}-{PAPER_TABLE1_RRT[1]} | | |")
    out += ["", "## Disturbance experiment", "",
            f"{cfg.disturbance_samples:,}-milestone roadmap; {cfg.disturbance_train_legs} training legs x "
            f"{cfg.disturbance_train_executions} executions (half calm, half at the level's current); "
            f"{cfg.disturbance_test_legs} test legs, each path executed {cfg.disturbance_trials} times "
            "(same random stream for the three planners). AHMP with BN: `w_uncertainty = 5`, `use_belief`; "
            "AHMP without BN: `use_belief = False`, `w_uncertainty = 0` (the HMS on path length); PRM: A* on the "
            "same roadmap with the HMS off (the shortest roadmap path, as PRM + A* answers on a fixed roadmap). "
            "Success rate over all executions; length = mean joint-space path length.", "", f"![disturbance]({figures}disturbance.png)", "",
            "| level | current m/s | " + " | ".join(f"{DIST_TITLES[p]} success / length" for p in DIST_PLANNERS) + " |",
            "|---|---|" + "---|" * len(DIST_PLANNERS)]
    for d in result.disturbance:
        cells = [f"{100 * d.success_rate(p):.1f}% / {np.mean(d.lengths[p]) if d.lengths[p] else math.nan:.3f}"
                 for p in DIST_PLANNERS]
        out.append(f"| {d.level} | {d.current_speed:g} | " + " | ".join(cells) + " |")
    out += ["", "Files: results.csv (Fig. 6 rows), legs.csv, table1.csv, disturbance.csv, results.json, "
            "ompl_logs/*.log (OMPL benchmark logs), benchmark.db (the logs loaded by "
            "ompl.tools.readBenchmarkLog; `plannerarena benchmark.db`), fig6.png, disturbance.png.", ""]
    return "\n".join(out)


def _median_iterations(result: BenchResult, planner: str) -> float:
    its = [leg.iterations for run in result.fig6 for leg in run.legs[planner] if leg.iterations is not None]
    return float(np.median(its)) if its else math.nan


def _unsolved(result: BenchResult, planner: str, samples: int) -> int:
    return sum(not leg.solved for run in result.fig6 if run.samples == samples for leg in run.legs[planner])


def _first_sources(result: BenchResult, samples: int) -> str:
    src: dict[str, int] = {}
    for run in result.fig6:
        if run.samples == samples and run.legs[AHMP_KEY]:
            k = run.legs[AHMP_KEY][0].source or "unsolved"
            src[k] = src.get(k, 0) + 1
    return ", ".join(f"{k} {v}" for k, v in sorted(src.items()))


def _closeness(values: Sequence[float], paper: tuple[float, float]) -> str:
    lo, hi = float(np.nanmin(values)), float(np.nanmax(values))
    if hi < paper[0]:
        return "more closely than in the paper"
    if lo > paper[1]:
        return "less closely than in the paper"
    return "about as closely as in the paper"


def _fastest(table: Mapping[tuple[str, int, int], Mapping[str, float]], samples: int, goals: int) -> str:
    return min(FIG6_PLANNERS, key=lambda p: table[(p, samples, goals)]["mean"])


def _length_ratio_line(result: BenchResult, samples: int) -> str:
    """A bullet comparing AHMP's path lengths with OMPL PRM's on the same Fig. 6 legs."""
    ratios = []
    for run in result.fig6:
        if run.samples != samples:
            continue
        a, p = run.legs.get("ahmp", []), run.legs.get("ompl_prm", [])
        for la, lp in zip(a, p, strict=False):
            if la.solved and lp.solved and lp.length > 0:
                ratios.append(la.length / lp.length)
    if not ratios:
        return "- (no legs to compare path lengths)"
    arr = np.asarray(ratios)
    why = ("AHMP's paths are shorter where its highway paths take straight shortcuts past the ramp "
           "corners, which a roadmap path cannot" if np.median(arr) < 1.0 else
           "AHMP's highways trade some length for the search they skip")
    return (f"- Path length AHMP / OMPL PRM on the same legs at {samples:,} samples: median "
            f"{np.median(arr):.3f}, mean {arr.mean():.3f}, max {arr.max():.3f} over {arr.size} legs ({why}).")


def results_markdown(result: BenchResult, *, figures: str = "results/") -> str:
    """docs/results.md: how the run compares with the paper (numbers computed from ``result``),
    then the full summary (:func:`summary_markdown`) with image paths under ``figures``."""
    cfg = result.config
    rows = fig6_rows(result.fig6, cfg)
    table = fig6_table(rows)
    s_lo, s_hi, g_hi = cfg.samples[0], cfg.samples[-1], cfg.n_goals
    r_top = ratio_prm_ahmp(rows, s_hi, g_hi)
    r_small = ratio_prm_ahmp(rows, s_lo, cfg.goal_counts[0])
    prm_lo, prm_hi = table[(PRM_KEY, s_lo, g_hi)]["mean"], table[(PRM_KEY, s_hi, g_hi)]["mean"]
    a_lo, a_hi = table[(AHMP_KEY, s_lo, g_hi)]["mean"], table[(AHMP_KEY, s_hi, g_hi)]["mean"]
    t1 = {k: [t.pairs[k]["mean"] for t in result.table1] for k in ("prm_vs_ahmp", "prm_vs_rrt", "prm_vs_rrt_shortcut")}

    def rng(v: list[float]) -> str:
        return f"{_fmt(float(np.nanmin(v)), 2)}-{_fmt(float(np.nanmax(v)), 2)} rad" if v else "-"

    reductions = ("none: the full protocol ran" if not cfg.seeds_at and cfg == PAPER
                  else f"config '{cfg.name}' differs from the paper protocol: {cfg}")
    out = ["# Results: the paper's experiments against OMPL's planners", "",
           f"Generated by `ahmp bench --rewrite --doc` from ONE run of `{result.command}` "
           f"({result.machine.get('cpus')} cores, {result.machine.get('cpu', 'unknown CPU')}, "
           f"{result.jobs} worker processes, {result.wall_time_s / 60:.1f} min wall). "
           f"Reductions: {reductions}. Timings are from this single run on a shared machine "
           f"(load average at start {result.machine.get('load_start')}, at end {result.machine.get('load_end')}); "
           "the paths, successes and errors do not depend on the load or on --jobs. Source digest "
           f"{result.machine.get('source_sha1')} (SHA-1 of ahmp_ompl/*.py and the shipped urdf/ at the run).", "",
           "Reproduce: `ahmp bench --config paper --out bench-paper --jobs 2` (or "
           "`python scripts/reproduce_paper.py --out bench-paper --jobs 2`), then "
           "`ahmp bench --config paper --out bench-paper --rewrite --doc docs/results.md`.", "",
           "## Against the paper", "",
           f"- **Ratio OMPL PRM / AHMP at {s_hi:,} samples, {g_hi} goals: {_fmt(r_top['ratio_of_means'], 2)}x** "
           f"(per seed {_fmt(r_top['min_per_seed'], 2)}-{_fmt(r_top['max_per_seed'], 2)}x) vs the paper's "
           f"**{PAPER_RATIO_30K}x** ({PAPER_PRM_30K_S} s / {PAPER_AHMP_30K_S} s).",
           _length_ratio_line(result, s_hi),
           f"- Absolute times are {PAPER_PRM_30K_S / prm_hi:.0f}x below the paper's: OMPL PRM + A* takes {_fmt(prm_hi, 3)} s for "
           f"{g_hi} goals at {s_hi:,} samples (paper {PAPER_PRM_30K_S} s) and {_fmt(prm_lo, 3)} s at {s_lo:,}; "
           f"its time hardly grows with the roadmap ({_fmt(prm_hi / prm_lo, 2)}x from {s_lo:,} to {s_hi:,}, "
           f"paper {PAPER_PRM_30K_S / PAPER_PRM_5K_S:.0f}x from 5,000 to 30,000): OMPL's A* is C++, and a "
           "query's time goes mostly to validity checks (docs/benchmarks.md). AHMP's pure-Python A* "
           f"grows with the roadmap ({_fmt(a_lo, 3)} s to {_fmt(a_hi, 3)} s for {g_hi} goals).",
           f"- At {s_lo:,} samples and {cfg.goal_counts[0]} goal the paper has plain PRM + A* slightly faster; "
           f"here AHMP is {_fmt(r_small['ratio_of_means'], 1)}x faster (AHMP's first legs, by source: "
           f"{_first_sources(result, s_lo)}).",
           f"- Fastest planner for {g_hi} goals: " + ", ".join(
               f"{PLANNER_TITLES[_fastest(table, s, g_hi)]} at {s:,}" for s in cfg.samples)
           + f". Median iterations per leg: RRTConnect {_median_iterations(result, RRTC_KEY):.0f}, RRT "
           f"{_median_iterations(result, RRT_KEY):.0f}; legs RRT left unsolved within its budget: "
           + ", ".join(f"{_unsolved(result, RRT_KEY, s)} at {s:,}" for s in cfg.samples) + " (of "
           + f"{cfg.n_goals * cfg.seeds_for(s_lo)} per size).",
           f"- Table I: PRM vs AHMP {rng(t1['prm_vs_ahmp'])} over the {len(result.table1)} tests (paper "
           f"{PAPER_TABLE1_AHMP[0]}-{PAPER_TABLE1_AHMP[1]} rad): AHMP replicates PRM's paths "
           f"{_closeness(t1['prm_vs_ahmp'], PAPER_TABLE1_AHMP)}. PRM vs RRT {rng(t1['prm_vs_rrt'])} (paper {PAPER_TABLE1_RRT[0]}-"
           f"{PAPER_TABLE1_RRT[1]} rad); with RRT's path shortcut first, {rng(t1['prm_vs_rrt_shortcut'])}.",
           ]
    if result.disturbance:
        d = result.disturbance[-1]
        ls = {p: float(np.mean(d.lengths[p])) for p in DIST_PLANNERS if d.lengths[p]}
        gain = d.success_rate(DIST_BN) - d.success_rate(DIST_PRM)
        verdict = ("the BN's safer-looking detours buy more successful executions" if gain > 0 else
                   "the BN's detours buy no more successful executions than PRM's shortest paths" if gain == 0 else
                   "the BN's detours succeed LESS often than PRM's shortest paths")
        out.append(f"- Disturbance, {d.level} current ({d.current_speed:g} m/s): success AHMP with BN "
                   f"{100 * d.success_rate(DIST_BN):.1f}%, without BN {100 * d.success_rate(DIST_NOBN):.1f}%, PRM "
                   f"{100 * d.success_rate(DIST_PRM):.1f}%; the BN's paths are "
                   f"{100 * (ls.get(DIST_BN, math.nan) / ls.get(DIST_PRM, math.nan) - 1):+.0f}% longer: {verdict} "
                   "(all levels in the table below). shared/DESIGN.md lists no paper numbers for this experiment.")
    out.append("")
    body = summary_markdown(result, figures=figures, title="## The run in full")
    out.append(body.replace("\n## ", "\n### "))
    return "\n".join(out)


def write_results_doc(result: BenchResult, out_dir: str | os.PathLike[str], doc: str | os.PathLike[str]) -> Path:
    """Write ``doc`` (docs/results.md) from ``result`` and copy the figures of ``out_dir`` into a
    ``results/`` folder next to it."""
    import shutil

    path = Path(doc)
    fig_dir = path.parent / "results"
    fig_dir.mkdir(parents=True, exist_ok=True)
    for name in ("fig6.png", "disturbance.png"):
        src = Path(out_dir) / name
        if src.is_file():
            shutil.copyfile(src, fig_dir / name)
    path.write_text(results_markdown(result, figures="results/"), encoding="utf-8")
    return path


def write_outputs(result: BenchResult, out_dir: str | os.PathLike[str]) -> dict[str, Path]:
    """Write every output file into ``out_dir`` (created) and return them by name."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    cfg = result.config
    rows = fig6_rows(result.fig6, cfg)
    files: dict[str, Path] = {}
    files["results.csv"] = out / "results.csv"
    _write_csv(files["results.csv"], RESULTS_COLUMNS, rows)
    files["legs.csv"] = out / "legs.csv"
    _write_csv(files["legs.csv"], LEGS_COLUMNS, leg_rows(result.fig6))
    files["table1.csv"] = out / "table1.csv"
    _write_csv(files["table1.csv"], TABLE1_COLUMNS, table1_rows(result.table1))
    files["disturbance.csv"] = out / "disturbance.csv"
    _write_csv(files["disturbance.csv"], DIST_COLUMNS, disturbance_rows(result.disturbance))
    log_dir = out / "ompl_logs"
    log_dir.mkdir(exist_ok=True)
    logs = []
    for name, text in fig6_logs(result).items():
        p = log_dir / name
        p.write_text(text, encoding="utf-8")
        logs.append(p)
    db = out / "benchmark.db"
    if db.exists():
        db.unlink()
    load_logs_into_sqlite(db, logs)
    files["benchmark.db"] = db
    files["fig6.png"] = out / "fig6.png"
    plot_fig6(rows, cfg, files["fig6.png"])
    if result.disturbance:
        files["disturbance.png"] = out / "disturbance.png"
        plot_disturbance(result.disturbance, files["disturbance.png"])
    files["summary.md"] = out / "summary.md"
    files["summary.md"].write_text(summary_markdown(result), encoding="utf-8")
    files["results.json"] = out / "results.json"
    payload = {
        "config": asdict(cfg), "seed": result.seed, "jobs": result.jobs, "command": result.command,
        "wall_time_s": result.wall_time_s, "machine": result.machine, "task_times_s": result.task_times,
        "fig6": [{**{k: v for k, v in asdict(r).items() if k != "legs"},
                  "legs": {p: [asdict(leg) for leg in ls] for p, ls in r.legs.items()}} for r in result.fig6],
        "table1": [asdict(t) for t in result.table1],
        "disturbance": [asdict(d) for d in result.disturbance],
        "ratios": {f"{s}/{g}": ratio_prm_ahmp(rows, s, g) for s in cfg.samples for g in cfg.goal_counts},
    }
    files["results.json"].write_text(json.dumps(jsonable(payload), indent=1), encoding="utf-8")
    files[RESULT_PICKLE] = out / RESULT_PICKLE
    with open(files[RESULT_PICKLE], "wb") as fh:
        pickle.dump(result, fh)
    return files


def load_result(out_dir: str | os.PathLike[str]) -> BenchResult:
    """The :class:`BenchResult` pickled by :func:`write_outputs` into ``out_dir`` (to re-write the
    outputs, e.g. after a change of the summary's layout, without re-running)."""
    path = Path(out_dir) / RESULT_PICKLE
    if not path.is_file():
        raise InputError(f"no {RESULT_PICKLE} in {out_dir} (run 'ahmp bench --out {out_dir}' first)")
    with open(path, "rb") as fh:
        result = pickle.load(fh)
    if not isinstance(result, BenchResult):
        raise InputError(f"{path} does not hold a bench result")
    return result


# --- command line ------------------------------------------------------------------------------------------
