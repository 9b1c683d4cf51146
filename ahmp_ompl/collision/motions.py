"""Batched straight-motion checks for queries: the same answers as ``si.checkMotion``, cheaper.

A query checks a few dozen straight motions (start and goal connections, the direct motion,
highway ramps and their shortcuts, a cached path's re-validation). Each motion is checked at the
states OMPL's ``DiscreteMotionValidator`` checks — ``validSegmentCount`` equal steps, the end
state included, the start state excluded — raised to the checker's certified count, exactly as
:meth:`~ahmp_ompl.collision.CollisionChecker.segment_free` and the batched roadmap build do, so
every accepted motion is collision-free over its whole continuous length. How a state is
decided is what changes:

1. on a long motion (more than :data:`PRECHECK_MIN_STATES` states) the first
   :data:`PRECHECK_STATES` states in OMPL's bisection order (the end state, the midpoint, the
   quarter points) go to the exact planning checker: a colliding motion is almost always
   caught there, where the certificate would evaluate every state near the obstacle;
2. the compiled free-space certificate (:mod:`ahmp_ompl.collision.certificate`: conservative bounding
   volumes, per-pair horizons that clear later states without evaluating them) clears the
   states of the remaining motions in one call;
3. the states it cannot clear go to the exact checker, in bisection order, stopping at the
   first collision.

Certified states are free by the exact checker with its margins (the certificate's guarantee),
so the answer is the exact checker's at every state; only the work differs. Without a
certificate (one not loaded yet, a scene with shapes it does not model, a robot it cannot
describe) every state goes to the exact checker, as :meth:`CollisionChecker.segment_free`.

The certificate's kernels are compiled numba code (loaded from numba's cache, or compiled once
per installation). :meth:`CertifiedMotions.load` imports them (numba's import is ~0.5 s; safe in
a background thread: it does not touch the checker); until then every state goes to the exact
checker, so a query never waits for numba's import. The first batch after that builds the
certificate of the current scene (in the caller's thread, which owns the checker; ~10-20 ms)
and loads its kernels from the cache (~30 ms, once per process); :meth:`CertifiedMotions.prepare`
does both at once (OMPL's untimed ``setup()``). A scene change makes the certificate stale: the
next batch rebuilds it.
"""

from __future__ import annotations

import logging
import threading
from typing import TYPE_CHECKING, Any

import numpy as np

from ..world import TaggedCache, WorldCached
from .checker import CollisionChecker
from .rule import MotionRule, bisection_order, bisection_prefix, interpolate

if TYPE_CHECKING:  # the certificate imports numba (~0.5 s): only where it is built
    from .certificate import FreeSpaceCertificate, VertexMargins

logger = logging.getLogger(__name__)

#: States of each motion checked exactly, in bisection order, before the certificate is asked:
#: on the UVMS tank's query motions 3-7 were fastest (a colliding motion is caught in the end
#: state or one of the first midpoints; a free one costs these few exact checks extra).
PRECHECK_STATES = 5
#: ... and only on motions of more states than this: a short motion (a start or goal joined to
#: a nearby roadmap vertex, 25-50 states on the UVMS) is cleared by the certificate in a few
#: evaluations and rarely collides; the colliding query motions there had 40-700 states.
PRECHECK_MIN_STATES = 64
#: Motion endpoints whose pair margins are kept (per certificate, i.e. per world): a query's
#: motions share their ends (the start and goal with the direct motion, the connections and
#: the highway ramps; a goal is the next leg's start), and the margins of one endpoint cost
#: ~0.2 ms of the ~0.4 ms a short motion's check takes. 125 pairs x 8 B = 1 kB each.
ENDPOINT_MARGINS_CACHE = 4096


