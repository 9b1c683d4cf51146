"""The Bayesian-network experiment executed in MuJoCo (``ahmp bench --config bn-mujoco``).

The protocol of :mod:`ahmp_ompl.bench.bn` (same roadmaps, planners built the same way, the same
training policy and paired statistics), with every execution in the MuJoCo UVMS
(:mod:`ahmp_ompl.sim.mujoco_uvms`) instead of the disturbance model, and with held-out scenes:

* **Scenes** (``urdf/scenes/mj_*.yaml``), disjoint per split (:data:`SCENES`): training
  ``mj_gap_12`` (a 0.12 m gap between a riser and a block) and ``mj_two_risers`` (0.14 m between
  two pipes); validation ``mj_gap_16`` and ``mj_frame`` (two posts and a cross bar); test
  ``mj_gap_08``, ``mj_gap_20`` and ``mj_valve_panel``. Poses: the inspection poses of
  ``gap_goals.yaml`` that are collision-free in the scene; legs: the pose pairs whose straight
  motion collides or passes within :data:`TRADE_OFF_CLEARANCE` of a structure (both directions of a
  pair are legs of the same split), in a seeded order, the first ones solvable on the roadmap.
* **Conditions per leg**: a current heading drawn per leg (the same for every planner), a
  visibility from :attr:`BnMujocoConfig.visibilities` in turn, and the station-keeping error
  *read from the simulated controller* (its warm-up at the leg's start with the leg's first
  noise stream, which is exactly the warm-up of every execution k = 0 of the leg).
* **Planners**: ``ahmp_bn`` (the network trained on MuJoCo outcomes of the training scenes),
  ``ahmp_prior`` (the stated priors, never trained), ``prm_shortest``, ``clearance_penalty`` (a
  fixed, current-blind clearance cost :data:`PENALTY_P_SUCCESS` whose weight is chosen on the
  validation scenes at the strongest current), ``margin_schedule`` (a required clearance growing
  with the current, :func:`required_margin`), ``conservative`` (the trained network told the worst
  evidence). The network's thresholds and priors are those frozen in :mod:`ahmp_ompl.belief`.
* **Executions** with common random numbers: execution k of leg i in scene s at level l uses the
  seed ``[seed, 11, s, l, i, k]`` for every planner; identical paths are executed once.

Outputs: ``bn_legs.csv`` (every planned leg of every split), the trade-off curves over the
weights, the learning curve (snapshots of the training run), calibration bins and
``bn_mujoco_summary.json`` (:func:`summarize`).
"""

from __future__ import annotations

import bisect
import logging
import math
import multiprocessing as mp
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..belief import BayesianNetwork, BeliefOptions, Observation, PathFeatures
from ..errors import InputError, OptionsError
from ..planner import AHMP, AHMPOptions
from ..resources import data_dir
from ..roadmap import RoadmapOptions
from ..sim import ExecutionOptions, path_min_clearance, sample_path
from ..space import seed_ompl
from .bn import (
    BN_SUCCESS_FLOOR,
    CLEARANCE_STEP,
    EXPLORER_CAUTION,
    WORST_EVIDENCE,
    load_gap_goals,
    paired_stats,
)
from .config import pos_int
from .executors import prepare_worker
from .problem import AHMP_BENCH_OPTIONS, Problem, build_problem, make_ablation, make_ahmp
from .records import path_digest

logger = logging.getLogger(__name__)

__all__ = [
    "BN_MUJOCO_CONFIGS",
    "MJ_PLANNERS",
    "SCENES",
    "BnMujocoConfig",
    "get_bn_mujoco_config",
    "required_margin",
    "run_bn_mujoco",
    "summarize",
]

AHMP_BN, AHMP_PRIOR, PRM_SHORTEST = "ahmp_bn", "ahmp_prior", "prm_shortest"
CLEARANCE_PENALTY, MARGIN_SCHEDULE, CONSERVATIVE = "clearance_penalty", "margin_schedule", "conservative"
#: The planners, in table order.
MJ_PLANNERS = (AHMP_BN, AHMP_PRIOR, PRM_SHORTEST, CLEARANCE_PENALTY, MARGIN_SCHEDULE, CONSERVATIVE)
#: The scenes of each split (``urdf/scenes/<name>.yaml``), disjoint.
SCENES: dict[str, tuple[str, ...]] = {
    "train": ("mj_gap_12", "mj_two_risers"),
    "validation": ("mj_gap_16", "mj_frame"),
    "test": ("mj_gap_08", "mj_gap_20", "mj_valve_panel"),
}
#: A pose pair is a leg when its straight motion passes closer than this to a structure, m.
TRADE_OFF_CLEARANCE = 0.05
#: Joint-space step of that straight-motion clearance (0.1: ~4 cm at the tool; a screen, not a
#: certificate: the legs' paths are planned and executed, not assumed).
PAIR_CLEARANCE_STEP = 0.1
#: ``clearance_penalty``'s fixed P(success) of a motion per clearance bin (tight < 0.05 m,
#: moderate < 0.10 m, wide): a practitioner's "keep away from structures", blind to the current.
PENALTY_P_SUCCESS = (0.5, 0.85, 1.0)
PENALTY_THRESHOLDS = (0.05, 0.10)
#: ``margin_schedule``: required clearance MARGIN_BASE + MARGIN_PER_MPS x current (m): 3 cm in
#: still water, growing by 15 cm per m/s (a vehicle that drifts ~0.2 m at 0.8 m/s).
MARGIN_BASE_M, MARGIN_PER_MPS = 0.03, 0.15
#: ``margin_schedule``'s search weight (a margin violation costs ~7 per unit length: a hard rule).
MARGIN_WEIGHT = 10.0


