"""A* on a roadmap whose edges may be stale: lazy re-validation, as LazyPRM does.

In the world a roadmap was grown in, its edges are valid and A* runs once. In any other world its
flags (:class:`~ahmp_ompl.roadmap.validity.RoadmapValidity`) start unknown; each round searches, checks
the unknown vertices and edges of the path found, masks what failed and searches again, so only
the edges on candidate paths are ever re-checked.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from ..errors import PlanningError
from .astar import SearchResult, astar
from .graph import Roadmap
from .validity import INVALID, UNKNOWN, VALID, RoadmapValidity

#: Re-validation rounds before a search gives up (each round masks at least one invalid edge or
#: vertex; 200 covers a scene change that blocks every edge near a long path).
MAX_LAZY_ROUNDS = 200


def lazy_astar(
    roadmap: Roadmap,
    validity: RoadmapValidity,
    starts: list[tuple[int, float]],
    goals: list[tuple[int, float]],
    *,
    edge_cost: np.ndarray | None,
    heuristic_scale: float,
    stop: Callable[[], bool],
    state_valid: Callable[[np.ndarray], bool],
    motion_valid: Callable[[np.ndarray, np.ndarray], bool],
    motions_valid: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
    max_rounds: int | None = MAX_LAZY_ROUNDS,
) -> SearchResult:
    """A* from the virtual start over ``starts`` to the virtual goal over ``goals`` (``(vertex,
    cost)`` connections), on ``edge_cost`` (``None``: the roadmap's lengths), re-validating the
    found path's unknown parts with ``state_valid`` / ``motion_valid`` until it is valid.
    ``motions_valid`` (optional) checks a path's unknown edges in one batch (``(m, d)`` starts
    and ends -> ``(m,)`` verdicts, the same verdicts as ``motion_valid``); ``max_rounds`` ``None``
    searches until a valid path is found or none is left (a lazy roadmap's first searches mask
    many candidate edges; each round masks at least one, ``stop`` is polled between rounds)."""
    total = 0
    rounds = 0
    while max_rounds is None or rounds < max_rounds:
        rounds += 1
        if rounds > 1 and stop():
            return SearchResult(None, math.inf, total, True)
        # the invalid edges at inf, kept with the flags and updated in place when an edge fails
        # (no pass over every edge per round)
        ec = edge_cost if validity.trusted else validity.masked_cost(roadmap, edge_cost)
        res = astar(
            roadmap, starts, goals, heuristic="euclidean" if heuristic_scale > 0 else "zero",
            heuristic_scale=heuristic_scale, edge_cost=ec, ptc=stop,
        )
        total += res.expansions
        if not res.found or validity.trusted:
            return SearchResult(res.path, res.cost, total, res.stopped)
        assert res.path is not None
        if _check_path(roadmap, validity, res.path, state_valid, motion_valid, motions_valid):
            return SearchResult(res.path, res.cost, total, res.stopped)
        starts = [(v, c) for v, c in starts if validity.vertex[v] != INVALID]
        goals = [(v, c) for v, c in goals if validity.vertex[v] != INVALID]
    return SearchResult(None, math.inf, total, False)


def _check_path(
    roadmap: Roadmap, validity: RoadmapValidity, path: Sequence[int],
    state_valid: Callable[[np.ndarray], bool], motion_valid: Callable[[np.ndarray, np.ndarray], bool],
    motions_valid: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
) -> bool:
    """Validate the unknown vertices and edges of a roadmap path; mark the bad ones."""
    ok = True
    for v in path:
        if validity.vertex[v] == UNKNOWN:
            validity.vertex[v] = VALID if state_valid(roadmap.vertices[v]) else INVALID
        if validity.vertex[v] == INVALID:
            ok = False
            _invalidate_vertex(roadmap, validity, v)
    if not ok:
        return False
    pairs = [(a, b, edge_index(roadmap, a, b)) for a, b in zip(path[:-1], path[1:], strict=True)]
    if motions_valid is not None and len(path) > 1:  # every unknown edge of the path in one batch
        todo = [(a, b, k) for a, b, k in pairs if validity.edge[k] == UNKNOWN]
        if todo:
            ia = np.array([a for a, _, _ in todo], dtype=np.int64)
            ib = np.array([b for _, b, _ in todo], dtype=np.int64)
            verdicts = motions_valid(roadmap.vertices[ia], roadmap.vertices[ib])
            for (a, b, k), good in zip(todo, verdicts.tolist(), strict=True):
                if good:
                    validity.edge[k] = validity.edge[edge_index(roadmap, b, a)] = VALID
                else:
                    validity.mark_edges_invalid([k, edge_index(roadmap, b, a)])
    else:
        for a, b, k in pairs:
            if validity.edge[k] == UNKNOWN:
                if motion_valid(roadmap.vertices[a], roadmap.vertices[b]):
                    validity.edge[k] = validity.edge[edge_index(roadmap, b, a)] = VALID
                else:
                    validity.mark_edges_invalid([k, edge_index(roadmap, b, a)])
    bad = [(a, b, k) for a, b, k in pairs if validity.edge[k] == INVALID]
    for a, b, k in bad:  # flagged invalid elsewhere too: out of the search costs as well
        validity.mark_edges_invalid([k, edge_index(roadmap, b, a)])
    return not bad


def _invalidate_vertex(roadmap: Roadmap, validity: RoadmapValidity, v: int) -> None:
    ks = np.arange(roadmap.indptr[v], roadmap.indptr[v + 1])
    back = [edge_index(roadmap, int(roadmap.indices[k]), v) for k in ks]
    validity.mark_edges_invalid(np.concatenate([ks, np.asarray(back, dtype=np.int64)]))
    validity.has_invalid = True


def edge_index(roadmap: Roadmap, a: int, b: int) -> int:
    """Index of edge a -> b in the roadmap's CSR arrays."""
    lo, hi = int(roadmap.indptr[a]), int(roadmap.indptr[a + 1])
    k = lo + int(np.searchsorted(roadmap.indices[lo:hi], b))
    if k >= hi or roadmap.indices[k] != b:
        raise PlanningError(f"roadmap has no edge {a}-{b}")
    return k


__all__ = ["MAX_LAZY_ROUNDS", "edge_index", "lazy_astar"]
