"""The Bayesian network must change outcomes (issue 10): on the gap scene's trade-off legs, with a
fixed seed and common random numbers, AHMP with the network succeeds clearly more often than the
roadmap's shortest path in a strong current, and costs little length in calm water. These tests
fail if the network stops reaching the search cost, stops seeing the clearance along motions, or
the simulator stops pushing the vehicle sideways."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from ahmp_ompl.belief import BayesianNetwork, BeliefOptions, Observation, PathFeatures
from ahmp_ompl.bench.bn import GAP_SCENE_FILE, load_gap_goals, paired_stats, split_legs
from ahmp_ompl.bench.problem import AHMP_BENCH_OPTIONS, build_problem, make_ablation, make_ahmp
from ahmp_ompl.resources import data_dir
from ahmp_ompl.results import Source
from ahmp_ompl.roadmap import RoadmapOptions
from ahmp_ompl.sim import DisturbanceSimulator, ExecutionOptions, execute_path, path_min_clearance

SAMPLES = 2000  # a small roadmap: seconds to grow, still with detours around the gap
LEGS = 8
EXECUTIONS = 20
W_UNCERTAINTY = 5.0
HIGH, LOW = Observation(current_speed=0.6), Observation(current_speed=0.1)


@pytest.fixture(scope="module")
def setup():
    """The gap problem, its first trade-off legs and the two planners (the network at its priors)."""
    problem = build_problem(RoadmapOptions(max_samples=SAMPLES, seed=0, connect_k=AHMP_BENCH_OPTIONS.connect_k),
                            scene=data_dir() / "scenes" / GAP_SCENE_FILE)
    tasks = load_gap_goals()
    _, legs = split_legs(tasks.legs(), 0, 40, seed=0)
    ends = [(tasks.port[i], tasks.starboard[j]) if fwd else (tasks.starboard[j], tasks.port[i]) for i, j, fwd in legs]
    return problem, ends


def _run(problem, planner, ends, obs: Observation, key: int) -> tuple[list[int], list[float], list[float]]:
    """Successes (of EXECUTIONS, common random numbers per leg), lengths and clearances of the
    first LEGS solved legs."""
    succ, lengths, clear = [], [], []
    for i, (s, g) in enumerate(ends):
        res = planner.query(s, g, observation=obs)
        assert res.solved and res.path is not None
        streams = [np.random.default_rng([key, i, k]) for k in range(EXECUTIONS)]
        outs = execute_path(problem.ctx, DisturbanceSimulator(), res.path, obs, EXECUTIONS, ExecutionOptions(),
                            streams=streams)
        succ.append(sum(o.success for o in outs))
        lengths.append(float(res.length))
        clear.append(path_min_clearance(problem.ctx, res.path, 0.05))
        if len(succ) == LEGS:
            break
    return succ, lengths, clear


def _bn_planner(problem):
    opts = replace(AHMP_BENCH_OPTIONS, w_uncertainty=W_UNCERTAINTY, use_belief=True, clearance_links=None)
    return make_ahmp(problem.ctx, problem.shared, opts, belief=BayesianNetwork())


def test_network_beats_the_shortest_path_in_a_strong_current(setup):
    """At 0.6 m/s, paired over the same legs and disturbances, AHMP with the network succeeds at
    least 15 pp more often than PRM's shortest path (23 pp when written), through paths with more
    clearance."""
    problem, ends = setup
    bn = _run(problem, _bn_planner(problem), ends, HIGH, 1)
    prm = _run(problem, make_ablation(problem.ctx, problem.shared), ends, HIGH, 1)
    diff = (np.sum(bn[0]) - np.sum(prm[0])) / (LEGS * EXECUTIONS)
    assert diff >= 0.15, f"network gain {100 * diff:.1f} pp"
    assert np.mean(bn[2]) > np.mean(prm[2]) + 0.03
    stats = paired_stats(np.array(bn[0]) / EXECUTIONS, np.array(prm[0]) / EXECUTIONS)
    assert stats["ci_low"] > 0.0


def test_network_costs_little_length_in_calm_water(setup):
    """At 0.1 m/s the network's paths are at most 10 % longer in total than the shortest paths and
    do not succeed less often on the same disturbances."""
    problem, ends = setup
    bn = _run(problem, _bn_planner(problem), ends, LOW, 2)
    prm = _run(problem, make_ablation(problem.ctx, problem.shared), ends, LOW, 2)
    assert sum(bn[1]) <= 1.10 * sum(prm[1])
    assert sum(bn[0]) >= sum(prm[0])


def test_without_the_network_ahmp_takes_the_shortest_paths(setup):
    """The control: AHMP with the network off plans PRM's shortest paths, so the gain above is the
    network's."""
    problem, ends = setup
    off = make_ahmp(problem.ctx, problem.shared, replace(AHMP_BENCH_OPTIONS, w_uncertainty=0.0, use_belief=False))
    prm = make_ablation(problem.ctx, problem.shared)
    for s, g in ends[:LEGS]:
        a, b = off.query(s, g, observation=HIGH), prm.query(s, g, observation=HIGH)
        assert a.length == pytest.approx(b.length, rel=1e-9)


def test_learned_failures_in_tight_passages_lower_their_p_success():
    """Outcomes like the simulator's (tight motions fail at 0.6 m/s, wide ones succeed) teach the
    network to separate them further than its priors do."""
    net = BayesianNetwork()
    tight, wide = PathFeatures(3.0, 0.02), PathFeatures(3.5, 0.15)
    gap0 = net.p_success(HIGH, wide) - net.p_success(HIGH, tight)
    for k in range(60):
        net.update(HIGH, tight, k % 5 == 0)
        net.update(HIGH, wide, k % 10 != 0)
    assert net.p_success(HIGH, wide) - net.p_success(HIGH, tight) > gap0 + 0.1


