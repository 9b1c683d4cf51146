"""The Bayesian-network experiment (``ahmp bench --config bn``): does the network change outcomes?

The question (issue 10): with a disturbance model a UVMS engineer accepts (the floating base pushed
around by the current, :mod:`ahmp_ompl.sim.disturbance`) and tasks with a real trade-off (the gap
scene ``urdf/scenes/gap.yaml``: a riser pipe and a block with a 0.105 m gap between them; the
inspection poses of ``gap_goals.yaml`` on both sides), does AHMP with the network succeed more
often than planners that ignore the evidence, without paying for it in calm water?

**Planners** (all on ONE roadmap of ``samples`` milestones per task, same connections):

* ``ahmp_bn`` — AHMP with the trained network: it gates reuse and weighs the network's
  uncertainty in the search cost (``w_uncertainty``) under the level's evidence;
* ``ahmp_no_bn`` — AHMP with its HMS on path length, network off;
* ``conservative`` — AHMP with the same trained network, always told the worst evidence
  (:data:`WORST_EVIDENCE`): the safest path whatever the water does;
* ``prm_shortest`` — the roadmap's shortest path (A*, HMS off).

**Legs.** The goal file's ``legs``: the port / starboard pose pairs whose straight motion collides
or passes within 0.05 m of a structure (the tasks with a trade-off; on the others every planner
takes the same clear straight motion), each in both directions.

**Training.** The training outcomes come from a fixed exploration policy, identically in every
task (same seed): two AHMP planners with networks at the stated priors that are never updated —
one on path length, one cautious — take ``train_legs`` legs in turn and execute each path
``train_executions`` times at the current levels in turn. So the network sees tight and wide
paths at every current, and networks with other priors learn from the same outcomes. The network is then frozen for the test (test outcomes are not learned:
the legs stay exchangeable, which the paired statistics need).

**Test.** Per level, ``test_legs`` legs (none a training leg, the same legs at every level); each planner's path of a leg is executed ``executions`` times with
common random numbers: execution k of leg i uses ``rng([seed, 2, level, i, k])`` for every
planner. Statistics over legs (the unit that is resampled): success rate per planner; the paired
difference of ``ahmp_bn`` against each other planner in percentage points with a 95 % bootstrap
CI (``BOOTSTRAP_RESAMPLES`` resamples of legs) and a two-sided sign-flip permutation p-value
(``PERMUTATION_ROUNDS`` flips); the mean length and the ratio of total lengths.

**Learning curve.** Success of ``ahmp_bn`` at the high level against the number of outcomes the
network has learned (snapshots of one training run at ``learning_points``), on ``learning_legs``
legs, with ``prm_shortest`` on the same legs as the reference; once from the stated priors and
once from a Success CPD that starts uniform (the network knows how the sensors drive the
disturbance, not what the disturbance does to a motion near a structure).

Test, learning and adaptation legs are the first candidates (after the training legs) whose ends
join one component of the task's roadmap; the unsolvable ones are skipped, the same at every level.

**Adaptation.** One trained ``ahmp_bn`` plans the same ``adaptation_legs`` legs in four phases,
calm -> rough -> calm -> rough (the low and high levels), keeping its HMS; per phase the mean
clearance and length of its paths, where they came from (a repeated level should be answered
from memory) and how many legs changed path against the phase before.
"""

from __future__ import annotations

import logging
import math
import multiprocessing as mp
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ..ahmp.cost import MOTION_CLEARANCE_STEP
from ..belief import SUCCESS_PRIORS, BayesianNetwork, BeliefOptions, Observation, PathFeatures
from ..errors import InputError, OptionsError
from ..planner import AHMP, AHMPOptions
from ..resources import data_dir
from ..roadmap import RoadmapOptions
from ..sim import (
    DisturbanceOptions,
    DisturbanceSimulator,
    ExecutionOptions,
    execute_path,
    path_min_clearance,
)
from ..space import seed_ompl
from .config import pos_int
from .executors import prepare_worker
from .problem import AHMP_BENCH_OPTIONS, Problem, build_problem, make_ablation, make_ahmp
from .records import path_digest

