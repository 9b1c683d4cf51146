"""OMPL states and numpy arrays: conversion for any real-vector / SO(2) / compound state space,
and the space's distance on arrays (:class:`SpaceMetric`).

Binding quirk of OMPL 2.0.1's nanobind wheel worked around here: ``StateSpace.copyToReals`` fills a
temporary copy of the list and ``copyFromReals`` crashes the interpreter, so states are read and
written by index (``state[i]``, ``compound[k]``, ``so2.value``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from ompl import base as ob
from ompl import geometric as og

from .errors import ConfigurationError, InputError

#: Subspace kinds of :class:`SpaceMetric`.
REAL = "real"
SO2 = "so2"
TWO_PI = 2.0 * math.pi


# --- state conversion --------------------------------------------------------------------------
@dataclass(frozen=True)
class Leaf:
    """One real-vector or SO(2) subspace of a (possibly compound) state space."""

    kind: str  # REAL or SO2
    path: tuple[int, ...]  # subspace indices from the root state down to this leaf
    offset: int  # first coordinate in the flattened array
    size: int  # number of coordinates
    weight: float  # product of the compound weights along ``path``
    low: tuple[float, ...]
    high: tuple[float, ...]


def _leaves(space: ob.StateSpace) -> tuple[Leaf, ...]:
    """Flatten ``space`` into its real-vector / SO(2) leaves, in OMPL's subspace order."""
    out: list[Leaf] = []

    def visit(s: ob.StateSpace, path: tuple[int, ...], weight: float) -> None:
        offset = sum(leaf.size for leaf in out)
        if isinstance(s, ob.RealVectorStateSpace):
            b = s.getBounds()
            low, high = tuple(float(x) for x in b.low), tuple(float(x) for x in b.high)
            out.append(Leaf(REAL, path, offset, s.getDimension(), weight, low, high))
        elif isinstance(s, ob.SO2StateSpace):
            out.append(Leaf(SO2, path, offset, 1, weight, (-math.pi,), (math.pi,)))
        elif type(s) is ob.CompoundStateSpace:
            for k in range(s.getSubspaceCount()):
                visit(s.getSubspace(k), (*path, k), weight * float(s.getSubspaceWeight(k)))
        else:
            raise InputError(
                f"state space {s.getName()!r} of type {type(s).__name__} is not supported; "
                "supported: RealVectorStateSpace, SO2StateSpace, and CompoundStateSpace of those"
            )

    visit(space, (), 1.0)
    return tuple(out)


_LEAF_CACHE: dict[int, tuple[Any, tuple[Leaf, ...]]] = {}


def leaves_of(space: ob.StateSpace) -> tuple[Leaf, ...]:
    """:func:`_leaves` memoized per space object (keeps a reference, so ids are not reused)."""
    hit = _LEAF_CACHE.get(id(space))
    if hit is not None and hit[0] is space:
        return hit[1]
    leaves = _leaves(space)
    _LEAF_CACHE[id(space)] = (space, leaves)
    return leaves


def _substate(state: Any, path: tuple[int, ...]) -> Any:
    for k in path:
        state = state[k]
    return state


def read_state(leaves: tuple[Leaf, ...], state: Any) -> list[float]:
    if len(leaves) == 1 and leaves[0].kind == REAL and not leaves[0].path:
        return [state[i] for i in range(leaves[0].size)]
    out: list[float] = []
    for leaf in leaves:
        sub = _substate(state, leaf.path)
        if leaf.kind == REAL:
            out.extend(sub[i] for i in range(leaf.size))
        else:
            out.append(sub.value)
    return out


def write_state(leaves: tuple[Leaf, ...], state: Any, values: Sequence[float]) -> None:
    if len(leaves) == 1 and leaves[0].kind == REAL and not leaves[0].path:
        for i, x in enumerate(values):
            state[i] = x
        return
    for leaf in leaves:
        sub = _substate(state, leaf.path)
        if leaf.kind == REAL:
            for i in range(leaf.size):
                sub[i] = values[leaf.offset + i]
        else:
            sub.value = values[leaf.offset]


def as_config(leaves: tuple[Leaf, ...], arr: Any, what: str = "configuration") -> np.ndarray:
    d = sum(leaf.size for leaf in leaves)
    q = np.asarray(arr, dtype=np.float64)
    if q.shape != (d,):
        raise ConfigurationError(f"{what} has shape {q.shape}; expected ({d},)")
    if not np.all(np.isfinite(q)):
        raise ConfigurationError(f"{what} is not finite: {q.tolist()}")
    return q


def state_to_array(space: ob.StateSpace, state: ob.State) -> np.ndarray:
    """Coordinates of ``state`` as a (d,) float64 array, in the flattened order of ``space``.

    SO(2) angles are read as stored (radians, OMPL keeps them in [-pi, pi)).
    """
    return np.array(read_state(leaves_of(space), state), dtype=np.float64)


def array_to_state(space: ob.StateSpace, arr: Any) -> ob.State:
    """A new state of ``space`` holding the (d,) coordinates ``arr`` (every coordinate is set).

    Raises ConfigurationError if ``arr`` has the wrong size or is not finite.
    """
    leaves = leaves_of(space)
    q = as_config(leaves, arr)
    state = space.allocState()
    write_state(leaves, state, q.tolist())
    return state