def required_margin(current_mps: float) -> float:
    """``margin_schedule``'s required clearance at a current, m."""
    return MARGIN_BASE_M + MARGIN_PER_MPS * current_mps


class RuleBelief(BayesianNetwork):
    """A fixed rule in the network's place: P(success) of a motion per clearance bin, never learned."""

    def __init__(self, p_by_bin: tuple[float, float, float], thresholds: tuple[float, float]) -> None:
        super().__init__(BeliefOptions(clearance_thresholds=thresholds))
        self._rule = p_by_bin

    def p_success_at_clearance(self, observation: Observation, min_clearance: float) -> float:
        return float(self._rule[bisect.bisect_right(self.options.clearance_thresholds, float(min_clearance))])

    def p_success(self, observation: Observation, features: PathFeatures) -> float:
        return self.p_success_at_clearance(observation, features.min_clearance)

    def update(self, *args: Any, **kwargs: Any) -> None:  # a rule does not learn
        return None


@dataclass(frozen=True)
class BnMujocoConfig:
    """Size of the MuJoCo experiment (validated).

    Attributes:
        name: ``bn-mujoco``, ``bn-mujoco-smoke`` or a user name.
        samples: roadmap milestones per scene.
        levels: ``((name, current m/s), ...)``, calm first, strongest last.
        test_legs, executions: legs per test scene and executions per path at the strongest current.
        calm_executions: executions per test path at the other levels (``None``: ``executions``);
            the calm level is there for the length ratio (planning, no execution) and the calm
            success rates, which are far from the issue's target and need fewer executions.
        train_legs, train_executions: legs per training scene and executions per training path.
        validation_legs, validation_executions: legs per validation scene and executions.
        penalty_weights: ``clearance_penalty``'s weights (tuned on validation; the test curve).
        bn_weights: ``ahmp_bn``'s uncertainty weights of its test trade-off curve.
        w_uncertainty: ``ahmp_bn``'s weight in the main table (frozen).
        learning_points: outcomes learned at each learning-curve point.
        visibilities: visibilities given to the legs in turn.
        scenes: the scenes of each split, ``((split, (scene, ...)), ...)`` for train, validation
            and test, disjoint, a subset of :data:`SCENES` (default: all of them).
        warmup_s, settle_s: MuJoCo's station-keeping warm-up and settling per execution, s
            (``None``: :data:`~ahmp_ompl.sim.mujoco_uvms.WARMUP_S`, ``SETTLE_S``).
        test_chunks: each test scene's pose pairs are dealt into this many tasks (pair j into
            chunk j mod test_chunks), each building the scene's roadmap again (the same one, same
            seed): more tasks than processes keep ``--jobs`` busy. Part of the protocol (the
            planners' memories are per task), not of ``--jobs``.
    """

    name: str
    samples: int = 1500
    levels: tuple[tuple[str, float], ...] = (("calm", 0.0), ("medium", 0.4), ("strong", 0.8))
    test_legs: int = 34
    executions: int = 30
    calm_executions: int | None = None
    train_legs: int = 12
    train_executions: int = 4
    validation_legs: int = 8
    validation_executions: int = 10
    penalty_weights: tuple[float, ...] = (1.0, 3.0, 10.0, 30.0)
    bn_weights: tuple[float, ...] = (1.0, 10.0)
    w_uncertainty: float = 3.0
    learning_points: tuple[int, ...] = (0, 24, 48, 96)
    visibilities: tuple[float, ...] = (1.0, 0.6, 0.3)
    scenes: tuple[tuple[str, tuple[str, ...]], ...] = tuple(SCENES.items())
    warmup_s: float | None = None
    settle_s: float | None = None
    test_chunks: int = 1

    def __post_init__(self) -> None:
        for n in ("samples", "test_chunks", "test_legs", "executions", "train_legs", "train_executions", "validation_legs",
                  "validation_executions"):
            pos_int(n, getattr(self, n))
        if self.calm_executions is not None:
            pos_int("calm_executions", self.calm_executions)
        splits = dict(self.scenes)
        if sorted(splits) != sorted(SCENES) or len(splits) != len(self.scenes):
            raise OptionsError(f"BnMujocoConfig.scenes needs the splits {', '.join(SCENES)} once each, "
                               f"got {[k for k, _ in self.scenes]!r}")
        for split, names in splits.items():
            if not names or any(n not in SCENES[split] for n in names) or len(set(names)) != len(names):
                raise OptionsError(f"BnMujocoConfig.scenes[{split!r}] must be distinct scenes of "
                                   f"{', '.join(SCENES[split])}, got {names!r}")
        if len(self.levels) < 2 or any(not (math.isfinite(c) and c >= 0) for _, c in self.levels):
            raise OptionsError(f"BnMujocoConfig.levels needs >= 2 currents >= 0 m/s, got {self.levels!r}")
        if not self.penalty_weights or any(w <= 0 for w in (*self.penalty_weights, *self.bn_weights)):
            raise OptionsError("BnMujocoConfig weights must be > 0")
        pts = self.learning_points
        if not pts or list(pts) != sorted(set(pts)) or pts[0] < 0 or pts[-1] > self.train_outcomes:
            raise OptionsError(f"BnMujocoConfig.learning_points must increase from >= 0 to at most "
                               f"{self.train_outcomes} outcomes, got {pts!r}")
        if not self.visibilities or any(not 0 <= v <= 1 for v in self.visibilities):
            raise OptionsError("BnMujocoConfig.visibilities must be in [0, 1]")
        for name in ("warmup_s", "settle_s"):
            v = getattr(self, name)
            if v is not None and not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise OptionsError(f"BnMujocoConfig.{name} must be None or a finite number >= 0, got {v!r}")

    def split_scenes(self, split: str) -> tuple[str, ...]:
        """The scenes of ``split`` (train, validation or test) in this run."""
        return dict(self.scenes)[split]

    def level_executions(self, level: int) -> int:
        """Executions per test path at level index ``level`` (the strongest is the last)."""
        if level == len(self.levels) - 1 or self.calm_executions is None:
            return self.executions
        return self.calm_executions

    @property
    def train_outcomes(self) -> int:
        """Outcomes the trained network learns (every training scene)."""
        return len(self.split_scenes("train")) * self.train_legs * self.train_executions


