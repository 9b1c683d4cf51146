"""The certificate's compiled clearance lower bound: below the exact clearance of both backends,
capped clearances identical with and without it, an inflated bound is caught, and the AHMP
planner answers identically with and without it."""

from __future__ import annotations

import numpy as np
import pytest

from ahmp_ompl.ahmp.cost import ClearanceOracle
from ahmp_ompl.collision import CollisionChecker, CollisionOptions
from ahmp_ompl.collision.certificate import ClearanceBound, FreeSpaceCertificate
from ahmp_ompl.planner import AHMP, AHMPOptions
from ahmp_ompl.space import PlanningContext
from ahmp_ompl.world import WorldCached

CAP = 0.14  # about the planner's clearance cap (cost.clearance_cap of the default network)


def _checker(robot, scene, home, backend: str, padding: float):  # type: ignore[no-untyped-def]
    return CollisionChecker(robot, scene, CollisionOptions(backend=backend, padding=padding, self_padding=0.0),
                            reference=home)


def _samples(robot, n: int, seed: int) -> np.ndarray:  # type: ignore[no-untyped-def]
    """Random configurations plus, for each random pair, the configurations along the motion
    between them: many near obstacles (clearance below the cap) and many far."""
    rng = np.random.default_rng(seed)
    a = rng.uniform(robot.lower, robot.upper, (n, robot.dof))
    b = rng.uniform(robot.lower, robot.upper, (n, robot.dof))
    ts = np.linspace(0.0, 1.0, 6)
    return (a[:, None] + (b - a)[:, None] * ts[None, :, None]).reshape(-1, robot.dof)


def _violations(bound: np.ndarray, exact: np.ndarray) -> int:
    return int(np.sum(bound > exact + 1e-9))


@pytest.mark.parametrize("padding", [0.0, 0.01])
def test_bound_is_below_the_exact_clearance_of_both_backends(uvms_robot, _shared_tank_scene, uvms_home,
                                                            padding: float) -> None:  # type: ignore[no-untyped-def]
    """On every sample (near and far from the tank's obstacles) the bound is at most the
    clearance the checker measures (coal and fcl, all links and an arm subset), and it is
    positive far from obstacles (it bounds something)."""
    coal_c = _checker(uvms_robot, _shared_tank_scene, uvms_home, "coal", padding)
    fcl_c = _checker(uvms_robot, _shared_tank_scene, uvms_home, "fcl", padding)
    cert = FreeSpaceCertificate.build(coal_c)
    assert cert is not None
    qs = _samples(uvms_robot, 60, seed=11)
    arm = uvms_robot.links_moved_by("axis_e")
    for links in (None, arm):
        bound = cert.clearance_bound(qs, links)
        exact = np.array([coal_c.clearance(q, links) for q in qs])
        assert _violations(bound, exact) == 0
        fcl = np.array([fcl_c.clearance(q, links) for q in qs])
        assert _violations(bound, fcl) == 0
        near, far = exact < CAP, exact > 2 * CAP
        assert near.sum() > 20 and far.sum() > 20  # both regimes are exercised
        assert np.all(bound[far] > 0.0)
        # partially refined bounds are valid too and decide the cap the same way
        partial = cert.clearance_bound(qs, links, need=CAP)
        assert _violations(partial, exact) == 0
        assert np.all(partial <= bound + 1e-12)


def test_an_inflated_bound_is_caught(uvms_robot, _shared_tank_scene, uvms_home) -> None:  # type: ignore[no-untyped-def]
    """A certificate whose obstacle volumes are shrunk (so its bound is too large) fails the
    check above: the check can fail."""
    coal_c = _checker(uvms_robot, _shared_tank_scene, uvms_home, "coal", 0.0)
    cert = FreeSpaceCertificate.build(coal_c)
    assert cert is not None
    m = cert._m._replace(o_half=cert._m.o_half * 0.7, o_rad=cert._m.o_rad * 0.7)  # obstacle half extents, radii
    shrunk = FreeSpaceCertificate(coal_c, m.contiguous(), cert.scene_version)
    qs = _samples(uvms_robot, 60, seed=11)
    exact = np.array([coal_c.clearance(q) for q in qs])
    assert _violations(shrunk.clearance_bound(qs), exact) > 0
    assert _violations(cert.clearance_bound(qs), exact) == 0


