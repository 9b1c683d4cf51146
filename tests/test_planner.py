"""The AHMP planner: OMPL contract, drop-in use, reuse, safety under scene changes."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from ompl import base as ob
from ompl import geometric as og
from ompl import tools as ot

from ahmp_ompl.ahmp import BenchmarkGraphRecorder
from ahmp_ompl.errors import OptionsError
from ahmp_ompl.planner import AHMP, AHMPOptions
from ahmp_ompl.roadmap import Roadmap, RoadmapBuilder
from ahmp_ompl.scene import Obstacle, Pose
from ompl_toys import set_query, unit_box

WALL_X = (0.45, 0.55)
WALL_TOP = 0.7


def wall_valid(state: ob.State) -> bool:
    """A wall at x in (0.45, 0.55) from y = 0 to 0.7: the only passage is above it."""
    return not (WALL_X[0] < state[0] < WALL_X[1] and state[1] < WALL_TOP)


def make_setup(dim: int = 2) -> og.SimpleSetup:
    ss = og.SimpleSetup(unit_box(dim))
    ss.setStateValidityChecker(wall_valid)
    ss.getSpaceInformation().setStateValidityCheckingResolution(0.005)
    return ss


def solution_array(ss: og.SimpleSetup) -> np.ndarray:
    path = ss.getSolutionPath()
    dim = ss.getSpaceInformation().getStateDimension()
    return np.array([[path.getState(i)[j] for j in range(dim)] for i in range(path.getStateCount())])


def crosses_wall(path: np.ndarray, step: float = 1e-3) -> bool:
    for a, b in zip(path[:-1], path[1:], strict=True):
        n = max(1, math.ceil(np.linalg.norm(b - a) / step))
        for t in np.linspace(0.0, 1.0, n + 1):
            q = a + t * (b - a)
            if WALL_X[0] < q[0] < WALL_X[1] and q[1] < WALL_TOP:
                return True
    return False


@pytest.fixture
def setup_and_planner() -> tuple[og.SimpleSetup, AHMP]:
    ss = make_setup()
    planner = AHMP(ss.getSpaceInformation(), AHMPOptions(max_samples=300, seed=1))
    ss.setPlanner(planner)
    return ss, planner


def test_contract_solve_clear_twice_zero_time_triple_clear(setup_and_planner: tuple[og.SimpleSetup, AHMP]) -> None:
    """OMPL's PlannerTest::testSolveAndClear: solve, clear, solve twice, zero budget, clear x3."""
    ss, planner = setup_and_planner
    set_query(ss, (0.1, 0.1), (0.9, 0.1))
    assert ss.solve(10.0) == ob.PlannerStatus.EXACT_SOLUTION
    assert not crosses_wall(solution_array(ss))
    planner.clear()
    assert planner.roadmap is None
    ss.getProblemDefinition().clearSolutionPaths()
    assert ss.solve(10.0) == ob.PlannerStatus.EXACT_SOLUTION
    assert ss.solve(10.0) == ob.PlannerStatus.EXACT_SOLUTION  # continues: roadmap kept
    planner.clear()
    ss.getProblemDefinition().clearSolutionPaths()
    status = ss.solve(0.0)  # zero budget, nothing in memory, the straight motion is blocked
    assert status == ob.PlannerStatus.TIMEOUT
    planner.clear()
    planner.clear()
    planner.clear()
    ss.getProblemDefinition().clearSolutionPaths()
    assert ss.solve(10.0) == ob.PlannerStatus.EXACT_SOLUTION
    assert not crosses_wall(solution_array(ss))


def test_zero_budget_before_any_roadmap_is_timeout() -> None:
    """With no roadmap and a termination condition already true, solve reports TIMEOUT."""
    ss = make_setup()
    planner = AHMP(ss.getSpaceInformation(), AHMPOptions(max_samples=300))
    ss.setPlanner(planner)
    set_query(ss, (0.1, 0.1), (0.9, 0.1))
    ss.setup()
    ptc = ob.PlannerTerminationCondition(lambda: True)
    assert planner.solve(ptc) == ob.PlannerStatus.TIMEOUT


