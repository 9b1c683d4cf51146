"""Belief over execution success: a small discrete Bayesian network (the disturbance simulator that
trains it lives in :mod:`ahmp_ompl.sim`).

AHMP (Buchholz et al., "Context-Aware Behavior Learning with Heuristic Motion Memory for Underwater
Manipulation", arXiv 2507.14099, IROS 2025) gives every cached motion primitive M_i an uncertainty
U_i = 1 - P(Success | E, features of M_i). This module computes it with a discrete Bayesian network

::

    CurrentSpeed ──┐
    Visibility ────┼──► Disturbance ──► TrackingError ──┐
    StationKeeping ┘                                    ├──► Success
                                          Clearance ──┬─┤
                                                      ▼ │
                                          Length ───────┘

Every node has three states except Success (fail / success). Continuous readings are discretised by
the thresholds of :class:`BeliefOptions` (a value equal to a threshold falls in the upper bin).

Conditional probability distributions (CPDs) are Dirichlet pseudo-count arrays. They start from the
stated priors below (each row scaled to ``prior_strength`` pseudo-counts) and are updated by counting
execution outcomes. Disturbance and TrackingError are latent, so an outcome is counted softly (one
step of EM): the posterior over the latent states given the evidence, the path features and the
outcome is added as fractional counts to every CPD row it touches. A measured tracking error makes
TrackingError observed.

Stated priors (see :func:`prior_probabilities`; they encode the physics):

* Roots (CurrentSpeed, Visibility, StationKeepingError, Clearance): uniform.
* Length | Clearance: uniform rows. The edge says that on a task with a trade-off the length of
  a path depends on how much clearance it keeps (the detours round a gap are the long paths); it
  is learned from the executed paths, so :meth:`BayesianNetwork.p_success_at_clearance` (the
  question the search asks about one roadmap edge) sums the length out over the lengths of the
  paths that were executed at that clearance, i.e. reads the Success rows the outcomes filled.
* Disturbance | c, v, k: a discretised Gaussian over d in {0, 1, 2} with mean
  ``2 z`` and spread ``DISTURBANCE_SPREAD``, where
  ``z = (w_c c + w_k k + w_v (2 - v)) / (w_c + w_k + w_v)`` in [0, 1] and c, v, k are the state
  indices (v = 0 is poor visibility). More current, more station-keeping error and worse visibility
  (visual station keeping degrades) shift the mass to more disturbance; current weighs most.
* TrackingError | Disturbance: the table ``TRACKING_GIVEN_DISTURBANCE`` (rows stochastically
  increasing: more disturbance, more tracking error).
* Success | t, l, n: logistic, ``logit = b0 - b_t t - b_c (2 - l) - b_x t (2 - l) - b_n n``
  (t tracking error, l clearance, n length state). More tracking error, less clearance and longer
  paths give less success; tracking error hurts most when the clearance is tight (the ``b_x`` term).

Each prior row is stochastically monotone in its parents, so at the prior P(success) is
non-increasing in current speed and station-keeping error and non-decreasing in visibility and
clearance.

Inference is exact, by enumeration: the joint over the 8 nodes (3^7 x 2 = 4,374 entries) is
rebuilt (a broadcast tensor product) after each update, so a posterior query is a slice and a sum, and
:meth:`BayesianNetwork.p_success` is a lookup in a precomputed table (about 0.25 µs; an update
about 85 µs).
"""

from __future__ import annotations

import bisect
import itertools
import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from types import MappingProxyType
from typing import Any, ClassVar, Final

import numpy as np

from ahmp_ompl.errors import InputError, OptionsError, UnknownNameError

logger = logging.getLogger(__name__)

__all__ = [
    "CLEARANCE",
    "CURRENT_SPEED",
    "DISTURBANCE",
    "LENGTH",
    "NODES",
    "PARENTS",
    "STATES",
    "STATION_KEEPING_ERROR",
    "SUCCESS",
    "SUCCESS_PRIORS",
    "TRACKING_ERROR",
    "VISIBILITY",
    "BayesianNetwork",
    "BeliefOptions",
    "Observation",
    "PathFeatures",
    "prior_probabilities",
]

# --------------------------------------------------------------------------------------------
# Network structure
# --------------------------------------------------------------------------------------------

CURRENT_SPEED: Final = "CurrentSpeed"
VISIBILITY: Final = "Visibility"
STATION_KEEPING_ERROR: Final = "StationKeepingError"
DISTURBANCE: Final = "Disturbance"
TRACKING_ERROR: Final = "TrackingError"
CLEARANCE: Final = "Clearance"
LENGTH: Final = "Length"
SUCCESS: Final = "Success"

