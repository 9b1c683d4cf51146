"""Certified motion checks: the kinematic speed bound against finite differences of forward
kinematics, the certified step as OMPL's resolution, the self margin, and motions that pass the
planning checker re-checked on the exact geometry with every non-adjacent pair enabled."""

from __future__ import annotations

import logging
import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from ahmp_ompl.collision import CollisionChecker, CollisionOptions
from ahmp_ompl.robot import RobotModel
from ahmp_ompl.scene import Scene
from ahmp_ompl.space import PlanningContext, Problem, SpaceOptions, load_problem

#: The measured graze (issue 8): from the SRDF home, accepted at the 0.02 rad step while the hull
#: and the upper arm overlap by 0.014 mm for t in [0.683, 0.688].
GRAZE_GOAL = (1.053217059672136, 1.3128432660414486, 1.2045957992515273, 2.486125133935837, 1.8001207005458355)

#: Largest point displacement (m) between the states of the exact re-check.
RECHECK_DISPLACEMENT = 0.001

#: Joint-space length of the finite-difference steps of the bound test.
FD_STEP = 1e-4

#: A 0.4 m box arm on one revolute joint about z (the box spans x in [0, 0.4] at q = 0).
ONE_LINK_URDF = (
    '<robot name="one"><link name="base"/><link name="arm"><collision><origin xyz="0.2 0 0"/>'
    '<geometry><box size="0.4 0.05 0.05"/></geometry></collision></link>'
    '<joint name="j" type="revolute"><parent link="base"/><child link="arm"/><axis xyz="0 0 1"/>'
    '<limit lower="-1" upper="1" velocity="1" effort="1"/></joint></robot>'
)


@pytest.fixture(scope="module")
def cli_problem() -> Problem:
    """The UVMS in the tank, loaded as `ahmp plan` does (SRDF, default margins)."""
    return load_problem()


@pytest.fixture(scope="module")
def cli_context(cli_problem: Problem) -> PlanningContext:
    """The CLI's planning context of the UVMS in the tank."""
    return cli_problem.context


def _kinova(erd_dir: Path) -> RobotModel:
    path = erd_dir / "kinova_description" / "robots" / "kinova.urdf"
    if not path.is_file():
        pytest.skip(f"{path} is missing from example-robot-data")
    return RobotModel.from_urdf(path)


def _corners(robot: RobotModel, g: int) -> np.ndarray:
    """The 8 corners of geometry g's local AABB, in its joint frame (4, 8) homogeneous."""
    gobj = robot.collision_model.geometryObjects[g]
    geo = gobj.geometry
    geo.computeLocalAABB()
    lo, hi = np.asarray(geo.aabb_local.min_), np.asarray(geo.aabb_local.max_)
    pts = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    m = gobj.placement.homogeneous
    return m @ np.vstack([pts.T, np.ones(8)])


def _joint_frames(robot: RobotModel, q: np.ndarray) -> list[np.ndarray]:
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, robot.full_configuration(q))
    return [np.array(m.homogeneous) for m in data.oMi]


def _worst_ratios(robot: RobotModel, checker: CollisionChecker, n: int, seed: int) -> tuple[float, float]:
    """max over samples of (point displacement / (L |dq|)) for obstacles and for self pairs."""
    rng = np.random.default_rng(seed)
    gm = robot.collision_model
    corners = [_corners(robot, g) for g in range(len(gm.geometryObjects))]
    joint = [int(g.parentJoint) for g in gm.geometryObjects]
    worst_obs = worst_self = 0.0
    for _ in range(n):
        q = rng.uniform(robot.lower, robot.upper)
        d = rng.normal(size=robot.dof)
        d *= FD_STEP / np.linalg.norm(d)
        f0, f1 = _joint_frames(robot, q), _joint_frames(robot, q + d)
        world = [(f0[joint[g]] @ corners[g], f1[joint[g]] @ corners[g]) for g in range(len(corners))]
        for g, (a, b) in enumerate(world):
            disp = float(np.linalg.norm(b[:3] - a[:3], axis=0).max())
            bound = checker._bounds.geometry_bound(g) * FD_STEP
            if bound == 0.0:  # a geometry that cannot move does not
                assert disp <= 1e-12
                continue
            worst_obs = max(worst_obs, disp / bound)
        for g, h in checker.self_pairs:
            # both bodies seen from their deepest common joint frame: the distance between them
            # changes by at most the sum of their displacements there
            common = [j for j in checker._bounds.ancestors(joint[g]) if j in checker._bounds.ancestors(joint[h])][0]
            disp = 0.0
            for k in (g, h):
                rel0 = np.linalg.inv(f0[common]) @ world[k][0]
                rel1 = np.linalg.inv(f1[common]) @ world[k][1]
                disp += float(np.linalg.norm(rel1[:3] - rel0[:3], axis=0).max())
            worst_self = max(worst_self, disp / (checker._bounds.pair_bound(g, h) * FD_STEP))
    return worst_obs, worst_self


