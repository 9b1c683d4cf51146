"""Collision checking: the coal and python-fcl backends agree, the tank's known queries, scene
changes picked up through the version counter, and the self-collision pair filter."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ahmp_ompl.collision import CollisionChecker, CollisionOptions
from ahmp_ompl.errors import InputError, OptionsError, UnknownNameError
from ahmp_ompl.robot import RobotModel
from ahmp_ompl.scene import Obstacle, Pose, Scene

#: Random configurations on which the two backends must give the same yes/no answer.
N_AGREE = 1000

#: Configurations compared for clearance, and the agreement demanded (m).
N_CLEARANCE = 200
N_CLEARANCE_MESH = 60
CLEARANCE_TOL = 1e-3

#: Step (rad / m) for straight-segment checks of the tank_goals pairs.
SEGMENT_STEP = 0.01

#: A small cell for the UR5 (base at the origin): a floor just under the base, a box, a ball and a
#: post inside its 0.85 m reach.
UR5_CELL = {
    "name": "ur5_cell",
    "obstacles": [
        {
            "name": "floor",
            "type": "box",
            "size": [2.0, 2.0, 0.1],
            "pose": {"xyz": [0.0, 0.0, -0.07]},
        },
        {"name": "crate", "type": "box", "size": [0.2, 0.2, 0.2], "pose": {"xyz": [0.4, 0.2, 0.3]}},
        {"name": "ball", "type": "sphere", "radius": 0.1, "pose": {"xyz": [-0.3, -0.3, 0.5]}},
        {
            "name": "post",
            "type": "cylinder",
            "radius": 0.05,
            "length": 0.8,
            "pose": {"xyz": [0.0, 0.5, 0.4]},
        },
    ],
}


def _samples(robot: RobotModel, n: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(robot.lower, robot.upper, size=(n, robot.dof))


def _assert_backends_agree(
    coal_c: CollisionChecker, fcl_c: CollisionChecker, qs: np.ndarray
) -> np.ndarray:
    a = np.array([coal_c.in_collision(q) for q in qs])
    b = np.array([fcl_c.in_collision(q) for q in qs])
    bad = np.flatnonzero(a != b)
    assert bad.size == 0, (
        f"backends disagree on {bad.size} of {len(qs)}, e.g. q = {qs[bad[0]].tolist()}"
    )
    return a


def _assert_clearance_agrees(
    coal_c: CollisionChecker, fcl_c: CollisionChecker, qs: np.ndarray
) -> int:
    compared = 0
    for q in qs:
        dc, df = coal_c.clearance(q), fcl_c.clearance(q)
        if dc > 0 and df > 0:
            assert dc == pytest.approx(df, abs=CLEARANCE_TOL), f"q = {q.tolist()}"
            compared += 1
    return compared


@pytest.fixture(scope="module")
def uvms_checkers(
    uvms_robot: RobotModel, _shared_tank_scene: Scene, uvms_home: np.ndarray, uvms_srdf: Path
):
    """(coal, fcl) checkers of the UVMS in the shared tank."""
    return tuple(
        CollisionChecker(
            uvms_robot,
            _shared_tank_scene,
            CollisionOptions(backend=b, srdf=uvms_srdf),
            reference=uvms_home,
        )
        for b in ("coal", "fcl")
    )


@pytest.fixture(scope="module")
def ur5_checkers(ur5_robot: RobotModel):
    """(coal, fcl) checkers of the UR5 (STL meshes) in UR5_CELL."""
    scene = Scene.from_dict(UR5_CELL)
    return tuple(
        CollisionChecker(ur5_robot, scene, CollisionOptions(backend=b)) for b in ("coal", "fcl")
    )


# ---------------------------------------------------------------------------- backends agree
def test_backends_agree_on_uvms_in_tank(
    uvms_checkers: tuple[CollisionChecker, CollisionChecker], uvms_robot: RobotModel
) -> None:
    """coal and fcl give the same answer on 1,000 seeded random UVMS configurations in the tank."""
    hits = _assert_backends_agree(*uvms_checkers, _samples(uvms_robot, N_AGREE, seed=11))
    # the sample exercises both answers (about 31 % of random configurations collide)
    assert 0.15 * N_AGREE < hits.sum() < 0.5 * N_AGREE


def test_backends_agree_on_ur5_with_meshes(
    ur5_checkers: tuple[CollisionChecker, CollisionChecker], ur5_robot: RobotModel
) -> None:
    """coal and fcl agree on 1,000 seeded random configurations of the mesh UR5 in a small cell."""
    coal_c, fcl_c = ur5_checkers
    assert len(coal_c.scene_pairs) > 0 and len(coal_c.self_pairs) > 0
    hits = _assert_backends_agree(coal_c, fcl_c, _samples(ur5_robot, N_AGREE, seed=12))
    assert 0 < hits.sum() < N_AGREE


def test_clearance_agrees_on_uvms(
    uvms_checkers: tuple[CollisionChecker, CollisionChecker], uvms_robot: RobotModel
) -> None:
    """Where both backends report positive clearance on the UVMS, they agree within 1 mm."""
    compared = _assert_clearance_agrees(*uvms_checkers, _samples(uvms_robot, N_CLEARANCE, seed=13))
    assert compared > N_CLEARANCE // 2


def test_clearance_agrees_on_ur5_meshes(
    ur5_checkers: tuple[CollisionChecker, CollisionChecker], ur5_robot: RobotModel
) -> None:
    """Where both backends report positive clearance on the mesh UR5, they agree within 1 mm."""
    compared = _assert_clearance_agrees(
        *ur5_checkers, _samples(ur5_robot, N_CLEARANCE_MESH, seed=14)
    )
    assert compared > 10


def test_clearance_is_a_distance(
    uvms_checkers: tuple[CollisionChecker, CollisionChecker],
    uvms_home: np.ndarray,
    uvms_robot: RobotModel,
) -> None:
    """Clearance is positive at home, no more than the tcp's height above the floor, and inf without obstacles."""
    coal_c, _ = uvms_checkers
    d = coal_c.clearance(uvms_home)
    assert 0.0 < d <= uvms_robot.link_position(uvms_home, "tcp")[2]
    assert CollisionChecker(uvms_robot, None, reference=uvms_home).clearance(uvms_home) == float(
        "inf"
    )