def test_multi_query_keeps_roadmap_and_reuses(setup_and_planner: tuple[og.SimpleSetup, AHMP]) -> None:
    """The OMPL multi-query sequence keeps the roadmap; a repeated query is answered by reuse."""
    ss, planner = setup_and_planner
    set_query(ss, (0.1, 0.1), (0.9, 0.2))
    assert ss.solve(10.0) == ob.PlannerStatus.EXACT_SOLUTION
    roadmap = planner.roadmap
    assert planner.last_result is not None and planner.last_result.source == "search"
    first = solution_array(ss)
    for start, goal in [((0.9, 0.2), (0.1, 0.1)), ((0.1, 0.1), (0.9, 0.2))]:
        ss.getProblemDefinition().clearSolutionPaths()
        planner.clearQuery()
        set_query(ss, start, goal)
        assert ss.solve(10.0) == ob.PlannerStatus.EXACT_SOLUTION
        assert planner.roadmap is roadmap
        assert planner.last_result is not None
        assert planner.last_result.source == "reuse"
        assert planner.last_result.expansions == 0
        assert not crosses_wall(solution_array(ss))
    np.testing.assert_allclose(solution_array(ss), first)


def test_invalid_start_and_goal_statuses(setup_and_planner: tuple[og.SimpleSetup, AHMP]) -> None:
    """A start or goal inside the wall gives INVALID_START / INVALID_GOAL."""
    ss, _ = setup_and_planner
    set_query(ss, (0.5, 0.1), (0.9, 0.1))
    assert ss.solve(5.0) == ob.PlannerStatus.INVALID_START
    ss.getProblemDefinition().clearSolutionPaths()
    set_query(ss, (0.1, 0.1), (0.5, 0.3))
    assert ss.solve(5.0) == ob.PlannerStatus.INVALID_GOAL


def test_same_seed_same_path() -> None:
    """Two planners with the same seed return the same path."""
    paths = []
    for _ in range(2):
        ss = make_setup()
        ss.setPlanner(AHMP(ss.getSpaceInformation(), AHMPOptions(max_samples=300, seed=7)))
        set_query(ss, (0.1, 0.1), (0.9, 0.1))
        assert ss.solve(10.0) == ob.PlannerStatus.EXACT_SOLUTION
        paths.append(solution_array(ss))
    np.testing.assert_array_equal(paths[0], paths[1])


def test_highway_used_for_goal_near_cached_path() -> None:
    """A new goal close to a cached path's end is reached via the highway, with fewer expansions
    than the full search of the HMS-off ablation on the same roadmap."""
    ss = make_setup()
    si = ss.getSpaceInformation()
    planner = AHMP(si, AHMPOptions(max_samples=600, seed=3, tau=0.2))
    planner.ensure_roadmap()  # a valid straight motion is answered without a roadmap
    planner.query((0.05, 0.05), (0.95, 0.05))
    ablation = AHMP(si, AHMPOptions(use_hms=False))
    assert planner.roadmap is not None
    ablation.use_roadmap(planner.roadmap)
    res = planner.query((0.07, 0.06), (0.93, 0.08))
    base = ablation.query((0.07, 0.06), (0.93, 0.08))
    assert res.source == "highway" and base.source == "search"
    assert res.expansions < base.expansions
    assert res.path is not None and not crosses_wall(res.path)
    assert res.length <= 1.25 * base.length


