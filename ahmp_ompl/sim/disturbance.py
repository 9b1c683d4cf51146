"""The disturbance simulator: executes a sampled trajectory under a tracking error that grows with the current.

It closes AHMP's learning loop without a vehicle (shared/DESIGN.md, "The Bayesian network"): the
benchmark's disturbance protocol and the tests execute Ruckig trajectories here and feed the
outcomes to the Bayesian network of :mod:`ahmp_ompl.belief`. The tracking error is an
Ornstein-Uhlenbeck process per DOF whose stationary standard deviation grows with the current
speed (most on the heave DOF), with poor visibility and with the station-keeping error reading;
an execution succeeds when no checked perturbed sample collides and the settled final error is
within the goal tolerance.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..belief import Observation
from ..errors import InputError, OptionsError

__all__ = ["DisturbanceOptions", "DisturbanceSimulator", "ExecutionOutcome"]


def _real(name: str, value: object, error: type[Exception] = InputError) -> float:
    """Convert a real number (not a bool, not NaN) to float, or raise ``error`` naming it."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | float | np.integer | np.floating):
        raise error(f"{name} must be a real number, got {value!r}")
    out = float(value)
    if math.isnan(out):
        raise error(f"{name} must not be NaN")
    return out


def _positive_vector(name: str, value: object, allow_zero: bool) -> float | tuple[float, ...]:
    items = value if isinstance(value, tuple | list) else None
    values = [value] if items is None else list(items)
    if not values:
        raise OptionsError(f"{name} must not be empty")
    out = [_real(name, x, OptionsError) for x in values]
    bad = [x for x in out if not math.isfinite(x) or x < 0.0 or (x == 0.0 and not allow_zero)]
    if bad:
        bound = ">= 0" if allow_zero else "> 0"
        raise OptionsError(f"{name} must be finite and {bound}, got {value!r}")
    return out[0] if items is None else tuple(out)


@dataclass(frozen=True)
class DisturbanceOptions:
    """Tracking-error model of :class:`DisturbanceSimulator`.

    The tracking error of DOF j is an Ornstein-Uhlenbeck process with time constant
    ``time_constant`` and stationary standard deviation

        sigma_j = (base_j + gain_j * current^2) * h_j * (1 + visibility_gain * (1 - visibility))
                  + [j == heave_index] * skerr_gain * station_keeping_error

    with ``h_j = heave_factor`` on the heave DOF and 1 elsewhere (drag grows with the square of
    the current; the vehicle's heave is the least stiff DOF). Units are those of each DOF (rad for
    revolute joints, m for the prismatic heave).

    Attributes:
        base_sigma: std in still water, per DOF or one value for all (>= 0).
        current_gain: std per (m/s)^2 of current, per DOF or one value for all (>= 0).
        heave_index: index of the heave DOF, or None for no DOF singled out.
        heave_factor: multiplier of base and gain on the heave DOF (> 0).
        skerr_gain: heave std per metre of station-keeping error (>= 0).
        visibility_gain: relative std increase at zero visibility (>= 0).
        time_constant: OU time constant tau, s (> 0); the error decorrelates over ~tau.
        settle_factor: in [0, 1]; the final error is the OU error at the last sample times this
            factor: at the goal the controller holds position and removes most of the error.
        collision_stride: check every ``collision_stride``-th perturbed sample (the last one always).
            At a 100 Hz control rate the default 5 checks every 50 ms, far below tau, so the error
            hardly moves between checks while the cost falls five-fold; use 1 for every sample.
    """

    base_sigma: float | tuple[float, ...] = 0.004
    current_gain: float | tuple[float, ...] = 0.03
    heave_index: int | None = 0
    heave_factor: float = 4.0
    skerr_gain: float = 1.0
    visibility_gain: float = 0.5
    time_constant: float = 1.0
    settle_factor: float = 0.2
    collision_stride: int = 5

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "base_sigma", _positive_vector("base_sigma", self.base_sigma, True)
        )
        object.__setattr__(
            self, "current_gain", _positive_vector("current_gain", self.current_gain, True)
        )
        if self.heave_index is not None and (
            isinstance(self.heave_index, bool)
            or not isinstance(self.heave_index, int)
            or self.heave_index < 0
        ):
            raise OptionsError(
                f"heave_index must be an integer >= 0 or None, got {self.heave_index!r}"
            )
        for name, allow_zero in (
            ("heave_factor", False),
            ("skerr_gain", True),
            ("visibility_gain", True),
            ("time_constant", False),
        ):
            value = _real(name, getattr(self, name), OptionsError)
            if not math.isfinite(value) or value < 0.0 or (value == 0.0 and not allow_zero):
                raise OptionsError(
                    f"{name} must be finite and {'>= 0' if allow_zero else '> 0'}, got {value!r}"
                )
            object.__setattr__(self, name, value)
        settle = _real("settle_factor", self.settle_factor, OptionsError)
        if not 0.0 <= settle <= 1.0:
            raise OptionsError(f"settle_factor must be in [0, 1], got {settle!r}")
        object.__setattr__(self, "settle_factor", settle)
        stride = self.collision_stride
        if isinstance(stride, bool) or not isinstance(stride, int) or stride < 1:
            raise OptionsError(f"collision_stride must be an integer >= 1, got {stride!r}")

    def stationary_sigma(self, observation: Observation, dof: int) -> np.ndarray:
        """Return the stationary tracking-error std per DOF, shape (dof,), for an observation."""
        base = _per_dof("base_sigma", self.base_sigma, dof)
        gain = _per_dof("current_gain", self.current_gain, dof)
        scale = np.ones(dof)
        if self.heave_index is not None:
            if self.heave_index >= dof:
                raise InputError(
                    f"heave_index {self.heave_index} is outside the {dof} DOF of the trajectory"
                )
            scale[self.heave_index] = self.heave_factor
        sigma = (base + gain * observation.current_speed**2) * scale
        sigma *= 1.0 + self.visibility_gain * (1.0 - observation.visibility)
        if self.heave_index is not None:
            sigma[self.heave_index] += self.skerr_gain * observation.station_keeping_error
        return sigma