logger = logging.getLogger(__name__)

__all__ = [
    "BN_CONFIGS",
    "BN_PLANNERS",
    "BnConfig",
    "BnResult",
    "GAP_GOALS_FILE",
    "GapTasks",
    "GAP_SCENE_FILE",
    "WORST_EVIDENCE",
    "get_bn_config",
    "load_gap_goals",
    "paired_stats",
    "run_bn",
]

AHMP_BN, AHMP_NO_BN, CONSERVATIVE, PRM_SHORTEST = "ahmp_bn", "ahmp_no_bn", "conservative", "prm_shortest"
#: The experiment's planners, in table order.
BN_PLANNERS = (AHMP_BN, AHMP_NO_BN, CONSERVATIVE, PRM_SHORTEST)
#: The scene and goal set of the experiment (in ``urdf/scenes/``).
GAP_SCENE_FILE, GAP_GOALS_FILE = "gap.yaml", "gap_goals.yaml"
#: The evidence the conservative planner always plans under: a 1 m/s current (beyond the high
#: level), opaque water and a 0.3 m station-keeping error reading.
WORST_EVIDENCE = Observation(current_speed=1.0, visibility=0.0, station_keeping_error=0.3)
#: Bootstrap resamples of legs for the 95 % CI of a paired difference (the CI bounds move by
#: well under 0.5 pp between bootstrap seeds at 10,000).
BOOTSTRAP_RESAMPLES = 10_000
#: Random sign flips of the per-leg differences for the permutation p-value (resolution 1e-4).
PERMUTATION_ROUNDS = 10_000
#: Clearance sampling step along a path, joint space (rad / m): 0.05 finds the minimum to about a
#: centimetre at the tool (0.4 m lever), the scale of the clearances that matter here.
CLEARANCE_STEP = 0.05
#: Weight of the network's uncertainty in the cautious explorer's search cost during training.
EXPLORER_CAUTION = 20.0
#: P(success) a cached motion needs for exact reuse by the network's planners: a motion the
#: network expects to fail more than one execution in ten is planned again under the current
#: evidence instead of being repeated (a search costs milliseconds, a failed execution a
#: collision; AHMPOptions' default 0.5 repeats a coin flip).
BN_SUCCESS_FLOOR = 0.9


@dataclass(frozen=True)
class BnConfig:
    """Size of the experiment (all validated).

    Attributes:
        name: ``bn``, ``bn-smoke`` or a user name.
        samples: roadmap milestones.
        levels: ``((name, current m/s), ...)``; the first is the calm, the last the rough level.
        test_legs, executions: test legs per level and executions of each path.
        train_legs, train_executions: training legs and executions per training leg.
        w_uncertainty: ``ahmp_bn``'s weight of the network's uncertainty in its search cost.
        learning_points: outcomes learned at each learning-curve point (increasing, from 0).
        learning_legs, learning_executions: legs and executions per learning-curve point.
        adaptation_legs, adaptation_executions: legs per phase and executions per path.
    """

    name: str
    samples: int = 5000
    levels: tuple[tuple[str, float], ...] = (("low", 0.1), ("medium", 0.25), ("high", 0.6))
    test_legs: int = 100
    executions: int = 30
    train_legs: int = 60
    train_executions: int = 6
    w_uncertainty: float = 3.0
    learning_points: tuple[int, ...] = (0, 30, 60, 120, 240, 360)
    learning_legs: int = 40
    learning_executions: int = 20
    adaptation_legs: int = 12
    adaptation_executions: int = 20

    def __post_init__(self) -> None:
        for name in ("samples", "test_legs", "executions", "train_executions", "learning_legs",
                     "learning_executions", "adaptation_legs", "adaptation_executions"):
            pos_int(name, getattr(self, name))
        pos_int("train_legs", self.train_legs, 0)
        if len(self.levels) < 2 or any(not (math.isfinite(c) and c >= 0) for _, c in self.levels):
            raise OptionsError(f"BnConfig.levels needs >= 2 levels with currents >= 0 m/s, got {self.levels!r}")
        pts = self.learning_points
        if not pts or list(pts) != sorted(set(pts)) or pts[0] < 0:
            raise OptionsError(f"BnConfig.learning_points must be increasing counts >= 0, got {pts!r}")
        if pts[-1] > self.train_legs * self.train_executions:
            raise OptionsError(f"BnConfig.learning_points go to {pts[-1]} outcomes; training records at most "
                               f"{self.train_legs * self.train_executions}")
        if not (math.isfinite(self.w_uncertainty) and self.w_uncertainty > 0):
            raise OptionsError(f"BnConfig.w_uncertainty must be > 0, got {self.w_uncertainty!r}")

    @property
    def train_outcomes(self) -> int:
        """Outcomes the trained network has learned."""
        return self.train_legs * self.train_executions


