"""Heuristic Motion Space (HMS): the experience database of cached motion primitives.

After Buchholz et al., "Context-Aware Behavior Learning with Heuristic Motion Memory for Underwater
Manipulation" (IROS 2025, arXiv:2507.14099), Sec. III. A *primitive* M_i is a validated path that
AHMP returned: its exact waypoints (start configuration, roadmap vertices, goal configuration), the
roadmap vertex id of each waypoint (-1 for the exact endpoints that are not roadmap vertices), its
metrics (length, energy proxy, execution time, minimum clearance, uses, successes, failures) and the
world version it was last validated against. *Highway nodes* H are the roadmap vertices lying on
primitives; each carries a prior weight w(u), p(u) = w(u) / sum_v w(v).

Prior update (our consistent reading of the paper's p(u) <- p(u) exp(-alpha |Pi|)): every time a
path Pi of length |Pi| is cached or reused, each of its highway nodes gains exp(-alpha |Pi|), so
nodes on many short, often-used paths carry the most prior mass; p is the normalised weight.

Off-ramp selection (design step 3): among highway nodes u with d(u, g) <= tau,

    oNode = argmax_u  p(u) * exp(-lambda * U_u) / (1 + d(u, g)),

U_u the Bayesian-network uncertainty of the best primitive through u. The on-ramp h_s is the vertex
of that primitive nearest to the start s (it must lie within tau of s too, else the next candidate
is tried).

Changes: a primitive's fields are changed only through :meth:`HeuristicMotionSpace.update` (and
:meth:`~HeuristicMotionSpace.use`, :meth:`~HeuristicMotionSpace.record_outcome`, which call it),
which marks it *dirty*; the experience store writes the dirty primitives
(:meth:`~HeuristicMotionSpace.dirty`) and marks them clean. Primitives that came from a store
(:meth:`~HeuristicMotionSpace.from_state`, :meth:`~HeuristicMotionSpace.merge`) start clean.
"""

from __future__ import annotations

import bisect
import heapq
import logging
import math
import time
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import StoreError, UnknownNameError

if TYPE_CHECKING:  # imported where the highway index is built (scipy.spatial: ~0.5 s of import time)
    from scipy.spatial import cKDTree

logger = logging.getLogger(__name__)

#: Field of a primitive record (:meth:`HeuristicMotionSpace.to_state`) holding
#: :attr:`Primitive.chosen_under` as a list of integer lists (stored with the row's extra fields;
#: absent in stores written before it: unknown conditions).
CHOSEN_UNDER_KEY = "chosen_under"
#: Highway nodes up to which the off-ramp candidates near a goal are found by scanning their
#: configurations (~10 us per thousand nodes in 5-D) rather than with a k-d tree, whose build
#: (~0.3-2 ms) is redone after every cached path.
HIGHWAY_SCAN_MAX = 20_000
#: Slack (rad) of the one-pass distance test of the primitives' ends against ``tau``: the exact
#: per-end distance (``math.dist``) then decides, so the candidates are those of a per-end loop.
END_SCAN_SLACK = 1e-9


def _dist(a: list[float], b: list[float]) -> float:
    """Euclidean distance of two configurations given as lists, summed term by term in order
    (as numpy sums a short row: the reuse lookup's answers are those of its former array pass)."""
    total = 0.0
    for x, y in zip(a, b, strict=True):
        total += (x - y) * (x - y)
    return math.sqrt(total)


def _chosen_under(value: Any) -> set[Any]:
    """:attr:`Primitive.chosen_under` from its stored form (``None``: unknown, the empty set)."""
    if value is None:
        return set()
    if not isinstance(value, list | tuple) or not all(isinstance(k, list | tuple) for k in value):
        raise ValueError(f"{CHOSEN_UNDER_KEY} must be a list of integer lists, got {value!r}")
    return {tuple(int(x) for x in k) for k in value}