def test_benchmark_runs_next_to_prm(tmp_path: pytest.TempPathFactory) -> None:
    """AHMP runs inside ompl.tools.Benchmark next to OMPL's PRM and is logged as solved."""
    ss = make_setup()
    set_query(ss, (0.1, 0.1), (0.9, 0.1))
    si = ss.getSpaceInformation()
    bench = ot.Benchmark(ss, "wall")
    bench.addPlanner(AHMP(si, AHMPOptions(max_samples=200)))
    bench.addPlanner(og.PRM(si))
    req = ot.Request()
    req.maxTime = 5.0
    req.runCount = 2
    req.displayProgress = False
    req.saveConsoleOutput = False
    bench.benchmark(req)
    log = tmp_path / "wall.log"  # type: ignore[operator]
    bench.saveResultsToFile(str(log))
    text = log.read_text()
    assert "AHMP" in text and "PRM" in text
    block = text.split("\ngeometric_AHMP\n", 1)[1].split("\n.\n", 1)[0]  # AHMP's planner block
    lines = block.splitlines()
    n_props = next(int(ln.split()[0]) for ln in lines if ln.endswith("properties for each run"))
    at = next(i for i, ln in enumerate(lines) if ln.endswith("properties for each run"))
    props = [ln.rsplit(" ", 1)[0] for ln in lines[at + 1 : at + 1 + n_props]]
    runs = [ln.split("; ") for ln in lines[at + 2 + n_props :] if ln.strip()]
    assert len(runs) == 2
    enum = next(ln for ln in text.splitlines() if ln.startswith("status|")).split("|")[1:]
    for run in runs:  # every run logged as an exact solution
        assert run[props.index("solved")] == "1"
        assert enum[int(run[props.index("status")])] == "Exact solution"


def _run_benchmark(ss: og.SimpleSetup, planners: list[ob.Planner], log: str, runs: int = 3) -> BenchmarkGraphRecorder:
    bench = ot.Benchmark(ss, "graph")
    for p in planners:
        bench.addPlanner(p)
    recorder = BenchmarkGraphRecorder()
    bench.setPostRunEvent(recorder)
    req = ot.Request()
    req.maxTime = 5.0
    req.runCount = runs
    req.displayProgress = False
    req.saveConsoleOutput = False
    bench.benchmark(req)
    bench.saveResultsToFile(log)
    recorder.patch_log(log)
    return recorder


def _logged_graph(log: str, block_name: str) -> list[tuple[int, int]]:
    with open(log, encoding="utf-8") as fh:
        text = fh.read()
    block = text.split(f"\n{block_name}\n", 1)[1].split("\n.\n", 1)[0]
    lines = block.splitlines()
    at = next(i for i, ln in enumerate(lines) if ln.endswith("properties for each run"))
    n_props = int(lines[at].split()[0])
    props = lines[at + 1 : at + 1 + n_props]
    n_runs = int(lines[at + 1 + n_props].split()[0])
    rows = [ln.split("; ") for ln in lines[at + 2 + n_props : at + 2 + n_props + n_runs]]
    s, m = props.index("graph states INTEGER"), props.index("graph motions INTEGER")
    return [(int(r[s]), int(r[m])) for r in rows]


def test_benchmark_with_store_reloads_the_roadmap_and_logs_its_size(
    tmp_path: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch
) -> None:
    """In ompl.tools.Benchmark (which clears the planner before every run) an AHMP with a store
    reloads its stored roadmap instead of regrowing it, and the patched log gives its size as
    graph states / motions (PRM's own values untouched)."""
    ss = make_setup()
    set_query(ss, (0.1, 0.1), (0.9, 0.1))
    si = ss.getSpaceInformation()
    store = str(tmp_path / "bench.ahmp")  # type: ignore[operator]
    builder = AHMP(si, AHMPOptions(max_samples=300, store=store))
    rm = builder.ensure_roadmap()
    builder.close()
    monkeypatch.setattr(RoadmapBuilder, "grow", lambda *a, **k: pytest.fail("the roadmap was regrown"))
    planner = AHMP(si, AHMPOptions(max_samples=300, store=store))
    log = str(tmp_path / "graph.log")  # type: ignore[operator]
    recorder = _run_benchmark(ss, [planner], log)
    assert recorder.sizes["AHMP"] == [(rm.n_vertices, rm.indices.size)] * 3
    assert _logged_graph(log, "geometric_AHMP") == [(rm.n_vertices, int(rm.indices.size))] * 3
    planner.close()


