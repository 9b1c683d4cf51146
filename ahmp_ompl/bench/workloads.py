"""Workloads of goal sequences on the UVMS tank and how they are run and summarized.

Each leg starts at the previous goal. W1 repeated goals (:func:`workload_w1`); W2 the paper's
protocol (Buchholz et al., IROS 2025, Sec. IV) — an HMS training phase over "virtual" goals, then
new goals near the trained ones (:func:`workload_w2`); W3 new goals far from anything cached
(:func:`workload_w3`). Goals come from :func:`sample_goals` (collision-free, within the limits,
reachable on the roadmap, seeded). :func:`run_workload` lets AHMP, the ablation and OMPL's PRM
answer the same legs; :func:`summarize_legs` reports them.
"""

from __future__ import annotations

import logging
import math
import statistics
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..belief import Observation
from ..errors import InputError, OptionsError, PlanningError
from ..planner import AHMP, AHMPOptions
from ..roadmap import Roadmap, connect
from ..space import PlanningContext
from .planners import OMPL_QUERY_TIME_LIMIT_S, interleaved_legs, run_ahmp_sequence
from .problem import REACH_CONNECT_K, SharedRoadmap, make_ablation, make_ahmp
from .records import Leg

logger = logging.getLogger(__name__)

__all__ = [
    "MAX_ATTEMPTS_PER_GOAL",
    "Workload",
    "WorkloadResult",
    "cached_configurations",
    "relative_costs",
    "run_workload",
    "sample_goals",
    "summarize_legs",
    "workload_w1",
    "workload_w2",
    "workload_w3",
]

#: Attempts per requested goal before :func:`sample_goals` gives up (rejection sampling).
MAX_ATTEMPTS_PER_GOAL = 2000


def _radius_range(radius: float | tuple[float, float] | None) -> tuple[float, float]:
    if radius is None:
        raise OptionsError("sample_goals: 'near' needs a 'radius' (r or (r_min, r_max))")
    lo, hi = (0.0, float(radius)) if isinstance(radius, int | float) else (float(radius[0]), float(radius[1]))
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo <= hi and hi > 0.0):
        raise OptionsError(f"sample_goals: radius must satisfy 0 <= r_min <= r_max, r_max > 0; got {radius!r}")
    return lo, hi


@dataclass(frozen=True)
class _GoalRules:
    """The constraints :func:`sample_goals` puts on a drawn configuration (see there)."""

    avoid: np.ndarray | None
    min_dist: float
    min_separation: float
    detour_from: np.ndarray | None
    roadmap: Roadmap | None
    home_component: int | None

    def accepts(self, ctx: PlanningContext, q: np.ndarray, chosen: list[np.ndarray]) -> bool:
        """Whether ``q`` may follow the goals ``chosen`` so far."""
        if not ctx.robot.within_limits(q):
            return False
        if self.avoid is not None and len(self.avoid) and \
                float(np.min(np.linalg.norm(self.avoid - q, axis=1))) < self.min_dist:
            return False
        if chosen and self.min_separation > 0 and \
                float(np.min(np.linalg.norm(np.array(chosen) - q, axis=1))) < self.min_separation:
            return False
        if ctx.checker.in_collision(q):
            return False
        if self.detour_from is not None:
            prev = chosen[-1] if chosen else self.detour_from
            if ctx.si.checkMotion(ctx.state(prev), ctx.state(q)):
                return False
        if self.roadmap is not None:
            conns = connect(self.roadmap, ctx.si, q, REACH_CONNECT_K, reverse=True)
            if not conns or int(self.roadmap.component[conns[0][0]]) != self.home_component:
                return False
        return True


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
    rules = _GoalRules(avoid, min_dist, min_separation,
                       None if detour_from is None else np.asarray(detour_from, dtype=float), roadmap, home_comp)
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
        if rules.accepts(ctx, q, out):
            out.append(q)
    logger.debug("sample_goals: %d goals in %d draws", n, attempts)
    return np.array(out, dtype=float).reshape(n, dof)


def cached_configurations(planner: AHMP) -> np.ndarray:
    """Every waypoint of every primitive cached in ``planner``'s HMS, (m, d)."""
    prims = list(planner.hms)
    if not prims:
        return np.zeros((0, planner.dim))
    return np.vstack([p.waypoints for p in prims])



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


def relative_costs(records: Sequence[Leg], reference: Sequence[Leg]) -> list[float]:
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


def summarize_legs(records: Sequence[Leg], reference: Sequence[Leg] | None = None) -> dict[str, Any]:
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
        out["sources"] = dict(Counter(r.source.value if r.source else "unsolved" for r in records))
    exp = [r.expansions for r in records if r.expansions is not None]
    if exp:
        out["median_expansions"] = float(statistics.median(exp))
        out["mean_expansions"] = float(np.mean(exp))
    if reference is not None:
        rel = relative_costs(records, reference)
        out["rel_cost_median"] = float(np.median(rel)) if rel else math.nan
        out["rel_cost_max"] = float(np.max(rel)) if rel else math.nan
    return out