def _same(a, b) -> bool:
    return a.path.shape == b.path.shape and np.allclose(a.path, b.path, atol=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("floor", [0.5, 0.99])
def test_choices_switch_both_ways_calm_rough_calm(setup, floor):
    """One planner keeps its HMS through calm -> rough -> calm -> rough: in the current it leaves
    the short calm-water paths for ones with more clearance, back in calm water it takes the calm
    paths again, and each repeat of a level is answered from memory (no search). Whatever the
    reuse floor: at 0.5 the calm motions clear it in the current too (a floor-only gate reused
    them), at 0.99 they miss it in calm water (a floor-only gate kept the detours)."""
    problem, ends = setup
    opts = replace(AHMP_BENCH_OPTIONS, w_uncertainty=W_UNCERTAINTY, use_belief=True, clearance_links=None,
                   success_floor=floor)
    pl = make_ahmp(problem.ctx, problem.shared, opts, belief=BayesianNetwork())
    legs = ends[:LEGS]
    phases = [[pl.query(s, g, observation=obs) for s, g in legs] for obs in (LOW, HIGH, LOW, HIGH)]
    calm1, rough1, calm2, rough2 = phases
    assert all(r.solved for ph in phases for r in ph)
    changed = [i for i in range(LEGS) if not _same(calm1[i], rough1[i])]
    assert len(changed) >= LEGS // 2, f"only {len(changed)} of {LEGS} legs changed path in the current"
    clear = [[path_min_clearance(problem.ctx, ph[i].path, 0.05) for i in changed] for ph in (calm1, rough1)]
    assert np.mean(clear[1]) > np.mean(clear[0]) + 0.02
    for again, first in ((calm2, calm1), (rough2, rough1)):
        assert all(_same(a, b) for a, b in zip(again, first, strict=True))
        assert all(r.source == Source.REUSE and r.expansions == 0 for r in again)


def test_reuse_survives_an_unrelated_record_and_calm_water_still_plans_afresh(setup):
    """An outcome recorded in calm water does not stop the exact reuse of the motions chosen in
    the current (the choice there is unchanged); back in calm water the current's detours are
    still not repeated; outcomes that move the current's risk make it decide again."""
    problem, ends = setup
    pl = _bn_planner(problem)
    legs = ends[:LEGS]
    calm = [pl.query(s, g, observation=LOW) for s, g in legs]
    rough = [pl.query(s, g, observation=HIGH) for s, g in legs]
    assert all(r.solved and r.primitive_id is not None for r in calm + rough)
    changed = [i for i in range(LEGS) if not _same(calm[i], rough[i])]
    assert changed  # the current changes the choice: the calm-water check below can fail
    pl.record_outcome(calm[0].primitive_id, True, observation=LOW)  # unrelated to the current's choice
    again = [pl.query(s, g, observation=HIGH) for s, g in legs]
    assert all(r.source == Source.REUSE and _same(r, first) for r, first in zip(again, rough, strict=True))
    calm2 = [pl.query(*legs[i], observation=LOW) for i in changed]
    assert not any(_same(r, rough[i]) for r, i in zip(calm2, changed, strict=True))
    for _ in range(20):  # the current's motion fails again and again: its risk moves
        pl.record_outcome(rough[changed[0]].primitive_id, False, observation=HIGH)
    assert pl.query(*legs[changed[0]], observation=HIGH).source != Source.REUSE


@pytest.mark.slow
def test_recorded_outcomes_teach_the_search(setup):
    """Learning reaches the search: a network whose Success CPD starts uniform plans PRM's
    shortest paths at 0.6 m/s; after outcomes of whole paths executed in the simulator (training
    legs, disjoint from the test legs) it plans paths with more clearance that succeed more often
    on the same disturbances."""
    problem, ends = setup
    uniform = BeliefOptions(success_prior="uniform")
    opts = replace(AHMP_BENCH_OPTIONS, w_uncertainty=W_UNCERTAINTY, use_belief=True, clearance_links=None)
    explorers = [make_ablation(problem.ctx, problem.shared), _bn_planner(problem)]
    net = BayesianNetwork(uniform)
    sim = DisturbanceSimulator(rng=np.random.default_rng(11))
    for s, g in ends[LEGS:2 * LEGS]:
        for explorer in explorers:  # the short path and a wide one, each executed a few times
            res = explorer.query(s, g, observation=HIGH)
            if not res.solved or res.path is None:  # ends in two roadmap components
                continue
            feats = PathFeatures(float(res.length), path_min_clearance(problem.ctx, res.path, 0.05))
            for out in execute_path(problem.ctx, sim, res.path, HIGH, 4, ExecutionOptions()):
                net.update(HIGH, feats, bool(out.success))
    before = _run(problem, make_ahmp(problem.ctx, problem.shared, opts, belief=BayesianNetwork(uniform)), ends,
                  HIGH, 3)
    after = _run(problem, make_ahmp(problem.ctx, problem.shared, opts, belief=net), ends, HIGH, 3)
    prm = _run(problem, make_ablation(problem.ctx, problem.shared), ends, HIGH, 3)
    assert before[1] == pytest.approx(prm[1], rel=1e-9)  # priors only: the shortest paths
    assert np.mean(after[2]) > np.mean(before[2]) + 0.02
    assert (np.sum(after[0]) - np.sum(before[0])) / (LEGS * EXECUTIONS) >= 0.10
