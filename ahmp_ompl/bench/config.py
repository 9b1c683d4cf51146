"""Benchmark configurations: the paper's protocol, the CI smoke run, and the paper's numbers.

One frozen, validated :class:`BenchConfig` says how big every protocol of
:mod:`ahmp_ompl.bench.protocols` runs; :data:`PAPER` is the paper's (Buchholz et al., IROS 2025,
arXiv:2507.14099, Sec. IV), :data:`SMOKE` a small CI run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import InputError, OptionsError
from .problem import AHMP_BENCH_OPTIONS

__all__ = [
    "CONFIGS",
    "PAPER",
    "PAPER_AHMP_30K_S",
    "PAPER_PRM_5K_S",
    "PAPER_PRM_30K_S",
    "PAPER_RATIO_30K",
    "PAPER_TABLE1_AHMP",
    "PAPER_TABLE1_RRT",
    "SMOKE",
    "WHOLEBODY",
    "WHOLEBODY_SMOKE",
    "BenchConfig",
    "get_config",
    "pos_int",
]

# --- the paper's numbers (shared/DESIGN.md, "What the paper claims") ------------------------
#: PRM + A* total time of the multi-goal sequence at 5k and 30k samples, AHMP's at 30k (s).
PAPER_PRM_5K_S, PAPER_PRM_30K_S, PAPER_AHMP_30K_S = 0.1613, 5.6457, 2.2045
#: The headline ratio PRM / AHMP at 30k samples (5.6457 / 2.2045).
PAPER_RATIO_30K = 2.56
#: Table I: mean absolute joint error over 10 goals (rad), PRM vs AHMP and PRM vs RRT.
PAPER_TABLE1_AHMP = (0.28, 0.39)
PAPER_TABLE1_RRT = (0.47, 0.55)

# --- configuration ----------------------------------------------------------------------------
def pos_int(name: str, v: object, minimum: int = 1) -> None:
    """Raise OptionsError unless ``v`` is an int >= ``minimum`` (``name`` in the message)."""
    if isinstance(v, bool) or not isinstance(v, int) or v < minimum:
        raise OptionsError(f"BenchConfig.{name} must be an int >= {minimum}, got {v!r}")


def _pos_float(name: str, v: object) -> None:
    if isinstance(v, bool) or not isinstance(v, int | float) or not (math.isfinite(v) and v > 0):
        raise OptionsError(f"BenchConfig.{name} must be a finite number > 0, got {v!r}")


@dataclass(frozen=True)
class BenchConfig:
    """One benchmark configuration (all validated; see the module docstring for the protocols).

    Attributes:
        name: ``paper``, ``smoke``, ``wholebody``, ``wholebody-smoke`` or a user name.
        robot: ``uvms`` (heave + arm, the paper's 5-D space) or ``wholebody`` (the vehicle's x, y,
            heave and yaw + arm, 8-D, with the goals of ``tank_wholebody_goals.yaml``).
        samples: Fig. 6 roadmap sizes (milestones).
        goal_counts: Fig. 6 prefixes of the goal sequence (its length is the largest).
        seeds: seeded runs per roadmap size (seeds ``--seed`` .. ``--seed + seeds - 1``).
        seeds_at: reductions ``((max_samples, seeds), ...)`` overriding ``seeds`` for a size.
        train_cycles: cycles of the 10 tank goals in AHMP's training phase.
        goal_radius: (min, max) joint-space distance of the test goals from the trained ones.
        k_neighbors: PRM's k (OMPL default 10).
        connect_k: roadmap vertices tried when AHMP connects a start or goal (default that of
            :data:`~ahmp_ompl.bench.problem.AHMP_BENCH_OPTIONS`).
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
    robot: str = "uvms"
    samples: tuple[int, ...] = (1000, 5000, 10000, 30000)
    goal_counts: tuple[int, ...] = (1, 5, 10, 20, 50)
    seeds: int = 5
    seeds_at: tuple[tuple[int, int], ...] = ()
    train_cycles: int = 2
    goal_radius: tuple[float, float] = (0.3, 0.5)
    k_neighbors: int = AHMP_BENCH_OPTIONS.k_neighbors
    connect_k: int = AHMP_BENCH_OPTIONS.connect_k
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
        if self.robot not in ("uvms", "wholebody"):
            raise OptionsError(f"BenchConfig.robot must be 'uvms' or 'wholebody', got {self.robot!r}")
        for name in ("samples", "goal_counts"):
            vals = getattr(self, name)
            if not vals or any(isinstance(v, bool) or not isinstance(v, int) or v < 1 for v in vals):
                raise OptionsError(f"BenchConfig.{name} must be a non-empty tuple of ints >= 1, got {vals!r}")
            if list(vals) != sorted(set(vals)):
                raise OptionsError(f"BenchConfig.{name} must be strictly increasing, got {vals!r}")
        for name in ("seeds", "train_cycles", "k_neighbors", "connect_k", "table_samples", "table_tests",
                     "table_goals", "disturbance_samples", "disturbance_train_executions",
                     "disturbance_test_legs", "disturbance_trials"):
            pos_int(name, getattr(self, name))
        pos_int("table_points", self.table_points, 2)
        pos_int("disturbance_train_legs", self.disturbance_train_legs, 0)
        for name in ("ompl_query_time_limit_s", "tree_time_cap_s"):
            _pos_float(name, getattr(self, name))
        lo, hi = self.goal_radius
        if not (0 <= lo <= hi and hi > 0 and math.isfinite(hi)):
            raise OptionsError(f"BenchConfig.goal_radius must satisfy 0 <= min <= max, max > 0; got {self.goal_radius!r}")
        for s, n in self.seeds_at:
            if s not in self.samples:
                raise OptionsError(f"BenchConfig.seeds_at names {s} samples; sizes are {self.samples}")
            pos_int("seeds_at seeds", n)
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
#: The paper's protocol in 8-D on the whole-body UVMS (vehicle x, y, heave, yaw + arm): AHMP vs OMPL
#: PRM, RRT and RRTConnect at 5k / 10k / 30k milestones, the same outputs as ``paper``. Roadmaps in
#: 8-D cost far more to grow than in 5-D (longer edges checked at a finer certified step: about
#: 16 s per 1,000 milestones on this machine), hence fewer seeds and a 10k Table I.
WHOLEBODY = BenchConfig(
    "wholebody", robot="wholebody", samples=(5000, 10000, 30000), goal_counts=(1, 5, 10, 20), seeds=2,
    seeds_at=((30000, 1),), table_samples=5000, table_tests=3, disturbance_samples=5000,
    disturbance_train_legs=10, disturbance_test_legs=10, disturbance_trials=10,
)
#: The 8-D protocol at smoke size (a CI-sized run on the whole-body UVMS).
WHOLEBODY_SMOKE = BenchConfig(
    "wholebody-smoke", robot="wholebody", samples=(500,), goal_counts=(1, 5), seeds=1, table_samples=500,
    table_tests=1, table_goals=5, table_points=51, disturbance_samples=500, currents=(("high", 0.6),),
    disturbance_train_legs=2, disturbance_train_executions=2, disturbance_test_legs=2, disturbance_trials=3,
)
CONFIGS: dict[str, BenchConfig] = {c.name: c for c in (PAPER, SMOKE, WHOLEBODY, WHOLEBODY_SMOKE)}


def get_config(name: str) -> BenchConfig:
    """A named configuration (:data:`CONFIGS`)."""
    try:
        return CONFIGS[name]
    except KeyError:
        raise InputError(f"unknown bench config {name!r}; available: {', '.join(CONFIGS)}") from None
