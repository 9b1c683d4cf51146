"""The highway leg (the paper's protocol, W2): its off-ramp choice and its answers."""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from ahmp_ompl.ahmp.cost import MOTION_CLEARANCE_STEP, ClearanceOracle, _motion_samples
from ahmp_ompl.bench.workloads import workload_w2
from ahmp_ompl.collision import CollisionChecker, CollisionOptions
from ahmp_ompl.hms import HeuristicMotionSpace
from ahmp_ompl.planner import AHMP, AHMPOptions
from ahmp_ompl.roadmap import Roadmap

#: Milestones of the test roadmap (a few seconds to build).
SAMPLES = 2000
#: Step (rad) of the python-fcl re-check of returned paths: finer than the planner's motion step.
FCL_STEP = 0.005


class _MeasureEverything(AHMP):
    """The brute-force reference: every off-ramp candidate's uncertainty asked exactly (its
    clearance measured), never bounded."""

    def _uncertainty_bounds(self, prim: Any, obs: Any, world: int) -> tuple[float, float]:
        u = self.primitive_uncertainty(prim, obs)
        return u, u


def _count_measurements(planner: AHMP) -> list[str]:
    """Count the clearance measurements of ``planner``: of paths (``"path"``) and of exact
    distance queries (``"query"``), one list item each."""
    calls: list[str] = []
    oracle = planner._clearance
    fn, path = oracle._fn, oracle.path
    assert fn is not None

    def counted_fn(*args: Any) -> float:
        calls.append("query")
        return fn(*args)  # type: ignore[no-any-return]

    def counted_path(*args: Any) -> float:
        calls.append("path")
        return path(*args)

    oracle._fn = counted_fn
    oracle.path = counted_path  # type: ignore[method-assign]
    return calls


def _planner(cls: type[AHMP], ctx: Any, roadmap: Roadmap) -> AHMP:
    pl = cls(ctx.si, AHMPOptions(max_samples=SAMPLES, seed=0, connect_k=5, shorten=False), context=ctx)
    pl.use_roadmap(roadmap, None, edges_checked=True)
    pl.setup()
    return pl


@pytest.fixture(scope="module")
def w2_runs(uvms_context, tank_goals) -> dict[str, Any]:  # type: ignore[no-untyped-def]
    """The W2 protocol on a small tank roadmap (8 trained goals, 3 rounds of new goals near them)
    answered by AHMP and by the brute-force reference, each trained first."""
    home = np.asarray(tank_goals["home"])
    builder = AHMP(uvms_context.si, AHMPOptions(max_samples=SAMPLES, seed=0), context=uvms_context)
    builder.ensure_roadmap()
    assert builder.roadmap is not None
    w2 = workload_w2(uvms_context, SimpleNamespace(roadmap=builder.roadmap), home,  # type: ignore[arg-type]
                     np.asarray(tank_goals["goals"])[:8], 0, rounds=3)
    out: dict[str, Any] = {"w2": w2}
    for name, cls in (("ahmp", AHMP), ("reference", _MeasureEverything)):
        pl = _planner(cls, uvms_context, builder.roadmap)
        prev = w2.start
        for g in w2.train_goals:
            assert pl.query(prev, g).solved
            prev = g
        pl.prepare()  # the trained paths' clearances measured, as between a robot's tasks
        calls = _count_measurements(pl)
        legs = []
        prev = w2.test_start
        for g in w2.goals:
            legs.append(pl.query(prev, g))
            prev = g
        out[name] = (pl, legs, calls.count("path"))
    return out


