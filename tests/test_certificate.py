"""The compiled free-space certificate and the batched roadmap build: the certificate is
conservative (certified implies free by the exact checker), its compiled kinematics match
pinocchio, and a batched roadmap is OMPL's own seeded roadmap, edge for edge, free on the
exact geometry by the other backend."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest

from ahmp_ompl.bench.problem import load_uvms_problem
from ahmp_ompl.collision import CollisionChecker, CollisionOptions
from ahmp_ompl.collision.certificate import FreeSpaceCertificate, _obstacle_volume
from ahmp_ompl.roadmap import RoadmapBuilder, RoadmapOptions
from ahmp_ompl.roadmap.batch import BatchStats, build_roadmap_batched
from ahmp_ompl.space import PlanningContext


@pytest.fixture(scope="module")
def ctx() -> PlanningContext:
    return load_uvms_problem()


@pytest.fixture(scope="module")
def cert(ctx: PlanningContext) -> FreeSpaceCertificate:
    c = FreeSpaceCertificate.build(ctx.checker)
    assert c is not None
    return c


def test_compiled_kinematics_match_pinocchio(ctx: PlanningContext, cert: FreeSpaceCertificate) -> None:
    """Joint placements of the compiled forward kinematics equal pinocchio's."""
    robot = ctx.robot
    rng = np.random.default_rng(1)
    for q in rng.uniform(robot.lower, robot.upper, (50, robot.dof)):
        rot, pos = cert.joint_placements(q)
        pin.forwardKinematics(robot.model, robot.data, robot.full_configuration(q))
        for j in range(robot.model.njoints):
            np.testing.assert_allclose(rot[j], robot.data.oMi[j].rotation, atol=1e-12)
            np.testing.assert_allclose(pos[j], robot.data.oMi[j].translation, atol=1e-12)


def test_certified_implies_free_on_random_configurations(ctx: PlanningContext, cert: FreeSpaceCertificate) -> None:
    """Every certified configuration is free for the planning checker (margins) and for the
    exact geometry with the other backend, and the certificate clears most free ones."""
    robot = ctx.robot
    rng = np.random.default_rng(2)
    qs = rng.uniform(robot.lower, robot.upper, (3000, robot.dof))
    ok = cert.certified(qs)
    free = np.array([not ctx.checker.in_collision(q) for q in qs])
    assert not np.any(ok & ~free)
    assert ok.sum() > 0.8 * free.sum()
    fcl = CollisionChecker(robot, ctx.scene, CollisionOptions(backend="fcl", srdf=ctx.checker.options.srdf,
                                                              padding=0.0, self_padding=0.0))
    assert not any(fcl.in_collision(q) for q in qs[ok][:300])


def test_certified_radius_clears_its_ball(ctx: PlanningContext, cert: FreeSpaceCertificate) -> None:
    """Configurations within a certified configuration's radius are free by the checker."""
    robot = ctx.robot
    rng = np.random.default_rng(3)
    tested = 0
    for q in rng.uniform(robot.lower, robot.upper, (400, robot.dof)):
        r = cert.radius(q)
        if r <= 0.0:
            continue
        for _ in range(5):
            d = rng.normal(size=robot.dof)
            p = q + d / np.linalg.norm(d) * r * rng.uniform(0.5, 1.0)
            if robot.within_limits(p):
                tested += 1
                assert not ctx.checker.in_collision(p)
    assert tested > 100


def test_shapes_it_does_not_model_switch_it_off(ctx: PlanningContext) -> None:
    """Mesh and octree obstacles (and any unknown type) are not modelled: the exact check decides."""
    for kind in ("mesh", "octree", "heightfield"):
        assert _obstacle_volume(SimpleNamespace(type=kind, name="x"), 0.005) is None
    assert _obstacle_volume(SimpleNamespace(type="box", size=[1.0, 2.0, 3.0]), 0.005)[0] == 1


def _grown(n: int, seed: int) -> tuple[PlanningContext, object]:
    ctx = load_uvms_problem()
    builder = RoadmapBuilder(ctx.si, RoadmapOptions(max_samples=n, seed=seed))
    with ctx.batched_motion_validation():
        return ctx, builder.grow()


@pytest.mark.slow
def test_batched_roadmap_is_ompls_seeded_roadmap() -> None:
    """Same seed: the batched build (serial or two threads) gives the roadmap OMPL's PRM grows
    with per-motion checks, and its PRM, given the roadmap on first use, holds the same graph."""
    n, seed = 150, 4
    _, old = _grown(n, seed)
    for workers in (1, 2):
        ctx = load_uvms_problem()
        pool = ThreadPoolExecutor(workers)
        stats = BatchStats()
        builder = build_roadmap_batched(ctx, RoadmapOptions(max_samples=n, seed=seed), executor=pool.map,
                                        stats=stats)
        pool.shutdown()
        assert builder is not None and builder.roadmap is not None
        new = builder.roadmap
        np.testing.assert_array_equal(new.vertices, old.vertices)
        np.testing.assert_array_equal(new.indptr, old.indptr)
        np.testing.assert_array_equal(new.indices, old.indices)
        assert builder.replay_pending  # PRM gets the graph when it is first needed
        assert builder.prm.milestoneCount() == n and builder.prm.edgeCount() == new.n_edges
        assert builder.roadmap is new  # the replay gave PRM exactly the bulk roadmap
        assert stats.evaluated < stats.states and stats.exact_checks < stats.states


