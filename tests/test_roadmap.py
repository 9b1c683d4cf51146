"""Tests of the numpy roadmap, its OMPL PRM growth, connection and A* (plain OMPL problems)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from ompl import base as ob
from scipy.sparse.csgraph import connected_components, dijkstra

from ahmp_ompl.errors import ConfigurationError, InputError, OptionsError
from ahmp_ompl.roadmap import (
    Roadmap,
    RoadmapOptions,
    SpaceMetric,
    array_to_path,
    array_to_state,
    astar,
    astar_vertices,
    build_roadmap,
    connect,
    path_to_array,
    state_to_array,
)
from ompl_toys import unit_box

REPO = Path(__file__).resolve().parents[1]

# A toy problem shared by the tests and (as source) by the subprocess determinism test.
TOY_SOURCE = textwrap.dedent(
    """
    import numpy as np
    from ompl import base as ob

    def make_si(dim, resolution=0.01):
        space = ob.RealVectorStateSpace(dim)
        bounds = ob.RealVectorBounds(dim)
        bounds.setLow(0.0)
        bounds.setHigh(1.0)
        space.setBounds(bounds)
        si = ob.SpaceInformation(space)
        rng = np.random.default_rng(100 + dim)
        centres = rng.uniform(0.2, 0.8, (4, dim)).tolist()
        r2 = (0.12 if dim == 2 else 0.3) ** 2

        def valid(state):
            x = [state[i] for i in range(dim)]
            if 0.45 < x[0] < 0.55 and not 0.40 < x[1] < 0.60:  # a wall with a gap
                return False
            for c in centres:
                if sum((a - b) ** 2 for a, b in zip(x, c)) < r2:
                    return False
            return True

        si.setStateValidityChecker(valid)
        si.setStateValidityCheckingResolution(resolution)
        si.setup()
        return si
    """
)
_namespace: dict[str, object] = {}
exec(TOY_SOURCE, _namespace)  # noqa: S102 - test fixture source, also run in a subprocess
make_si = _namespace["make_si"]


def walled_si(dim: int = 2) -> ob.SpaceInformation:
    """A unit box split by a full wall at x0 = 0.5 (two components)."""
    si = ob.SpaceInformation(unit_box(dim))
    si.setStateValidityChecker(lambda s: not 0.45 < s[0] < 0.55)
    si.setStateValidityCheckingResolution(0.01)
    si.setup()
    return si


@pytest.fixture(scope="module")
def si2() -> ob.SpaceInformation:
    return make_si(2)  # type: ignore[operator]


@pytest.fixture(scope="module")
def si5() -> ob.SpaceInformation:
    return make_si(5)  # type: ignore[operator]


@pytest.fixture(scope="module")
def rm2(si2: ob.SpaceInformation) -> Roadmap:
    return build_roadmap(si2, RoadmapOptions(max_samples=600, seed=1))[0]


@pytest.fixture(scope="module")
def rm5(si5: ob.SpaceInformation) -> Roadmap:
    return build_roadmap(si5, RoadmapOptions(max_samples=800, seed=2))[0]


def _same(a: Roadmap, b: Roadmap) -> bool:
    xa, xb = a.to_arrays(), b.to_arrays()
    return xa.keys() == xb.keys() and all(np.array_equal(xa[k], xb[k]) for k in xa)


# --- options and conversion ---------------------------------------------------------------
@pytest.mark.parametrize(
    "kwargs",
    [{"max_samples": 0}, {"k_neighbors": 0}, {"connect_k": 0}, {"seed": -1}, {"seed": 1.5},
     {"max_samples": True}, {"sampler": "halton"}],
)
def test_options_reject_invalid(kwargs: dict[str, object]) -> None:
    """RoadmapOptions rejects out-of-range values with OptionsError."""
    with pytest.raises(OptionsError):
        RoadmapOptions(**kwargs)  # type: ignore[arg-type]


def test_state_array_round_trip(si5: ob.SpaceInformation) -> None:
    """array_to_state sets every coordinate and state_to_array reads them back."""
    space = si5.getStateSpace()
    q = np.array([0.1, 0.2, 0.3, 0.4, 0.5])
    assert np.array_equal(state_to_array(space, array_to_state(space, q)), q)
    with pytest.raises(ConfigurationError):
        array_to_state(space, [0.1, 0.2])
    with pytest.raises(ConfigurationError):
        array_to_state(space, [0.1, 0.2, math.nan, 0.4, 0.5])
    path = array_to_path(si5, np.array([q, q * 0.5]))
    assert np.array_equal(path_to_array(space, path), np.array([q, q * 0.5]))


def test_compound_space_conversion_and_metric() -> None:
    """A compound R^2 x SO(2) space converts by index and its metric equals OMPL's distance."""
    space = ob.CompoundStateSpace()
    r2 = ob.RealVectorStateSpace(2)
    bounds = ob.RealVectorBounds(2)
    bounds.setLow(-1.0)
    bounds.setHigh(1.0)
    r2.setBounds(bounds)
    space.addSubspace(r2, 1.0)
    space.addSubspace(ob.SO2StateSpace(), 0.5)
    metric = SpaceMetric.from_space(space)
    assert not metric.euclidean
    a, b = np.array([0.1, -0.2, 3.0]), np.array([0.4, 0.3, -3.0])
    sa, sb = array_to_state(space, a), array_to_state(space, b)
    assert np.array_equal(state_to_array(space, sa), a)
    assert math.isclose(float(metric.distance(a, b)), space.distance(sa, sb), rel_tol=1e-12)
    assert math.isclose(metric.scalar()(a.tolist(), b.tolist()), space.distance(sa, sb))
    with pytest.raises(InputError):
        SpaceMetric.from_space(ob.SE2StateSpace())