@pytest.mark.parametrize("backend", ["coal", "fcl"])
def test_capped_clearance_is_identical_with_the_bound(uvms_robot, _shared_tank_scene, uvms_home,
                                                      backend: str) -> None:  # type: ignore[no-untyped-def]
    """Where the bound clears the cap the capped clearance is exactly the cap, and an oracle
    with the screen gives exactly the values of one without, on points, motions and paths; the
    screen spares most measurements."""
    checker = CollisionChecker(uvms_robot, _shared_tank_scene, CollisionOptions(backend=backend).exact(),
                               reference=uvms_home)
    screen = ClearanceBound(checker).bounds
    qs = _samples(uvms_robot, 40, seed=5)
    mask, lower = screen(qs, CAP)
    assert 0 < mask.sum() < len(qs) and lower is not None
    assert all(checker.clearance(q, None, CAP) == CAP for q in qs[mask])
    # the pair bounds skip distance queries but not the value; wrong bounds would change it
    assert all(checker.clearance(q, None, CAP, low) == checker.clearance(q, None, CAP)
               for q, low in zip(qs[~mask], lower[~mask], strict=True))
    if backend == "coal":
        wrong = [checker.clearance(q, None, CAP, low + 0.05) != checker.clearance(q, None, CAP)
                 for q, low in zip(qs[~mask], lower[~mask], strict=True)]
        assert any(wrong)
    calls = [0]

    def fn(q: np.ndarray, cap: float | None, low: np.ndarray | None = None) -> float:
        calls[0] += 1
        return float(checker.clearance(q, None, cap, low))

    plain, fast = ClearanceOracle(fn, cap=CAP), ClearanceOracle(fn, cap=CAP, screen=screen)
    rng = np.random.default_rng(6)
    path = rng.uniform(uvms_robot.lower, uvms_robot.upper, (6, uvms_robot.dof))
    calls[0] = 0
    ref = [plain.at(q, 0) for q in qs[:50]] + [plain.motion(path[0], path[1], 0), plain.path(path, np.arange(6), None, 0)]
    slow_calls, calls[0] = calls[0], 0
    got = [fast.at(q, 0) for q in qs[:50]] + [fast.motion(path[0], path[1], 0), fast.path(path, np.arange(6), None, 0)]
    assert got == ref
    assert fast.screened > 0 and calls[0] < slow_calls


def test_path_clearance_measures_only_samples_that_can_be_its_minimum(uvms_robot, _shared_tank_scene,
                                                                       uvms_home) -> None:  # type: ignore[no-untyped-def]
    """A path's clearance is the least of its samples' (as measuring every sample the screen does
    not clear), but samples whose screen bound lies above the least value found are not measured."""
    checker = CollisionChecker(uvms_robot, _shared_tank_scene, CollisionOptions().exact(), reference=uvms_home)
    screen = ClearanceBound(checker).bounds
    calls = [0]

    def fn(q: np.ndarray, cap: float | None, low: np.ndarray | None = None) -> float:
        calls[0] += 1
        return float(checker.clearance(q, None, cap, low))

    free = [q for q in _samples(uvms_robot, 400, seed=9) if not checker.in_collision(q)]
    every = pruned = 0
    for i in range(8):
        path = np.array([free[(7 * i + j) % len(free)] for j in range(4)])
        ref_oracle = ClearanceOracle(fn, cap=CAP, screen=screen)
        samples = np.concatenate([ref_oracle._samples(a, b, 0.1) for a, b in zip(path[:-1], path[1:], strict=True)])
        calls[0] = 0
        ref_oracle._prefetch(samples, 0)  # the screen clears what it can; every other sample measured
        ref = min(ref_oracle.at(q, 0) for q in samples)
        every += calls[0]
        calls[0] = 0
        got = ClearanceOracle(fn, cap=CAP, screen=screen).path(path, np.arange(4), None, 0)
        pruned += calls[0]
        assert got == ref
    assert pruned < every


def test_screen_is_off_where_the_certificate_does_not_apply(uvms_robot, _shared_tank_scene, uvms_home) -> None:  # type: ignore[no-untyped-def]
    """No clearance pairs (a link subset with no scene pair) or no certificate: nothing is screened."""
    checker = CollisionChecker(uvms_robot, _shared_tank_scene, CollisionOptions().exact(), reference=uvms_home)
    fixed = [name for name in uvms_robot.link_names
             if not any(checker._link_of(i) == name for i, _ in checker.scene_pairs)]
    qs = np.array([uvms_home])
    if fixed:
        assert not ClearanceBound(checker, fixed[:1]).at_cap(qs, CAP).any()
        assert ClearanceBound(checker, fixed[:1]).bounds(qs, CAP)[1] is None
    off = ClearanceBound(checker)
    off._built = WorldCached(checker.scene.world, lambda: (None, None))
    checker.sync()
    assert not off.at_cap(qs, CAP).any()


def test_planner_answers_identically_with_and_without_the_bound(uvms_robot, _shared_tank_scene, uvms_home,
                                                                tank_goals) -> None:  # type: ignore[no-untyped-def]
    """Same sources, paths, costs and network features on a small UVMS problem (with reuse)."""
    runs = []
    for use_bound in (False, True):
        ctx = PlanningContext(uvms_robot, _shared_tank_scene, reference=uvms_home)
        planner = AHMP(ctx.si, AHMPOptions(max_samples=800, seed=0), context=ctx)
        if not use_bound:
            planner._clearance._screen = None
        home = np.asarray(tank_goals["home"])
        goals = [np.asarray(g) for g in tank_goals["goals"][:4]]
        out = []
        for start, goal in [(home, goals[0]), (goals[0], goals[1]), (goals[1], goals[2]), (goals[2], home),
                            (home, goals[0]), (goals[0], goals[1]), (home, goals[3])]:
            res = planner.query(start, goal)
            out.append((res.status, res.source, None if res.path is None else res.path.tolist(), res.cost))
        feats = sorted((p.pid, planner._features(p)) for p in planner.hms)
        runs.append((out, feats, planner._clearance.screened))
    assert runs[0][:2] == runs[1][:2]
    assert runs[0][2] == 0 and runs[1][2] > 0
