"""The batched motion validator used during roadmap construction."""

from __future__ import annotations

import numpy as np

from ahmp_ompl.collision.rule import bisection_order as _bisection_order
from ahmp_ompl.roadmap import RoadmapOptions, build_roadmap


def test_bisection_order_covers_each_step_once() -> None:
    """The check order visits 1..n exactly once, the end state first."""
    for n in (1, 2, 3, 7, 64, 101):
        order = _bisection_order(n)
        assert order[0] == n
        assert sorted(order) == list(range(1, n + 1))


def test_segment_free_agrees_with_ompl_check_motion(uvms_context, tank_goals) -> None:  # type: ignore[no-untyped-def]
    """segment_free at OMPL's segment count gives OMPL's checkMotion answer on random motions."""
    ctx = uvms_context
    rng = np.random.default_rng(5)
    robot = ctx.robot
    agree = 0
    pairs = [(np.asarray(a), np.asarray(b)) for a, b in tank_goals["pairs"]]
    while len(pairs) < 60:
        a = rng.uniform(robot.lower, robot.upper)
        b = a + rng.normal(0.0, 0.5, size=robot.dof)
        b = np.clip(b, robot.lower, robot.upper)
        if not ctx.checker.in_collision(a):
            pairs.append((a, b))
    for a, b in pairs:
        sa, sb = ctx.state(a), ctx.state(b)
        n = max(1, int(ctx.space.validSegmentCount(sa, sb)))
        assert ctx.checker.segment_free(a, b, n) == bool(ctx.si.checkMotion(sa, sb))
        agree += 1
    assert agree == len(pairs)


def test_batched_roadmap_equals_plain_roadmap(uvms_robot, _shared_tank_scene, uvms_home) -> None:  # type: ignore[no-untyped-def]
    """A roadmap grown with the batched validator equals one grown with OMPL's own, and the
    previous validator is restored afterwards."""
    from ahmp_ompl.space import PlanningContext

    arrays = []
    for batched in (False, True):
        ctx = PlanningContext(uvms_robot, _shared_tank_scene, reference=uvms_home)
        before = ctx.si.getMotionValidator()
        if batched:
            with ctx.batched_motion_validation():
                rm, _ = build_roadmap(ctx.si, RoadmapOptions(max_samples=300, seed=4))
            assert type(ctx.si.getMotionValidator()) is type(before)
        else:
            rm, _ = build_roadmap(ctx.si, RoadmapOptions(max_samples=300, seed=4))
        arrays.append(rm.to_arrays())
    for key in arrays[0]:
        np.testing.assert_array_equal(arrays[0][key], arrays[1][key])