# ---------------------------------------------------------------------------- known queries
@pytest.mark.parametrize("backend", ["coal", "fcl"])
def test_home_is_collision_free(
    uvms_checkers: tuple[CollisionChecker, CollisionChecker], uvms_home: np.ndarray, backend: str
) -> None:
    """The SRDF home pose is free in the tank with either backend."""
    checker = dict(zip(("coal", "fcl"), uvms_checkers, strict=True))[backend]
    assert checker.backend == backend
    assert not checker.in_collision(uvms_home)
    assert checker.is_valid(uvms_home)
    assert checker.colliding_pairs(uvms_home) == []


def test_tank_goals_are_free(
    uvms_checkers: tuple[CollisionChecker, CollisionChecker], tank_goals: dict[str, Any]
) -> None:
    """Every shipped goal is within limits and collision-free with both backends."""
    for checker in uvms_checkers:
        for g in tank_goals["goals"]:
            assert checker.is_valid(g), g.tolist()


@pytest.mark.parametrize("k", range(7))
def test_tank_goal_pairs_collide_on_the_straight_segment(
    uvms_checkers: tuple[CollisionChecker, CollisionChecker], tank_goals: dict[str, Any], k: int
) -> None:
    """Each pair's endpoints are free, its straight segment is not, and it hits the pipe or the block."""
    coal_c, fcl_c = uvms_checkers
    q0, q1 = tank_goals["pairs"][k]
    for checker in (coal_c, fcl_c):
        assert not checker.in_collision(q0) and not checker.in_collision(q1)
        assert not checker.check_motion(q0, q1, SEGMENT_STEP)
    n = int(np.ceil(np.linalg.norm(q1 - q0) / SEGMENT_STEP))
    hit = next(
        q0 + (q1 - q0) * (i / n)
        for i in range(n + 1)
        if coal_c.in_collision(q0 + (q1 - q0) * (i / n))
    )
    others = {b for _a, b in coal_c.colliding_pairs(hit)}
    assert others & {"pipe", "block"}, others


