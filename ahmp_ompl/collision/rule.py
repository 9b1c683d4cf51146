"""The motion rule: the one code that turns a straight motion into the states that are checked.

A motion ``a -> b`` of joint-space length ``d`` is checked at ``n`` equal steps, the states
``a + (k / n) (b - a)`` for ``k = 1..n`` (the start is taken as valid, as OMPL's motion validators
take it), in the order of OMPL's ``DiscreteMotionValidator``: the end state first, then the
midpoints of the open intervals (:func:`bisection_order`), so a colliding motion fails early.

``n`` is OMPL's ``StateSpace::validSegmentCount`` (``factor * ceil(d / longest)``, ``longest`` the
space's longest valid segment) raised to the certified count ``ceil(d / cert_step - COUNT_EPSILON)``
(no step longer than the certified step of :class:`~ahmp_ompl.collision.CollisionChecker`, so
nothing collides between two checked states), and at least 1. ``d`` is summed coordinate by
coordinate in order, as OMPL's ``RealVectorStateSpace::distance`` does, so the counts are OMPL's to
the last bit. Every motion check reads this rule: :meth:`CollisionChecker.segment_free` and
:meth:`~ahmp_ompl.collision.CollisionChecker.check_motion`, the certified motions
(:mod:`ahmp_ompl.collision.motions`), the batched validator of :mod:`ahmp_ompl.space`, and the
batched roadmap build (the compiled certificate gets the counts as arguments).
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

#: Default joint-space step between checked states along a motion (rad, joint-space Euclidean): the
#: paper's setting, coarser than the certified step on the UVMS (0.0085), which then decides.
DEFAULT_MOTION_RESOLUTION = 0.02

#: Slack of the certified count's ceiling: a motion exactly ``k`` certified steps long (up to float
#: round-off of ``d / cert_step``, ~1e-16 relative) needs ``k`` steps, not ``k + 1``.
COUNT_EPSILON = 1e-9


def _bisection(n: int) -> Iterator[int]:
    """1..n in DiscreteMotionValidator order, lazily: n first, then midpoints of the open intervals."""
    yield n
    queue = [(1, n - 1)]
    head = 0
    while head < len(queue):
        lo, hi = queue[head]
        head += 1
        if lo > hi:
            continue
        mid = (lo + hi) // 2
        yield mid
        queue.append((lo, mid - 1))
        queue.append((mid + 1, hi))


@functools.lru_cache(maxsize=4096)
def bisection_order(n: int) -> tuple[int, ...]:
    """1..n in DiscreteMotionValidator order: n first, then midpoints of the open intervals."""
    return tuple(_bisection(n))


@functools.lru_cache(maxsize=4096)
def bisection_prefix(n: int, k: int) -> tuple[int, ...]:
    """The first ``k`` entries of :func:`bisection_order` ``(n)``, without building the rest (a
    long motion's first states in that order cost a few steps, its whole order ~0.5 us per state)."""
    return tuple(itertools.islice(_bisection(n), max(k, 0)))


def certified_count(distance: float, cert_step: float | None) -> int:
    """Steps a motion of joint-space length ``distance`` needs so that none is longer than
    ``cert_step`` (1 when there is no certified step or no motion)."""
    if cert_step is None or not math.isfinite(cert_step) or cert_step <= 0.0 or distance <= 0.0:
        return 1
    return max(1, math.ceil(distance / cert_step - COUNT_EPSILON))


def motion_lengths(starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """Joint-space lengths of the motions ``starts[i] -> ends[i]``, the squares summed coordinate by
    coordinate in order (OMPL's ``RealVectorStateSpace::distance``, bit for bit)."""
    diff = np.atleast_2d(np.asarray(ends, dtype=float) - np.asarray(starts, dtype=float))
    total = np.zeros(len(diff))
    for j in range(diff.shape[1]):
        total += diff[:, j] * diff[:, j]
    out: np.ndarray = np.sqrt(total)
    return out


@dataclass(frozen=True)
class MotionRule:
    """How a straight motion is checked (see the module docstring).

    Attributes:
        longest: joint-space length of the longest valid segment (OMPL's
            ``getLongestValidSegmentLength``), > 0.
        factor: OMPL's ``getValidSegmentCountFactor`` (>= 1).
        cert_step: the certified step (0.0: none, the OMPL count alone).
    """

    longest: float
    factor: int = 1
    cert_step: float = 0.0

    def __post_init__(self) -> None:
        if not (self.longest > 0.0):
            raise ValueError(f"MotionRule.longest must be > 0, got {self.longest!r}")
        if self.factor < 1:
            raise ValueError(f"MotionRule.factor must be >= 1, got {self.factor!r}")
        if not (math.isfinite(self.cert_step) and self.cert_step >= 0.0):
            raise ValueError(f"MotionRule.cert_step must be a finite number >= 0, got {self.cert_step!r}")

    @classmethod
    def of(cls, longest: float, factor: int = 1, cert_step: float | None = None) -> MotionRule:
        """The rule for these numbers; a missing or infinite certified step means none."""
        step = float(cert_step) if cert_step is not None and math.isfinite(cert_step) else 0.0
        return cls(float(longest), int(factor), step)

    @classmethod
    def for_space(cls, space: Any, cert_step: float | None) -> MotionRule:
        """The rule of an OMPL state space (its current resolution) with ``cert_step``."""
        return cls.of(space.getLongestValidSegmentLength(), space.getValidSegmentCountFactor(), cert_step)

    @property
    def kernel_args(self) -> tuple[float, int, float]:
        """``(longest, factor, cert_step)``: the numbers a compiled kernel is given."""
        return self.longest, self.factor, self.cert_step

    def count(self, distance: float) -> int:
        """States checked on a motion of joint-space length ``distance``."""
        n = self.factor * math.ceil(distance / self.longest)
        return max(1, n, certified_count(distance, self.cert_step or None))

    def counts(self, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
        """States checked on each motion ``starts[i] -> ends[i]`` (int64)."""
        dist = motion_lengths(starts, ends)
        n = self.factor * np.ceil(dist / self.longest)
        if self.cert_step > 0.0:
            n = np.maximum(n, np.where(dist > 0.0, np.ceil(dist / self.cert_step - COUNT_EPSILON), 1.0))
        out: np.ndarray = np.maximum(n, 1.0).astype(np.int64)
        return out

    def states(self, a: np.ndarray, b: np.ndarray, n: int | None = None) -> np.ndarray:
        """The checked states of ``a -> b`` in check order ((n, d) array); ``n`` (e.g. a count
        computed elsewhere) is raised to the certified count when it is smaller."""
        a = np.asarray(a, dtype=float)
        b = np.asarray(b, dtype=float)
        if n is None:
            n = self.count(float(motion_lengths(a[None, :], b[None, :])[0]))
        else:
            n = max(1, int(n), certified_count(float(motion_lengths(a[None, :], b[None, :])[0]),
                                               self.cert_step or None))
        return interpolate(a, b, n, bisection_order(n))


def interpolate(a: np.ndarray, b: np.ndarray, n: int, ks: Sequence[int] | np.ndarray) -> np.ndarray:
    """The states ``a + (k / n) (b - a)`` for the step indices ``ks`` ((len(ks), d) array), the
    end state ``k = n`` being ``b`` itself (OMPL checks it, not its interpolation): the one formula
    of a state on a motion."""
    k = np.asarray(ks)
    t = k.astype(float) / n
    out: np.ndarray = a[None, :] + t[:, None] * (b - a)[None, :]
    out[k == n] = b
    return out


__all__ = [
    "COUNT_EPSILON",
    "DEFAULT_MOTION_RESOLUTION",
    "MotionRule",
    "bisection_order",
    "bisection_prefix",
    "certified_count",
    "interpolate",
    "motion_lengths",
]