# --- building ------------------------------------------------------------------------------
def test_same_seed_same_roadmap_and_different_seed_differs(si2: ob.SpaceInformation) -> None:
    """Two builds with one seed give identical arrays; another seed gives a different roadmap."""
    a, _ = build_roadmap(si2, RoadmapOptions(max_samples=300, seed=7))
    b, _ = build_roadmap(si2, RoadmapOptions(max_samples=300, seed=7))
    c, _ = build_roadmap(si2, RoadmapOptions(max_samples=300, seed=8))
    assert _same(a, b) and a.seed == 7
    assert a.vertices.shape != c.vertices.shape or not np.array_equal(a.vertices, c.vertices)


def test_determinism_across_processes(si5: ob.SpaceInformation) -> None:
    """A build in a fresh interpreter gives the same roadmap as one in this process."""
    here, _ = build_roadmap(si5, RoadmapOptions(max_samples=300, seed=11))
    script = TOY_SOURCE + textwrap.dedent(
        """
        import hashlib, json, sys
        from ahmp_ompl.roadmap import RoadmapOptions, build_roadmap
        rm, _ = build_roadmap(make_si(5), RoadmapOptions(max_samples=300, seed=11))
        h = hashlib.sha256()
        for key, value in rm.to_arrays().items():
            h.update(key.encode()); h.update(value.tobytes())
        sys.stdout.write(json.dumps({"digest": h.hexdigest()}) + "\\n")
        sys.stdout.flush()
        """
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         cwd=REPO, timeout=120, check=True)
    digest = json.loads(out.stdout.strip().splitlines()[-1])["digest"]
    import hashlib

    h = hashlib.sha256()
    for key, value in here.to_arrays().items():
        h.update(key.encode())
        h.update(value.tobytes())
    assert digest == h.hexdigest()


def test_allocator_is_cleared_after_build(si2: ob.SpaceInformation) -> None:
    """After a build the SpaceInformation allocates OMPL's own sampler again."""
    build_roadmap(si2, RoadmapOptions(max_samples=50, seed=3))
    sampler = si2.allocValidStateSampler()
    assert sampler.getName() != "seeded_uniform"


@pytest.mark.parametrize("name", ["rm2", "rm5"])
def test_csr_symmetric_sorted_and_weights_are_distances(
    name: str, request: pytest.FixtureRequest
) -> None:
    """The CSR graph is symmetric, rows sorted, no self loops, weights equal si.distance."""
    rm: Roadmap = request.getfixturevalue(name)
    si: ob.SpaceInformation = request.getfixturevalue(name.replace("rm", "si"))
    m = rm.csr_matrix()
    assert (m != m.T).nnz == 0
    assert rm.n_edges * 2 == rm.indices.size and rm.n_edges > rm.n_vertices
    rows = np.repeat(np.arange(rm.n_vertices), np.diff(rm.indptr))
    assert not np.any(rows == rm.indices)
    for v in range(rm.n_vertices):
        assert np.all(np.diff(rm.neighbors(v)[0]) > 0)
    space = si.getStateSpace()
    pick = np.random.default_rng(0).choice(rm.indices.size, 300, replace=False)
    for e in pick.tolist():
        s1 = array_to_state(space, rm.vertices[rows[e]])
        s2 = array_to_state(space, rm.vertices[rm.indices[e]])
        assert math.isclose(rm.weights[e], si.distance(s1, s2), rel_tol=1e-12, abs_tol=1e-15)