#: The full experiment (>= 100 legs x 30 executions per level) and a small one for tests and CI.
BN = BnConfig("bn")
BN_SMOKE = BnConfig("bn-smoke", samples=1500, test_legs=12, executions=8, train_legs=16, train_executions=4,
                    learning_points=(0, 32, 64), learning_legs=8, learning_executions=6, adaptation_legs=4,
                    adaptation_executions=6)
BN_CONFIGS: dict[str, BnConfig] = {c.name: c for c in (BN, BN_SMOKE)}


def get_bn_config(name: str) -> BnConfig:
    """A named configuration of :data:`BN_CONFIGS`."""
    try:
        return BN_CONFIGS[name]
    except KeyError:
        raise InputError(f"unknown bn config {name!r}; available: {', '.join(BN_CONFIGS)}") from None


@dataclass(frozen=True)
class GapTasks:
    """The gap scene's goal set: home (d,), port poses (n, d), starboard poses (m, d) and the
    trade-off pairs ``(port index, starboard index)`` (each a leg in both directions)."""

    home: np.ndarray
    port: np.ndarray
    starboard: np.ndarray
    pairs: tuple[tuple[int, int], ...]

    def legs(self) -> list[tuple[int, int, bool]]:
        """Every leg ``(port index, starboard index, port-to-starboard?)``."""
        return [(i, j, d) for i, j in self.pairs for d in (True, False)]


def load_gap_goals(path: str | Path | None = None) -> GapTasks:
    """The goal set of the gap scene (default: the shipped ``urdf/scenes/gap_goals.yaml``)."""
    file = Path(path) if path is not None else data_dir() / "scenes" / GAP_GOALS_FILE
    with open(file, encoding="utf-8") as fh:
        data = yaml.safe_load(fh)
    try:
        home = np.asarray(data["home"], dtype=float)
        port = np.asarray(data["port"], dtype=float)
        star = np.asarray(data["starboard"], dtype=float)
        pairs = tuple((int(i), int(j)) for i, j in data["legs"])
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"{file}: needs 'home', 'port', 'starboard' and 'legs': {exc}") from None
    if port.ndim != 2 or star.ndim != 2 or port.shape[1] != home.size or star.shape[1] != home.size:
        raise InputError(f"{file}: poses must be {home.size}-vectors")
    bad = [(i, j) for i, j in pairs if not (0 <= i < len(port) and 0 <= j < len(star))]
    if bad or not pairs:
        raise InputError(f"{file}: legs must name existing poses ({len(port)} port, {len(star)} starboard); bad: {bad}")
    return GapTasks(home, port, star, pairs)


# --- legs and statistics --------------------------------------------------------------------------
def split_legs(legs: Sequence[tuple[int, int, bool]], train: int, test: int, seed: int
               ) -> tuple[list[tuple[int, int, bool]], list[tuple[int, int, bool]]]:
    """Disjoint training and test legs drawn from ``legs`` (test legs with replacement only when
    fewer than ``test`` remain)."""
    order = np.random.default_rng([seed, 0]).permutation(len(legs))
    train_legs = [legs[k] for k in order[:train]]
    rest = [legs[k] for k in order[train:]]
    if not rest:
        raise OptionsError(f"{train} training legs leave no test leg among {len(legs)}")
    if test <= len(rest):
        return train_legs, rest[:test]
    pick = np.random.default_rng([seed, 1]).choice(len(rest), size=test, replace=True)
    return train_legs, [rest[k] for k in pick]


