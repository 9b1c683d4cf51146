"""Smoke tests of the benchmark building blocks (problem, workloads, planners, the disturbance
protocol of ahmp_ompl.bench) on a tiny roadmap."""

from __future__ import annotations

import math

import numpy as np
import pytest
from ompl import util as ou

from ahmp_ompl import bench as ex
from ahmp_ompl.errors import OptionsError
from ahmp_ompl.results import Source, Status
from ahmp_ompl.roadmap import RoadmapOptions, connect

#: Milestones of the test roadmap: small enough to build in about a second.
SAMPLES = 500


@pytest.fixture(scope="module")
def ctx():
    ou.setLogLevel(ou.LOG_WARN)
    return ex.load_uvms_problem()


@pytest.fixture(scope="module")
def tank():
    return ex.load_tank_goals()


@pytest.fixture(scope="module")
def shared(ctx):
    return ex.SharedRoadmap.build(ctx, RoadmapOptions(max_samples=SAMPLES, seed=0))


def test_tank_goals_and_problem(ctx, tank):
    """The shipped home and goals are valid configurations of the shipped problem."""
    home, goals = tank
    assert home.shape == (ctx.dof,) and goals.shape == (10, ctx.dof)
    for q in (home, *goals):
        assert ctx.robot.within_limits(q) and not ctx.checker.in_collision(q)
    assert ctx.options.motion_resolution == pytest.approx(0.02)


def test_workload_w1_cycles_goals(tank):
    """W1 tiles the goals, has no training phase and starts from home."""
    home, goals = tank
    w = ex.workload_w1(home, goals[:3], cycles=4)
    assert w.goals.shape == (12, 5) and len(w.train_goals) == 0
    np.testing.assert_array_equal(w.goals[3:6], goals[:3])
    np.testing.assert_array_equal(w.test_start, home)
    with pytest.raises(OptionsError):
        ex.workload_w1(home, goals, cycles=0)


def test_sample_goals_near_is_deterministic_and_within_radius(ctx, shared, tank):
    """Near goals lie at the requested distance, are valid, reachable and seed-determined."""
    home, goals = tank
    a = ex.sample_goals(ctx, 6, 3, near=goals[:3], radius=(0.3, 0.5), roadmap=shared.roadmap, home=home)
    b = ex.sample_goals(ctx, 6, 3, near=goals[:3], radius=(0.3, 0.5), roadmap=shared.roadmap, home=home)
    np.testing.assert_array_equal(a, b)
    d = np.linalg.norm(a - np.tile(goals[:3], (2, 1)), axis=1)
    assert np.all(d >= 0.3 - 1e-12) and np.all(d <= 0.5 + 1e-12)
    comp = shared.home_component(ctx, home)
    for q in a:
        assert ctx.robot.within_limits(q) and not ctx.checker.in_collision(q)
        assert connect(shared.roadmap, ctx.si, q, 10)  # joins the roadmap ...
        assert shared.roadmap.component[connect(shared.roadmap, ctx.si, q, 10)[0][0]] == comp


def test_sample_goals_far_and_detour(ctx, tank):
    """Far goals keep min_dist from the given configurations and from each other; with
    detour_from, every straight leg of the sequence collides."""
    home, goals = tank
    far = ex.sample_goals(ctx, 4, np.random.default_rng(1), far_from=goals, min_dist=0.8,
                          min_separation=0.8, detour_from=home)
    assert far.shape == (4, 5)
    assert np.min(np.linalg.norm(far[:, None, :] - goals[None, :, :], axis=2)) >= 0.8
    sep = np.linalg.norm(far[:, None, :] - far[None, :, :], axis=2)[np.triu_indices(4, 1)]
    assert np.all(sep >= 0.8)
    prev = home
    for q in far:
        assert not ctx.si.checkMotion(ctx.state(prev), ctx.state(q))
        prev = q
    with pytest.raises(OptionsError):
        ex.sample_goals(ctx, 1, 0, near=goals)  # near needs a radius
    with pytest.raises(OptionsError):
        ex.sample_goals(ctx, 1, 0, roadmap=None, home=home)