def test_check_motion_and_first_invalid_segment(
    uvms_checkers: tuple[CollisionChecker, CollisionChecker],
    tank_goals: dict[str, Any],
    uvms_home: np.ndarray,
) -> None:
    """A free path passes; inserting a colliding pair's segment is reported at its index."""
    coal_c, _ = uvms_checkers
    q0, q1 = tank_goals["pairs"][0]
    assert coal_c.check_motion(uvms_home, uvms_home, SEGMENT_STEP)
    assert coal_c.first_invalid_segment(np.array([uvms_home]), SEGMENT_STEP) is None
    path = np.array([uvms_home, uvms_home + np.array([0.05, 0, 0, 0, 0]), q0, q1])
    assert np.allclose(q0, uvms_home)
    assert coal_c.first_invalid_segment(path, SEGMENT_STEP) == 2


# ---------------------------------------------------------------------------- scene changes
@pytest.mark.parametrize("backend", ["coal", "fcl"])
def test_scene_change_is_picked_up_without_rebuilding(
    fresh_tank_scene: Scene, uvms_robot: RobotModel, uvms_home: np.ndarray, backend: str
) -> None:
    """A box added at home's tcp makes home collide on the same checker; moved or removed, it is free again."""
    scene = fresh_tank_scene
    checker = CollisionChecker(
        uvms_robot, scene, CollisionOptions(backend=backend), reference=uvms_home
    )
    assert not checker.in_collision(uvms_home)
    tcp_world = uvms_robot.link_position(uvms_home, "tcp")  # robot_pose is the identity in the tank
    version = scene.version
    scene.add(Obstacle("probe", "box", Pose(tuple(tcp_world)), size=(0.05, 0.05, 0.05)))  # type: ignore[arg-type]
    assert scene.version == version + 1
    assert checker.in_collision(uvms_home)
    assert any(other == "probe" for _link, other in checker.colliding_pairs(uvms_home))
    scene.move("probe", Pose((0.0, 0.0, 2.3)))  # near the water surface, far above the vehicle
    assert not checker.in_collision(uvms_home)
    scene.move("probe", Pose(tuple(tcp_world)))  # type: ignore[arg-type]
    assert checker.in_collision(uvms_home)
    scene.remove("probe")
    assert not checker.in_collision(uvms_home)


def test_robot_pose_change_is_picked_up(
    fresh_tank_scene: Scene, uvms_robot: RobotModel, uvms_home: np.ndarray
) -> None:
    """Lowering the robot's root by a metre drives home into the floor region, seen by the same checker."""
    checker = CollisionChecker(uvms_robot, fresh_tank_scene, reference=uvms_home)
    assert not checker.in_collision(uvms_home)
    fresh_tank_scene.set_robot_pose(Pose((0.0, 0.0, -1.0)))
    assert checker.in_collision(uvms_home)
    assert any(other == "floor" for _link, other in checker.colliding_pairs(uvms_home))


# ---------------------------------------------------------------------------- self pairs
def _urdf_adjacent(robot: RobotModel) -> set[frozenset[str]]:
    return {frozenset((j.parent, j.child)) for j in robot.joints.values()}


def _link_pairs(checker: CollisionChecker) -> set[frozenset[str]]:
    return {frozenset((checker._name(i), checker._name(j))) for i, j in checker.self_pairs}