def test_benchmark_keeps_a_prebuilt_roadmap_across_clear(tmp_path: pytest.TempPathFactory) -> None:
    """AHMPOptions.roadmap survives Benchmark's clear() between runs: the same roadmap object
    answers every run, next to OMPL's PRM, whose graph columns stay OMPL's."""
    ss = make_setup()
    set_query(ss, (0.1, 0.1), (0.9, 0.1))
    si = ss.getSpaceInformation()
    rm = AHMP(si, AHMPOptions(max_samples=300)).ensure_roadmap()
    planner = AHMP(si, AHMPOptions(roadmap=rm))
    log = str(tmp_path / "graph.log")  # type: ignore[operator]
    recorder = _run_benchmark(ss, [planner, og.PRM(si)], log, runs=2)
    assert planner.roadmap is rm
    assert _logged_graph(log, "geometric_AHMP") == [(rm.n_vertices, int(rm.indices.size))] * 2
    assert set(recorder.sizes) == {"AHMP"}
    assert all(states > 0 for states, _ in _logged_graph(log, "geometric_PRM"))


def test_prebuilt_roadmap_option_is_validated() -> None:
    """AHMPOptions.roadmap must be a Roadmap and cannot be combined with a store."""
    with pytest.raises(OptionsError, match="Roadmap"):
        AHMPOptions(roadmap="roadmap.npz")  # type: ignore[arg-type]
    rm = Roadmap(np.zeros((1, 2)), np.array([0, 0]), np.zeros(0, dtype=np.int64), np.zeros(0))
    with pytest.raises(OptionsError, match="not both"):
        AHMPOptions(roadmap=rm, store="x.ahmp")


def test_optimization_objective_is_honoured() -> None:
    """A non-length objective on the problem definition sets the search cost."""
    ss = make_setup()
    si = ss.getSpaceInformation()
    objective = ob.MultiOptimizationObjective(si)
    objective.addObjective(ob.PathLengthOptimizationObjective(si), 3.0)
    ss.setOptimizationObjective(objective)
    planner = AHMP(si, AHMPOptions(max_samples=300))
    ss.setPlanner(planner)
    set_query(ss, (0.1, 0.1), (0.9, 0.1))
    assert ss.solve(10.0) == ob.PlannerStatus.EXACT_SOLUTION
    res = planner.last_result
    assert res is not None and res.path is not None
    assert res.cost == pytest.approx(3.0 * res.length, rel=1e-9)


def test_export_planner_data_marks_highways(setup_and_planner: tuple[og.SimpleSetup, AHMP]) -> None:
    """export_planner_data gives every roadmap vertex, tag 1 on highway nodes, and start/goal."""
    ss, planner = setup_and_planner
    set_query(ss, (0.1, 0.1), (0.9, 0.1))
    assert ss.solve(10.0) == ob.PlannerStatus.EXACT_SOLUTION
    data = ob.PlannerData(ss.getSpaceInformation())
    planner.export_planner_data(data)
    assert planner.roadmap is not None
    n = planner.roadmap.n_vertices
    assert data.numVertices() == n + 2
    assert data.numStartVertices() == 1 and data.numGoalVertices() == 1
    tags = [data.getVertex(i).getTag() for i in range(n)]
    assert sum(tags) == len(planner.hms.highway_nodes) > 0


@pytest.mark.parametrize(
    ("kwargs", "named"),
    [({"max_samples": 0}, "AHMPOptions.max_samples must be an int >= 1"),
     ({"tau": 0.0}, "AHMPOptions.tau must be > 0"),
     ({"success_floor": 1.5}, "AHMPOptions.success_floor must lie in [0, 1]"),
     ({"lam": -1.0}, "AHMPOptions.lam must be a finite number >= 0"),
     ({"seed": -3}, "AHMPOptions.seed must be None or an int >= 0"),
     ({"w_distance": 0.0}, "at least one cost weight must be > 0"),
     ({"energy_weights": (1.0, -1.0)}, "AHMPOptions.energy_weights must be positive numbers"),
     ({"max_samples": 100, "max_milestones": 50}, "AHMPOptions.max_milestones must be None or an int >= max_samples")],
)
def test_options_are_validated(kwargs: dict[str, object], named: str) -> None:
    """Invalid AHMPOptions raise OptionsError naming the field and the allowed range."""
    with pytest.raises(OptionsError) as err:
        AHMPOptions(**kwargs)  # type: ignore[arg-type]
    assert named in str(err.value)


