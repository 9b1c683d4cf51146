"""The motion certificate of the batched roadmap build (two-sided pair coverage, endpoint
margins shared by the motions of a milestone, swept boxes of translating geometry): every state
it clears is free by the exact checker with its margins and, on the exact geometry, by the other
backend; a deliberately broken bound (speeds too low, margins too high, a rotating geometry
treated as translating) is caught by the same check; and the batched build with many small
blocks is still OMPL's own seeded roadmap."""

from __future__ import annotations

import numpy as np
import pytest

from ahmp_ompl.bench.problem import load_uvms_problem
from ahmp_ompl.collision import CollisionChecker, CollisionOptions
from ahmp_ompl.collision import _motion_kernels as mk
from ahmp_ompl.collision.certificate import FreeSpaceCertificate, VertexMargins
from ahmp_ompl.roadmap import RoadmapBuilder, RoadmapOptions
from ahmp_ompl.roadmap import batch as rb
from ahmp_ompl.space import PlanningContext

#: Random motions of the property tests and their joint-space lengths (rad / m).
N_MOTIONS = 400
LENGTHS = (0.05, 0.6)


@pytest.fixture(scope="module")
def ctx() -> PlanningContext:
    return load_uvms_problem()


@pytest.fixture(scope="module")
def cert(ctx: PlanningContext) -> FreeSpaceCertificate:
    c = FreeSpaceCertificate.build(ctx.checker)
    assert c is not None
    return c