#: Node order; it is also the axis order of the joint tensor. Every family (parents, node) is in
#: increasing axis order, so a family marginal of the joint has the layout of the node's CPD.
NODES: Final[tuple[str, ...]] = (
    CURRENT_SPEED,
    VISIBILITY,
    STATION_KEEPING_ERROR,
    DISTURBANCE,
    TRACKING_ERROR,
    CLEARANCE,
    LENGTH,
    SUCCESS,
)

#: State names per node, in index order (index 0 is the calm / bad-clearance / short end).
STATES: Final[Mapping[str, tuple[str, ...]]] = MappingProxyType(
    {
        CURRENT_SPEED: ("low", "medium", "high"),
        VISIBILITY: ("poor", "moderate", "good"),
        STATION_KEEPING_ERROR: ("low", "medium", "high"),
        DISTURBANCE: ("low", "medium", "high"),
        TRACKING_ERROR: ("small", "medium", "large"),
        CLEARANCE: ("tight", "moderate", "wide"),
        LENGTH: ("short", "medium", "long"),
        SUCCESS: ("fail", "success"),
    }
)

#: Parents of each node (CPD layout: parents' states..., node's states).
PARENTS: Final[Mapping[str, tuple[str, ...]]] = MappingProxyType(
    {
        CURRENT_SPEED: (),
        VISIBILITY: (),
        STATION_KEEPING_ERROR: (),
        DISTURBANCE: (CURRENT_SPEED, VISIBILITY, STATION_KEEPING_ERROR),
        TRACKING_ERROR: (DISTURBANCE,),
        CLEARANCE: (),
        LENGTH: (CLEARANCE,),
        SUCCESS: (TRACKING_ERROR, CLEARANCE, LENGTH),
    }
)

_AXIS: Final[Mapping[str, int]] = MappingProxyType({name: i for i, name in enumerate(NODES)})
_CARD: Final[tuple[int, ...]] = tuple(len(STATES[name]) for name in NODES)
_FAMILY_AXES: Final[Mapping[str, tuple[int, ...]]] = MappingProxyType(
    {name: tuple(_AXIS[p] for p in PARENTS[name]) + (_AXIS[name],) for name in NODES}
)
_SUCCESS_STATE: Final = 1

# --------------------------------------------------------------------------------------------
# Stated priors (see the module docstring)
# --------------------------------------------------------------------------------------------

#: Weight of the current-speed state in the disturbance score: the dominant physical driver.
DISTURBANCE_WEIGHT_CURRENT: Final = 0.5
#: Weight of the station-keeping-error state: the vehicle already moves under the arm.
DISTURBANCE_WEIGHT_SKERR: Final = 0.3
#: Weight of the visibility state (reversed: poor visibility degrades visual station keeping).
DISTURBANCE_WEIGHT_VISIBILITY: Final = 0.2
#: Spread (in disturbance-state units) of the discretised Gaussian P(Disturbance | parents):
#: calm water gives about [0.88, 0.12, 0.00], the worst evidence the mirror image.
DISTURBANCE_SPREAD: Final = 0.5

#: P(TrackingError | Disturbance); rows are disturbance low/medium/high, columns tracking error
#: small/medium/large. Each row is stochastically larger than the one above.
TRACKING_GIVEN_DISTURBANCE: Final[tuple[tuple[float, float, float], ...]] = (
    (0.85, 0.13, 0.02),
    (0.15, 0.70, 0.15),
    (0.02, 0.13, 0.85),
)

#: Success logit with small tracking error, wide clearance and a short path (P ≈ 0.99): a
#: station-keeping vehicle in calm water rarely fails a collision-free motion.
SUCCESS_LOGIT_BASE: Final = 4.5
#: Logit lost per tracking-error state (large errors also miss the goal).
SUCCESS_LOGIT_TRACKING: Final = 0.8
#: Logit lost per clearance state below "wide" on its own: small, because a tight path only
#: fails when the robot is pushed into the obstacle (the interaction term).
SUCCESS_LOGIT_CLEARANCE: Final = 0.1
#: Logit lost per (tracking-error state x clearance state below wide): error hurts in tight
#: spaces; with a large error a tight path fails about 4 times in 5, a wide one 1 in 20.
SUCCESS_LOGIT_INTERACTION: Final = 1.0
#: Logit lost per length state: a longer motion is exposed to the disturbance for longer.
SUCCESS_LOGIT_LENGTH: Final = 0.3


