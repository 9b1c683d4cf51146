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

import numpy as np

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
