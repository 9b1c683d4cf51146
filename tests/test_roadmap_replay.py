"""Replaying a stored roadmap into OMPL's PRM (plain OMPL problems): lazy, without collision
checks, exact, and safe when PRM asks a question the answers do not hold."""

from __future__ import annotations

import logging

import numpy as np
import pytest
from ompl import base as ob

from ahmp_ompl.roadmap import Roadmap, RoadmapBuilder, RoadmapOptions
from ahmp_ompl.roadmap.replay import ReplayAnswers

N = 300


class _Counted:
    """A toy validity checker (two discs in the unit square) that counts its calls."""

    def __init__(self) -> None:
        self.calls = 0

    def __call__(self, state: ob.State) -> bool:
        self.calls += 1
        x, y = state[0], state[1]
        return (x - 0.3) ** 2 + (y - 0.4) ** 2 > 0.02 and (x - 0.7) ** 2 + (y - 0.6) ** 2 > 0.03


def _si() -> tuple[ob.SpaceInformation, _Counted]:
    space = ob.RealVectorStateSpace(2)
    bounds = ob.RealVectorBounds(2)
    bounds.setLow(0.0)
    bounds.setHigh(1.0)
    space.setBounds(bounds)
    si = ob.SpaceInformation(space)
    checker = _Counted()
    si.setStateValidityChecker(checker)
    si.setStateValidityCheckingResolution(0.01)
    si.setup()
    return si, checker


def _grown(n: int, target: int | None = None) -> tuple[Roadmap, dict[str, object]]:
    si, _ = _si()
    builder = RoadmapBuilder(si, RoadmapOptions(max_samples=n, seed=3))
    roadmap = builder.grow(target=target)
    state = builder.resume_state()
    assert state is not None
    return roadmap, state


def _same(a: Roadmap, b: Roadmap) -> bool:
    xa, xb = a.to_arrays(), b.to_arrays()
    return xa.keys() == xb.keys() and all(np.array_equal(xa[k], xb[k]) for k in xa)


@pytest.fixture(scope="module")
def full() -> tuple[Roadmap, dict[str, object]]:
    return _grown(N)


def test_resumed_roadmap_is_replayed_on_first_use_without_checks(full: tuple[Roadmap, dict[str, object]]) -> None:
    """A resumed builder holds the stored roadmap at once; its PRM gets the stored graph on
    first access, with no validity check, and the roadmap is not re-exported."""
    stored, state = full
    si, checker = _si()
    builder = RoadmapBuilder.resume(si, RoadmapOptions(max_samples=N, seed=3), stored, state)
    assert builder.replay_pending and builder.roadmap is stored
    prm = builder.prm
    assert not builder.replay_pending
    assert prm.milestoneCount() == N and prm.edgeCount() == stored.n_edges
    assert checker.calls == 0
    assert builder.roadmap is stored
    assert builder.prm is prm  # replayed once


def test_growth_after_a_replay_equals_an_uninterrupted_build(full: tuple[Roadmap, dict[str, object]]) -> None:
    """A partial roadmap resumed (replayed) and grown on equals the roadmap of one build."""
    part, state = _grown(N, target=N // 2)
    si, _ = _si()
    builder = RoadmapBuilder.resume(si, RoadmapOptions(max_samples=N, seed=3), part, state)
    grown = builder.grow()
    assert _same(grown, full[0])
    assert builder.prm.milestoneCount() == N


def test_a_question_the_answers_do_not_hold_is_checked(full: tuple[Roadmap, dict[str, object]],
                                                         caplog: pytest.LogCaptureFixture) -> None:
    """Bulk answers missing a valid pair: PRM's question goes to the motion validator, the
    replay is not taken as exact, and the roadmap is PRM's own graph (the true one)."""
    stored, state = full
    src = np.repeat(np.arange(stored.n_vertices), np.diff(stored.indptr))
    earlier = stored.indices < src
    a, b = stored.indices[earlier], src[earlier]
    keep = np.ones(a.size, dtype=bool)
    keep[a.size // 2] = False  # one valid motion PRM will ask about is not listed
    answers = ReplayAnswers.from_candidates(N, a[keep], b[keep], np.ones(int(keep.sum()), dtype=bool))
    si, checker = _si()
    builder = RoadmapBuilder.resume(si, RoadmapOptions(max_samples=N, seed=3), stored, state, answers=answers)
    with caplog.at_level(logging.WARNING, logger="ahmp_ompl.roadmap"):
        prm = builder.prm
    assert checker.calls > 0  # the unlisted motion was checked
    assert prm.edgeCount() == stored.n_edges
    assert builder.roadmap is not stored and builder.roadmap is not None and _same(builder.roadmap, stored)
    assert "exporting PRM's graph" in caplog.text


def test_stored_edges_are_exhaustive(full: tuple[Roadmap, dict[str, object]]) -> None:
    """Replaying stored edges: a pair between stored milestones that is not an edge is "no
    edge" (no check), so PRM holds exactly the stored graph, even one edge short."""
    stored, state = full
    src = np.repeat(np.arange(stored.n_vertices), np.diff(stored.indptr))
    drop = int(np.flatnonzero(stored.indices > src)[0])
    u, v = int(src[drop]), int(stored.indices[drop])
    keep = ~(((src == u) & (stored.indices == v)) | ((src == v) & (stored.indices == u)))
    m = int(keep.sum())
    indptr = np.concatenate([[0], np.cumsum(np.bincount(src[keep], minlength=stored.n_vertices))])
    short = Roadmap(stored.vertices, indptr, stored.indices[keep], stored.weights[keep],
                    metric=stored.metric, complete=True, seed=3)
    assert short.indices.size == m == stored.indices.size - 2
    si, checker = _si()
    builder = RoadmapBuilder.resume(si, RoadmapOptions(max_samples=N, seed=3), short, state)
    assert builder.prm.edgeCount() == short.n_edges
    assert checker.calls == 0 and builder.roadmap is short


def test_answers_from_candidates_are_grouped_by_later_milestone() -> None:
    """ReplayAnswers lists each milestone's earlier candidates in the given order, drops pairs
    past ``n`` and counts the valid ones."""
    ans = ReplayAnswers.from_candidates(4, np.array([0, 1, 0, 2, 1, 3]), np.array([1, 3, 2, 3, 2, 4]),
                                        np.array([True, False, True, True, False, True]))
    assert ans.ptr.tolist() == [0, 0, 1, 3, 5]
    assert ans.cand.tolist() == [0, 0, 1, 1, 2]
    assert ans.ok.tolist() == [True, True, False, False, True]
    assert ans.n_valid == 3 and not ans.exhaustive