def prior_probabilities() -> dict[str, np.ndarray]:
    """Return the stated prior CPDs, normalised (the last axis of each array sums to 1).

    Layout of each array: the parents' states (in :data:`PARENTS` order), then the node's states.
    The Dirichlet pseudo-counts of a fresh network are these times ``BeliefOptions.prior_strength``.
    """
    priors: dict[str, np.ndarray] = {}
    for name in NODES:
        if not PARENTS[name]:
            priors[name] = np.full(len(STATES[name]), 1.0 / len(STATES[name]))

    c, v, k = np.meshgrid(np.arange(3.0), np.arange(3.0), np.arange(3.0), indexing="ij")
    total_weight = (
        DISTURBANCE_WEIGHT_CURRENT + DISTURBANCE_WEIGHT_SKERR + DISTURBANCE_WEIGHT_VISIBILITY
    )
    z = (
        DISTURBANCE_WEIGHT_CURRENT * c
        + DISTURBANCE_WEIGHT_SKERR * k
        + DISTURBANCE_WEIGHT_VISIBILITY * (2.0 - v)
    ) / (2.0 * total_weight)
    mean = 2.0 * z
    d = np.arange(3.0)
    weights = np.exp(-((d - mean[..., None]) ** 2) / (2.0 * DISTURBANCE_SPREAD**2))
    priors[DISTURBANCE] = weights / weights.sum(axis=-1, keepdims=True)

    priors[TRACKING_ERROR] = np.array(TRACKING_GIVEN_DISTURBANCE, dtype=float)
    priors[LENGTH] = np.full((len(STATES[CLEARANCE]), len(STATES[LENGTH])), 1.0 / len(STATES[LENGTH]))

    t, lc, n = np.meshgrid(np.arange(3.0), np.arange(3.0), np.arange(3.0), indexing="ij")
    logit = (
        SUCCESS_LOGIT_BASE
        - SUCCESS_LOGIT_TRACKING * t
        - SUCCESS_LOGIT_CLEARANCE * (2.0 - lc)
        - SUCCESS_LOGIT_INTERACTION * t * (2.0 - lc)
        - SUCCESS_LOGIT_LENGTH * n
    )
    p_ok = 1.0 / (1.0 + np.exp(-logit))
    priors[SUCCESS] = np.stack([1.0 - p_ok, p_ok], axis=-1)
    return priors


# --------------------------------------------------------------------------------------------
# Value objects
# --------------------------------------------------------------------------------------------


def _real(name: str, value: object, error: type[Exception] = InputError) -> float:
    """Convert a real number (not a bool, not NaN) to float, or raise ``error`` naming it."""
    if isinstance(value, bool | np.bool_) or not isinstance(
        value, int | float | np.integer | np.floating
    ):
        raise error(f"{name} must be a real number, got {value!r}")
    out = float(value)
    if math.isnan(out):
        raise error(f"{name} must not be NaN")
    return out


@dataclass(frozen=True)
class Observation:
    """Environment evidence at execution time.

    Attributes:
        current_speed: water current speed, m/s, finite and >= 0.
        visibility: visibility in [0, 1] (0 opaque, 1 clear water).
        station_keeping_error: vehicle station-keeping error, m, finite and >= 0.
    """

    current_speed: float = 0.0
    visibility: float = 1.0
    station_keeping_error: float = 0.0

    #: Keys accepted by :meth:`parse` and the field each sets.
    PARSE_KEYS: ClassVar[Mapping[str, str]] = MappingProxyType(
        {
            "current": "current_speed",
            "current_speed": "current_speed",
            "visibility": "visibility",
            "skerr": "station_keeping_error",
            "station_keeping_error": "station_keeping_error",
        }
    )

    def __post_init__(self) -> None:
        current = _real("current_speed", self.current_speed)
        if not (math.isfinite(current) and current >= 0.0):
            raise InputError(f"current_speed must be finite and >= 0 m/s, got {current!r}")
        visibility = _real("visibility", self.visibility)
        if not 0.0 <= visibility <= 1.0:
            raise InputError(f"visibility must be in [0, 1], got {visibility!r}")
        skerr = _real("station_keeping_error", self.station_keeping_error)
        if not (math.isfinite(skerr) and skerr >= 0.0):
            raise InputError(f"station_keeping_error must be finite and >= 0 m, got {skerr!r}")
        object.__setattr__(self, "current_speed", current)
        object.__setattr__(self, "visibility", visibility)
        object.__setattr__(self, "station_keeping_error", skerr)

    @classmethod
    def parse(cls, text: str) -> Observation:
        """Parse ``"current=0.4,visibility=0.8,skerr=0.05"`` (CLI form).

        Keys may be given in any order; a missing key keeps its default (calm, clear water).
        Valid keys: ``current`` (or ``current_speed``), ``visibility``, ``skerr`` (or
        ``station_keeping_error``).

        Raises:
            InputError: empty text, a pair without ``=``, an unknown or repeated key, or a value
                that is not a number or is out of range.
        """
        valid = ", ".join(cls.PARSE_KEYS)
        if not isinstance(text, str) or not text.strip():
            raise InputError(
                f"empty observation {text!r}; expected key=value pairs with keys {valid}"
            )
        values: dict[str, float] = {}
        for raw in text.split(","):
            item = raw.strip()
            if not item:
                continue
            key, sep, value_text = item.partition("=")
            key = key.strip().lower()
            if not sep:
                raise InputError(f"observation item {item!r} is not key=value; valid keys: {valid}")
            if key not in cls.PARSE_KEYS:
                raise InputError(f"unknown observation key {key!r}; valid keys: {valid}")
            field_name = cls.PARSE_KEYS[key]
            if field_name in values:
                raise InputError(f"observation key {key!r} given twice ({field_name})")
            try:
                values[field_name] = float(value_text)
            except ValueError:
                raise InputError(
                    f"observation value for {key!r} is not a number: {value_text.strip()!r}"
                ) from None
        return cls(**values)


