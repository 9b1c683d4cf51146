"""Returned whole-body paths are shortened without losing validity (by the CLI for OMPL planners,
inside AHMP for its own, before they are cached), and the vehicle's motion costs more than the
arm's by default."""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np
import pytest
import yaml

from ahmp_ompl.ahmp.options import VEHICLE_W_ENERGY
from ahmp_ompl.bench import AHMP_BENCH_OPTIONS, ablation_options
from ahmp_ompl.cli.ahmp import ahmp_options
from ahmp_ompl.cli.plan import plan_legs_ompl, shorten_legs
from ahmp_ompl.collision import CollisionChecker
from ahmp_ompl.errors import OptionsError
from ahmp_ompl.planner import AHMP, AHMPOptions
from ahmp_ompl.resources import data_dir, wholebody_robot
from ahmp_ompl.roadmap import Roadmap
from ahmp_ompl.shortening import shorten, shorten_path, vehicle_travel, weighted_length
from ahmp_ompl.space import Problem, load_problem

#: Dense re-check step (rad or m) with the other backend.
RECHECK_STEP = 0.005


@pytest.fixture(scope="module")
def wb() -> Problem:
    """The whole-body UVMS in the tank."""
    return load_problem(wholebody_robot())


def _fcl_valid(wb: Problem, path: np.ndarray) -> bool:
    ctx = wb.context
    verifier = CollisionChecker(ctx.robot, ctx.scene, ctx.checker.options.verifier("fcl"))
    return verifier.first_invalid_segment(path, RECHECK_STEP) is None


def _vehicle_mask(wb: Problem) -> np.ndarray:
    robot = wb.context.robot
    return np.array([n in wb.context.vehicle_joints and robot.joints[n].type == "prismatic" for n in robot.joint_names])


def test_a_wandering_vehicle_is_straightened_and_stays_valid(wb: Problem) -> None:
    """A valid path whose vehicle detours sideways while the arm moves comes back with the vehicle
    near the straight line, valid on the other backend, endpoints unchanged."""
    ctx, home = wb.context, wb.home
    names = ctx.robot.joint_names
    x, y, e = names.index("vehicle_x"), names.index("vehicle_y"), names.index("axis_e")
    mid, goal = home.copy(), home.copy()
    mid[[x, y, e]] += [0.15, 0.4, 0.3]
    goal[[x, e]] += [0.3, 0.6]
    path = np.array([home, mid, goal])
    assert ctx.path_is_valid(path)
    veh = _vehicle_mask(wb)
    short = shorten_path(ctx, path)
    assert np.array_equal(short[0], home) and np.array_equal(short[-1], goal)
    assert vehicle_travel(short, veh) < 0.5 * vehicle_travel(path, veh)
    assert weighted_length(short, np.ones(ctx.dof)) <= weighted_length(path, np.ones(ctx.dof))
    assert _fcl_valid(wb, short)


def test_planned_legs_are_shortened_and_valid_on_fcl(wb: Problem) -> None:
    """RRTConnect legs through the first whole-body goals: shortening never lengthens the vehicle's
    travel, and every shortened path passes the fcl re-check."""
    ctx = wb.context
    doc = yaml.safe_load((data_dir() / "scenes" / "tank_wholebody_goals.yaml").read_text(encoding="utf-8"))
    goals = [np.asarray(g, dtype=float) for g in doc["goals"][:3]]
    legs = plan_legs_ompl(ctx, wb.home, goals, planner="rrtconnect", time_limit=5.0)
    assert all(leg.solved for leg in legs)
    veh = _vehicle_mask(wb)
    short = shorten_legs(ctx, legs, seed=0)
    for before, after in zip(legs, short, strict=True):
        assert after.path is not None and before.path is not None
        assert vehicle_travel(after.path, veh) <= vehicle_travel(before.path, veh) + 1e-9
        assert _fcl_valid(wb, after.path)