#: The strongest current of the protocol, m/s, chosen on the TRAINING and VALIDATION scenes only
#: (``scripts/mujoco_current_pilot.py``, seed 0, 8 legs per scene, 6 executions; the test scenes
#: were never loaded): the strongest of 0.2-0.7 m/s at which the better of prm_shortest and
#: clearance_penalty still succeeds half the time (0.5 m/s: 45 % / 52 %, with +11 pp for the
#: clearance-keeping path on the legs where the paths differ; at 0.6 m/s 39 % / 38 % and no
#: difference left: nearly everything fails whatever the path, as 0.8 m/s did).
STRONG_CURRENT_MPS = 0.5
#: The full experiment, the issue's size: calm water and the strongest current, 3 test scenes x
#: 34 legs (17 pose pairs each: 102 legs, 51 pairs), 30 executions per path at 0.5 m/s and 10 in
#: calm water (there the length ratio is the question, and it needs no execution), 192 training
#: outcomes, the test scenes' pairs dealt into 4 tasks each (12 tasks for --jobs 2). Sized from
#: ``scripts/bench_mujoco_cost.py --protocol 4`` (the test task on 4 legs of a validation scene):
#: 43 CPU s per test leg (108 executions simulated per leg for the table, the curves and the
#: learning points, identical paths sharing theirs; 0.40 CPU s each), ~4,700 CPU s in all: ~39
#: min with --jobs 2 on an idle machine, inside the issue's 90 min at a machine load of ~4.
BN_MUJOCO = BnMujocoConfig("bn-mujoco", samples=1000, levels=(("calm", 0.0), ("strong", STRONG_CURRENT_MPS)),
                           test_legs=34, executions=30, calm_executions=10, train_legs=16, train_executions=6,
                           validation_legs=6, validation_executions=10, penalty_weights=(1.0, 3.0, 10.0, 30.0), bn_weights=(1.0, 10.0),
                           learning_points=(0, 96, 192), test_chunks=4)
#: The run of docs/results_mujoco.md, sized to what this shared machine gave in the session (load
#: 9-10 on 2 cores): the same protocol with smaller roadmaps (600 milestones), 8 legs per test
#: scene (4 pose pairs: 24 legs, 12 pairs), 10 executions per path, 96 training outcomes, 4
#: validation legs per scene. Its CIs are wide; it is not the issue's target size.
BN_MUJOCO_MEDIUM = BnMujocoConfig("bn-mujoco-medium", samples=600,
                                  levels=(("calm", 0.0), ("strong", STRONG_CURRENT_MPS)), test_legs=8, executions=10,
                                  train_legs=8, train_executions=6, validation_legs=4, validation_executions=6,
                                  penalty_weights=(1.0, 3.0, 10.0, 30.0), bn_weights=(1.0, 10.0),
                                  learning_points=(0, 48, 96), test_chunks=2)
#: The CI run: every stage (train, validate the penalty weight, test every planner, the summary)
#: on one scene per split, with tiny roadmaps (250 milestones still give the scenes' legs) and
#: short executions (1 s warm-up, no settling): its cost is three roadmap builds and a few dozen
#: MuJoCo executions of a few seconds of trajectory. Numbers from it mean nothing.
BN_MUJOCO_SMOKE = BnMujocoConfig(
    "bn-mujoco-smoke", samples=250, levels=(("calm", 0.0), ("strong", 0.8)), test_legs=1, executions=2,
    train_legs=2, train_executions=2, validation_legs=1, validation_executions=1, penalty_weights=(1.0, 3.0),
    bn_weights=(), learning_points=(0, 4), visibilities=(1.0,),
    scenes=(("train", ("mj_gap_12",)), ("validation", ("mj_gap_16",)), ("test", ("mj_gap_20",))),
    warmup_s=1.0, settle_s=0.0)