@dataclass(frozen=True)
class PathFeatures:
    """Features of a path that the network conditions on.

    Attributes:
        length: joint-space length of the path (sum of segment norms; rad and m mixed), >= 0.
        min_clearance: minimum distance to obstacles along the path, m; may be negative
            (penetration) or +inf (no obstacle in range), not NaN or -inf.
        duration: execution time of the trajectory, s (>= 0), or None if not time-parameterised.
            Stored for the experience store; the network does not use it (yet).
    """

    length: float
    min_clearance: float
    duration: float | None = None

    def __post_init__(self) -> None:
        length = _real("length", self.length)
        if not (math.isfinite(length) and length >= 0.0):
            raise InputError(f"path length must be finite and >= 0, got {length!r}")
        clearance = _real("min_clearance", self.min_clearance)
        if clearance == -math.inf:
            raise InputError("min_clearance must not be -inf")
        object.__setattr__(self, "length", length)
        object.__setattr__(self, "min_clearance", clearance)
        if self.duration is not None:
            duration = _real("duration", self.duration)
            if not (math.isfinite(duration) and duration >= 0.0):
                raise InputError(f"duration must be finite and >= 0 s or None, got {duration!r}")
            object.__setattr__(self, "duration", duration)


#: Accepted values of :attr:`BeliefOptions.success_prior`.
SUCCESS_PRIORS: Final = ("stated", "uniform")

_THRESHOLD_FIELDS: Final = (
    "current_thresholds",
    "visibility_thresholds",
    "skerr_thresholds",
    "clearance_thresholds",
    "length_thresholds",
    "tracking_error_thresholds",
)


@dataclass(frozen=True)
class BeliefOptions:
    """Discretisation thresholds and prior strength of :class:`BayesianNetwork`.

    Each threshold pair ``(a, b)`` splits a reading into three states: ``x < a``, ``a <= x < b``,
    ``x >= b``. Pairs must be finite, positive and strictly increasing.

    Attributes:
        current_thresholds: m/s, CurrentSpeed low / medium / high.
        visibility_thresholds: in (0, 1), Visibility poor / moderate / good.
        skerr_thresholds: m, StationKeepingError low / medium / high.
        clearance_thresholds: m, Clearance tight / moderate / wide. 0.05 / 0.10 m: about half
            and one times the per-axis station-keeping error of a BlueROV2 Heavy in a 0.6 m/s
            current (:mod:`ahmp_ompl.sim.disturbance`), where a displaced vehicle starts to touch.
        length_thresholds: joint-space length, Length short / medium / long.
        tracking_error_thresholds: measured tracking error (same units as clearance), TrackingError
            small / medium / large; used only when an update is given a measurement.
        prior_strength: Dirichlet pseudo-counts per CPD row (> 0): how many outcomes it takes for
            data to outweigh the stated priors.
        success_prior: ``"stated"`` (the logistic prior of the module docstring) or
            ``"uniform"``: P(Success | TrackingError, Clearance, Length) = 1/2 in every row, a
            network that knows how the sensors drive the disturbance but nothing about what the
            disturbance does to a motion until outcomes teach it (the learning-curve baseline).
    """

    current_thresholds: tuple[float, float] = (0.15, 0.35)
    visibility_thresholds: tuple[float, float] = (0.3, 0.7)
    skerr_thresholds: tuple[float, float] = (0.05, 0.15)
    clearance_thresholds: tuple[float, float] = (0.05, 0.10)
    length_thresholds: tuple[float, float] = (1.5, 4.0)
    tracking_error_thresholds: tuple[float, float] = (0.03, 0.08)
    prior_strength: float = 10.0
    success_prior: str = "stated"

    def __post_init__(self) -> None:
        for name in _THRESHOLD_FIELDS:
            raw = getattr(self, name)
            if isinstance(raw, str) or not hasattr(raw, "__len__") or len(raw) != 2:
                raise OptionsError(f"{name} must be a pair (a, b) with 0 < a < b, got {raw!r}")
            pair = tuple(_real(f"{name}[{i}]", x, OptionsError) for i, x in enumerate(raw))
            if not all(math.isfinite(x) and x > 0.0 for x in pair) or not pair[0] < pair[1]:
                raise OptionsError(
                    f"{name} must be finite, positive and strictly increasing, got {pair!r}"
                )
            object.__setattr__(self, name, pair)
        if not self.visibility_thresholds[1] < 1.0:
            raise OptionsError(
                f"visibility_thresholds must lie in (0, 1), got {self.visibility_thresholds!r}"
            )
        if self.success_prior not in SUCCESS_PRIORS:
            raise OptionsError(f"success_prior {self.success_prior!r} is unknown; choose one of {', '.join(SUCCESS_PRIORS)}")
        strength = _real("prior_strength", self.prior_strength, OptionsError)
        if not (math.isfinite(strength) and strength > 0.0):
            raise OptionsError(f"prior_strength must be finite and > 0, got {strength!r}")
        object.__setattr__(self, "prior_strength", strength)

    def to_dict(self) -> dict[str, Any]:
        """Return a JSON-serialisable dict (lists for the pairs)."""
        out: dict[str, Any] = {name: list(getattr(self, name)) for name in _THRESHOLD_FIELDS}
        out["prior_strength"] = self.prior_strength
        out["success_prior"] = self.success_prior
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> BeliefOptions:
        """Inverse of :meth:`to_dict`; unknown keys raise :class:`OptionsError` listing valid ones."""
        valid = [f.name for f in fields(cls)]
        unknown = sorted(set(data) - set(valid))
        if unknown:
            raise OptionsError(
                f"unknown BeliefOptions keys {unknown}; valid keys: {', '.join(valid)}"
            )
        kwargs: dict[str, Any] = {
            k: (tuple(v) if isinstance(v, list) else v) for k, v in data.items()
        }
        return cls(**kwargs)


