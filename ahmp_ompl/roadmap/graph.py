"""PRM roadmap as plain numpy arrays, with A* search and start/goal connection.

The roadmap is grown by OMPL's own :class:`ompl.geometric.PRM` (Kavraki, Svestka, Latombe, Overmars,
"Probabilistic roadmaps for path planning in high-dimensional configuration spaces", IEEE T-RA 12(4),
1996, doi:10.1109/70.508439) to ``max_samples`` milestones, then exported through
:class:`ompl.base.PlannerData` into arrays that need no OMPL object afterwards:

* ``vertices`` (n, d) float64: milestone coordinates, in the flattened order of the state space
  (a :class:`~ompl.base.RealVectorStateSpace`, an :class:`~ompl.base.SO2StateSpace`, or a
  :class:`~ompl.base.CompoundStateSpace` of those, nested to any depth);
* an undirected graph in CSR form (``indptr``, ``indices``, ``weights``), both directions stored,
  ``weights`` the space's distance between the endpoint states (OMPL's path-length edge cost);
* ``component`` (n,) int: connected-component labels.

A* (Hart, Nilsson, Raphael, "A formal basis for the heuristic determination of minimum cost paths",
IEEE T-SSC 4(2), 1968, doi:10.1109/TSSC.1968.300136) runs over those arrays from a virtual start
node to a virtual goal node, so several start and goal vertices (the result of :func:`connect`) are
searched at once. With a closed set and a consistent heuristic, each vertex is expanded at most
once; ``expansions`` is what the benchmarks report (not the O(b^d) of tree search).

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

import heapq
import logging
import math
import os
import threading
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from ompl import base as ob
from ompl import geometric as og

from ..errors import ConfigurationError, InputError, OptionsError, PlanningError
from ..ompl_state import (
    REAL,
    SO2,
    TWO_PI,
    SpaceMetric,
    array_to_path,
    array_to_state,
    as_config,
    leaves_of,
    path_to_array,
    read_state,
    state_to_array,
    write_state,
)
from .replay import ReplayAnswers, ReplayMotionValidator
from .search import CsrGraph, astar_csr

if TYPE_CHECKING:  # scipy is imported where it is used: ~0.3-0.9 s that a query from memory does not need
    import scipy.sparse as sp
    from scipy.spatial import cKDTree

__all__ = [
    "ROADMAP_FORMAT_VERSION",
    "Roadmap",
    "RoadmapOptions",
    "SearchResult",
    "SeededValidStateSampler",
    "SpaceMetric",
    "array_to_path",
    "array_to_state",
    "astar",
    "astar_reference",
    "astar_vertices",
    "build_roadmap",
    "connect",
    "path_to_array",
    "roadmap_from_prm",
    "state_to_array",
]

logger = logging.getLogger(__name__)

# --- named constants -------------------------------------------------------------------------
#: Version of the array layout written by :meth:`Roadmap.to_arrays`; bump on incompatible change.
ROADMAP_FORMAT_VERSION = 1
#: Uniform draws generated per numpy call by the seeded sampler: amortizes the ~1 µs call cost.
_SAMPLE_BLOCK = 4096
#: Consecutive failed ``sample()`` calls (each of ``getNrAttempts()`` draws, 100 by default) after
#: which growth stops: the free space is then (nearly) empty and PRM would loop forever.
_MAX_CONSECUTIVE_SAMPLE_FAILURES = 100
#: A* checks the caller's termination condition every this many expansions (~0.5 ms of search).
_PTC_CHECK_EVERY = 1000
#: A* switches to a precomputed heuristic table after max(_H_TABLE_MIN, n / _H_TABLE_DIV)
#: evaluations: a multi-goal h costs 3-6 us per vertex in Python (5-10 goal distances), the
#: table (scipy cdist) about 0.02-0.05 us per vertex, so it pays off after about n / 100.
_H_TABLE_MIN = 100
_H_TABLE_DIV = 100
#: ``progress`` is called about this many times over a build (plus once at the end).
_PROGRESS_STEPS = 100
#: Relative tolerance of the admissibility check of a composite edge cost (float round-off).
_ADMISSIBLE_RTOL = 1e-9


# --- options -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class RoadmapOptions:
    """Options of :func:`build_roadmap` and of start/goal connection.

    Attributes:
        max_samples: milestones to grow (> 0); the paper uses 1,000 / 5,000 / 10,000 / 30,000.
        k_neighbors: k of PRM's KStrategy, the neighbours each new milestone tries to join (>= 1;
            OMPL's default is 10).
        seed: seed of the roadmap's sampler; ``None`` draws one from OS entropy (it is logged and
            recorded in :attr:`Roadmap.seed`, so the run can be repeated).
        connect_k: nearest roadmap vertices tried when connecting a start or goal (>= 1).
        sampler: ``"seeded"`` (default, deterministic: :class:`SeededValidStateSampler`) or
            ``"ompl"`` (the ``SpaceInformation``'s own valid-state sampler, not reproducible).
    """

    max_samples: int = 5000
    k_neighbors: int = 10
    seed: int | None = 0
    connect_k: int = 10
    sampler: Literal["seeded", "ompl"] = "seeded"

    def __post_init__(self) -> None:
        for name, minimum in (("max_samples", 1), ("k_neighbors", 1), ("connect_k", 1)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
                raise OptionsError(f"RoadmapOptions.{name} must be an int >= {minimum}, got {value!r}")
        if self.seed is not None and (
            isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0
        ):
            raise OptionsError(f"RoadmapOptions.seed must be None or an int >= 0, got {self.seed!r}")
        if self.sampler not in ("seeded", "ompl"):
            raise OptionsError(
                f"RoadmapOptions.sampler must be one of 'seeded', 'ompl', got {self.sampler!r}"
            )


# --- the roadmap ---------------------------------------------------------------------------------
def _ro(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


class Roadmap:
    """An undirected PRM roadmap held in numpy arrays (no OMPL object needed).

    Attributes:
        vertices: (n, d) float64 milestone coordinates.
        indptr, indices: CSR adjacency, (n + 1,) and (2 m,) int64; both directions stored, each row
            sorted by neighbour id.
        weights: (2 m,) float64 edge lengths aligned with ``indices`` (the space's distance).
        component: (n,) int64 connected-component labels (0 .. n_components - 1).
        metric: the space's metric on the coordinates.
        complete: False if growth stopped before ``max_samples`` (termination condition).
        seed: seed of the sampler that grew it (None if unknown or OMPL's own sampler).

    All arrays are read-only. Derived structures (k-d tree, Python adjacency lists for A*) are
    built lazily on first use and cached.
    """

    def __init__(
        self,
        vertices: np.ndarray,
        indptr: np.ndarray,
        indices: np.ndarray,
        weights: np.ndarray,
        component: np.ndarray | None = None,
        *,
        metric: SpaceMetric | None = None,
        complete: bool = True,
        seed: int | None = None,
    ) -> None:
        v = np.array(vertices, dtype=np.float64, copy=True)
        if v.ndim != 2:
            raise InputError(f"roadmap vertices must be (n, d), got shape {v.shape}")
        n, d = v.shape
        ip = np.array(indptr, dtype=np.int64, copy=True)
        ix = np.array(indices, dtype=np.int64, copy=True)
        w = np.array(weights, dtype=np.float64, copy=True)
        if ip.shape != (n + 1,) or ip[0] != 0 or np.any(np.diff(ip) < 0) or ip[-1] != ix.size:
            raise InputError(f"roadmap indptr must be a non-decreasing (n + 1,) = ({n + 1},) array "
                             f"from 0 to len(indices) = {ix.size}")
        if ix.ndim != 1 or w.shape != ix.shape:
            raise InputError(f"roadmap indices {ix.shape} and weights {w.shape} must be equal 1-D")
        if ix.size and (ix.min() < 0 or ix.max() >= n):
            raise InputError(f"roadmap indices must lie in [0, {n})")
        if not (np.all(np.isfinite(v)) and np.all(np.isfinite(w)) and np.all(w >= 0.0)):
            raise InputError("roadmap vertices and weights must be finite, weights >= 0")
        if metric is None:
            metric = SpaceMetric.euclid(d)
        if metric.dim != d:
            raise InputError(f"roadmap metric has {metric.dim} coordinates, vertices have {d}")
        if component is None:
            component = _components(n, ip, ix, w)
        c = np.array(component, dtype=np.int64, copy=True)
        if c.shape != (n,):
            raise InputError(f"roadmap component must be ({n},), got {c.shape}")
        self.vertices = _ro(v)
        self.indptr = _ro(ip)
        self.indices = _ro(ix)
        self.weights = _ro(w)
        self.component = _ro(c)
        self.metric = metric
        self.complete = bool(complete)
        self.seed = seed
        self._kdtree: cKDTree | None = None
        self._prepare_lock = threading.Lock()
        self._lists: _SearchLists | None = None
        self._cost_cache: tuple[np.ndarray, list[float] | None, float] | None = None
        self._graph: CsrGraph | None = None

    # basic sizes
    @property
    def n_vertices(self) -> int:
        """Number of vertices."""
        return int(self.vertices.shape[0])

    @property
    def n_edges(self) -> int:
        """Number of undirected edges (half the stored directed entries)."""
        return int(self.indices.size // 2)

    @property
    def dim(self) -> int:
        """Number of coordinates of a vertex."""
        return int(self.vertices.shape[1])

    @property
    def n_components(self) -> int:
        """Number of connected components."""
        return int(self.component.max()) + 1 if self.component.size else 0

    def neighbors(self, v: int) -> tuple[np.ndarray, np.ndarray]:
        """Neighbour ids of vertex ``v`` and the matching edge weights."""
        a, b = self.indptr[v], self.indptr[v + 1]
        return self.indices[a:b], self.weights[a:b]

    def csr_matrix(self, data: np.ndarray | None = None) -> sp.csr_matrix:
        """The roadmap as a scipy CSR matrix (``data`` defaults to ``weights``)."""
        import scipy.sparse as sp  # noqa: PLC0415 - deferred (import time)

        n = self.n_vertices
        values = self.weights if data is None else np.asarray(data, dtype=np.float64)
        return sp.csr_matrix((values, self.indices, self.indptr), shape=(n, n))

    def __repr__(self) -> str:
        return (f"Roadmap(n_vertices={self.n_vertices}, n_edges={self.n_edges}, dim={self.dim}, "
                f"n_components={self.n_components}, complete={self.complete}, seed={self.seed})")

    # nearest neighbours
    def nearest(
        self,
        q: Any,
        k: int = 1,
        *,
        distance: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """The ``k`` vertices nearest to ``q``: (ids, distances), nearest first.

        For a Euclidean metric (a plain ``RealVectorStateSpace``) this queries a k-d tree
        (``scipy.spatial.cKDTree``, built on first use), which is exact only for Euclidean
        distance. Otherwise, or if ``distance`` is given, it is an exact brute-force numpy scan:
        ``distance(q, vertices)`` must return the (n,) distances from ``q`` (default: the
        roadmap's :class:`SpaceMetric`). ``k`` is clipped to the number of vertices.
        """
        qa = np.asarray(q, dtype=np.float64)
        if qa.shape != (self.dim,):
            raise ConfigurationError(f"query has shape {qa.shape}; expected ({self.dim},)")
        if k < 1:
            raise InputError(f"k must be >= 1, got {k}")
        k = min(int(k), self.n_vertices)
        if k == 0:
            return np.zeros(0, dtype=np.int64), np.zeros(0)
        if distance is None and self.metric.euclidean:
            dist, idx = self._tree().query(qa, k=k)
            return np.atleast_1d(idx).astype(np.int64), np.atleast_1d(dist).astype(np.float64)
        dfun = distance if distance is not None else self.metric.distance
        dall = np.asarray(dfun(qa, self.vertices), dtype=np.float64)
        if dall.shape != (self.n_vertices,):
            raise InputError(f"distance returned shape {dall.shape}; expected ({self.n_vertices},)")
        part = np.argpartition(dall, k - 1)[:k] if k < self.n_vertices else np.arange(k)
        order = part[np.lexsort((part, dall[part]))]
        return order.astype(np.int64), dall[order]

    def _tree(self) -> cKDTree:
        tree = self._kdtree
        if tree is None:
            with self._prepare_lock:  # one build, also when a background thread prepares it
                if self._kdtree is None:
                    from scipy.spatial import cKDTree  # noqa: PLC0415 - deferred (import time)

                    self._kdtree = cKDTree(self.vertices)
                tree = self._kdtree
        return tree

    def __getstate__(self) -> dict[str, Any]:
        # the lock cannot be pickled; the derived structures are rebuilt on demand
        state = dict(self.__dict__)
        state.update(_kdtree=None, _lists=None, _cost_cache=None, _graph=None, _prepare_lock=None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._prepare_lock = threading.Lock()

    def prepare(self) -> None:
        """Build now what the first query would otherwise build: the k-d tree of the vertices
        (Euclidean metric; with the scipy import, ~0.1-0.5 s at 30k milestones) and the compiled
        search's graph. Thread-safe: a query that needs them meanwhile waits for them."""
        if self.metric.euclidean and self.n_vertices:
            self._tree()
        self._csr_graph()

    # persistence
    def to_arrays(self) -> dict[str, np.ndarray]:
        """All state as named numpy arrays (for ``np.savez`` or the experience store)."""
        return {
            "format_version": np.array(ROADMAP_FORMAT_VERSION, dtype=np.int64),
            "vertices": np.array(self.vertices),
            "indptr": np.array(self.indptr),
            "indices": np.array(self.indices),
            "weights": np.array(self.weights),
            "component": np.array(self.component),
            "metric_kinds": np.array(list(self.metric.kinds), dtype=np.str_),
            "metric_sizes": np.array(self.metric.sizes, dtype=np.int64),
            "metric_weights": np.array(self.metric.weights, dtype=np.float64),
            "complete": np.array(self.complete, dtype=np.bool_),
            "seed": np.array(-1 if self.seed is None else self.seed, dtype=np.int64),
        }

    @classmethod
    def from_arrays(cls, arrays: Mapping[str, np.ndarray]) -> Roadmap:
        """Rebuild a roadmap from :meth:`to_arrays` output (validates shapes and symmetry)."""
        required = ("format_version", "vertices", "indptr", "indices", "weights")
        missing = [k for k in required if k not in arrays]
        if missing:
            raise InputError(f"roadmap arrays lack {missing}; present: {sorted(arrays)}")
        version = int(np.asarray(arrays["format_version"]))
        if version != ROADMAP_FORMAT_VERSION:
            raise InputError(f"roadmap format version {version} is not supported; "
                             f"supported: {ROADMAP_FORMAT_VERSION}")
        vertices = np.asarray(arrays["vertices"])
        metric = None
        if "metric_kinds" in arrays:
            metric = SpaceMetric(
                tuple(str(x) for x in np.asarray(arrays["metric_kinds"]).tolist()),
                tuple(int(x) for x in np.asarray(arrays["metric_sizes"]).tolist()),
                tuple(float(x) for x in np.asarray(arrays["metric_weights"]).tolist()),
            )
        seed = int(np.asarray(arrays.get("seed", -1)))
        rm = cls(
            vertices,
            np.asarray(arrays["indptr"]),
            np.asarray(arrays["indices"]),
            np.asarray(arrays["weights"]),
            arrays.get("component"),
            metric=metric,
            complete=bool(np.asarray(arrays.get("complete", True))),
            seed=None if seed < 0 else seed,
        )
        if not _symmetric(rm.n_vertices, rm.indptr, rm.indices, rm.weights):
            raise InputError("roadmap arrays are not symmetric (each edge must be stored both ways)")
        return rm

    def export_planner_data_storage(self, si: ob.SpaceInformation, path: str | os.PathLike[str]) -> None:
        """Write the roadmap as an OMPL ``PlannerDataStorage`` file, loadable from C++ OMPL.

        Vertices are tagged with their component label (as OMPL's PRM does); each undirected edge
        is stored in both directions with its weight as the edge cost. ``si`` must describe the
        roadmap's space. Raises PlanningError if OMPL reports a failed write.
        """
        space = si.getStateSpace()
        leaves = leaves_of(space)
        if sum(leaf.size for leaf in leaves) != self.dim:
            raise InputError(f"space has {sum(lf.size for lf in leaves)} coordinates; "
                             f"the roadmap has {self.dim}")
        pd = ob.PlannerData(si)
        states = []  # PlannerDataVertex keeps a pointer: the states must outlive the store call
        for row, tag in zip(self.vertices.tolist(), self.component.tolist(), strict=True):
            st = space.allocState()
            write_state(leaves, st, row)
            states.append(st)
            pd.addVertex(ob.PlannerDataVertex(st, int(tag)))
        edge = ob.PlannerDataEdge()
        ip = self.indptr.tolist()
        ix = self.indices.tolist()
        ws = self.weights.tolist()
        for v in range(self.n_vertices):
            for e in range(ip[v], ip[v + 1]):
                pd.addEdge(v, ix[e], edge, ob.Cost(ws[e]))
        if not ob.PlannerDataStorage().store(pd, os.fspath(path)):
            raise PlanningError(f"OMPL could not write the PlannerDataStorage file {os.fspath(path)!r}")
        logger.info("exported roadmap (%d vertices, %d edges) to %s",
                    self.n_vertices, self.n_edges, os.fspath(path))
        del states

    # cached search structures
    def _search_lists(self) -> _SearchLists:
        if self._lists is None:
            self._lists = _SearchLists(
                self.indptr.tolist(), self.indices.tolist(), self.weights.tolist(),
                self.vertices.tolist(), self.component.tolist(),
            )
        return self._lists

    def _csr_graph(self) -> CsrGraph:
        if self._graph is None:
            real, lo, hi, lw = [], [], [], []
            off = 0
            for kind, size, w in zip(self.metric.kinds, self.metric.sizes, self.metric.weights, strict=True):
                real.append(1 if kind == REAL else 0)
                lo.append(off)
                hi.append(off + size)
                lw.append(w)
                off += size
            degree = np.diff(self.indptr)
            # read-only like the other arrays: numba compiles one specialization per array type
            self._graph = CsrGraph(
                self.indptr, self.indices, self.vertices, _ro(np.array(real, dtype=np.uint8)),
                _ro(np.array(lo, dtype=np.int64)), _ro(np.array(hi, dtype=np.int64)),
                _ro(np.array(lw, dtype=np.float64)), int(degree.max()) if degree.size else 0,
            )
        return self._graph

    def _edge_cost_checked(self, edge_cost: np.ndarray, scale: float) -> np.ndarray:
        """The validated per-edge cost array (cached while the same values come again)."""
        ec = np.asarray(edge_cost, dtype=np.float64)
        if ec.shape != self.weights.shape:
            raise InputError(f"edge_cost has shape {ec.shape}; expected {self.weights.shape} "
                             "(aligned with Roadmap.indices)")
        cache = self._cost_cache
        if cache is None or not (cache[0] is ec or np.array_equal(cache[0], ec)):
            if np.any(np.isnan(ec)) or np.any(ec < 0.0):
                raise InputError("edge_cost must be >= 0 and not NaN (inf removes an edge)")
            positive = self.weights > 0.0
            ratio = float(np.min(ec[positive] / self.weights[positive])) if positive.any() else math.inf
            kept = ec.copy()
            kept.setflags(write=False)
            cache = (kept, None, ratio)
            self._cost_cache = cache
        if scale > cache[2] * (1.0 + _ADMISSIBLE_RTOL):
            raise InputError(
                "edge_cost must be >= heuristic_scale * weights for the heuristic to stay "
                f"admissible; heuristic_scale={scale} but min(edge_cost / weights) = {cache[2]:.6g}"
            )
        return cache[0]

    def _edge_cost_list(self, edge_cost: np.ndarray, scale: float) -> list[float]:
        """:meth:`_edge_cost_checked` as a Python list (for the reference search), cached."""
        self._edge_cost_checked(edge_cost, scale)
        cache = self._cost_cache
        assert cache is not None
        if cache[1] is None:
            cache = (cache[0], cache[0].tolist(), cache[2])
            self._cost_cache = cache
        assert cache[1] is not None
        return cache[1]

@dataclass
class _SearchLists:
    """Python-list copies of the roadmap arrays (list indexing is ~10x faster than numpy's)."""

    indptr: list[int]
    indices: list[int]
    weights: list[float]
    vertices: list[list[float]]
    component: list[int]


def _symmetric(n: int, indptr: np.ndarray, indices: np.ndarray, weights: np.ndarray) -> bool:
    """True if every stored edge (a, b, w) is also stored as (b, a, w).

    In numpy, not scipy.sparse (whose import alone costs a store-opening process 0.2 s): with
    rows sorted by neighbour id (as the roadmap stores them), a stable sort of the entries by
    neighbour id lists the transpose in CSR order (radix sort on 16-bit ids: ~30 ms at 30k
    milestones), and the graph is symmetric iff that equals the original entry by entry."""
    src = np.repeat(np.arange(n, dtype=np.int64), np.diff(indptr))
    if indices.size > 1 and not np.all((src[1:] > src[:-1]) | (indices[1:] > indices[:-1])):
        fwd, rev = src * n + indices, indices * n + src  # unsorted rows: sort both ways
        of, orv = np.argsort(fwd, kind="stable"), np.argsort(rev, kind="stable")
        return bool(np.array_equal(fwd[of], rev[orv]) and np.array_equal(weights[of], weights[orv]))
    key = indices.astype(np.uint16 if n <= 1 << 16 else np.uint32)
    order = np.argsort(key, kind="stable")
    return bool(np.array_equal(indices[order], src) and np.array_equal(src[order], indices)
                and np.array_equal(weights[order], weights))


def _components(n: int, indptr: np.ndarray, indices: np.ndarray, weights: np.ndarray) -> np.ndarray:
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    import scipy.sparse as sp  # noqa: PLC0415 - deferred (import time)
    from scipy.sparse.csgraph import connected_components  # noqa: PLC0415

    graph = sp.csr_matrix((np.ones_like(weights), indices, indptr), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    return labels.astype(np.int64)


# --- seeded sampler ----------------------------------------------------------------------------
class SeededValidStateSampler(ob.ValidStateSampler):
    """Uniform valid-state sampler drawing from a numpy ``Generator`` (reproducible by seed).

    Draws states uniformly within the bounds of every real-vector leaf and in [-pi, pi) for SO(2)
    leaves, and rejects invalid ones with ``si.isValid``, up to ``getNrAttempts()`` draws per
    ``sample`` call (OMPL's default 100). ``sampleNear`` draws uniformly in the axis-aligned box of
    half-width ``distance`` around ``near`` (clipped to the bounds; SO(2) wrapped).
    """

    def __init__(self, si: ob.SpaceInformation, rng: np.random.Generator) -> None:
        super().__init__(si)
        self.setName("seeded_uniform")
        self._si = si
        self._leaves = leaves_of(si.getStateSpace())
        self._low = np.concatenate([np.asarray(lf.low, dtype=np.float64) for lf in self._leaves])
        self._high = np.concatenate([np.asarray(lf.high, dtype=np.float64) for lf in self._leaves])
        if not (np.all(np.isfinite(self._low)) and np.all(np.isfinite(self._high))
                and np.all(self._high >= self._low)):
            raise InputError(f"state space bounds must be finite with low <= high; "
                             f"low={self._low.tolist()}, high={self._high.tolist()}")
        self._so2 = np.concatenate([
            np.full(lf.size, lf.kind == SO2, dtype=bool) for lf in self._leaves
        ])
        self._rng = rng
        self._buffer: list[list[float]] = []
        self._pos = 0
        self._block_state: dict[str, Any] | None = None
        self._replay: list[list[float]] = []
        self._replayed = 0
        #: ``sample`` calls, and consecutive ones that failed (read by build_roadmap).
        self.calls = 0
        self.consecutive_failures = 0
        #: accepted states in order (PRM makes each a milestone); None stops recording.
        self.accepted: list[list[float]] | None = []

    def resume_state(self) -> dict[str, Any]:
        """Where the draw sequence stands (JSON-able): the generator state before the current
        block of uniform draws, the position in that block and the failure streak."""
        return {
            "block_state": self._block_state,
            "pos": self._pos,
            "rng_state": self._rng.bit_generator.state,
            "consecutive_failures": self.consecutive_failures,
        }

    def restore(self, state: Mapping[str, Any], replay: list[list[float]]) -> None:
        """Continue the draw sequence of :meth:`resume_state`; the first ``sample`` calls hand
        out ``replay`` (the milestones grown before, valid already) without drawing."""
        try:
            if state["block_state"] is not None:
                self._rng.bit_generator.state = dict(state["block_state"])
                self._draw_block()
                self._pos = int(state["pos"])
            if self._rng.bit_generator.state != state["rng_state"]:
                self._rng.bit_generator.state = dict(state["rng_state"])
                if state["block_state"] is not None:
                    raise ValueError("the generator state does not follow from its block state")
            self.consecutive_failures = int(state["consecutive_failures"])
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"cannot resume the roadmap sampler: malformed state ({exc})") from exc
        self._replay = replay
        self._replayed = 0

    def _draw_block(self) -> None:
        self._block_state = dict(self._rng.bit_generator.state)
        u = self._rng.random((_SAMPLE_BLOCK, self._low.size))
        self._buffer = (self._low + (self._high - self._low) * u).tolist()
        self._pos = 0

    def _next_uniform(self) -> list[float]:
        if self._pos >= len(self._buffer):
            self._draw_block()
        row = self._buffer[self._pos]
        self._pos += 1
        return row

    def sample(self, state: ob.State) -> bool:
        """Fill ``state`` with a uniform valid state; False after ``getNrAttempts()`` failures."""
        self.calls += 1
        leaves, is_valid = self._leaves, self._si.isValid
        if self._replayed < len(self._replay):
            row = self._replay[self._replayed]
            self._replayed += 1
            write_state(leaves, state, row)
            if self.accepted is not None:
                self.accepted.append(row)
            return True
        for _ in range(self.getNrAttempts()):
            row = self._next_uniform()
            write_state(leaves, state, row)
            if is_valid(state):
                self.consecutive_failures = 0
                if self.accepted is not None:
                    self.accepted.append(row)
                return True
        self.consecutive_failures += 1
        return False

    def sampleNear(self, state: ob.State, near: ob.State, distance: float) -> bool:  # noqa: N802
        """Fill ``state`` with a valid state within ``distance`` (per coordinate) of ``near``."""
        centre = np.asarray(read_state(self._leaves, near), dtype=np.float64)
        low = np.where(self._so2, centre - distance, np.maximum(self._low, centre - distance))
        high = np.where(self._so2, centre + distance, np.minimum(self._high, centre + distance))
        for _ in range(self.getNrAttempts()):
            x = low + (high - low) * self._rng.random(low.size)
            x = np.where(self._so2, (x + math.pi) % TWO_PI - math.pi, x)
            write_state(self._leaves, state, x.tolist())
            if self._si.isValid(state):
                return True
        return False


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
        self._prm = og.PRM(si)
        self._prm.setMaxNearestNeighbors(self.options.k_neighbors)
        self._prm.setProblemDefinition(ob.ProblemDefinition(si))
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
            "milestones": int(self._prm.milestoneCount()),
        }

    @property
    def prm(self) -> og.PRM:
        """OMPL's PRM holding this builder's roadmap. After :meth:`resume` (and a batched build)
        the stored roadmap is replayed into it here on first access: PRM's own growth work, no
        collision check (~2 s at 30,000 milestones on the UVMS)."""
        if self._resume_from is not None:
            self.grow(target=self._resume_from[0].n_vertices)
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
        si, prm, opts = self.si, self._prm, self.options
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
        stopped_by = ""
        try:
            if not si.isSetup():
                si.setup()
            prm.setup()
            step = max(1, n_target // _PROGRESS_STEPS)
            next_report = step

            def done() -> bool:
                nonlocal next_report, stopped_by, previous_mv
                count = prm.milestoneCount()
                if progress is not None and count >= next_report:
                    progress(count, n_target)
                    next_report = (count // step + 1) * step
                if previous_mv is not None:
                    if count < n_replay:
                        return False  # replay is cheap and must finish: ptc waits for it
                    si.setMotionValidator(previous_mv)
                    previous_mv = None
                if count >= n_target:
                    return True
                if ptc is not None and ptc():
                    stopped_by = "termination condition"
                    return True
                if sampler_ref and sampler_ref[0].consecutive_failures >= _MAX_CONSECUTIVE_SAMPLE_FAILURES:
                    stopped_by = "sampler failures (free space nearly empty?)"
                    return True
                return False

            if n_replay or (prm.milestoneCount() < n_target and not (ptc is not None and ptc())):
                prm.growRoadmapPtc(ob.PlannerTerminationCondition(done))
            elif ptc is not None and prm.milestoneCount() < n_target:
                stopped_by = "termination condition"
        finally:
            if previous_mv is not None:
                si.setMotionValidator(previous_mv)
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
                           n_milestones, n_target, stopped_by)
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
