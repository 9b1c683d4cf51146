"""The world the planner's caches belong to: one version number, and the caches tagged with it.

A planner keeps results that depend on the obstacles: roadmap edges and vertices validated while
the roadmap grew, start/goal connections, clearances, cached primitives. :class:`WorldTracker` is
the single owner of the world's version. It is *derived* on every read from what can change the
world: the scene's own version counter (with a planning context) and the number of explicit
:meth:`WorldTracker.invalidate` calls (plain OMPL problems, whose validity checker the planner
takes as static, as OMPL's PRM does). So a change made before the first query, after a store was
opened or while no query runs is seen at the next read — nothing is recorded "at the first query".

Every cache says which world it was computed for:

* :class:`RoadmapValidity` holds a roadmap's per-edge and per-vertex flags (1 valid, -1 invalid,
  0 unknown) for one world; the roadmap is *trusted* (unknown counts as valid) only in the world
  it was grown or loaded for. In any other world every flag starts unknown and is re-checked
  lazily, on the candidate paths only (LazyPRM-style).
* :class:`TaggedCache` is a bounded LRU map whose entries carry the (world, roadmap size) key
  they were computed under and are misses under any other key — so connections made to a smaller
  (e.g. still empty) roadmap are never reused after it grew.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Generic, TypeVar

import numpy as np

V = TypeVar("V")

#: Flag values of :class:`RoadmapValidity`.
UNKNOWN, VALID, INVALID = 0, 1, -1


class WorldTracker:
    """The one owner of the world's version (see the module docstring).

    Args:
        scene_version: reads the scene's change counter (``None``: no scene, only
            :meth:`invalidate` changes the world).
    """

    def __init__(self, scene_version: Callable[[], int] | None = None) -> None:
        self._scene_version = scene_version
        self._invalidations = 0
        self._key = self._read_key()
        self._version = 0

    def _read_key(self) -> tuple[int, int]:
        scene = int(self._scene_version()) if self._scene_version is not None else 0
        return scene, self._invalidations

    def invalidate(self) -> None:
        """Say that the world changed (a plain OMPL problem's validity checker changed)."""
        self._invalidations += 1

    @property
    def version(self) -> int:
        """The current world's version: increases by one whenever the world was seen to change."""
        key = self._read_key()
        if key != self._key:
            self._key = key
            self._version += 1
        return self._version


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


class TaggedCache(Generic[V]):
    """A bounded LRU map whose entries are valid only under the tag they were stored with.

    Args:
        capacity: entries kept (least recently used dropped first).
    """

    def __init__(self, capacity: int) -> None:
        self.capacity = capacity
        self._items: OrderedDict[Hashable, tuple[Hashable, V]] = OrderedDict()

    def get(self, key: Hashable, tag: Hashable) -> V | None:
        """The value stored for ``key`` under ``tag``, or ``None`` (also for another tag)."""
        hit = self._items.get(key)
        if hit is None or hit[0] != tag:
            return None
        self._items.move_to_end(key)
        return hit[1]

    def put(self, key: Hashable, tag: Hashable, value: V) -> None:
        """Store ``value`` for ``key`` under ``tag``."""
        self._items[key] = (tag, value)
        self._items.move_to_end(key)
        while len(self._items) > self.capacity:
            self._items.popitem(last=False)

    def clear(self) -> None:
        """Forget everything."""
        self._items.clear()

    def __len__(self) -> int:
        return len(self._items)


__all__ = ["INVALID", "UNKNOWN", "VALID", "RoadmapValidity", "TaggedCache", "WorldTracker"]
