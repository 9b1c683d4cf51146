"""Lazy roadmap construction (LazyPRM, Bohlin & Kavraki, ICRA 2000): milestones validated, edges not.

The milestones are the valid draws of the seeded sampler's stream, in order, exactly as the
eager build (:func:`~ahmp_ompl.roadmap.batch.build_roadmap_batched`, OMPL's PRM) takes them, and
every milestone is joined to its ``k_neighbors`` nearest earlier milestones, the candidate motions
PRM tries. The eager build keeps only the candidates that pass a motion check; the lazy build
keeps them all, unchecked. The lazy roadmap is therefore a superset of the eager one with the same
vertices, and a shortest path on it whose every edge has been checked valid is also a shortest path
on the eager roadmap.

Its edges must never be taken as valid: a planner holding a lazy roadmap searches it with
:func:`~ahmp_ompl.roadmap.lazy.lazy_astar` (each found path's unchecked edges are checked at the
certified step, the invalid ones masked, the search repeated; verdicts kept for the world they were
given in). Build cost: sampling (exact checks of the draws) and the k-nearest-neighbour queries
(:class:`~ahmp_ompl.roadmap.blocks.EarlierNeighbours`: O(n log n), one k-d tree per run of
milestones growing by 1.25x, queried in the tree's order); no motion is checked.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable

import numpy as np

from ..errors import OptionsError
from ..space import PlanningContext
from .batch import BLOCK_MILESTONES, BatchStats, _csr_roadmap, _sample
from .blocks import EarlierNeighbours
from .graph import Roadmap, RoadmapOptions
from .sampler import SeededValidStateSampler

logger = logging.getLogger(__name__)

def build_lazy_roadmap(
    ctx: PlanningContext,
    options: RoadmapOptions | None = None,
    *,
    target: int | None = None,
    ptc: Callable[[], bool] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> Roadmap:
    """The lazy roadmap of ``options`` on ``ctx`` (module docstring): ``target`` (default
    ``options.max_samples``) validated milestones of the seeded stream and their candidate edges,
    unchecked. ``ptc`` is polled between chunks of neighbour queries; when it fires the roadmap
    holds the milestones of the completed runs (:func:`~ahmp_ompl.roadmap.blocks.milestone_runs`:
    a prefix of the stream, ``complete=False``). ``progress(milestones, target)`` after each chunk
    (milestones whose neighbours are known, in any order within a run)."""
    opts = options if options is not None else RoadmapOptions()
    if opts.sampler != "seeded" or opts.seed is None:
        raise OptionsError("a lazy roadmap build needs the seeded sampler with a fixed seed "
                           f"(got sampler {opts.sampler!r}, seed {opts.seed!r})")
    n_target = opts.max_samples if target is None else max(int(target), 1)
    t0 = time.perf_counter()
    sampler = SeededValidStateSampler(ctx.si, np.random.default_rng(opts.seed))
    verts, _state, _dry = _sample(ctx, sampler, n_target, BatchStats())
    t_sample = time.perf_counter() - t0
    srcs: list[np.ndarray] = []
    dsts: list[np.ndarray] = []
    built = 0
    neighbours = EarlierNeighbours(verts, opts.k_neighbors, BLOCK_MILESTONES)
    stopped = False
    for lo, hi in neighbours.runs():
        run_src: list[np.ndarray] = []
        run_dst: list[np.ndarray] = []
        for a, b, rows in neighbours.run(lo, hi):
            run_src.append(a)
            run_dst.append(b)
            if progress is not None:
                progress(lo + rows, n_target)
            if ptc is not None and rows < hi - lo and ptc():
                stopped = True  # the run is not complete: the roadmap ends where it began
                break
        if stopped:
            break
        srcs += run_src
        dsts += run_dst
        built = hi
        if ptc is not None and built < len(verts) and ptc():
            break
    verts = verts[:built]
    a = np.concatenate(srcs) if srcs else np.zeros(0, dtype=np.int64)
    b = np.concatenate(dsts) if dsts else np.zeros(0, dtype=np.int64)
    roadmap = _csr_roadmap(ctx, verts, a, b, opts.seed, complete=built >= opts.max_samples)
    logger.info("lazy roadmap: %d milestones, %d candidate edges (unchecked) in %.2f s (sampling %.2f s)",
                roadmap.n_vertices, roadmap.n_edges, time.perf_counter() - t0, t_sample)
    return roadmap


__all__ = ["build_lazy_roadmap"]
