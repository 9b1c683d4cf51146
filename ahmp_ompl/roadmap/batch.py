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

Interruptions. The termination condition is polled while drawing and between blocks; in this
thread the blocks are sized to about :data:`BLOCK_TARGET_S` of work when a condition is given,
so a build stops within about that much past it (the first block is small:
:data:`FIRST_BLOCK_MILESTONES`). ``checkpoint`` receives the partial roadmap of the blocks
validated so far every :data:`CHECKPOINT_INTERVAL_S` or so, and ``resume`` continues such a
partial roadmap: its blocks are not validated again, and the result is the roadmap of one
uninterrupted build.
"""

from __future__ import annotations

import logging
import os
import signal
import time
from collections.abc import Callable, Generator, Iterable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..collision.certificate import FreeSpaceCertificate
from ..errors import OptionsError
from ..space import PlanningContext
from .blocks import BlockValidator, candidate_motions
from .builder import _MAX_CONSECUTIVE_SAMPLE_FAILURES, RoadmapBuilder
from .graph import Roadmap, RoadmapOptions
from .replay import ReplayAnswers
from .sampler import SeededValidStateSampler
from .shard import BlockExecutor, BlockResult, ValidationSpec

logger = logging.getLogger(__name__)

#: Milestones per validation block: the unit of work handed to the executor and the interval at
#: which the termination condition is polled (~0.1-0.3 s of work each on the UVMS).
BLOCK_MILESTONES = 1000
#: Milestones of the first block: what a build with an already expired termination condition
#: still validates, so that a tiny budget grows a tiny roadmap (the first milestones' motions are
#: the longest: ~5 ms of work per milestone on the UVMS, against ~0.5 ms later). Also the
#: smallest block sized by time.
FIRST_BLOCK_MILESTONES = 10
#: Draws checked at once while sampling (~2 ms on the UVMS): a small build checks few.
_DRAW_CHUNK = 256
#: Seconds of work per block in this thread while a termination condition is given: the later
#: blocks are sized from the measured time per milestone, so a build overshoots its condition
#: by about this much (OMPL's planners check theirs between iterations).
BLOCK_TARGET_S = 0.02
#: Seconds between checkpoints of the validated blocks (a build killed loses at most this much).
CHECKPOINT_INTERVAL_S = 5.0
#: A checkpoint waits at least this many times its own cost (arrays + store write), so saving
#: costs at most ~1/20 of the build.
CHECKPOINT_COST_FACTOR = 20.0
#: Test hook: ``"K:SIGNAL"`` (e.g. ``3:SIGKILL``) sends SIGNAL to this process right after the
#: K-th block of a build was validated and checkpointed: a deterministic interruption for tests.
SIGNAL_AFTER_BLOCK_ENV = "AHMP_TEST_SIGNAL_AFTER_BLOCK"
#: Receives the partial roadmap and its resume state (for RoadmapBuilder.resume) at a checkpoint.
Checkpoint = Callable[[Roadmap, dict[str, Any]], None]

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


class _DrawTrace:
    """Where each valid draw of a sampling run lies in the sampler's stream: per block of uniform
    draws, the generator state before and after it, and the positions of the valid draws taken
    from it; :meth:`state_at` is then the sampler's resume state after any milestone."""

    def __init__(self) -> None:
        self.first: list[int] = []  # milestones before each block
        self.before: list[dict[str, Any]] = []
        self.after: list[dict[str, Any]] = []
        self.taken: list[np.ndarray] = []

    def add(self, first: int, before: dict[str, Any], after: dict[str, Any], taken: np.ndarray) -> None:
        self.first.append(first)
        self.before.append(before)
        self.after.append(after)
        self.taken.append(taken)

    def state_at(self, m: int) -> dict[str, Any]:
        """The resume state of the sampler right after it handed out milestone ``m`` (1-based:
        ``m`` milestones drawn); ``{}`` for ``m`` 0."""
        if m <= 0:
            return {}
        blk = int(np.searchsorted(np.asarray(self.first), m, side="left")) - 1
        while len(self.taken[blk]) < m - self.first[blk]:
            blk += 1
        pos = int(self.taken[blk][m - self.first[blk] - 1]) + 1
        return {"block_state": self.before[blk], "pos": pos, "rng_state": self.after[blk], "consecutive_failures": 0}


