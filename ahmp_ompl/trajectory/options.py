"""Options, named constants and limit validation of the Ruckig time parameterization."""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ahmp_ompl.errors import ConfigurationError, LimitsError, OptionsError

logger = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]
Mode = Literal["exact", "blend"]
#: The trajectory modes, for messages.
MODES: tuple[Mode, ...] = ("exact", "blend")
StateValid = Callable[[np.ndarray], bool]

# --- Named constants -----------------------------------------------------------------------------
#: A joint whose displacement in a segment is below this fraction of the largest displacement is
#: treated as static when computing proportional limits (keeps its own limits; moves < 1e-12 rel).
_STATIC_JOINT_FRACTION = 1e-12
#: Allowed deviation of an exact segment from its straight line, relative to the segment size
#: (rad/rad). Phase-synchronized profiles are proportional up to floating-point rounding.
_LINE_TOLERANCE = 1e-9
#: Interior times (per segment) at which straightness of an exact segment is verified.
_LINE_CHECK_SAMPLES = 9
#: Waypoints may exceed the position limits by this much (rad) to absorb rounding in planners.
_POSITION_TOLERANCE = 1e-9
#: Default acceleration limit when none is given: each joint reaches its velocity limit from rest
#: in this time (s). The Panda then gets 4.35 rad/s² (MoveIt's panda config: 1.9-5), the Alpha 5
#: arm 1.05 rad/s² (its MoveIt config: 2.0).
DEFAULT_ACCEL_TIME_S = 0.5
#: Default jerk limit when none is given: each joint reaches its acceleration limit from zero in
#: this time (s) (the former defaults 1 rad/s² and 5 rad/s³ had the same ratio).
DEFAULT_JERK_TIME_S = 0.2
#: A blend segment counts as slower than exact if longer by more than this relative margin.
_DURATION_RTOL = 1e-12
#: Sampling intervals shorter than this (s) are skipped when differentiating acceleration (the
#: interval up to the exact final time can be arbitrarily short and amplify rounding).
_MIN_JERK_DT = 1e-6
#: Largest gap (rad, per joint) between the end of one trajectory and the start of the next that
#: :func:`concatenate_trajectories` accepts (the goal of one leg is the start of the next).
_JOIN_TOLERANCE = 1e-9
#: Relative margin on the exact per-joint peak speed of a blended segment when spacing its
#: collision checks (absorbs rounding in the closed-form extremum).
_PEAK_SPEED_MARGIN = 1e-6