def test_vehicle_motion_costs_more_by_default(wb: Problem) -> None:
    """AHMP on a robot with vehicle joints searches with w_energy > 0 on the vehicle's energy
    weights by default (the library's default, which `ahmp plan` leaves to it); the heave-only UVMS
    (no vehicle group) keeps the path length; a w_energy given is kept."""
    args = argparse.Namespace(seed=0, store=None)
    assert ahmp_options(args, wb).w_energy is None  # one owner: the planner resolves it
    weights = AHMP(wb.context.si, AHMPOptions(max_samples=10), context=wb.context).cost_weights
    assert weights.w_energy == VEHICLE_W_ENERGY > 0
    vehicle = np.array([n in wb.context.vehicle_joints for n in wb.context.robot.joint_names])
    assert weights.energy[vehicle].min() > 10 * weights.energy[~vehicle].max()
    heave_only = load_problem()
    assert AHMP(heave_only.context.si, AHMPOptions(max_samples=10), context=heave_only.context).cost_weights.w_energy == 0
    set_zero = AHMP(wb.context.si, AHMPOptions(max_samples=10, w_energy=0.0), context=wb.context)
    assert set_zero.cost_weights.w_energy == 0.0


# ---------------------------------------------------------------------------- inside AHMP
#: Whole-body legs of the seeded AHMP case: roadmap milestones and goals of the shipped set.
AHMP_SAMPLES = 300
AHMP_GOALS = 4


@pytest.fixture(scope="module")
def wb_roadmap(wb: Problem) -> Roadmap:
    """A small seeded whole-body roadmap, shared by the AHMP cases."""
    planner = AHMP(wb.context.si, AHMPOptions(max_samples=AHMP_SAMPLES, seed=0), context=wb.context)
    planner.ensure_roadmap()
    assert planner.roadmap is not None
    return planner.roadmap


def _wb_goals() -> list[np.ndarray]:
    doc = yaml.safe_load((data_dir() / "scenes" / "tank_wholebody_goals.yaml").read_text(encoding="utf-8"))
    return [np.asarray(g, dtype=float) for g in doc["goals"][:AHMP_GOALS]]


def test_ahmp_returns_shortened_whole_body_paths_as_cached(wb: Problem, wb_roadmap: Roadmap) -> None:
    """AHMP's whole-body legs come back shortened (vehicle travel within 1.2x the straight line and
    well below the unshortened legs'), valid over their whole length, each the very path its
    primitive holds (kept roadmap waypoints still name their vertices), and answered from memory
    as that same path."""
    ctx, goals = wb.context, _wb_goals()
    veh = _vehicle_mask(wb)
    starts = [wb.home, *goals[:-1]]
    runs = {}
    for shorten_on in (True, False):
        planner = AHMP(ctx.si, AHMPOptions(max_samples=AHMP_SAMPLES, seed=0, roadmap=wb_roadmap, shorten=shorten_on),
                       context=ctx)
        results = [planner.query(s, g) for s, g in zip(starts, goals, strict=True)]
        assert all(r.solved and r.path is not None for r in results)
        runs[shorten_on] = (planner, results)
    straight = sum(float(np.linalg.norm((g - s)[veh])) for s, g in zip(starts, goals, strict=True))
    travel = {k: sum(vehicle_travel(r.path, veh) for r in res) for k, (_, res) in runs.items()}
    assert travel[True] <= 1.2 * straight
    assert travel[True] < 0.85 * travel[False]
    planner, results = runs[True]
    for s, g, res in zip(starts, goals, results, strict=True):
        assert ctx.path_is_valid(res.path)
        prim = planner.hms.primitives[res.primitive_id]
        np.testing.assert_array_equal(prim.waypoints, res.path)
        on_roadmap = prim.vertex_ids >= 0
        np.testing.assert_array_equal(wb_roadmap.vertices[prim.vertex_ids[on_roadmap]], prim.waypoints[on_roadmap])
        again = planner.query(s, g)
        assert str(again.source) == "reuse" and again.primitive_id == res.primitive_id
        np.testing.assert_array_equal(again.path, res.path)