def paired_stats(a: Sequence[float] | np.ndarray, b: Sequence[float] | np.ndarray, seed: int = 0) -> dict[str, float]:
    """Paired difference mean(a - b) over legs with a 95 % bootstrap CI over legs and a two-sided
    sign-flip permutation p-value (the null: a and b exchangeable within every leg)."""
    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    if d.size == 0:
        return {"mean": math.nan, "ci_low": math.nan, "ci_high": math.nan, "p_value": math.nan, "legs": 0}
    rng = np.random.default_rng([seed, 7])
    boots = d[rng.integers(0, d.size, size=(BOOTSTRAP_RESAMPLES, d.size))].mean(axis=1)
    lo, hi = np.quantile(boots, [0.025, 0.975])
    signs = rng.choice([-1.0, 1.0], size=(PERMUTATION_ROUNDS, d.size))
    null = np.abs((signs * d).mean(axis=1))
    p = (1 + int(np.sum(null >= abs(d.mean()) - 1e-12))) / (PERMUTATION_ROUNDS + 1)
    return {"mean": float(d.mean()), "ci_low": float(lo), "ci_high": float(hi), "p_value": float(p),
            "legs": int(d.size)}


# --- the planners and the trained network ---------------------------------------------------------
@dataclass
class _Setup:
    """One task's problem, goal set, legs and the options of the AHMP arms."""

    problem: Problem
    home: np.ndarray
    port: np.ndarray
    star: np.ndarray
    train: list[tuple[int, int, bool]]
    test: list[tuple[int, int, bool]]
    base: AHMPOptions = field(default_factory=lambda: AHMP_BENCH_OPTIONS)
    execution: ExecutionOptions = field(default_factory=ExecutionOptions)
    disturbance: DisturbanceOptions = field(default_factory=DisturbanceOptions)

    def ends(self, leg: tuple[int, int, bool]) -> tuple[np.ndarray, np.ndarray]:
        i, j, forward = leg
        return (self.port[i], self.star[j]) if forward else (self.star[j], self.port[i])

    def bn_options(self, w_uncertainty: float) -> AHMPOptions:
        # clearance of every link: the whole vehicle is displaced, so the hull counts too
        return replace(self.base, w_uncertainty=w_uncertainty, use_belief=True, clearance_links=None,
                       success_floor=BN_SUCCESS_FLOOR)


def _setup(cfg: BnConfig, seed: int) -> _Setup:
    seed_ompl(seed)
    problem = build_problem(RoadmapOptions(max_samples=cfg.samples, seed=seed, connect_k=AHMP_BENCH_OPTIONS.connect_k),
                            scene=data_dir() / "scenes" / GAP_SCENE_FILE)
    tasks = load_gap_goals()
    legs = tasks.legs()
    train, rest = split_legs(legs, cfg.train_legs, len(legs) - cfg.train_legs, seed)
    need = max(cfg.test_legs, cfg.learning_legs, cfg.adaptation_legs)
    st = _Setup(problem, tasks.home, tasks.port, tasks.starboard, train, [])
    st.test = _solvable(st, rest, need)
    return st


def _solvable(st: _Setup, legs: Sequence[tuple[int, int, bool]], n: int) -> list[tuple[int, int, bool]]:
    """The first ``n`` of ``legs`` whose ends join one roadmap component (the roadmap's shortest
    path exists; every planner searches the same roadmap), in order."""
    probe = make_ablation(st.problem.ctx, st.problem.shared, st.base)
    out = []
    for leg in legs:
        if probe.query(*st.ends(leg)).solved:
            out.append(leg)
            if len(out) == n:
                break
    if len(out) < n:
        logger.warning("bn: only %d of the %d requested test legs are solvable on this roadmap", len(out), n)
    skipped = legs.index(out[-1]) + 1 - len(out) if out else len(legs)
    logger.info("bn: %d test legs, %d candidates skipped as unsolvable on the roadmap", len(out), skipped)
    return out


Sample = tuple[Observation, PathFeatures, bool]


