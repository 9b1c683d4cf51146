"""Start/goal connection (:func:`connect`) and A* over a :class:`~ahmp_ompl.roadmap.graph.Roadmap`
(:func:`astar`, compiled; :func:`astar_reference`, pure Python).

A* (Hart, Nilsson, Raphael, "A formal basis for the heuristic determination of minimum cost paths",
IEEE T-SSC 4(2), 1968, doi:10.1109/TSSC.1968.300136) runs over those arrays from a virtual start
node to a virtual goal node, so several start and goal vertices (the result of :func:`connect`) are
searched at once. With a closed set and a consistent heuristic, each vertex is expanded at most
once; ``expansions`` is what the benchmarks report (not the O(b^d) of tree search).
"""

from __future__ import annotations

import heapq
import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from ompl import base as ob

from ..errors import ConfigurationError, InputError
from ..ompl_state import (
    as_config,
    leaves_of,
    write_state,
)
from .graph import Roadmap, _SearchLists
from .search import astar_csr

if TYPE_CHECKING:  # scipy is imported where it is used: ~0.3-0.9 s that a query from memory does not need
    pass

__all__ = [
    "HeuristicSpec",
    "SearchResult",
    "astar",
    "astar_reference",
    "astar_vertices",
    "connect",
]

logger = logging.getLogger(__name__)

#: A* checks the caller's termination condition every this many expansions (~0.5 ms of search).
_PTC_CHECK_EVERY = 1000

#: A* switches to a precomputed heuristic table after max(_H_TABLE_MIN, n / _H_TABLE_DIV)
#: evaluations: a multi-goal h costs 3-6 us per vertex in Python (5-10 goal distances), the
#: table (scipy cdist) about 0.02-0.05 us per vertex, so it pays off after about n / 100.
_H_TABLE_MIN = 100

_H_TABLE_DIV = 100



# --- connection --------------------------------------------------------------------------------
def connect(
    roadmap: Roadmap,
    si: ob.SpaceInformation,
    q: Any,
    k: int,
    *,
    reverse: bool = False,
) -> list[tuple[int, float]]:
    """Roadmap vertices among the ``k`` nearest to ``q`` joined to it by a valid straight motion.

    Motions are checked with ``si.checkMotion(q, v)`` (``checkMotion(v, q)`` if ``reverse``, for a
    goal in a space with asymmetric interpolation). Returns ``(vertex id, si.distance)`` pairs,
    nearest first; empty if ``q`` is itself invalid or out of bounds (check it first to report an
    invalid start or goal). Raises ConfigurationError if ``q`` has the wrong size or is not finite.
    """
    space = si.getStateSpace()
    leaves = leaves_of(space)
    qa = as_config(leaves, q)
    if roadmap.n_vertices == 0:
        return []
    sq = space.allocState()
    write_state(leaves, sq, qa.tolist())
    if not (si.satisfiesBounds(sq) and si.isValid(sq)):
        logger.debug("connect: configuration %s is invalid or out of bounds", qa.tolist())
        return []
    ids, _ = roadmap.nearest(qa, k)
    sv = space.allocState()
    out: list[tuple[int, float]] = []
    vertices = roadmap.vertices
    for vid in ids.tolist():
        write_state(leaves, sv, vertices[vid].tolist())
        ok = si.checkMotion(sv, sq) if reverse else si.checkMotion(sq, sv)
        if ok:
            out.append((int(vid), float(si.distance(sq, sv))))
    out.sort(key=lambda item: (item[1], item[0]))
    return out



# --- A* ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SearchResult:
    """Outcome of :func:`astar`.

    Attributes:
        path: roadmap vertex ids from the chosen start vertex to the chosen goal vertex, or None.
        cost: total cost including the start and goal connection costs; ``inf`` if not found.
        expansions: vertices taken off the open list and expanded (closed).
        stopped: True if the termination condition fired before the search finished.
    """

    path: tuple[int, ...] | None
    cost: float
    expansions: int
    stopped: bool = False

    @property
    def found(self) -> bool:
        """True if a path was found."""
        return self.path is not None

HeuristicSpec = Literal["euclidean", "zero"] | Callable[[int], float]



