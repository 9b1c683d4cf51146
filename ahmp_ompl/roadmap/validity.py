"""A roadmap's per-edge and per-vertex validity flags for one world (the lazy/eager edge validity).

:class:`RoadmapValidity` holds a roadmap's flags (1 valid, -1 invalid, 0 unknown) for one world;
the roadmap is *trusted* (unknown counts as valid) only in the world it was grown or loaded for.
In any other world every flag starts unknown and is re-checked lazily, on the candidate paths only
(LazyPRM-style, :mod:`ahmp_ompl.roadmap.lazy`). After a local map update
:meth:`RoadmapValidity.carried` keeps the flags of everything whose swept volume does not come near
the changed cells (:mod:`ahmp_ompl.ahmp.sweep`) and resets the rest. The world numbers come from
:class:`~ahmp_ompl.world.World`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .graph import Roadmap

#: Flag values of :class:`RoadmapValidity`.
UNKNOWN, VALID, INVALID = 0, 1, -1


class RoadmapValidity:
    """Per-edge and per-vertex validity flags of one roadmap in one world.

    Args:
        n_vertices, n_edges: roadmap size (CSR edge slots, both directions).
        world: the world the flags belong to.
        trusted: the roadmap was grown (or verified) in ``world``: unknown flags count as valid.
    """

    def __init__(self, n_vertices: int, n_edges: int, world: int, *, trusted: bool) -> None:
        self.world = world
        self.trusted = trusted
        fill = VALID if trusted else UNKNOWN
        self.edge = np.full(n_edges, fill, dtype=np.int8)
        self.vertex = np.full(n_vertices, fill, dtype=np.int8)
        #: some edge or vertex is known invalid (the search must mask it)
        self.has_invalid = False
        # the search's edge costs with the invalid edges at inf (masked_cost), the base costs and
        # the roadmap they were made from
        self._cost: np.ndarray | None = None
        self._cost_key: tuple[Roadmap, np.ndarray | None] | None = None

    def masked_cost(self, roadmap: Roadmap, edge_cost: np.ndarray | None) -> np.ndarray:
        """``edge_cost`` (``None``: ``roadmap``'s weights) with every edge flagged invalid at inf,
        validated once (:meth:`Roadmap._masked_edge_cost`) and kept while ``roadmap`` and the
        ``edge_cost`` array (by identity) stay the same; :meth:`mark_edges_invalid` updates it in
        place, so a lazy search's rounds do no work proportional to the roadmap."""
        key = self._cost_key
        if self._cost is None or key is None or key[0] is not roadmap or key[1] is not edge_cost:
            self._cost = roadmap._masked_edge_cost(edge_cost, self.edge == INVALID)
            self._cost_key = (roadmap, edge_cost)
        return self._cost

    def mark_edges_invalid(self, edges: np.ndarray | list[int]) -> None:
        """Flag ``edges`` (CSR edge slots) invalid, and remove them from the kept search costs."""
        ks = np.asarray(edges, dtype=np.int64)
        if not ks.size:
            return
        self.edge[ks] = INVALID
        self.has_invalid = True
        if self._cost is not None and self._cost_key is not None:
            self._cost_key[0]._mask_edges(self._cost, ks)

    def for_world(self, world: int) -> RoadmapValidity:
        """These flags if they belong to ``world``, else fresh unknown flags for it."""
        if world == self.world:
            return self
        return RoadmapValidity(self.vertex.size, self.edge.size, world, trusted=False)

    def carried(self, world: int, stale_edges: np.ndarray, stale_vertices: np.ndarray) -> RoadmapValidity:
        """These flags moved into ``world`` after a local change: edges and vertices marked
        stale (their swept volume comes near a changed cell) start unknown, every other flag is
        kept (a trusted roadmap's unknowns count as valid, so they are kept as valid)."""
        out = RoadmapValidity(self.vertex.size, self.edge.size, world, trusted=False)
        edge, vertex = self.edge.copy(), self.vertex.copy()
        if self.trusted:
            edge[edge == UNKNOWN] = VALID
            vertex[vertex == UNKNOWN] = VALID
        edge[np.asarray(stale_edges, dtype=bool)] = UNKNOWN
        vertex[np.asarray(stale_vertices, dtype=bool)] = UNKNOWN
        out.edge, out.vertex = edge, vertex
        out.has_invalid = bool((edge == INVALID).any() or (vertex == INVALID).any())
        return out
