"""Trust defects of the planner core, each reproduced: stale worlds, a CRASH from the off-ramp
scan, a poisoned zero-budget query, dead ends past the roadmap, slow INVALID_GOAL, and answers
from memory that waited out their budget."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from ompl import base as ob
from ompl import geometric as og

from ahmp_ompl.collision import CollisionChecker, CollisionOptions
from ahmp_ompl.planner import AHMP, AHMPOptions
from ahmp_ompl.results import Source, Status
from ahmp_ompl.robot import RobotModel
from ahmp_ompl.scene import Obstacle, Pose, Scene
from ahmp_ompl.space import PlanningContext
from ompl_toys import set_query, unit_box

#: Dense re-check step (rad) of the independent checker.
RECHECK_STEP = 0.002

#: Seconds after which a termination condition that waits for progress gives up (a hang guard:
#: the tests stop on progress, so a loaded machine only makes them slower).
HANG_GUARD_S = 120.0


# ------------------------------------------------------------------ a 2-D world we can change
#: Safety margin of the 2-D world's planning checker: motions are checked at discrete states
#: (OMPL's resolution, ~0.007 here), so the planner keeps this far from the exact boxes that
#: ``path_free`` re-checks.
MARGIN = 0.01


class Blocks:
    """Axis-aligned boxes in the unit square; the validity checker reads the current list."""

    def __init__(self) -> None:
        self.boxes: list[tuple[float, float, float, float]] = [(0.45, 0.0, 0.55, 0.7)]

    def free(self, x: float, y: float, margin: float = 0.0) -> bool:
        m = margin
        return not any(x0 - m < x < x1 + m and y0 - m < y < y1 + m for x0, y0, x1, y1 in self.boxes)

    def path_free(self, path: np.ndarray, step: float = 1e-3) -> bool:
        for a, b in zip(path[:-1], path[1:], strict=True):
            n = max(1, math.ceil(float(np.linalg.norm(b - a)) / step))
            for t in np.linspace(0.0, 1.0, n + 1):
                q = a + t * (b - a)
                if not self.free(float(q[0]), float(q[1])):
                    return False
        return True


def make_world(blocks: Blocks, resolution: float = 0.005) -> og.SimpleSetup:
    ss = og.SimpleSetup(unit_box(2))
    ss.setStateValidityChecker(lambda st: blocks.free(st[0], st[1], MARGIN))
    ss.getSpaceInformation().setStateValidityCheckingResolution(resolution)
    ss.getSpaceInformation().setup()
    return ss


def test_zero_budget_first_solve_does_not_poison_the_query() -> None:
    """A 0 s first solve times out; a later solve with a budget finishes the roadmap and solves
    the same query (connections to the empty roadmap are not reused)."""
    blocks = Blocks()
    ss = make_world(blocks)
    planner = AHMP(ss.getSpaceInformation(), AHMPOptions(max_samples=300, seed=1))
    ss.setPlanner(planner)
    set_query(ss, (0.1, 0.1), (0.9, 0.1))
    assert ss.solve(ob.timedPlannerTerminationCondition(0.0)) == ob.PlannerStatus.TIMEOUT
    ss.getProblemDefinition().clearSolutionPaths()
    assert ss.solve(10.0) == ob.PlannerStatus.EXACT_SOLUTION
    assert planner.last_result is not None and blocks.path_free(planner.last_result.path)


def test_unconnected_roadmap_keeps_growing_until_solved() -> None:
    """With a roadmap too small to connect start and goal through a narrow passage, AHMP keeps
    growing it (as OMPL's PRM does) and solves every seed; TIMEOUT only at the budget."""
    blocks = Blocks()
    blocks.boxes = [(0.45, 0.0, 0.55, 0.45), (0.45, 0.55, 0.55, 1.0)]  # a 0.08 gap at y = 0.5 (margins)
    grown = 0
    for seed in range(8):
        ss = make_world(blocks)
        planner = AHMP(ss.getSpaceInformation(), AHMPOptions(max_samples=10, seed=seed, use_hms=False))
        res = planner.query((0.1, 0.1), (0.9, 0.9), ptc=_deadline(20.0))
        assert res.status == Status.EXACT_SOLUTION, f"seed {seed}: {res.status}"
        assert blocks.path_free(res.path)
        grown += int(res.details.get("grown", 0) > 0)
    assert grown >= 1  # at least one seed needed growth past max_samples


def test_disconnected_free_space_times_out_at_the_budget_not_before() -> None:
    """Start and goal in separate free regions: no dead end before the termination condition,
    TIMEOUT after it."""
    blocks = Blocks()
    blocks.boxes = [(0.45, 0.0, 0.55, 1.0)]
    ss = make_world(blocks)
    planner = AHMP(ss.getSpaceInformation(), AHMPOptions(max_samples=50, seed=0))
    hang_guard = _deadline(HANG_GUARD_S)

    def ptc() -> bool:  # stops once the roadmap has grown past max_samples: progress, not the clock
        rm = planner.roadmap
        return (rm is not None and rm.n_vertices > 50) or hang_guard()

    res = planner.query((0.1, 0.1), (0.9, 0.9), ptc=ptc)
    assert res.status == Status.TIMEOUT
    assert planner.roadmap is not None and planner.roadmap.n_vertices > 50


def test_invalid_goal_state_is_reported_at_once() -> None:
    """An invalid goal state gives INVALID_GOAL without waiting for the termination condition
    (OMPL's input-state sampler would wait for a valid goal until the budget ends)."""
    blocks = Blocks()
    ss = make_world(blocks)
    planner = AHMP(ss.getSpaceInformation(), AHMPOptions(max_samples=100, seed=0))
    ss.setPlanner(planner)
    set_query(ss, (0.1, 0.1), (0.5, 0.3))  # inside the wall
    end = time.perf_counter() + HANG_GUARD_S  # a planner that waits for the condition fails here
    fired = [False]

    def budget() -> bool:
        fired[0] = fired[0] or time.perf_counter() >= end
        return fired[0]

    status = ss.solve(ob.PlannerTerminationCondition(budget))
    assert status == ob.PlannerStatus.INVALID_GOAL
    assert not fired[0], "INVALID_GOAL came only after the budget ran out"


def test_answer_from_memory_returns_without_growing() -> None:
    """Queries on an incomplete roadmap answered by a straight motion and then from memory do
    not grow the roadmap (a solve returns as soon as it has its answer)."""
    blocks = Blocks()
    ss = make_world(blocks)
    planner = AHMP(ss.getSpaceInformation(), AHMPOptions(max_samples=1_000_000, seed=0))
    planner.ensure_roadmap(ptc=_deadline(0.3))
    assert planner.roadmap is not None and not planner.roadmap.complete
    size = planner.roadmap.n_vertices
    first = planner.query((0.1, 0.1), (0.3, 0.8), ptc=_deadline(5.0))
    second = planner.query((0.1, 0.1), (0.3, 0.8), ptc=_deadline(5.0))
    assert first.source == Source.DIRECT and second.source == Source.REUSE
    assert planner.roadmap.n_vertices == size


def test_world_change_after_roadmap_build_is_seen_on_a_plain_problem() -> None:
    """Roadmap grown, then the checker changes and invalidate() is called before any query: the
    first query's path avoids the new block (roadmap edges re-validated lazily)."""
    blocks = Blocks()
    ss = make_world(blocks)
    si = ss.getSpaceInformation()
    planner = AHMP(si, AHMPOptions(max_samples=400, seed=2))
    rm = planner.ensure_roadmap()
    probe = AHMP(si, AHMPOptions(use_hms=False, cache_paths=False))
    probe.use_roadmap(rm)
    before = probe.query((0.1, 0.1), (0.9, 0.1))
    assert before.solved and before.source == Source.SEARCH
    mid = before.path[len(before.path) // 2]
    blocks.boxes.append((mid[0] - 0.03, mid[1] - 0.03, mid[0] + 0.03, mid[1] + 0.03))
    planner.invalidate()
    after = planner.query((0.1, 0.1), (0.9, 0.1))
    assert after.solved and blocks.path_free(after.path)


def test_offramp_scan_survives_primitives_dropped_by_a_world_change() -> None:
    """Many cached paths near the goals, then blocks on some of them: queries near them never
    CRASH (the HMS is not mutated while it is scanned) and every path avoids the blocks."""
    rng = np.random.default_rng(5)
    blocks = Blocks()
    ss = make_world(blocks)
    planner = AHMP(ss.getSpaceInformation(), AHMPOptions(max_samples=400, seed=4, tau=0.3))
    starts = rng.uniform([0.05, 0.05], [0.4, 0.95], size=(12, 2))
    goals = rng.uniform([0.6, 0.05], [0.95, 0.95], size=(12, 2))
    for s, g in zip(starts, goals, strict=True):
        assert planner.query(s, g).solved
    for _ in range(6):
        c = rng.uniform([0.56, 0.1], [0.95, 0.9])
        blocks.boxes.append((c[0] - 0.04, c[1] - 0.04, c[0] + 0.04, c[1] + 0.04))
    planner.invalidate()
    n = 0
    for s, g in zip(starts, goals, strict=True):
        for q in (g, g + rng.normal(0, 0.02, 2)):
            q = np.clip(q, 0.0, 1.0)
            if not (blocks.free(*s, MARGIN) and blocks.free(*q, MARGIN)):
                continue
            res = planner.query(s + rng.normal(0, 0.01, 2).clip(-0.05, 0.05), q, ptc=_deadline(5.0))
            assert res.status in (Status.EXACT_SOLUTION, Status.TIMEOUT, Status.INVALID_START)
            if res.solved:
                n += 1
                assert blocks.path_free(res.path)
    assert n >= 10


# ------------------------------------------------------------------ the UVMS in the tank
def _exact_fcl(robot: RobotModel, scene: Scene, srdf: Path) -> CollisionChecker:
    return CollisionChecker(robot, scene, CollisionOptions(backend="fcl", srdf=srdf))


def _block_path(ctx: PlanningContext, path: np.ndarray, start: np.ndarray, goal: np.ndarray, name: str) -> None:
    """Put a sphere where the end effector is along ``path`` (world frame), at the first of
    several fractions of its length where it blocks the path but neither ``start`` nor ``goal``."""
    robot = ctx.robot
    link = robot.default_ee_link()
    lengths = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    for frac in (0.5, 0.4, 0.6, 0.3, 0.7, 0.25, 0.75):
        t = lengths[-1] * frac
        k = min(max(int(np.searchsorted(lengths, t)) - 1, 0), len(path) - 2)
        u = (t - lengths[k]) / max(lengths[k + 1] - lengths[k], 1e-12)
        q = path[k] + u * (path[k + 1] - path[k])
        p_world = ctx.scene.robot_pose.matrix() @ np.append(robot.link_position(q, link), 1.0)
        ctx.scene.add(Obstacle(name, "sphere", Pose(tuple(p_world[:3]), (0.0, 0.0, 0.0)), radius=0.03))
        if ctx.checker.is_valid(start) and ctx.checker.is_valid(goal) and not ctx.path_is_valid(path):
            return
        ctx.scene.remove(name)
    raise AssertionError("no place on the path blocks it without blocking its start or goal")


def _uvms(robot: RobotModel, scene: Scene, srdf: Path, home: np.ndarray) -> PlanningContext:
    return PlanningContext(robot, scene, collision=CollisionOptions(srdf=srdf), reference=home)


def _colliding_pair(tank_goals: dict, ctx: PlanningContext) -> tuple[np.ndarray, np.ndarray]:
    """A shipped start/goal pair whose straight motion collides (so the path is a search)."""
    for a, b in tank_goals["pairs"]:
        if not ctx.si.checkMotion(ctx.state(a), ctx.state(b)):
            return np.asarray(a), np.asarray(b)
    raise AssertionError("tank_goals.yaml has no colliding pair")


@pytest.mark.parametrize("via_store", [False, True])
def test_uvms_scene_change_before_the_first_query_is_seen(
    via_store: bool, tmp_path: Path, uvms_robot: RobotModel, fresh_tank_scene: Scene, uvms_srdf: Path,
    uvms_home: np.ndarray,
    tank_goals: dict,
) -> None:
    """Roadmap built (or a store opened), then an obstacle added across the path the query
    would take: the answer avoids it, re-checked by python-fcl on the exact geometry."""
    scene = fresh_tank_scene
    ctx = _uvms(uvms_robot, scene, uvms_srdf, uvms_home)
    a, b = _colliding_pair(tank_goals, ctx)
    store = tmp_path / "uvms.ahmp" if via_store else None
    first = AHMP(ctx.si, AHMPOptions(max_samples=600, seed=0, store=store), context=ctx)
    first.ensure_roadmap()
    planned = first.query(a, b)
    assert planned.solved
    if via_store:
        first.close()
        planner = AHMP(ctx.si, AHMPOptions(max_samples=600, seed=0, store=store), context=ctx)
        assert len(planner.hms) >= 1
    else:
        planner = AHMP(ctx.si, AHMPOptions(max_samples=600, seed=0), context=ctx)
        planner.ensure_roadmap()
    _block_path(ctx, planned.path, a, b, "new_block")
    res = planner.query(a, b, ptc=_deadline(30.0))
    assert res.solved, res.status
    fcl = _exact_fcl(uvms_robot, scene, uvms_srdf)
    assert fcl.first_invalid_segment(res.path, RECHECK_STEP) is None


# ------------------------------------------------------------------ helpers
def _deadline(seconds: float) -> Callable[[], bool]:
    end = time.perf_counter() + seconds
    return lambda: time.perf_counter() >= end


def _never() -> Callable[[], bool]:
    return lambda: False
