"""The python-fcl backend's broad phase: the same verdicts as coal and as the per-pair reference
loop on thousands of configurations near the obstacles (tank primitives, a point-cloud map), the
same clearance as the loop, displaced checks, and scene changes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ahmp_ompl.collision import CollisionChecker, CollisionOptions
from ahmp_ompl.collision.fcl_backend import FclBroadphase, FclPairLoop
from ahmp_ompl.robot import RobotModel
from ahmp_ompl.scene import Obstacle, Pose, Scene

#: Uniform draws from which the configurations near the obstacles are kept...
N_DRAWS = 6000
#: ... those that collide with the obstacles grown by this much (m; coal), or with themselves.
NEAR = 0.06
#: Narrow-phase tolerance (m) between coal and fcl: where they differ, the verdict of fcl with
#: both margins moved by this much towards coal's must be coal's (GJK solvers differ by ~1e-7 m).
BACKEND_TOL = 1e-5
#: fcl's distance (GJK) on placements that differ by rounding (the broad phase computes them,
#: the loop takes pinocchio's) agrees to this (m).
GJK_TOL = 1e-6
#: Configurations the (slow) reference loop re-checks on the point-cloud scene (its octree
#: distance costs milliseconds per link).
N_LOOP_MAP = 120


def _near(robot: RobotModel, scene: Scene, srdf: Path, seed: int) -> np.ndarray:
    """Seeded uniform configurations within NEAR of the scene's obstacles (or colliding)."""
    grown = CollisionChecker(robot, scene, CollisionOptions(srdf=srdf, padding=NEAR))
    qs = np.random.default_rng(seed).uniform(robot.lower, robot.upper, size=(N_DRAWS, robot.dof))
    return qs[np.array([grown.in_collision(q) for q in qs])]


def _verdicts(check: object, qs: np.ndarray) -> np.ndarray:
    return np.array([check(q) for q in qs])  # type: ignore[operator]


