"""The compiled A* (ahmp_ompl.roadmap.search) against the pure-Python reference on seeded random roadmaps."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial import cKDTree

from ahmp_ompl.roadmap import Roadmap, SpaceMetric, astar, astar_reference, search

#: Random roadmaps per property test, and queries per roadmap.
N_ROADMAPS = 12
N_QUERIES = 8


def random_roadmap(seed: int, n: int = 600, d: int = 4, k: int = 8, metric: SpaceMetric | None = None) -> Roadmap:
    """A k-nearest-neighbour graph on uniform points, 70 % of the candidate edges kept (so it can
    have several components), weights = the metric's distances."""
    rng = np.random.default_rng(seed)
    v = rng.uniform(-1.0, 1.0, (n, d))
    _, nb = cKDTree(v).query(v, k + 1)
    a = np.repeat(np.arange(n), k)
    b = nb[:, 1:].ravel()
    keep = rng.random(a.size) < 0.7
    e = np.unique(np.stack([np.minimum(a[keep], b[keep]), np.maximum(a[keep], b[keep])], axis=1), axis=0)
    src = np.concatenate([e[:, 0], e[:, 1]])
    dst = np.concatenate([e[:, 1], e[:, 0]])
    order = np.lexsort((dst, src))
    src, dst = src[order], dst[order]
    indptr = np.concatenate([[0], np.cumsum(np.bincount(src, minlength=n))])
    m = metric if metric is not None else SpaceMetric.euclid(d)
    weights = m.distance(v[src], v[dst])
    return Roadmap(v, indptr, dst, weights, metric=m)


def _queries(rm: Roadmap, seed: int) -> list[tuple[list[tuple[int, float]], list[tuple[int, float]]]]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(N_QUERIES):
        starts = [(int(i), float(rng.uniform(0.0, 0.2))) for i in rng.integers(0, rm.n_vertices, rng.integers(1, 4))]
        goals = [(int(i), float(rng.uniform(0.0, 0.2))) for i in rng.integers(0, rm.n_vertices, rng.integers(1, 7))]
        out.append((starts, goals))
    return out


def _assert_same(rm: Roadmap, starts: list[tuple[int, float]], goals: list[tuple[int, float]], **kw: object) -> None:
    got = astar(rm, starts, goals, **kw)  # type: ignore[arg-type]
    ref = astar_reference(rm, starts, goals, **kw)  # type: ignore[arg-type]
    assert got.cost == ref.cost
    assert got.path == ref.path  # random real weights: no two paths tie
    assert got.expansions == ref.expansions
    assert got.stopped == ref.stopped


@pytest.mark.parametrize("seed", range(N_ROADMAPS))
def test_compiled_equals_reference_euclidean(seed: int) -> None:
    """Multi-start, multi-goal Euclidean A*: same cost, path and expansions as the reference."""
    rm = random_roadmap(seed)
    for starts, goals in _queries(rm, 1000 + seed):
        _assert_same(rm, starts, goals)


@pytest.mark.parametrize("seed", range(N_ROADMAPS))
def test_compiled_equals_reference_edge_costs_and_removed_edges(seed: int) -> None:
    """A composite edge cost with inf (removed) edges and a heuristic scale gives the reference's
    results."""
    rm = random_roadmap(seed)
    rng = np.random.default_rng(seed)
    cost = rm.weights * rng.uniform(1.5, 3.0, rm.weights.size)
    cost[rng.random(cost.size) < 0.1] = np.inf
    for starts, goals in _queries(rm, 2000 + seed):
        _assert_same(rm, starts, goals, edge_cost=cost, heuristic_scale=1.5)


@pytest.mark.parametrize("seed", range(4))
def test_compiled_equals_reference_dijkstra_and_goal_q(seed: int) -> None:
    """The zero heuristic (Dijkstra) and the goal-configuration heuristic give the reference's
    results."""
    rm = random_roadmap(seed)
    for starts, goals in _queries(rm, 3000 + seed):
        _assert_same(rm, starts, goals, heuristic="zero")
        gq = rm.vertices[goals[0][0]]
        _assert_same(rm, starts, [(goals[0][0], 0.0)], goal_q=gq)


@pytest.mark.parametrize("seed", range(4))
def test_compiled_equals_reference_so2_compound_metric(seed: int) -> None:
    """A compound metric (weighted R^2 + SO(2) leaves, wrapped angles) gives the reference's
    results."""
    metric = SpaceMetric(("real", "so2"), (2, 1), (1.0, 0.5))
    rm = random_roadmap(seed, d=3, metric=metric)
    for starts, goals in _queries(rm, 4000 + seed):
        _assert_same(rm, starts, goals)


def test_heap_growth_on_a_large_search() -> None:
    """A search whose open list outgrows the initial capacity still equals the reference."""
    rm = random_roadmap(7, n=6000, d=3, k=12)
    _assert_same(rm, [(0, 0.0)], [(rm.n_vertices - 1, 0.0)], heuristic="zero")