# --------------------------------------------------------------------------------------------
# The network
# --------------------------------------------------------------------------------------------

_FORMAT: Final = "ahmp_ompl.belief.BayesianNetwork"
#: 2: Length has the parent Clearance (version 1, Length a root, is upgraded on loading).
_FORMAT_VERSION: Final = 2


class BayesianNetwork:
    """Discrete Bayesian network over evidence and path features → P(success).

    Structure, states and priors are described in the module docstring. Evidence for
    :meth:`posterior` maps node names to state indices or state names (see :data:`STATES`).

    Not thread-safe: :meth:`update` replaces the cached tables.
    """

    def __init__(self, options: BeliefOptions | None = None) -> None:
        """Create a network at the stated priors (``options`` default: ``BeliefOptions()``)."""
        self._options = options if options is not None else BeliefOptions()
        strength = self._options.prior_strength
        priors = prior_probabilities()
        if self._options.success_prior == "uniform":
            priors[SUCCESS] = np.full_like(priors[SUCCESS], 0.5)
        self._counts: dict[str, np.ndarray] = {name: strength * prior for name, prior in priors.items()}
        self._num_outcomes = 0
        self._refresh()

    # -- properties ---------------------------------------------------------------------------

    @property
    def options(self) -> BeliefOptions:
        """The options the network was built with."""
        return self._options

    @property
    def num_outcomes(self) -> int:
        """Number of execution outcomes learned by :meth:`update`."""
        return self._num_outcomes

    def counts(self, node: str) -> np.ndarray:
        """Return a copy of the Dirichlet pseudo-counts of ``node`` (parents..., states)."""
        return self._counts[self._check_node(node)].copy()

    def cpd(self, node: str) -> np.ndarray:
        """Return the normalised CPD of ``node`` (the posterior-mean of its Dirichlet rows)."""
        return self._cpds[self._check_node(node)].copy()

    # -- discretisation -----------------------------------------------------------------------

    def evidence(
        self,
        observation: Observation,
        features: PathFeatures | None = None,
        tracking_error: float | None = None,
    ) -> dict[str, int]:
        """Discretise readings into evidence ``{node: state index}`` for :meth:`posterior`."""
        o = self._options
        ev = {
            CURRENT_SPEED: bisect.bisect_right(o.current_thresholds, observation.current_speed),
            VISIBILITY: bisect.bisect_right(o.visibility_thresholds, observation.visibility),
            STATION_KEEPING_ERROR: bisect.bisect_right(
                o.skerr_thresholds, observation.station_keeping_error
            ),
        }
        if features is not None:
            ev[CLEARANCE] = bisect.bisect_right(o.clearance_thresholds, features.min_clearance)
            ev[LENGTH] = bisect.bisect_right(o.length_thresholds, features.length)
        if tracking_error is not None:
            value = _real("tracking_error", tracking_error)
            if not (math.isfinite(value) and value >= 0.0):
                raise InputError(f"tracking_error must be finite and >= 0, got {value!r}")
            ev[TRACKING_ERROR] = bisect.bisect_right(o.tracking_error_thresholds, value)
        return ev

    # -- inference ----------------------------------------------------------------------------

    def p_success(self, observation: Observation, features: PathFeatures) -> float:
        """P(Success | observation, features), a lookup in a table rebuilt after each update."""
        o = self._options
        c = bisect.bisect_right(o.current_thresholds, observation.current_speed)
        v = bisect.bisect_right(o.visibility_thresholds, observation.visibility)
        k = bisect.bisect_right(o.skerr_thresholds, observation.station_keeping_error)
        cl = bisect.bisect_right(o.clearance_thresholds, features.min_clearance)
        n = bisect.bisect_right(o.length_thresholds, features.length)
        return self._p_success_table[c][v][k][cl][n]  # type: ignore[no-any-return]

    def uncertainty(self, observation: Observation, features: PathFeatures) -> float:
        """AHMP's U_i = 1 - P(Success | observation, features)."""
        return 1.0 - self.p_success(observation, features)

    def p_success_at_clearance(self, observation: Observation, min_clearance: float) -> float:
        """P(Success | observation, Clearance) with the path's Length summed out over
        P(Length | Clearance): what the network says about a motion that passes at
        ``min_clearance``, as part of the paths that were executed at that clearance.

        This is the question the search asks about one roadmap edge. Conditioning an edge on a
        length state of its own would read CPD rows (short motions) that recorded outcomes of
        whole paths never fill; summing the Length out over its learned distribution given the
        clearance reads the rows the outcomes taught."""
        o = self._options
        c = bisect.bisect_right(o.current_thresholds, observation.current_speed)
        v = bisect.bisect_right(o.visibility_thresholds, observation.visibility)
        k = bisect.bisect_right(o.skerr_thresholds, observation.station_keeping_error)
        cl = bisect.bisect_right(o.clearance_thresholds, _real("min_clearance", min_clearance))
        return self._p_success_clearance_table[c][v][k][cl]  # type: ignore[no-any-return]

    def posterior(self, node: str, evidence: Mapping[str, int | str] | None = None) -> np.ndarray:
        """Return P(node | evidence) as an array over ``STATES[node]`` (sums to 1).

        ``evidence`` may name any subset of the nodes (the query node too, which gives a one-hot
        answer). Raises :class:`UnknownNameError` for an unknown node or state.
        """
        name = self._check_node(node)
        index = self._evidence_index(evidence or {})
        sub = self._joint[index]
        axis = _AXIS[name]
        marginal = sub.sum(axis=tuple(a for a in range(len(NODES)) if a != axis))
        total = float(marginal.sum())
        if not total > 0.0:
            raise InputError(f"evidence {dict(evidence or {})!r} has zero probability")
        if marginal.shape[0] == 1:  # the query node is itself observed
            out = np.zeros(_CARD[axis])
            out[index[axis].start] = 1.0
            return out
        return marginal / total

    # -- learning -----------------------------------------------------------------------------

    def update(
        self,
        observation: Observation,
        features: PathFeatures,
        success: bool,
        tracking_error: float | None = None,
    ) -> None:
        """Learn from one execution outcome (soft counts, one EM step).

        The posterior over all nodes given the observation, the path features, the outcome (and the
        measured ``tracking_error``, if given, which makes TrackingError observed) is computed
        exactly; each node's family marginal of it is added to that node's pseudo-counts. Observed
        nodes receive whole counts, latent ones fractional counts summing to one.
        """
        if not isinstance(success, bool | np.bool_):
            raise InputError(f"success must be a bool, got {success!r}")
        ev = self.evidence(observation, features, tracking_error)
        ev[SUCCESS] = _SUCCESS_STATE if success else 0
        index = self._evidence_index(ev)
        post = self._joint[index]
        post = post / post.sum()
        all_axes = range(len(NODES))
        for name in NODES:
            family = _FAMILY_AXES[name]
            expected = post.sum(axis=tuple(a for a in all_axes if a not in family))
            self._counts[name][tuple(index[a] for a in family)] += expected
        self._num_outcomes += 1
        self._refresh()
        logger.debug(
            "belief update %d: evidence %s success=%s", self._num_outcomes, ev, bool(success)
        )

    # -- persistence --------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """Return a JSON-serialisable dict (format tag, version, options, structure, counts)."""
        return {
            "format": _FORMAT,
            "version": _FORMAT_VERSION,
            "options": self._options.to_dict(),
            "nodes": {
                name: {"states": list(STATES[name]), "parents": list(PARENTS[name])}
                for name in NODES
            },
            "counts": {name: self._counts[name].tolist() for name in NODES},
            "num_outcomes": self._num_outcomes,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> BayesianNetwork:
        """Inverse of :meth:`to_dict`; raises :class:`InputError` on a malformed or foreign dict."""
        if not isinstance(data, Mapping):
            raise InputError(f"belief network data must be a mapping, got {type(data).__name__}")
        if data.get("format") == _FORMAT and data.get("version") == 1:
            data = _upgrade_v1(data)
        if data.get("format") != _FORMAT or data.get("version") != _FORMAT_VERSION:
            raise InputError(
                f"not a belief network of format {_FORMAT!r} version {_FORMAT_VERSION}: "
                f"format={data.get('format')!r} version={data.get('version')!r}"
            )
        missing = [key for key in ("options", "nodes", "counts", "num_outcomes") if key not in data]
        if missing:
            raise InputError(f"belief network data is missing {missing}")
        expected_nodes = {
            name: {"states": list(STATES[name]), "parents": list(PARENTS[name])} for name in NODES
        }
        if data["nodes"] != expected_nodes:
            raise InputError("belief network data has another structure (nodes, states, parents)")
        net = cls(BeliefOptions.from_dict(data["options"]))
        counts = data["counts"]
        if not isinstance(counts, Mapping) or set(counts) != set(NODES):
            raise InputError(f"belief network counts must have exactly the nodes {list(NODES)}")
        for name in NODES:
            shape = tuple(_CARD[a] for a in _FAMILY_AXES[name])
            try:
                array = np.asarray(counts[name], dtype=float)
            except (TypeError, ValueError):
                raise InputError(f"counts of {name} are not numeric") from None
            if array.shape != shape:
                raise InputError(f"counts of {name} have shape {array.shape}, expected {shape}")
            if not (np.all(np.isfinite(array)) and np.all(array > 0.0)):
                raise InputError(f"counts of {name} must be finite and > 0")
            net._counts[name] = array
        num = data["num_outcomes"]
        if isinstance(num, bool) or not isinstance(num, int) or num < 0:
            raise InputError(f"num_outcomes must be an integer >= 0, got {num!r}")
        net._num_outcomes = num
        net._refresh()
        return net

    def to_bif(self, name: str = "ahmp_belief") -> str:
        """Export the normalised CPDs in the Bayesian Interchange Format (BIF 0.15) text."""
        lines = [f"network {name} {{", "}"]
        for node in NODES:
            states = ", ".join(STATES[node])
            lines += [
                f"variable {node} {{",
                f"  type discrete [ {len(STATES[node])} ] {{ {states} }};",
                "}",
            ]
        for node in NODES:
            cpd = self._cpds[node]
            parents = PARENTS[node]
            if not parents:
                lines += [f"probability ( {node} ) {{", f"  table {_bif_row(cpd)};", "}"]
                continue
            lines.append(f"probability ( {node} | {', '.join(parents)} ) {{")
            for combo in itertools.product(*(range(len(STATES[p])) for p in parents)):
                label = ", ".join(STATES[p][s] for p, s in zip(parents, combo, strict=True))
                lines.append(f"  ({label}) {_bif_row(cpd[combo])};")
            lines.append("}")
        return "\n".join(lines) + "\n"

    # -- internals ----------------------------------------------------------------------------

    def _refresh(self) -> None:
        """Rebuild the normalised CPDs, the joint tensor and the P(success) lookup table."""
        self._cpds = {
            name: counts / counts.sum(axis=-1, keepdims=True)
            for name, counts in self._counts.items()
        }
        cpd = self._cpds
        # Joint P(c,v,k,d,t,l,n,s) by broadcasting (4x faster than one 8-operand einsum).
        roots = (
            cpd[CURRENT_SPEED][:, None, None]
            * cpd[VISIBILITY][:, None]
            * cpd[STATION_KEEPING_ERROR]
        )
        upper = (roots[..., None] * cpd[DISTURBANCE])[..., None] * cpd[TRACKING_ERROR]
        features = cpd[CLEARANCE][:, None] * cpd[LENGTH]  # P(l) P(n | l)
        lower = cpd[SUCCESS] * features[None, :, :, None]
        self._joint = upper[..., None, None, None] * lower
        # P(success | c, v, k, l, n) = sum_d,t P(d | c,v,k) P(t | d) P(s=1 | t, l, n).
        p_tracking = cpd[DISTURBANCE] @ cpd[TRACKING_ERROR]
        table = np.tensordot(p_tracking, cpd[SUCCESS][..., _SUCCESS_STATE], axes=([3], [0]))
        self._p_success_table: list[Any] = table.tolist()
        # P(success | c, v, k, l) = sum_n P(n | l) P(success | c, v, k, l, n).
        self._p_success_clearance_table: list[Any] = (table * cpd[LENGTH]).sum(axis=-1).tolist()

    @staticmethod
    def _check_node(node: str) -> str:
        if node not in _AXIS:
            raise UnknownNameError("network node", node, NODES)
        return node

    def _evidence_index(self, evidence: Mapping[str, int | str]) -> tuple[slice, ...]:
        """Index into the joint that keeps each observed axis as a length-1 slice."""
        index = [slice(None)] * len(NODES)
        for node, state in evidence.items():
            axis = _AXIS[self._check_node(node)]
            states = STATES[node]
            if isinstance(state, str):
                if state not in states:
                    raise UnknownNameError(f"state of {node}", state, states)
                s = states.index(state)
            elif isinstance(state, int | np.integer) and 0 <= int(state) < len(states):
                s = int(state)
            else:
                raise UnknownNameError(f"state of {node}", repr(state), states)
            index[axis] = slice(s, s + 1)
        return tuple(index)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, BayesianNetwork):
            return NotImplemented
        return (
            self._options == other._options
            and self._num_outcomes == other._num_outcomes
            and all(np.array_equal(self._counts[n], other._counts[n]) for n in NODES)
        )

    __hash__ = None  # type: ignore[assignment]  # mutable

    def __repr__(self) -> str:
        return f"BayesianNetwork(num_outcomes={self._num_outcomes}, options={self._options!r})"