def test_nearest_waypoints_equal_a_scan_of_each_primitive() -> None:
    """The one-pass nearest-waypoint lookup gives each primitive's argmin and distance of its own
    scan, before and after primitives are added and removed (the index follows the changes)."""
    rng = np.random.default_rng(11)
    hms = HeuristicMotionSpace(4)
    for step in range(6):
        for _ in range(8):
            n = int(rng.integers(2, 9))
            wp = rng.uniform(-1.0, 1.0, (n, 4))
            if n > 3:  # two equally near waypoints: the first one counts, as np.argmin's
                wp[2] = wp[1]
            hms.add(wp, np.full(n, -1), length=1.0)
        if step % 2:
            for pid in rng.choice(list(hms.primitives), size=3, replace=False).tolist():
                hms.remove(pid)
        for _ in range(10):
            q = rng.uniform(-1.0, 1.0, 4)
            got = hms.nearest_waypoints(q)
            assert set(got) == set(hms.primitives)
            for pid, prim in hms.primitives.items():
                dists = np.linalg.norm(prim.waypoints - q, axis=1)
                k = int(np.argmin(dists))
                assert got[pid] == (k, float(dists[k]))


def test_known_upper_reads_the_samples_a_path_measurement_takes() -> None:
    """A path's clearance bound from memoized samples uses exactly the samples ClearanceOracle.path
    measures (bit for bit), so a measured path bounds itself at its measured value, and a path
    extending it is bounded by that value without a measurement."""
    rng = np.random.default_rng(5)
    for trial in range(60):
        pts = rng.uniform(-2.0, 2.0, (int(rng.integers(2, 12)), 5))
        if trial % 3 == 0:  # motions whose lengths are (nearly) multiples of the sample step
            pts[1:, 1:] = pts[0, 1:]
            pts[:, 0] = pts[0, 0] + MOTION_CLEARANCE_STEP * np.cumsum(np.r_[0, rng.integers(1, 6, len(pts) - 1)])
        ref = np.concatenate([ClearanceOracle._samples(a, b, MOTION_CLEARANCE_STEP)
                              for a, b in zip(pts[:-1], pts[1:], strict=True)])
        assert {r.tobytes() for r in ref} == {r.tobytes() for r in _motion_samples(pts, MOTION_CLEARANCE_STEP)}
    calls: list[int] = []

    def clearance(q: np.ndarray, cap: float | None) -> float:
        calls.append(1)
        return float(np.abs(q).min())

    oracle = ClearanceOracle(clearance)
    path = rng.uniform(-1.0, 1.0, (6, 5))
    value = oracle.path(path, np.full(6, -1), None, 0)
    n = len(calls)
    longer = np.vstack([path, rng.uniform(-1.0, 1.0, (1, 5))])
    assert oracle.known_upper(path, 0) == value
    assert oracle.known_upper(longer, 0) == value and len(calls) == n
    assert oracle.known_upper(longer, 1) == np.inf  # another world: nothing known there


def test_clearance_state_of_a_path_along_a_measured_tight_one_is_exact_without_measuring(w2_runs) -> None:  # type: ignore[no-untyped-def]
    """A cached path that runs along a measured path of tight clearance has its network state
    settled by that path's samples: its uncertainty bounds are one value, the one a measurement
    gives, and no clearance is measured to get it."""
    pl = w2_runs["ahmp"][0]
    world = pl.world.version
    tight = min(pl.belief.options.clearance_thresholds)
    measured = [p for p in pl.hms if p.min_clearance == p.min_clearance and p.min_clearance < tight]
    assert measured, "the tank's trained paths pass the obstacles closely"
    base = measured[0]
    extra = base.goal + 0.01
    along = pl.hms.add(np.vstack([base.waypoints, extra]), np.append(base.vertex_ids, -1),
                       length=base.length + 0.02, duration=base.duration, min_clearance=math.nan)  # as cached
    calls = _count_measurements(pl)
    lo, hi = pl._uncertainty_bounds(along, pl.observation, world)
    assert lo == hi and not calls
    assert pl.primitive_uncertainty(along, pl.observation) == lo  # measured now: the same answer
    assert along.min_clearance < tight
    pl.hms.remove(along.pid)


