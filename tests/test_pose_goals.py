"""Whole-body pose and position goals that are reachable by construction (the tool pose of random
valid 8-D configurations in the tank) are solved; a target inside an obstacle is reported as "no
collision-free solution found in N tries", not as proven unreachable."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from ahmp_ompl.errors import UnreachableGoalError
from ahmp_ompl.resources import wholebody_robot
from ahmp_ompl.space import Problem, load_problem
from ahmp_ompl.wholebody_ik import WholeBodyIKOptions, solve_wholebody_ik

#: The fixed set: the tool poses of the first valid configurations drawn with this seed.
POSE_SEED = 1
N_POSES = 10
#: The end-effector link of the whole-body UVMS.
LINK = "tcp"
#: The centre of the tank's block obstacle (urdf/scenes/tank.yaml), m.
BLOCK_CENTRE = np.array([0.32, -0.20, 0.80])


@pytest.fixture(scope="module")
def wb() -> Problem:
    """The whole-body UVMS in the tank."""
    return load_problem(wholebody_robot())


def _fk_poses(wb: Problem) -> list[np.ndarray]:
    ctx = wb.context
    rng = np.random.default_rng(POSE_SEED)
    out: list[np.ndarray] = []
    while len(out) < N_POSES:
        q = rng.uniform(ctx.robot.lower, ctx.robot.upper)
        if ctx.checker.is_valid(q):
            out.append(ctx.robot.link_pose(q, LINK))
    return out


def _solved(wb: Problem, target: np.ndarray, pose: np.ndarray) -> bool:
    ctx, opts = wb.context, WholeBodyIKOptions()
    try:
        q = solve_wholebody_ik(ctx.checker, LINK, target, reference=wb.home, vehicle_joints=ctx.vehicle_joints, rng=0)[0]
    except UnreachableGoalError:
        return False
    got = ctx.robot.link_pose(q, LINK)
    assert ctx.robot.within_limits(q) and not ctx.checker.in_collision(q)
    assert np.linalg.norm(got[:3, 3] - pose[:3, 3]) < opts.position_tolerance
    if target.shape == (4, 4):
        assert np.linalg.norm(pin.log3(pose[:3, :3] @ got[:3, :3].T)) < opts.orientation_tolerance
    return True


@pytest.mark.slow
def test_fk_pose_goals_are_solved(wb: Problem) -> None:
    """All 10 seeded FK poses are solved as --goal-pose and as --goal-xyz, each solution valid
    and on target (the previous solver missed some of them)."""
    poses = _fk_poses(wb)
    assert sum(_solved(wb, p, p) for p in poses) == N_POSES
    assert sum(_solved(wb, p[:3, 3], p) for p in poses) == N_POSES


def test_target_inside_an_obstacle_is_not_called_proven_unreachable(wb: Problem) -> None:
    """The tool inside the block: every solution collides, and the message says so with the count."""
    ctx = wb.context
    with pytest.raises(UnreachableGoalError, match=r"no collision-free solution found in \d+ tries"):
        solve_wholebody_ik(ctx.checker, LINK, BLOCK_CENTRE, reference=wb.home, vehicle_joints=ctx.vehicle_joints)


def test_roadmap_milestones_seed_the_ik(wb: Problem) -> None:
    """A seed pool (roadmap milestones) holding the configuration a pose came from is used: that
    configuration is among the solutions (no random seeds, no sampled pool)."""
    ctx = wb.context
    rng = np.random.default_rng(5)
    while True:
        q = rng.uniform(ctx.robot.lower, ctx.robot.upper)
        if ctx.checker.is_valid(q):
            break
    pose = ctx.robot.link_pose(q, LINK)
    only_pool = WholeBodyIKOptions(seeds=1, pool_samples=0, pool_seeds=1)
    far = np.array([0.0, 0.0, 1.2, 0.0, 3.1, 0.7, 0.4, 2.1])
    sols = solve_wholebody_ik(ctx.checker, LINK, pose, reference=far, vehicle_joints=ctx.vehicle_joints,
                              options=only_pool, seed_pool=np.vstack([far, q]))
    assert any(np.linalg.norm(s - q) < 1e-2 for s in sols)