BN_MUJOCO_CONFIGS: dict[str, BnMujocoConfig] = {c.name: c for c in (BN_MUJOCO, BN_MUJOCO_MEDIUM, BN_MUJOCO_SMOKE)}


def get_bn_mujoco_config(name: str) -> BnMujocoConfig:
    """A named configuration of :data:`BN_MUJOCO_CONFIGS`."""
    try:
        return BN_MUJOCO_CONFIGS[name]
    except KeyError:
        raise InputError(f"unknown bn-mujoco config {name!r}; available: {', '.join(BN_MUJOCO_CONFIGS)}") from None


# --- one scene --------------------------------------------------------------------------------
Leg = tuple[np.ndarray, np.ndarray, str]  # start, goal, label


@dataclass
class _Scene:
    name: str
    index: int
    problem: Problem
    sim: Any
    legs: list[Leg]
    base: AHMPOptions = AHMP_BENCH_OPTIONS
    execution: ExecutionOptions = ExecutionOptions()

    def bn_options(self, w: float) -> AHMPOptions:
        return replace(self.base, w_uncertainty=w, use_belief=True, clearance_links=None,
                       success_floor=BN_SUCCESS_FLOOR)


def _scene_index(name: str) -> int:
    every = [s for split in SCENES.values() for s in split]
    return every.index(name)


def _load_scene(name: str, cfg: BnMujocoConfig, seed: int, n_legs: int) -> _Scene:
    from ..sim.mujoco_uvms import MujocoUVMS

    seed_ompl(seed)
    path = data_dir() / "scenes" / f"{name}.yaml"
    problem = build_problem(RoadmapOptions(max_samples=cfg.samples, seed=seed, connect_k=AHMP_BENCH_OPTIONS.connect_k),
                            scene=path)
    ctx = problem.ctx
    tasks = load_gap_goals()
    free_p = [i for i, q in enumerate(tasks.port) if ctx.exact_checker.is_valid(q)]
    free_s = [j for j, q in enumerate(tasks.starboard) if ctx.exact_checker.is_valid(q)]
    pairs = [(i, j) for i in free_p for j in free_s
             if path_min_clearance(ctx, np.stack([tasks.port[i], tasks.starboard[j]]), PAIR_CLEARANCE_STEP)
             < TRADE_OFF_CLEARANCE]
    order = np.random.default_rng([seed, 12, _scene_index(name)]).permutation(len(pairs))
    probe = make_ablation(ctx, problem.shared, AHMP_BENCH_OPTIONS)
    legs: list[Leg] = []
    for k in order:
        i, j = pairs[k]
        a, b = tasks.port[i], tasks.starboard[j]
        if probe.query(a, b).solved and probe.query(b, a).solved:
            legs += [(a, b, f"p{i}-s{j}"), (b, a, f"s{j}-p{i}")]
        if len(legs) >= n_legs:
            break
    if len(legs) < n_legs:
        logger.warning("bn-mujoco: %s has %d of %d legs", name, len(legs), n_legs)
    from ..sim.mujoco_uvms import MujocoOptions

    opts = MujocoOptions()
    if cfg.warmup_s is not None:
        opts = replace(opts, warmup_s=cfg.warmup_s)
    if cfg.settle_s is not None:
        opts = replace(opts, settle_s=cfg.settle_s)
    sim = MujocoUVMS(ctx.robot.urdf_path, path, options=opts)
    return _Scene(name, _scene_index(name), problem, sim, legs[:n_legs])


def _conditions(sc: _Scene, cfg: BnMujocoConfig, seed: int, level: int, leg_no: int
                ) -> tuple[Observation, Any, list[int]]:
    """The leg's observation (current, visibility, the controller's station-keeping reading), its
    current and the seed key of its executions."""
    from ..sim.mujoco_uvms import Current

    speed = cfg.levels[level][1]
    heading = float(np.random.default_rng([seed, 13, sc.index, level, leg_no]).uniform(0.0, 360.0))
    vis = cfg.visibilities[leg_no % len(cfg.visibilities)]
    current = Current(speed, heading)
    key = [seed, 11, sc.index, level, leg_no]
    start = sc.legs[leg_no][0]
    hold = sc.sim.execute(np.array([0.0]), start[None, :], list(sc.problem.ctx.robot.joint_names),
                          current=current, visibility=vis, seed=[*key, 0])
    obs = Observation(current_speed=speed, visibility=vis, station_keeping_error=hold.station_keeping_error_m)
    return obs, current, key


class _Executor:
    """MuJoCo executions of paths, memoized per (path, execution): identical paths of several
    planners on a leg are executed once (their outcomes are identical by construction)."""

    def __init__(self, sc: _Scene) -> None:
        self.sc = sc
        self._memo: dict[tuple[str, tuple[int, ...]], Any] = {}
        #: executions simulated (the rest were shared)
        self.simulated = 0

    def run(self, path: np.ndarray, current: Any, visibility: float, key: Sequence[int], n: int) -> list[Any]:
        digest = path_digest(path)
        ctx = self.sc.problem.ctx
        times: np.ndarray | None = None
        out = []
        for k in range(n):
            mk = (digest, (*key, k))
            if mk not in self._memo:
                if times is None:
                    times, pos = sample_path(ctx, path, self.sc.execution)
                self.simulated += 1
                self._memo[mk] = self.sc.sim.execute(times, pos, list(ctx.robot.joint_names), current=current,
                                                     visibility=visibility, seed=list(mk[1]))
            out.append(self._memo[mk])
        return out


