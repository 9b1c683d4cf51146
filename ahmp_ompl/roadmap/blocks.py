"""The one per-block computation of the batched roadmap build: a block's candidate motions (PRM's
k-nearest rule among the earlier milestones) and their verdicts through the free-space certificate,
the uncertified states checked exactly in bisection order.

Every executor of :func:`~ahmp_ompl.roadmap.batch.build_roadmap_batched` calls
:class:`BlockValidator`: the serial and thread paths here, worker processes and Ray actors through
:meth:`~ahmp_ompl.roadmap.shard.ValidationSpec.validator`, so the answer does not depend on the
executor. Importing this module loads numba (the kernels).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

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


#: Growth of the milestone runs of :class:`EarlierNeighbours`: run ``[lo, top)`` has
#: ``top = 1.25 lo``, so at least 80 % of a query's tree is earlier than the query. Smaller runs
#: mean more trees (each about 0.1 s per 100k milestones to build) but fewer candidates per query;
#: measured (CPU seconds, 8-D 100k / 5-D 300k, same edge sets): runs doubling with 3 k candidates
#: 5.6 / 5.9 s, growth 1.25 with 2 k candidates 4.4-5.4 / 4.7-4.9 s.
_RUN_GROWTH = 1.25
#: Neighbours asked of the k-d tree per earlier neighbour wanted: with >= 80 % of the tree
#: earlier, 2 k candidates hold the k nearest earlier ones for all but ~1 in 1,000 milestones
#: (asked again with twice as many).
_OVERSAMPLE = 2
#: Threads of each k-d tree query (``cKDTree.query(workers=...)``): the query releases the GIL and
#: splits its rows over this many threads (the 2 cores the builds are sized for).
QUERY_WORKERS = 2


def milestone_runs(n: int, block: int) -> list[tuple[int, int]]:
    """The runs of milestones :class:`EarlierNeighbours` answers with one k-d tree each:
    ``[0, block)``, then ``[lo, top)`` with ``top`` the larger of ``1.25 lo`` and ``lo + block``
    (:data:`_RUN_GROWTH`), clipped to ``n``: O(log n) runs, each tree at most 2x its earlier part."""
    runs = [(0, min(block, n))] if n > 0 else []
    lo = block
    while lo < n:
        top = min(max(math.ceil(_RUN_GROWTH * lo), lo + block), n)
        runs.append((lo, top))
        lo = top
    return runs


class EarlierNeighbours:
    """The candidate motions of :func:`candidate_motions` (each milestone's ``k`` nearest earlier
    milestones) for a whole roadmap in O(n log n), without a k-d tree per block over every earlier
    milestone (quadratic in the roadmap size).

    The milestones are split into the :func:`milestone_runs` of ``block``: the first run is searched
    by brute force; run ``[lo, top)`` asks one tree over milestones ``0 .. top - 1`` (``top`` at
    most ``1.25 lo`` past the first runs, so most of a query's tree is earlier than it) for each
    milestone's ``2 k`` nearest and keeps the ``k`` nearest earlier ones among them, asking again
    with more when fewer came. A roadmap of ``n`` milestones therefore costs about ``5 n``
    milestones of tree building and one query per milestone. The queries of a run go to the tree
    in the tree's own order of its points (chunks of ``block`` milestones neighbouring in space,
    not in the stream), so consecutive queries walk the same leaves: about 2x faster than the
    stream's order on 100k milestones in 5-D and 8-D. The edge set is :func:`candidate_motions`'s
    (ties aside, which random draws do not make).
    """

    def __init__(self, verts: np.ndarray, k: int, block: int, *, workers: int = QUERY_WORKERS) -> None:
        self.verts = np.ascontiguousarray(verts, dtype=np.float64)
        self.k, self.block, self.workers = int(k), int(block), int(workers)

    def runs(self) -> list[tuple[int, int]]:
        """The runs (first milestone, end) answered by :meth:`run`, in order."""
        return milestone_runs(len(self.verts), self.block)

    def run(self, lo: int, hi: int) -> Iterator[tuple[np.ndarray, np.ndarray, int]]:
        """Candidate motions (earlier neighbour j, milestone i) of the milestones of the run
        ``lo .. hi - 1`` (one of :meth:`runs`), in chunks: yields ``(j, i, rows)`` with ``rows``
        the run's milestones answered so far (the run is complete when ``rows == hi - lo``)."""
        from scipy.spatial import cKDTree  # noqa: PLC0415 - deferred (import time)

        verts, k, size = self.verts, self.k, self.block
        if lo == 0:
            a, b = candidate_motions(verts, 0, hi, k)
            yield a, b, hi
            return
        top = hi  # a run ends where its tree ends: lo >= top / 2
        tree = cKDTree(verts[:top])
        pos = np.empty(top, dtype=np.int64)
        pos[tree.indices] = np.arange(top)
        rows_all = lo + np.argsort(pos[lo:hi], kind="stable")  # the run in the tree's order
        for c in range(0, rows_all.size, size):
            rows = rows_all[c:c + size]
            a, b = self._earlier(tree, rows, top)
            yield a, b, min(c + size, rows_all.size)

    def _earlier(self, tree: Any, rows: np.ndarray, top: int) -> tuple[np.ndarray, np.ndarray]:
        """The ``k`` nearest earlier milestones of each of ``rows`` (all below ``top``, the tree's size)."""
        verts, k = self.verts, self.k
        want = np.minimum(rows, k)
        src: list[np.ndarray] = []
        dst: list[np.ndarray] = []
        ask = min(_OVERSAMPLE * k, top)
        while rows.size:
            _d, j = tree.query(verts[rows], ask, workers=self.workers)
            j = np.asarray(j).reshape(rows.size, ask)
            earlier = j < rows[:, None]
            rank = np.cumsum(earlier, axis=1)
            got = rank[:, -1] >= want
            if ask >= top:  # every milestone of the tree came: all earlier ones are there
                got[:] = True
            take = earlier & (rank <= k) & got[:, None]
            src.append(j[take])
            dst.append(np.broadcast_to(rows[:, None], j.shape)[take])
            rows, want = rows[~got], want[~got]
            ask = min(2 * ask, top)
        return np.concatenate(src), np.concatenate(dst)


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


__all__ = ["QUERY_WORKERS", "BlockValidator", "EarlierNeighbours", "candidate_motions", "milestone_runs"]
