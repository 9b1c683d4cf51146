"""A probabilistic roadmap as plain numpy arrays (:class:`Roadmap`) and its options (:class:`RoadmapOptions`).

A roadmap (Kavraki, Svestka, Latombe, Overmars, "Probabilistic roadmaps for path planning in high-dimensional
configuration spaces", IEEE T-RA 12(4), 1996, doi:10.1109/70.508439) is held in arrays that need no OMPL
object: built by :mod:`ahmp_ompl.roadmap.batch` or grown by :mod:`ahmp_ompl.roadmap.builder`, searched by
:mod:`ahmp_ompl.roadmap.astar`:

* ``vertices`` (n, d) float64: milestone coordinates, in the flattened order of the state space
  (a :class:`~ompl.base.RealVectorStateSpace`, an :class:`~ompl.base.SO2StateSpace`, or a
  :class:`~ompl.base.CompoundStateSpace` of those, nested to any depth);
* an undirected graph in CSR form (``indptr``, ``indices``, ``weights``), both directions stored,
  ``weights`` the space's distance between the endpoint states (OMPL's path-length edge cost);
* ``component`` (n,) int: connected-component labels.
"""

from __future__ import annotations

import logging
import math
import os
import threading
import weakref
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from ompl import base as ob

from ..errors import ConfigurationError, InputError, OptionsError, PlanningError
from ..ompl_state import (
    REAL,
    SpaceMetric,
    leaves_of,
    write_state,
)
from .search import CsrGraph

if TYPE_CHECKING:  # scipy is imported where it is used: ~0.3-0.9 s that a query from memory does not need
    import scipy.sparse as sp
    from scipy.spatial import cKDTree

__all__ = [
    "ROADMAP_FORMAT_VERSION",
    "Roadmap",
    "RoadmapOptions",
    "csr_is_symmetric",
]

logger = logging.getLogger(__name__)



# --- named constants -------------------------------------------------------------------------
#: Version of the array layout written by :meth:`Roadmap.to_arrays`; bump on incompatible change.
ROADMAP_FORMAT_VERSION = 1

#: Relative tolerance of the admissibility check of a composite edge cost (float round-off).
_ADMISSIBLE_RTOL = 1e-9



