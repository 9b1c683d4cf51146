"""The collision check the simulator relies on: the robot with a displaced floating base
(CollisionChecker.in_collision_displaced), against the other backend and a moved scene."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from ahmp_ompl.collision import CollisionChecker
from ahmp_ompl.errors import OptionsError
from ahmp_ompl.resources import data_dir
from ahmp_ompl.scene import Pose, Scene
from ahmp_ompl.sim import base_transform
from ahmp_ompl.space import load_problem

GAP_SCENE = data_dir() / "scenes" / "gap.yaml"


@pytest.fixture(scope="module")
def checkers() -> tuple[CollisionChecker, CollisionChecker, np.ndarray]:
    """The exact coal checker of the gap scene, the same on fcl, and 200 free configurations."""
    problem = load_problem(scene=GAP_SCENE)
    coal = problem.context.exact_checker
    fcl = CollisionChecker(problem.context.robot, problem.context.scene, replace(coal.options, backend="fcl"),
                           reference=coal.reference)
    robot = problem.context.robot
    rng = np.random.default_rng(3)
    qs = [q for q in robot.lower + rng.random((600, robot.dof)) * (robot.upper - robot.lower)
          if not coal.in_collision(q)]
    return coal, fcl, np.array(qs[:200])


def test_identity_displacement_is_the_plain_check(checkers):
    """With no displacement the answer is in_collision's, on both backends."""
    coal, fcl, qs = checkers
    eye = np.eye(4)
    for q in qs[:80]:
        assert coal.in_collision_displaced(q, eye) is False
        assert fcl.in_collision_displaced(q, eye) is False


def test_backends_agree_and_match_a_moved_robot(checkers):
    """coal (obstacles moved by the inverse) and fcl (robot moved) agree on random displacements,
    and both agree with a checker whose scene places the robot at the displaced pose; some of the
    displaced configurations do collide (the test can fail)."""
    coal, fcl, qs = checkers
    rng = np.random.default_rng(8)
    hits = 0
    for k, q in enumerate(qs):
        err = rng.normal(size=4) * [0.1, 0.1, 0.05, 0.1]
        base = base_transform(err)
        a = coal.in_collision_displaced(q, base)
        assert a == fcl.in_collision_displaced(q, base), f"backends disagree at sample {k}"
        if k < 40:
            scene = Scene.from_yaml(GAP_SCENE)
            scene.set_robot_pose(Pose(xyz=tuple(float(x) for x in err[:3]), rpy=(0.0, 0.0, float(err[3]))))
            moved = CollisionChecker(coal.robot, scene, coal.options, reference=coal.reference)
            assert a == moved.in_collision(q)
        hits += a
    assert 5 <= hits < len(qs)
    assert not coal.in_collision(qs[0])  # the planning model was not moved


def test_bad_transform_is_refused(checkers):
    """A base that is not a finite 4x4 transform raises OptionsError."""
    coal, _, qs = checkers
    with pytest.raises(OptionsError, match="4x4"):
        coal.in_collision_displaced(qs[0], np.eye(3))