# --- Options -------------------------------------------------------------------------------------
def _check_number(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise OptionsError(f"{name} must be a real number, got {value!r}")
    return float(value)


def _check_limit_option(name: str, value: object) -> float | tuple[float, ...]:
    if isinstance(value, list | tuple | np.ndarray):
        items = list(value)
        if not items:
            raise LimitsError(f"{name} must be a positive number or a non-empty per-joint tuple")
        out = []
        for i, item in enumerate(items):
            x = _check_number(f"{name}[{i}]", item)
            if not (math.isfinite(x) and x > 0.0):
                raise LimitsError(f"{name}[{i}] is {x}; must be finite and > 0")
            out.append(x)
        return tuple(out)
    x = _check_number(name, value)
    if not (math.isfinite(x) and x > 0.0):
        raise LimitsError(f"{name} is {x}; must be finite and > 0")
    return x


@dataclass(frozen=True)
class TrajectoryOptions:
    """Options of :func:`time_parameterize` (units: rad, s).

    Attributes:
        mode: ``"blend"`` (default) passes through interior waypoints without stopping where a
            checked corner blend within ``blend_deviation`` of the path exists, and stops
            exactly where none does (see :mod:`ahmp_ompl.trajectory.blends`); ``"exact"`` stops
            at every waypoint and stays on the path.
        max_acceleration: rad/s², one value for all joints or one per joint; finite, > 0.
            ``None``: each joint's velocity limit / :data:`DEFAULT_ACCEL_TIME_S`.
        max_jerk: rad/s³, one value for all joints or one per joint; finite, > 0. ``None``: each
            joint's acceleration limit / :data:`DEFAULT_JERK_TIME_S`.
        velocity_scale: factor on the velocity limits, 0 < s ≤ 1.
        blend_velocity_fraction: largest speed of a joint through a corner as a fraction of its
            (scaled) velocity limit, 0 ≤ f ≤ 1 (0 makes blend equal exact).
        blend_deviation: rad, > 0; largest joint-space distance of a corner blend from the path.
        collinear_tolerance: rad, ≥ 0; interior waypoints closer than this to the chord of their
            neighbours are dropped.
        check_resolution: rad, > 0; largest joint-space (Euclidean) step between the samples of a
            blend that are checked with ``state_valid``.
        check_rate_hz: Hz, > 0; blends are also checked at least this often in time.
        control_rate_hz: Hz, > 0; default rate of :meth:`Trajectory.sample_uniform` and the CSV
            export (the JointTrajectory JSON and bag hold the waypoints unless given a rate).
    """

    mode: Mode = "blend"
    max_acceleration: float | tuple[float, ...] | None = None
    max_jerk: float | tuple[float, ...] | None = None
    velocity_scale: float = 1.0
    blend_velocity_fraction: float = 1.0
    blend_deviation: float = 0.1
    collinear_tolerance: float = 1e-6
    check_resolution: float = 0.01
    check_rate_hz: float = 1000.0
    control_rate_hz: float = 100.0

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise OptionsError(f"mode is {self.mode!r}; allowed: {', '.join(map(repr, MODES))}")
        for name in ("max_acceleration", "max_jerk"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, _check_limit_option(name, value))
        s = _check_number("velocity_scale", self.velocity_scale)
        if not 0.0 < s <= 1.0:
            raise OptionsError(f"velocity_scale is {s}; allowed range 0 < velocity_scale <= 1")
        f = _check_number("blend_velocity_fraction", self.blend_velocity_fraction)
        if not 0.0 <= f <= 1.0:
            raise OptionsError(
                f"blend_velocity_fraction is {f}; allowed range 0 <= blend_velocity_fraction <= 1"
            )
        for name in ("blend_deviation", "check_rate_hz"):
            x = _check_number(name, getattr(self, name))
            if not (math.isfinite(x) and x > 0.0):
                raise OptionsError(f"{name} is {x}; must be finite and > 0")
        tol = _check_number("collinear_tolerance", self.collinear_tolerance)
        if not (math.isfinite(tol) and tol >= 0.0):
            raise OptionsError(f"collinear_tolerance is {tol}; must be finite and >= 0")
        res = _check_number("check_resolution", self.check_resolution)
        if not (math.isfinite(res) and res > 0.0):
            raise OptionsError(f"check_resolution is {res}; must be finite and > 0")
        rate = _check_number("control_rate_hz", self.control_rate_hz)
        if not (math.isfinite(rate) and rate > 0.0):
            raise OptionsError(f"control_rate_hz is {rate}; must be finite and > 0")


def default_limits(
    velocity_limits: ArrayLike | Mapping[str, float],
    options: TrajectoryOptions,
    joint_names: Sequence[str],
) -> tuple[FloatArray, FloatArray]:
    """Per-joint (acceleration, jerk) limits of ``options``, filling ``None`` from the velocity
    limits (:data:`DEFAULT_ACCEL_TIME_S`, :data:`DEFAULT_JERK_TIME_S`).

    Raises:
        LimitsError: a limit is missing, not positive or of the wrong length.
    """
    names = list(joint_names)
    vmax = _validate_limits("velocity", velocity_limits, names, allow_scalar=False)
    if options.max_acceleration is None:
        amax = vmax / DEFAULT_ACCEL_TIME_S
    else:
        amax = _validate_limits("acceleration", options.max_acceleration, names, allow_scalar=True)
    if options.max_jerk is None:
        jmax = amax / DEFAULT_JERK_TIME_S
    else:
        jmax = _validate_limits("jerk", options.max_jerk, names, allow_scalar=True)
    return amax, jmax


# --- Validation helpers --------------------------------------------------------------------------
def _joint_list(joint_names: Sequence[str]) -> list[str]:
    names = [str(n) for n in joint_names]
    if not names:
        raise ConfigurationError("joint_names is empty; at least one joint is required")
    dups = [n for n in set(names) if names.count(n) > 1]
    if dups:
        raise ConfigurationError(f"duplicate joint names: {', '.join(sorted(set(dups)))}")
    return names


def _limit_value(kind: str, joint: str, value: object) -> float:
    if value is None:
        raise LimitsError(f"{kind} limit of joint {joint!r} is missing")
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise LimitsError(f"{kind} limit of joint {joint!r} is {value!r}; not a number") from None
    if math.isnan(x):
        raise LimitsError(f"{kind} limit of joint {joint!r} is NaN; must be finite and > 0")
    if not math.isfinite(x) or x <= 0.0:
        raise LimitsError(f"{kind} limit of joint {joint!r} is {x}; must be finite and > 0")
    return x


def _validate_limits(
    kind: str, limits: object, joint_names: Sequence[str], *, allow_scalar: bool
) -> FloatArray:
    """Per-joint positive finite limits from a scalar, a sequence or a name → value mapping."""
    names = list(joint_names)
    if limits is None:
        raise LimitsError(f"{kind} limits are missing for joints: {', '.join(names)}")
    if isinstance(limits, Mapping):
        unknown = [str(k) for k in limits if k not in names]
        if unknown:
            raise LimitsError(
                f"{kind} limits given for unknown joints {', '.join(unknown)}; "
                f"available: {', '.join(names)}"
            )
        missing = [n for n in names if n not in limits]
        if missing:
            raise LimitsError(
                f"{kind} limit of joint {missing[0]!r} is missing (missing: {', '.join(missing)})"
            )
        return np.array([_limit_value(kind, n, limits[n]) for n in names], dtype=float)
    if np.ndim(limits) == 0:  # type: ignore[arg-type]
        if not allow_scalar:
            raise LimitsError(
                f"{kind} limits must be one value per joint ({', '.join(names)}), got a scalar"
            )
        value = limits
        return np.array([_limit_value(kind, n, value) for n in names], dtype=float)
    items = list(np.asarray(limits, dtype=object).ravel())
    if len(items) != len(names):
        if len(items) < len(names):
            missing = names[len(items) :]
            raise LimitsError(
                f"got {len(items)} {kind} limits for {len(names)} joints; "
                f"limit of joint {missing[0]!r} is missing (missing: {', '.join(missing)})"
            )
        raise LimitsError(
            f"got {len(items)} {kind} limits for {len(names)} joints ({', '.join(names)})"
        )
    return np.array([_limit_value(kind, n, v) for n, v in zip(names, items, strict=True)])


def _validate_position_limits(
    position_limits: tuple[ArrayLike, ArrayLike] | None, joint_names: Sequence[str]
) -> tuple[FloatArray, FloatArray] | None:
    if position_limits is None:
        return None
    names = list(joint_names)
    try:
        lower_raw, upper_raw = position_limits
    except (TypeError, ValueError):
        raise LimitsError(
            "position_limits must be a pair (lower, upper) of per-joint arrays"
        ) from None
    bounds = []
    for label, raw in (("lower", lower_raw), ("upper", upper_raw)):
        try:
            arr = np.asarray(raw, dtype=float).ravel()
        except (TypeError, ValueError):
            raise LimitsError(f"{label} position limits are not numeric: {raw!r}") from None
        if arr.size != len(names):
            missing = names[arr.size :] if arr.size < len(names) else []
            raise LimitsError(
                f"got {arr.size} {label} position limits for {len(names)} joints"
                + (f"; missing for joint {missing[0]!r}" if missing else "")
            )
        for n, x in zip(names, arr, strict=True):
            if math.isnan(x):
                raise LimitsError(f"{label} position limit of joint {n!r} is NaN")
        bounds.append(arr)
    lower, upper = bounds
    for n, lo, hi in zip(names, lower, upper, strict=True):
        if lo > hi:
            raise LimitsError(f"position limits of joint {n!r} are empty: lower {lo} > upper {hi}")
    return lower, upper


def _validate_path(path: ArrayLike, dof: int) -> FloatArray:
    try:
        arr = np.array(path, dtype=float)
    except (TypeError, ValueError):
        raise ConfigurationError("path is not a numeric (N, dof) array") from None
    if arr.ndim == 1 and dof == 1:
        arr = arr[:, None]
    if arr.ndim != 2 or arr.shape[1] != dof or arr.shape[0] < 1:
        raise ConfigurationError(f"path has shape {arr.shape}; expected (N >= 1, {dof})")
    bad = np.argwhere(~np.isfinite(arr))
    if bad.size:
        raise ConfigurationError(f"waypoint {bad[0][0]} is not finite: {arr[bad[0][0]].tolist()}")
    return arr