# --- options -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class RoadmapOptions:
    """Options of :func:`build_roadmap` and of start/goal connection.

    Attributes:
        max_samples: milestones to grow (> 0); the paper uses 1,000 / 5,000 / 10,000 / 30,000.
        k_neighbors: k of PRM's KStrategy, the neighbours each new milestone tries to join (>= 1;
            OMPL's default is 10). This class owns the default of ``k_neighbors``, ``connect_k``,
            ``max_samples`` and ``seed``: :class:`~ahmp_ompl.ahmp.AHMPOptions`, the benchmarks and
            the CLI read them from here.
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

    All arrays are read-only (``copy=False``: arrays of the right dtype are kept as given and made
    read-only, not copied). Derived structures (k-d tree, Python adjacency lists for A*) are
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
        copy: bool = True,
    ) -> None:
        own = None if not copy else True  # copy=False: no copy where the dtype already fits
        v = np.array(vertices, dtype=np.float64, copy=own)
        if v.ndim != 2:
            raise InputError(f"roadmap vertices must be (n, d), got shape {v.shape}")
        n, d = v.shape
        ip = np.array(indptr, dtype=np.int64, copy=own)
        ix = np.array(indices, dtype=np.int64, copy=own)
        w = np.array(weights, dtype=np.float64, copy=own)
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
        c = np.array(component, dtype=np.int64, copy=own)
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
        #: masked cost arrays this roadmap validated (:meth:`_masked_edge_cost`): id -> (array, ratio)
        self._masked_costs: dict[int, tuple[weakref.ref[np.ndarray], float]] = {}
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
        state.update(_kdtree=None, _lists=None, _cost_cache=None, _masked_costs={}, _graph=None, _prepare_lock=None)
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
    def from_arrays(cls, arrays: Mapping[str, np.ndarray], *, symmetric_checked: bool = False,
                    copy: bool = True) -> Roadmap:
        """Rebuild a roadmap from :meth:`to_arrays` output (validates shapes and symmetry).

        ``symmetric_checked`` skips the symmetry check (0.1-0.4 s at 100k milestones): for arrays
        checked when they were written and checksummed since (the experience store's).
        ``copy=False`` keeps the given arrays (made read-only) instead of copying them: for arrays
        nobody else holds (freshly decoded)."""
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
            copy=copy,
        )
        if not symmetric_checked and not _symmetric(rm.n_vertices, rm.indptr, rm.indices, rm.weights):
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
        """The validated per-edge cost array (cached while the same values come again; an array of
        :meth:`_masked_edge_cost` is taken as it is, without another pass over it)."""
        ec = np.asarray(edge_cost, dtype=np.float64)
        masked = self._masked_costs.get(id(ec))
        if masked is not None and masked[0]() is ec:
            self._check_admissible(scale, masked[1])
            return ec
        if ec.shape != self.weights.shape:
            raise InputError(f"edge_cost has shape {ec.shape}; expected {self.weights.shape} "
                             "(aligned with Roadmap.indices)")
        cache = self._cost_cache
        if cache is None or not (cache[0] is ec or np.array_equal(cache[0], ec)):
            kept = ec.copy()
            kept.setflags(write=False)
            cache = (kept, None, self._cost_ratio(ec))
            self._cost_cache = cache
        self._check_admissible(scale, cache[2])
        return cache[0]

    def _cost_ratio(self, ec: np.ndarray) -> float:
        """``min(ec / weights)`` over the positive weights, after checking ``ec`` is >= 0, not NaN."""
        if np.any(np.isnan(ec)) or np.any(ec < 0.0):
            raise InputError("edge_cost must be >= 0 and not NaN (inf removes an edge)")
        positive = self.weights > 0.0
        return float(np.min(ec[positive] / self.weights[positive])) if positive.any() else math.inf

    @staticmethod
    def _check_admissible(scale: float, ratio: float) -> None:
        if scale > ratio * (1.0 + _ADMISSIBLE_RTOL):
            raise InputError(
                "edge_cost must be >= heuristic_scale * weights for the heuristic to stay "
                f"admissible; heuristic_scale={scale} but min(edge_cost / weights) = {ratio:.6g}"
            )

    def _masked_edge_cost(self, edge_cost: np.ndarray | None, removed: np.ndarray) -> np.ndarray:
        """A validated, read-only copy of ``edge_cost`` (``None``: the weights) with the edges where
        ``removed`` is True set to inf: :meth:`_edge_cost_checked` takes it without another pass,
        and :meth:`_mask_edges` removes more edges from it in place (O(1) per edge). Validated
        once here: masking only raises costs to inf, so it stays >= 0, not NaN, and its recorded
        ``min(cost / weights)`` stays a lower bound."""
        base = self.weights if edge_cost is None else np.asarray(edge_cost, dtype=np.float64)
        if base.shape != self.weights.shape:
            raise InputError(f"edge_cost has shape {base.shape}; expected {self.weights.shape} "
                             "(aligned with Roadmap.indices)")
        ratio = self._cost_ratio(base)
        out = np.where(np.asarray(removed, dtype=bool), np.inf, base)
        out.setflags(write=False)
        self._masked_costs = {i: e for i, e in self._masked_costs.items() if e[0]() is not None}
        self._masked_costs[id(out)] = (weakref.ref(out), ratio)
        return out

    def _mask_edges(self, cost: np.ndarray, edges: np.ndarray) -> None:
        """Remove ``edges`` (CSR edge slots) from ``cost``, an array of :meth:`_masked_edge_cost`."""
        masked = self._masked_costs.get(id(cost))
        if masked is None or masked[0]() is not cost:
            raise InputError("only a cost array of Roadmap._masked_edge_cost can be masked in place")
        cost.setflags(write=True)
        try:
            cost[edges] = np.inf
        finally:
            cost.setflags(write=False)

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
    neighbour id lists the transpose in CSR order, and the graph is symmetric iff that equals the
    original entry by entry. The stable sort is numpy's radix sort on 16-bit keys: one pass below
    65,536 milestones (~30 ms at 30k), two passes (low then high half) above (a 32-bit key would
    take numpy's merge sort, ~2x slower at 100k)."""
    src = np.repeat(np.arange(n, dtype=np.int64), np.diff(indptr))
    if indices.size > 1 and not np.all((src[1:] > src[:-1]) | (indices[1:] > indices[:-1])):
        fwd, rev = src * n + indices, indices * n + src  # unsorted rows: sort both ways
        of, orv = np.argsort(fwd, kind="stable"), np.argsort(rev, kind="stable")
        return bool(np.array_equal(fwd[of], rev[orv]) and np.array_equal(weights[of], weights[orv]))
    if n <= 1 << 16:
        order = np.argsort(indices.astype(np.uint16), kind="stable")
    elif n <= 1 << 32:
        order = np.argsort((indices & 0xFFFF).astype(np.uint16), kind="stable")
        order = order[np.argsort((indices[order] >> 16).astype(np.uint16), kind="stable")]
    else:
        order = np.argsort(indices, kind="stable")
    return bool(np.array_equal(indices[order], src) and np.array_equal(src[order], indices)
                and np.array_equal(weights[order], weights))


def csr_is_symmetric(indptr: np.ndarray, indices: np.ndarray, weights: np.ndarray) -> bool:
    """Whether the CSR arrays of a roadmap store each edge both ways with one weight (what
    :meth:`Roadmap.from_arrays` checks; the experience store checks it when it writes a roadmap)."""
    ip, ix, w = np.asarray(indptr), np.asarray(indices), np.asarray(weights)
    return _symmetric(int(ip.size) - 1, ip, ix, w)



def _components(n: int, indptr: np.ndarray, indices: np.ndarray, weights: np.ndarray) -> np.ndarray:
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    import scipy.sparse as sp  # noqa: PLC0415 - deferred (import time)
    from scipy.sparse.csgraph import connected_components  # noqa: PLC0415

    graph = sp.csr_matrix((np.ones_like(weights), indices, indptr), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    return labels.astype(np.int64)
