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
* Map updates (:meth:`~ahmp_ompl.scene.Scene.update_map`) are local: :meth:`WorldTracker.changes`
  gives the changed cells between two worlds (``None`` when anything else changed, e.g. an
  obstacle added or moved, an :meth:`WorldTracker.invalidate` call, or a world too old to
  remember), and :meth:`RoadmapValidity.carried` moves the flags of everything whose swept
  volume does not come near those cells (:mod:`ahmp_ompl.ahmp.sweep`) into the new world; only
  the rest start unknown. Any other change keeps the full reset above.
* :class:`TaggedCache` is a bounded LRU map whose entries carry the (world, roadmap size) key
  they were computed under and are misses under any other key — so connections made to a smaller
  (e.g. still empty) roadmap are never reused after it grew.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Any, Generic, TypeVar

V = TypeVar("V")

#: Worlds whose keys a :class:`WorldTracker` remembers for :meth:`WorldTracker.changes`.
WORLD_HISTORY = 256


class WorldTracker:
    """The one owner of the world's version (see the module docstring).

    Args:
        scene_version: reads the scene's change counter (``None``: no scene, only
            :meth:`invalidate` changes the world).
        scene_changes: the scene's :meth:`~ahmp_ompl.scene.Scene.changes_between` (``None``:
            every change is a change of anything).
    """

    def __init__(
        self,
        scene_version: Callable[[], int] | None = None,
        scene_changes: Callable[[int, int], list[Any] | None] | None = None,
    ) -> None:
        self._scene_version = scene_version
        self._scene_changes = scene_changes
        self._invalidations = 0
        self._key = self._read_key()
        self._version = 0
        self._keys: OrderedDict[int, tuple[int, int]] = OrderedDict({0: self._key})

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
            self._keys[self._version] = key
            while len(self._keys) > WORLD_HISTORY:
                self._keys.popitem(last=False)
        return self._version

    def changes(self, old: int, new: int) -> list[Any] | None:
        """The map changes (:class:`~ahmp_ompl.octomap.MapChange`) that lead from world ``old``
        to world ``new`` (``[]`` for the same world), or ``None`` when something else may have
        changed: an :meth:`invalidate` call, a non-map scene change, a world not remembered."""
        if old == new:
            return []
        a, b = self._keys.get(old), self._keys.get(new)
        if a is None or b is None or a[1] != b[1] or self._scene_changes is None or new < old:
            return None
        return self._scene_changes(a[0], b[0])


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

    def tagged(self, key: Hashable) -> tuple[Hashable, V] | None:
        """``(tag, value)`` stored for ``key`` under any tag, or ``None`` (for a caller that can
        prove an older entry still holds and store it again under the new tag)."""
        return self._items.get(key)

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


__all__ = ["TaggedCache", "WorldTracker"]
