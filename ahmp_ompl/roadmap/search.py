"""Compiled A* over a CSR roadmap (numba), the search behind :func:`ahmp_ompl.roadmap.astar`.

A* (Hart, Nilsson, Raphael, "A formal basis for the heuristic determination of minimum cost paths",
IEEE T-SSC 4(2), 1968, doi:10.1109/TSSC.1968.300136) from a virtual start node, joined to each start
vertex ``s`` with cost ``c_s``, to a virtual goal node (id ``n``), joined from each goal vertex
``g`` with cost ``c_g``. The heuristic is

    h(v) = min_k [ scale * d(v, t_k) + o_k ]

over targets ``t_k`` with offsets ``o_k`` (the goal vertices and their connection costs, or one
goal configuration with offset 0; no target gives Dijkstra), ``d`` the roadmap's metric (sum over
leaves of a weighted L2 norm for real-vector leaves and a wrapped angle difference for SO(2)
leaves). It is consistent when every edge costs at least ``scale * d`` of its endpoints, which
:func:`ahmp_ompl.roadmap.astar` checks for a per-edge cost array; an edge of cost ``inf`` is
never relaxed (removed).

Same search as the pure-Python reference (``ahmp_ompl.roadmap.astar._astar_core``): a closed set, the open list
ordered by ``(f, vertex id)`` (ties go to the smaller id, the virtual goal last), ``h`` evaluated
once per vertex, ``g`` accumulated in the same order, so the costs are equal and so are the paths
where no two paths tie. The kernel runs in chunks of :data:`PTC_CHECK_EVERY` expansions and
returns to Python between them, where the termination condition is checked; the open list grows
there when it is full.

Why numba and not ``scipy.sparse.csgraph``: csgraph has Dijkstra (no A*, no heuristic, no early
exit at a target, no virtual nodes with connection costs). On the 30k-milestone UVMS roadmap
(291k edges), 20 random vertex pairs (median 211 expansions), on a loaded 2-core machine: csgraph
Dijkstra from the start vertex 52 ms median (25 ms with ``limit`` set to the optimal cost, which a
query does not know), this kernel 0.9 ms, the pure-Python reference 12 ms; about 0.9 us per
expansion at the minimum.

Compile time: the kernels are compiled with ``cache=True`` (numba's on-disk cache next to this
file, or numba's user cache directory if that is read-only). :func:`warm` imports numba, loads
(or compiles: about 3.7 s once per installation) the kernels and runs them on a two-vertex graph
with the argument types real searches use (about 0.8-1.0 s from the cache, 0.4-0.6 s of it
numba's import). :class:`~ahmp_ompl.ahmp.AHMP` starts it in a background thread once the first
query on a new roadmap is answered, so that an answer from memory neither waits for it nor shares
the GIL with it (numba's import is Python code), and waits for it in ``setup()``
and ``clear()`` (OMPL's untimed steps), so that no timed solve pays for it; a search that comes
before it is done waits for it. numba is imported only then, not by ``import ahmp_ompl``.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = [
    "PTC_CHECK_EVERY",
    "CsrGraph",
    "SearchOutcome",
    "astar_csr",
    "warm",
    "warm_seconds",
]

logger = logging.getLogger(__name__)

#: Expansions between two checks of the termination condition: about 0.05-0.1 ms of compiled
#: search, and the same period as the pure-Python reference (so ``stopped`` results agree).
PTC_CHECK_EVERY = 1000
#: Initial open-list capacity (entries); it doubles whenever a vertex's relaxations might not fit.
_HEAP_INITIAL = 4096
#: Kernel return codes.
_EXHAUSTED, _FOUND, _CHUNK_DONE, _HEAP_FULL = 0, 1, 2, 3
#: Chunk length without a termination condition (never reached).
_NO_CHUNK = 1 << 62

_lock = threading.Lock()
_kernel: Callable[..., int] | None = None
_warm_seconds: float | None = None


@dataclass(frozen=True)
class CsrGraph:
    """The arrays the kernel searches (all contiguous, read-only views are fine).

    Attributes:
        indptr, indices: (n + 1,) and (2 m,) int64 CSR adjacency.
        vertices: (n, d) float64 coordinates.
        leaf_real, leaf_lo, leaf_hi, leaf_w: the metric's leaves: real-vector (1) or SO(2) (0),
            coordinate span ``[lo, hi)`` and weight.
        max_degree: largest row length (bounds the pushes of one expansion).
    """

    indptr: np.ndarray
    indices: np.ndarray
    vertices: np.ndarray
    leaf_real: np.ndarray
    leaf_lo: np.ndarray
    leaf_hi: np.ndarray
    leaf_w: np.ndarray
    max_degree: int

    @property
    def n(self) -> int:
        """Number of vertices."""
        return int(self.vertices.shape[0])


@dataclass(frozen=True)
class SearchOutcome:
    """Result of :func:`astar_csr`: vertex path (None if not found), cost, expansions, stopped."""

    path: tuple[int, ...] | None
    cost: float
    expansions: int
    stopped: bool


def _build_kernel() -> Callable[..., int]:
    from . import _search_kernels  # noqa: PLC0415 - deferred: imports numba (~0.4 s)

    return _search_kernels.kernel  # type: ignore[no-any-return]


def _get_kernel() -> Callable[..., int]:
    kernel = _kernel
    if kernel is None:
        warm()  # waits for a background warm-up that is still running
        kernel = _kernel
    assert kernel is not None
    return kernel


def warm() -> float:
    """Import numba and load (or compile) the kernels, then run them once on a tiny graph.

    Idempotent and thread-safe (a second caller waits for the first); returns the seconds the
    first call took (also :func:`warm_seconds`)."""
    global _kernel, _warm_seconds
    with _lock:
        if _kernel is not None and _warm_seconds is not None:
            return _warm_seconds
        t0 = time.perf_counter()
        kernel = _build_kernel()
        # numba compiles one specialization per argument type, and a read-only array is another
        # type: warm the ones searches use (the roadmap's arrays are read-only; a per-edge cost
        # array may be either), or the first real search would load or compile one.
        ro = _read_only
        tiny = CsrGraph(
            ro(np.array([0, 1, 2], dtype=np.int64)), ro(np.array([1, 0], dtype=np.int64)),
            ro(np.array([[0.0, 0.0], [1.0, 0.0]])), ro(np.array([1], dtype=np.uint8)),
            ro(np.array([0], dtype=np.int64)), ro(np.array([2], dtype=np.int64)), ro(np.array([1.0])), 1,
        )
        for weights in (np.array([1.0, 1.0]), _read_only(np.array([1.0, 1.0]))):
            for scale, targets in ((1.0, np.array([[1.0, 0.0]])), (0.0, np.zeros((0, 2)))):
                _run(kernel, tiny, weights, [(0, 0.0)], [(1, 0.0)], targets, np.zeros(len(targets)), scale, None)
        _kernel = kernel
        _warm_seconds = time.perf_counter() - t0
    logger.debug("compiled A* ready in %.3f s", _warm_seconds)
    return _warm_seconds


def _read_only(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


def warm_seconds() -> float | None:
    """Seconds the first :func:`warm` took in this process (None before it ran)."""
    return _warm_seconds


def astar_csr(
    graph: CsrGraph,
    weights: np.ndarray,
    starts: list[tuple[int, float]],
    goals: list[tuple[int, float]],
    targets: np.ndarray,
    offsets: np.ndarray,
    scale: float,
    ptc: Callable[[], bool] | None,
) -> SearchOutcome:
    """A* over ``graph`` with per-edge ``weights`` (aligned with ``graph.indices``; ``inf``
    removes an edge).

    Args:
        starts, goals: ``(vertex id, connection cost)``, ids unique and in range (the caller's
            checks, as in :func:`ahmp_ompl.roadmap.astar`).
        targets, offsets: (K, d) and (K,) of the heuristic ``min_k [scale d(v, t_k) + o_k]``;
            K = 0 for Dijkstra.
        ptc: returns True to stop; called every :data:`PTC_CHECK_EVERY` expansions.
    """
    return _run(_get_kernel(), graph, weights, starts, goals, targets, offsets, scale, ptc)


def _run(
    kernel: Callable[..., int],
    graph: CsrGraph,
    weights: np.ndarray,
    starts: list[tuple[int, float]],
    goals: list[tuple[int, float]],
    targets: np.ndarray,
    offsets: np.ndarray,
    scale: float,
    ptc: Callable[[], bool] | None,
) -> SearchOutcome:
    n = graph.n
    inf = math.inf
    g = np.full(n + 1, inf)
    parent = np.full(n + 1, -1, dtype=np.int64)
    closed = np.zeros(n + 1, dtype=np.uint8)
    use_h = targets.shape[0] > 0
    h = np.full(n, np.nan) if use_h else np.empty(0)
    goal_cost = np.full(n, inf)
    for v, c in goals:
        goal_cost[v] = c
    cap = max(_HEAP_INITIAL, 2 * (graph.max_degree + len(starts) + 2))
    hf = np.empty(cap)
    hv = np.empty(cap, dtype=np.int64)
    tg = np.ascontiguousarray(targets, dtype=np.float64)
    off = np.ascontiguousarray(offsets, dtype=np.float64)
    from . import _search_kernels  # noqa: PLC0415 - loaded with the kernel

    start_h = _search_kernels.heuristic
    entries = []
    for v, c in starts:
        if c < g[v]:
            g[v] = c
            hs = 0.0
            if use_h:
                hs = start_h(v, graph.vertices, tg, off, scale, graph.leaf_real, graph.leaf_lo,
                             graph.leaf_hi, graph.leaf_w)
                h[v] = hs
            entries.append((c + hs, v))
    entries.sort()  # a sorted array is a valid binary heap
    size = len(entries)
    if size > cap:
        cap = 2 * size
        hf = np.empty(cap)
        hv = np.empty(cap, dtype=np.int64)
    for i, (f, v) in enumerate(entries):
        hf[i] = f
        hv[i] = v
    state = np.array([size, 0], dtype=np.int64)
    chunk = PTC_CHECK_EVERY if ptc is not None else _NO_CHUNK
    while True:
        code = kernel(graph.indptr, graph.indices, weights, graph.vertices, tg, off, float(scale),
                      graph.leaf_real, graph.leaf_lo, graph.leaf_hi, graph.leaf_w, goal_cost, g, parent,
                      closed, h, hf, hv, state, chunk, graph.max_degree)
        if code == _FOUND:
            path = [int(parent[n])]
            while parent[path[-1]] >= 0:
                path.append(int(parent[path[-1]]))
            path.reverse()
            return SearchOutcome(tuple(path), float(g[n]), int(state[1]), False)
        if code == _EXHAUSTED:
            return SearchOutcome(None, inf, int(state[1]), False)
        if code == _HEAP_FULL:
            size = int(state[0])
            cap = 2 * hf.shape[0]
            nf = np.empty(cap)
            nv = np.empty(cap, dtype=np.int64)
            nf[:size] = hf[:size]
            nv[:size] = hv[:size]
            hf, hv = nf, nv
            continue
        # _CHUNK_DONE: the termination condition, then the next chunk
        if ptc is not None and ptc():
            return SearchOutcome(None, inf, int(state[1]), True)