#: Bootstrap resamples of the legs behind the spread of a time ratio, and the interval reported.
RATIO_BOOTSTRAP_RESAMPLES = 2000
RATIO_INTERVAL = (5.0, 95.0)
#: Seed of the bootstrap (fixed: the same records give the same interval).
RATIO_BOOTSTRAP_SEED = 0


def time_ratios(numerator: Sequence[Leg], denominator: Sequence[Leg]) -> dict[str, float]:
    """Ratios of the mean, median and p95 query times ``numerator / denominator`` (e.g. OMPL PRM
    over AHMP: > 1 means AHMP is faster) on the same legs, with the spread of the mean and median
    ratios: a 90 % interval from a paired bootstrap over the legs (each resample draws legs with
    replacement and keeps both planners' times of a drawn leg together)."""
    if len(numerator) != len(denominator):
        raise InputError(f"{len(numerator)} vs {len(denominator)} legs: ratios need the same legs")
    a = np.array([r.time_s for r in numerator], dtype=float)
    b = np.array([r.time_s for r in denominator], dtype=float)
    if a.size == 0:
        return {k: math.nan for k in ("mean", "median", "p95", "mean_lo", "mean_hi", "median_lo", "median_hi")}

    def ratio(x: float, y: float) -> float:
        return x / y if y > 0 else math.inf

    rng = np.random.default_rng(RATIO_BOOTSTRAP_SEED)
    idx = rng.integers(0, a.size, size=(RATIO_BOOTSTRAP_RESAMPLES, a.size))
    means = a[idx].mean(axis=1) / b[idx].mean(axis=1)
    medians = np.median(a[idx], axis=1) / np.median(b[idx], axis=1)
    lo, hi = RATIO_INTERVAL
    return {
        "mean": ratio(float(a.mean()), float(b.mean())),
        "median": ratio(float(np.median(a)), float(np.median(b))),
        "p95": ratio(float(np.percentile(a, 95)), float(np.percentile(b, 95))),
        "mean_lo": float(np.percentile(means, lo)),
        "mean_hi": float(np.percentile(means, hi)),
        "median_lo": float(np.percentile(medians, lo)),
        "median_hi": float(np.percentile(medians, hi)),
    }


@dataclass(frozen=True, kw_only=True)
class WorkloadResult:
    """Records of one workload: AHMP (training and scored legs), the ablation and OMPL's PRM on
    the scored legs, and OMPL PRM's milestone counts before and after."""

    workload: Workload
    train: list[Leg]
    ahmp: list[Leg]
    ablation: list[Leg]
    ompl: list[Leg]
    milestones_before: int
    milestones_after: int

    def summary(self) -> dict[str, Any]:
        """Per-planner summaries and the time ratios OMPL PRM / AHMP and ablation / AHMP (> 1:
        AHMP faster): of the means, medians and p95, with bootstrap intervals."""
        s_a = summarize_legs(self.ahmp, self.ablation)
        s_b = summarize_legs(self.ablation, self.ablation)
        s_o = summarize_legs(self.ompl, self.ablation)

        def ratio(a: float, b: float) -> float:
            return a / b if b > 0 else math.inf

        return {
            "workload": self.workload.name,
            "description": self.workload.description,
            "n_train_legs": len(self.train),
            "train_sources": dict(Counter(r.source.value if r.source else "unsolved" for r in self.train)),
            "ahmp": s_a,
            "astar": s_b,
            "ompl_prm": s_o,
            "speedup_median": ratio(s_o["median_s"], s_a["median_s"]),
            "speedup_p95": ratio(s_o["p95_s"], s_a["p95_s"]),
            "speedup_mean": ratio(s_o["mean_s"], s_a["mean_s"]),
            "vs_ompl_prm": time_ratios(self.ompl, self.ahmp),
            "vs_ablation": time_ratios(self.ablation, self.ahmp),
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

    The three planners take turns leg by leg, their order running through the six permutations
    (:func:`~ahmp_ompl.bench.planners.interleaved_legs`).
    """
    if not (math.isfinite(ompl_time_limit) and ompl_time_limit > 0):
        raise OptionsError(f"ompl_time_limit must be a positive number of seconds, got {ompl_time_limit}")
    planner = make_ahmp(ctx, shared, options)
    ablation_planner = make_ablation(ctx, shared, options)
    train = run_ahmp_sequence(planner, workload.start, workload.train_goals, observation)
    before = shared.milestones
    ahmp, ablation, ompl = interleaved_legs(planner, ablation_planner, shared, ctx, workload.test_start,
                                            workload.goals, time_limit=ompl_time_limit, observation=observation)
    res = WorkloadResult(workload=workload, train=train, ahmp=ahmp, ablation=ablation, ompl=ompl,
                         milestones_before=before, milestones_after=shared.milestones)
    logger.info("%s: AHMP median %.2f ms, OMPL PRM median %.2f ms", workload.name,
                1e3 * statistics.median(r.time_s for r in ahmp), 1e3 * statistics.median(r.time_s for r in ompl))
    return res