def test_speed_bound_holds_on_uvms(uvms_robot: RobotModel) -> None:
    """No corner of any UVMS geometry moves more than L |dq| (world, and relative per self pair)."""
    checker = CollisionChecker(uvms_robot, None, CollisionOptions(self_pairs="all_non_adjacent"))
    worst_obs, worst_self = _worst_ratios(uvms_robot, checker, 300, seed=1)
    assert worst_obs <= 1.0 + 1e-3 and worst_self <= 1.0 + 1e-3, (worst_obs, worst_self)
    assert worst_obs > 0.5  # the bound is not vacuously loose (heave moves everything 1:1)


def test_speed_bound_holds_on_kinova(erd_dir: Path) -> None:
    """The same bound holds for the Kinova arm's meshes (6 revolute joints)."""
    robot = _kinova(erd_dir)
    checker = CollisionChecker(robot, None, CollisionOptions(self_pairs="all_non_adjacent"))
    worst_obs, worst_self = _worst_ratios(robot, checker, 150, seed=2)
    assert worst_obs <= 1.0 + 1e-3 and worst_self <= 1.0 + 1e-3, (worst_obs, worst_self)
    assert worst_obs > 0.2


def test_graze_motion_is_rejected(cli_problem: Problem) -> None:
    """The measured hull/upper-arm graze from home is rejected by OMPL's checkMotion and by
    segment_free even when asked for a single step."""
    ctx = cli_problem.context
    home, goal = ctx.validate(cli_problem.home, "home"), np.array(GRAZE_GOAL)
    assert not ctx.si.checkMotion(ctx.state(home), ctx.state(goal))
    assert not ctx.checker.segment_free(home, goal, 1)
    assert not ctx.checker.check_motion(home, goal, 0.02)


def test_certified_step_is_the_validity_resolution(cli_context: PlanningContext) -> None:
    """OMPL's resolution is min(motion_resolution, certified step) and never gets coarser."""
    ctx = cli_context
    step = ctx.checker.certified_step
    assert step is not None and step < ctx.options.motion_resolution
    assert ctx.motion_step == pytest.approx(step)
    margins = ctx.checker.options
    assert ctx.checker.obstacle_speed_bound * step / 2 <= margins.padding
    assert ctx.checker.self_speed_bound * step / 2 <= margins.self_padding
    extent = ctx.space.getMaximumExtent()
    assert ctx.si.getStateValidityCheckingResolution() * extent == pytest.approx(step)
    ctx._set_resolution(ctx.options.motion_resolution)  # what a re-plan's reset asks for
    assert ctx.si.getStateValidityCheckingResolution() * extent == pytest.approx(step)


def test_exact_geometry_has_no_certificate(
    uvms_robot: RobotModel, _shared_tank_scene: Scene, uvms_home: np.ndarray, caplog: pytest.LogCaptureFixture
) -> None:
    """Zero margins give no certified step; the context warns and keeps motion_resolution."""
    opts = CollisionOptions().exact()
    assert CollisionChecker(uvms_robot, _shared_tank_scene, opts, reference=uvms_home).certified_step is None
    with caplog.at_level(logging.WARNING, logger="ahmp_ompl.space"):
        ctx = PlanningContext(
            uvms_robot, _shared_tank_scene, collision=opts, options=SpaceOptions(0.02), reference=uvms_home
        )
    assert ctx.motion_step == 0.02 and "without a certificate" in caplog.text
    assert ctx.exact_checker is ctx.checker


def test_padding_has_one_owner() -> None:
    """The margins live in CollisionOptions only, validated there."""
    with pytest.raises(TypeError):
        SpaceOptions(padding=0.005)  # type: ignore[call-arg]
    from ahmp_ompl.errors import OptionsError

    with pytest.raises(OptionsError, match="self_padding"):
        CollisionOptions(self_padding=-1.0)
    assert CollisionOptions().exact().padding == 0.0 and not CollisionOptions().exact().padded