def _sample(ctx: PlanningContext, sampler: SeededValidStateSampler, n_target: int, stats: BatchStats,
            ptc: Callable[[], bool] | None = None, at_least: int = 0) -> tuple[np.ndarray, _DrawTrace, bool]:
    """The first ``n_target`` valid draws of ``sampler``'s stream (fewer when ``ptc`` fires once
    ``at_least`` are drawn), where they lie in it, and whether the stream ran dry (too many
    invalid draws).

    Draws go straight to the exact checker: for isolated states it is cheaper than the
    certificate, whose horizons pay off along motions (49,152 draws for 30,000 milestones on the
    UVMS: 0.4 s exact against 2.2 s certificate + exact for the 38 % it left, same verdicts)."""
    attempts = int(sampler.getNrAttempts())
    limit = attempts * _MAX_CONSECUTIVE_SAMPLE_FAILURES
    rows: list[np.ndarray] = []
    trace = _DrawTrace()
    have = 0
    run = 0  # invalid draws since the last valid one
    dim = int(ctx.si.getStateDimension())
    while have < n_target:
        before = dict(sampler._rng.bit_generator.state)
        sampler._draw_block()
        after = dict(sampler._rng.bit_generator.state)
        block = np.asarray(sampler._buffer, dtype=float)
        ok = np.zeros(len(block), dtype=bool)
        checked = 0
        stopped = False
        while checked < len(block):  # in chunks: a small build does not check a whole block of draws
            end = min(len(block), checked + _DRAW_CHUNK)
            ok[checked:end] = _exact_free(ctx, block[checked:end])
            checked = end
            found = have + int(np.count_nonzero(ok[:checked]))
            if found >= n_target:
                break
            if ptc is not None and found >= at_least and ptc():
                stopped = True
                break
        block = block[:checked]
        ok = ok[:checked]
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
            trace.add(have, before, after, idx[:take])
            have += take
            logger.warning("batched roadmap: sampler failures (free space nearly empty?) after %d milestones", have)
            return np.concatenate(rows) if rows else np.zeros((0, dim)), trace, True
        rows.append(block[idx[:take]])
        trace.add(have, before, after, idx[:take])
        have += take
        if have >= n_target or stopped:
            break
        run = (run + len(block)) if not idx.size else len(block) - 1 - int(idx[-1])
        if run >= limit:
            return np.concatenate(rows), trace, True
    return (np.concatenate(rows) if rows else np.zeros((0, dim))), trace, False


def _spans(lo: int, hi: int) -> list[tuple[int, int]]:
    """Fixed blocks from milestone ``lo`` to ``hi``: a small first one, then BLOCK_MILESTONES."""
    out = []
    size = FIRST_BLOCK_MILESTONES
    while lo < hi:
        out.append((lo, min(lo + size, hi)))
        lo += size
        size = BLOCK_MILESTONES
    return out


def _timed_blocks(check: BlockValidator, lo: int, hi: int) -> Iterator[tuple[tuple[int, int], BlockResult]]:
    """Blocks validated in this thread, each sized to about BLOCK_TARGET_S from the time per
    milestone measured so far (between FIRST_BLOCK_MILESTONES and BLOCK_MILESTONES)."""
    size = FIRST_BLOCK_MILESTONES
    while lo < hi:
        span = (lo, min(lo + size, hi))
        t = time.perf_counter()
        result = check(span)
        per = max(time.perf_counter() - t, 1e-9) / (span[1] - span[0])
        size = int(min(BLOCK_MILESTONES, max(FIRST_BLOCK_MILESTONES, BLOCK_TARGET_S / per)))
        yield span, result
        lo = span[1]


def _block_results(executor: Executor | None, ctx: PlanningContext, check: BlockValidator, k: int, lo: int,
                   hi: int, timed: bool) -> Generator[tuple[tuple[int, int], BlockResult], None, None]:
    """The blocks (span, answers) from milestone ``lo`` to ``hi``, in span order: ``check`` in this
    thread (``timed``: blocks sized by time, see :func:`_timed_blocks`), through a map-like
    ``executor``, or a :class:`BlockExecutor`'s workers built from this context's spec (closing
    this iterator closes the executor's, so a build stopped early cancels the blocks not
    started)."""
    if executor is None and timed:
        yield from _timed_blocks(check, lo, hi)
        return
    spans = _spans(lo, hi)
    if isinstance(executor, BlockExecutor):
        results = executor.validate_blocks(ValidationSpec.from_context(ctx, k), check.verts, spans)
    else:
        results = iter((executor if executor is not None else map)(check, spans))
    try:
        yield from zip(spans, results, strict=False)
    finally:
        close = getattr(results, "close", None)
        if close is not None:
            close()