def path_to_array(space: ob.StateSpace, path: og.PathGeometric) -> np.ndarray:
    """Waypoints of an OMPL geometric path as an (m, d) float64 array."""
    leaves = leaves_of(space)
    rows = [read_state(leaves, path.getState(i)) for i in range(path.getStateCount())]
    d = sum(leaf.size for leaf in leaves)
    return np.array(rows, dtype=np.float64).reshape(len(rows), d)


def array_to_path(si: ob.SpaceInformation, waypoints: Any) -> og.PathGeometric:
    """An OMPL geometric path through the (m, d) ``waypoints`` (states are copied into the path)."""
    space = si.getStateSpace()
    path = og.PathGeometric(si)
    for row in np.asarray(waypoints, dtype=np.float64):
        path.append(array_to_state(space, row))
    return path


# --- metric ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SpaceMetric:
    """OMPL's distance of a real-vector / SO(2) / compound space, on flattened coordinates.

    ``d(a, b) = sum_i w_i d_i(a_i, b_i)`` over the leaves: ``d_i`` is the L2 norm for a real-vector
    leaf and the wrapped angle difference ``min(|da|, 2 pi - |da|)`` for an SO(2) leaf; ``w_i`` the
    product of the compound weights. It is a metric (triangle inequality), so the A* heuristic built
    on it is consistent. ``euclidean`` is True when it is the plain Euclidean norm.
    """

    kinds: tuple[str, ...]
    sizes: tuple[int, ...]
    weights: tuple[float, ...]

    def __post_init__(self) -> None:
        if not (len(self.kinds) == len(self.sizes) == len(self.weights)) or not self.kinds:
            raise InputError("SpaceMetric needs one kind, size and weight per leaf (at least one)")
        for k, s, w in zip(self.kinds, self.sizes, self.weights, strict=True):
            if k not in (REAL, SO2):
                raise InputError(f"unknown metric leaf kind {k!r}; available: {REAL}, {SO2}")
            if s < 1 or (k == SO2 and s != 1):
                raise InputError(f"metric leaf {k!r} has invalid size {s}")
            if not (math.isfinite(w) and w >= 0.0):
                raise InputError(f"metric leaf weight {w} must be finite and >= 0")

    @classmethod
    def euclid(cls, dim: int) -> SpaceMetric:
        """The Euclidean metric of R^dim."""
        return cls((REAL,), (int(dim),), (1.0,))

    @classmethod
    def from_space(cls, space: ob.StateSpace) -> SpaceMetric:
        """The metric OMPL's ``space.distance`` computes."""
        leaves = _leaves(space)
        return cls(
            tuple(leaf.kind for leaf in leaves),
            tuple(leaf.size for leaf in leaves),
            tuple(leaf.weight for leaf in leaves),
        )

    @property
    def dim(self) -> int:
        """Number of flattened coordinates."""
        return sum(self.sizes)

    @property
    def euclidean(self) -> bool:
        """True if this is the Euclidean norm (one real-vector leaf of weight 1)."""
        return self.kinds == (REAL,) and self.weights == (1.0,)

    def distance(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Distances between rows of ``a`` and ``b`` (broadcast over the leading axes)."""
        a = np.asarray(a, dtype=np.float64)
        b = np.asarray(b, dtype=np.float64)
        if self.euclidean:
            return np.asarray(np.linalg.norm(a - b, axis=-1))
        total: np.ndarray = np.zeros(np.broadcast_shapes(a.shape[:-1], b.shape[:-1]))
        off = 0
        for kind, size, w in zip(self.kinds, self.sizes, self.weights, strict=True):
            diff = a[..., off : off + size] - b[..., off : off + size]
            if kind == REAL:
                total = total + w * np.linalg.norm(diff, axis=-1)
            else:
                ad = np.abs(diff[..., 0]) % TWO_PI
                total = total + w * np.minimum(ad, TWO_PI - ad)
            off += size
        return total

    def scalar(self) -> Callable[[Sequence[float], Sequence[float]], float]:
        """A fast pure-Python ``d(a, b)`` on sequences (used by A* per vertex)."""
        if self.euclidean:
            return math.dist
        spans = []
        off = 0
        for kind, size, w in zip(self.kinds, self.sizes, self.weights, strict=True):
            spans.append((kind == REAL, off, off + size, w))
            off += size

        def dist(a: Sequence[float], b: Sequence[float]) -> float:
            total = 0.0
            for real, lo, hi, w in spans:
                if real:
                    total += w * math.dist(a[lo:hi], b[lo:hi])
                else:
                    ad = abs(a[lo] - b[lo]) % TWO_PI
                    total += w * min(ad, TWO_PI - ad)
            return total

        return dist


__all__ = [
    "Leaf",
    "REAL",
    "SO2",
    "SpaceMetric",
    "TWO_PI",
    "array_to_path",
    "array_to_state",
    "as_config",
    "leaves_of",
    "path_to_array",
    "read_state",
    "state_to_array",
    "write_state",
]
