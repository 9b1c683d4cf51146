"""Batched roadmap construction: the roadmap OMPL's PRM grows with the seeded sampler, computed
in bulk (compiled free-space certificate, exact checks only where it cannot decide, validation
by blocks through a pluggable executor) and then handed to an ``og.PRM`` by replay.

Why the result is OMPL's own roadmap. With :class:`~ahmp_ompl.roadmap.SeededValidStateSampler`
PRM's milestones are the valid draws of the seeded stream, in order, and milestone i tries the
motions from its ``k_neighbors`` nearest earlier milestones (PRM's ``KStrategy``; the default
connection filter accepts every candidate), keeping the valid ones. None of that depends on which
motions were valid. So this module

1. draws the same stream and decides validity of whole blocks of draws at once (the checker);
2. finds the k nearest earlier milestones of every milestone (k-d trees over earlier blocks);
3. checks those candidate motions at exactly the states
   :class:`~ahmp_ompl.space.BatchMotionValidator` checks (OMPL's segment count raised to the
   certified count), the certificate clearing most states, the checker the rest; in blocks
   of milestones through ``executor`` (``map``-like: the built-in ``map`` or a thread pool's
   ``map``; or a :class:`~ahmp_ompl.roadmap.shard.BlockExecutor`: worker processes or Ray
   actors, each rebuilding the checker from a picklable
   :class:`~ahmp_ompl.roadmap.shard.ValidationSpec`), every path calling the one per-block
   computation :class:`BlockValidator`, so the answer does not depend on the executor or the
   number of workers;
4. makes the roadmap arrays from the valid motions and hands them, with the candidate motions
   and their verdicts (:class:`~ahmp_ompl.roadmap.replay.ReplayAnswers`), to a resumed
   :class:`~ahmp_ompl.roadmap.RoadmapBuilder`. OMPL's PRM is given the roadmap only when it is
   first needed (the builder's ``prm``, later growth): by replay, in which PRM asks its own
   questions and gets the answers computed above; a question not computed above goes to the
   real motion validator, and PRM's graph is then exported instead of taken as the arrays'.

The roadmap, its PRM and the builder (for later growth) are those of an uninterrupted
``RoadmapBuilder.grow`` with the same seed: tested state for state.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Generator, Iterable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..collision.certificate import FreeSpaceCertificate
from ..errors import OptionsError
from ..space import PlanningContext
from .blocks import BlockValidator
from .builder import _MAX_CONSECUTIVE_SAMPLE_FAILURES, RoadmapBuilder
from .graph import Roadmap, RoadmapOptions
from .replay import ReplayAnswers
from .sampler import SeededValidStateSampler
from .shard import BlockExecutor, BlockResult, ValidationSpec

logger = logging.getLogger(__name__)

#: Milestones per validation block: the unit of work handed to the executor and the interval at
#: which the termination condition is polled (~0.1-0.3 s of work each on the UVMS).
BLOCK_MILESTONES = 1000

#: A map-like callable: ``executor(fn, blocks)`` yields ``fn(block)`` for every block, in order.
MapExecutor = Callable[[Callable[[Any], Any], Iterable[Any]], Iterable[Any]]
#: What validates the blocks: a map-like callable (in this process) or a block executor (workers).
Executor = MapExecutor | BlockExecutor


@dataclass
class BatchStats:
    """What a batched build did (for benchmarks and logs).

    Attributes:
        draws: uniform draws tested as milestones (by the exact checker).
        motions: candidate motions checked; valid_motions: of those, valid.
        states: states on the candidate motions; evaluated: states the certificate evaluated
        (motion states, and milestones whose pair margins it computed once for their motions);
        exact_checks: states decided by the exact checker (draws and motion states).
        seconds: wall time per phase (sample, validate, end: the roadmap arrays and the answers
            of the replay into OMPL's PRM, which is deferred to the first use of the PRM).
    """

    draws: int = 0
    motions: int = 0
    valid_motions: int = 0
    states: int = 0
    evaluated: int = 0
    exact_checks: int = 0
    seconds: dict[str, float] | None = None


def _exact_free(ctx: PlanningContext, qs: np.ndarray) -> np.ndarray:
    """Exact validity (``not in_collision``) of each row of ``qs`` with the planning checker."""
    checker = ctx.checker
    return np.array([not checker.in_collision(q) for q in qs], dtype=bool)


def _sample(ctx: PlanningContext, sampler: SeededValidStateSampler, n_target: int,
            stats: BatchStats) -> tuple[np.ndarray, dict[str, Any], bool]:
    """The first ``n_target`` valid draws of ``sampler``'s stream, the sampler's resume state
    after the last of them, and whether the stream ran dry (too many invalid draws).

    Draws go straight to the exact checker: for isolated states it is cheaper than the
    certificate, whose horizons pay off along motions (49,152 draws for 30,000 milestones on the
    UVMS: 0.4 s exact against 2.2 s certificate + exact for the 38 % it left, same verdicts)."""
    attempts = int(sampler.getNrAttempts())
    limit = attempts * _MAX_CONSECUTIVE_SAMPLE_FAILURES
    rows: list[np.ndarray] = []
    have = 0
    run = 0  # invalid draws since the last valid one
    state: dict[str, Any] = {}
    while have < n_target:
        sampler._draw_block()
        block = np.asarray(sampler._buffer, dtype=float)
        ok = _exact_free(ctx, block)
        stats.draws += len(block)
        stats.exact_checks += len(block)
        idx = np.flatnonzero(ok)
        gaps = np.diff(np.concatenate([[-1], idx])) - 1  # invalid draws before each valid one
        gaps[0] += run
        dry = np.flatnonzero(gaps >= limit)
        take = min(len(idx), n_target - have)
        if dry.size and dry[0] < take:
            take = int(dry[0])
            rows.append(block[idx[:take]])
            have += take
            logger.warning("batched roadmap: sampler failures (free space nearly empty?) after %d milestones", have)
            return np.concatenate(rows) if rows else np.zeros((0, block.shape[1])), state, True
        rows.append(block[idx[:take]])
        have += take
        if have >= n_target:
            sampler._pos = int(idx[take - 1]) + 1
            state = sampler.resume_state()
            state["consecutive_failures"] = 0
            break
        run = (run + len(block)) if not idx.size else len(block) - 1 - int(idx[-1])
        if run >= limit:
            return np.concatenate(rows), state, True
    return np.concatenate(rows), state, False


def _serial(fn: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[Any]:
    return map(fn, items)


def _block_results(executor: Executor | None, ctx: PlanningContext, check: BlockValidator, k: int,
                   spans: list[tuple[int, int]]) -> Generator[BlockResult, None, None]:
    """The blocks' answers in span order: ``check`` through a map-like ``executor`` here, or a
    :class:`BlockExecutor`'s workers built from this context's spec (closing this iterator
    closes the executor's, so a build stopped early cancels the blocks not started)."""
    if isinstance(executor, BlockExecutor):
        yield from executor.validate_blocks(ValidationSpec.from_context(ctx, k), check.verts, spans)
        return
    run = executor if executor is not None else _serial
    yield from run(check, spans)


def build_roadmap_batched(
    ctx: PlanningContext,
    options: RoadmapOptions | None = None,
    *,
    target: int | None = None,
    ptc: Callable[[], bool] | None = None,
    progress: Callable[[int, int], None] | None = None,
    executor: Executor | None = None,
    stats: BatchStats | None = None,
) -> RoadmapBuilder | None:
    """Build the seeded roadmap of ``options`` on ``ctx`` in bulk (see the module docstring);
    the returned builder holds the roadmap (:attr:`RoadmapBuilder.roadmap`) and the PRM, and
    continues growth like any builder. ``None`` when the certificate does not apply (robot or
    scene not modelled): use :class:`RoadmapBuilder` then.

    Args:
        ctx: the planning context (its ``si`` gets the PRM).
        options: roadmap options; the seeded sampler is required.
        target: milestones to build (default ``options.max_samples``).
        ptc: polled between blocks; growth then stops at a block boundary (``complete=False``).
        progress: ``progress(milestones, target)`` after each block.
        executor: ``map``-like callable for the validation blocks (default: in this thread),
            or a :class:`~ahmp_ompl.roadmap.shard.BlockExecutor` (worker processes, Ray actors).
        stats: filled with counts and phase times when given.

    Raises:
        RoadmapBuildError: a worker of a block executor failed (the message names the block).
    """
    opts = options if options is not None else RoadmapOptions()
    if opts.sampler != "seeded" or opts.seed is None:
        raise OptionsError("a batched roadmap build needs the seeded sampler with a fixed seed")
    cert = FreeSpaceCertificate.build(ctx.checker)
    if cert is None:
        return None
    st = stats if stats is not None else BatchStats()
    st.seconds = {}
    n_target = opts.max_samples if target is None else max(int(target), 1)
    t0 = time.perf_counter()
    sampler = SeededValidStateSampler(ctx.si, np.random.default_rng(opts.seed))
    verts, state, _dry = _sample(ctx, sampler, n_target, st)
    st.seconds["sample"] = time.perf_counter() - t0
    t1 = time.perf_counter()
    check = BlockValidator(ctx, cert, verts, opts.k_neighbors)
    spans = [(lo, min(lo + BLOCK_MILESTONES, len(verts))) for lo in range(0, len(verts), BLOCK_MILESTONES)]
    srcs: list[np.ndarray] = []
    dsts: list[np.ndarray] = []
    oks: list[np.ndarray] = []
    built = 0
    results = _block_results(executor, ctx, check, opts.k_neighbors, spans)
    for ea, eb, valid, (n_states, evaluated, exact) in results:
        st.motions += len(ea)
        st.valid_motions += int(valid.sum())
        st.states += n_states
        st.evaluated += evaluated
        st.exact_checks += exact
        srcs.append(ea)
        dsts.append(eb)
        oks.append(valid)
        built = int(eb.max()) + 1 if len(eb) else built + BLOCK_MILESTONES
        if progress is not None:
            progress(min(built, len(verts)), n_target)
        if ptc is not None and ptc() and built < len(verts):
            break
    results.close()  # stopped early: the workers' blocks not started are cancelled
    built = min(built, len(verts))
    st.seconds["validate"] = time.perf_counter() - t1
    t2 = time.perf_counter()
    if built < len(verts):  # stopped early: the sampler state after milestone `built` is redrawn
        verts = verts[:built]
        sampler2 = SeededValidStateSampler(ctx.si, np.random.default_rng(opts.seed))
        _v, state, _ = _sample(ctx, sampler2, built, BatchStats())
    a = np.concatenate(srcs) if srcs else np.zeros(0, dtype=np.int64)
    b = np.concatenate(dsts) if dsts else np.zeros(0, dtype=np.int64)
    ok = np.concatenate(oks) if oks else np.zeros(0, dtype=bool)
    edge = ok & (b < built)
    roadmap = _csr_roadmap(ctx, verts, a[edge], b[edge], opts.seed, complete=built >= opts.max_samples)
    state = {**state, "seed": opts.seed, "k_neighbors": opts.k_neighbors, "milestones": int(len(verts))}
    answers = ReplayAnswers.from_candidates(built, a, b, ok)
    builder = RoadmapBuilder.resume(ctx.si, opts, roadmap, state, answers=answers)  # PRM replayed when needed
    st.seconds["end"] = time.perf_counter() - t2
    logger.info("batched roadmap: %d milestones, %d/%d valid motions, %d states (%d evaluated, %d exact) in %s",
                len(verts), st.valid_motions, st.motions, st.states, st.evaluated, st.exact_checks,
                {k: round(v, 2) for k, v in st.seconds.items()})
    return builder


def _csr_roadmap(ctx: PlanningContext, verts: np.ndarray, a: np.ndarray, b: np.ndarray, seed: int, *,
                 complete: bool) -> Roadmap:
    import scipy.sparse as sp  # noqa: PLC0415 - deferred (import time)

    from ..ompl_state import SpaceMetric  # noqa: PLC0415

    n = len(verts)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    metric = SpaceMetric.from_space(ctx.si.getStateSpace())
    w = metric.distance(verts[lo], verts[hi]) if lo.size else np.zeros(0)
    m = sp.csr_matrix((np.concatenate([w, w]), (np.concatenate([lo, hi]), np.concatenate([hi, lo]))), shape=(n, n))
    m.sort_indices()
    return Roadmap(verts, m.indptr, m.indices, m.data, metric=metric, complete=complete, seed=seed)