def _row(sc: _Scene, ex: _Executor, planner: AHMP, name: str, split: str, level: tuple[str, float], leg_no: int,
         obs: Observation, current: Any, key: Sequence[int], n: int, evidence: Observation | None = None,
         predictor: BayesianNetwork | None = None, weight: float = math.nan) -> dict[str, Any]:
    a, b, label = sc.legs[leg_no]
    res = planner.query(a, b, observation=evidence if evidence is not None else obs)
    row: dict[str, Any] = {"scene": sc.name, "split": split, "level": level[0], "current_mps": level[1],
                           "heading_deg": current.heading_deg, "visibility": obs.visibility,
                           "skerr_m": obs.station_keeping_error, "planner": name, "weight": weight, "leg": leg_no,
                           "pair": label, "executions": n}
    if not res.solved or res.path is None:
        row.update(solved=False, successes=0, contacts=0, length=math.nan, min_clearance=math.nan,
                   p_pred=math.nan, digest="", tcp_error_m=math.nan, tool_failures=0, contact_links="",
                   max_offset_m=math.nan, duration_s=math.nan)
        return row
    outs = ex.run(res.path, current, obs.visibility, key, n)
    clear = path_min_clearance(sc.problem.ctx, res.path, CLEARANCE_STEP)
    p_pred = math.nan
    if predictor is not None:
        p_pred = predictor.p_success(obs, PathFeatures(float(res.length), clear))
    row.update(solved=True, successes=sum(o.success for o in outs), contacts=sum(o.contact for o in outs),
               length=float(res.length), min_clearance=clear, p_pred=p_pred, digest=path_digest(res.path),
               tcp_error_m=float(np.mean([o.tcp_error_m for o in outs])),
               tool_failures=sum(not o.success and not o.contact for o in outs),
               contact_links=_contact_links(outs), max_offset_m=float(np.mean([o.max_vehicle_offset_m for o in outs])),
               duration_s=float(outs[0].duration_s) if outs else math.nan)
    row["_oks"] = [bool(o.success) for o in outs]
    return row


def _contact_links(outs: Sequence[Any]) -> str:
    """``link:n;...``: the robot links that touched the scene and in how many executions (sorted)."""
    count: dict[str, int] = {}
    for o in outs:
        for link in {pair.split("|", 1)[0].split("/", 1)[0] for pair in o.contact_pairs}:
            count[link] = count.get(link, 0) + 1
    return ";".join(f"{k}:{v}" for k, v in sorted(count.items()))


# --- tasks ------------------------------------------------------------------------------------
Sample = tuple[Observation, PathFeatures, bool]


