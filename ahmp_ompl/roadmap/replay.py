"""Replaying a stored roadmap into OMPL's PRM: the motion checks PRM asks while the seeded
sampler hands it the stored milestones, answered from arrays.

The Python bindings expose neither ``PRM(PlannerData)`` nor ``addMilestone``, so a PRM holding
a given graph is made by growing it: the sampler hands PRM the stored milestones in order and a
motion validator answers each check ``checkMotion(neighbour, new milestone)`` from what is
known about the pair (:class:`ReplayAnswers`), so PRM's own k-nearest rule rebuilds the graph
without a collision check. What it costs is PRM's own work (its nearest-neighbour structure,
~2 s at 30,000 milestones on this machine) plus one Python call per question; the question
itself is answered in O(1):

* a milestone state is known by identity: nanobind hands C++'s state pointer to Python as the
  same wrapper object while a reference to that wrapper lives, so each milestone's coordinates
  are read once (checked against the stored row) and afterwards found by ``id``;
* the answers of milestone ``m`` are one small dict, keyed by those wrappers' ids, built when
  its first question comes: a question costs one dict lookup.

:class:`ReplayMotionValidator` counts what it answered, so the caller can tell whether PRM's
graph is exactly the stored one (every listed valid pair asked, nothing answered otherwise
"valid") without exporting it.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any

import numpy as np
from ompl import base as ob

from ..ompl_state import leaves_of, read_state

logger = logging.getLogger(__name__)

#: Unknown state wrappers resolved by a scan of the milestone array before an index dict of all
#: milestones is built instead (each scan is O(n d) in numpy; a replay normally needs one: the
#: first milestone is never a "new milestone" of a check, so its wrapper is met first as a
#: neighbour).
_SCANS_BEFORE_INDEX = 64


@dataclass(frozen=True)
class ReplayAnswers:
    """The answers to the motion checks of a replay, milestone by milestone.

    For milestone ``m`` the pairs ``(cand[i], m)``, ``ptr[m] <= i < ptr[m + 1]`` (``cand[i] < m``)
    have the verdicts ``ok[i]``. ``exhaustive`` says what a pair that is not listed means:

    * ``True`` (the stored edges of a roadmap, :meth:`from_roadmap`): the list holds every
      valid pair, so any other pair between stored milestones is "no edge";
    * ``False`` (candidate motions checked in bulk, :meth:`from_candidates`): the list holds the
      pairs PRM is expected to ask; another one is checked by the real motion validator.
    """

    ptr: np.ndarray
    cand: np.ndarray
    ok: np.ndarray
    exhaustive: bool

    @classmethod
    def from_candidates(cls, n: int, earlier: np.ndarray, later: np.ndarray, valid: np.ndarray) -> ReplayAnswers:
        """Answers from candidate motions ``(earlier[i], later[i])`` and their verdicts, for
        ``n`` milestones (pairs with a milestone ``>= n`` are dropped)."""
        a = np.asarray(earlier, dtype=np.int64)
        b = np.asarray(later, dtype=np.int64)
        v = np.asarray(valid, dtype=bool)
        keep = b < n
        a, b, v = a[keep], b[keep], v[keep]
        order = np.argsort(b, kind="stable")
        a, b, v = a[order], b[order], v[order]
        ptr = np.searchsorted(b, np.arange(n + 1), side="left").astype(np.int64)
        return cls(ptr, a, v, exhaustive=False)

    @classmethod
    def from_roadmap(cls, n: int, indptr: np.ndarray, indices: np.ndarray) -> ReplayAnswers:
        """Answers from a roadmap's edges (CSR, both directions stored): for milestone ``m``
        its neighbours ``j < m``, all valid; any other pair is "no edge"."""
        src = np.repeat(np.arange(n, dtype=np.int64), np.diff(indptr))
        ix = np.asarray(indices, dtype=np.int64)
        earlier = ix < src
        return cls.from_candidates(n, ix[earlier], src[earlier], np.ones(int(earlier.sum()), dtype=bool))._exhaustive()

    def _exhaustive(self) -> ReplayAnswers:
        return ReplayAnswers(self.ptr, self.cand, self.ok, exhaustive=True)

    @property
    def n_valid(self) -> int:
        """Pairs listed as valid (the edges of the replayed graph when all are asked)."""
        return int(np.count_nonzero(self.ok))


class ReplayMotionValidator(ob.MotionValidator):
    """Answers PRM's motion checks between replayed milestones from :class:`ReplayAnswers`.

    ``vertices`` are the stored milestones in replay order. PRM asks ``checkMotion(s1, s2)``
    with ``s2`` the milestone being added and ``s1`` one of its nearest earlier milestones.
    A state that is not a stored milestone, or a pair not listed when the answers are not
    exhaustive, goes to ``fallback`` (the motion validator installed before).

    Attributes (counts since construction):
        granted: checks answered "valid" from the list; refused: answered "not valid" from it
        or as an unlisted pair of exhaustive answers; fallback_checks / fallback_valid: checks
        sent to ``fallback`` and how many it found valid.
    """

    def __init__(self, si: ob.SpaceInformation, vertices: np.ndarray, answers: ReplayAnswers, fallback: Any) -> None:
        super().__init__(si)
        self._leaves = leaves_of(si.getStateSpace())
        self._verts = np.asarray(vertices, dtype=np.float64)
        self._rows: list[list[float]] = self._verts.tolist()
        self._ptr: list[int] = answers.ptr.tolist()
        self._cand: list[int] = answers.cand.tolist()
        self._ok: list[bool] = answers.ok.tolist()
        self._exhaustive = answers.exhaustive
        self._fallback = fallback
        #: id(wrapper) -> (wrapper, milestone): the wrapper is kept alive, so its id stays unique
        self._known: dict[int, tuple[ob.State, int]] = {}
        self._wid: list[int] = [0] * len(self._rows)  # milestone -> id of its wrapper (0: not met)
        self._index: dict[tuple[float, ...], int] | None = None
        self._scans = 0
        self._current: ob.State | None = None  # wrapper of the milestone being added
        self._row: dict[int, bool] | None = None  # its answers by wrapper id
        self._m = -1
        self.granted = 0
        self.refused = 0
        self.fallback_checks = 0
        self.fallback_valid = 0

    def release(self) -> None:
        """Drop the state wrappers (call when the replay is over: PRM may free its states)."""
        self._known.clear()
        self._wid = [0] * len(self._rows)
        self._current = None
        self._row = None

    def checkMotion(self, s1: ob.State, s2: ob.State, *rest: Any) -> bool:  # noqa: N802 - OMPL's name
        if s2 is not self._current and not self._enter(s2):
            return self._ask_fallback(s1, s2)
        row = self._row
        assert row is not None
        known = row.get(id(s1))
        if known is None:
            known = self._lookup(s1)
            if known is None:
                return self._ask_fallback(s1, s2)
        if known:
            self.granted += 1
        else:
            self.refused += 1
        return known

    def _lookup(self, s1: ob.State) -> bool | None:
        """The answer for ``(s1, current milestone)`` by milestone index (``s1`` not met before,
        or not a candidate); ``None``: ask the fallback validator."""
        hit = self._known.get(id(s1))
        a = hit[1] if hit is not None else self._resolve(s1)
        if a < 0:
            return None
        for i in range(self._ptr[self._m], self._ptr[self._m + 1]):
            if self._cand[i] == a:
                return self._ok[i]
        return False if self._exhaustive else None

    def _ask_fallback(self, s1: ob.State, s2: ob.State) -> bool:
        ok = bool(self._fallback.checkMotion(s1, s2))
        self.fallback_checks += 1
        self.fallback_valid += int(ok)
        return ok

    def _enter(self, s2: ob.State) -> bool:
        """``s2`` is a milestone met for the first time as the one being added: find it (the next
        one in replay order, normally) and make its answers current."""
        self._current, self._row = None, None
        m = self._find(read_state(self._leaves, s2), self._m + 1)
        if m < 0:
            return False
        self._remember(s2, m)
        self._current, self._m = s2, m
        self._row = self._answers_of(m)
        return True

    def _remember(self, wrapper: ob.State, m: int) -> None:
        self._known[id(wrapper)] = (wrapper, m)
        self._wid[m] = id(wrapper)

    def _answers_of(self, m: int) -> dict[int, bool]:
        """Milestone ``m``'s answers by wrapper id (candidates not met yet are left out: a
        question about one resolves it and asks again)."""
        wid, lo, hi = self._wid, self._ptr[m], self._ptr[m + 1]
        return {wid[j]: ok for j, ok in zip(self._cand[lo:hi], self._ok[lo:hi], strict=True) if wid[j]}

    def _resolve(self, s1: ob.State) -> int:
        """The milestone of a wrapper not met before (-1 if it is no stored milestone)."""
        row = read_state(self._leaves, s1)
        lo, hi = self._ptr[self._m], self._ptr[self._m + 1]
        a = -1
        for j in self._cand[lo:hi]:  # normally one of the current milestone's candidates
            if self._rows[j] == row:
                a = j
                break
        if a < 0:
            a = self._find(row, -1)
        if a >= 0:
            self._remember(s1, a)
            self._row = self._answers_of(self._m)
        return a

    def _find(self, row: list[float], hint: int) -> int:
        """Index of the stored milestone with coordinates ``row`` (``hint`` tried first)."""
        rows = self._rows
        if 0 <= hint < len(rows) and rows[hint] == row:
            return hint
        if self._index is None and self._scans >= _SCANS_BEFORE_INDEX:
            self._index = {tuple(r): i for i, r in enumerate(rows)}
        if self._index is not None:
            return self._index.get(tuple(row), -1)
        self._scans += 1
        hits = np.flatnonzero(np.all(self._verts == np.asarray(row, dtype=np.float64), axis=1))
        return int(hits[0]) if hits.size else -1