class CertifiedMotions:
    """Batched motion checks of one planning checker on one OMPL state space (module docstring).

    Args:
        checker: the planning checker (its margins and certified step).
        space: the OMPL real-vector state space whose ``validSegmentCount`` sets the states.
    """

    def __init__(self, checker: CollisionChecker, space: Any) -> None:
        self.checker = checker
        self._space = space
        #: the certificate (None: it does not model this robot or scene) of the current world
        self._cert: WorldCached[FreeSpaceCertificate | None] = WorldCached(
            lambda: self.checker.scene.world, self._build_certificate)
        self._loaded = threading.Event()
        self._warm = False
        #: set when the kernels could not be loaded: every state goes to the exact checker
        self._disabled = False
        #: pair margins of motion endpoints, tagged with the certificate they were computed by
        self._ends: TaggedCache[np.ndarray] = TaggedCache(ENDPOINT_MARGINS_CACHE)
        self._ends_cert: FreeSpaceCertificate | None = None  # the certificate they belong to

    # ------------------------------------------------------------------ certificate
    @property
    def ready(self) -> bool:
        """True when a certificate of the current scene version is built and its kernels loaded."""
        return self._warm and self._cert.peek() is not None

    def load(self) -> None:
        """Import the certificate and its compiled kernels (numba); any thread."""
        from . import certificate  # noqa: F401, PLC0415 - numba: not at import

        self._loaded.set()

    def build(self) -> FreeSpaceCertificate | None:
        """The certificate of the current scene version (built now if it is stale; ``None``
        when the certificate does not model this robot or scene). Call it from the thread that
        uses the checker: it reads (and may update) the checker's scene."""
        return self._cert.get()

    def _build_certificate(self) -> FreeSpaceCertificate | None:
        from .certificate import FreeSpaceCertificate  # noqa: PLC0415 - numba: not at import

        try:
            return FreeSpaceCertificate.build(self.checker)
        except Exception:  # a robot or scene it mis-handles: every state to the exact checker
            logger.exception("free-space certificate failed to build; motions are checked exactly")
            return None

    def _warm_kernels(self, cert: FreeSpaceCertificate) -> None:
        """Load (or compile, once per installation) the kernels by running them on ``cert`` once."""
        if not self._warm:
            verts = np.zeros((2, self.checker.robot.dof))
            try:
                cert.motions(verts, np.zeros(1, dtype=np.int64), np.ones(1, dtype=np.int64),
                             np.ones(1, dtype=np.int64))
            except Exception:  # kernels that cannot be loaded or compiled: the exact checker only
                logger.exception("free-space certificate kernels failed to load; motions are checked exactly")
                self._disabled = True
                return
            self._warm = True

    def prepare(self) -> None:
        """Import, build and load everything now (OMPL's untimed ``setup()``), so that the next
        batches use the certificate at once."""
        self.load()
        cert = self.build()
        if cert is not None:
            self._warm_kernels(cert)

    def _usable(self) -> FreeSpaceCertificate | None:
        if self._disabled or not self._loaded.is_set():
            return None
        cert = self.build()
        if cert is not None:
            self._warm_kernels(cert)
        return cert if self._warm else None

    # ------------------------------------------------------------------ checks
    def counts(self, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
        """States checked on each motion (:class:`~ahmp_ompl.collision.rule.MotionRule` of the
        space and the checker's certified step)."""
        return MotionRule.for_space(self._space, self.checker.certified_step).counts(starts, ends)

    def valid(self, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
        """Validity of the straight motions ``starts[i] -> ends[i]`` ((m, d) arrays; the start
        states are taken as valid, as OMPL's motion validator takes them)."""
        a = np.ascontiguousarray(np.atleast_2d(starts), dtype=float)
        b = np.ascontiguousarray(np.atleast_2d(ends), dtype=float)
        m = len(a)
        if m == 0:
            return np.zeros(0, dtype=bool)
        counts = self.counts(a, b)
        cert = self._usable()
        if cert is None:
            return np.array([self.checker.segment_free(a[e], b[e], int(counts[e])) for e in range(m)], dtype=bool)
        collide = self.checker.in_collision
        out = np.ones(m, dtype=bool)
        pre = np.where(counts > PRECHECK_MIN_STATES, PRECHECK_STATES, 0)
        for e in np.flatnonzero(pre).tolist():  # 1. the first states of long motions in bisection order, exactly
            n = int(counts[e])
            for q in interpolate(a[e], b[e], n, bisection_prefix(n, PRECHECK_STATES)):
                if collide(q):
                    out[e] = False
                    break
        rest = np.flatnonzero(out & (counts > pre))
        if not rest.size:
            return out
        verts = np.ascontiguousarray(np.vstack([a[rest], b[rest]]))
        r = len(rest)
        ea = np.arange(r, dtype=np.int64)
        first, ks, n_unc, _ = cert.motions(verts, ea, ea + r, counts[rest], self._endpoint_margins(cert, verts))
        for j in np.flatnonzero(n_unc):  # 3. what it cannot clear, exactly
            e = int(rest[j])
            n = int(counts[e])
            done = set(bisection_prefix(n, int(pre[e])))
            unc = ks[first[j]:first[j] + n_unc[j]]
            todo = [k for k in (int(unc[i - 1]) for i in bisection_order(len(unc))) if k not in done]
            for q in interpolate(a[e], b[e], n, todo):
                if collide(q):
                    out[e] = False
                    break
        return out

    def _endpoint_margins(self, cert: FreeSpaceCertificate, verts: np.ndarray) -> VertexMargins:
        """The pair margins of the motion endpoints ``verts``, each endpoint's computed once per
        certificate (the kernel computes the missing rows, which are kept for the next calls).

        They are refined for the longest step any motion may take (the rule's spacing: no motion
        is checked at a longer step), so a kept row serves every later motion from that endpoint.
        A margin refined further is still a lower bound of the pair's distance margin (the
        certificate's guarantee), so the answers are those computed per call, for less work."""
        from .certificate import VertexMargins  # noqa: PLC0415 - numba: not at import

        rule = MotionRule.for_space(self._space, self.checker.certified_step)
        step = rule.longest / rule.factor
        if rule.cert_step > 0.0:
            step = min(step, rule.cert_step)
        if cert is not self._ends_cert:  # a new world's certificate: the kept margins are another scene's
            self._ends.clear()
            self._ends_cert = cert
        ends = VertexMargins(cert, verts, step)
        tag = step
        keys = [row.tobytes() for row in ends.verts]
        for i, key in enumerate(keys):
            hit = self._ends.get(key, tag)
            if hit is not None:
                ends.values[i] = hit
                ends.done[i] = True
        fresh = np.flatnonzero(~ends.done).tolist()
        ends.ensure(np.asarray(fresh, dtype=np.int64))
        for i in fresh:
            self._ends.put(keys[i], tag, ends.values[i].copy())
        return ends

    def motion_valid(self, a: np.ndarray, b: np.ndarray) -> bool:
        """Validity of one straight motion ``a -> b`` (:meth:`valid`)."""
        return bool(self.valid(np.asarray(a, dtype=float)[None, :], np.asarray(b, dtype=float)[None, :])[0])


__all__ = ["PRECHECK_MIN_STATES", "PRECHECK_STATES", "CertifiedMotions"]