@dataclass
class Primitive:
    """One cached motion (see the module docstring).

    Attributes:
        pid: unique id within its HMS.
        waypoints: (N, d) configurations, start first.
        vertex_ids: (N,) roadmap vertex id of each waypoint, -1 when it is not a roadmap vertex.
        length: joint-space length.
        energy: energy proxy (weighted L1 joint travel).
        duration: execution time estimate (s).
        min_clearance: smallest robot-obstacle distance at the waypoints (m; ``inf`` without
            obstacles, ``nan`` until first measured).
        world_version: world version the primitive was last validated against.
        uses, successes, failures: how often it was returned / executed successfully / failed.
        created: UNIX time of creation.
        chosen_under: the decision contexts (the planner's discretised evidence and network
            state) under which a fresh plan produced this motion; exact reuse repeats it without
            search only in one of them. Kept in the store with the primitive (the ``extra``
            fields of its row, :data:`CHOSEN_UNDER_KEY`); a primitive from a store written before
            that, or added without a plan, has none: chosen under unknown conditions, it is
            planned afresh rather than repeated.
    """

    pid: int
    waypoints: np.ndarray
    vertex_ids: np.ndarray
    length: float
    energy: float = 0.0
    duration: float = 0.0
    min_clearance: float = math.inf
    world_version: int = 0
    uses: int = 0
    successes: int = 0
    failures: int = 0
    created: float = field(default_factory=time.time)
    chosen_under: set[Any] = field(default_factory=set, compare=False, repr=False)

    @property
    def start(self) -> np.ndarray:
        """First waypoint."""
        return self.waypoints[0]

    @property
    def goal(self) -> np.ndarray:
        """Last waypoint."""
        return self.waypoints[-1]

    def highway_vertices(self) -> np.ndarray:
        """The roadmap vertex ids on this primitive (waypoints that are roadmap vertices)."""
        return self.vertex_ids[self.vertex_ids >= 0]

    def metrics(self) -> dict[str, float]:
        """Metric fields as a dictionary (for stores and ``ahmp inspect``)."""
        return {
            "length": self.length,
            "energy": self.energy,
            "duration": self.duration,
            "min_clearance": self.min_clearance,
            "uses": self.uses,
            "successes": self.successes,
            "failures": self.failures,
        }


#: Fields of a :class:`Primitive` that :meth:`HeuristicMotionSpace.update` changes (the rest —
#: id, waypoints, vertex ids, length, energy, duration — are fixed when it is cached).
UPDATABLE_FIELDS = ("uses", "successes", "failures", "world_version", "min_clearance", "created", "chosen_under")


@dataclass(frozen=True)
class OffRamp:
    """A chosen highway: primitive ``pid`` entered at waypoint ``i_on`` (vertex ``on_vertex``,
    nearest to the start) and left at waypoint ``i_off`` (vertex ``off_vertex``, the oNode); a
    vertex id of -1 marks an exact end configuration of the primitive, not a roadmap vertex.

    ``score_of`` gives the off-ramp's score (the module docstring's argmax value). It is taken
    when :attr:`score` is read: the choice itself may not have needed it (bounds on the
    candidates' uncertainties decided it), and its uncertainty may cost a clearance measurement."""

    pid: int
    i_on: int
    i_off: int
    on_vertex: int
    off_vertex: int
    score_of: Callable[[], float] = field(repr=False, compare=False)

    @property
    def score(self) -> float:
        """p(u) exp(-lambda U_u) / (1 + d(u, g)) of the chosen off-ramp."""
        return self.score_of()


class _GrowingIndex:
    """Rows derived from the primitives (arrays of one row each, or per waypoint): built on first
    read, then extended by the primitives added since, one concatenation per read; a removal
    rebuilds. ``rows_of(pids, old)`` gives the rows of ``pids`` (``old``: the index they extend,
    ``None`` on a build)."""

    def __init__(self, rows_of: Callable[[list[int], tuple[np.ndarray, ...] | None], tuple[np.ndarray, ...]]) -> None:
        self._rows_of = rows_of
        self._value: tuple[np.ndarray, ...] | None = None
        self._pending: list[int] = []

    def added(self, pid: int) -> None:
        if self._value is not None:  # a row more, appended when the index is next read
            self._pending.append(pid)

    def reset(self) -> None:
        self._value = None
        self._pending.clear()

    def get(self, primitives: dict[int, Primitive]) -> tuple[np.ndarray, ...]:
        if self._value is None:
            self._pending.clear()
            self._value = self._rows_of(list(primitives), None)
        elif self._pending:
            new = self._rows_of([p for p in self._pending if p in primitives], self._value)
            self._pending.clear()
            self._value = tuple(np.concatenate([a, b]) for a, b in zip(self._value, new, strict=True))
        return self._value


#: A score's range ``(low, high)`` without asking the network (see ``select_offramp``).
_Bounds = Callable[[], tuple[float, float]]
#: An off-ramp candidate: (score bound, tie-break key, [(pid, waypoint index)], exact score, range).
_Candidate = tuple[float, tuple[int, int], list[tuple[int, int]], Callable[[], float], "_Bounds | None"]


