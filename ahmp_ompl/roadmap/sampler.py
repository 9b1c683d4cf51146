"""The seeded valid-state sampler of the roadmap builds (:class:`SeededValidStateSampler`).

Determinism: OMPL's global ``ou.RNG.setSeed`` only works before the first random number is drawn
in the process, so :func:`~ahmp_ompl.roadmap.builder.build_roadmap` does not rely on it. It installs a seeded
:class:`SeededValidStateSampler` (numpy ``Generator``) on the ``SpaceInformation`` and only *grows*
the roadmap (PRM's ``expandRoadmap`` uses PRM's internal RNG): same seed, same roadmap, in one
process or across processes.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
from ompl import base as ob

from ..errors import InputError
from ..ompl_state import (
    SO2,
    TWO_PI,
    leaves_of,
    read_state,
    write_state,
)

if TYPE_CHECKING:  # scipy is imported where it is used: ~0.3-0.9 s that a query from memory does not need
    pass

__all__ = [
    "SeededValidStateSampler",
]

#: Uniform draws generated per numpy call by the seeded sampler: amortizes the ~1 µs call cost.
_SAMPLE_BLOCK = 4096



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