@pytest.mark.parametrize("name", ["rm2", "rm5"])
def test_every_edge_motion_valid(name: str, request: pytest.FixtureRequest) -> None:
    """Re-checking every roadmap edge with si.checkMotion succeeds (and vertices are valid)."""
    rm: Roadmap = request.getfixturevalue(name)
    si: ob.SpaceInformation = request.getfixturevalue(name.replace("rm", "si"))
    space = si.getStateSpace()
    states = [array_to_state(space, row) for row in rm.vertices]
    assert all(si.isValid(s) for s in states)
    rows = np.repeat(np.arange(rm.n_vertices), np.diff(rm.indptr))
    for a, b in zip(rows.tolist(), rm.indices.tolist(), strict=True):
        if a < b:
            assert si.checkMotion(states[a], states[b])


def test_components_match_scipy() -> None:
    """Component labels match scipy's connected components; a full wall gives >= 2 components."""
    rm, _ = build_roadmap(walled_si(), RoadmapOptions(max_samples=300, seed=5))
    n, labels = connected_components(rm.csr_matrix(), directed=False)
    assert rm.n_components == n >= 2
    assert np.array_equal(rm.component, labels)
    left = rm.vertices[:, 0] < 0.5
    assert len(set(rm.component[left]) & set(rm.component[~left])) == 0


def test_isolated_milestones_are_kept() -> None:
    """Vertex ids follow PRM's milestone order and isolated milestones are kept."""
    space = unit_box(2)
    si = ob.SpaceInformation(space)
    si.setStateValidityChecker(lambda s: math.sin(60 * s[0]) * math.sin(60 * s[1]) > -0.2)
    si.setStateValidityCheckingResolution(0.002)
    si.setup()
    rm, prm = build_roadmap(si, RoadmapOptions(max_samples=200, k_neighbors=2, seed=0))
    pd = ob.PlannerData(si)
    prm.getPlannerData(pd)
    degree = np.diff(rm.indptr)
    assert rm.n_vertices == prm.milestoneCount() == 200 > pd.numVertices()
    assert np.count_nonzero(degree == 0) == 200 - pd.numVertices()
    draws = np.random.default_rng(0).random((4096, 2))  # the seeded sampler's first block
    first = next(x for x in draws if si.isValid(array_to_state(space, x)))
    assert np.array_equal(rm.vertices[0], first)


def test_ptc_stops_growth_early(si2: ob.SpaceInformation) -> None:
    """A firing termination condition stops growth: fewer milestones, complete=False."""
    calls = {"n": 0}

    def stop() -> bool:
        calls["n"] += 1
        return calls["n"] > 40

    seen: list[tuple[int, int]] = []
    rm, prm = build_roadmap(si2, RoadmapOptions(max_samples=1000, seed=1), ptc=stop,
                            progress=lambda done, total: seen.append((done, total)))
    assert not rm.complete and prm.milestoneCount() < 1000
    assert rm.n_vertices == prm.milestoneCount() <= 40
    assert seen and seen[-1] == (prm.milestoneCount(), 1000)
    full, _ = build_roadmap(si2, RoadmapOptions(max_samples=200, seed=1),
                            ptc=ob.PlannerTerminationCondition(lambda: False))
    assert full.complete


# --- nearest and connect --------------------------------------------------------------------
def test_nearest_matches_brute_force(rm5: Roadmap) -> None:
    """The k-d tree and the brute-force scan return the same nearest vertices, sorted."""
    q = np.full(5, 0.3)
    ids, dist = rm5.nearest(q, 7)
    bids, bdist = rm5.nearest(q, 7, distance=lambda a, b: np.linalg.norm(b - a, axis=1))
    assert np.array_equal(ids, bids) and np.allclose(dist, bdist)
    assert np.all(np.diff(dist) >= 0)
    assert rm5.nearest(q, 10**6)[0].size == rm5.n_vertices