def _training_data(st: _Setup, cfg: BnConfig, seed: int) -> list[Sample]:
    """The training outcomes (module docstring), from a fixed exploration policy: two AHMP
    planners with networks at the stated priors that are never updated — one on path length, one
    cautious — take the training legs in turn; each path is executed at the levels' currents in
    turn. So every network trained here (whatever its priors) learns from the same data."""
    ctx, shared = st.problem.ctx, st.problem.shared
    explorers = [make_ahmp(ctx, shared, st.bn_options(0.0), belief=BayesianNetwork()),
                 make_ahmp(ctx, shared, st.bn_options(EXPLORER_CAUTION), belief=BayesianNetwork())]
    sim = DisturbanceSimulator(st.disturbance, rng=np.random.default_rng([seed, 3]))
    currents = [c for _, c in cfg.levels]
    data: list[Sample] = []
    n = unsolved = 0
    # legs in turn (again from the first if some were unsolved) until the outcomes are recorded
    while len(data) < cfg.train_outcomes and unsolved < len(st.train):
        leg = st.train[n % len(st.train)]
        s, g = st.ends(leg)
        planner = explorers[n % 2]
        for k in range(cfg.train_executions):
            obs = Observation(current_speed=currents[(n + k) % len(currents)])
            res = planner.query(s, g, observation=obs)
            if not res.solved or res.path is None:
                logger.info("bn training leg %s unsolved on this roadmap", leg)
                unsolved += 1
                break
            ok = execute_path(ctx, sim, res.path, obs, 1, st.execution)[0].success
            features = PathFeatures(float(res.length), path_min_clearance(ctx, res.path, MOTION_CLEARANCE_STEP))
            data.append((obs, features, ok))
            if len(data) >= cfg.train_outcomes:
                break
        n += 1
    if len(data) < cfg.train_outcomes:
        logger.warning("bn training: only %d of %d outcomes (legs unsolved)", len(data), cfg.train_outcomes)
    return data


def _learn(data: Sequence[Sample], options: BeliefOptions | None = None,
           on_outcome: Callable[[BayesianNetwork], None] | None = None) -> BayesianNetwork:
    """A network (``options``) that learned ``data`` in order; ``on_outcome`` sees it at the
    start and after every outcome."""
    net = BayesianNetwork(options)
    if on_outcome is not None:
        on_outcome(net)
    for obs, features, ok in data:
        net.update(obs, features, ok)
        if on_outcome is not None:
            on_outcome(net)
    return net


def _train(st: _Setup, cfg: BnConfig, seed: int) -> BayesianNetwork:
    """The trained network of the test (stated priors, every training outcome)."""
    return _learn(_training_data(st, cfg, seed))


def _copy(net: BayesianNetwork) -> BayesianNetwork:
    return BayesianNetwork.from_dict(net.to_dict())


def _arms(st: _Setup, cfg: BnConfig, net: BayesianNetwork) -> dict[str, AHMP]:
    ctx, shared = st.problem.ctx, st.problem.shared
    return {
        AHMP_BN: make_ahmp(ctx, shared, st.bn_options(cfg.w_uncertainty), belief=_copy(net)),
        AHMP_NO_BN: make_ahmp(ctx, shared, replace(st.base, w_uncertainty=0.0, use_belief=False)),
        CONSERVATIVE: make_ahmp(ctx, shared, st.bn_options(cfg.w_uncertainty), belief=_copy(net)),
        PRM_SHORTEST: make_ablation(ctx, shared, st.base),
    }


def _evidence(planner: str, obs: Observation) -> Observation:
    return WORST_EVIDENCE if planner == CONSERVATIVE else obs


