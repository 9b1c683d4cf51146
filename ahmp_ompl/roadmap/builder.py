"""OMPL's own PRM and our roadmap arrays: :func:`build_roadmap`, :class:`RoadmapBuilder` (seeded,
resumable) and :func:`roadmap_from_prm`.

The roadmap is the one OMPL's :class:`ompl.geometric.PRM` (Kavraki, Svestka, Latombe, Overmars,
"Probabilistic roadmaps for path planning in high-dimensional configuration spaces", IEEE T-RA 12(4),
1996, doi:10.1109/70.508439) grows to ``max_samples`` milestones with the seeded sampler. The
library builds it with the batched builder (:mod:`ahmp_ompl.roadmap.batch`, the reference path),
which hands it to a :class:`RoadmapBuilder` that creates an ``og.PRM`` only when a caller asks for
one (:attr:`RoadmapBuilder.prm`: the roadmap replayed into it, :mod:`ahmp_ompl.roadmap.replay`).
Growing with OMPL's PRM itself (:meth:`RoadmapBuilder.grow`, :func:`build_roadmap`: PRM's growth,
exported through :class:`ompl.base.PlannerData` into arrays that need no OMPL object afterwards)
is what the batched build is tested against, and the path for problems the batched builder does
not apply to (a plain OMPL problem, OMPL's own sampler, a robot or scene its certificate does not
model).

Determinism: OMPL's global ``ou.RNG.setSeed`` only works before the first random number is drawn
in the process, so :func:`build_roadmap` does not rely on it. It installs a seeded
:class:`SeededValidStateSampler` (numpy ``Generator``) on the ``SpaceInformation`` and only *grows*
the roadmap (PRM's ``expandRoadmap`` uses PRM's internal RNG): same seed, same roadmap, in one
process or across processes.

Binding quirks of OMPL 2.0.1's nanobind wheel this module works around:

* ``StateSpace.copyToReals(list, state)`` fills a temporary copy of the list (the caller's list is
  unchanged) and ``copyFromReals`` crashes the interpreter, so states are read and written by
  index (``state[i]``, ``compound[k]``, ``so2.value``);
* ``PlannerData`` has no ``getEdgeWeight``, so weights are recomputed from the coordinates;
* ``PlannerData.addEdge(v1, v2, edge, weight)`` takes an ``ob.Cost``.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
from ompl import base as ob
from ompl import geometric as og

from ..errors import OptionsError
from ..ompl_state import (
    SpaceMetric,
    leaves_of,
    read_state,
)
from .graph import Roadmap, RoadmapOptions
from .replay import ReplayAnswers, ReplayMotionValidator
from .sampler import SeededValidStateSampler

if TYPE_CHECKING:  # scipy is imported where it is used: ~0.3-0.9 s that a query from memory does not need
    pass

__all__ = [
    "RoadmapBuilder",
    "build_roadmap",
    "roadmap_from_prm",
]

logger = logging.getLogger(__name__)

#: Consecutive failed ``sample()`` calls (each of ``getNrAttempts()`` draws, 100 by default) after
#: which growth stops: the free space is then (nearly) empty and PRM would loop forever.
_MAX_CONSECUTIVE_SAMPLE_FAILURES = 100

#: ``progress`` is called about this many times over a build (plus once at the end).
_PROGRESS_STEPS = 100



# --- building ----------------------------------------------------------------------------------
def build_roadmap(
    si: ob.SpaceInformation,
    options: RoadmapOptions | None = None,
    *,
    ptc: Callable[[], bool] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> tuple[Roadmap, og.PRM]:
    """Grow OMPL's PRM on ``si`` to ``options.max_samples`` milestones and export it to arrays.

    Only PRM's *growth* phase runs (sample a valid state, join it to its ``k_neighbors`` nearest
    milestones with valid straight motions); the expansion phase, which draws from PRM's internal
    unseeded RNG, does not. With ``options.sampler == "seeded"`` a :class:`SeededValidStateSampler`
    is installed on ``si`` for the build, so the same seed gives the same roadmap; afterwards
    ``si``'s valid-state sampler allocator is cleared (back to OMPL's default) and ``si`` set up
    again. A user allocator set before the call is therefore not restored.

    Args:
        si: space information with a validity checker (a Python callback is fine).
        options: roadmap options (default ``RoadmapOptions()``).
        ptc: optional termination condition (a callable returning True to stop, e.g. an
            ``ob.PlannerTerminationCondition``); growth then stops early, ``complete=False``,
            and :class:`RoadmapBuilder` can resume it.
        progress: optional ``progress(milestones, max_samples)`` callback.

    Returns:
        The roadmap and the PRM that grew it (it keeps its graph and sampler, so callers may run
        OMPL's own PRM queries on it: ``clearQuery()`` + ``setProblemDefinition`` + ``solve``).
        With the seeded sampler, vertex ``i`` is PRM's ``i``-th milestone and isolated milestones
        are included (``n_vertices == prm.milestoneCount()``); with OMPL's sampler vertices come
        in PlannerData order and isolated milestones, which PlannerData omits, are missing.
    """
    builder = RoadmapBuilder(si, options)
    return builder.grow(ptc=ptc, progress=progress), builder.prm



class RoadmapBuilder:
    """Grows one OMPL PRM towards ``max_samples`` milestones, possibly over several calls.

    :meth:`grow` stops when the roadmap is complete or the termination condition fires; a later
    call continues the same PRM with the same seeded sampler, so a roadmap grown in several
    chunks equals one grown in a single call (OMPL's "repeated solve() calls continue").

    Across processes: :meth:`resume_state` (JSON-able) and the partial roadmap let
    :meth:`resume` continue in a new process. The Python bindings expose neither
    ``PRM(PlannerData)`` nor ``addMilestone``, so the new PRM's graph is rebuilt by *replay*:
    the seeded sampler hands PRM the stored milestones in order (no validity checks) while a
    motion validator answers the checks between them from the stored edges (no collision
    checks; :mod:`ahmp_ompl.roadmap.replay`); PRM's k-nearest connection rule then reproduces
    the stored graph exactly, and the sampler continues its draw sequence where it stopped. The
    result equals one uninterrupted build with the same seed.

    The replay is lazy: a resumed builder holds the stored roadmap (:attr:`roadmap`) at once, and
    PRM is given it only when someone needs PRM's graph: on first access to :attr:`prm` or at the
    next :meth:`grow`.
    """

    def __init__(self, si: ob.SpaceInformation, options: RoadmapOptions | None = None) -> None:
        self.si = si
        self.options = options if options is not None else RoadmapOptions()
        self.metric = SpaceMetric.from_space(si.getStateSpace())
        self.seed: int | None = self.options.seed
        self._sampler_ref: list[SeededValidStateSampler] = []
        self._rng: np.random.Generator | None = None
        if self.options.sampler == "seeded":
            if self.seed is None:
                self.seed = int(np.random.SeedSequence().generate_state(1, np.uint64)[0] >> np.uint64(1))
                logger.info("roadmap seed drawn from OS entropy: %d", self.seed)
            self._rng = np.random.default_rng(self.seed)
        else:
            self.seed = None
        self._prm: og.PRM | None = None  # created when first needed (grow, prm)
        self.roadmap: Roadmap | None = None
        self._resume_from: tuple[Roadmap, Mapping[str, Any]] | None = None
        self._answers: ReplayAnswers | None = None

    @classmethod
    def resume(
        cls, si: ob.SpaceInformation, options: RoadmapOptions, roadmap: Roadmap,
        state: Mapping[str, Any], *, answers: ReplayAnswers | None = None,
    ) -> RoadmapBuilder:
        """A builder whose next :meth:`grow` continues ``roadmap`` (a partial roadmap with
        seeded-sampler vertex order) from ``state`` (:meth:`resume_state` of the builder that
        grew it, possibly in another process). Nothing is replayed yet (see the class).

        ``answers`` (candidate motions checked in bulk: see :mod:`ahmp_ompl.roadmap.batch`)
        answers the replayed motion checks; a motion between stored vertices that it does not
        hold is then checked by the motion validator instead of being read as "no edge"
        (the default: ``roadmap``'s edges).

        Raises:
            OptionsError: ``options`` do not use the seeded sampler, or their seed or
                ``k_neighbors`` differ from those recorded in ``state`` (the result would not be
                the roadmap of one build).
        """
        if options.sampler != "seeded":
            raise OptionsError("only a roadmap of the seeded sampler can be resumed")
        recorded = (state.get("seed"), state.get("k_neighbors"))
        if recorded != (options.seed, options.k_neighbors):
            raise OptionsError(
                f"the partial roadmap was grown with seed {recorded[0]}, k {recorded[1]}; these "
                f"options have seed {options.seed}, k {options.k_neighbors}"
            )
        if int(state.get("milestones", -1)) != roadmap.n_vertices:
            raise OptionsError(f"resume state records {state.get('milestones')} milestones; the "
                               f"roadmap has {roadmap.n_vertices}")
        builder = cls(si, options)
        builder._answers = answers
        builder._resume_from = (roadmap, state)
        builder.roadmap = roadmap
        return builder

    def resume_state(self) -> dict[str, Any] | None:
        """JSON-able state from which :meth:`resume` continues this build in another process
        (``None`` unless the seeded sampler has run)."""
        if self._resume_from is not None:  # not grown since resuming: hand the state on
            return dict(self._resume_from[1])
        if not self._sampler_ref:
            return None
        return {
            **self._sampler_ref[0].resume_state(),
            "seed": self.seed,
            "k_neighbors": self.options.k_neighbors,
            "milestones": int(self._ompl_prm().milestoneCount()),
        }

    @property
    def prm(self) -> og.PRM:
        """OMPL's PRM holding this builder's roadmap. After :meth:`resume` (and a batched build)
        the stored roadmap is replayed into it here on first access: PRM's own growth work, no
        collision check (~2 s at 30,000 milestones on the UVMS). Until then no ``og.PRM``
        exists (:attr:`has_prm`)."""
        if self._resume_from is not None:
            self.grow(target=self._resume_from[0].n_vertices)
        return self._ompl_prm()

    @property
    def has_prm(self) -> bool:
        """True once this builder has created its ``og.PRM`` (by :meth:`grow` or :attr:`prm`)."""
        return self._prm is not None

    def _ompl_prm(self) -> og.PRM:
        if self._prm is None:
            prm = og.PRM(self.si)
            prm.setMaxNearestNeighbors(self.options.k_neighbors)
            prm.setProblemDefinition(ob.ProblemDefinition(self.si))
            self._prm = prm
        return self._prm

    @property
    def replay_pending(self) -> bool:
        """True while a resumed roadmap has not been replayed into :attr:`prm` yet."""
        return self._resume_from is not None

    @property
    def complete(self) -> bool:
        """True once ``max_samples`` milestones are grown."""
        return self.roadmap is not None and self.roadmap.complete

    def grow(
        self,
        *,
        ptc: Callable[[], bool] | None = None,
        progress: Callable[[int, int], None] | None = None,
        target: int | None = None,
    ) -> Roadmap:
        """Grow to ``target`` milestones (default ``max_samples``; more grows the roadmap past
        it, as OMPL's PRM keeps growing while a query is unsolved) or until ``ptc`` fires;
        return the roadmap exported so far (``complete`` once it holds ``max_samples``)."""
        si, prm, opts = self.si, self._ompl_prm(), self.options
        sampler_ref = self._sampler_ref
        first = not sampler_ref and opts.sampler == "seeded"
        resume, self._resume_from = self._resume_from, None
        n_replay = 0
        previous_mv = None
        replayer: ReplayMotionValidator | None = None
        answers: ReplayAnswers | None = None
        if first:
            rng = self._rng
            assert rng is not None

            def allocate(si_: ob.SpaceInformation) -> ob.ValidStateSampler:
                sampler = SeededValidStateSampler(si_, rng)
                if resume is not None:
                    sampler.restore(resume[1], resume[0].vertices.tolist())
                sampler_ref.append(sampler)
                return sampler

            si.setValidStateSamplerAllocator(allocate)
            if resume is not None:
                stored = resume[0]
                n_replay = stored.n_vertices
                answers = self._answers
                if answers is None:
                    answers = ReplayAnswers.from_roadmap(n_replay, stored.indptr, stored.indices)
                previous_mv = si.getMotionValidator()
                replayer = ReplayMotionValidator(si, stored.vertices, answers, previous_mv)
                si.setMotionValidator(replayer)
                self._answers = None
        n_target = opts.max_samples if target is None else max(int(target), 1)
        done = _GrowthStop(si, prm, n_target, ptc=ptc, progress=progress, sampler_ref=sampler_ref,
                           n_replay=n_replay, replay_validator_of=previous_mv)
        try:
            if not si.isSetup():
                si.setup()
            prm.setup()
            if n_replay or (prm.milestoneCount() < n_target and not (ptc is not None and ptc())):
                prm.growRoadmapPtc(ob.PlannerTerminationCondition(done))
            elif ptc is not None and prm.milestoneCount() < n_target:
                done.stopped_by = "termination condition"
        finally:
            done.end_replay()
            if replayer is not None:
                replayer.release()
            if first:
                # PRM keeps the sampler it allocated; later growth continues its sequence
                si.clearValidStateSamplerAllocator()
                si.setup()
        n_milestones = prm.milestoneCount()
        complete = n_milestones >= opts.max_samples
        if progress is not None:
            progress(n_milestones, n_target)
        if n_replay:
            logger.info("roadmap: replayed %d stored milestones, then grew to %d", n_replay,
                        n_milestones)
        if n_milestones < n_target:
            logger.warning("roadmap growth stopped at %d of %d milestones (%s)",
                           n_milestones, n_target, done.stopped_by)
        if (resume is not None and replayer is not None and answers is not None and n_milestones == n_replay
                and resume[0].metric == self.metric and _replayed_exactly(prm, resume[0], replayer, answers)):
            roadmap = self._adopt(resume[0], complete)  # PRM's graph is the stored one: no export
        else:
            milestones = sampler_ref[0].accepted if sampler_ref else None
            roadmap = roadmap_from_prm(si, prm, self.metric, complete=complete, seed=self.seed,
                                       milestones=milestones)
        logger.info("roadmap: %d milestones, %d exported vertices, %d edges, %d components (seed %s)",
                    n_milestones, roadmap.n_vertices, roadmap.n_edges, roadmap.n_components, self.seed)
        self.roadmap = roadmap
        return roadmap

    def _adopt(self, stored: Roadmap, complete: bool) -> Roadmap:
        """``stored`` (with this builder's metric) as its roadmap; a copy when its flags differ."""
        if stored.complete == complete and stored.seed == self.seed:
            return stored
        return Roadmap(stored.vertices, stored.indptr, stored.indices, stored.weights, stored.component,
                       metric=self.metric, complete=complete, seed=self.seed)



class _GrowthStop:
    """PRM's termination condition during one :meth:`RoadmapBuilder.grow`, polled by
    ``growRoadmapPtc`` after every milestone: reports progress, ends a replay (the real motion
    validator back in place once the ``n_replay`` stored milestones are in; ``ptc`` waits for
    that, the replay is cheap and must finish), then stops at ``n_target`` milestones, when
    ``ptc`` fires, or when the seeded sampler keeps failing (:attr:`stopped_by` says which)."""

    def __init__(
        self, si: ob.SpaceInformation, prm: og.PRM, n_target: int, *, ptc: Callable[[], bool] | None,
        progress: Callable[[int, int], None] | None, sampler_ref: list[SeededValidStateSampler], n_replay: int,
        replay_validator_of: ob.MotionValidator | None,
    ) -> None:
        self.si, self.prm, self.n_target, self.ptc, self.progress = si, prm, n_target, ptc, progress
        self.sampler_ref, self.n_replay = sampler_ref, n_replay
        self._real_validator = replay_validator_of  # set back when the replay ends (None: no replay)
        self._step = max(1, n_target // _PROGRESS_STEPS)
        self._next_report = self._step
        #: why growth stopped short of ``n_target`` ("" if it did not)
        self.stopped_by = ""

    def end_replay(self) -> None:
        """Put the real motion validator back (no-op when no replay is running)."""
        if self._real_validator is not None:
            self.si.setMotionValidator(self._real_validator)
            self._real_validator = None

    def __call__(self) -> bool:
        count = self.prm.milestoneCount()
        if self.progress is not None and count >= self._next_report:
            self.progress(count, self.n_target)
            self._next_report = (count // self._step + 1) * self._step
        if self._real_validator is not None:
            if count < self.n_replay:
                return False
            self.end_replay()
        if count >= self.n_target:
            return True
        if self.ptc is not None and self.ptc():
            self.stopped_by = "termination condition"
            return True
        if self.sampler_ref and self.sampler_ref[0].consecutive_failures >= _MAX_CONSECUTIVE_SAMPLE_FAILURES:
            self.stopped_by = "sampler failures (free space nearly empty?)"
            return True
        return False


def _replayed_exactly(prm: og.PRM, stored: Roadmap, replayer: ReplayMotionValidator, answers: ReplayAnswers) -> bool:
    """True if the replay gave PRM exactly ``stored``'s graph: each pair listed valid was asked
    and granted once (``answers`` lists ``stored``'s edges), no other check was found valid, and
    PRM's edge count agrees. Otherwise (PRM asked other questions than expected; logged) the
    caller exports PRM's graph, which may differ from ``stored``."""
    exact = (replayer.fallback_valid == 0 and replayer.granted == answers.n_valid == stored.n_edges
             and int(prm.edgeCount()) == stored.n_edges)
    if not exact:
        logger.warning("roadmap replay: PRM asked other motions than the stored graph's (%d of %d stored edges "
                       "asked, %d other motions found valid, PRM has %d edges); exporting PRM's graph",
                       replayer.granted, answers.n_valid, replayer.fallback_valid, prm.edgeCount())
    return exact



def roadmap_from_prm(
    si: ob.SpaceInformation,
    prm: og.PRM,
    metric: SpaceMetric | None = None,
    *,
    complete: bool = True,
    seed: int | None = None,
    milestones: list[list[float]] | None = None,
) -> Roadmap:
    """Export a PRM's graph (``prm.getPlannerData``) into a :class:`Roadmap`.

    Edge weights are recomputed from the coordinates with ``metric`` (default: the space's), as
    PlannerData has no weight getter in the bindings. Start/goal milestones that OMPL's own
    ``prm.solve`` added are ordinary vertices here.

    ``milestones``: the states the seeded sampler handed to PRM, in order (PRM adds every one as
    a milestone). When given, vertex ids follow milestone order and the isolated milestones, which
    PlannerData omits, are included; otherwise vertices are in PlannerData order.
    """
    leaves = leaves_of(si.getStateSpace())
    if metric is None:
        metric = SpaceMetric.from_space(si.getStateSpace())
    pd = ob.PlannerData(si)
    prm.getPlannerData(pd)
    n_pd = pd.numVertices()
    rows = [read_state(leaves, pd.getVertex(i).getState()) for i in range(n_pd)]
    src: list[int] = []
    dst: list[int] = []
    for i in range(n_pd):
        for j in pd.getEdges(i):
            if j > i:
                src.append(i)
                dst.append(j)
    a = np.array(src, dtype=np.int64)
    b = np.array(dst, dtype=np.int64)
    perm = None
    if milestones is not None and len(milestones) == prm.milestoneCount():
        where = {tuple(row): k for k, row in enumerate(milestones)}
        found = [where.get(tuple(row), -1) for row in rows]
        if -1 not in found:
            perm = np.array(found, dtype=np.int64)
    if perm is not None and milestones is not None:
        vertices = np.array(milestones, dtype=np.float64).reshape(len(milestones), metric.dim)
        a, b = np.minimum(perm[a], perm[b]), np.maximum(perm[a], perm[b])
    else:
        if milestones is not None:
            logger.warning("could not match PlannerData vertices to sampled milestones; "
                           "keeping PlannerData order (isolated milestones are dropped)")
        vertices = np.array(rows, dtype=np.float64).reshape(n_pd, metric.dim)
    n = vertices.shape[0]
    if a.size:
        a, b = np.unique(np.stack([a, b]), axis=1)
    w = metric.distance(vertices[a], vertices[b]) if a.size else np.zeros(0)
    import scipy.sparse as sp  # noqa: PLC0415 - deferred (import time)

    m = sp.csr_matrix(
        (np.concatenate([w, w]), (np.concatenate([a, b]), np.concatenate([b, a]))), shape=(n, n)
    )
    m.sort_indices()
    return Roadmap(vertices, m.indptr, m.indices, m.data, metric=metric, complete=complete, seed=seed)