def test_connect_returns_only_valid_motions(rm2: Roadmap, si2: ob.SpaceInformation) -> None:
    """connect returns vertices with valid straight motions, nearest first, with si.distance."""
    space = si2.getStateSpace()
    rng = np.random.default_rng(4)
    found = 0
    for q in rng.uniform(0, 1, (30, 2)):
        out = connect(rm2, si2, q, 10)
        sq = array_to_state(space, q)
        if not si2.isValid(sq):
            assert out == []
            continue
        costs = [c for _, c in out]
        assert costs == sorted(costs) and len(out) <= 10
        for vid, cost in out:
            sv = array_to_state(space, rm2.vertices[vid])
            assert si2.checkMotion(sq, sv)
            assert math.isclose(cost, si2.distance(sq, sv))
        found += len(out)
    assert found > 0
    with pytest.raises(ConfigurationError):
        connect(rm2, si2, [0.5], 3)


def test_connect_skips_blocked_vertices() -> None:
    """A configuration next to a wall is not connected to vertices across it."""
    si = walled_si()
    rm, _ = build_roadmap(si, RoadmapOptions(max_samples=300, seed=2))
    out = connect(rm, si, [0.44, 0.5], 20)
    assert out and all(rm.vertices[v, 0] < 0.45 for v, _ in out)


# --- A* ------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["rm2", "rm5"])
def test_astar_matches_dijkstra(name: str, request: pytest.FixtureRequest) -> None:
    """A* finds Dijkstra's optimal cost and expands no more vertices than Dijkstra settles."""
    rm: Roadmap = request.getfixturevalue(name)
    m = rm.csr_matrix()
    rng = np.random.default_rng(9)
    checked = 0
    for _ in range(40):
        s, t = rng.integers(rm.n_vertices, size=2).tolist()
        if rm.component[s] != rm.component[t]:
            continue
        dist = dijkstra(m, indices=s)
        res = astar_vertices(rm, s, t)
        assert res.found and math.isclose(res.cost, dist[t], rel_tol=1e-9, abs_tol=1e-12)
        path = res.path
        assert path is not None and path[0] == s and path[-1] == t
        cost = sum(float(m[a, b]) for a, b in zip(path[:-1], path[1:], strict=True))
        assert math.isclose(cost, res.cost, rel_tol=1e-9, abs_tol=1e-12)
        settled = int(np.count_nonzero(dist <= dist[t] * (1 + 1e-12)))
        zero = astar_vertices(rm, s, t, heuristic="zero")
        assert math.isclose(zero.cost, res.cost, rel_tol=1e-9, abs_tol=1e-12)
        assert res.expansions <= zero.expansions <= settled
        checked += 1
    assert checked >= 20


def test_astar_virtual_start_goal_and_goal_q(rm5: Roadmap, si5: ob.SpaceInformation) -> None:
    """Multi-vertex start/goal A* equals the best Dijkstra combination, with either heuristic."""
    rng = np.random.default_rng(3)
    m = rm5.csr_matrix()
    done = 0
    for _ in range(20):
        qs, qg = rng.uniform(0, 1, (2, 5))
        starts, goals = connect(rm5, si5, qs, 8), connect(rm5, si5, qg, 8, reverse=True)
        if not starts or not goals:
            continue
        dist = dijkstra(m, indices=[s for s, _ in starts])
        best = min(cs + dist[i, g] + cg for i, (_, cs) in enumerate(starts) for g, cg in goals)
        res = astar(rm5, starts, goals)
        res_q = astar(rm5, starts, goals, goal_q=qg)
        if math.isinf(best):
            assert not res.found and not res_q.found
            continue
        assert math.isclose(res.cost, best, rel_tol=1e-9) and math.isclose(res_q.cost, best, rel_tol=1e-9)
        assert res.path is not None and res.path[0] in dict(starts) and res.path[-1] in dict(goals)
        done += 1
    assert done >= 5


def test_astar_disconnected_returns_none() -> None:
    """Vertices in different components give path None, cost inf, without searching."""
    rm, _ = build_roadmap(walled_si(), RoadmapOptions(max_samples=300, seed=5))
    left = int(np.flatnonzero(rm.vertices[:, 0] < 0.4)[0])
    right = int(np.flatnonzero(rm.vertices[:, 0] > 0.6)[0])
    res = astar_vertices(rm, left, right)
    assert res.path is None and math.isinf(res.cost) and res.expansions == 0
    assert not astar(rm, [], [(right, 0.0)]).found