def _per_dof(name: str, value: float | tuple[float, ...], dof: int) -> np.ndarray:
    if isinstance(value, tuple):
        if len(value) != dof:
            raise InputError(f"{name} has {len(value)} values but the trajectory has {dof} DOF")
        return np.array(value, dtype=float)
    return np.full(dof, float(value))


@dataclass(frozen=True)
class ExecutionOutcome:
    """Result of one simulated execution.

    Attributes:
        success: no checked perturbed sample in collision and ``final_error <= goal_tolerance``.
        collided: a checked perturbed sample was invalid (execution stops there).
        first_collision_time: time of that sample, s, or None.
        final_error: Euclidean norm of the settled error at the goal (OU error at the last sample
            times ``settle_factor``); after a collision, the distance of the stopped configuration
            from the goal configuration.
        max_tracking_error: largest Euclidean norm of the tracking error over the executed samples.
    """

    success: bool
    collided: bool
    first_collision_time: float | None
    final_error: float
    max_tracking_error: float


class DisturbanceSimulator:
    """Execute sampled trajectories under an Ornstein-Uhlenbeck tracking error.

    The error starts at zero (the robot starts where it is) and evolves with the exact OU
    transition for each (possibly non-uniform) time step: ``e' = a e + sigma sqrt(1 - a^2) xi``,
    ``a = exp(-dt / tau)``, ``xi ~ N(0, I)``. Randomness comes only from the injected ``rng``; each
    call draws (T - 1) x dof normals whatever happens, so runs are reproducible from the seed.
    """

    def __init__(
        self,
        options: DisturbanceOptions | None = None,
        rng: np.random.Generator | int | None = None,
    ) -> None:
        self._options = options if options is not None else DisturbanceOptions()
        self._rng = np.random.default_rng(rng)

    @property
    def options(self) -> DisturbanceOptions:
        """The tracking-error model."""
        return self._options

    def execute(
        self,
        times: np.ndarray,
        positions: np.ndarray,
        observation: Observation,
        state_valid: Callable[[np.ndarray], bool],
        goal_tolerance: float,
    ) -> ExecutionOutcome:
        """Execute ``positions`` (T, dof) sampled at ``times`` (T,) s under ``observation``.

        ``state_valid`` is called on perturbed configurations (dof,) every ``collision_stride``
        samples and on the last one. ``goal_tolerance`` (> 0) bounds the norm of the final error.
        """
        t, q = _check_trajectory(times, positions)
        tol = _real("goal_tolerance", goal_tolerance)
        if not (math.isfinite(tol) and tol > 0.0):
            raise InputError(f"goal_tolerance must be finite and > 0, got {tol!r}")
        opts = self._options
        num, dof = q.shape
        sigma = opts.stationary_sigma(observation, dof)

        decay = np.exp(-np.diff(t) / opts.time_constant)
        kicks = self._rng.standard_normal((num - 1, dof))
        kicks *= np.sqrt(1.0 - decay**2)[:, None] * sigma[None, :]
        error = np.zeros((num, dof))
        for i in range(num - 1):
            np.multiply(error[i], decay[i], out=error[i + 1])
            error[i + 1] += kicks[i]
        executed = q + error

        checked = list(range(0, num, opts.collision_stride))
        if checked[-1] != num - 1:
            checked.append(num - 1)
        stop = None
        for i in checked:
            if not state_valid(executed[i]):
                stop = i
                break

        norms = np.linalg.norm(error, axis=1)
        if stop is not None:
            final_error = float(np.linalg.norm(executed[stop] - q[-1]))
            return ExecutionOutcome(
                success=False,
                collided=True,
                first_collision_time=float(t[stop]),
                final_error=final_error,
                max_tracking_error=float(norms[: stop + 1].max()),
            )
        final_error = float(opts.settle_factor * norms[-1])
        return ExecutionOutcome(
            success=final_error <= tol,
            collided=False,
            first_collision_time=None,
            final_error=final_error,
            max_tracking_error=float(norms.max()),
        )


def _check_trajectory(times: np.ndarray, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    try:
        t = np.asarray(times, dtype=float)
        q = np.asarray(positions, dtype=float)
    except (TypeError, ValueError):
        raise InputError("times and positions must be numeric arrays") from None
    if t.ndim != 1 or t.size < 1:
        raise InputError(f"times must have shape (T,) with T >= 1, got {t.shape}")
    if q.ndim != 2 or q.shape[0] != t.size or q.shape[1] < 1:
        raise InputError(f"positions must have shape ({t.size}, dof), got {q.shape}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(q))):
        raise InputError("times and positions must be finite")
    if np.any(np.diff(t) <= 0.0):
        raise InputError("times must be strictly increasing")
    return t, q
