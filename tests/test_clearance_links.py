"""Clearance over a subset of links, and the links below a joint."""

from __future__ import annotations

import numpy as np
import pytest

from ahmp_ompl.collision import CollisionChecker, CollisionOptions
from ahmp_ompl.errors import UnknownNameError


def test_links_moved_by_the_first_arm_joint(uvms_robot) -> None:  # type: ignore[no-untyped-def]
    """The links below axis_e are the arm's, without the vehicle or its mount."""
    arm = uvms_robot.links_moved_by("axis_e")
    assert arm[0] == "m2_1_1_link"
    assert {"m2_joint_link", "m1_link", "tcp"} <= set(arm)
    assert "vehicle_base_link" not in arm and "m3_inline_link" not in arm
    with pytest.raises(UnknownNameError):
        uvms_robot.links_moved_by("no_such_joint")


def test_clearance_of_a_link_subset_is_the_min_over_those_links(uvms_robot, _shared_tank_scene, uvms_home) -> None:  # type: ignore[no-untyped-def]
    """Subset clearance is >= the full clearance, equals it for all links, and the two backends
    agree on it."""
    arm = uvms_robot.links_moved_by("axis_e")
    coal_c = CollisionChecker(uvms_robot, _shared_tank_scene, CollisionOptions().exact(), reference=uvms_home)
    fcl_c = CollisionChecker(uvms_robot, _shared_tank_scene, CollisionOptions(backend="fcl").exact(), reference=uvms_home)
    rng = np.random.default_rng(3)
    for _ in range(40):
        q = rng.uniform(uvms_robot.lower, uvms_robot.upper)
        full = coal_c.clearance(q)
        sub = coal_c.clearance(q, arm)
        assert sub >= full - 1e-12
        assert coal_c.clearance(q, uvms_robot.link_names) == pytest.approx(full)
        if sub > 1e-3:
            assert fcl_c.clearance(q, arm) == pytest.approx(sub, abs=1e-3)
    with pytest.raises(UnknownNameError):
        coal_c.clearance(uvms_home, ["nope"])


def test_padding_inflates_obstacles(uvms_robot, _shared_tank_scene, uvms_home) -> None:  # type: ignore[no-untyped-def]
    """A padded checker reports a clearance smaller by the padding (up to sqrt(3) of it where
    the nearest feature is a box corner), in both backends."""
    for backend in ("coal", "fcl"):
        exact = CollisionChecker(uvms_robot, _shared_tank_scene, CollisionOptions(backend=backend).exact(), reference=uvms_home)
        padded = CollisionChecker(
            uvms_robot, _shared_tank_scene, CollisionOptions(backend=backend, padding=0.01, self_padding=0.0), reference=uvms_home
        )
        c0, c1 = exact.clearance(uvms_home), padded.clearance(uvms_home)
        assert 0.01 - 1e-4 <= c0 - c1 <= 0.01 * np.sqrt(3) + 1e-4
