"""Batched certified motion checks (``ahmp_ompl.collision.motions``): OMPL's answers, fewer exact checks."""

from __future__ import annotations

import numpy as np

from ahmp_ompl.collision import CollisionOptions
from ahmp_ompl.collision.motions import PRECHECK_STATES, CertifiedMotions
from ahmp_ompl.scene import Obstacle, Pose
from ahmp_ompl.space import PlanningContext


def _motions(ctx, tank_goals, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:  # type: ignore[no-untyped-def]
    """The tank's goal pairs, goal-to-goal motions and random short and long motions from valid
    states (free and colliding ones)."""
    rng = np.random.default_rng(seed)
    robot = ctx.robot
    goals = tank_goals["goals"]
    a = [p[0] for p in tank_goals["pairs"]] + [goals[i] for i in range(len(goals)) for _ in range(2)]
    b = [p[1] for p in tank_goals["pairs"]] + [goals[(i + j + 1) % len(goals)] for i in range(len(goals))
                                               for j in range(2)]
    while len(a) < n:
        q = rng.uniform(robot.lower, robot.upper)
        if ctx.checker.in_collision(q):
            continue
        step = rng.normal(0.0, rng.choice([0.05, 0.3, 1.0]), size=robot.dof)
        a.append(q)
        b.append(np.clip(q + step, robot.lower, robot.upper))
    return np.array(a), np.array(b)


def _ompl(ctx, a: np.ndarray, b: np.ndarray) -> list[bool]:  # type: ignore[no-untyped-def]
    return [bool(ctx.si.checkMotion(ctx.state(x), ctx.state(y))) for x, y in zip(a, b, strict=True)]


def test_certified_motions_give_ompl_answers(uvms_context, tank_goals) -> None:  # type: ignore[no-untyped-def]
    """Before and after the certificate is loaded, every motion gets si.checkMotion's answer;
    with it, far fewer states go to the exact checker."""
    ctx = uvms_context
    a, b = _motions(ctx, tank_goals, 150, seed=3)
    expect = _ompl(ctx, a, b)
    assert 0 < sum(expect) < len(expect)  # free and colliding motions
    fresh = CertifiedMotions(ctx.checker, ctx.space)
    c0 = ctx.checker.checks
    assert fresh.valid(a, b).tolist() == expect  # not loaded: the exact checker decides every state
    exact_only = ctx.checker.checks - c0
    fresh.prepare()
    assert fresh.ready
    c0 = ctx.checker.checks
    assert fresh.valid(a, b).tolist() == expect
    assert ctx.checker.checks - c0 < exact_only / 2
    assert [fresh.motion_valid(x, y) for x, y in zip(a[:20], b[:20], strict=True)] == expect[:20]
    assert fresh.valid(np.zeros((0, ctx.dof)), np.zeros((0, ctx.dof))).shape == (0,)


def test_certified_motions_states_match_ompl_count(uvms_context) -> None:  # type: ignore[no-untyped-def]
    """The states of a motion are OMPL's validSegmentCount raised to the certified count."""
    ctx = uvms_context
    rng = np.random.default_rng(1)
    a = rng.uniform(ctx.robot.lower, ctx.robot.upper, size=(40, ctx.dof))
    b = rng.uniform(ctx.robot.lower, ctx.robot.upper, size=(40, ctx.dof))
    b[:5] = a[:5]  # zero-length motions check their end state once
    counts = ctx.motions.counts(a, b)
    for x, y, n in zip(a, b, counts, strict=True):
        ompl = int(ctx.space.validSegmentCount(ctx.state(x), ctx.state(y)))
        assert n == max(1, ompl, ctx.checker.certified_count(float(np.linalg.norm(y - x))))
    assert counts.min() >= 1 and PRECHECK_STATES >= 1


def test_certified_motions_follow_scene_changes(uvms_robot, fresh_tank_scene, uvms_home, uvms_srdf,
                                                tank_goals) -> None:  # type: ignore[no-untyped-def]
    """A scene change makes the certificate stale: the next batch rebuilds it, and a motion
    through a new obstacle is refused."""
    ctx = PlanningContext(uvms_robot, fresh_tank_scene, collision=CollisionOptions(srdf=uvms_srdf),
                          reference=uvms_home)
    ctx.motions.prepare()
    a, b = _motions(ctx, tank_goals, 80, seed=8)
    free = np.flatnonzero(ctx.motions.valid(a, b))
    assert free.size
    # a sphere around the arm's last link at the midpoint of the longest free motion
    e = int(free[np.argmax(np.linalg.norm(b[free] - a[free], axis=1))])
    mid = 0.5 * (a[e] + b[e])
    root = fresh_tank_scene.robot_pose.matrix()
    tip = root[:3, :3] @ ctx.robot.link_position(mid, ctx.robot.link_names[-1]) + root[:3, 3]
    fresh_tank_scene.add(Obstacle(name="probe", type="sphere", radius=0.05, pose=Pose(tuple(float(x) for x in tip))))
    expect = _ompl(ctx, a, b)
    assert not ctx.motions.ready  # stale until the next batch
    assert ctx.motions.valid(a, b).tolist() == expect
    assert ctx.motions.ready
    assert not expect[e]


def test_a_certificate_that_fails_to_build_leaves_exact_checks(uvms_context, tank_goals, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """If the certificate cannot be built, every state goes to the exact checker: same answers."""
    from ahmp_ompl.collision import certificate

    def broken(checker):  # type: ignore[no-untyped-def]
        raise RuntimeError("no certificate")

    monkeypatch.setattr(certificate.FreeSpaceCertificate, "build", staticmethod(broken))
    ctx = uvms_context
    a, b = _motions(ctx, tank_goals, 40, seed=11)
    fresh = CertifiedMotions(ctx.checker, ctx.space)
    fresh.prepare()
    assert not fresh.ready
    assert fresh.valid(a, b).tolist() == _ompl(ctx, a, b)


def test_ahmp_answers_the_same_with_and_without_certified_motions(uvms_context, tank_goals) -> None:  # type: ignore[no-untyped-def]
    """AHMP on one roadmap gives the same sources, paths and costs whether its motions go through
    the batched certified checks or through si.checkMotion."""
    from ahmp_ompl.ahmp import AHMP, AHMPOptions

    ctx = uvms_context
    ctx.motions.prepare()
    # shortening runs only through certified checks (it is off where motions are discrete): compare searches
    opts = AHMPOptions(max_samples=400, seed=2, connect_k=5, shorten=False)
    fast = AHMP(ctx.si, opts, context=ctx)
    roadmap = fast.ensure_roadmap()
    plain = AHMP(ctx.si, opts, context=ctx)
    plain.use_roadmap(roadmap)
    plain._motions = None  # si.checkMotion for every motion
    goals = tank_goals["goals"]
    seq = [tank_goals["home"], *goals[:5], *goals[:5], goals[0] + 0.05]
    answered = 0
    for s, g in zip(seq[:-1], seq[1:], strict=True):
        r1, r2 = fast.query(s, g), plain.query(s, g)
        assert (r1.status, r1.source) == (r2.status, r2.source)
        if r1.path is not None and r2.path is not None:
            np.testing.assert_array_equal(r1.path, r2.path)
            assert r1.cost == r2.cost
            answered += 1
    assert answered >= 8
    assert {r.source.value for r in fast.history if r.source is not None} == {"direct", "search", "reuse", "highway"}


def test_endpoint_margins_are_kept_per_certificate_and_answers_stay_ompl(uvms_robot, fresh_tank_scene, uvms_home,
                                                                         uvms_srdf, tank_goals,
                                                                         monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """Motion endpoints' pair margins are computed once per certificate (a second batch over the
    same endpoints computes none), the answers stay si.checkMotion's, and after an obstacle is
    placed at an endpoint the kept margins are not used: the motion into it is refused."""
    from ahmp_ompl.collision import certificate

    ctx = PlanningContext(uvms_robot, fresh_tank_scene, collision=CollisionOptions(srdf=uvms_srdf),
                          reference=uvms_home)
    ctx.motions.prepare()
    a, b = _motions(ctx, tank_goals, 60, seed=5)
    rows: list[int] = []
    real = certificate.FreeSpaceCertificate.margins

    def counted(self, qs, want=None):  # type: ignore[no-untyped-def]
        rows.append(len(np.atleast_2d(qs)))
        return real(self, qs, want)

    monkeypatch.setattr(certificate.FreeSpaceCertificate, "margins", counted)
    expect = _ompl(ctx, a, b)
    assert ctx.motions.valid(a, b).tolist() == expect
    assert sum(rows) > 0
    rows.clear()
    assert ctx.motions.valid(a, b).tolist() == expect
    assert [ctx.motions.motion_valid(x, y) for x, y in zip(b[:10], a[:10], strict=True)] == _ompl(ctx, b[:10], a[:10])
    assert sum(rows) == 0  # every endpoint's margins were kept
    free = np.flatnonzero(ctx.motions.valid(a, b))
    e = int(free[0])
    root = fresh_tank_scene.robot_pose.matrix()
    tip = root[:3, :3] @ ctx.robot.link_position(b[e], ctx.robot.link_names[-1]) + root[:3, 3]
    fresh_tank_scene.add(Obstacle(name="probe", type="sphere", radius=0.05, pose=Pose(tuple(float(x) for x in tip))))
    assert not bool(ctx.si.checkMotion(ctx.state(a[e]), ctx.state(b[e])))
    assert not ctx.motions.motion_valid(a[e], b[e])
    assert ctx.motions.valid(a, b).tolist() == _ompl(ctx, a, b)


def test_certificate_after_a_scene_change_reuses_the_robot_speed_rows(uvms_robot, fresh_tank_scene, uvms_home,
                                                                     uvms_srdf, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """The speed bounds of the certificate depend on the robot only: a scene change rebuilds the
    certificate without recomputing them, and it equals one built from scratch."""
    from ahmp_ompl.collision import certificate

    ctx = PlanningContext(uvms_robot, fresh_tank_scene, collision=CollisionOptions(srdf=uvms_srdf),
                          reference=uvms_home)
    ctx.motions.prepare()
    calls = [0]
    real = certificate._symmetric_about  # the speed rows' symmetry tests: most of their cost

    def counted(*args, **kwargs):  # type: ignore[no-untyped-def]
        calls[0] += 1
        return real(*args, **kwargs)

    monkeypatch.setattr(certificate, "_symmetric_about", counted)
    fresh_tank_scene.add(Obstacle(name="probe", type="sphere", radius=0.05, pose=Pose((1.2, -1.0, -0.8))))
    rebuilt = ctx.motions.build()
    assert rebuilt is not None and calls[0] == 0
    certificate._SPEED_ROWS.clear()
    scratch = certificate.FreeSpaceCertificate.build(ctx.checker)
    assert scratch is not None and calls[0] > 0
    for name in ("sp_r", "pp_r", "sp_g", "sp_o", "o_pos"):
        assert np.array_equal(getattr(rebuilt._m, name), getattr(scratch._m, name)), name