# --------------------------------------------------------------------------- UVMS, scene changes
def test_uvms_scene_change_never_returns_a_colliding_path(uvms_robot, fresh_tank_scene, uvms_home, tank_goals) -> None:  # type: ignore[no-untyped-def]
    """Cache highways, put an obstacle across them: no returned path crosses it, the cache drops
    what became invalid, and every path re-checks collision-free with the fcl backend."""
    from ahmp_ompl.collision import CollisionChecker, CollisionOptions
    from ahmp_ompl.resources import default_scene
    from ahmp_ompl.scene import Scene
    from ahmp_ompl.space import PlanningContext

    ctx = PlanningContext(uvms_robot, fresh_tank_scene, reference=uvms_home)
    planner = AHMP(ctx.si, AHMPOptions(max_samples=1500, seed=0), context=ctx)
    home = np.asarray(tank_goals["home"])
    goals = [np.asarray(g) for g in tank_goals["goals"][:5]]
    current = home
    for g in goals:
        res = planner.query(current, g)
        assert res.solved
        current = g
    n_before = len(planner.hms)
    assert n_before >= 3
    # a sphere on a cached path, part way along (the longest paths first), leaving home and the
    # goals free: a query must meet the blocked primitive again
    def placed(prim: Any, frac: float) -> tuple[np.ndarray, Obstacle]:
        wp = prim.waypoints
        cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(wp, axis=0), axis=1))])
        k = min(int(np.searchsorted(cum, frac * cum[-1], side="right")) - 1, len(wp) - 2)
        q = wp[k] + (wp[k + 1] - wp[k]) * ((frac * cum[-1] - cum[k]) / (cum[k + 1] - cum[k]))
        return q, Obstacle("intruder", "sphere", Pose(tuple(ctx.robot.link_position(q, "m1_link"))), radius=0.05)

    for prim, frac in ((p, f) for p in sorted(planner.hms, key=lambda p: -len(p.waypoints)) for f in (0.5, 0.4, 0.6)):
        mid, intruder = placed(prim, frac)
        probe = Scene.from_yaml(default_scene())
        probe.add(intruder)
        probe_checker = CollisionChecker(ctx.robot, probe, CollisionOptions(backend="fcl").exact(), reference=home)
        if probe_checker.in_collision(mid) and not any(probe_checker.in_collision(q) for q in (home, *goals)):
            break
    ctx.scene.add(intruder)
    fcl_checker = CollisionChecker(ctx.robot, ctx.scene, CollisionOptions(backend="fcl").exact(), reference=home)
    assert fcl_checker.in_collision(mid)
    current = home
    for g in goals:
        if fcl_checker.in_collision(g):
            continue
        res = planner.query(current, g)
        if res.path is not None:
            assert fcl_checker.first_invalid_segment(res.path, 0.01) is None
            assert ctx.path_is_valid(res.path)
        current = g if res.solved else current
    assert prim.pid not in planner.hms.primitives


def test_interrupted_roadmap_growth_resumes_to_the_same_roadmap() -> None:
    """Solves whose budget ends during roadmap growth continue it; the finished roadmap equals
    one grown in a single call with the same seed (the HMS is off: a cached answer would return
    at once without growing)."""
    ss = make_setup()
    planner = AHMP(ss.getSpaceInformation(), AHMPOptions(max_samples=400, seed=11, use_hms=False, cache_paths=False))
    ss.setPlanner(planner)
    set_query(ss, (0.1, 0.1), (0.9, 0.1))
    ss.setup()
    sizes = []
    for _ in range(50):
        calls = [0]

        def budget(c: list[int] = calls) -> bool:
            c[0] += 1
            return c[0] > 60

        planner.solve(ob.PlannerTerminationCondition(budget))
        assert planner.roadmap is not None
        sizes.append(planner.roadmap.n_vertices)
        if planner.roadmap.complete:
            break
    assert planner.roadmap is not None and planner.roadmap.complete
    assert len(sizes) > 2 and sizes == sorted(sizes)
    one_shot = AHMP(make_setup().getSpaceInformation(), AHMPOptions(max_samples=400, seed=11))
    full = one_shot.ensure_roadmap()
    for key, value in full.to_arrays().items():
        np.testing.assert_array_equal(planner.roadmap.to_arrays()[key], value)