def build_roadmap_batched(
    ctx: PlanningContext,
    options: RoadmapOptions | None = None,
    *,
    target: int | None = None,
    ptc: Callable[[], bool] | None = None,
    progress: Callable[[int, int], None] | None = None,
    executor: Executor | None = None,
    stats: BatchStats | None = None,
    resume: Roadmap | None = None,
    checkpoint: Checkpoint | None = None,
) -> RoadmapBuilder | None:
    """Build the seeded roadmap of ``options`` on ``ctx`` in bulk (see the module docstring);
    the returned builder holds the roadmap (:attr:`RoadmapBuilder.roadmap`) and the PRM, and
    continues growth like any builder. ``None`` when the certificate does not apply (robot or
    scene not modelled): use :class:`RoadmapBuilder` then.

    Args:
        ctx: the planning context (its ``si`` gets the PRM).
        options: roadmap options; the seeded sampler is required.
        target: milestones to build (default ``options.max_samples``).
        ptc: polled while drawing and between blocks; growth then stops at a block boundary
            (``complete=False``), at least the first block validated.
        progress: ``progress(milestones, target)`` after each block.
        executor: ``map``-like callable for the validation blocks (default: in this thread),
            or a :class:`~ahmp_ompl.roadmap.shard.BlockExecutor` (worker processes, Ray actors).
        stats: filled with counts and phase times when given.
        resume: a partial roadmap of the same seed and ``k_neighbors`` (an earlier build
            stopped or killed): its milestones and edges are kept, the build continues after them.
        checkpoint: called with the partial roadmap and its resume state every
            :data:`CHECKPOINT_INTERVAL_S` or so (to save it: a build killed then resumes there).

    Raises:
        RoadmapBuildError: a worker of a block executor failed (the message names the block).
        OptionsError: ``resume`` is not a partial roadmap of this seed's stream.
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
    start = resume.n_vertices if resume is not None else 0
    t0 = time.perf_counter()
    sampler = SeededValidStateSampler(ctx.si, np.random.default_rng(opts.seed))
    verts, trace, dry = _sample(ctx, sampler, max(n_target, start), st, ptc=ptc, at_least=start + FIRST_BLOCK_MILESTONES)
    st.seconds["sample"] = time.perf_counter() - t0
    t1 = time.perf_counter()
    srcs: list[np.ndarray] = []
    dsts: list[np.ndarray] = []
    oks: list[np.ndarray] = []
    if resume is not None:
        ea, eb, valid = _resumed_candidates(verts, resume, opts.k_neighbors)
        srcs.append(ea)
        dsts.append(eb)
        oks.append(valid)
    check = BlockValidator(ctx, cert, verts, opts.k_neighbors)
    built = start
    saver = _Checkpointer(ctx, opts, checkpoint, trace)
    hook = _signal_hook()
    results = _block_results(executor, ctx, check, opts.k_neighbors, start, len(verts), ptc is not None)
    for n_blocks, (span, (ea, eb, valid, (n_states, evaluated, exact))) in enumerate(results, start=1):
        st.motions += len(ea)
        st.valid_motions += int(valid.sum())
        st.states += n_states
        st.evaluated += evaluated
        st.exact_checks += exact
        srcs.append(ea)
        dsts.append(eb)
        oks.append(valid)
        built = span[1]
        saver.maybe(verts, built, srcs, dsts, oks, force=hook is not None and hook[0] == n_blocks)
        if progress is not None:
            progress(built, n_target)
        if hook is not None and hook[0] == n_blocks:
            os.kill(os.getpid(), hook[1])
        if ptc is not None and built < len(verts) and ptc():
            break
    results.close()  # stopped early: the workers' blocks not started are cancelled
    st.seconds["validate"] = time.perf_counter() - t1
    t2 = time.perf_counter()
    verts = verts[:built]
    a, b, ok = _joined(srcs, dsts, oks)
    edge = ok & (b < built)
    roadmap = _csr_roadmap(ctx, verts, a[edge], b[edge], opts.seed, complete=built >= opts.max_samples)
    state = {} if dry and built == len(verts) and built < n_target else trace.state_at(built)
    state = {**state, "seed": opts.seed, "k_neighbors": opts.k_neighbors, "milestones": int(len(verts))}
    answers = ReplayAnswers.from_candidates(built, a, b, ok)
    builder = RoadmapBuilder.resume(ctx.si, opts, roadmap, state, answers=answers)  # PRM replayed when needed
    st.seconds["end"] = time.perf_counter() - t2
    logger.info("batched roadmap: %d milestones%s, %d/%d valid motions, %d states (%d evaluated, %d exact) in %s",
                len(verts), f" ({start} resumed)" if start else "", st.valid_motions, st.motions, st.states,
                st.evaluated, st.exact_checks, {k: round(v, 2) for k, v in st.seconds.items()})
    return builder


def _joined(srcs: list[np.ndarray], dsts: list[np.ndarray], oks: list[np.ndarray]) -> tuple[np.ndarray, ...]:
    a = np.concatenate(srcs) if srcs else np.zeros(0, dtype=np.int64)
    b = np.concatenate(dsts) if dsts else np.zeros(0, dtype=np.int64)
    ok = np.concatenate(oks) if oks else np.zeros(0, dtype=bool)
    return a, b, ok


def _resumed_candidates(verts: np.ndarray, resume: Roadmap, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The candidate motions of the resumed milestones and their verdicts (valid: an edge of
    ``resume``), computed again (k-d trees, no collision check).

    Raises:
        OptionsError: ``resume`` is not a prefix of this seed's roadmap.
    """
    n = resume.n_vertices
    if len(verts) < n or not np.array_equal(verts[:n], resume.vertices):
        raise OptionsError(f"the partial roadmap of {n} milestones is not the start of this seed's roadmap "
                           "(another seed, robot or scene); rebuild it with --force")
    eas, ebs = [], []
    for lo in range(0, n, BLOCK_MILESTONES):
        ea, eb = candidate_motions(verts, lo, min(lo + BLOCK_MILESTONES, n), k)
        eas.append(ea)
        ebs.append(eb)
    ea = np.concatenate(eas) if eas else np.zeros(0, dtype=np.int64)
    eb = np.concatenate(ebs) if ebs else np.zeros(0, dtype=np.int64)
    src = np.repeat(np.arange(n, dtype=np.int64), np.diff(resume.indptr))
    dst = np.asarray(resume.indices, dtype=np.int64)
    earlier = dst < src
    stored = np.sort(src[earlier] * n + dst[earlier])
    valid = np.isin(eb * n + ea, stored)
    if int(valid.sum()) != stored.size:
        raise OptionsError(f"the partial roadmap of {n} milestones has edges this seed's build does not try "
                           "(another k_neighbors or build); rebuild it with --force")
    return ea, eb, valid