def _upgrade_v1(data: Mapping[str, Any]) -> dict[str, Any]:
    """A version-1 network dict (Length a root) as version 2: every row of P(Length | Clearance)
    gets the root's counts (the same distribution whatever the clearance, as version 1 had)."""
    out = dict(data)
    out["version"] = 2
    nodes = data.get("nodes")
    if isinstance(nodes, Mapping) and isinstance(nodes.get(LENGTH), Mapping):
        out["nodes"] = {**nodes, LENGTH: {**nodes[LENGTH], "parents": list(PARENTS[LENGTH])}}
    counts = data.get("counts")
    if isinstance(counts, Mapping) and LENGTH in counts:
        try:
            root = np.asarray(counts[LENGTH], dtype=float)
        except (TypeError, ValueError):
            return out  # rejected with its reason by the checks of from_dict
        if root.shape == (len(STATES[LENGTH]),):
            rows = np.broadcast_to(root, (len(STATES[CLEARANCE]), root.size))
            out["counts"] = {**counts, LENGTH: rows.tolist()}
    return out


def _bif_row(values: np.ndarray) -> str:
    return ", ".join(f"{float(x):.12g}" for x in values)


# -------------------------------------------------------------------------------- map evidence
#: Visibility lost (fraction of the reading) when every map cell near a path is weak: a cloud
#: that saw the path's surroundings with few returns is as good as murky water there.
MAP_VISIBILITY_LOSS = 0.5


