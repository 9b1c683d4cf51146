"""The lazy roadmap mode (LazyPRM): milestones checked at build, edges when a search uses them."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ahmp_ompl.collision import CollisionChecker, CollisionOptions
from ahmp_ompl.errors import OptionsError
from ahmp_ompl.planner import AHMP, AHMPOptions
from ahmp_ompl.roadmap import Roadmap, RoadmapOptions, astar
from ahmp_ompl.roadmap.batch import build_roadmap_batched
from ahmp_ompl.roadmap.blocks import EarlierNeighbours, candidate_motions
from ahmp_ompl.roadmap.lazy import edge_index, lazy_astar
from ahmp_ompl.roadmap.lazy_builder import build_lazy_roadmap
from ahmp_ompl.roadmap.validity import INVALID, VALID, RoadmapValidity
from ahmp_ompl.scene import Obstacle, Pose, Scene
from ahmp_ompl.space import PlanningContext

ROOT = Path(__file__).resolve().parents[1]
#: Milestones of the small test roadmaps (seconds to build).
SAMPLES = 800
#: Step (rad) of the python-fcl re-check of returned paths: finer than the planner's motion step.
FCL_STEP = 0.005


def _edges(rm: Any) -> set[tuple[int, int]]:
    src = np.repeat(np.arange(rm.n_vertices), np.diff(rm.indptr))
    return {(int(a), int(b)) for a, b in zip(src, rm.indices, strict=True) if a < b}


def _goals(tank_goals: dict[str, Any]) -> list[np.ndarray]:
    return [np.asarray(g) for g in tank_goals["goals"]] * 2


def _lengths(ctx: PlanningContext, mode: str, tank_goals: dict[str, Any], *, hms: bool) -> tuple[list[Any], AHMP]:
    opts = AHMPOptions(max_samples=SAMPLES, seed=0, roadmap_mode=mode, use_hms=hms, cache_paths=hms)
    pl = AHMP(ctx.si, opts, context=ctx)
    return pl.plan_sequence(np.asarray(tank_goals["home"]), _goals(tank_goals)), pl


def test_lazy_roadmap_holds_the_eager_milestones_and_candidate_edges(uvms_context) -> None:  # type: ignore[no-untyped-def]
    """Same seed: the lazy roadmap has the eager roadmap's milestones and a superset of its edges
    (every PRM candidate motion, unchecked), and some candidates are invalid (the build skipped them)."""
    opts = RoadmapOptions(max_samples=SAMPLES, seed=0)
    eager = build_roadmap_batched(uvms_context, opts)
    assert eager is not None and eager.roadmap is not None
    lazy = build_lazy_roadmap(uvms_context, opts)
    np.testing.assert_array_equal(lazy.vertices, eager.roadmap.vertices)
    e, candidates = _edges(eager.roadmap), _edges(lazy)
    assert e < candidates


@pytest.mark.slow
def test_lazy_and_eager_give_the_same_valid_answers(uvms_context, tank_goals) -> None:  # type: ignore[no-untyped-def]
    """On the same queries the lazy planner returns valid paths as short as the eager planner's
    (the roadmap optimum: a shortest path whose edges all check valid is one of the eager roadmap),
    with the HMS off and on; its roadmap is never trusted."""
    for hms in (False, True):
        eager, _ = _lengths(uvms_context, "eager", tank_goals, hms=hms)
        lazy, pl = _lengths(uvms_context, "lazy", tank_goals, hms=hms)
        assert pl._validity is not None and not pl._validity.trusted
        assert all(leg.solved for leg in eager) and all(leg.solved for leg in lazy)
        assert all(uvms_context.path_is_valid(leg.path) for leg in lazy)
        if not hms:
            np.testing.assert_allclose([leg.length for leg in lazy], [leg.length for leg in eager], rtol=1e-9)


def test_lazy_paths_are_valid_for_python_fcl_after_an_obstacle_is_added(uvms_robot, tank_goals) -> None:  # type: ignore[no-untyped-def]
    """After an obstacle lands on a lazy answer, the lazy planner's new answers pass python-fcl's
    dense check on the exact geometry (the verdicts of the old world are not reused)."""
    home = np.asarray(tank_goals["home"])
    scene = Scene.from_yaml(ROOT / "urdf" / "scenes" / "tank.yaml")
    ctx = PlanningContext(uvms_robot, scene, reference=home)
    pl = AHMP(ctx.si, AHMPOptions(max_samples=SAMPLES, seed=0, roadmap_mode="lazy"), context=ctx)
    goal = np.asarray(tank_goals["pairs"][1][1])  # the straight motion from home hits the block
    first = pl.query(home, goal)
    assert first.solved and first.path is not None and len(first.path) >= 3
    mid = first.path[len(first.path) // 2]
    scene.add(Obstacle("intruder", "sphere", Pose(tuple(uvms_robot.link_position(mid, "m1_link"))), radius=0.04))
    fcl = CollisionChecker(uvms_robot, scene, CollisionOptions(backend="fcl").exact(), reference=home)
    assert fcl.in_collision(mid)
    for g in [goal, *(np.asarray(q) for q in tank_goals["goals"][:4])]:
        res = pl.query(home, g)
        if res.solved:
            assert res.path is not None and fcl.first_invalid_segment(res.path, FCL_STEP) is None


_CHILD = textwrap.dedent(
    """
    import json, sys
    import numpy as np, yaml
    from ahmp_ompl.robot import RobotModel
    from ahmp_ompl.scene import Scene
    from ahmp_ompl.space import PlanningContext
    from ahmp_ompl.planner import AHMP, AHMPOptions
    root, store, mode = sys.argv[1], sys.argv[2], sys.argv[3]
    doc = yaml.safe_load(open(root + "/urdf/scenes/tank_goals.yaml"))
    robot = RobotModel.from_urdf(root + "/urdf/uvms.urdf")
    ctx = PlanningContext(robot, Scene.from_yaml(root + "/urdf/scenes/tank.yaml"), reference=np.array(doc["home"]))
    pl = AHMP(ctx.si, AHMPOptions(max_samples=800, seed=0, store=store, roadmap_mode=mode), context=ctx)
    loaded = pl.roadmap is not None
    trusted = None if pl._validity is None else bool(pl._validity.trusted)
    legs = pl.plan_sequence(np.array(doc["home"]), [np.array(g) for g in doc["goals"][:4]], time_limit=60.0)
    print(json.dumps({"loaded": loaded, "trusted": trusted, "lazy": pl._lazy, "sources": [l.source for l in legs],
                      "valid": [l.solved and bool(ctx.path_is_valid(l.path)) for l in legs]}))
    """
)


def _run_child(store: Path, mode: str) -> dict[str, Any]:
    proc = subprocess.run([sys.executable, "-c", _CHILD, str(ROOT), str(store), mode],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads([ln for ln in proc.stdout.splitlines() if ln.startswith("{")][-1])  # type: ignore[no-any-return]


@pytest.mark.slow
def test_lazy_store_round_trip_in_a_new_process(tmp_path: Path) -> None:
    """A lazy roadmap saved in a store is searched lazily by a new process, even one asking for
    an eager roadmap (its edges are never taken as checked), and answers validly from memory."""
    store = tmp_path / "lazy.ahmp"
    first = _run_child(store, "lazy")
    assert not first["loaded"] and first["lazy"] and all(first["valid"])
    second = _run_child(store, "eager")
    assert second["loaded"] and second["lazy"] and second["trusted"] is False
    assert all(second["valid"]) and second["sources"] == ["reuse"] * 4


def test_unknown_roadmap_mode_is_refused() -> None:
    """A roadmap mode other than eager / lazy is refused with the valid modes named."""
    with pytest.raises(OptionsError, match="eager, lazy"):
        AHMPOptions(roadmap_mode="sparse")


def test_earlier_neighbours_give_the_per_block_candidate_edges() -> None:
    """The O(n log n) neighbour queries of the lazy build give exactly the candidate motions of
    the per-block k-d trees (each milestone's k nearest earlier ones) over many blocks."""
    rng = np.random.default_rng(3)
    for n, k, block in [(5234, 10, 1000), (3000, 5, 64), (700, 10, 1000), (9, 4, 2)]:
        verts = rng.uniform(-1.0, 1.0, (n, 5))
        neighbours = EarlierNeighbours(verts, k, block)
        new: list[tuple[int, int]] = []
        old: set[tuple[int, int]] = set()
        for lo, hi in neighbours.runs():
            for a, b, _rows in neighbours.run(lo, hi):
                new += zip(a.tolist(), b.tolist(), strict=True)
        for lo in range(0, n, block):
            a, b = candidate_motions(verts, lo, min(lo + block, n), k)
            old |= set(zip(a.tolist(), b.tolist(), strict=True))
        assert set(new) == old and len(new) == len(old) == sum(min(i, k) for i in range(n))


def _grid_roadmap(side: int) -> Roadmap:
    xy = np.array([(x, y) for x in range(side) for y in range(side)], dtype=float)
    a, b = [], []
    for v, (x, y) in enumerate(xy):
        if x + 1 < side:
            a.append(v), b.append(v + side)
        if y + 1 < side:
            a.append(v), b.append(v + 1)
    src, dst = np.array(a + b), np.array(b + a)
    order = np.lexsort((dst, src))
    src, dst = src[order], dst[order]
    indptr = np.concatenate([[0], np.cumsum(np.bincount(src, minlength=len(xy)))])
    return Roadmap(xy, indptr, dst, np.linalg.norm(xy[src] - xy[dst], axis=1))


def test_lazy_astar_masks_failed_edges_in_place_and_returns_only_valid_edges(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """Lazy A* validates its masked cost array once per world (failed edges go to inf in place,
    not a new pass over every edge per round) and returns the shortest path of checked-valid edges."""
    rm = _grid_roadmap(8)
    validity = RoadmapValidity(rm.n_vertices, rm.indices.size, 1, trusted=False)
    validity.vertex[:] = VALID
    made = []
    real = Roadmap._masked_edge_cost

    def counting(self, edge_cost, removed):  # type: ignore[no-untyped-def]
        made.append(1)
        return real(self, edge_cost, removed)

    monkeypatch.setattr(Roadmap, "_masked_edge_cost", counting)
    checked = []

    def motion_valid(a: np.ndarray, b: np.ndarray) -> bool:
        checked.append((tuple(a), tuple(b)))
        crosses = {a[1], b[1]} == {3.0, 4.0}
        return not (crosses and 1.0 <= a[0] <= 6.0)  # a wall between y 3 and 4, gaps at x 0 and 7

    start, goal = 3 * 8 + 0, 4 * 8 + 7  # (3, 0) below the wall, (4, 7) above it
    res = lazy_astar(rm, validity, [(start, 0.0)], [(goal, 0.0)], edge_cost=None, heuristic_scale=1.0,
                     stop=lambda: False, state_valid=lambda q: True, motion_valid=motion_valid, max_rounds=None)
    assert res.found and res.path is not None and len(made) == 1 and len(checked) > 1
    for a, b in zip(res.path[:-1], res.path[1:], strict=True):
        assert validity.edge[edge_index(rm, a, b)] == VALID
    cost = validity.masked_cost(rm, None)
    assert len(made) == 1 and np.array_equal(np.isinf(cost), validity.edge == INVALID)
    reference = astar(rm, [(start, 0.0)], [(goal, 0.0)], edge_cost=np.where(validity.edge == INVALID, np.inf, rm.weights))
    assert res.cost == pytest.approx(reference.cost)


def test_a_stopped_lazy_build_keeps_the_completed_runs(uvms_context) -> None:  # type: ignore[no-untyped-def]
    """A lazy build stopped by its termination condition in the middle of a run of neighbour
    queries holds the milestones of the runs completed (a prefix of the stream) and exactly
    their candidate edges; it is marked incomplete."""
    from ahmp_ompl.roadmap.blocks import milestone_runs

    opts = RoadmapOptions(max_samples=6300, seed=0)
    full = build_lazy_roadmap(uvms_context, opts)
    ends = [hi for _lo, hi in milestone_runs(6300, 1000)]
    assert ends == [1000, 2000, 3000, 4000, 5000, 6250, 6300]  # [5000, 6250): two chunks of queries
    polls = []

    def ptc() -> bool:
        polls.append(1)
        return len(polls) >= 6  # polled after each of the 5 first runs, then inside [5000, 6250)

    seen: list[int] = []
    part = build_lazy_roadmap(uvms_context, opts, ptc=ptc, progress=lambda done, _n: seen.append(done))
    assert not part.complete and part.n_vertices == 5000 and seen[-1] == 6000
    np.testing.assert_array_equal(part.vertices, full.vertices[: part.n_vertices])
    n = part.n_vertices
    assert _edges(part) == {(a, b) for a, b in _edges(full) if b < n}
    assert seen == sorted(seen)