def test_tiny_w1_run_records_are_consistent(ctx, shared, tank):
    """On a tiny roadmap, W1 legs are all solved with valid paths joining the leg's start and
    goal, the second cycle is answered by exact reuse (except its first leg, last goal -> first
    goal, which is new), the third entirely, and AHMP matches the roadmap optimum."""
    home, goals = tank
    w = ex.workload_w1(home, goals[:3], cycles=3)
    ex.warm_up(ctx, shared, home, goals[2])
    res = ex.run_workload(ctx, shared, w)
    for recs in (res.ahmp, res.ablation, res.ompl):
        assert len(recs) == 9
        prev = w.test_start
        for rec, g in zip(recs, w.goals, strict=True):
            assert rec.solved and rec.path is not None and rec.time_s > 0
            np.testing.assert_allclose(rec.path[0], prev, atol=1e-9)
            np.testing.assert_allclose(rec.path[-1], g, atol=1e-9)
            assert ctx.path_is_valid(rec.path)
            assert rec.length == pytest.approx(float(np.linalg.norm(np.diff(rec.path, axis=0), axis=1).sum()))
            prev = g
    assert [r.source for r in res.ahmp[4:]] == [Source.REUSE] * 5
    assert all(r.expansions == 0 and r.checks == 0 for r in res.ahmp[4:])
    assert all(r.source in ("direct", "search") for r in res.ablation)
    rel = ex.relative_costs(res.ahmp, res.ablation)
    assert rel == pytest.approx([1.0] * 9)
    # OMPL's PRM adds each query's start and goal as permanent milestones (and may grow more)
    counts = [res.milestones_before] + [r.milestones for r in res.ompl]
    assert all(b >= a + 2 for a, b in zip(counts[:-1], counts[1:], strict=True))
    assert res.milestones_after == counts[-1]
    assert all(r.status is Status.EXACT_SOLUTION for r in res.ahmp + res.ablation + res.ompl)
    s = res.summary()
    assert s["ahmp"]["success_rate"] == 1.0 and s["ahmp"]["sources"]["reuse"] == 5
    assert s["ahmp"]["rel_cost_max"] == pytest.approx(1.0)
    assert s["speedup_median"] > 0 and math.isfinite(s["ompl_prm"]["median_s"])
    d = res.ompl[0].to_dict()
    assert d["planner"] == "ompl_prm" and d["milestones"] >= SAMPLES and "path" not in d


def test_tiny_disturbance_protocol(ctx, shared, tank):
    """The disturbance protocol trains, tests and reports rates in [0, 1]; the BN arm's paths are
    no shorter than PRM's shortest; and with common random numbers, running it again gives the
    same successes for every arm."""
    home, goals = tank
    problem = ex.Problem(ctx, shared, home, goals)
    opts = ex.DisturbanceProtocolOptions(train_legs=2, train_executions=2, test_legs=2, trials=3)
    res = ex.disturbance_run(problem, "high", 0.6, 0, opts)
    s = res.summary()
    assert s["test_legs"] == 2 and res.train_outcomes >= 1 and res.skipped_legs == 0
    for p in ex.DIST_PLANNERS:
        assert 0.0 <= s[p]["success_rate"] <= 1.0 and len(res.successes[p]) == 2
    assert math.isfinite(res.length_overhead()) and res.length_overhead() > -1e-9  # shortest is shortest
    again = ex.disturbance_run(problem, "high", 0.6, 0, opts)
    assert again.successes == res.successes and again.digests == res.digests
    with pytest.raises(OptionsError):
        ex.DisturbanceProtocolOptions(w_uncertainty=0.0)
    with pytest.raises(OptionsError):
        ex.DisturbanceProtocolOptions(trials=0)