def astar(
    roadmap: Roadmap,
    start_ids_costs: Sequence[tuple[int, float]],
    goal_ids_costs: Sequence[tuple[int, float]],
    *,
    heuristic: HeuristicSpec = "euclidean",
    goal_q: Any = None,
    heuristic_scale: float = 1.0,
    edge_cost: np.ndarray | None = None,
    ptc: Callable[[], bool] | None = None,
) -> SearchResult:
    """A* from a virtual start node to a virtual goal node over the roadmap.

    The virtual start joins each ``(vertex id, cost)`` of ``start_ids_costs``; each goal vertex
    joins the virtual goal with its cost (e.g. the output of :func:`connect`). The heuristic is
    built on ``d``, the roadmap's metric (Euclidean for a real-vector space), with
    ``s = heuristic_scale``, for ``"euclidean"``:

    * ``h(v) = min_g [s d(v, g) + c_g]`` over the goal vertices ``g`` with connection costs
      ``c_g`` (default; exact at the goal vertices), or
    * ``h(v) = s d(v, goal_q)`` if ``goal_q`` (the goal configuration) is given: cheaper per
      vertex, admissible when every goal connection cost is ``>= s d(g, goal_q)``;

    ``"zero"`` gives Dijkstra; a callable ``h(vertex_id)`` is used as is (caller's duty to keep it
    consistent). Both metric heuristics are consistent because ``d`` obeys the triangle inequality
    and each edge costs at least ``heuristic_scale * d`` of its endpoints, so with the closed set
    the first path to the virtual goal is optimal.

    Args:
        edge_cost: optional per-edge cost (2 m,) aligned with ``roadmap.indices`` for composite
            costs (distance + uncertainty + energy...). It must be ``>= heuristic_scale * weights``
            (checked, InputError otherwise) to keep the heuristic admissible; ``inf`` removes an
            edge. The Python-list copy is cached while the same values are passed again.
        ptc: a callable returning True to stop; checked every 1000 expansions.

    The search is compiled (:mod:`ahmp_ompl.roadmap.search`, numba); a callable ``heuristic`` runs in
    the pure-Python :func:`astar_reference`, which gives the same costs.

    Returns:
        A :class:`SearchResult`; ``path`` None and ``cost`` inf if the goal is unreachable.
    """
    starts, goals = _checked_query(roadmap, start_ids_costs, goal_ids_costs, heuristic_scale)
    if not starts or not goals:
        return SearchResult(None, math.inf, 0)
    if callable(heuristic):
        return astar_reference(roadmap, starts, goals, heuristic=heuristic, goal_q=goal_q,
                               heuristic_scale=heuristic_scale, edge_cost=edge_cost, ptc=ptc)
    comp = roadmap.component
    goal_comps = {int(comp[g]) for g, _ in goals}
    if not any(int(comp[s]) in goal_comps for s, _ in starts):
        return SearchResult(None, math.inf, 0)
    weights = roadmap.weights if edge_cost is None else roadmap._edge_cost_checked(edge_cost, heuristic_scale)
    targets, offsets = _heuristic_targets(roadmap, heuristic, goals, goal_q, heuristic_scale)
    out = astar_csr(roadmap._csr_graph(), weights, starts, goals, targets, offsets, heuristic_scale, ptc)
    return SearchResult(out.path, out.cost, out.expansions, out.stopped)



def astar_reference(
    roadmap: Roadmap,
    start_ids_costs: Sequence[tuple[int, float]],
    goal_ids_costs: Sequence[tuple[int, float]],
    *,
    heuristic: HeuristicSpec = "euclidean",
    goal_q: Any = None,
    heuristic_scale: float = 1.0,
    edge_cost: np.ndarray | None = None,
    ptc: Callable[[], bool] | None = None,
) -> SearchResult:
    """The pure-Python A* (heapq), the reference implementation of :func:`astar` for tests and
    for callable heuristics: the same arguments, heuristics and results (see :func:`astar`)."""
    starts, goals = _checked_query(roadmap, start_ids_costs, goal_ids_costs, heuristic_scale)
    n = roadmap.n_vertices
    if not starts or not goals:
        return SearchResult(None, math.inf, 0)
    lists = roadmap._search_lists()
    comp = lists.component
    goal_comps = {comp[g] for g, _ in goals}
    if not any(comp[s] in goal_comps for s, _ in starts):
        return SearchResult(None, math.inf, 0)
    if edge_cost is None:
        weights = lists.weights
    else:
        weights = roadmap._edge_cost_list(edge_cost, heuristic_scale)
    hfun = _make_heuristic(roadmap, lists, heuristic, goals, goal_q, heuristic_scale)
    return _astar_core(lists.indptr, lists.indices, weights, n, starts, goals, hfun, ptc)