def test_new_query_without_clear_query_uses_the_new_states(setup_and_planner: tuple[og.SimpleSetup, AHMP]) -> None:
    """Replacing start and goal without clearQuery plans the new query, not the old one."""
    ss, _ = setup_and_planner
    set_query(ss, (0.1, 0.1), (0.9, 0.1))
    assert ss.solve(10.0) == ob.PlannerStatus.EXACT_SOLUTION
    ss.getProblemDefinition().clearSolutionPaths()
    set_query(ss, (0.2, 0.9), (0.8, 0.9))
    assert ss.solve(10.0) == ob.PlannerStatus.EXACT_SOLUTION
    path = solution_array(ss)
    np.testing.assert_allclose(path[0], (0.2, 0.9))
    np.testing.assert_allclose(path[-1], (0.8, 0.9))


def test_history_is_bounded(monkeypatch: pytest.MonkeyPatch) -> None:
    """``AHMP.history`` keeps only the newest HISTORY_LIMIT queries (it does not grow without bound)."""
    from ahmp_ompl.ahmp import planner as planner_module

    monkeypatch.setattr(planner_module, "HISTORY_LIMIT", 2)
    ss = make_setup()
    planner = AHMP(ss.getSpaceInformation(), AHMPOptions(max_samples=200, seed=1))
    ss.setPlanner(planner)
    goals = [(0.9, 0.2), (0.1, 0.1), (0.9, 0.3), (0.2, 0.1)]
    start = (0.1, 0.2)
    for goal in goals:
        ss.getProblemDefinition().clearSolutionPaths()
        planner.clearQuery()
        set_query(ss, start, goal)
        assert ss.solve(10.0) == ob.PlannerStatus.EXACT_SOLUTION
        start = goal
    assert len(planner.history) == 2
    assert planner.history[-1] is planner.last_result


