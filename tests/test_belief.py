"""Tests of ahmp_ompl.belief (the Bayesian network); the disturbance simulator is tested in test_sim.py."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ahmp_ompl.belief import (
    CLEARANCE,
    CURRENT_SPEED,
    DISTURBANCE,
    LENGTH,
    NODES,
    PARENTS,
    STATES,
    SUCCESS,
    TRACKING_ERROR,
    TRACKING_GIVEN_DISTURBANCE,
    BayesianNetwork,
    BeliefOptions,
    Observation,
    PathFeatures,
    prior_probabilities,
)
from ahmp_ompl.errors import InputError, OptionsError, UnknownNameError

PROPERTY = settings(derandomize=True, deadline=None, max_examples=60)

observations = st.builds(
    Observation,
    current_speed=st.floats(0.0, 1.5),
    visibility=st.floats(0.0, 1.0),
    station_keeping_error=st.floats(0.0, 0.4),
)
path_features = st.builds(
    PathFeatures,
    length=st.floats(0.0, 8.0),
    min_clearance=st.floats(-0.02, 0.3),
)
evidence_maps = st.fixed_dictionaries(
    {},
    optional={name: st.integers(0, len(STATES[name]) - 1) for name in NODES},
)
histories = st.lists(st.tuples(observations, path_features, st.booleans()), max_size=5)


def _trained(history: list[tuple[Observation, PathFeatures, bool]]) -> BayesianNetwork:
    net = BayesianNetwork()
    for obs, features, ok in history:
        net.update(obs, features, ok)
    return net


# -- the network ----------------------------------------------------------------------------


@PROPERTY
@given(histories, evidence_maps, st.sampled_from(NODES))
def test_posteriors_are_distributions(history, evidence, node):
    """Every posterior, for any node and any evidence subset, is a distribution."""
    post = _trained(history).posterior(node, evidence)
    assert post.shape == (len(STATES[node]),)
    assert np.all(post >= 0.0) and np.all(post <= 1.0)
    assert post.sum() == pytest.approx(1.0, abs=1e-12)


@PROPERTY
@given(histories, observations, path_features)
def test_p_success_matches_generic_posterior(history, obs, features):
    """p_success is a probability equal to the generic posterior query; uncertainty is 1 - it."""
    net = _trained(history)
    p = net.p_success(obs, features)
    assert 0.0 <= p <= 1.0
    assert p == pytest.approx(net.posterior(SUCCESS, net.evidence(obs, features))[1], abs=1e-12)
    assert net.uncertainty(obs, features) == pytest.approx(1.0 - p)


@PROPERTY
@given(histories, observations, path_features)
def test_p_success_at_clearance_sums_the_length_out(history, obs, features):
    """The edge query P(success | E, clearance) is the generic posterior without Length evidence."""
    net = _trained(history)
    ev = net.evidence(obs, features)
    del ev[LENGTH]
    p = net.p_success_at_clearance(obs, features.min_clearance)
    assert p == pytest.approx(net.posterior(SUCCESS, ev)[1], abs=1e-12)


def test_path_outcomes_teach_the_edge_query():
    """Outcomes of whole (medium / long) paths move the edge query of a network whose Success CPD
    starts uniform: tight motions in a strong current become riskier than wide ones."""
    net = BayesianNetwork(BeliefOptions(success_prior="uniform"))
    high = Observation(current_speed=0.6)
    assert net.p_success_at_clearance(high, 0.02) == pytest.approx(net.p_success_at_clearance(high, 0.15))
    for k in range(40):
        net.update(high, PathFeatures(3.9, 0.02), k % 3 == 0)
        net.update(high, PathFeatures(4.7, 0.15), k % 8 != 0)
    assert net.p_success_at_clearance(high, 0.15) - net.p_success_at_clearance(high, 0.02) > 0.2


@PROPERTY
@given(observations, path_features, st.floats(0.0, 1.5), st.floats(0.0, 1.5))
def test_p_success_non_increasing_in_current(obs, features, a, b):
    """At the prior, more current never raises P(success)."""
    net = BayesianNetwork()
    lo, hi = sorted((a, b))
    p_lo = net.p_success(Observation(lo, obs.visibility, obs.station_keeping_error), features)
    p_hi = net.p_success(Observation(hi, obs.visibility, obs.station_keeping_error), features)
    assert p_hi <= p_lo + 1e-12


@PROPERTY
@given(observations, path_features, st.floats(0.0, 0.4), st.floats(0.0, 0.4))
def test_p_success_non_increasing_in_station_keeping_error(obs, features, a, b):
    """At the prior, more station-keeping error never raises P(success)."""
    net = BayesianNetwork()
    lo, hi = sorted((a, b))
    p_lo = net.p_success(Observation(obs.current_speed, obs.visibility, lo), features)
    p_hi = net.p_success(Observation(obs.current_speed, obs.visibility, hi), features)
    assert p_hi <= p_lo + 1e-12


@PROPERTY
@given(observations, path_features, st.floats(0.0, 1.0), st.floats(0.0, 1.0))
def test_p_success_non_decreasing_in_visibility(obs, features, a, b):
    """At the prior, better visibility never lowers P(success)."""
    net = BayesianNetwork()
    lo, hi = sorted((a, b))
    p_lo = net.p_success(Observation(obs.current_speed, lo, obs.station_keeping_error), features)
    p_hi = net.p_success(Observation(obs.current_speed, hi, obs.station_keeping_error), features)
    assert p_hi >= p_lo - 1e-12


@PROPERTY
@given(observations, path_features, st.floats(-0.02, 0.3), st.floats(-0.02, 0.3))
def test_p_success_non_decreasing_in_clearance(obs, features, a, b):
    """At the prior, more clearance never lowers P(success)."""
    net = BayesianNetwork()
    lo, hi = sorted((a, b))
    p_lo = net.p_success(obs, PathFeatures(features.length, lo))
    p_hi = net.p_success(obs, PathFeatures(features.length, hi))
    assert p_hi >= p_lo - 1e-12


def test_fresh_cpds_equal_stated_priors():
    """With no data every CPD is the stated prior, normalised, at prior_strength pseudo-counts."""
    options = BeliefOptions(prior_strength=7.0)
    net = BayesianNetwork(options)
    priors = prior_probabilities()
    assert net.num_outcomes == 0
    for name in NODES:
        np.testing.assert_allclose(net.cpd(name), priors[name], rtol=0, atol=1e-15)
        np.testing.assert_allclose(net.cpd(name).sum(axis=-1), 1.0)
        np.testing.assert_allclose(net.counts(name).sum(axis=-1), 7.0)
    np.testing.assert_allclose(net.cpd(TRACKING_ERROR), np.array(TRACKING_GIVEN_DISTURBANCE))
    np.testing.assert_allclose(net.cpd(CURRENT_SPEED), [1 / 3, 1 / 3, 1 / 3])
    calm, worst = net.cpd(DISTURBANCE)[0, 2, 0], net.cpd(DISTURBANCE)[2, 0, 2]
    assert calm[0] > 0.7 and worst[2] > 0.7
    np.testing.assert_allclose(calm, worst[::-1])


def test_successes_raise_and_failures_lower_p_success():
    """Repeated successes under some evidence raise its P(success); repeated failures lower it."""
    obs = Observation(current_speed=0.5, visibility=0.5, station_keeping_error=0.1)
    features = PathFeatures(length=3.0, min_clearance=0.04)
    good, bad = BayesianNetwork(), BayesianNetwork()
    p0 = good.p_success(obs, features)
    for _ in range(40):
        good.update(obs, features, True)
        bad.update(obs, features, False)
    assert good.num_outcomes == bad.num_outcomes == 40
    assert good.p_success(obs, features) > p0 + 0.1
    assert bad.p_success(obs, features) < p0 - 0.1


def test_update_adds_one_count_per_row_family():
    """A soft update adds exactly one (fractional) count to each CPD, only in consistent rows."""
    net = BayesianNetwork()
    before = {name: net.counts(name) for name in NODES}
    obs = Observation(0.0, 1.0, 0.0)
    net.update(obs, PathFeatures(1.0, 0.2), False, tracking_error=0.1)
    for name in NODES:
        assert (net.counts(name) - before[name]).sum() == pytest.approx(1.0)
    added = net.counts(TRACKING_ERROR) - before[TRACKING_ERROR]
    np.testing.assert_allclose(added[:, :2], 0.0)  # tracking error observed as "large"
    added_d = net.counts(DISTURBANCE) - before[DISTURBANCE]
    assert added_d[0, 2, 0].sum() == pytest.approx(1.0)  # only the calm-water row


def test_measured_tracking_error_makes_it_observed():
    """With a measured tracking error, the Success CPD learns in that tracking-error row only."""
    net = BayesianNetwork()
    before = net.counts(SUCCESS)
    net.update(Observation(0.5), PathFeatures(1.0, 0.01), True, tracking_error=0.0)
    added = net.counts(SUCCESS) - before
    assert added[0, 0, 0, 1] == pytest.approx(1.0)
    assert added.sum() == pytest.approx(1.0)


@PROPERTY
@given(histories)
def test_dict_round_trip(history):
    """to_dict -> JSON -> from_dict gives an equal network with equal answers."""
    net = _trained(history)
    again = BayesianNetwork.from_dict(json.loads(json.dumps(net.to_dict())))
    assert again == net
    assert again.to_dict() == net.to_dict()
    obs, features = Observation(0.3, 0.5, 0.1), PathFeatures(2.0, 0.05)
    assert again.p_success(obs, features) == net.p_success(obs, features)


def test_from_dict_rejects_bad_data():
    """from_dict names what is wrong: format, shape, non-positive counts."""
    data = BayesianNetwork().to_dict()
    with pytest.raises(InputError, match="format"):
        BayesianNetwork.from_dict({**data, "version": 99})
    bad = json.loads(json.dumps(data))
    bad["counts"][TRACKING_ERROR] = [[1.0, 1.0]]
    with pytest.raises(InputError, match="shape"):
        BayesianNetwork.from_dict(bad)
    bad["counts"][TRACKING_ERROR] = [[0.0, 1.0, 1.0]] * 3
    with pytest.raises(InputError, match="> 0"):
        BayesianNetwork.from_dict(bad)


def test_bif_export_lists_every_variable():
    """The BIF text declares every variable and a probability block for each."""
    text = BayesianNetwork().to_bif()
    assert text.startswith("network ahmp_belief {")
    for name in NODES:
        assert f"variable {name} {{" in text
        header = f"probability ( {name}" + (
            f" | {', '.join(PARENTS[name])}" if PARENTS[name] else ""
        )
        assert header + " )" in text
    assert "(low, poor, low)" in text


def test_unknown_node_and_state_list_the_valid_ones():
    """Queries with an unknown node or state raise UnknownNameError listing the valid names."""
    net = BayesianNetwork()
    with pytest.raises(UnknownNameError, match="Disturbance"):
        net.posterior("Current")
    with pytest.raises(UnknownNameError, match="tight, moderate, wide"):
        net.posterior(SUCCESS, {CLEARANCE: "narrow"})
    np.testing.assert_allclose(net.posterior(CLEARANCE, {CLEARANCE: "wide"}), [0.0, 0.0, 1.0])


def test_observation_parse_and_validation():
    """Observation.parse reads the CLI form; bad keys and values raise with helpful messages."""
    obs = Observation.parse("current=0.4, visibility=0.8,skerr=0.05")
    assert obs == Observation(0.4, 0.8, 0.05)
    assert Observation.parse("current_speed=0.2") == Observation(current_speed=0.2)
    with pytest.raises(InputError, match="valid keys: current, current_speed, visibility, skerr"):
        Observation.parse("speed=0.4")
    with pytest.raises(InputError, match="not a number"):
        Observation.parse("current=fast")
    with pytest.raises(InputError, match="twice"):
        Observation.parse("current=0.1,current_speed=0.2")
    with pytest.raises(InputError, match="empty"):
        Observation.parse("  ")
    with pytest.raises(InputError, match=r"visibility must be in \[0, 1\]"):
        Observation.parse("visibility=1.5")
    with pytest.raises(InputError, match="current_speed must be finite and >= 0"):
        Observation(current_speed=-0.1)
    with pytest.raises(InputError, match="station_keeping_error"):
        Observation(station_keeping_error=float("nan"))
    with pytest.raises(InputError, match="length"):
        PathFeatures(length=-1.0, min_clearance=0.1)


def test_options_validation():
    """Options reject non-increasing or non-positive thresholds and a non-positive prior strength."""
    with pytest.raises(OptionsError, match="strictly increasing"):
        BeliefOptions(current_thresholds=(0.35, 0.15))
    with pytest.raises(OptionsError, match="positive"):
        BeliefOptions(clearance_thresholds=(0.0, 0.08))
    with pytest.raises(OptionsError, match=r"\(0, 1\)"):
        BeliefOptions(visibility_thresholds=(0.3, 1.2))
    with pytest.raises(OptionsError, match="prior_strength"):
        BeliefOptions(prior_strength=0.0)
    with pytest.raises(OptionsError, match="valid keys"):
        BeliefOptions.from_dict({"current": [0.1, 0.2]})