@dataclass(frozen=True)
class MapEvidence:
    """What an occupancy map says about a path's surroundings (``ahmp_ompl.octomap``).

    Attributes:
        weak_fraction: fraction in [0, 1] of the occupied cells near the path that few points
            fell in (a sparse or noisy return; 0 when no cell is near).
        cell_margin: m, how far an obstacle the cloud missed there can reach (a cell's size).
    """

    weak_fraction: float = 0.0
    cell_margin: float = 0.0

    def __post_init__(self) -> None:
        w, m = _real("weak_fraction", self.weak_fraction), _real("cell_margin", self.cell_margin)
        if not 0.0 <= w <= 1.0:
            raise InputError(f"weak_fraction must be in [0, 1], got {w!r}")
        if not (math.isfinite(m) and m >= 0.0):
            raise InputError(f"cell_margin must be finite and >= 0 m, got {m!r}")


def apply_map_evidence(
    observation: Observation, features: PathFeatures, evidence: MapEvidence
) -> tuple[Observation, PathFeatures]:
    """The evidence and features the network sees for a path mapped with ``evidence``: weak
    cells near it lower the visibility reading (by up to :data:`MAP_VISIBILITY_LOSS` of it) and
    its clearance (by up to a cell: what the cloud may have missed). The occupied cells
    themselves already lower the measured clearance (they are obstacles)."""
    w = evidence.weak_fraction
    if w <= 0.0:
        return observation, features
    vis = observation.visibility * (1.0 - MAP_VISIBILITY_LOSS * w)
    clear = features.min_clearance
    if math.isfinite(clear):
        clear -= evidence.cell_margin * w
    return replace(observation, visibility=vis), replace(features, min_clearance=clear)


__all__ += ["MAP_VISIBILITY_LOSS", "MapEvidence", "apply_map_evidence"]