def test_astar_edge_cost_and_admissibility_check(rm2: Roadmap) -> None:
    """A composite edge cost changes the optimum like Dijkstra does; too-low costs are refused."""
    rows = np.repeat(np.arange(rm2.n_vertices), np.diff(rm2.indptr))
    lo, hi = np.minimum(rows, rm2.indices), np.maximum(rows, rm2.indices)
    extra = 0.05 * ((lo * 7919 + hi * 104729) % 13)  # same on both directions of an edge
    cost = rm2.weights * 2.0 + extra
    mc = rm2.csr_matrix(cost)
    s, t = 0, rm2.n_vertices - 1
    assert rm2.component[s] == rm2.component[t]  # the seeded roadmap joins its first and last vertex
    res = astar_vertices(rm2, s, t, edge_cost=cost, heuristic_scale=2.0)
    assert math.isclose(res.cost, dijkstra(mc, indices=s)[t], rel_tol=1e-9)
    with pytest.raises(InputError):
        astar_vertices(rm2, s, t, edge_cost=cost, heuristic_scale=3.0)
    with pytest.raises(InputError):
        astar_vertices(rm2, s, t, edge_cost=cost[:-1])


def test_astar_ptc_stops() -> None:
    """A* checks the termination condition every 1000 expansions and reports stopped."""
    si = make_si(2)  # type: ignore[operator]
    rm, _ = build_roadmap(si, RoadmapOptions(max_samples=3000, seed=4))
    s = int(np.argmin(rm.vertices.sum(axis=1)))
    t = int(np.argmax(rm.vertices.sum(axis=1)))
    assert rm.component[s] == rm.component[t]
    res = astar_vertices(rm, s, t, heuristic="zero", ptc=lambda: True)
    assert res.stopped and not res.found and res.expansions == 1000
    assert astar_vertices(rm, s, t, ptc=lambda: False).found


def test_astar_rejects_bad_ids(rm2: Roadmap) -> None:
    """Out-of-range vertex ids and negative costs raise InputError."""
    with pytest.raises(InputError):
        astar(rm2, [(rm2.n_vertices, 0.0)], [(0, 0.0)])
    with pytest.raises(InputError):
        astar(rm2, [(0, -1.0)], [(1, 0.0)])


# --- persistence ---------------------------------------------------------------------------
def test_arrays_round_trip(rm5: Roadmap, tmp_path: Path) -> None:
    """to_arrays -> np.savez -> from_arrays rebuilds an identical roadmap."""
    np.savez(tmp_path / "rm.npz", **rm5.to_arrays())  # type: ignore[arg-type]
    with np.load(tmp_path / "rm.npz") as data:
        back = Roadmap.from_arrays(dict(data))
    assert _same(rm5, back) and back.metric == rm5.metric and back.seed == rm5.seed
    broken = rm5.to_arrays()
    broken["weights"] = broken["weights"].copy()
    broken["weights"][0] += 1.0
    with pytest.raises(InputError):
        Roadmap.from_arrays(broken)
    with pytest.raises(InputError):
        Roadmap.from_arrays({k: v for k, v in rm5.to_arrays().items() if k != "indptr"})


def test_planner_data_storage_export_loads_back(rm2: Roadmap, si2: ob.SpaceInformation,
                                                tmp_path: Path) -> None:
    """The exported PlannerDataStorage file loads back with the same vertices and edges."""
    path = tmp_path / "roadmap.graph"
    rm2.export_planner_data_storage(si2, path)
    pd = ob.PlannerData(si2)
    assert ob.PlannerDataStorage().load(str(path), pd)
    assert pd.numVertices() == rm2.n_vertices
    assert pd.numEdges() == rm2.indices.size
    space = si2.getStateSpace()
    for i in (0, rm2.n_vertices // 2, rm2.n_vertices - 1):
        assert np.array_equal(state_to_array(space, pd.getVertex(i).getState()), rm2.vertices[i])
        assert sorted(pd.getEdges(i)) == rm2.neighbors(i)[0].tolist()
        assert pd.getVertex(i).getTag() == rm2.component[i]
