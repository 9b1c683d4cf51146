"""Probabilistic roadmaps: the graph, its construction, its edge validity and its search.

Modules: ``graph`` (:class:`Roadmap` as numpy arrays, :class:`RoadmapOptions`), ``sampler``
(:class:`SeededValidStateSampler`), ``builder`` (:func:`build_roadmap`, :class:`RoadmapBuilder`,
:func:`roadmap_from_prm`), ``batch`` (the batched build, checked in bulk), ``shard`` (its blocks
checked in worker processes), ``replay`` (OMPL's PRM given a roadmap built elsewhere), ``astar``
(:func:`connect`, :func:`astar` and the reference A*), ``search`` (the compiled A*; kernels in
``_search_kernels``), ``validity`` (per-world edge and vertex flags) and ``lazy`` (LazyPRM-style
search that checks only the edges of the paths it finds).
"""

from __future__ import annotations

from ..ompl_state import SpaceMetric, array_to_path, array_to_state, path_to_array, state_to_array
from .astar import SearchResult, astar, astar_reference, astar_vertices, connect
from .builder import RoadmapBuilder, build_roadmap, roadmap_from_prm
from .graph import ROADMAP_FORMAT_VERSION, Roadmap, RoadmapOptions
from .sampler import SeededValidStateSampler

__all__ = [
    "ROADMAP_FORMAT_VERSION",
    "Roadmap",
    "RoadmapBuilder",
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