def _leg_row(st: _Setup, planner: AHMP, name: str, leg_no: int, leg: tuple[int, int, bool], obs: Observation,
             executions: int, stream_key: Sequence[int]) -> dict[str, Any]:
    """Plan one leg with ``planner`` and execute its path ``executions`` times (CRN streams)."""
    ctx = st.problem.ctx
    s, g = st.ends(leg)
    res = planner.query(s, g, observation=_evidence(name, obs))
    row: dict[str, Any] = {"planner": name, "leg": leg_no, "port": leg[0], "starboard": leg[1],
                           "direction": "port_to_starboard" if leg[2] else "starboard_to_port",
                           "executions": executions, "solved": bool(res.solved and res.path is not None)}
    if not row["solved"] or res.path is None:
        row.update(successes=0, collisions=0, length=math.nan, min_clearance=math.nan, source="unsolved",
                   p_success=math.nan, digest="")
        return row
    sim = DisturbanceSimulator(st.disturbance)
    streams = [np.random.default_rng([*stream_key, k]) for k in range(executions)]
    outs = execute_path(ctx, sim, res.path, obs, executions, st.execution, streams=streams)
    p_ok = math.nan
    if res.primitive_id is not None and name in (AHMP_BN, CONSERVATIVE):
        p_ok = 1.0 - planner.primitive_uncertainty(planner.hms.primitives[res.primitive_id], obs)
    row.update(successes=sum(o.success for o in outs), collisions=sum(o.collided for o in outs),
               length=float(res.length), min_clearance=path_min_clearance(ctx, res.path, CLEARANCE_STEP),
               source=None if res.source is None else str(res.source.value), p_success=p_ok,
               digest=path_digest(res.path))
    return row


# --- tasks ----------------------------------------------------------------------------------------
def level_task(cfg: BnConfig, seed: int, level: int) -> list[dict[str, Any]]:
    """The test of one current level: one row per (planner, leg)."""
    t0 = time.perf_counter()
    st = _setup(cfg, seed)
    net = _train(st, cfg, seed)
    name, current = cfg.levels[level]
    obs = Observation(current_speed=current)
    arms = _arms(st, cfg, net)
    rows = []
    for i, leg in enumerate(st.test[: cfg.test_legs]):
        for p in BN_PLANNERS:
            row = _leg_row(st, arms[p], p, i, leg, obs, cfg.executions, (seed, 2, level, i))
            rows.append({"level": name, "current_mps": current, **row})
    logger.info("bn level %s: %d rows in %.1f s", name, len(rows), time.perf_counter() - t0)
    return rows


def learning_task(cfg: BnConfig, seed: int) -> list[dict[str, Any]]:
    """The learning curve at the rough level: success of ``ahmp_bn`` per number of outcomes
    learned, for the stated priors and for a network whose Success CPD starts uniform
    (:attr:`~ahmp_ompl.belief.BeliefOptions.success_prior`)."""
    st = _setup(cfg, seed)
    level = len(cfg.levels) - 1
    obs = Observation(current_speed=cfg.levels[level][1])
    legs = st.test[: cfg.learning_legs]
    ctx, shared = st.problem.ctx, st.problem.shared
    ref = make_ablation(ctx, shared, st.base)
    ref_rows = [_leg_row(st, ref, PRM_SHORTEST, i, leg, obs, cfg.learning_executions, (seed, 4, i))
                for i, leg in enumerate(legs)]
    base = [r["successes"] / cfg.learning_executions for r in ref_rows]
    out = []
    data = _training_data(st, cfg, seed)
    wanted = set(cfg.learning_points)
    for prior in SUCCESS_PRIORS:
        snaps: dict[int, BayesianNetwork] = {}

        def snap(net: BayesianNetwork, snaps: dict[int, BayesianNetwork] = snaps) -> None:
            if net.num_outcomes in wanted and net.num_outcomes not in snaps:
                snaps[net.num_outcomes] = _copy(net)

        _learn(data, BeliefOptions(success_prior=prior), on_outcome=snap)
        for n in cfg.learning_points:
            if n not in snaps:
                logger.warning("learning curve: training recorded fewer than %d outcomes", n)
                continue
            planner = make_ahmp(ctx, shared, st.bn_options(cfg.w_uncertainty), belief=snaps[n])
            rows = [_leg_row(st, planner, AHMP_BN, i, leg, obs, cfg.learning_executions, (seed, 4, i))
                    for i, leg in enumerate(legs)]
            succ = [r["successes"] / cfg.learning_executions for r in rows]
            stats = paired_stats(succ, base, seed)
            out.append({"success_prior": prior, "outcomes": n, "success_rate": float(np.mean(succ)),
                        "prm_shortest_success_rate": float(np.mean(base)),
                        "diff_pp": 100 * stats["mean"], "ci_low_pp": 100 * stats["ci_low"],
                        "ci_high_pp": 100 * stats["ci_high"], "p_value": stats["p_value"],
                        "length_mean": float(np.nanmean([r["length"] for r in rows])),
                        "clearance_mean": float(np.nanmean([r["min_clearance"] for r in rows]))})
    return out


