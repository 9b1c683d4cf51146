"""The motion rule (:mod:`ahmp_ompl.collision.rule`): the one code that turns a motion into the
checked states, held to OMPL's ``si.checkMotion`` and read by every motion check."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
from ompl import base as ob

from ahmp_ompl.collision.rule import (
    COUNT_EPSILON,
    MotionRule,
    bisection_order,
    bisection_prefix,
    certified_count,
)

ROOT = Path(__file__).resolve().parents[1]


def _ompl_checked_states(space: ob.StateSpace, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The states OMPL's default motion validator checks on ``a -> b``, in its order."""
    seen: list[list[float]] = []
    dof = len(a)

    def valid(s: ob.State) -> bool:
        seen.append([s[i] for i in range(dof)])
        return True

    si = ob.SpaceInformation(space)
    si.setStateValidityChecker(valid)
    si.setup()
    sa, sb = space.allocState(), space.allocState()
    for i in range(dof):
        sa[i], sb[i] = float(a[i]), float(b[i])
    assert si.checkMotion(sa, sb)
    return np.asarray(seen, dtype=float).reshape(-1, dof)


def test_rule_states_equal_ompl_check_motion_states(uvms_context) -> None:  # type: ignore[no-untyped-def]
    """On random motions of the UVMS space the rule's states are OMPL's checkMotion states, bit
    for bit and in the same order, at the context's resolution (certified step included)."""
    ctx = uvms_context
    robot = ctx.robot
    rng = np.random.default_rng(11)
    rule = ctx.motion_rule
    assert rule.cert_step > 0.0 and rule.longest <= rule.cert_step * (1 + 1e-12)
    for _ in range(40):
        a = rng.uniform(robot.lower, robot.upper)
        b = np.clip(a + rng.normal(0.0, 0.4, size=robot.dof), robot.lower, robot.upper)
        np.testing.assert_array_equal(rule.states(a, b), _ompl_checked_states(ctx.space, a, b))
        n = int(ctx.space.validSegmentCount(ctx.state(a), ctx.state(b)))
        assert rule.count(float(np.linalg.norm(b - a))) == max(1, n)
    np.testing.assert_array_equal(rule.states(a, a), a[None, :])  # a zero-length motion: its end state


def test_rule_counts_match_count_and_raise_to_the_certified_step() -> None:
    """The vectorised counts equal the per-motion count; a coarse space count is raised to the
    certified one, a motion exactly k certified steps long needs k steps (the epsilon)."""
    rng = np.random.default_rng(3)
    rule = MotionRule(longest=0.05, factor=1, cert_step=0.01)
    a = rng.normal(size=(50, 5))
    b = a + rng.normal(scale=0.2, size=(50, 5))
    counts = rule.counts(a, b)
    assert counts.tolist() == [rule.count(float(np.sqrt(np.sum((y - x) ** 2)))) for x, y in zip(a, b, strict=True)]
    assert rule.count(0.1) == 10 and certified_count(0.03 * (1 + COUNT_EPSILON / 10), 0.01) == 3
    assert MotionRule(longest=0.05, factor=2).count(0.1) == 4  # OMPL's factor, no certified step
    states = rule.states(a[0], b[0])
    assert len(states) == counts[0]
    np.testing.assert_array_equal(states[0], a[0] + (b[0] - a[0]))  # the end state first
    assert len(rule.states(a[0], b[0], n=1)) == counts[0]  # a given count is raised, never lowered


def test_check_motion_checks_the_start_and_the_rule_states(uvms_context) -> None:  # type: ignore[no-untyped-def]
    """``check_motion`` checks the start and the rule's states at its resolution (the certified
    step when finer), the same set the old both-ends loop checked."""
    checker = uvms_context.checker
    seen: list[np.ndarray] = []
    robot = uvms_context.robot
    rng = np.random.default_rng(2)
    a = rng.uniform(robot.lower, robot.upper)
    b = np.clip(a + 0.3, robot.lower, robot.upper)
    original = checker.in_collision
    try:
        checker.in_collision = lambda q: seen.append(np.array(q)) or False  # type: ignore[method-assign]
        assert checker.check_motion(a, b, 0.02)
    finally:
        del checker.in_collision
    assert checker.in_collision == original
    n = max(1, int(np.ceil(np.linalg.norm(b - a) / 0.02)), checker.certified_count(float(np.linalg.norm(b - a))))
    expected = {tuple(a + (k / n) * (b - a)) for k in range(n + 1)}
    assert {tuple(q) for q in seen} == expected and len(seen) == n + 1
    assert len(bisection_order(n)) == n


def test_one_place_computes_a_motions_states() -> None:
    """Only the rule turns a motion into checked states: no other module of the checking code
    (collision/, roadmap/, space.py) interpolates ``q0 + (k / n) * d``, reads OMPL's segment count
    or repeats the certified count's epsilon."""
    pattern = r"\(k / n\)|\(j / n\)|step - 1e-9|validSegmentCount\(|getValidSegmentCountFactor\(\)\)"
    out = subprocess.run(["grep", "-rnE", pattern, "ahmp_ompl/collision", "ahmp_ompl/roadmap", "ahmp_ompl/space.py",
                          "--include=*.py"], capture_output=True, text=True, cwd=ROOT).stdout.splitlines()
    assert [line for line in out if not line.startswith("ahmp_ompl/collision/rule.py")] == []


def test_bisection_prefix_is_the_start_of_the_bisection_order() -> None:
    """bisection_prefix(n, k) gives the first k states of bisection_order(n) (all of them when k >= n)."""
    for n in range(1, 300):
        for k in (0, 1, 2, 5, 9, n, n + 3):
            assert bisection_prefix(n, k) == bisection_order(n)[:k], (n, k)