def _assert_same_up_to_tolerance(coal_v: np.ndarray, fcl_v: np.ndarray, qs: np.ndarray, robot: RobotModel,
                                 scene: Scene, srdf: Path) -> None:
    """coal and fcl agree, except on configurations within BACKEND_TOL of a margin."""
    bad = np.flatnonzero(coal_v != fcl_v)
    assert bad.size <= max(2, len(qs) // 1000), f"coal vs fcl differ on {bad.size} of {len(qs)}"
    base = CollisionOptions(backend="fcl", srdf=srdf)
    for sign in (1.0, -1.0):
        moved = CollisionOptions(backend="fcl", srdf=srdf, padding=base.padding + sign * BACKEND_TOL,
                                 self_padding=base.self_padding + sign * BACKEND_TOL)
        judge = CollisionChecker(robot, scene, moved)
        for k in bad:
            if coal_v[k] == (sign > 0):
                assert judge.in_collision(qs[k]) == coal_v[k], f"q = {qs[k].tolist()}"


def _cloud_scene() -> Scene:
    """The tank's primitives plus a point-cloud slab in the arm's workspace (2 cm cells)."""
    from ahmp_ompl.resources import default_scene

    scene = Scene.from_yaml(default_scene())
    rng = np.random.default_rng(5)
    n = 4000
    pts = np.column_stack([rng.uniform(0.25, 0.55, n), rng.uniform(-0.35, 0.35, n), rng.uniform(0.5, 0.62, n)])
    scene.add_map("slab", pts, resolution=0.02)
    return scene


@pytest.fixture(scope="module")
def tank_checkers(uvms_robot: RobotModel, _shared_tank_scene: Scene, uvms_srdf: Path):
    """(coal, fcl broad phase) checkers of the UVMS in the tank, default margins."""
    return tuple(
        CollisionChecker(uvms_robot, _shared_tank_scene, CollisionOptions(backend=b, srdf=uvms_srdf))
        for b in ("coal", "fcl")
    )


def test_broadphase_agrees_with_coal_and_the_loop_near_the_tank(
    tank_checkers: tuple[CollisionChecker, CollisionChecker],
    uvms_robot: RobotModel,
    _shared_tank_scene: Scene,
    uvms_srdf: Path,
) -> None:
    """Thousands of configurations near the tank's obstacles: fcl's broad phase and the per-pair
    loop give the same verdict, coal too (up to the solvers' tolerance at a margin), and the
    margins decide some of them."""
    coal_c, fcl_c = tank_checkers
    assert isinstance(fcl_c._fcl, FclBroadphase)
    qs = _near(uvms_robot, _shared_tank_scene, uvms_srdf, seed=21)
    assert len(qs) >= 2000
    a, b = _verdicts(coal_c.in_collision, qs), _verdicts(fcl_c.in_collision, qs)
    ref = _verdicts(FclPairLoop(fcl_c).in_collision, qs)
    assert np.array_equal(b, ref), f"broad phase vs loop differ on {int((b != ref).sum())} of {len(qs)}"
    _assert_same_up_to_tolerance(a, b, qs, uvms_robot, _shared_tank_scene, uvms_srdf)
    exact = CollisionChecker(uvms_robot, _shared_tank_scene, CollisionOptions(backend="fcl", srdf=uvms_srdf).exact())
    by_margin = b & ~_verdicts(exact.in_collision, qs)
    assert 0 < b.sum() < len(qs) and by_margin.sum() >= 10


def test_broadphase_agrees_near_a_point_cloud_map(uvms_robot: RobotModel, uvms_srdf: Path) -> None:
    """Tank primitives plus an octree slab: the broad phase agrees with coal on every
    configuration near the obstacles and with the reference loop on a subset."""
    scene = _cloud_scene()
    coal_c = CollisionChecker(uvms_robot, scene, CollisionOptions(srdf=uvms_srdf))
    fcl_c = CollisionChecker(uvms_robot, scene, CollisionOptions(backend="fcl", srdf=uvms_srdf))
    qs = _near(uvms_robot, scene, uvms_srdf, seed=22)
    assert len(qs) >= 2000
    a, b = _verdicts(coal_c.in_collision, qs), _verdicts(fcl_c.in_collision, qs)
    _assert_same_up_to_tolerance(a, b, qs, uvms_robot, scene, uvms_srdf)
    # the loop on the configurations the octree decides: near the slab, free of the rest
    primitives = Scene(name="primitives")
    for ob in scene:
        if ob.type != "octree":
            primitives.add(ob)
    no_map = CollisionChecker(uvms_robot, primitives, CollisionOptions(srdf=uvms_srdf))
    hard = qs[~_verdicts(no_map.in_collision, qs)][:N_LOOP_MAP]
    ref = _verdicts(FclPairLoop(fcl_c).in_collision, hard)
    assert np.array_equal(_verdicts(fcl_c.in_collision, hard), ref)
    assert 0 < ref.sum() < len(hard)


def test_broadphase_clearance_equals_the_loop(
    tank_checkers: tuple[CollisionChecker, CollisionChecker], uvms_robot: RobotModel
) -> None:
    """The pruned clearance is the loop's minimum over every pair, for the whole robot and for
    a subset of its geometries."""
    _, fcl_c = tank_checkers
    loop = FclPairLoop(fcl_c)
    qs = np.random.default_rng(23).uniform(uvms_robot.lower, uvms_robot.upper, size=(300, uvms_robot.dof))
    arm = {i for i, _ in fcl_c.scene_pairs if i >= 4}
    for q in qs:
        assert fcl_c._fcl.clearance(q) == pytest.approx(loop.clearance(q), abs=GJK_TOL)
        assert fcl_c._fcl.clearance(q, arm) == pytest.approx(loop.clearance(q, arm), abs=GJK_TOL)


def test_broadphase_displaced_checks_equal_the_loop(
    tank_checkers: tuple[CollisionChecker, CollisionChecker], uvms_robot: RobotModel
) -> None:
    """A robot displaced by random rigid motions: broad phase and loop agree."""
    _, fcl_c = tank_checkers
    loop = FclPairLoop(fcl_c)
    rng = np.random.default_rng(24)
    seen = 0
    for q in rng.uniform(uvms_robot.lower, uvms_robot.upper, size=(300, uvms_robot.dof)):
        yaw = rng.uniform(-0.5, 0.5)
        base = np.eye(4)
        base[:2, :2] = [[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]]
        base[:3, 3] = rng.uniform(-0.15, 0.15, 3)
        verdict = fcl_c._fcl.in_collision(q, base)
        assert verdict == loop.in_collision(q, base)
        seen += verdict
    assert 0 < seen < 300


def test_fcl_broadphase_follows_scene_changes(uvms_robot: RobotModel, uvms_home: np.ndarray) -> None:
    """An obstacle added at the home pose's arm makes the fcl check collide; removing it clears."""
    scene = Scene(name="s")
    checker = CollisionChecker(uvms_robot, scene, CollisionOptions(backend="fcl"), reference=uvms_home)
    assert not checker.in_collision(uvms_home)
    tip = 8  # m1_link_0, the forearm cylinder
    centre = FclBroadphase(checker).placements(uvms_home)[tip, :3, 3]
    scene.add(Obstacle("ball", "sphere", Pose(tuple(centre.tolist())), radius=0.01))
    assert checker.in_collision(uvms_home)
    scene.remove("ball")
    assert not checker.in_collision(uvms_home)


def test_broadphase_placements_and_boxes_match_pinocchio(
    tank_checkers: tuple[CollisionChecker, CollisionChecker], uvms_robot: RobotModel
) -> None:
    """The kernel's geometry placements are pinocchio's (displaced by a base transform too), and
    every geometry's box holds the fcl shape's own AABB corners."""
    import pinocchio as pin

    _, fcl_c = tank_checkers
    bp = fcl_c._fcl
    assert isinstance(bp, FclBroadphase)
    gm, data = uvms_robot.collision_model, uvms_robot.model.createData()
    gd = gm.createData()
    rng = np.random.default_rng(25)
    base = np.eye(4)
    base[:3, :3] = pin.rpy.rpyToMatrix(0.1, -0.2, 0.3)
    base[:3, 3] = [0.1, -0.05, 0.2]
    for q in rng.uniform(uvms_robot.lower, uvms_robot.upper, size=(50, uvms_robot.dof)):
        pin.updateGeometryPlacements(uvms_robot.model, data, gm, gd, uvms_robot.full_configuration(q))
        want = np.array([m.homogeneous for m in gd.oMg])
        assert np.allclose(bp.placements(q), want, atol=1e-12)
        assert np.allclose(bp.placements(q, base), base @ want, atol=1e-12)
        bp.broadphase(q)
        for i, gobj in enumerate(gm.geometryObjects):
            geo = gobj.geometry
            geo.computeLocalAABB()
            lo, hi = np.asarray(geo.aabb_local.min_), np.asarray(geo.aabb_local.max_)
            corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
            world = corners @ want[i, :3, :3].T + want[i, :3, 3]
            assert np.all(np.abs(world - bp._c[i]) <= bp._h[i] + 1e-9)


def test_motion_checks_by_chunks_find_the_first_colliding_state(
    tank_checkers: tuple[CollisionChecker, CollisionChecker], uvms_robot: RobotModel
) -> None:
    """first_colliding (chunks through the box kernel) names the state the per-state reference
    finds first, and fcl's motion checks agree with coal's on random segments."""
    coal_c, fcl_c = tank_checkers
    loop = FclPairLoop(fcl_c)
    rng = np.random.default_rng(26)
    qa = rng.uniform(uvms_robot.lower, uvms_robot.upper, size=(40, uvms_robot.dof))
    qb = qa + rng.normal(0.0, 0.3, size=qa.shape)
    qb = np.clip(qb, uvms_robot.lower, uvms_robot.upper)
    free = 0
    for a, b in zip(qa, qb, strict=True):
        states = a[None, :] + (b - a)[None, :] * np.linspace(0.0, 1.0, 21)[:, None]
        ref = next((k for k, q in enumerate(states) if loop.in_collision(q)), None)
        assert fcl_c._fcl.first_colliding(states) == ref
        assert fcl_c.check_motion(a, b, 0.02) == coal_c.check_motion(a, b, 0.02)
        free += ref is None
    assert 0 < free < len(qa)


def test_pinocchio_placements_fallback_gives_the_same_verdicts(
    tank_checkers: tuple[CollisionChecker, CollisionChecker], uvms_robot: RobotModel
) -> None:
    """Without the compiled kinematics (robots with other joint types) pinocchio places the
    geometries: same placements, same verdicts, state by state and by chunks."""
    _, fcl_c = tank_checkers
    compiled = fcl_c._fcl
    fallback = FclBroadphase(fcl_c)
    fallback._fk = None
    qs = np.random.default_rng(27).uniform(uvms_robot.lower, uvms_robot.upper, size=(300, uvms_robot.dof))
    assert np.allclose(fallback.placements(qs[0]), compiled.placements(qs[0]), atol=1e-12)
    assert [fallback.in_collision(q) for q in qs] == [compiled.in_collision(q) for q in qs]
    assert fallback.first_colliding(qs) == compiled.first_colliding(qs)