def adaptation_task(cfg: BnConfig, seed: int) -> list[dict[str, Any]]:
    """One trained ``ahmp_bn`` through calm -> rough -> calm -> rough on the same legs (its HMS kept)."""
    st = _setup(cfg, seed)
    net = _train(st, cfg, seed)
    ctx, shared = st.problem.ctx, st.problem.shared
    planner = make_ahmp(ctx, shared, st.bn_options(cfg.w_uncertainty), belief=net)
    (calm_name, calm), (rough_name, rough) = cfg.levels[0], cfg.levels[-1]
    phases = [("calm-1", calm_name, calm), ("rough", rough_name, rough), ("calm-2", calm_name, calm),
              ("rough-2", rough_name, rough)]
    rows = []
    for k, (phase, level, current) in enumerate(phases):
        obs = Observation(current_speed=current)
        for i, leg in enumerate(st.test[: cfg.adaptation_legs]):
            row = _leg_row(st, planner, AHMP_BN, i, leg, obs, cfg.adaptation_executions, (seed, 5, k, i))
            rows.append({"phase": phase, "level": level, "current_mps": current, **row})
    return rows


# --- running and summarizing ----------------------------------------------------------------------
@dataclass
class BnResult:
    """Everything one bn run measured."""

    config: BnConfig
    seed: int
    legs: list[dict[str, Any]]
    learning: list[dict[str, Any]]
    adaptation: list[dict[str, Any]]
    wall_time_s: float = 0.0
    command: str = ""


def _run_task(kind: str, cfg: BnConfig, seed: int, level: int) -> Any:
    logging.getLogger("ahmp_ompl").setLevel(logging.WARNING)
    if kind == "level":
        return level_task(cfg, seed, level)
    if kind == "learning":
        return learning_task(cfg, seed)
    return adaptation_task(cfg, seed)


def run_bn(cfg: BnConfig, *, seed: int = 0, jobs: int = 1, command: str = "",
           on_done: Callable[[str, int, int], None] | None = None) -> BnResult:
    """Run the experiment's tasks (one per level, the learning curve, the adaptation run) in a pool
    of ``jobs`` fresh ``spawn`` processes; the results do not depend on ``jobs``."""
    pos_int("jobs", jobs)
    t0 = time.perf_counter()
    tasks = [("learning", -1), ("adaptation", -1)] + [("level", k) for k in range(len(cfg.levels))]
    out: dict[tuple[str, int], Any] = {}
    with ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("spawn"), max_tasks_per_child=1,
                             initializer=prepare_worker, initargs=(logging.getLogger().level,)) as pool:
        futures = {pool.submit(_run_task, kind, cfg, seed, lv): (kind, lv) for kind, lv in tasks}
        for n, fut in enumerate(as_completed(futures), 1):
            out[futures[fut]] = fut.result()
            if on_done is not None:
                kind, lv = futures[fut]
                on_done(kind if lv < 0 else f"level {cfg.levels[lv][0]}", n, len(tasks))
    legs = [r for k in range(len(cfg.levels)) for r in out[("level", k)]]
    return BnResult(cfg, seed, legs, out[("learning", -1)], out[("adaptation", -1)],
                    wall_time_s=time.perf_counter() - t0, command=command)


