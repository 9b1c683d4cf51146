"""The one per-block computation of the batched roadmap build: a block's candidate motions (PRM's
k-nearest rule among the earlier milestones) and their verdicts through the free-space certificate,
the uncertified states checked exactly in bisection order.

Every executor of :func:`~ahmp_ompl.roadmap.batch.build_roadmap_batched` calls
:class:`BlockValidator`: the serial and thread paths here, worker processes and Ray actors through
:meth:`~ahmp_ompl.roadmap.shard.ValidationSpec.validator`, so the answer does not depend on the
executor. Importing this module loads numba (the kernels).
"""

from __future__ import annotations

import numpy as np

from ..collision import _motion_kernels as mk
from ..collision.certificate import FreeSpaceCertificate, VertexMargins
from ..collision.rule import bisection_order, interpolate
from ..space import PlanningContext


def candidate_motions(verts: np.ndarray, lo: int, hi: int, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Candidate motions (earlier neighbour j, milestone i) for milestones lo..hi-1: the ``k``
    nearest among milestones 0..i-1 (Euclidean, as PRM's nearest-neighbour structure)."""
    from scipy.spatial import cKDTree  # noqa: PLC0415 - deferred (import time)

    block = verts[lo:hi]
    m = hi - lo
    cand_d = np.full((m, 2 * k), np.inf)
    cand_j = np.full((m, 2 * k), -1, dtype=np.int64)
    if lo > 0:
        kk = min(k, lo)
        d, j = cKDTree(verts[:lo]).query(block, kk)
        cand_d[:, :kk] = np.asarray(d).reshape(m, kk)
        cand_j[:, :kk] = np.asarray(j).reshape(m, kk)
    mk.block_knn(np.ascontiguousarray(verts), lo, hi, k, cand_d, cand_j, k)  # earlier milestones of the block
    order = np.argsort(cand_d, axis=1, kind="stable")[:, :k]
    best_d = np.take_along_axis(cand_d, order, axis=1)
    best_j = np.take_along_axis(cand_j, order, axis=1)
    keep = np.isfinite(best_d)
    ii = np.repeat(np.arange(lo, hi), k).reshape(m, k)
    return best_j[keep], ii[keep]


class BlockValidator:
    """Checks the candidate motions of one block of milestones: the one per-block computation of
    every executor (the context is shared by reference, so in this process use it with ``map``
    or threads; worker processes and actors build their own from a
    :class:`~ahmp_ompl.roadmap.shard.ValidationSpec`)."""

    def __init__(self, ctx: PlanningContext, cert: FreeSpaceCertificate, verts: np.ndarray, k: int) -> None:
        self.ctx, self.cert, self.verts, self.k = ctx, cert, verts, k
        self.rule = ctx.motion_rule
        self.cert_step = self.rule.cert_step

    def __call__(self, span: tuple[int, int]) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[int, int, int]]:
        lo, hi = span
        ea, eb = candidate_motions(self.verts, lo, hi, self.k)
        counts = self.rule.counts(self.verts[ea], self.verts[eb])
        ends = self.__dict__.get("_ends")  # the milestones' pair margins, shared by the blocks
        if ends is None:
            step = min(self.rule.longest, self.cert_step) if self.cert_step > 0.0 else self.rule.longest
            ends = self._ends = VertexMargins(self.cert, self.verts, step)
        starts, ks, n_unc, evaluated = self.cert.motions(self.verts, ea, eb, counts, ends)
        valid = np.ones(len(ea), dtype=bool)
        exact = 0
        checker = self.ctx.checker
        for e in np.flatnonzero(n_unc):
            unc = ks[starts[e]:starts[e] + n_unc[e]]
            order = np.asarray(bisection_order(len(unc)), dtype=np.int64) - 1
            for q in interpolate(self.verts[ea[e]], self.verts[eb[e]], int(counts[e]), unc[order]):
                exact += 1
                if checker.in_collision(q):
                    valid[e] = False
                    break
        return ea, eb, valid, (int(counts.sum()), evaluated, exact)


__all__ = ["BlockValidator", "candidate_motions"]