def test_self_margin_rejects_near_contact_in_both_backends(uvms_robot: RobotModel) -> None:
    """Configurations whose closest self pair is closer than the self margin (but not touching)
    are rejected by both planning backends and accepted on the exact geometry."""
    margin_only = {
        b: CollisionChecker(uvms_robot, None, CollisionOptions(backend=b, padding=0.0)) for b in ("coal", "fcl")
    }
    exact = CollisionChecker(uvms_robot, None, CollisionOptions().exact())
    gm = uvms_robot.collision_model.copy()
    for i, j in exact.self_pairs:
        gm.addCollisionPair(pin.CollisionPair(i, j))
    gd = gm.createData()
    found = 0
    for q in np.random.default_rng(5).uniform(uvms_robot.lower, uvms_robot.upper, size=(3000, uvms_robot.dof)):
        a, b = margin_only["coal"].in_collision(q), margin_only["fcl"].in_collision(q)
        assert a == b, q.tolist()
        if a and not exact.in_collision(q):
            pin.computeDistances(uvms_robot.model, uvms_robot.data, gm, gd, uvms_robot.full_configuration(q))
            closest = min(r.min_distance for r in gd.distanceResults)
            assert 0.0 <= closest < 0.005 + 1e-6
            found += 1
    assert found > 0


def test_accepted_motions_are_free_on_exact_geometry(cli_problem: Problem) -> None:
    """Short seeded motions accepted by OMPL's checkMotion never collide on the exact geometry
    with every non-adjacent pair enabled, checked at <= 1 mm of point displacement."""
    ctx = cli_problem.context
    verifier = CollisionChecker(ctx.robot, ctx.scene, ctx.checker.options.verifier())
    step = RECHECK_DISPLACEMENT / max(ctx.checker.obstacle_speed_bound, ctx.checker.self_speed_bound)
    rng = np.random.default_rng(11)
    motions = [(ctx.validate(cli_problem.home, "home"), np.array(GRAZE_GOAL))]
    while len(motions) < 150:
        a = rng.uniform(ctx.robot.lower, ctx.robot.upper)
        b = np.clip(a + rng.normal(size=ctx.dof) * 0.15, ctx.robot.lower, ctx.robot.upper)
        if ctx.checker.is_valid(a) and ctx.checker.is_valid(b):
            motions.append((a, b))
    accepted = 0
    for a, b in motions:
        if ctx.si.checkMotion(ctx.state(a), ctx.state(b)):
            accepted += 1
            n = max(1, math.ceil(float(np.linalg.norm(b - a)) / step))
            assert verifier.segment_free(a, b, n), (a.tolist(), b.tolist())
    assert accepted > 50


def test_speed_bound_of_a_one_link_arm(tmp_path: Path) -> None:
    """A 0.4 m box arm on one revolute joint: L lies between its far corner's radius and the
    bound's bounding-sphere slack."""
    urdf = tmp_path / "one.urdf"
    urdf.write_text(ONE_LINK_URDF)
    checker = CollisionChecker(RobotModel.from_urdf(urdf), None)
    corner = math.hypot(0.4, 0.025)  # the far corners' distance from the axis
    assert corner <= checker.obstacle_speed_bound <= 0.41
    assert checker.certified_step == pytest.approx(2 * 0.005 / checker.obstacle_speed_bound, rel=2e-3)


def test_mesh_obstacles_get_the_margin(tmp_path: Path, erd_dir: Path) -> None:
    """A mesh obstacle (not inflatable) 3 mm from the arm is rejected by both padded backends
    and accepted on the exact geometry."""
    from ahmp_ompl.scene import Obstacle, Pose

    stl = erd_dir / "ur_description" / "meshes" / "ur5" / "collision" / "base.stl"
    if not stl.is_file():
        pytest.skip(f"{stl} is missing from example-robot-data")
    urdf = tmp_path / "one.urdf"
    urdf.write_text(ONE_LINK_URDF)
    robot = RobotModel.from_urdf(urdf)
    q = np.zeros(1)
    y = 0.5
    for _ in range(4):  # slide the mesh along y until it is 3 mm from the arm
        scene = Scene(name="mesh")
        scene.add(Obstacle("rock", "mesh", Pose((0.2, y, 0.0)), file=stl))
        gap = CollisionChecker(robot, scene, CollisionOptions().exact()).clearance(q)
        y -= gap - 0.003
    assert 0.001 < gap < 0.005
    assert not CollisionChecker(robot, scene, CollisionOptions().exact()).in_collision(q)
    for backend in ("coal", "fcl"):
        assert CollisionChecker(robot, scene, CollisionOptions(backend=backend)).in_collision(q), backend
