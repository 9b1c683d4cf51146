"""The world's one version number, and the caches that are rebuilt when it moves.

Everything the library keeps that depends on the obstacles — a collision checker's obstacle
geometry, the free-space certificate, the certified motion checks, a planner's roadmap edge
flags, connections and primitives — says which world it was computed for by one number:
:attr:`World.version`. A :class:`~ahmp_ompl.scene.Scene` owns a :class:`World` and moves it on
every change of its obstacles (add, remove, move, robot pose, map updates); a planner on a plain
OMPL problem (no scene) owns one of its own, moved only by an explicit
:meth:`World.invalidate`. There is no second counter to keep in step.

* :class:`World` also remembers, for its last :data:`WORLD_HISTORY` changes, which map cells each
  one changed (``None``: anything may have changed), so :meth:`World.changes` can tell a planner
  that only some cells moved between two versions (local repair) or that it must reset.
* :class:`WorldCached` is the one "rebuild when the world moved" helper: a single value built for
  one version and rebuilt on the first read after the version changed.
* :class:`TaggedCache` is a bounded LRU map whose entries carry the tag (e.g. world version and
  roadmap size) they were computed under and are misses under any other tag.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable, Hashable, Sequence
from typing import Any, Generic, TypeVar

V = TypeVar("V")

#: Changes a :class:`World` remembers the changed cells of (older ones: "anything changed").
WORLD_HISTORY = 256


class World:
    """The one owner of a world's version (see the module docstring).

    Args:
        history: changes remembered for :meth:`changes` (at least 1).
    """

    def __init__(self, history: int = WORLD_HISTORY) -> None:
        self._version = 0
        self._history = max(1, int(history))
        #: (version after the change, the cells it changed or ``None`` for "anything")
        self._log: list[tuple[int, tuple[Any, ...] | None]] = []

    @property
    def version(self) -> int:
        """The current version: increases by one on every change (read-only)."""
        return self._version

    def changed(self, cells: Sequence[Any] | None = None) -> int:
        """Record one change of the world and return the new version. ``cells``: the map cells
        (:class:`~ahmp_ompl.octomap.MapChange`) it changed, or ``None`` when anything may have."""
        self._version += 1
        self._log.append((self._version, None if cells is None else tuple(cells)))
        if len(self._log) > self._history:
            del self._log[: len(self._log) - self._history]
        return self._version

    def invalidate(self) -> None:
        """Say that anything may have changed (e.g. a plain OMPL problem's validity checker)."""
        self.changed(None)

    def changes(self, old: int, new: int) -> list[Any] | None:
        """The map cells changed from version ``old`` to ``new`` (``[]``: the same version), or
        ``None`` when anything may have changed in between: a change other than a map update, a
        version older than the history remembers, or ``new`` not after ``old``."""
        if old == new:
            return []
        if new < old or new > self._version or old < 0:
            return None
        entries = [c for v, c in self._log if old < v <= new]
        if len(entries) != new - old:  # older than the history remembers
            return None
        out: list[Any] = []
        for c in entries:
            if c is None:
                return None
            out.extend(c)
        return out


class WorldCached(Generic[V]):
    """One value built for one version of a :class:`World`, rebuilt on the first :meth:`get`
    after the version changed (or after the world object was replaced: two worlds' version
    numbers say nothing about each other).

    Args:
        world: the world the value depends on, or a callable returning it (read at each call,
            for owners whose world can be replaced).
        build: makes the value for the current world (it may return ``None``, e.g. "does not
            apply", which is cached like any value).
    """

    def __init__(self, world: World | Callable[[], World], build: Callable[[], V]) -> None:
        self._fixed: World | None = world if isinstance(world, World) else None
        self._world_of: Callable[[], World] | None = None if isinstance(world, World) else world
        self._build = build
        self._value: V | None = None
        #: the world object and its version the value was built for (None: not built)
        self._built_world: World | None = None
        self._built_version = -1

    def _world(self) -> World:
        return self._fixed if self._fixed is not None else self._world_of()  # type: ignore[misc]

    @property
    def fresh(self) -> bool:
        """True when a value was built for the current version (of the same world object)."""
        world = self._world()
        return world is self._built_world and world._version == self._built_version

    def get(self) -> V:
        """The value for the current version (built now when the world moved since)."""
        world: World = self._fixed if self._fixed is not None else self._world_of()  # type: ignore[misc]
        if world is self._built_world and world._version == self._built_version:
            return self._value  # type: ignore[return-value]
        version = world._version  # read before building: a change during the build is seen next time
        self._built_world = None  # a build that raises leaves it stale
        self._value = self._build()
        self._built_world, self._built_version = world, version
        return self._value  # type: ignore[return-value]

    def peek(self) -> V | None:
        """The value when it is fresh, else ``None`` (never builds)."""
        return self._value if self.fresh else None

    def reset(self) -> None:
        """Forget the value (the next :meth:`get` builds it)."""
        self._value = None
        self._built_world = None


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


__all__ = ["WORLD_HISTORY", "TaggedCache", "World", "WorldCached"]