def test_prepare_after_a_scene_change_takes_the_one_off_work_off_the_next_answer(
    uvms_robot, fresh_tank_scene, uvms_home, uvms_srdf, tank_goals,  # type: ignore[no-untyped-def]
) -> None:
    """After a scene change, prepare() rebuilds the certificate, re-validates the cached motions
    (dropping one that now collides) and measures their clearance feature; the next answer is a
    reuse that checks no motion."""
    from ahmp_ompl.collision import CollisionOptions
    from ahmp_ompl.scene import Obstacle, Pose
    from ahmp_ompl.space import PlanningContext

    ctx = PlanningContext(uvms_robot, fresh_tank_scene, collision=CollisionOptions(srdf=uvms_srdf),
                          reference=uvms_home)
    pl = AHMP(ctx.si, AHMPOptions(max_samples=400, seed=3), context=ctx)
    home, goals = np.array(tank_goals["home"]), np.array(tank_goals["goals"])
    first = pl.query(home, goals[0])
    second = pl.query(goals[0], goals[1])
    assert first.solved and second.solved and len(pl.hms) == 2
    prim = pl.hms.primitives[second.primitive_id]
    mid = prim.waypoints[len(prim.waypoints) // 2]
    root = fresh_tank_scene.robot_pose.matrix()
    tip = root[:3, :3] @ ctx.robot.link_position(mid, ctx.robot.link_names[-1]) + root[:3, 3]
    fresh_tank_scene.add(Obstacle(name="probe", type="sphere", radius=0.03, pose=Pose(tuple(float(x) for x in tip))))
    assert not ctx.motions.ready
    pl.prepare()
    assert ctx.motions.ready
    assert second.primitive_id not in pl.hms.primitives  # it collides with the probe now
    kept = pl.hms.primitives[first.primitive_id]
    assert kept.world_version == pl.world.version
    assert np.isfinite(kept.min_clearance)  # its clearance feature measured in the new world
    calls = [0]
    real = ctx.motions.valid

    def counted(*args, **kwargs):  # type: ignore[no-untyped-def]
        calls[0] += 1
        return real(*args, **kwargs)

    ctx.motions.valid = counted  # type: ignore[method-assign]
    again = pl.query(home, goals[0])
    assert (again.source, again.primitive_id, calls[0]) == ("reuse", first.primitive_id, 0)
    assert ctx.path_is_valid(again.path)


def _chain_roadmap() -> Roadmap:
    """A hand-made roadmap around the wall: left column, over the top, right column, and a
    vertex W just left of the wall (joined to the left column only)."""
    verts = np.array([[0.2, 0.2], [0.2, 0.85], [0.5, 0.85], [0.8, 0.85], [0.8, 0.2], [0.42, 0.3]])
    edges = [(0, 1), (1, 2), (2, 3), (3, 4), (0, 5)]
    nbrs: list[list[int]] = [[] for _ in verts]
    for a, b in edges:
        nbrs[a].append(b)
        nbrs[b].append(a)
    indptr = np.cumsum([0, *(len(n) for n in nbrs)]).astype(np.int64)
    indices = np.array([v for n in nbrs for v in sorted(n)], dtype=np.int64)
    rows = np.repeat(np.arange(len(verts)), np.diff(indptr))
    weights = np.linalg.norm(verts[rows] - verts[indices], axis=1)
    return Roadmap(verts, indptr, indices, weights)


@pytest.mark.parametrize("fallback", [10, None])
def test_single_blocked_connection_falls_back_to_more_neighbours(fallback: int | None) -> None:
    """connect_k 1: a goal whose nearest vertex lies behind the wall is joined through the
    connect_fallback_k nearest instead (no fallback: not solved on a roadmap that cannot grow)."""
    ss = make_setup()
    ss.getSpaceInformation().setup()
    rm = _chain_roadmap()
    planner = AHMP(ss.getSpaceInformation(), AHMPOptions(roadmap=rm, connect_k=1, connect_fallback_k=fallback,
                                                         max_samples=rm.n_vertices, max_milestones=rm.n_vertices))
    goal = np.array([0.58, 0.3])  # nearest vertex: W (0.42, 0.3), across the wall
    res = planner.query([0.2, 0.15], goal, ptc=lambda: False)
    if fallback is None:
        assert not res.solved
        return
    assert res.solved and res.path is not None
    assert not crosses_wall(res.path)
    assert res.path[-2][0] > WALL_X[1]  # joined through a vertex of the right column


def test_connect_fallback_k_is_validated() -> None:
    """AHMPOptions.connect_fallback_k must be None or an int >= 1."""
    for bad in (0, 2.5, True):
        with pytest.raises(OptionsError, match="connect_fallback_k"):
            AHMPOptions(connect_fallback_k=bad)  # type: ignore[arg-type]


def test_reused_answers_cost_their_own_path_length(setup_and_planner: tuple[og.SimpleSetup, AHMP]) -> None:
    """An exact reuse reports its path's length, also when the query's ends move within the
    goal tolerance (the kept cost is per query ends, not per cached motion)."""
    ss, _ = setup_and_planner
    ss.getSpaceInformation().setup()
    planner = AHMP(ss.getSpaceInformation(), AHMPOptions(max_samples=300, seed=1, goal_tolerance=1e-3))
    s, g = np.array([0.1, 0.1]), np.array([0.9, 0.1])
    first = planner.query(s, g, ptc=lambda: False)
    assert first.solved and first.source is not None and first.source.value != "reuse"
    for start, goal in ((s, g), (g, s), (s + 4e-4, g), (s, g - 4e-4), (s, g)):
        res = planner.query(start, goal, ptc=lambda: False)
        assert res.source is not None and res.source.value == "reuse" and res.path is not None
        assert np.array_equal(res.path[0], start) and np.array_equal(res.path[-1], goal)
        assert res.cost == float(np.linalg.norm(np.diff(res.path, axis=0), axis=1).sum())


def test_query_without_si_setup_never_returns_a_motion_through_the_wall() -> None:
    """A planner queried on space information nobody set up sets it up first (as OMPL's
    Planner::setup does): the straight motion through the wall is refused, the path goes over it."""
    ss = make_setup()
    si = ss.getSpaceInformation()
    assert not si.isSetup()
    planner = AHMP(si, AHMPOptions(max_samples=200, seed=1))
    res = planner.query([0.2, 0.15], [0.8, 0.15])
    assert si.isSetup()
    assert res.solved and res.path is not None
    assert res.source != "direct"
    assert not crosses_wall(res.path)