@pytest.mark.parametrize("robot_fixture", ["uvms_robot", "ur5_robot"])
def test_self_pairs_exclude_adjacent_links(
    robot_fixture: str, request: pytest.FixtureRequest
) -> None:
    """No self-collision pair joins two links connected by a URDF joint or on one rigid body."""
    robot: RobotModel = request.getfixturevalue(robot_fixture)
    checker = CollisionChecker(robot, None, CollisionOptions(self_pairs="all_non_adjacent"))
    gm, model = robot.collision_model, robot.model
    assert checker.self_pairs, "the robot has non-adjacent link pairs to check"
    adjacent = _urdf_adjacent(robot)
    for i, j in checker.self_pairs:
        ji, jj = gm.geometryObjects[i].parentJoint, gm.geometryObjects[j].parentJoint
        assert ji != jj and model.parents[ji] != jj and model.parents[jj] != ji
        assert frozenset((checker._name(i), checker._name(j))) not in adjacent


def test_uvms_self_pairs_by_name(uvms_robot: RobotModel, uvms_home: np.ndarray) -> None:
    """The hull is checked against the forearm and jaws but never against the arm's first link."""
    pairs = _link_pairs(CollisionChecker(uvms_robot, None, reference=uvms_home))
    assert frozenset(("vehicle_base_link", "m1_link")) in pairs
    assert frozenset(("vehicle_base_link", "rs1_130_link")) in pairs
    assert frozenset(("m3_inline_link", "m2_1_1_link")) not in pairs  # joined by axis_e
    assert frozenset(("m1_link", "jaws_base_link")) not in pairs  # one rigid body
    assert not CollisionChecker(uvms_robot, None, CollisionOptions(self_collision=False)).self_pairs


def _only_pair_collision(
    checker: CollisionChecker, robot: RobotModel, pair: tuple[str, str]
) -> np.ndarray:
    """A seeded random configuration in which ``pair`` is the only colliding pair."""
    for q in _samples(robot, 4000, seed=21):
        hits = checker.colliding_pairs(q)
        if hits and all(frozenset(h) == frozenset(pair) for h in hits):
            return q
    raise AssertionError(f"no configuration found where only {pair} collides")


def test_srdf_disable_list_is_honoured(
    tmp_path: Path, uvms_robot: RobotModel, uvms_home: np.ndarray
) -> None:
    """A pair named in an SRDF <disable_collisions> is dropped and no longer reported as colliding."""
    pair = ("vehicle_base_link", "m2_joint_link")
    srdf = tmp_path / "uvms.srdf"
    srdf.write_text(
        f'<robot name="uvms"><disable_collisions link1="{pair[0]}" link2="{pair[1]}" reason="Test"/></robot>'
    )
    plain = CollisionChecker(uvms_robot, None, reference=uvms_home)
    for backend in ("coal", "fcl"):
        filtered = CollisionChecker(
            uvms_robot, None, CollisionOptions(backend=backend, srdf=srdf), reference=uvms_home
        )
        assert frozenset(pair) in _link_pairs(plain)
        assert _link_pairs(filtered) == _link_pairs(plain) - {frozenset(pair)}
        q = _only_pair_collision(plain, uvms_robot, pair)
        assert plain.in_collision(q) and not filtered.in_collision(q)
    via_option = CollisionChecker(
        uvms_robot, None, CollisionOptions(disabled_pairs=(pair,)), reference=uvms_home
    )
    assert _link_pairs(via_option) == _link_pairs(filtered)


def test_pair_filter_option_errors(tmp_path: Path, uvms_robot: RobotModel) -> None:
    """Unknown links, malformed pairs, a missing or broken SRDF and unknown backends are errors."""
    with pytest.raises(UnknownNameError, match="hull"):
        CollisionChecker(uvms_robot, None, CollisionOptions(disabled_pairs=(("hull", "m1_link"),)))
    with pytest.raises(OptionsError, match="two links"):
        CollisionOptions(disabled_pairs=(("m1_link",),))  # type: ignore[arg-type]
    with pytest.raises(OptionsError, match="not found"):
        CollisionOptions(srdf=tmp_path / "none.srdf")
    broken = tmp_path / "broken.srdf"
    broken.write_text("<robot><disable_collisions")
    with pytest.raises(InputError, match="not valid XML"):
        CollisionChecker(uvms_robot, None, CollisionOptions(srdf=broken))
    with pytest.raises(OptionsError, match="coal, fcl"):
        CollisionOptions(backend="bullet")  # type: ignore[arg-type]