def summarize(result: BnResult) -> dict[str, Any]:
    """``bn_summary.json``: per level and planner the success rate and mean length; the paired
    differences of ``ahmp_bn`` against the others; the learning curve and the adaptation run."""
    cfg = result.config
    levels: dict[str, Any] = {}
    for name, current in cfg.levels:
        rows = [r for r in result.legs if r["level"] == name]
        if not rows:
            continue
        legs = sorted({r["leg"] for r in rows})
        by = {p: {r["leg"]: r for r in rows if r["planner"] == p} for p in BN_PLANNERS}
        solved = [i for i in legs if all(by[p][i]["solved"] for p in BN_PLANNERS)]
        rate = {p: [by[p][i]["successes"] / by[p][i]["executions"] for i in solved] for p in BN_PLANNERS}
        length = {p: [by[p][i]["length"] for i in solved] for p in BN_PLANNERS}
        entry: dict[str, Any] = {"current_mps": current, "legs": len(legs), "legs_solved_by_all": len(solved),
                                 "executions_per_leg": cfg.executions, "planners": {}, "paired": {}}
        for p in BN_PLANNERS:
            entry["planners"][p] = {
                "success_rate": float(np.mean(rate[p])) if solved else math.nan,
                "length_mean": float(np.mean(length[p])) if solved else math.nan,
                "min_clearance_mean": float(np.mean([by[p][i]["min_clearance"] for i in solved])) if solved else math.nan,
                "collisions": int(sum(by[p][i]["collisions"] for i in solved)),
            }
        for other in (PRM_SHORTEST, AHMP_NO_BN, CONSERVATIVE):
            st = paired_stats(rate[AHMP_BN], rate[other], result.seed)
            ln = paired_stats(np.array(length[AHMP_BN]) / np.array(length[other]), np.ones(len(solved)), result.seed)
            entry["paired"][f"{AHMP_BN}-{other}"] = {
                "success_diff_pp": 100 * st["mean"], "ci_low_pp": 100 * st["ci_low"], "ci_high_pp": 100 * st["ci_high"],
                "p_value": st["p_value"], "length_ratio_mean": 1 + ln["mean"], "length_ratio_ci": [1 + ln["ci_low"], 1 + ln["ci_high"]],
                "length_ratio_of_totals": float(np.sum(length[AHMP_BN]) / np.sum(length[other])) if solved else math.nan,
                "legs_with_other_path": int(sum(by[AHMP_BN][i]["digest"] != by[other][i]["digest"] for i in solved)),
            }
        levels[name] = entry
    phases: dict[str, Any] = {}
    prev: dict[int, str] | None = None
    for phase in dict.fromkeys(r["phase"] for r in result.adaptation):
        rows = [r for r in result.adaptation if r["phase"] == phase]
        dig = {r["leg"]: r["digest"] for r in rows}
        solved = [r for r in rows if r["solved"]]
        phases[phase] = {
            "level": rows[0]["level"], "current_mps": rows[0]["current_mps"], "legs": len(rows),
            "success_rate": float(np.mean([r["successes"] / r["executions"] for r in solved])) if solved else math.nan,
            "length_mean": float(np.nanmean([r["length"] for r in rows])),
            "min_clearance_mean": float(np.nanmean([r["min_clearance"] for r in rows])),
            "sources": {s: sum(r["source"] == s for r in rows) for s in sorted({r["source"] for r in rows})},
            "legs_changed_from_previous_phase": None if prev is None else int(sum(dig[i] != prev.get(i) for i in dig)),
        }
        prev = dig
    calm1 = {r["leg"]: r["digest"] for r in result.adaptation if r["phase"] == "calm-1"}
    calm2 = {r["leg"]: r["digest"] for r in result.adaptation if r["phase"] == "calm-2"}
    rough1 = {r["leg"]: r["digest"] for r in result.adaptation if r["phase"] == "rough"}
    rough2 = {r["leg"]: r["digest"] for r in result.adaptation if r["phase"] == "rough-2"}
    return {"config": cfg.name, "seed": result.seed, "command": result.command, "wall_time_s": result.wall_time_s,
            "planners": list(BN_PLANNERS), "train_outcomes": cfg.train_outcomes, "w_uncertainty": cfg.w_uncertainty,
            "levels": levels, "learning_curve": result.learning,
            "adaptation": {"phases": phases, "legs_calm2_same_as_calm1": int(sum(calm2[i] == calm1.get(i) for i in calm2)),
                           "legs_rough2_same_as_rough": int(sum(rough2[i] == rough1.get(i) for i in rough2))}}