class _Checkpointer:
    """Hands the partial roadmap to ``checkpoint`` now and then (see :data:`CHECKPOINT_INTERVAL_S`)."""

    def __init__(self, ctx: PlanningContext, opts: RoadmapOptions, checkpoint: Checkpoint | None,
                 trace: _DrawTrace) -> None:
        self.ctx, self.opts, self.checkpoint, self.trace = ctx, opts, checkpoint, trace
        self.last = time.perf_counter()
        self.wait = CHECKPOINT_INTERVAL_S

    def maybe(self, verts: np.ndarray, built: int, srcs: list[np.ndarray], dsts: list[np.ndarray],
              oks: list[np.ndarray], *, force: bool = False) -> None:
        if self.checkpoint is None or built >= self.opts.max_samples:
            return  # a complete roadmap is saved by the caller
        now = time.perf_counter()
        if not force and now - self.last < self.wait:
            return
        a, b, ok = _joined(srcs, dsts, oks)
        edge = ok & (b < built)
        partial = _csr_roadmap(self.ctx, verts[:built], a[edge], b[edge], int(self.opts.seed or 0), complete=False)
        state = {**self.trace.state_at(built), "seed": self.opts.seed, "k_neighbors": self.opts.k_neighbors,
                 "milestones": built}
        self.checkpoint(partial, state)
        done = time.perf_counter()
        self.wait = max(CHECKPOINT_INTERVAL_S, CHECKPOINT_COST_FACTOR * (done - now))
        self.last = done
        logger.debug("batched roadmap: checkpoint of %d milestones in %.3f s", built, done - now)


def _signal_hook() -> tuple[int, int] | None:
    """The test hook of :data:`SIGNAL_AFTER_BLOCK_ENV`: (block count, signal number), or ``None``."""
    raw = os.environ.get(SIGNAL_AFTER_BLOCK_ENV)
    if not raw:
        return None
    count, _, name = raw.partition(":")
    try:
        return int(count), int(getattr(signal, name.strip().upper()))
    except (AttributeError, ValueError) as exc:
        raise OptionsError(f"{SIGNAL_AFTER_BLOCK_ENV}={raw!r}: expected 'K:SIGNAL', e.g. '3:SIGKILL'") from exc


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
