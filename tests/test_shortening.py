"""Returned whole-body paths are shortened without losing validity, and the vehicle's motion costs
more than the arm's by default."""

from __future__ import annotations

import argparse

import numpy as np
import pytest
import yaml

from ahmp_ompl.cli.ahmp import VEHICLE_W_ENERGY, ahmp_options
from ahmp_ompl.cli.plan import plan_legs_ompl, shorten_legs
from ahmp_ompl.collision import CollisionChecker
from ahmp_ompl.resources import data_dir, wholebody_robot
from ahmp_ompl.shortening import shorten_path, vehicle_travel, weighted_length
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
    """`ahmp plan` on a robot with vehicle joints searches with w_energy > 0 (the vehicle's energy
    weights); the heave-only UVMS (no vehicle group) keeps the path length."""
    args = argparse.Namespace(seed=0, store=None)
    assert ahmp_options(args, wb).w_energy == VEHICLE_W_ENERGY > 0
    assert ahmp_options(args, load_problem()).w_energy == 0.0