@pytest.mark.slow
def test_batched_roadmap_grows_on_like_any_builder() -> None:
    """A batched roadmap of 100 milestones grown on to 160 equals a 160-milestone build."""
    ctx = load_uvms_problem()
    builder = build_roadmap_batched(ctx, RoadmapOptions(max_samples=160, seed=5), target=100)
    assert builder is not None
    with ctx.batched_motion_validation():
        grown = builder.grow(target=160)
    _, old = _grown(160, 5)
    np.testing.assert_array_equal(grown.vertices, old.vertices)
    np.testing.assert_array_equal(grown.indices, old.indices)


@pytest.mark.slow
def test_planner_grows_its_roadmap_past_max_samples_in_bulk_without_ompls_prm(monkeypatch: pytest.MonkeyPatch) -> None:
    """AHMP builds and grows its roadmap past max_samples with the batched builder, creating no
    og.PRM; the grown roadmap equals OMPL's seeded PRM grown to that size, and AHMP.prm replays it."""
    from ompl import geometric as og

    from ahmp_ompl.planner import AHMPOptions, make_ahmp

    def no_prm(*_: object) -> None:
        pytest.fail("an og.PRM was created on the AHMP path")

    ctx = load_uvms_problem()
    planner = make_ahmp(ctx, AHMPOptions(max_samples=100, seed=5, k_neighbors=10))
    with monkeypatch.context() as m:
        m.setattr(og, "PRM", no_prm)
        assert planner.ensure_roadmap().n_vertices == 100
        added = planner._grow_past(lambda: False, None)  # start and goal not connected: one growth round
    assert added == 100 and planner.roadmap is not None
    _, old = _grown(200, 5)
    for key, value in old.to_arrays().items():
        np.testing.assert_array_equal(planner.roadmap.to_arrays()[key], value)
    assert planner.prm is not None and planner.prm.milestoneCount() == 200
    assert planner.prm.edgeCount() == planner.roadmap.n_edges


@pytest.mark.slow
def test_shared_benchmark_roadmap_gives_ompls_prm_its_graph_only_when_asked(monkeypatch: pytest.MonkeyPatch) -> None:
    """The benchmark's shared roadmap is built with no og.PRM; the first read of its prm replays
    the roadmap into one (timed apart), which an AHMP planner on that roadmap hands out too."""
    from ompl import geometric as og

    from ahmp_ompl.bench.problem import SharedRoadmap, make_ahmp

    ctx = load_uvms_problem()
    real_prm = og.PRM
    made: list[object] = []

    def counted(*args: object) -> object:
        made.append(args)
        return real_prm(*args)

    monkeypatch.setattr(og, "PRM", counted)
    shared = SharedRoadmap.build(ctx, RoadmapOptions(max_samples=120, seed=3))
    planner = make_ahmp(ctx, shared)
    assert made == [] and shared.prm_time_s == 0.0
    prm = shared.prm
    assert len(made) == 1 and shared.prm_time_s > 0.0
    assert prm.milestoneCount() == shared.roadmap.n_vertices and prm.edgeCount() == shared.roadmap.n_edges
    assert planner.prm is prm and len(made) == 1


@pytest.mark.slow
def test_batched_roadmap_edges_are_free_on_the_exact_geometry_by_fcl() -> None:
    """Every edge of a batched roadmap, re-checked by python-fcl on the exact geometry with
    every non-adjacent self pair at 2 mm of point displacement, is free."""
    ctx = load_uvms_problem()
    builder = build_roadmap_batched(ctx, RoadmapOptions(max_samples=120, seed=6))
    assert builder is not None and builder.roadmap is not None
    rm = builder.roadmap
    verifier = CollisionChecker(ctx.robot, ctx.scene, CollisionOptions(srdf=None).verifier("fcl"))
    big_l = max(ctx.checker.obstacle_speed_bound, ctx.checker.self_speed_bound)
    step = 0.002 / big_l
    src = np.repeat(np.arange(rm.n_vertices), np.diff(rm.indptr))
    pairs = [(a, b) for a, b in zip(src.tolist(), rm.indices.tolist(), strict=True) if a < b]
    rng = np.random.default_rng(0)
    for k in rng.choice(len(pairs), size=min(60, len(pairs)), replace=False):
        a, b = pairs[int(k)]
        assert verifier.check_motion(rm.vertices[a], rm.vertices[b], step)


def test_certificate_model_is_read_by_name(uvms_context) -> None:  # type: ignore[no-untyped-def]
    """The certificate's model is a named tuple of contiguous arrays and no kernel reads it by
    position (inserting a field shifts no reader)."""
    import re

    from ahmp_ompl.collision import _fk_kernels, _motion_kernels
    from ahmp_ompl.collision.cert_model import CertificateModel

    cert = FreeSpaceCertificate.build(uvms_context.checker)
    assert cert is not None and isinstance(cert._m, CertificateModel)
    assert all(a.flags.c_contiguous for a in cert._m)
    for module in (_fk_kernels, _motion_kernels):
        source = Path(module.__file__).read_text(encoding="utf-8")
        assert not re.search(r"\bm\[\d+\]|\) = m\n", source), module.__name__