def test_shortening_keeps_what_the_query_cost_prefers() -> None:
    """A shortcut that is collision-free but raises the path cost (a detour the cost model chose,
    e.g. for clearance) is not taken; under plain length the same path is shortened."""
    path = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 0.0]])

    def valid(a: np.ndarray, b: np.ndarray) -> bool:
        return True

    def detour_cost(p: np.ndarray) -> float:  # length, plus a penalty for motions near y = 0
        steps = np.linalg.norm(np.diff(p, axis=0), axis=1)
        low = np.maximum(p[:-1, 1], p[1:, 1]) < 0.5
        return float(steps.sum() + 10.0 * (steps * low).sum())

    kept = shorten(path, valid, detour_cost)
    assert detour_cost(kept.path) <= detour_cost(path) + 1e-12
    assert np.max(kept.path[:, 1]) >= 0.5  # still goes over the penalised band's edge
    straight = shorten(path, valid, lambda p: weighted_length(p, np.ones(2)))
    np.testing.assert_array_equal(straight.path, path[[0, -1]])
    np.testing.assert_array_equal(straight.vertex_ids, [-1, -1])


def test_a_path_back_to_its_start_keeps_both_ends() -> None:
    """A loop (start == goal) shortens to the two end waypoints, not to one (a primitive needs two),
    with their vertex ids."""
    loop = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 0.0]])
    out = shorten(loop, lambda a, b: True, lambda p: weighted_length(p, np.ones(2)),
                  vertex_ids=np.array([-1, 4, 5, -1]))
    np.testing.assert_array_equal(out.path, loop[[0, -1]])
    np.testing.assert_array_equal(out.vertex_ids, [-1, -1])


def test_shorten_options_are_validated_and_the_benchmark_is_fair() -> None:
    """AHMPOptions refuses a negative shortcut count and a non-boolean switch; the benchmark's AHMP
    and its ablation share one shortening setting; `--no-simplify` turns AHMP's shortening off."""
    with pytest.raises(OptionsError, match="shortcuts"):
        AHMPOptions(shortcuts=-1)
    with pytest.raises(OptionsError, match="shorten"):
        AHMPOptions(shorten="yes")  # type: ignore[arg-type]
    assert ablation_options(AHMP_BENCH_OPTIONS).shorten == AHMP_BENCH_OPTIONS.shorten
    assert ablation_options(AHMPOptions()).shorten is True
    args = argparse.Namespace(seed=0, store=None, no_simplify=True)
    assert ahmp_options(args, load_problem()).shorten is False
    assert ahmp_options(argparse.Namespace(seed=0, store=None), load_problem()).shorten is True


def test_plain_ompl_problem_paths_are_not_shortened() -> None:
    """Without a planning context (a Python validity checker: discrete, uncertified motion checks
    that can clip a corner where shortcuts run) AHMP returns the roadmap path as A* found it."""
    from ompl import geometric as og

    from ompl_toys import unit_box

    def valid(state: Any) -> bool:  # a wall at x in (0.45, 0.55) below y = 0.7
        return not (0.45 < state[0] < 0.55 and state[1] < 0.7)

    paths = {}
    for on in (True, False):
        ss = og.SimpleSetup(unit_box(2))
        ss.setStateValidityChecker(valid)
        si = ss.getSpaceInformation()
        si.setStateValidityCheckingResolution(0.005)
        si.setup()
        planner = AHMP(si, AHMPOptions(max_samples=300, seed=1, shorten=on))
        res = planner.query(np.array([0.1, 0.1]), np.array([0.9, 0.1]))
        assert res.solved and res.path is not None and len(res.path) > 3
        paths[on] = res.path
    np.testing.assert_array_equal(paths[True], paths[False])