def astar_vertices(roadmap: Roadmap, src_id: int, dst_id: int, **kwargs: Any) -> SearchResult:
    """A* between two roadmap vertices (keyword arguments as :func:`astar`)."""
    return astar(roadmap, [(src_id, 0.0)], [(dst_id, 0.0)], **kwargs)



def _checked_query(
    roadmap: Roadmap,
    start_ids_costs: Sequence[tuple[int, float]],
    goal_ids_costs: Sequence[tuple[int, float]],
    heuristic_scale: float,
) -> tuple[list[tuple[int, float]], list[tuple[int, float]]]:
    """The validated start and goal connections of an A* query (InputError on bad input)."""
    if not (math.isfinite(heuristic_scale) and heuristic_scale >= 0.0):
        raise InputError(f"heuristic_scale must be finite and >= 0, got {heuristic_scale}")
    n = roadmap.n_vertices
    return _check_ids_costs(start_ids_costs, n, "start"), _check_ids_costs(goal_ids_costs, n, "goal")



def _check_ids_costs(items: Sequence[tuple[int, float]], n: int, what: str) -> list[tuple[int, float]]:
    best: dict[int, float] = {}
    for vid, cost in items:
        v = int(vid)
        c = float(cost)
        if not 0 <= v < n:
            raise InputError(f"{what} vertex id {v} is not in [0, {n})")
        if math.isnan(c) or c < 0.0:
            raise InputError(f"{what} connection cost {c} of vertex {v} must be >= 0")
        if c < best.get(v, math.inf):
            best[v] = c
    return sorted(best.items())