def test_highway_choice_equals_measuring_every_candidate_and_measures_less(w2_runs) -> None:  # type: ignore[no-untyped-def]
    """On the W2 protocol AHMP answers every leg as the brute-force reference (every candidate's
    clearance measured) does: the same sources, cached paths and waypoints, with fewer clearance
    measurements."""
    _, legs, n_measured = w2_runs["ahmp"]
    _, ref_legs, n_ref = w2_runs["reference"]
    assert [r.source for r in legs] == [r.source for r in ref_legs]
    assert sum(r.source == "highway" for r in legs) >= 3
    for r, ref in zip(legs, ref_legs, strict=True):
        assert r.details == ref.details
        np.testing.assert_array_equal(r.path, ref.path)
    assert n_measured < n_ref


def test_highway_answers_are_valid_for_python_fcl(w2_runs, uvms_robot, tank_goals) -> None:  # type: ignore[no-untyped-def]
    """Every W2 answer (highway legs among them) passes python-fcl's dense re-check on the
    exact geometry: the other backend than the planner's, at a finer step than its motion checks."""
    pl, legs, _ = w2_runs["ahmp"]
    fcl = CollisionChecker(uvms_robot, pl.context.scene, CollisionOptions(backend="fcl").exact(),
                           reference=np.asarray(tank_goals["home"]))
    assert all(r.solved for r in legs)
    for r in legs:
        assert r.path is not None and fcl.first_invalid_segment(r.path, FCL_STEP) is None


def test_highway_answers_are_shortened_at_their_corners_only(uvms_context, uvms_robot, tank_goals) -> None:  # type: ignore[no-untyped-def]
    """With shortening on (the default), a highway answer is shortened by cutting its corners
    (straight cuts, dropped waypoints) without random shortcuts: fewer motion checks than a
    full shortening of the same paths, never a costlier path, and valid for python-fcl."""
    from ahmp_ompl.shortening import ShortenOptions, shorten

    home = np.asarray(tank_goals["home"])
    pl = AHMP(uvms_context.si, AHMPOptions(max_samples=SAMPLES, seed=0, connect_k=5), context=uvms_context)
    pl.ensure_roadmap()
    assert pl.roadmap is not None and pl.options.shorten
    w2 = workload_w2(uvms_context, SimpleNamespace(roadmap=pl.roadmap), home,  # type: ignore[arg-type]
                     np.asarray(tank_goals["goals"])[:6], 0, rounds=2)
    prev = w2.start
    for g in w2.train_goals:
        pl.query(prev, g)
        prev = g
    checks: list[int] = []
    inputs: list[tuple[np.ndarray, Any]] = []
    motion_ok, shorten_of = pl._motion_ok, pl._shorten

    inside = [False]

    def counted(a: np.ndarray, b: np.ndarray) -> bool:
        if inside[0]:
            checks[-1] += 1
        return motion_ok(a, b)

    def recorded(path: np.ndarray, vids: np.ndarray, cost: Any, *rest: Any) -> Any:
        checks.append(0)
        inputs.append((path.copy(), cost))
        inside[0] = True
        try:
            return shorten_of(path, vids, cost, *rest)
        finally:
            inside[0] = False

    pl._motion_ok = counted  # type: ignore[method-assign]
    pl._shorten = recorded  # type: ignore[method-assign]
    fcl = CollisionChecker(uvms_robot, uvms_context.scene, CollisionOptions(backend="fcl").exact(), reference=home)
    mine = full = highway = 0
    prev = w2.test_start
    for g in w2.goals:
        n = len(checks)
        res = pl.query(prev, g)
        prev = g
        assert res.solved and res.path is not None and fcl.first_invalid_segment(res.path, FCL_STEP) is None
        if res.source != "highway":
            continue
        highway += 1
        path, cost = inputs[n]
        assert cost.path(res.path) <= cost.path(path) + 1e-12
        mine += checks[n]
        ref = [0]

        def valid(a: np.ndarray, b: np.ndarray, ref: list[int] = ref) -> bool:
            ref[0] += 1
            return motion_ok(a, b)

        shorten(path, valid, cost.path, options=ShortenOptions(shortcuts=pl.options.shortcuts, seed=0))
        full += ref[0]
    assert highway >= 3
    assert mine < full