def test_termination_condition_checked_every_chunk() -> None:
    """The termination condition is called every PTC_CHECK_EVERY expansions and stops the search
    with the same expansion count as the reference."""
    rm = random_roadmap(3, n=6000, d=3, k=10)
    calls = [0]

    def ptc() -> bool:
        calls[0] += 1
        return calls[0] >= 2

    res = astar(rm, [(0, 0.0)], [(rm.n_vertices - 1, 0.0)], heuristic="zero", ptc=ptc)
    assert res.stopped and not res.found and math.isinf(res.cost)
    assert res.expansions == 2 * search.PTC_CHECK_EVERY
    calls[0] = 0
    ref = astar_reference(rm, [(0, 0.0)], [(rm.n_vertices - 1, 0.0)], heuristic="zero", ptc=ptc)
    assert ref.expansions == res.expansions and ref.stopped


def test_callable_heuristic_uses_reference() -> None:
    """A callable heuristic is honoured (it runs in the reference search)."""
    rm = random_roadmap(1)
    seen: list[int] = []

    def h(v: int) -> float:
        seen.append(v)
        return 0.0

    res = astar(rm, [(0, 0.0)], [(5, 0.0)], heuristic=h)
    assert seen
    assert res.cost == astar(rm, [(0, 0.0)], [(5, 0.0)], heuristic="zero").cost


def test_warm_is_idempotent_and_timed() -> None:
    """warm() loads the kernels once and reports the first load's time."""
    first = search.warm()
    assert search.warm() == first == search.warm_seconds()
    assert first > 0.0


def test_import_does_not_load_numba() -> None:
    """Importing the package (and the roadmap module) does not import numba."""
    code = "import sys, ahmp_ompl, ahmp_ompl.roadmap; print('numba' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_from_arrays_rejects_asymmetric_edges_and_weights() -> None:
    """Roadmap.from_arrays accepts its own output and refuses an edge stored one way only or
    with two different weights."""
    from ahmp_ompl.errors import InputError

    rm = random_roadmap(2, n=200)
    arrays = rm.to_arrays()
    assert Roadmap.from_arrays(arrays).n_edges == rm.n_edges
    bad_w = dict(arrays, weights=arrays["weights"].copy())
    bad_w["weights"][0] += 1e-3
    with pytest.raises(InputError, match="symmetric"):
        Roadmap.from_arrays(bad_w)
    bad_e = dict(arrays, indices=arrays["indices"].copy())
    row0 = bad_e["indices"][: arrays["indptr"][1]]
    free = next(v for v in range(1, rm.n_vertices) if v not in set(row0.tolist()) and v > row0.max())
    bad_e["indices"][arrays["indptr"][1] - 1] = free  # still sorted, now one-way
    with pytest.raises(InputError, match="symmetric"):
        Roadmap.from_arrays(bad_e)


def test_warm_covers_the_types_searches_use() -> None:
    """After warm(), searches on a roadmap (read-only arrays), with a writable per-edge cost
    array, with Dijkstra and with a goal configuration compile nothing new: the JIT (or the
    on-disk cache load) never lands in a query."""
    from ahmp_ompl.roadmap import _search_kernels

    search.warm()
    before = (len(_search_kernels.kernel.signatures), len(_search_kernels.heuristic.signatures))
    rm = random_roadmap(5)
    astar(rm, [(0, 0.0)], [(9, 0.0), (17, 0.1)])
    astar(rm, [(0, 0.0)], [(9, 0.0)], edge_cost=np.array(rm.weights) * 2.0, heuristic_scale=2.0)
    astar(rm, [(0, 0.0)], [(9, 0.0)], heuristic="zero")
    astar(rm, [(0, 0.0)], [(9, 0.0)], goal_q=rm.vertices[9])
    after = (len(_search_kernels.kernel.signatures), len(_search_kernels.heuristic.signatures))
    assert after == before


def test_symmetry_check_past_65536_milestones_accepts_and_refuses() -> None:
    """Above 65,536 milestones (the two-pass 16-bit radix sort) the symmetry check accepts a
    symmetric roadmap and refuses one with an edge stored one way or with two weights."""
    from ahmp_ompl.roadmap.graph import csr_is_symmetric

    n = 70_000
    rng = np.random.default_rng(4)
    a = rng.integers(0, n, 50_000)
    b = (a + rng.integers(1, n, a.size)) % n
    e = np.unique(np.stack([np.minimum(a, b), np.maximum(a, b)], axis=1), axis=0)
    w = rng.uniform(0.1, 1.0, len(e))
    src, dst, ww = np.concatenate([e[:, 0], e[:, 1]]), np.concatenate([e[:, 1], e[:, 0]]), np.concatenate([w, w])
    order = np.lexsort((dst, src))
    src, dst, ww = src[order], dst[order], ww[order]
    indptr = np.concatenate([[0], np.cumsum(np.bincount(src, minlength=n))])
    assert csr_is_symmetric(indptr, dst, ww)
    heavier = ww.copy()
    heavier[dst.size // 2] += 1e-3
    assert not csr_is_symmetric(indptr, dst, heavier)
    k = dst.size // 3  # drop one direction of one edge
    row = int(np.searchsorted(indptr, k, side="right")) - 1
    one_way = indptr.copy()
    one_way[row + 1:] -= 1
    assert not csr_is_symmetric(one_way, np.delete(dst, k), np.delete(ww, k))