def _heuristic_targets(
    roadmap: Roadmap,
    heuristic: HeuristicSpec,
    goals: list[tuple[int, float]],
    goal_q: Any,
    scale: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Targets (K, d) and offsets (K,) of the compiled search's ``min_k [s d(v, t_k) + o_k]``;
    the same heuristic as :func:`_make_heuristic` (K = 0: Dijkstra)."""
    if heuristic == "zero" or scale == 0.0:
        return np.zeros((0, roadmap.dim)), np.zeros(0)
    if heuristic != "euclidean":
        raise InputError(f"unknown heuristic {heuristic!r}; available: 'euclidean', 'zero', "
                         "or a callable h(vertex_id)")
    if goal_q is not None:
        gq = np.asarray(goal_q, dtype=np.float64)
        if gq.shape != (roadmap.dim,):
            raise ConfigurationError(f"goal_q has shape {gq.shape}; expected ({roadmap.dim},)")
        return gq[None, :].copy(), np.zeros(1)
    ids = [g for g, _ in goals]
    return roadmap.vertices[ids], np.array([c for _, c in goals], dtype=np.float64)



def _make_heuristic(
    roadmap: Roadmap,
    lists: _SearchLists,
    heuristic: HeuristicSpec,
    goals: list[tuple[int, float]],
    goal_q: Any,
    scale: float,
) -> Callable[[int], float] | None:
    if callable(heuristic):
        return heuristic
    if heuristic == "zero" or scale == 0.0:
        return None
    if heuristic != "euclidean":
        raise InputError(f"unknown heuristic {heuristic!r}; available: 'euclidean', 'zero', "
                         "or a callable h(vertex_id)")
    dist = roadmap.metric.scalar()
    verts = lists.vertices
    if goal_q is not None:
        gq = np.asarray(goal_q, dtype=np.float64)
        if gq.shape != (roadmap.dim,):
            raise ConfigurationError(f"goal_q has shape {gq.shape}; expected ({roadmap.dim},)")
        target = gq.tolist()
        return lambda v: scale * dist(verts[v], target)
    if len(goals) == 1:
        g0, c0 = goals[0]
        target = verts[g0]
        return lambda v: scale * dist(verts[v], target) + c0
    pairs = [(verts[g], c) for g, c in goals]

    def table() -> list[float]:
        # h for every vertex at once: a long search evaluates h for a large part of the roadmap
        ids = [g for g, _ in goals]
        costs = np.array([c for _, c in goals])
        if roadmap.metric.euclidean:
            from scipy.spatial.distance import cdist  # noqa: PLC0415 - deferred (import time)

            d = cdist(roadmap.vertices, roadmap.vertices[ids])
        else:
            d = np.stack([roadmap.metric.distance(roadmap.vertices, roadmap.vertices[g]) for g in ids], axis=1)
        return list(np.min(scale * d + costs[None, :], axis=1).tolist())

    after = max(_H_TABLE_MIN, roadmap.n_vertices // _H_TABLE_DIV)
    return _LazyHeuristic(lambda v: min(scale * dist(verts[v], p) + c for p, c in pairs), table, after)



class _LazyHeuristic:
    """Evaluates ``h`` per vertex for short searches; after ``after`` evaluations it computes
    ``h`` for the whole roadmap in numpy and looks values up (the same values up to rounding:
    the search is unchanged, only faster when it is long)."""

    __slots__ = ("_fn", "_make_table", "_table", "_calls", "_after")

    def __init__(self, fn: Callable[[int], float], make_table: Callable[[], list[float]], after: int) -> None:
        self._fn = fn
        self._make_table = make_table
        self._table: list[float] | None = None
        self._calls = 0
        self._after = after

    def __call__(self, v: int) -> float:
        table = self._table
        if table is not None:
            return table[v]
        self._calls += 1
        if self._calls > self._after:
            self._table = self._make_table()
            return self._table[v]
        return self._fn(v)



def _astar_core(
    indptr: list[int],
    indices: list[int],
    weights: list[float],
    n: int,
    starts: list[tuple[int, float]],
    goals: list[tuple[int, float]],
    hfun: Callable[[int], float] | None,
    ptc: Callable[[], bool] | None,
) -> SearchResult:
    """Pure-Python heapq A* with a closed set; vertex ``n`` is the virtual goal."""
    inf = math.inf
    goal_node = n
    g = [inf] * (n + 1)
    parent = [-1] * (n + 1)
    closed = bytearray(n + 1)
    hcache: dict[int, float] = {}
    goal_cost = dict(goals)
    heap: list[tuple[float, int]] = []
    push, pop = heapq.heappush, heapq.heappop
    for v, c in starts:
        if c < g[v]:
            g[v] = c
            h = hfun(v) if hfun is not None else 0.0
            hcache[v] = h
            push(heap, (c + h, v))
    expansions = 0
    next_check = _PTC_CHECK_EVERY
    while heap:
        _, v = pop(heap)
        if closed[v]:
            continue
        if v == goal_node:
            path = [parent[goal_node]]
            while parent[path[-1]] >= 0:
                path.append(parent[path[-1]])
            path.reverse()
            return SearchResult(tuple(path), g[goal_node], expansions)
        closed[v] = 1
        expansions += 1
        if ptc is not None and expansions >= next_check:
            next_check += _PTC_CHECK_EVERY
            if ptc():
                return SearchResult(None, inf, expansions, stopped=True)
        gv = g[v]
        cg = goal_cost.get(v)
        if cg is not None and gv + cg < g[goal_node]:
            g[goal_node] = gv + cg
            parent[goal_node] = v
            push(heap, (gv + cg, goal_node))
        lo, hi = indptr[v], indptr[v + 1]
        for u, w in zip(indices[lo:hi], weights[lo:hi], strict=True):
            if closed[u]:
                continue
            ng = gv + w
            if ng < g[u]:
                g[u] = ng
                parent[u] = v
                if hfun is None:
                    push(heap, (ng, u))
                else:
                    hu = hcache.get(u)
                    if hu is None:
                        hu = hfun(u)
                        hcache[u] = hu
                    push(heap, (ng + hu, u))
    return SearchResult(None, inf, expansions)