def train_schedule(n_legs: int, n_levels: int) -> list[tuple[int, int]]:
    """(level, explorer) of each training leg: the levels in turn, the explorer (0 on length, 1
    cautious) switching after every round of levels, so that every explorer meets every level
    (with ``i % 2`` for the explorer and an even number of levels the cautious explorer only
    ever saw the strong current and the length one only calm water: the network then learned
    nothing about tight paths in a current)."""
    return [(i % n_levels, (i // n_levels) % 2) for i in range(n_legs)]


def train_task(cfg: BnMujocoConfig, seed: int, name: str) -> tuple[list[Sample], list[dict[str, Any]]]:
    """MuJoCo outcomes in a training scene from bn.py's fixed exploration policy (two networks at
    the stated priors, one on length, one cautious, never updated), levels in turn."""
    sc = _load_scene(name, cfg, seed, cfg.train_legs)
    ctx, shared = sc.problem.ctx, sc.problem.shared
    explorers = [make_ahmp(ctx, shared, sc.bn_options(0.0), belief=BayesianNetwork()),
                 make_ahmp(ctx, shared, sc.bn_options(EXPLORER_CAUTION), belief=BayesianNetwork())]
    ex = _Executor(sc)
    data: list[Sample] = []
    rows = []
    for i, (level, e) in enumerate(train_schedule(len(sc.legs), len(cfg.levels))):
        obs, current, key = _conditions(sc, cfg, seed, level, i)
        row = _row(sc, ex, explorers[e], f"explorer_{'length' if e == 0 else 'cautious'}", "train",
                   cfg.levels[level], i, obs, current, key, cfg.train_executions)
        rows.append(row)
        if row["solved"]:
            feats = PathFeatures(row["length"], row["min_clearance"])  # as the test's predictions
            data += [(obs, feats, ok) for ok in row["_oks"]]
    return data, rows


def _penalty_planner(sc: _Scene, w: float) -> AHMP:
    return make_ahmp(sc.problem.ctx, sc.problem.shared, sc.bn_options(w),
                     belief=RuleBelief(PENALTY_P_SUCCESS, PENALTY_THRESHOLDS))


def _margin_planner(sc: _Scene, current: float) -> AHMP:
    m = required_margin(current)
    return make_ahmp(sc.problem.ctx, sc.problem.shared, sc.bn_options(MARGIN_WEIGHT),
                     belief=RuleBelief((1e-3, 1e-3, 1.0), (m / 2, m)))


def validation_task(cfg: BnMujocoConfig, seed: int, name: str) -> list[dict[str, Any]]:
    """``clearance_penalty`` at every weight on a validation scene at the strongest current."""
    sc = _load_scene(name, cfg, seed, cfg.validation_legs)
    ex = _Executor(sc)
    level = len(cfg.levels) - 1
    rows = []
    for i in range(len(sc.legs)):
        obs, current, key = _conditions(sc, cfg, seed, level, i)
        for w in cfg.penalty_weights:
            rows.append(_row(sc, ex, _penalty_planner(sc, w), CLEARANCE_PENALTY, "validation", cfg.levels[level], i,
                             obs, current, key, cfg.validation_executions, weight=w))
    return rows


def _learn(data: Sequence[Sample], upto: int | None = None) -> BayesianNetwork:
    net = BayesianNetwork()
    for obs, feats, ok in data[:upto]:
        net.update(obs, feats, ok)
    return net


def test_task(cfg: BnMujocoConfig, seed: int, name: str, data: list[Sample], penalty_w: float, chunk: int = 0
              ) -> dict[str, Any]:
    """The test of one held-out scene (its pose pairs of ``chunk``, :attr:`BnMujocoConfig.test_chunks`):
    every planner at every level; the trade-off curves and the learning curve at the strongest level."""
    sc = _load_scene(name, cfg, seed, cfg.test_legs)
    ctx, shared = sc.problem.ctx, sc.problem.shared
    ex = _Executor(sc)
    net = _learn(data)
    prior = BayesianNetwork()
    rows, curves, learning = [], [], []
    strong = len(cfg.levels) - 1
    for lv, (lname, speed) in enumerate(cfg.levels):
        arms: dict[str, tuple[AHMP, BayesianNetwork | None, Observation | None]] = {
            AHMP_BN: (make_ahmp(ctx, shared, sc.bn_options(cfg.w_uncertainty), belief=_learn(data)), net, None),
            AHMP_PRIOR: (make_ahmp(ctx, shared, sc.bn_options(cfg.w_uncertainty), belief=BayesianNetwork()), prior, None),
            PRM_SHORTEST: (make_ablation(ctx, shared, sc.base), None, None),
            CLEARANCE_PENALTY: (_penalty_planner(sc, penalty_w), None, None),
            MARGIN_SCHEDULE: (_margin_planner(sc, speed), None, None),
            CONSERVATIVE: (make_ahmp(ctx, shared, sc.bn_options(cfg.w_uncertainty), belief=_learn(data)), net,
                           WORST_EVIDENCE),
        }
        for i in range(len(sc.legs)):
            if (i // 2) % cfg.test_chunks != chunk:  # legs 2j and 2j + 1 are pose pair j
                continue
            obs, current, key = _conditions(sc, cfg, seed, lv, i)
            for p in MJ_PLANNERS:
                planner, pred, evidence = arms[p]
                w = penalty_w if p == CLEARANCE_PENALTY else cfg.w_uncertainty if p in (AHMP_BN, AHMP_PRIOR) else math.nan
                rows.append(_row(sc, ex, planner, p, "test", (lname, speed), i, obs, current, key,
                                 cfg.level_executions(lv), evidence=evidence, predictor=pred, weight=w))
            if lv != strong:
                continue
            for w in cfg.penalty_weights:
                curves.append(_row(sc, ex, _penalty_planner(sc, w), CLEARANCE_PENALTY, "test", (lname, speed), i,
                                   obs, current, key, cfg.executions, weight=w))
            for w in cfg.bn_weights:
                curves.append(_row(sc, ex, make_ahmp(ctx, shared, sc.bn_options(w), belief=_learn(data)), AHMP_BN,
                                   "test", (lname, speed), i, obs, current, key, cfg.executions, predictor=net, weight=w))
            for n in cfg.learning_points:
                snap = _learn(data, n)
                r = _row(sc, ex, make_ahmp(ctx, shared, sc.bn_options(cfg.w_uncertainty), belief=snap), AHMP_BN,
                         "test", (lname, speed), i, obs, current, key, cfg.executions, predictor=snap,
                         weight=cfg.w_uncertainty)
                r["outcomes_learned"] = n
                learning.append(r)
    return {"rows": rows, "curves": curves, "learning": learning, "simulated": ex.simulated}


def _run(kind: str, cfg: BnMujocoConfig, seed: int, name: str, *extra: Any) -> Any:
    logging.getLogger("ahmp_ompl").setLevel(logging.WARNING)
    if kind == "train":
        return train_task(cfg, seed, name)
    if kind == "validation":
        return validation_task(cfg, seed, name)
    return test_task(cfg, seed, name, *extra)


@dataclass
class BnMujocoResult:
    """Everything one run measured."""

    config: BnMujocoConfig
    seed: int
    legs: list[dict[str, Any]]
    curves: list[dict[str, Any]]
    learning: list[dict[str, Any]]
    penalty_weight: float
    train_outcomes: int
    wall_time_s: float = 0.0
    command: str = ""
    test_simulated: int = 0


def tune_penalty_weight(rows: Sequence[dict[str, Any]], weights: Sequence[float]) -> float:
    """The validation weight of ``clearance_penalty`` with the highest success rate (ties: the
    smaller weight, i.e. the shorter paths)."""
    best, best_rate = weights[0], -1.0
    for w in weights:
        sel = [r for r in rows if r["weight"] == w and r["solved"]]
        rate = sum(r["successes"] for r in sel) / max(1, sum(r["executions"] for r in sel))
        if rate > best_rate + 1e-12:
            best, best_rate = w, rate
    return float(best)


def run_bn_mujoco(cfg: BnMujocoConfig, *, seed: int = 0, jobs: int = 1, command: str = "",
                  on_done: Callable[[str, int, int], None] | None = None) -> BnMujocoResult:
    """Training and validation scenes first (in parallel), then the test scenes with the trained
    network and the tuned weight; ``jobs`` spawn processes. Results do not depend on ``jobs``."""
    pos_int("jobs", jobs)
    t0 = time.perf_counter()
    first = ([("train", s) for s in cfg.split_scenes("train")]
             + [("validation", s) for s in cfg.split_scenes("validation")])
    tests = cfg.split_scenes("test")
    total = len(first) + len(tests) * cfg.test_chunks
    done = 0
    ctx = mp.get_context("spawn")
    with ProcessPoolExecutor(max_workers=jobs, mp_context=ctx, max_tasks_per_child=1,
                             initializer=prepare_worker, initargs=(logging.getLogger().level,)) as pool:
        futs = [pool.submit(_run, kind, cfg, seed, s) for kind, s in first]
        results = []
        for (kind, s), f in zip(first, futs, strict=True):
            results.append(f.result())
            done += 1
            if on_done is not None:
                on_done(f"{kind} {s}", done, total)
    data: list[Sample] = []
    legs: list[dict[str, Any]] = []
    for (kind, _), res in zip(first, results, strict=True):
        if kind == "train":
            data += res[0]
            legs += res[1]
        else:
            legs += res
    weight = tune_penalty_weight([r for r in legs if r["split"] == "validation"], cfg.penalty_weights)
    chunks = [(s, c) for s in tests for c in range(cfg.test_chunks)]
    with ProcessPoolExecutor(max_workers=jobs, mp_context=ctx, max_tasks_per_child=1,
                             initializer=prepare_worker, initargs=(logging.getLogger().level,)) as pool:
        futs = [pool.submit(_run, "test", cfg, seed, s, data, weight, c) for s, c in chunks]
        curves, learning = [], []
        simulated = 0
        for (s, c), f in zip(chunks, futs, strict=True):
            out = f.result()
            simulated += out["simulated"]
            legs += out["rows"]
            curves += out["curves"]
            learning += out["learning"]
            done += 1
            if on_done is not None:
                on_done(f"test {s}" + (f" part {c + 1}/{cfg.test_chunks}" if cfg.test_chunks > 1 else ""), done,
                        total)
    return BnMujocoResult(cfg, seed, legs, curves, learning, weight, len(data),
                          wall_time_s=time.perf_counter() - t0, command=command, test_simulated=simulated)


# --- summary ----------------------------------------------------------------------------------
def _rates(rows: Sequence[dict[str, Any]], planners: Sequence[str]) -> tuple[list[tuple[str, int]], dict[str, Any]]:
    by = {p: {(r["scene"], r["leg"]): r for r in rows if r["planner"] == p} for p in planners}
    keys = sorted(set.intersection(*(set(by[p]) for p in planners)))
    keys = [k for k in keys if all(by[p][k]["solved"] for p in planners)]
    return keys, by


def pose_pair(scene: str, label: str) -> tuple[str, str]:
    """The pose pair of a leg (``p3-s5`` and ``s5-p3`` are one pair, in its scene)."""
    return scene, "-".join(sorted(str(label).split("-")))


def pair_means(keys: Sequence[tuple[str, int]], rows: dict[tuple[str, int], dict[str, Any]],
               values: np.ndarray) -> np.ndarray:
    """``values`` (one per leg of ``keys``) averaged over the legs of each pose pair, in a fixed
    order: the unit the bootstrap resamples (the two directions of a pair share poses, scene and
    structure, so they are not independent)."""
    groups: dict[tuple[str, str], list[float]] = {}
    for k, v in zip(keys, values, strict=True):
        groups.setdefault(pose_pair(k[0], rows[k]["pair"]), []).append(float(v))
    return np.array([np.mean(groups[g]) for g in sorted(groups)])


def summarize(result: BnMujocoResult) -> dict[str, Any]:
    """Per level: success rate and mean length per planner on the test scenes; paired
    differences (95 % bootstrap CI over pose pairs, :func:`pair_means`) of ``ahmp_bn`` against every other planner; the
    calibration of ``ahmp_bn`` and ``ahmp_prior``; the learning curve; the trade-off points."""
    cfg = result.config
    test = [r for r in result.legs if r["split"] == "test"]
    levels: dict[str, Any] = {}
    for lv, (name, current) in enumerate(cfg.levels):
        rows = [r for r in test if r["level"] == name]
        keys, by = _rates(rows, MJ_PLANNERS)
        rate = {p: np.array([by[p][k]["successes"] / by[p][k]["executions"] for k in keys]) for p in MJ_PLANNERS}
        length = {p: np.array([by[p][k]["length"] for k in keys]) for p in MJ_PLANNERS}
        pairs = {p: pair_means(keys, by[AHMP_BN], rate[p]) for p in MJ_PLANNERS}
        entry: dict[str, Any] = {"current_mps": current, "legs": len(keys), "pose_pairs": len(pairs[AHMP_BN]),
                                 "executions_per_leg": cfg.level_executions(lv),
                                 "planners": {}, "paired": {}}
        for p in MJ_PLANNERS:
            entry["planners"][p] = {"success_rate": float(rate[p].mean()) if keys else math.nan,
                                    "length_mean": float(length[p].mean()) if keys else math.nan,
                                    "contacts": int(sum(by[p][k]["contacts"] for k in keys))}
        for other in MJ_PLANNERS[1:]:
            st = paired_stats(pairs[AHMP_BN], pairs[other], result.seed)
            ratio = float(length[AHMP_BN].sum() / length[other].sum()) if keys else math.nan
            entry["paired"][f"{AHMP_BN}-{other}"] = {
                "success_diff_pp": 100 * st["mean"], "ci_low_pp": 100 * st["ci_low"], "ci_high_pp": 100 * st["ci_high"],
                "p_value": st["p_value"], "length_ratio_of_totals": ratio,
                "legs_with_other_path": int(sum(by[AHMP_BN][k]["digest"] != by[other][k]["digest"] for k in keys))}
        levels[name] = entry
    calibration: dict[str, Any] = {}
    edges = [0.0, 0.5, 0.7, 0.8, 0.9, 0.95, 1.0001]
    for p in (AHMP_BN, AHMP_PRIOR):
        rows = [r for r in test if r["planner"] == p and r["solved"] and not math.isnan(r["p_pred"])]
        bins = []
        for lo, hi in zip(edges[:-1], edges[1:], strict=True):
            sel = [r for r in rows if lo <= r["p_pred"] < hi]
            if sel:
                bins.append({"p_low": lo, "p_high": min(hi, 1.0), "legs": len(sel),
                             "executions": int(sum(r["executions"] for r in sel)),
                             "predicted": float(np.mean([r["p_pred"] for r in sel])),
                             "observed": sum(r["successes"] for r in sel) / sum(r["executions"] for r in sel)})
        calibration[p] = bins
    learning = []
    strong_name = cfg.levels[-1][0]
    ref = {(r["scene"], r["leg"]): r for r in test if r["planner"] == PRM_SHORTEST and r["level"] == strong_name}
    for n in cfg.learning_points:
        rows = [r for r in result.learning if r["outcomes_learned"] == n and r["solved"]]
        keys = [(r["scene"], r["leg"]) for r in rows if (r["scene"], r["leg"]) in ref and ref[(r["scene"], r["leg"])]["solved"]]
        mine = {(r["scene"], r["leg"]): r for r in rows}
        a = np.array([mine[k]["successes"] / mine[k]["executions"] for k in keys])
        b = np.array([ref[k]["successes"] / ref[k]["executions"] for k in keys])
        st = paired_stats(pair_means(keys, mine, a), pair_means(keys, mine, b), result.seed)
        learning.append({"outcomes": n, "legs": len(keys), "success_rate": float(a.mean()) if keys else math.nan,
                         "diff_vs_prm_pp": 100 * st["mean"], "ci_low_pp": 100 * st["ci_low"],
                         "ci_high_pp": 100 * st["ci_high"],
                         "length_mean": float(np.mean([mine[k]["length"] for k in keys])) if keys else math.nan})
    curves = []
    for p, w in sorted({(r["planner"], r["weight"]) for r in result.curves}):
        sel = [r for r in result.curves if r["planner"] == p and r["weight"] == w and r["solved"]]
        curves.append({"planner": p, "weight": w, "legs": len(sel),
                       "success_rate": float(np.mean([r["successes"] / r["executions"] for r in sel])) if sel else math.nan,
                       "length_mean": float(np.mean([r["length"] for r in sel])) if sel else math.nan})
    strong_rows = [r for r in test if r["level"] == strong_name]
    for p in MJ_PLANNERS:
        sel = [r for r in strong_rows if r["planner"] == p and r["solved"]]
        curves.append({"planner": p, "weight": "table", "legs": len(sel),
                       "success_rate": float(np.mean([r["successes"] / r["executions"] for r in sel])) if sel else math.nan,
                       "length_mean": float(np.mean([r["length"] for r in sel])) if sel else math.nan})
    trained_minus_prior = levels[strong_name]["paired"][f"{AHMP_BN}-{AHMP_PRIOR}"]
    return {"config": cfg.name, "seed": result.seed, "command": result.command, "wall_time_s": result.wall_time_s,
            "scenes": dict(cfg.scenes), "planners": list(MJ_PLANNERS), "train_outcomes": result.train_outcomes,
            "clearance_penalty_weight": result.penalty_weight, "w_uncertainty": cfg.w_uncertainty,
            "levels": levels, "trained_minus_prior_strong": trained_minus_prior, "calibration": calibration,
            "learning_curve": learning, "tradeoff": curves,
            "executions_total": int(sum(r["executions"] for r in result.legs if r["solved"])),
            "test_executions_simulated": result.test_simulated}