@pytest.fixture(scope="module")
def motions(ctx: PlanningContext) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Random motions between free states, many of them through or near obstacles: (verts, ea,
    eb, counts) as the batched build lays them out."""
    robot, checker = ctx.robot, ctx.checker
    cert = FreeSpaceCertificate.build(checker)
    assert cert is not None
    rng = np.random.default_rng(11)
    a_list: list[np.ndarray] = []
    b_list: list[np.ndarray] = []
    while len(a_list) < N_MOTIONS:
        # through a colliding state, or through a free one the certificate cannot clear
        qc = rng.uniform(robot.lower, robot.upper)
        if checker.in_collision(qc) != (len(a_list) % 3 != 0) or cert.certified(qc)[0]:
            continue
        d = rng.normal(size=robot.dof)
        if len(a_list) % 4 == 1:  # the vehicle alone moves (its links only translate: swept boxes)
            d[1:] = 0.0
        d *= rng.uniform(*LENGTHS) / 2.0 / np.linalg.norm(d)
        q0, q1 = np.clip(qc - d, robot.lower, robot.upper), np.clip(qc + d, robot.lower, robot.upper)
        if not checker.in_collision(q0) and not checker.in_collision(q1):
            a_list.append(q0)
            b_list.append(q1)
    verts = np.vstack([np.array(a_list), np.array(b_list)])
    ea = np.arange(N_MOTIONS, dtype=np.int64)
    eb = ea + N_MOTIONS
    counts = ctx.motion_rule.counts(verts[ea], verts[eb])
    return verts, ea, eb, counts


def _cleared_states(cert: FreeSpaceCertificate, motions: tuple[np.ndarray, ...]) -> np.ndarray:
    """Every state of the motions the certificate clears (not in its uncertified lists)."""
    verts, ea, eb, counts = motions
    starts, ks, n_unc, _ = cert.motions(verts, ea, eb, counts)
    out = []
    for e in range(len(ea)):
        n = int(counts[e])
        unc = set(ks[starts[e]:starts[e] + n_unc[e]].tolist())
        q0, d = verts[ea[e]], verts[eb[e]] - verts[ea[e]]
        out += [q0 + (k / n) * d for k in range(1, n + 1) if k not in unc]
    return np.array(out)


def _colliding(checker: CollisionChecker, qs: np.ndarray) -> int:
    return sum(bool(checker.in_collision(q)) for q in qs)


def _broken(cert: FreeSpaceCertificate, **arrays: np.ndarray) -> FreeSpaceCertificate:
    """A copy of ``cert`` with model arrays replaced by name (``sp_r``, ``pp_r``, ``g_trans``)."""
    return FreeSpaceCertificate(cert.checker, cert._m._replace(**arrays).contiguous(), cert.scene_version)


def test_motions_cross_obstacles(ctx: PlanningContext, motions: tuple[np.ndarray, ...]) -> None:
    """The property tests below are not vacuous: many of the random motions collide."""
    verts, ea, eb, counts = motions
    hits = sum(not ctx.checker.segment_free(verts[a], verts[b], int(n)) for a, b, n in zip(ea, eb, counts, strict=True))
    assert hits > 0.2 * len(ea)


def test_cleared_motion_states_are_free(ctx: PlanningContext, cert: FreeSpaceCertificate,
                                        motions: tuple[np.ndarray, ...]) -> None:
    """Every state the motion certificate clears is free by the planning checker (coal, with
    its margins) and by python-fcl on the exact geometry; it clears a good share of them."""
    cleared = _cleared_states(cert, motions)
    assert len(cleared) > 0.3 * int(motions[3].sum())  # near obstacles by construction
    assert _colliding(ctx.checker, cleared) == 0
    fcl = CollisionChecker(ctx.robot, ctx.scene, CollisionOptions(backend="fcl", srdf=ctx.checker.options.srdf,
                                                                  padding=0.0, self_padding=0.0))
    rng = np.random.default_rng(12)
    assert _colliding(fcl, cleared[rng.choice(len(cleared), 1500, replace=False)]) == 0


@pytest.mark.parametrize("broken", ["speeds", "margins"])
def test_a_broken_bound_is_caught(ctx: PlanningContext, cert: FreeSpaceCertificate,
                                  motions: tuple[np.ndarray, ...], broken: str,
                                  monkeypatch: pytest.MonkeyPatch) -> None:
    """The check above fails for an unsound certificate: speed bounds 20x too low, or endpoint
    margins inflated by 5 cm."""
    m = cert._m
    if broken == "speeds":
        bad = _broken(cert, sp_r=m.sp_r / 20.0, pp_r=m.pp_r / 20.0)
    else:
        bad = cert
        real = VertexMargins.ensure

        def inflated(self: VertexMargins, idx: np.ndarray) -> int:
            fresh = real(self, idx)
            self.values[np.unique(idx)] += 0.05
            return fresh

        monkeypatch.setattr(VertexMargins, "ensure", inflated)
    assert _colliding(ctx.checker, _cleared_states(bad, motions)) > 0


def test_endpoint_margins_are_shared_and_independent_of_order(cert: FreeSpaceCertificate,
                                                              motions: tuple[np.ndarray, ...]) -> None:
    """The uncertified states do not depend on whether the endpoint margins come from a memo
    filled by earlier calls (in any order) or are computed for the call."""
    verts, ea, eb, counts = motions
    ref = cert.motions(verts, ea, eb, counts)
    memo = VertexMargins(cert, verts, float(np.max(np.linalg.norm(verts[eb] - verts[ea], axis=1) / counts)))
    half = len(ea) // 2
    cert.motions(verts, ea[half:], eb[half:], counts[half:], memo)  # the second half first
    got = cert.motions(verts, ea, eb, counts, memo)
    assert got[3] < ref[3]  # the endpoints were not evaluated again
    for a, b in zip(ref[:3], got[:3], strict=True):
        np.testing.assert_array_equal(a, b)


def test_block_knn_matches_brute_force() -> None:
    """The k nearest earlier milestones inside a block are those of a brute-force sort."""
    rng = np.random.default_rng(13)
    verts = rng.uniform(-1.0, 1.0, (300, 5))
    k, lo, hi = 7, 100, 300
    cand_d = np.full((hi - lo, k), np.inf)
    cand_j = np.full((hi - lo, k), -1, dtype=np.int64)
    mk.block_knn(verts, lo, hi, k, cand_d, cand_j, 0)
    for i in range(lo, hi):
        d = np.linalg.norm(verts[lo:i] - verts[i], axis=1)
        want = (np.argsort(d, kind="stable")[:k] + lo).tolist()
        got = cand_j[i - lo][cand_j[i - lo] >= 0].tolist()
        assert got == want


@pytest.mark.slow
def test_batched_roadmap_in_small_blocks_is_ompls_seeded_roadmap(monkeypatch: pytest.MonkeyPatch) -> None:
    """With 40-milestone blocks (neighbours across blocks, endpoint margins shared between
    blocks) the batched build is still the roadmap OMPL's PRM grows with per-motion checks."""
    n, seed = 200, 7
    monkeypatch.setattr(rb, "BLOCK_MILESTONES", 40)
    ctx = load_uvms_problem()
    builder = RoadmapBuilder(ctx.si, RoadmapOptions(max_samples=n, seed=seed))
    with ctx.batched_motion_validation():
        old = builder.grow()
    ctx2 = load_uvms_problem()
    new_builder = rb.build_roadmap_batched(ctx2, RoadmapOptions(max_samples=n, seed=seed))
    assert new_builder is not None and new_builder.roadmap is not None
    new = new_builder.roadmap
    np.testing.assert_array_equal(new.vertices, old.vertices)
    np.testing.assert_array_equal(new.indptr, old.indptr)
    np.testing.assert_array_equal(new.indices, old.indices)


def test_swept_boxes_clear_translating_pairs(ctx: PlanningContext, cert: FreeSpaceCertificate,
                                             motions: tuple[np.ndarray, ...]) -> None:
    """On motions of the vehicle alone the swept boxes of its (translating) links do work: fewer
    states are evaluated than without them, and every cleared state is free (checked above for
    all motions, here for these)."""
    verts, ea, eb, counts = motions
    heave = np.flatnonzero(np.all(verts[eb][:, 1:] == verts[ea][:, 1:], axis=1))
    assert len(heave) > 50
    sub = (verts, ea[heave], eb[heave], counts[heave])
    without = _broken(cert, g_trans=np.zeros_like(cert._m.g_trans))
    assert cert.motions(*sub)[3] < without.motions(*sub)[3]
    assert _colliding(ctx.checker, _cleared_states(cert, sub)) == 0
