"""Search costs of one AHMP query: one :class:`CostModel`, built once per query.

Three kinds, chosen when the query starts and never changed during it:

* ``length`` — joint-space path length times ``w_distance`` (the default). A valid straight motion
  is then optimal (triangle inequality), which the planner uses to skip searches.
* ``composite`` — ``w_distance`` x length + ``w_energy`` x sum_j c_j |dq_j| + ``w_time`` x
  max_j |dq_j| / v_j + ``w_uncertainty`` x length x R(clearance): the paper's weighted cost over
  distance, energy, execution time and the Bayesian network's uncertainty. R is the network's
  risk of a motion at its clearance (the minimum along the motion, sampled between its ends),
  R = -ln P(success | E, clearance), with the path length summed out
  (:meth:`~ahmp_ompl.belief.BayesianNetwork.p_success_at_clearance`). Two choices make the
  outcomes of whole paths, which is what the network learns from, inform the cost of one edge:
  the length is summed out over the lengths of the executed paths (asking about a motion as a
  *short* path would read CPD rows no outcome ever fills), and the risk is a log-probability per
  unit length, so the sum over a path at one clearance is the log of the probability that a path
  like it succeeds (hazards add where probabilities multiply). In calm water R ~ U = 1 - P; in a
  strong current it grows faster than U, so a nearly certain failure is worth a long detour.
  ``w_uncertainty`` is the query's caution weight (raised when no cached motion clears the success
  floor).
* ``objective`` — an OMPL ``OptimizationObjective`` set on the problem definition.

The model answers the cost of a motion, of a path, of roadmap connections, and gives the per-edge
cost array of the roadmap's CSR (``None`` for plain length, so A* uses the stored weights) with an
admissible heuristic scale. Clearances come from a :class:`ClearanceOracle`, whose memo is tagged
with the world it was measured in.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from ompl import base as ob

from ..belief import BayesianNetwork, Observation
from ..errors import OptionsError
from ..roadmap import Roadmap
from ..world import TaggedCache

#: Floor of P(success) in the risk -ln P (the risk of one motion is at most ~6.9 per unit length).
MIN_P_SUCCESS = 1e-3
#: Clearances memoized per world (configurations asked again by a path's cost and connections).
CLEARANCE_MEMO_SIZE = 8192
#: Largest joint-space step (rad / m) between clearance samples along a motion: a straight motion
#: between two clear configurations can pass close to an obstacle in between (a gap between two
#: structures), so a motion's clearance is its minimum over samples this far apart. At 0.1 a
#: point 0.4 m from its joint moves 4 cm between samples.
MOTION_CLEARANCE_STEP = 0.1
#: Largest step between the clearance samples of a roadmap edge (coarser: every edge of the
#: roadmap is sampled once per world; 0.25 puts about three interior samples on a median edge).
EDGE_CLEARANCE_STEP = 0.25
#: A path's sample whose clearance lower bound (the screen's) exceeds the smallest clearance
#: measured on the path by more than this (m) cannot be its minimum and is not measured: the
#: tolerance the capped clearance itself skips pairs with (collision.checker.BOUND_SKIP_TOLERANCE).
SAMPLE_SKIP_TOLERANCE = 1e-5

CostKind = Literal["length", "composite", "objective"]


#: Slack (m) of the clearance cap above what the network can tell apart (:func:`clearance_cap`).
CLEARANCE_CAP_SLACK = 0.02


def clearance_cap(thresholds: Sequence[float], scene: Any | None = None) -> float:
    """The smallest clearance (m) above which the network sees no difference: its top
    clearance threshold, plus the most that map evidence can take off a path's clearance
    (:func:`~ahmp_ompl.belief.apply_map_evidence`: up to one cell of the coarsest point-cloud
    map in ``scene``), plus :data:`CLEARANCE_CAP_SLACK`. A clearance at or above it falls in the
    widest bin whatever its exact value, so ``min(clearance, cap)`` bins as the clearance does."""
    cell = 0.0
    if scene is not None:
        cell = max((float(o.occupancy.resolution) for o in scene if o.type == "octree" and o.occupancy is not None),
                   default=0.0)
    return float(max(thresholds)) + cell + CLEARANCE_CAP_SLACK


class ClearanceOracle:
    """Clearance of configurations to the obstacles, memoized for one world at a time.

    With a ``cap`` every value is ``min(clearance, cap)``: exact below the cap, the cap itself
    where the robot is at least that far from every obstacle (the network only bins clearance,
    :func:`clearance_cap`), which spares an exact distance query almost everywhere (against a
    point-cloud octree one costs milliseconds). Values of primitives, costs and features built
    from this oracle carry the same meaning: a reported ``cap`` reads "at least ``cap``".

    Args:
        fn: ``fn(q, cap)``, the exact-geometry clearance of configuration ``q``, or
            ``min(clearance, cap)`` when ``cap`` is not ``None`` (``None``: no scene, always
            ``inf``).
        cap: ``None`` (exact values), a cap in m, or a callable giving it (asked once per
            world: it may depend on the scene's maps and the network's thresholds).
        carry: ``carry(old, new, q, value)``: True when a value measured at ``q`` in world
            ``old`` still holds in world ``new`` (after a map update, no changed cell within
            ``value`` of the robot at ``q``: added cells that far cannot lower the minimum,
            removed ones were not it; :meth:`~ahmp_ompl.ahmp.repair.MapRepair.clearance_carries`).
            ``None``: every new world measures again.
        screen: ``screen(qs, cap) -> (mask, lower)``: ``mask`` marks the rows of ``qs``
            (n x dim) whose ``min(clearance, cap)`` is certainly ``cap`` (a compiled lower bound
            of the clearance at least ``cap``: :meth:`~ahmp_ompl.collision.certificate.ClearanceBound.bounds`);
            those values are set to ``cap`` without ``fn``; the rest are measured by
            ``fn(q, cap, lower[i])`` (per-pair distance bounds, so that ``fn`` may skip pairs that
            cannot be the nearest) or ``fn(q, cap)`` when ``lower`` is ``None``. Batched: one call
            per motion, path, or roadmap. ``None``: every value is measured by ``fn(q, cap)``.
    """

    def __init__(
        self,
        fn: Callable[[np.ndarray, float | None], float] | None,
        cap: float | Callable[[], float] | None = None,
        carry: Callable[[int, int, np.ndarray, float], bool] | None = None,
        screen: Callable[[np.ndarray, float], tuple[np.ndarray, np.ndarray | None]] | None = None,
    ) -> None:
        if cap is not None and not callable(cap) and not (math.isfinite(cap) and cap > 0.0):
            raise OptionsError(f"clearance cap must be a finite distance > 0 m or None, got {cap!r}")
        self._fn = fn
        self._cap = cap
        self._carry = carry
        self._screen = screen
        self._lower: dict[bytes, np.ndarray] = {}  # pair bounds of samples about to be measured
        #: values set to the cap by the screen, without a measurement (a counter)
        self.screened = 0
        #: memo lookups answered by a value carried from an older world (a counter)
        self.carried = 0
        self._cap_world: tuple[int, float | None] | None = None
        self._least_cap = math.inf  # the smallest cap any value was measured under
        # value and the cap it was measured under (inf: exact)
        self._memo: TaggedCache[tuple[float, float]] = TaggedCache(CLEARANCE_MEMO_SIZE)
        self._vertices: tuple[tuple[int, int, float | None], np.ndarray] | None = None
        self._edges: tuple[tuple[int, int, float | None], np.ndarray] | None = None

    @property
    def available(self) -> bool:
        """True when clearances are measured (a planning context with a scene)."""
        return self._fn is not None

    def variant(self, *, cap: float | None = None, screen: bool = True) -> ClearanceOracle:
        """A new oracle (empty memo) measuring as this one does: the same exact clearance, the
        cap ``cap`` (``None``: this oracle's), with this oracle's screen or, ``screen=False``,
        none (every value measured exactly); no carrying across worlds. For comparing the
        screened and the exact measurements side by side."""
        return ClearanceOracle(self._fn, cap=self._cap if cap is None else cap,
                               screen=self._screen if screen else None)

    def cap(self, world: int) -> float | None:
        """The cap (m) of the values in ``world`` (``None``: exact values)."""
        if self._cap is None or not callable(self._cap):
            if self._cap is not None:
                self._least_cap = self._cap
            return self._cap
        if self._cap_world is None or self._cap_world[0] != world:
            value = float(self._cap())
            if not (math.isfinite(value) and value > 0.0):
                raise OptionsError(f"clearance cap must be a finite distance > 0 m, got {value!r}")
            self._cap_world = (world, value)
            self._least_cap = min(self._least_cap, value)
        return self._cap_world[1]

    def settled(self, value: float, world: int) -> bool:
        """True when ``value``, measured by this oracle in an earlier world and carried into
        ``world``, means what this world's values mean: exact (below every cap used so far) or
        at least this world's cap. False: it may be an older, smaller cap; measure again."""
        cap = self.cap(world)
        return cap is None or value < self._least_cap or value >= cap

    def _measure(self, q: np.ndarray, cap: float | None, lower: np.ndarray | None = None) -> float:
        assert self._fn is not None
        if lower is None and self._lower:
            lower = self._lower.pop(np.asarray(q, dtype=np.float64).tobytes(), None)
        if lower is not None:
            return float(self._fn(q, cap, lower))  # type: ignore[call-arg]
        return float(self._fn(q, cap))

    def _measure_many(self, qs: np.ndarray, cap: float | None) -> np.ndarray:
        """``_measure`` of every row of ``qs``; the rows the screen clears are ``cap`` unmeasured."""
        values = np.empty(len(qs))
        done = np.zeros(len(qs), dtype=bool)
        lower = None
        if self._screen is not None and cap is not None and len(qs):
            mask, lower = self._screen(qs, cap)
            done = np.asarray(mask, dtype=bool)
            values[done] = cap
            self.screened += int(done.sum())
        for i in np.flatnonzero(~done):
            values[i] = self._measure(qs[i], cap, None if lower is None else lower[i])
        return values

    def _prefetch(self, qs: np.ndarray, world: int) -> None:
        """Memoize ``cap`` for the configurations ``qs`` that have no memoized value and that the
        screen clears (one screen call for all of them); the others are left to :meth:`at`."""
        if self._screen is None or self._fn is None or not len(qs):
            return
        cap = self.cap(world)
        if cap is None:
            return
        keys = [np.asarray(q, dtype=np.float64).tobytes() for q in qs]
        fresh = [i for i, key in enumerate(keys) if self._memo.tagged(key) is None]
        if not fresh:
            return
        mask, lower = self._screen(np.ascontiguousarray(qs[fresh], dtype=np.float64), cap)
        done = np.asarray(mask, dtype=bool)
        self._lower.clear()
        for r, (i, ok) in enumerate(zip(fresh, done, strict=True)):
            if ok:
                self._memo.put(keys[i], world, (cap, cap))
            elif lower is not None:  # measured next, by at(): with the pair bounds
                self._lower[keys[i]] = lower[r]
        self.screened += int(done.sum())

    @staticmethod
    def _samples(a: np.ndarray, b: np.ndarray, step: float) -> np.ndarray:
        """Both ends and the interior samples (at most ``step`` apart) of the motion a -> b."""
        n = max(1, math.ceil(float(np.linalg.norm(b - a)) / step))
        inner = [a + (b - a) * (k / n) for k in range(1, n)]
        return np.array([a, b, *inner])

    def at(self, q: np.ndarray, world: int) -> float:
        """Clearance of configuration ``q`` in ``world`` (``min(clearance, cap)`` with a cap)."""
        if self._fn is None:
            return math.inf
        cap = self.cap(world)
        limit = math.inf if cap is None else cap
        key = np.asarray(q, dtype=np.float64).tobytes()
        known = self._memoized(key, q, world, limit)
        if known is not None:
            return known
        value = self._measure(q, cap)
        self._memo.put(key, world, (value, limit))
        return value

    def _memoized(self, key: bytes, q: np.ndarray, world: int, limit: float) -> float | None:
        """The memoized clearance of ``q`` (``key`` its bytes) good for ``world`` and its cap
        ``limit``, or ``None``."""
        entry = self._memo.tagged(key)
        if entry is None:
            return None
        tag, hit = entry
        # a value is good for this cap if it is exact (below the cap it was measured under)
        # or was capped at or above this cap
        good = hit[0] < hit[1] or hit[1] >= limit
        if good and tag != world:
            good = (self._carry is not None and isinstance(tag, int) and tag < world
                    and self._carry(tag, world, np.asarray(q, dtype=np.float64), hit[0]))
            if good:
                self._memo.put(key, world, hit)
                self.carried += 1
        return min(hit[0], limit) if good else None

    def of_vertices(self, roadmap: Roadmap, world: int) -> np.ndarray:
        """Clearance of every roadmap vertex in ``world`` (computed once per world and size)."""
        cap = self.cap(world)
        tag = (world, roadmap.n_vertices, cap)
        if self._vertices is not None and self._vertices[0] == tag:
            return self._vertices[1]
        if self._fn is None:
            values = np.full(roadmap.n_vertices, np.inf)
        else:
            values = self._measure_many(np.asarray(roadmap.vertices, dtype=np.float64), cap)
        self._vertices = (tag, values)
        return values

    def motion(self, a: np.ndarray, b: np.ndarray, world: int, step: float = MOTION_CLEARANCE_STEP) -> float:
        """Minimum clearance along the straight motion a -> b: both ends and interior samples at
        most ``step`` apart (joint space)."""
        if self._fn is None:
            return math.inf
        a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
        qs = self._samples(a, b, step)
        self._prefetch(qs, world)
        # every sample through the world-tagged memo: a cached path's features are asked again by
        # each reuse decision and highway scan in the same world
        value = min(self.at(q, world) for q in qs)
        self._lower.clear()
        return value

    def of_edges(self, roadmap: Roadmap, world: int) -> np.ndarray:
        """Clearance along every roadmap edge, aligned with the CSR (both directions of an edge
        alike): the endpoints' and interior samples at most ``EDGE_CLEARANCE_STEP`` apart.
        Computed once per world and roadmap size."""
        cap = self.cap(world)
        tag = (world, roadmap.n_vertices, cap)
        if self._edges is not None and self._edges[0] == tag:
            return self._edges[1]
        vert = self.of_vertices(roadmap, world)
        src = np.repeat(np.arange(roadmap.n_vertices), np.diff(roadmap.indptr))
        dst = np.asarray(roadmap.indices)
        values = np.minimum(vert[src], vert[dst])
        if self._fn is not None:
            verts = roadmap.vertices
            lengths = np.asarray(roadmap.weights, dtype=float)
            inner: dict[tuple[int, int], float] = {}
            for e in range(len(src)):
                a, b = int(src[e]), int(dst[e])
                key = (a, b) if a < b else (b, a)
                if key not in inner:
                    n = max(1, math.ceil(lengths[e] / EDGE_CLEARANCE_STEP))
                    qa, qb = verts[key[0]], verts[key[1]]
                    inner[key] = min((self._measure(qa + (qb - qa) * (k / n), cap) for k in range(1, n)),
                                     default=math.inf)
                values[e] = min(values[e], inner[key])
        self._edges = (tag, values)
        return values

    def path(self, path: np.ndarray, vids: np.ndarray, roadmap: Roadmap | None, world: int) -> float:
        """Minimum clearance along a path: over its motions (:meth:`motion`), not only its waypoints."""
        if self._fn is None:
            return math.inf
        if len(path) == 1:
            return self.at(path[0], world)
        motions = list(zip(np.asarray(path[:-1], dtype=np.float64), np.asarray(path[1:], dtype=np.float64),
                           strict=True))
        samples = np.concatenate([self._samples(a, b, MOTION_CLEARANCE_STEP) for a, b in motions])
        self._prefetch(samples, world)  # one screen call for the whole path
        value = self._least(samples, world)
        self._lower.clear()
        return value

    def _least(self, qs: np.ndarray, world: int) -> float:
        """``min(self.at(q) for q in qs)``, measuring fewer samples: the memoized ones first, then
        the others in the order of the screen's lower bounds (``_prefetch``), up to the first
        whose bound exceeds the least value found (it and the rest cannot be the minimum)."""
        cap = self.cap(world)
        limit = math.inf if cap is None else cap
        best = math.inf
        pending: list[tuple[float, int, bytes]] = []
        for i, q in enumerate(qs):
            key = np.asarray(q, dtype=np.float64).tobytes()
            known = self._memoized(key, q, world, limit)
            if known is not None:
                best = min(best, known)
                continue
            lower = self._lower.get(key)
            pending.append((-math.inf if lower is None or not len(lower) else float(np.min(lower)), i, key))
        pending.sort()
        for bound, i, _ in pending:
            if bound > best + SAMPLE_SKIP_TOLERANCE:
                break
            best = min(best, self.at(qs[i], world))
        return best

    def known_upper(self, path: np.ndarray, world: int, enough: float = -math.inf) -> float:
        """An upper bound (m) of :meth:`path` from the samples of ``path`` already memoized in
        ``world``, measuring none: the path's minimum is at most any of its samples' values.
        ``inf`` when none is known (or without a clearance function). A path that runs along a
        measured one (a highway leg over a cached path's segment) shares that path's samples.
        The scan stops at the first value below ``enough`` (a bound the caller needs no tighter)."""
        if self._fn is None or not len(path):
            return math.inf
        cap = self.cap(world)
        limit = math.inf if cap is None else cap
        pts = np.asarray(path, dtype=np.float64)
        best = math.inf
        for q in pts if len(pts) == 1 else _motion_samples(pts, MOTION_CLEARANCE_STEP):
            known = self._memoized(q.tobytes(), q, world, limit)
            if known is not None and known < best:
                best = known
                if best < enough:
                    break
        return best

    def clear(self) -> None:
        """Forget every memoized clearance."""
        self._memo.clear()
        self._lower.clear()
        self._vertices = None
        self._edges = None


def _motion_samples(pts: np.ndarray, step: float) -> np.ndarray:
    """The samples :meth:`ClearanceOracle.path` takes along the motions of the path ``pts``
    (:meth:`ClearanceOracle._samples` of each motion, the same values bit for bit: the same
    operations on the same numbers), the waypoints first, then each motion's interior samples."""
    a, b = pts[:-1], pts[1:]
    d = b - a
    ratio = np.sqrt(np.einsum("ij,ij->i", d, d)) / step
    n = np.maximum(1, np.ceil(ratio)).astype(np.int64)
    # counted as _samples counts: where a rounding difference of the vectorised norm could move
    # the count (a length within 1e-9 of a multiple of the step), with its own formula
    for i in np.flatnonzero(np.abs(ratio - np.round(ratio)) <= 1e-9 * np.maximum(1.0, ratio)).tolist():
        n[i] = max(1, math.ceil(float(np.linalg.norm(d[i])) / step))
    inner = n - 1
    if not inner.sum():
        return pts
    motion = np.repeat(np.arange(len(a)), inner)
    k = np.arange(int(inner.sum())) - np.repeat(np.cumsum(inner) - inner, inner) + 1
    frac = k / n[motion]
    return np.concatenate([pts, a[motion] + (b[motion] - a[motion]) * frac[:, None]])


@dataclass(frozen=True)
class CostWeights:
    """The composite cost's weights and per-joint scales (from :class:`AHMPOptions`)."""

    w_distance: float
    w_energy: float
    w_time: float
    energy: np.ndarray
    velocity: np.ndarray


class CostModel:
    """The search cost of one query (see the module docstring).

    Args:
        weights: the composite weights.
        w_uncertainty: this query's weight of the network's uncertainty.
        objective: an OMPL objective replacing the composite cost, or ``None``.
        belief, observation: the network and the evidence the uncertainty is asked under.
        clearance: the clearance oracle; ``world``: the world clearances are measured in.
        to_state: converts a configuration to an OMPL state (objective costs).
    """

    def __init__(
        self,
        weights: CostWeights,
        *,
        w_uncertainty: float,
        objective: ob.OptimizationObjective | None,
        belief: BayesianNetwork,
        observation: Observation,
        clearance: ClearanceOracle,
        world: int,
        to_state: Callable[[np.ndarray], ob.State],
    ) -> None:
        self.weights = weights
        self.w_uncertainty = w_uncertainty
        self.objective = objective
        self.belief = belief
        self.observation = observation
        self.clearance = clearance
        self.world = world
        self._to_state = to_state
        w = weights
        self.kind: CostKind
        if objective is not None:
            self.kind = "objective"
        elif self.w_uncertainty == 0 and w.w_energy == 0 and w.w_time == 0:
            self.kind = "length"
        else:
            self.kind = "composite"
        self._table: np.ndarray | None = None

    # ------------------------------------------------------------------ properties
    @property
    def is_length(self) -> bool:
        """True for the path-length cost (a valid straight motion is optimal)."""
        return self.kind == "length"

    @property
    def straight_is_optimal(self) -> bool:
        """True when a valid straight motion is the cheapest path between its ends: under the path
        length, and under a composite cost without the uncertainty term, whose distance, energy
        (weighted L1) and time (weighted L-inf) terms are each a norm of the motion, so their sum
        obeys the triangle inequality. The uncertainty term depends on where the motion runs."""
        if self.kind == "length":
            return True
        w = self.weights
        return (
            self.kind == "composite" and self.w_uncertainty == 0 and w.w_distance >= 0 and w.w_energy >= 0
            and w.w_time >= 0 and bool(np.all(w.energy >= 0)) and bool(np.all(w.velocity > 0))
        )

    @property
    def heuristic_scale(self) -> float:
        """Scale of the Euclidean A* heuristic that stays admissible (0: no heuristic)."""
        if self.kind == "objective":
            return 0.0
        w = self.weights
        if self.kind == "length":
            return w.w_distance
        # every term is >= its coefficient x Euclidean length
        return w.w_distance + w.w_energy * float(w.energy.min())

    def key(self, roadmap: Roadmap) -> tuple[Any, ...]:
        """What the per-edge cost array depends on (the planner keeps the last one)."""
        if self.kind == "objective":
            return ("objective", id(self.objective), id(roadmap))
        if self.kind == "length":
            return ("length", self.weights.w_distance, id(roadmap))
        outcomes = self.belief.num_outcomes if self.w_uncertainty else 0
        return ("composite", self.observation, outcomes, self.world, self.w_uncertainty, id(roadmap))

    # ------------------------------------------------------------------ costs
    def risk_table(self) -> np.ndarray:
        """The network's risk -ln P(success | E, clearance) under this query's evidence at each of
        its three clearance states (tight, moderate, wide), computed once per cost model."""
        if self._table is None:
            lo, hi = self.belief.options.clearance_thresholds
            reps = np.array([lo / 2, (lo + hi) / 2, 2 * hi])
            p_ok = np.array([self.belief.p_success_at_clearance(self.observation, float(c)) for c in reps])
            self._table = -np.log(np.maximum(p_ok, MIN_P_SUCCESS))
        return self._table

    def risk_at_clearance(self, clearance: np.ndarray) -> np.ndarray:
        """The network's risk -ln P(success | E, clearance) of motions at these clearances
        (binned as the network's; module docstring)."""
        lo, hi = self.belief.options.clearance_thresholds
        return np.asarray(self.risk_table()[np.digitize(clearance, [lo, hi])])

    def motion(self, a: np.ndarray, b: np.ndarray, length: float) -> float:
        """Cost of the straight motion a -> b of joint-space length ``length``."""
        if self.objective is not None:
            return float(self.objective.motionCost(self._to_state(a), self._to_state(b)).value())
        w = self.weights
        cost = w.w_distance * length
        if self.kind == "length":
            return cost
        delta = np.abs(np.asarray(b) - np.asarray(a))
        if w.w_energy:
            cost += w.w_energy * float(delta @ w.energy)
        if w.w_time:
            cost += w.w_time * float(np.max(delta / w.velocity))
        if self.w_uncertainty:
            clear = self.clearance.motion(a, b, self.world)
            cost += self.w_uncertainty * length * float(self.risk_at_clearance(np.array([clear]))[0])
        return cost

    def path(self, path: np.ndarray) -> float:
        """Cost of a path (sum of its straight motions)."""
        lengths = np.linalg.norm(np.diff(path, axis=0), axis=1)
        if self.kind == "length":
            return float(self.weights.w_distance * lengths.sum())
        return float(sum(self.motion(a, b, float(n)) for a, b, n in zip(path[:-1], path[1:], lengths, strict=True)))

    def connections(
        self, q: np.ndarray, conns: Sequence[tuple[int, float]], roadmap: Roadmap, reverse: bool
    ) -> list[tuple[int, float]]:
        """Roadmap connections ``(vertex, length)`` of ``q`` with their cost under this model
        (``reverse``: the motions run vertex -> q)."""
        if self.kind == "length":
            w = self.weights.w_distance
            return list(conns) if w == 1.0 else [(v, w * c) for v, c in conns]
        out = []
        for v, c in conns:
            a, b = (roadmap.vertices[v], q) if reverse else (q, roadmap.vertices[v])
            out.append((v, self.motion(a, b, c)))
        return out

    def edge_costs(self, roadmap: Roadmap) -> np.ndarray | None:
        """Per-edge cost aligned with the roadmap's CSR, or ``None`` for the stored lengths."""
        w = self.weights
        if self.kind == "length":
            return None if w.w_distance == 1.0 else w.w_distance * np.asarray(roadmap.weights)
        src = np.repeat(np.arange(roadmap.n_vertices), np.diff(roadmap.indptr))
        if self.objective is not None:
            return np.array([
                self.objective.motionCost(self._to_state(roadmap.vertices[a]), self._to_state(roadmap.vertices[b])).value()
                for a, b in zip(src.tolist(), roadmap.indices.tolist(), strict=True)
            ])
        delta = np.abs(roadmap.vertices[roadmap.indices] - roadmap.vertices[src])
        lengths = np.asarray(roadmap.weights)
        cost = w.w_distance * lengths
        if w.w_energy:
            cost = cost + w.w_energy * (delta @ w.energy)
        if w.w_time:
            cost = cost + w.w_time * np.max(delta / w.velocity, axis=1)
        if self.w_uncertainty:
            edge_clear = self.clearance.of_edges(roadmap, self.world)
            cost = cost + self.w_uncertainty * lengths * self.risk_at_clearance(edge_clear)
        return np.asarray(cost, dtype=float)


__all__ = ["CLEARANCE_CAP_SLACK", "ClearanceOracle", "CostModel", "CostWeights", "clearance_cap"]