class HeuristicMotionSpace:
    """The HMS over a roadmap of dimension ``dim`` (see the module docstring).

    Args:
        dim: configuration dimension.
        alpha: prior decay per unit of path length in the prior update (>= 0).
    """

    def __init__(self, dim: int, alpha: float = 0.05) -> None:
        self.dim = int(dim)
        self.alpha = float(alpha)
        self.primitives: dict[int, Primitive] = {}
        self.weights: dict[int, float] = {}
        self._through: dict[int, list[tuple[int, int]]] = {}
        self._next_pid = 0
        self._tree: cKDTree | np.ndarray | None = None
        self._tree_ids: np.ndarray = np.zeros(0, dtype=np.int64)
        #: the primitives' ids, their ``(start, goal)`` configurations and their waypoints'
        #: bounding boxes (the off-ramp scan's index), and the ids of the primitives added since
        #: it was built (appended when it is next read)
        self._ends = _GrowingIndex(lambda pids, _old: self._end_rows(pids))
        #: the primitives' ends sorted by their first coordinate (the reuse lookup's bound):
        #: keys, and per key (insertion rank, pid, is-goal-end, the end's coordinates, the other
        #: end's); None: rebuild
        self._end_keys: tuple[list[float], list[tuple[int, int, bool, list[float], list[float]]]] | None = None
        self._end_rank = 0
        #: each primitive's distinct highway nodes (what one use reinforces), per id
        self._nodes: dict[int, list[int]] = {}
        #: every primitive's waypoints stacked (rows, pids, each one's first row, each row's
        #: primitive slot): the nearest-waypoint index, rebuilt after a removal, extended by the
        #: primitives added since it was read (their ids pending)
        self._stack = _GrowingIndex(self._stack_rows)
        #: ids of the primitives changed (or added) since the store last wrote them
        self._dirty: set[int] = set()

    # ------------------------------------------------------------------ content
    def __len__(self) -> int:
        return len(self.primitives)

    def __iter__(self) -> Iterator[Primitive]:
        return iter(list(self.primitives.values()))

    @property
    def highway_nodes(self) -> np.ndarray:
        """Sorted ids of the roadmap vertices on some primitive."""
        return np.array(sorted(self._through), dtype=np.int64)

    def prior(self, u: int) -> float:
        """p(u): normalised prior of highway node ``u`` (0 when it is not a highway node)."""
        total = sum(self.weights.values())
        return self.weights.get(u, 0.0) / total if total > 0 else 0.0

    def primitive_arrays(self, waypoints: np.ndarray, vertex_ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The waypoints (``(n, dim)`` float) and vertex ids (``(n,)`` int) of a primitive, or
        ``ValueError`` when they cannot form one: callers that persist a primitive ask this before
        they write, so a refused path never reaches the experience store."""
        wp = np.array(waypoints, dtype=np.float64).reshape(-1, self.dim)
        vid = np.array(vertex_ids, dtype=np.int64).reshape(-1)
        if len(wp) < 2 or len(wp) != len(vid):
            raise ValueError(
                f"a primitive needs >= 2 waypoints and one vertex id per waypoint, got {len(wp)} waypoint(s) "
                f"and {len(vid)} vertex id(s)"
            )
        return wp, vid

    def add(
        self,
        waypoints: np.ndarray,
        vertex_ids: np.ndarray,
        *,
        length: float,
        energy: float = 0.0,
        duration: float = 0.0,
        min_clearance: float = math.inf,
        world_version: int = 0,
        pid: int | None = None,
        uses: int = 0,
        created: float | None = None,
    ) -> Primitive:
        """Cache a validated path as a new primitive (dirty) and reinforce its highway nodes.

        ``pid``: an id assigned outside (the experience store's, so that processes sharing a
        store never hand out one id twice); ``None`` takes the next id of this HMS's counter.
        ``created``: UNIX time of creation (``None``: now).
        """
        wp, vid = self.primitive_arrays(waypoints, vertex_ids)
        if pid is None:
            pid = self._next_pid
        elif pid in self.primitives:
            raise ValueError(f"primitive id {pid} is already in use")
        prim = Primitive(
            int(pid), wp, vid, float(length), float(energy), float(duration), float(min_clearance), world_version,
            int(uses),
        )
        if created is not None:
            prim.created = float(created)
        self._next_pid = max(self._next_pid, prim.pid + 1)
        self._insert(prim)
        self.reinforce(prim)
        self._dirty.add(prim.pid)
        return prim

    # ------------------------------------------------------------------ changes
    def update(self, prim: Primitive, **changes: Any) -> Primitive:
        """Change fields of ``prim`` (names in :data:`UPDATABLE_FIELDS`) and mark it dirty, so
        the store writes it at its next flush. The one way a primitive changes outside this module."""
        for name in changes:
            if name not in UPDATABLE_FIELDS:
                raise UnknownNameError("primitive field", name, UPDATABLE_FIELDS)
        if self.primitives.get(prim.pid) is not prim:
            raise UnknownNameError("primitive", str(prim.pid), (str(p) for p in self.primitives))
        for name, value in changes.items():
            setattr(prim, name, value)
        self._dirty.add(prim.pid)
        return prim

    def use(self, prim: Primitive, **changes: Any) -> Primitive:
        """One more use of ``prim`` (its prior reinforced), with further :meth:`update` changes."""
        self.reinforce(prim)
        return self.update(prim, uses=prim.uses + 1, **changes)

    def record_outcome(self, prim: Primitive, success: bool) -> Primitive:
        """One execution outcome of ``prim``: its success or failure counter grows by one."""
        if success:
            return self.update(prim, successes=prim.successes + 1)
        return self.update(prim, failures=prim.failures + 1)

    def assume_world(self, world_version: int) -> None:
        """Set every primitive's world version without marking it dirty: world versions count
        within one process, so the stored ones say nothing here (e.g. after loading a store)."""
        for prim in self.primitives.values():
            prim.world_version = int(world_version)

    def dirty(self) -> set[int]:
        """Ids of the primitives changed or added since they were last marked clean."""
        return set(self._dirty)

    def mark_clean(self, pids: Iterable[int] | None = None) -> None:
        """The store wrote these primitives (``None``: all of them)."""
        if pids is None:
            self._dirty.clear()
        else:
            self._dirty.difference_update(pids)

    def _insert(self, prim: Primitive) -> None:
        self.primitives[prim.pid] = prim
        for idx, u in enumerate(prim.vertex_ids.tolist()):
            if u >= 0:
                self._through.setdefault(u, []).append((prim.pid, idx))
        self._nodes[prim.pid] = sorted(set(prim.highway_vertices().tolist()))
        self._tree = None
        if self._end_keys is not None:  # two more keys (rebuilding them sorts every end)
            self._add_end_keys(prim)
        self._stack.added(prim.pid)
        self._ends.added(prim.pid)

    def reinforce(self, prim: Primitive) -> None:
        """Prior update for one use of ``prim``: w(u) += exp(-alpha * length) on its nodes."""
        gain = math.exp(-self.alpha * prim.length)
        nodes = self._nodes.get(prim.pid) if self.primitives.get(prim.pid) is prim else None
        for u in nodes if nodes is not None else set(prim.highway_vertices().tolist()):
            self.weights[u] = self.weights.get(u, 0.0) + gain

    def remove(self, pid: int) -> Primitive:
        """Drop a primitive; highway nodes no other primitive uses leave H."""
        prim = self.primitives.pop(pid)
        self._nodes.pop(pid, None)
        self._dirty.discard(pid)
        for idx, u in enumerate(prim.vertex_ids.tolist()):
            if u < 0:
                continue
            lst = [e for e in self._through.get(u, []) if e != (pid, idx)]
            if lst:
                self._through[u] = lst
            else:
                self._through.pop(u, None)
                self.weights.pop(u, None)
        self._tree = None
        self._ends.reset()
        self._end_keys = None
        self._stack.reset()
        return prim

    def clear(self) -> None:
        """Forget every primitive and highway node."""
        self.__init__(self.dim, self.alpha)  # type: ignore[misc]

    # ------------------------------------------------------------------ queries
    def find_exact(self, start: np.ndarray, goal: np.ndarray, tol: float) -> tuple[Primitive, bool] | None:
        """The best-proven primitive joining ``start`` and ``goal`` (see :meth:`find_exact_all`):
        most net successes, then most uses; ``None`` if there is none."""
        matches = self.find_exact_all(start, goal, tol)
        if not matches:
            return None
        return max(matches, key=lambda m: (m[0].successes - m[0].failures, m[0].uses, -m[0].pid))

    def find_exact_all(self, start: np.ndarray, goal: np.ndarray, tol: float) -> list[tuple[Primitive, bool]]:
        """Every primitive joining ``start`` and ``goal`` within ``tol`` (Euclidean, each end), in
        either direction, as ``(primitive, reversed)`` pairs."""
        if not self.primitives:
            return []
        keys, items = self._end_keys_sorted()
        s = np.asarray(start, dtype=float).tolist()
        # the cheap bound: an end within tol of the start lies within tol of it in the first
        # coordinate, so only the ends in that slice of the sorted keys are measured (none where
        # nothing cached starts or ends at the query's start: the usual case of a new goal)
        lo = bisect.bisect_left(keys, s[0] - tol - END_SCAN_SLACK)
        hi = bisect.bisect_right(keys, s[0] + tol + END_SCAN_SLACK, lo=lo)
        if lo == hi:
            return []
        g = np.asarray(goal, dtype=float).tolist()
        far = tol + END_SCAN_SLACK  # an other end this far from the goal in its first coordinate cannot match
        hits = []
        for rank, pid, at_goal, q, other in items[lo:hi]:
            if abs(other[0] - g[0]) <= far and _dist(q, s) <= tol and _dist(other, g) <= tol:
                hits.append((at_goal, rank, self.primitives[pid]))
        hits.sort(key=lambda h: (h[0], h[1]))  # forward matches first, each in insertion order
        return [(prim, at_goal) for at_goal, _, prim in hits]

    def _end_keys_sorted(self) -> tuple[list[float], list[tuple[int, int, bool, list[float], list[float]]]]:
        """The sorted end keys of :meth:`find_exact_all` (built once, then kept up to date)."""
        if self._end_keys is None:
            self._end_keys = ([], [])
            self._end_rank = 0
            for prim in self.primitives.values():
                self._add_end_keys(prim)
        return self._end_keys

    def _add_end_keys(self, prim: Primitive) -> None:
        assert self._end_keys is not None
        keys, items = self._end_keys
        ends = (prim.start.tolist(), prim.goal.tolist())
        for at_goal in (False, True):
            coords, other = ends[at_goal], ends[not at_goal]
            i = bisect.bisect_right(keys, coords[0])
            keys.insert(i, coords[0])
            items.insert(i, (self._end_rank, prim.pid, at_goal, coords, other))
        self._end_rank += 1

    def _end_index(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The primitives' ids, their ``(start, goal)`` configurations and the bounding boxes of
        their waypoints (lows, highs), ``(n, 2, dim)`` each: built once, then extended by the
        primitives added since (one concatenation per read, not one per added primitive)."""
        pids, ends, boxes = self._ends.get(self.primitives)
        return pids, ends, boxes

    def _end_rows(self, pids: list[int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        prims = [self.primitives[p] for p in pids]
        ends = np.empty((len(prims), 2, self.dim), dtype=np.float64)
        boxes = np.empty((len(prims), 2, self.dim), dtype=np.float64)
        for i, p in enumerate(prims):
            ends[i, 0], ends[i, 1] = p.waypoints[0], p.waypoints[-1]
            p.waypoints.min(axis=0, out=boxes[i, 0])
            p.waypoints.max(axis=0, out=boxes[i, 1])
        return np.array(pids, dtype=np.int64), ends, boxes

    def could_ramp(self, start: np.ndarray, goal: np.ndarray, tau: float) -> bool:
        """False when no primitive's waypoints can lie within ``tau`` of both ``goal`` and
        ``start``, by the bounding boxes of each primitive's waypoints: then
        :meth:`select_offramp` has no candidate it can enter (an off-ramp is a waypoint within
        ``tau`` of the goal, its on-ramp the primitive's waypoint nearest the start, which must
        lie within ``tau`` of it) and returns ``None`` without scanning the highway nodes. One
        vectorised pass over the primitives' boxes; a box is no farther than any waypoint in
        it (in floating point too: each rounding step is monotone; squared distances against
        the squared reach, which :data:`END_SCAN_SLACK` widens by far more than a rounding)."""
        pids, _, boxes = self._end_index()
        if not len(pids):
            return False
        reach = tau + END_SCAN_SLACK
        qs = np.array([goal, start], dtype=np.float64)[:, None, :]  # both ends in one pass
        gap = np.maximum(boxes[None, :, 0] - qs, qs - boxes[None, :, 1])
        np.maximum(gap, 0.0, out=gap)
        return bool(((gap * gap).sum(axis=2) <= reach * reach).all(axis=0).any())

    def _index(self, vertices: np.ndarray) -> tuple[cKDTree | np.ndarray | None, np.ndarray]:
        """The highway nodes' ids and a search structure over their configurations: the
        configurations themselves (a scan) up to :data:`HIGHWAY_SCAN_MAX` nodes, else a k-d tree.
        Rebuilt after each change of the primitives (each leg caches one)."""
        if self._tree is None and self._through:
            ids = self.highway_nodes
            if len(ids) <= HIGHWAY_SCAN_MAX:
                self._tree = np.ascontiguousarray(vertices[ids], dtype=np.float64)
            else:
                from scipy.spatial import cKDTree  # noqa: PLC0415 - deferred: ~0.5 s of import time

                self._tree = cKDTree(vertices[ids])
            self._tree_ids = ids
        return self._tree, self._tree_ids

    def near_highway(self, vertices: np.ndarray, q: np.ndarray, radius: float) -> list[tuple[int, float]]:
        """Highway nodes within ``radius`` of ``q`` (Euclidean), as ``(vertex id, distance)``."""
        index, ids = self._index(vertices)
        if index is None:
            return []
        qa = np.asarray(q, float)
        if isinstance(index, np.ndarray):
            near = ids[np.flatnonzero(np.sqrt(((index - qa) ** 2).sum(axis=1)) <= radius)]
        else:
            hits = index.query_ball_point(qa, r=radius)
            near = ids[np.asarray(hits, dtype=np.int64)] if hits else ids[:0]
        if not len(near):
            return []
        dist = np.linalg.norm(vertices[near] - qa, axis=1)  # one call, not one per hit
        out = [(int(u), float(d)) for u, d in zip(near, dist, strict=True)]
        out.sort(key=lambda t: (t[1], t[0]))
        return out

    def select_offramp(
        self,
        vertices: np.ndarray,
        start: np.ndarray,
        goal: np.ndarray,
        *,
        tau: float,
        lam: float,
        uncertainty: Callable[[Primitive], float],
        usable: Callable[[Primitive], bool] | None = None,
        uncertainty_bounds: Callable[[Primitive], tuple[float, float]] | None = None,
    ) -> OffRamp | None:
        """Choose oNode near ``goal`` and the on-ramp near ``start`` (module docstring).

        Off-ramp candidates are the highway nodes within ``tau`` of the goal and the exact end
        configurations of the primitives (a cached goal is where a new goal near it is most
        likely reached from; an end is not a roadmap vertex, so it is joined to the goal only by
        a straight motion). An end configuration scores with the prior of the highway node next
        to it on its primitive.

        ``uncertainty_bounds(prim)``: ``(lo, hi)`` with ``lo <= uncertainty(prim) <= hi``, known
        without the work ``uncertainty`` may do (a path's clearance measured on first use): a
        candidate whose score is certainly above every other's is chosen without its exact
        uncertainty, and among the primitives through one node the uncertainty is asked only
        when more than one can be entered. The choice is the one of scoring everything.
        """
        if not self.could_ramp(start, goal, tau):  # nothing cached near both ends: no candidate is enterable
            return None
        g = np.asarray(goal, float)
        total = sum(self.weights.values()) or 1.0
        u_cache: dict[int, float] = {}
        b_cache: dict[int, tuple[float, float]] = {}

        def unc(pid: int) -> float:
            if pid not in u_cache:
                u_cache[pid] = float(uncertainty(self.primitives[pid]))
            return u_cache[pid]

        def unc_bounds(pid: int) -> tuple[float, float]:
            if pid in u_cache:
                return u_cache[pid], u_cache[pid]
            if pid not in b_cache:
                assert uncertainty_bounds is not None
                lo, hi = uncertainty_bounds(self.primitives[pid])
                b_cache[pid] = (float(lo), float(hi))
            return b_cache[pid]

        def scored(w: float, d: float, pids: list[int]) -> tuple[Callable[[], float], _Bounds | None]:
            def score() -> float:
                return (w / total) * math.exp(-lam * min(unc(p) for p in pids)) / (1.0 + d)

            if uncertainty_bounds is None:
                return score, None

            def bounds() -> tuple[float, float]:  # monotone in U for lam >= 0: the score's bounds
                lo = min(unc_bounds(p)[0] for p in pids)
                hi = min(unc_bounds(p)[1] for p in pids)
                return (w / total) * math.exp(-lam * hi) / (1.0 + d), (w / total) * math.exp(-lam * lo) / (1.0 + d)

            return score, bounds

        cands: list[_Candidate] = []
        for u, d in self.near_highway(vertices, g, tau):
            through = self._through[u]
            score, bounds = scored(self.weights[u], d, [p for p, _ in through])
            cands.append(((self.weights[u] / total) * 1.0 / (1.0 + d), (0, u), list(through), score, bounds))
        pids, ends, _ = self._end_index()
        near_ends = np.zeros((0, 2), dtype=np.int64)
        if len(pids):  # one distance pass over every end; the exact test below decides
            near_ends = np.argwhere(np.sqrt(((ends - g) ** 2).sum(axis=-1)) <= tau + END_SCAN_SLACK)
        for row, end in near_ends.tolist():
            prim = self.primitives[int(pids[row])]
            last = len(prim.waypoints) - 1
            for idx, nxt in ((0, 1), (last, last - 1))[end:end + 1]:
                if prim.vertex_ids[idx] >= 0:
                    continue  # a vertex end is already a highway candidate
                d = math.dist(prim.waypoints[idx], g)  # ~1 us; np.linalg.norm of one row is ~4 us
                if d > tau:
                    continue
                w = self.weights.get(int(prim.vertex_ids[nxt]), math.exp(-self.alpha * prim.length))
                score, bounds = scored(w, d, [prim.pid])
                cands.append(((w / total) * 1.0 / (1.0 + d), (1, prim.pid * 2 + (idx > 0)), [(prim.pid, idx)],
                              score, bounds))
        near_start: dict[int, tuple[int, float]] | None = None  # the on-ramp of each primitive
        for score, entries in self._by_score(cands, lam):
            enterable: list[tuple[float, int, int, int]] = []
            for pid, i_off in entries:
                prim = self.primitives[pid]
                if near_start is None:
                    near_start = self.nearest_waypoints(start)
                k, dist = near_start[pid]
                if dist > tau or k == i_off:
                    continue
                if usable is not None and not usable(prim):
                    continue
                enterable.append((dist, pid, k, i_off))
            if not enterable:
                continue
            # the least uncertain primitive through the node, then the nearest on-ramp; with
            # bounds, only the primitives that can be the least uncertain are asked exactly
            if len(enterable) > 1 and uncertainty_bounds is not None:
                top = min(unc_bounds(t[1])[1] for t in enterable)
                enterable = [t for t in enterable if unc_bounds(t[1])[0] <= top]
            _, pid, i_on, i_off = (enterable[0] if len(enterable) == 1
                                   else min(enterable, key=lambda t: (unc(t[1]), *t)))
            chosen = self.primitives.get(pid)
            if chosen is None:  # dropped by ``usable`` while scanning
                continue
            return OffRamp(pid, i_on, i_off, int(chosen.vertex_ids[i_on]), int(chosen.vertex_ids[i_off]), score)
        return None

    def nearest_waypoints(self, q: np.ndarray) -> dict[int, tuple[int, float]]:
        """For every primitive, ``pid -> (index, distance)`` of its waypoint nearest to ``q``
        (Euclidean; the first of equally near ones): one distance pass over all cached
        waypoints (an index kept until the primitives change) instead of one per primitive."""
        if not self.primitives:
            return {}
        rows, pids, firsts, owner = self._waypoint_stack()
        dists = np.linalg.norm(rows - np.asarray(q, float), axis=1)  # row by row as per primitive
        least = np.minimum.reduceat(dists, firsts)
        at_least = np.flatnonzero(dists == least[owner])  # sorted, so by primitive slot too
        slots = owner[at_least]
        first_hit = np.flatnonzero(np.concatenate([[True], slots[1:] != slots[:-1]]))  # the first per primitive
        ks = at_least[first_hit] - firsts
        return {int(p): (int(k), float(d)) for p, k, d in zip(pids.tolist(), ks.tolist(), least.tolist(), strict=True)}

    def _waypoint_stack(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The stacked waypoints ``(rows, pids, first row of each, slot of each row)``, in the
        order of :attr:`primitives` (built once, extended by the primitives added since)."""
        rows, pids, firsts, owner = self._stack.get(self.primitives)
        return rows, pids, firsts, owner

    def _stack_rows(self, pids: list[int], old: tuple[np.ndarray, ...] | None) -> tuple[np.ndarray, ...]:
        row0, slot0 = (0, 0) if old is None else (len(old[0]), len(old[1]))  # the rows they extend
        counts = np.array([len(self.primitives[p].waypoints) for p in pids], dtype=np.int64)
        firsts = (row0 + np.concatenate([[0], np.cumsum(counts)[:-1]])).astype(np.int64)
        rows = (np.concatenate([self.primitives[p].waypoints for p in pids]) if pids
                else np.zeros((0, self.dim), dtype=np.float64))
        owner = slot0 + np.repeat(np.arange(len(pids), dtype=np.int64), counts)
        return rows, np.array(pids, dtype=np.int64), firsts, owner

    @staticmethod
    def _by_score(cands: list[_Candidate], lam: float) -> Iterator[tuple[Callable[[], float], list[tuple[int, int]]]]:
        """The candidates ``(bound, tie key, entries, score, bounds)`` in the order of their
        scores (highest first, ties by key), as ``(score, entries)``; each score is computed only
        when its turn may have come, and not at all when bounds decide the turn.

        A score is its bound times exp(-lam U) <= 1 (lam >= 0, U in [0, 1]), so a candidate whose
        bound is below the best score still waiting cannot come first: its uncertainty (the
        network's answer, a cached path's clearance on first use) is not asked until then.
        ``bounds()`` (optional) gives a candidate's score range without that work: one whose low
        end lies above every other candidate's high end comes next whatever its exact score. On a
        tie of values a bound is refined before a score is taken, so the order is the one of
        sorting every score. Any score outside its bounds (lam < 0, U < 0) falls back to exactly that.
        """

        def memo(f: Callable[[], float]) -> Callable[[], float]:
            box: list[float] = []

            def once() -> float:
                if not box:
                    box.append(f())
                return box[0]

            return once

        scores = [memo(c[3]) for c in cands]

        def everything(taken: set[int]) -> Iterator[tuple[Callable[[], float], list[tuple[int, int]]]]:
            rest = [(scores[j](), cands[j][1], j) for j in range(len(cands)) if j not in taken]
            yield from ((scores[j], cands[j][2]) for _, _, j in sorted(rest, key=lambda t: (-t[0], t[1])))

        if lam < 0:
            yield from everything(set())
            return
        taken: set[int] = set()
        low: dict[int, float] = {}
        # states: 0 the candidate's bound, 1 its score's range (low end in ``low``), 2 its exact score
        heap = [(-bound, 0, key, i) for i, (bound, key, _, _, _) in enumerate(cands)]
        heapq.heapify(heap)
        while heap:
            neg, state, key, i = heapq.heappop(heap)
            bound, _, entries, _, bounds = cands[i]
            if state == 2 or (state == 1 and low[i] > (-heap[0][0] if heap else -math.inf)):
                taken.add(i)
                yield scores[i], entries
                continue
            if state == 0 and bounds is not None:
                lo, hi = bounds()
                if hi > bound or lo > hi:  # not bounds after all: take every score, sorted
                    yield from everything(taken)
                    return
                low[i] = lo
                heapq.heappush(heap, (-hi, 1, key, i))
                continue
            value = scores[i]()
            if value > -neg or (state == 1 and value < low[i]):
                yield from everything(taken)
                return
            heapq.heappush(heap, (-value, 2, key, i))

    def segment(self, pid: int, i: int, j: int) -> tuple[np.ndarray, np.ndarray]:
        """Waypoints and vertex ids of primitive ``pid`` from waypoint ``i`` to ``j`` inclusive
        (reversed when ``j < i``)."""
        prim = self.primitives[pid]
        if i <= j:
            return prim.waypoints[i : j + 1], prim.vertex_ids[i : j + 1]
        return prim.waypoints[j : i + 1][::-1], prim.vertex_ids[j : i + 1][::-1]

    # ------------------------------------------------------------------ persistence
    def to_state(self) -> dict[str, Any]:
        """Plain-data snapshot (numpy arrays and JSON-able values) for the experience store."""
        return {
            "dim": self.dim,
            "alpha": self.alpha,
            "next_pid": self._next_pid,
            "weights": {int(k): float(v) for k, v in self.weights.items()},
            "primitives": [
                {
                    "pid": p.pid,
                    "waypoints": p.waypoints,
                    "vertex_ids": p.vertex_ids,
                    "world_version": p.world_version,
                    "created": p.created,
                    **p.metrics(),
                    CHOSEN_UNDER_KEY: sorted([int(x) for x in k] for k in p.chosen_under),
                }
                for p in self.primitives.values()
            ],
        }

    @classmethod
    def from_state(cls, state: Mapping[str, Any]) -> HeuristicMotionSpace:
        """Rebuild an HMS from :meth:`to_state` output."""
        try:
            hms = cls(int(state["dim"]), float(state["alpha"]))
            for rec in state["primitives"]:
                hms._insert(hms._record_to_primitive(rec))
            hms.weights = {int(k): float(v) for k, v in state["weights"].items()}
            top = max([int(state["next_pid"]), *(p + 1 for p in hms.primitives)])
            hms._next_pid = top
        except (KeyError, TypeError, ValueError) as exc:
            raise StoreError(f"the stored heuristic motion space is malformed: {exc}") from exc
        return hms

    def _record_to_primitive(self, rec: Mapping[str, Any]) -> Primitive:
        return Primitive(
            int(rec["pid"]),
            np.asarray(rec["waypoints"], dtype=np.float64).reshape(-1, self.dim),
            np.asarray(rec["vertex_ids"], dtype=np.int64).reshape(-1),
            float(rec["length"]),
            float(rec["energy"]),
            float(rec["duration"]),
            float(rec["min_clearance"]),
            int(rec["world_version"]),
            int(rec["uses"]),
            int(rec["successes"]),
            int(rec["failures"]),
            float(rec["created"]),
            chosen_under=_chosen_under(rec.get(CHOSEN_UNDER_KEY)),
        )

    def merge(
        self,
        new: Iterable[Mapping[str, Any]] = (),
        *,
        counters: Mapping[int, tuple[int, int, int]] | None = None,
        weights: Mapping[int, float] | None = None,
        removed: Iterable[int] = (),
        world_version: int = 0,
    ) -> int:
        """Take in what other processes added (an :class:`~ahmp_ompl.store.HMSPull`'s fields):
        new primitives (records of :meth:`to_state`, kept at ``world_version``), counter and
        weight *increments* of known ones, and ids they removed. Local changes not yet saved
        are kept (increments add to them). Returns the number of primitives added.
        """
        try:
            added = 0
            for pid in removed:
                if pid in self.primitives:
                    self.remove(pid)
            for rec in new:
                prim = self._record_to_primitive(rec)
                if prim.pid in self.primitives:
                    continue
                prim.world_version = world_version
                self._insert(prim)
                self._next_pid = max(self._next_pid, prim.pid + 1)
                added += 1
            for pid, (du, ds, df) in (counters or {}).items():
                p = self.primitives.get(int(pid))
                if p is not None:
                    p.uses, p.successes, p.failures = p.uses + du, p.successes + ds, p.failures + df
            for u, dw in (weights or {}).items():
                self.weights[int(u)] = self.weights.get(int(u), 0.0) + float(dw)
        except (KeyError, TypeError, ValueError) as exc:
            raise StoreError(f"primitives from the store are malformed: {exc}") from exc
        return added
