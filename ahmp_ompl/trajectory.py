"""Time parameterization of joint-space paths with Ruckig (jerk-limited, time-optimal per segment).

A planner returns a piecewise-linear path of joint configurations. This module turns it into a
trajectory with positions, velocities and accelerations over time that respects per-joint velocity
(URDF), acceleration and jerk limits, and exports it in the shape of ROS
``trajectory_msgs/JointTrajectory``.

Ruckig (Berscheid & Kröger, "Jerk-limited Real-time Trajectory Generation with Arbitrary Target
States", RSS 2021, https://doi.org/10.15607/RSS.2021.XVII.015) solves the state-to-state problem
for one segment. The community edition refuses intermediate waypoints offline (it forwards them to
a cloud API), so we never pass them: the path is simplified (duplicate and collinear waypoints
dropped, optionally shortcut) and each segment is solved on its own.

Modes
-----
``exact``
    Every segment is rest-to-rest and stays on the straight joint-space line between its waypoints,
    so the trajectory is exactly the planner's collision-free polyline. Ruckig's
    ``Synchronization.Phase`` is *not* enough on its own: when the phase-synchronized profile
    would violate a limit of another joint, Ruckig silently falls back to time synchronization and
    the segment bends away from the line (e.g. a 0.05 rad deviation for limits that bind on
    different joints). We therefore reduce the segment to its 1-D path parameter
    ``q(s) = q0 + s (q1 - q0)``, whose admissible limits are ``min_i limit_i / |d_i|``, and give
    each joint the proportional limits ``limit_s |d_i|``. Every joint then has the same
    minimum-time profile up to a scale, phase synchronization always succeeds, the segment is
    straight, and it is the time-optimal straight motion. The straightness is verified after each
    solve (a deviation raises :class:`TrajectoryError`).
``blend``
    Interior waypoints get a pass-through velocity along the bisector of the adjacent segment
    directions, bounded by ``blend_velocity_fraction`` times the velocity limit (above about half
    the limit the segments overshoot), by what each joint can reach within half of each adjacent
    segment, and set to zero at sharp corners and for joints that reverse. Segments with a moving
    end are solved with ``Synchronization.Time`` and leave the polyline, so each is sampled at
    ``check_resolution`` (joint-space step) against ``state_valid`` and the position limits. A
    segment that fails, that Ruckig cannot solve, or that is slower than its exact counterpart
    makes the corners around it stop (zero velocity) and the neighbourhood is solved again, until
    every segment passes. Exact segments are not re-checked: they lie on the planner's path.
    Hence blend is never slower than exact and never leaves the checked free space (up to the
    sampling resolution, like any discrete collision check). The checks along a blended segment
    are spaced by the segment's exact per-joint peak speeds (from Ruckig's profiles), not by the
    limits, which keeps their number near the segment's joint-space length / resolution.

Goal sequences
--------------
A trajectory through several goals that must stop at each one is made by parameterizing each leg
on its own and joining the results with :func:`concatenate_trajectories` (every leg starts and ends
at rest); :func:`verify_trajectory` checks the intermediate stops with ``stops``.
"""

from __future__ import annotations

import csv
import json
import logging
import math
import re
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import ruckig
from numpy.typing import ArrayLike, NDArray

from ahmp_ompl.errors import ConfigurationError, LimitsError, OptionsError, TrajectoryError

__all__ = [
    "Trajectory",
    "TrajectoryOptions",
    "TrajectorySegment",
    "VerificationReport",
    "concatenate_trajectories",
    "plot_trajectories",
    "shortcut_path",
    "simplify_path",
    "time_parameterize",
    "verify_trajectory",
]

logger = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]
Mode = Literal["exact", "blend"]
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
#: Corners sharper than this angle (deg) between incoming and outgoing direction get zero
#: pass-through velocity in blend mode: the blended curve would cut the corner too deeply.
_SHARP_CORNER_DEG = 60.0
#: A joint's pass-through velocity must be reachable from rest within this fraction of its
#: displacement in each adjacent segment, so the two halves of a segment never overshoot.
_BLEND_REACH_FRACTION = 0.5
#: A blend segment counts as slower than exact if longer by more than this relative margin.
_DURATION_RTOL = 1e-12
#: Above this pass-through velocity fraction the design notes report overshoot; we warn.
_BLEND_FRACTION_WARN = 0.5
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
        mode: ``"exact"`` stops at every corner and stays on the path; ``"blend"`` passes through
            interior waypoints with nonzero velocity where the checked result allows it.
        max_acceleration: rad/s², one value for all joints or one per joint; finite, > 0.
        max_jerk: rad/s³, one value for all joints or one per joint; finite, > 0.
        velocity_scale: factor on the velocity limits, 0 < s ≤ 1.
        blend_velocity_fraction: fraction of the (scaled) velocity limit used as the largest
            pass-through velocity, 0 ≤ f ≤ 1 (0 makes blend equal exact; above 0.5 overshoots).
        collinear_tolerance: rad, ≥ 0; interior waypoints closer than this to the chord of their
            neighbours are dropped.
        check_resolution: rad, > 0; largest joint-space (Euclidean) step between the samples of a
            blended segment that are checked with ``state_valid``.
        control_rate_hz: Hz, > 0; default rate of the exported joint trajectory.
    """

    mode: Mode = "exact"
    max_acceleration: float | tuple[float, ...] = 1.0
    max_jerk: float | tuple[float, ...] = 5.0
    velocity_scale: float = 1.0
    blend_velocity_fraction: float = 0.4
    collinear_tolerance: float = 1e-6
    check_resolution: float = 0.01
    control_rate_hz: float = 100.0

    def __post_init__(self) -> None:
        if self.mode not in ("exact", "blend"):
            raise OptionsError(f"mode is {self.mode!r}; allowed: 'exact', 'blend'")
        object.__setattr__(
            self, "max_acceleration", _check_limit_option("max_acceleration", self.max_acceleration)
        )
        object.__setattr__(self, "max_jerk", _check_limit_option("max_jerk", self.max_jerk))
        s = _check_number("velocity_scale", self.velocity_scale)
        if not 0.0 < s <= 1.0:
            raise OptionsError(f"velocity_scale is {s}; allowed range 0 < velocity_scale <= 1")
        f = _check_number("blend_velocity_fraction", self.blend_velocity_fraction)
        if not 0.0 <= f <= 1.0:
            raise OptionsError(
                f"blend_velocity_fraction is {f}; allowed range 0 <= blend_velocity_fraction <= 1"
            )
        if f > _BLEND_FRACTION_WARN:
            logger.warning(
                "blend_velocity_fraction %.3g > %.1f: blended segments tend to overshoot",
                f,
                _BLEND_FRACTION_WARN,
            )
        tol = _check_number("collinear_tolerance", self.collinear_tolerance)
        if not (math.isfinite(tol) and tol >= 0.0):
            raise OptionsError(f"collinear_tolerance is {tol}; must be finite and >= 0")
        res = _check_number("check_resolution", self.check_resolution)
        if not (math.isfinite(res) and res > 0.0):
            raise OptionsError(f"check_resolution is {res}; must be finite and > 0")
        rate = _check_number("control_rate_hz", self.control_rate_hz)
        if not (math.isfinite(rate) and rate > 0.0):
            raise OptionsError(f"control_rate_hz is {rate}; must be finite and > 0")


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


# --- Path simplification -------------------------------------------------------------------------
def _point_segment_distance(p: FloatArray, a: FloatArray, b: FloatArray) -> float:
    d = b - a
    dd = float(d @ d)
    s = 0.0 if dd == 0.0 else min(1.0, max(0.0, float((p - a) @ d) / dd))
    return float(np.linalg.norm(p - (a + s * d)))


def simplify_path(path: ArrayLike, tol: float) -> FloatArray:
    """Drop duplicate and collinear interior waypoints; the endpoints are always kept.

    An interior waypoint is dropped when it, and every waypoint already dropped since the last kept
    one, lies within ``tol`` (Euclidean, rad) of the *segment* from the last kept waypoint to the
    next waypoint. Using the segment rather than the line keeps reversals (a → b → back), and
    re-checking the dropped points bounds the geometric error by ``tol`` without accumulation.

    Args:
        path: (N, dof) waypoints.
        tol: ≥ 0, absolute tolerance in rad.

    Returns:
        (M, dof) array with M ≤ N, a copy.
    """
    arr = np.array(path, dtype=float)
    if arr.ndim != 2:
        raise ConfigurationError(f"path has shape {arr.shape}; expected (N, dof)")
    if not (math.isfinite(tol) and tol >= 0.0):
        raise OptionsError(f"tol is {tol}; must be finite and >= 0")
    n = arr.shape[0]
    if n <= 2:
        return arr.copy()
    kept = [0]
    pending: list[int] = []
    for k in range(1, n - 1):
        a, b = arr[kept[-1]], arr[k + 1]
        if all(_point_segment_distance(arr[i], a, b) <= tol for i in [*pending, k]):
            pending.append(k)
        else:
            kept.append(k)
            pending = []
    kept.append(n - 1)
    return arr[kept].copy()


def shortcut_path(
    path: ArrayLike,
    motion_valid: Callable[[np.ndarray, np.ndarray], bool],
    rng: np.random.Generator | int | None = None,
    iterations: int = 100,
) -> FloatArray:
    """Random shortcutting: replace the waypoints between two random ones by a straight motion.

    Each iteration draws waypoint indices i < j - 1 and, if ``motion_valid(path[i], path[j])``,
    removes the waypoints strictly between them. The endpoints are kept. Deterministic for a given
    seed.

    Args:
        path: (N, dof) waypoints.
        motion_valid: whether the straight joint-space motion between two states is valid.
        rng: generator, seed or None.
        iterations: number of attempts, ≥ 0.
    """
    if iterations < 0:
        raise OptionsError(f"iterations is {iterations}; must be >= 0")
    gen = np.random.default_rng(rng)
    pts = list(np.array(path, dtype=float))
    for _ in range(iterations):
        if len(pts) <= 2:
            break
        i, j = sorted(int(x) for x in gen.choice(len(pts), size=2, replace=False))
        if j - i < 2:
            continue
        if motion_valid(pts[i], pts[j]):
            pts = pts[: i + 1] + pts[j:]
    return np.array(pts, dtype=float)


# --- Trajectory ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class TrajectorySegment:
    """One Ruckig trajectory between consecutive waypoints, starting at ``start_time`` (s)."""

    index: int
    start_time: float
    ruckig_trajectory: ruckig.Trajectory
    mode: Mode

    @property
    def duration(self) -> float:
        """Duration of the segment in s."""
        return float(self.ruckig_trajectory.duration)

    @property
    def end_time(self) -> float:
        """Time from start of the trajectory at which the segment ends, in s."""
        return self.start_time + self.duration


class Trajectory:
    """A time-parameterized joint trajectory made of Ruckig segments.

    Sampling is exact at the endpoints: ``sample(0)`` and ``sample(duration)`` return the first and
    last waypoint with zero velocity and acceleration.
    """

    def __init__(
        self,
        joint_names: Sequence[str],
        waypoints: FloatArray,
        segments: Sequence[TrajectorySegment],
        control_rate_hz: float = 100.0,
    ) -> None:
        self._joint_names = tuple(joint_names)
        self._waypoints = np.array(waypoints, dtype=float)
        self._waypoints.setflags(write=False)
        self._segments = tuple(segments)
        self._starts = np.array([s.start_time for s in self._segments], dtype=float)
        self._duration = self._segments[-1].end_time if self._segments else 0.0
        self._rate = float(control_rate_hz)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Names of the joints, in column order."""
        return self._joint_names

    @property
    def dof(self) -> int:
        """Number of joints."""
        return len(self._joint_names)

    @property
    def duration(self) -> float:
        """Total duration in s."""
        return self._duration

    @property
    def segments(self) -> tuple[TrajectorySegment, ...]:
        """The Ruckig segments with their start times."""
        return self._segments

    @property
    def waypoints(self) -> FloatArray:
        """(M, dof) waypoints actually used (after simplification), read-only."""
        return self._waypoints

    @property
    def mode_used(self) -> tuple[Mode, ...]:
        """Mode of each segment: ``"blend"`` or ``"exact"`` (rest-to-rest straight)."""
        return tuple(s.mode for s in self._segments)

    @property
    def control_rate_hz(self) -> float:
        """Default export rate in Hz."""
        return self._rate

    def _at(self, t: float, k: int) -> tuple[list[float], list[float], list[float]]:
        seg = self._segments[k]
        p, v, a = seg.ruckig_trajectory.at_time(t - seg.start_time)
        return p, v, a

    def _endpoint(self, last: bool) -> tuple[FloatArray, FloatArray, FloatArray]:
        q = self._waypoints[-1 if last else 0].copy()
        return q, np.zeros(self.dof), np.zeros(self.dof)

    def sample(self, t: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Position, velocity and acceleration at time ``t`` (s), clamped to [0, duration]."""
        if not math.isfinite(t):
            raise TrajectoryError(f"cannot sample at non-finite time {t}")
        if t <= 0.0 or t >= self._duration or not self._segments:
            return self._endpoint(last=t > 0.0)
        k = int(np.searchsorted(self._starts, t, side="right")) - 1
        p, v, a = self._at(t, k)
        return np.array(p), np.array(v), np.array(a)

    def sample_times(self, times: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Sample at an array of times; returns (T, dof) positions, velocities, accelerations."""
        ts = np.asarray(times, dtype=float).ravel()
        n = ts.size
        pos = np.empty((n, self.dof))
        vel = np.empty((n, self.dof))
        acc = np.empty((n, self.dof))
        if not self._segments:
            pos[:] = self._waypoints[0]
            vel[:] = 0.0
            acc[:] = 0.0
            return pos, vel, acc
        ks = np.searchsorted(self._starts, ts, side="right") - 1
        for i in range(n):
            t = float(ts[i])
            if t <= 0.0 or t >= self._duration:
                pos[i], vel[i], acc[i] = self._endpoint(last=t > 0.0)
                continue
            p, v, a = self._at(t, int(ks[i]))
            pos[i] = p
            vel[i] = v
            acc[i] = a
        return pos, vel, acc

    def uniform_times(self, rate_hz: float | None = None) -> FloatArray:
        """Times 0, 1/rate, ... up to and including the exact final time."""
        rate = self._rate if rate_hz is None else float(rate_hz)
        if not (math.isfinite(rate) and rate > 0.0):
            raise OptionsError(f"rate_hz is {rate}; must be finite and > 0")
        n = int(math.floor(self._duration * rate + 1e-9))
        times = np.arange(n + 1, dtype=float) / rate
        if times[-1] >= self._duration - 1e-9 / rate:
            times[-1] = self._duration
        else:
            times = np.append(times, self._duration)
        return times

    def sample_uniform(
        self, rate_hz: float | None = None
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Sample at ``rate_hz`` (default: the control rate); returns (times, pos, vel, acc)."""
        times = self.uniform_times(rate_hz)
        pos, vel, acc = self.sample_times(times)
        return times, pos, vel, acc

    def to_joint_trajectory_dict(self, rate_hz: float | None = None) -> dict[str, object]:
        """A dict shaped like ROS ``trajectory_msgs/JointTrajectory`` (time_from_start in s)."""
        times, pos, vel, acc = self.sample_uniform(rate_hz)
        points = [
            {
                "time_from_start": float(t),
                "positions": p.tolist(),
                "velocities": v.tolist(),
                "accelerations": a.tolist(),
            }
            for t, p, v, a in zip(times, pos, vel, acc, strict=True)
        ]
        return {"joint_names": list(self._joint_names), "points": points}

    def save_json(self, path: str | Path, rate_hz: float | None = None) -> Path:
        """Write :meth:`to_joint_trajectory_dict` as JSON; returns the path."""
        out = Path(path)
        out.write_text(json.dumps(self.to_joint_trajectory_dict(rate_hz), indent=1))
        return out

    def save_csv(self, path: str | Path, rate_hz: float | None = None) -> Path:
        """Write a CSV with header ``time,pos_<j>...,vel_<j>...,acc_<j>...``; returns the path."""
        out = Path(path)
        times, pos, vel, acc = self.sample_uniform(rate_hz)
        header = ["time"] + [
            f"{kind}_{j}" for kind in ("pos", "vel", "acc") for j in self._joint_names
        ]
        with out.open("w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(header)
            for row in np.column_stack([times, pos, vel, acc]):
                writer.writerow([repr(float(x)) for x in row])
        return out

    def __repr__(self) -> str:
        return (
            f"Trajectory(dof={self.dof}, duration={self._duration:.4g} s, "
            f"segments={len(self._segments)}, modes={self.mode_used})"
        )


def concatenate_trajectories(trajs: Sequence[Trajectory], tol: float = _JOIN_TOLERANCE) -> Trajectory:
    """One trajectory that runs ``trajs`` one after another (e.g. the legs of a goal sequence).

    Every trajectory made by :func:`time_parameterize` starts and ends at rest, so the result
    stops at each junction (each intermediate goal) with zero velocity and acceleration. The
    segments keep their Ruckig solutions and modes, shifted in time; the junction waypoint appears
    once in :attr:`Trajectory.waypoints`. The control rate is the first trajectory's.

    Args:
        trajs: at least one trajectory, all with the same joint names.
        tol: rad, largest allowed distance (per joint) between the end of one trajectory and the
            start of the next.

    Raises:
        TrajectoryError: no trajectories, different joints, or a gap at a junction.
    """
    items = list(trajs)
    if not items:
        raise TrajectoryError("no trajectories to concatenate")
    names = items[0].joint_names
    segments: list[TrajectorySegment] = []
    waypoints = [items[0].waypoints]
    offset = 0.0
    for n, tr in enumerate(items):
        if tr.joint_names != names:
            raise TrajectoryError(
                f"trajectory {n} has joints {', '.join(tr.joint_names)}; expected {', '.join(names)}"
            )
        if n > 0:
            gap = np.abs(tr.waypoints[0] - items[n - 1].waypoints[-1])
            if float(gap.max()) > tol:
                j = int(np.argmax(gap))
                raise TrajectoryError(
                    f"trajectory {n} starts {float(gap[j]):.3g} rad away from the end of trajectory "
                    f"{n - 1} (joint {names[j]!r})"
                )
            waypoints.append(tr.waypoints[1:])
        for seg in tr.segments:
            segments.append(
                TrajectorySegment(
                    len(segments), offset + seg.start_time, seg.ruckig_trajectory, seg.mode
                )
            )
        offset += tr.duration
    return Trajectory(names, np.vstack(waypoints), segments, items[0].control_rate_hz)


# --- Ruckig wrapping -----------------------------------------------------------------------------
_DOF_PATTERN = re.compile(r"dof:?\s*(\d+)", re.IGNORECASE)


@dataclass(frozen=True)
class _SegmentProblem:
    q0: FloatArray
    q1: FloatArray
    v0: FloatArray
    v1: FloatArray
    vmax: FloatArray
    amax: FloatArray
    jmax: FloatArray
    synchronization: ruckig.Synchronization


def _make_input(
    problem: _SegmentProblem, idx: Sequence[int] | None = None
) -> ruckig.InputParameter:
    sel = list(range(problem.q0.size)) if idx is None else list(idx)
    inp = ruckig.InputParameter(len(sel))
    inp.current_position = problem.q0[sel].tolist()
    inp.current_velocity = problem.v0[sel].tolist()
    inp.current_acceleration = [0.0] * len(sel)
    inp.target_position = problem.q1[sel].tolist()
    inp.target_velocity = problem.v1[sel].tolist()
    inp.target_acceleration = [0.0] * len(sel)
    inp.max_velocity = problem.vmax[sel].tolist()
    inp.max_acceleration = problem.amax[sel].tolist()
    inp.max_jerk = problem.jmax[sel].tolist()
    inp.synchronization = problem.synchronization
    return inp


def _calculate(problem: _SegmentProblem, idx: Sequence[int] | None = None) -> tuple[object, str]:
    """Run Ruckig offline; returns (result or trajectory, error text)."""
    inp = _make_input(problem, idx)
    n = len(inp.current_position)
    traj = ruckig.Trajectory(n)
    try:
        result = ruckig.Ruckig(n).calculate(inp, traj)
    except ruckig.RuckigError as exc:
        return None, str(exc).strip()
    if result not in (ruckig.Result.Working, ruckig.Result.Finished):
        return None, f"Ruckig result {result}"
    return traj, ""


def _solve(problem: _SegmentProblem, index: int, joint_names: Sequence[str]) -> ruckig.Trajectory:
    """Solve one segment; any Ruckig failure becomes a TrajectoryError naming segment and joint."""
    traj, err = _calculate(problem)
    if traj is not None:
        return traj
    joint = None
    match = _DOF_PATTERN.search(err)
    if match and int(match.group(1)) < len(joint_names):
        joint = joint_names[int(match.group(1))]
    else:  # find the joint by solving each one alone
        for i, name in enumerate(joint_names):
            if _calculate(problem, [i])[0] is None:
                joint = name
                break
    where = f" (joint {joint!r})" if joint else ""
    lines = [ln.strip() for ln in err.splitlines() if ln.strip()]
    raise TrajectoryError(f"Ruckig failed on segment {index}{where}: {lines[0] if lines else err}")


def _line_deviation(traj: ruckig.Trajectory, q0: FloatArray, q1: FloatArray) -> float:
    d = q1 - q0
    dd = float(d @ d)
    worst = 0.0
    for t in np.linspace(0.0, traj.duration, _LINE_CHECK_SAMPLES + 2)[1:-1]:
        p = np.array(traj.at_time(float(t))[0]) - q0
        s = float(p @ d) / dd
        worst = max(worst, float(np.linalg.norm(p - s * d)), max(0.0, -s, s - 1.0) * math.sqrt(dd))
    return worst


def _exact_segment(
    index: int,
    q0: FloatArray,
    q1: FloatArray,
    vmax: FloatArray,
    amax: FloatArray,
    jmax: FloatArray,
    joint_names: Sequence[str],
) -> ruckig.Trajectory:
    """Rest-to-rest straight segment with limits proportional to the direction (see module doc)."""
    d = np.abs(q1 - q0)
    moving = d > _STATIC_JOINT_FRACTION * float(d.max())
    scaled = []
    for lim in (vmax, amax, jmax):
        s_lim = float(np.min(lim[moving] / d[moving]))
        scaled.append(np.where(moving, np.minimum(s_lim * d, lim), lim))
    zero = np.zeros_like(q0)
    v_s, a_s, j_s = scaled
    problem = _SegmentProblem(q0, q1, zero, zero, v_s, a_s, j_s, ruckig.Synchronization.Phase)
    traj = _solve(problem, index, joint_names)
    dev = _line_deviation(traj, q0, q1)
    if dev > _LINE_TOLERANCE * max(1.0, float(np.linalg.norm(q1 - q0))):
        raise TrajectoryError(
            f"segment {index} deviates {dev:.3g} rad from its straight line despite proportional "
            "limits (phase synchronization failed)"
        )
    return traj


def _blend_segment(
    index: int,
    q0: FloatArray,
    q1: FloatArray,
    v0: FloatArray,
    v1: FloatArray,
    vmax: FloatArray,
    amax: FloatArray,
    jmax: FloatArray,
    joint_names: Sequence[str],
) -> ruckig.Trajectory:
    problem = _SegmentProblem(q0, q1, v0, v1, vmax, amax, jmax, ruckig.Synchronization.Time)
    return _solve(problem, index, joint_names)


def _reachable_velocity(dist: FloatArray, amax: FloatArray, jmax: FloatArray) -> FloatArray:
    """Largest velocity reachable from rest within ``dist`` under jerk/acceleration limits.

    Accelerating from 0 to v takes v·sqrt(v/j) if v ≤ a²/j (no constant-acceleration phase), else
    v²/(2a) + v·a/(2j); each is inverted in closed form.
    """
    v_short = np.cbrt(dist * np.sqrt(jmax)) ** 2
    knee = amax**2 / jmax
    b = knee
    v_long = 0.5 * (-b + np.sqrt(b * b + 8.0 * amax * dist))
    return np.where(v_short <= knee, v_short, v_long)


def _blend_velocities(
    wps: FloatArray, vmax: FloatArray, amax: FloatArray, jmax: FloatArray, fraction: float
) -> FloatArray:
    """Pass-through velocities (M, dof) at the waypoints; zero at the endpoints."""
    m, dof = wps.shape
    vel = np.zeros((m, dof))
    if fraction <= 0.0:
        return vel
    cos_sharp = math.cos(math.radians(_SHARP_CORNER_DEG))
    for k in range(1, m - 1):
        d_in, d_out = wps[k] - wps[k - 1], wps[k + 1] - wps[k]
        n_in, n_out = float(np.linalg.norm(d_in)), float(np.linalg.norm(d_out))
        if n_in == 0.0 or n_out == 0.0:
            continue
        u_in, u_out = d_in / n_in, d_out / n_out
        cos_corner = float(u_in @ u_out)
        if cos_corner < cos_sharp:
            continue
        u = u_in + u_out
        u /= float(np.linalg.norm(u))
        u[np.sign(d_in) * np.sign(d_out) <= 0.0] = 0.0  # reversing or static joints stop
        reach = np.minimum(
            _reachable_velocity(_BLEND_REACH_FRACTION * np.abs(d_in), amax, jmax),
            _reachable_velocity(_BLEND_REACH_FRACTION * np.abs(d_out), amax, jmax),
        )
        cap = np.minimum(fraction * vmax, reach)
        active = np.abs(u) > 0.0
        if not active.any():
            continue
        speed = float(np.min(cap[active] / np.abs(u[active]))) * cos_corner
        vel[k] = speed * u
    return vel


def _peak_speeds(traj: ruckig.Trajectory, vmax: FloatArray) -> FloatArray:
    """Largest |velocity| of each joint over a single-section Ruckig trajectory.

    Within a profile phase the jerk is constant, so the velocity is a quadratic in time whose
    extremum is at a phase boundary or where the acceleration crosses zero inside the phase; both
    are evaluated exactly. Profiles with a braking or pre-acceleration part (never produced for
    states within the limits) fall back to the velocity limits.
    """
    peaks = np.array(vmax, dtype=float)
    profiles = traj.profiles
    if len(profiles) != 1:
        return peaks
    for i, prof in enumerate(profiles[0]):
        if prof.brake.duration > 0.0 or prof.accel.duration > 0.0:
            continue
        v, a, j, t = prof.v, prof.a, prof.j, prof.t
        best = max(abs(x) for x in v)
        for k in range(len(t)):
            if j[k] != 0.0:
                tz = -a[k] / j[k]
                if 0.0 < tz < t[k]:
                    best = max(best, abs(v[k] + a[k] * tz + 0.5 * j[k] * tz * tz))
        peaks[i] = min(peaks[i], best * (1.0 + _PEAK_SPEED_MARGIN))
    return peaks


def _segment_check_times(duration: float, speeds: FloatArray, resolution: float) -> FloatArray:
    """Interior times such that the joint-space step between samples is ≤ ``resolution``.

    ``speeds`` bound each joint's |velocity| over the segment (its peak speeds, at most the
    limits), so ||q̇||₂ ≤ ||speeds||₂ bounds the step.
    """
    norm = float(np.linalg.norm(speeds))
    if norm == 0.0:
        return np.empty(0)
    dt = resolution / norm
    n = max(2, math.ceil(duration / dt))
    return np.linspace(0.0, duration, n + 1)[1:-1]


def _blend_failure(
    traj: ruckig.Trajectory,
    vmax: FloatArray,
    options: TrajectoryOptions,
    position_limits: tuple[FloatArray, FloatArray] | None,
    state_valid: StateValid | None,
    joint_names: Sequence[str],
) -> str | None:
    """Why a blended segment is unacceptable, or None."""
    if position_limits is not None:
        lower, upper = position_limits
        for i, ext in enumerate(traj.position_extrema):
            if ext.min < lower[i] - _POSITION_TOLERANCE or ext.max > upper[i] + _POSITION_TOLERANCE:
                return f"joint {joint_names[i]!r} leaves its position limits"
    if state_valid is not None:
        speeds = _peak_speeds(traj, vmax)
        for t in _segment_check_times(traj.duration, speeds, options.check_resolution):
            q = np.array(traj.at_time(float(t))[0])
            if not state_valid(q):
                return f"invalid state at t={t:.4g} s"
    return None


# --- Public entry point --------------------------------------------------------------------------
def _per_joint_option(
    kind: str, value: float | tuple[float, ...], names: Sequence[str]
) -> FloatArray:
    return _validate_limits(kind, value, names, allow_scalar=True)


def time_parameterize(
    path: ArrayLike,
    joint_names: Sequence[str],
    velocity_limits: ArrayLike | Mapping[str, float],
    options: TrajectoryOptions | None = None,
    *,
    position_limits: tuple[ArrayLike, ArrayLike] | None = None,
    state_valid: StateValid | None = None,
) -> Trajectory:
    """Jerk-limited time parameterization of a joint-space path, segment by segment with Ruckig.

    Limits are validated first. The path is simplified (:func:`simplify_path` with
    ``options.collinear_tolerance``), then each segment is solved as described in the module
    docstring (``exact``: rest-to-rest straight; ``blend``: checked pass-through velocities with
    fallback to exact stops).

    Args:
        path: (N, dof) waypoints in rad, N ≥ 1.
        joint_names: dof unique names, in column order.
        velocity_limits: rad/s per joint (sequence in joint order or name → value mapping);
            finite and > 0. Multiplied by ``options.velocity_scale``.
        options: :class:`TrajectoryOptions`; None means the defaults.
        position_limits: optional (lower, upper) per-joint arrays in rad (±inf allowed); the
            waypoints must lie inside, blended segments are kept inside.
        state_valid: optional validity check of a configuration, used on blended segments.

    Returns:
        The :class:`Trajectory`.

    Raises:
        LimitsError: a limit is missing, zero, negative, NaN, infinite or of the wrong length.
        ConfigurationError: the path has the wrong shape, is not finite or leaves the limits.
        TrajectoryError: Ruckig failed on a segment (the message names segment and joint).
    """
    opts = TrajectoryOptions() if options is None else options
    names = _joint_list(joint_names)
    vmax = _validate_limits("velocity", velocity_limits, names, allow_scalar=False)
    amax = _per_joint_option("acceleration", opts.max_acceleration, names)
    jmax = _per_joint_option("jerk", opts.max_jerk, names)
    plimits = _validate_position_limits(position_limits, names)
    vmax = vmax * opts.velocity_scale

    raw = _validate_path(path, len(names))
    if plimits is not None:
        lower, upper = plimits
        outside = np.argwhere(
            (raw < lower - _POSITION_TOLERANCE) | (raw > upper + _POSITION_TOLERANCE)
        )
        if outside.size:
            k, i = (int(x) for x in outside[0])
            raise ConfigurationError(
                f"waypoint {k} is outside the position limits of joint {names[i]!r}: "
                f"{raw[k, i]} not in [{lower[i]}, {upper[i]}]"
            )
    wps = simplify_path(raw, opts.collinear_tolerance)
    t_start = time.perf_counter()

    if len(wps) == 2 and np.array_equal(wps[0], wps[1]):
        wps = wps[:1]  # the whole path is one configuration: zero-duration trajectory
    exact = [
        _exact_segment(k, wps[k], wps[k + 1], vmax, amax, jmax, names) for k in range(len(wps) - 1)
    ]

    modes: list[Mode] = ["exact"] * len(exact)
    trajs = list(exact)
    if opts.mode == "blend" and len(exact) > 1:
        trajs, modes = _blend(wps, exact, vmax, amax, jmax, opts, plimits, state_valid, names)

    segments = []
    t0 = 0.0
    for k, (tr, mode) in enumerate(zip(trajs, modes, strict=True)):
        segments.append(TrajectorySegment(k, t0, tr, mode))
        t0 += float(tr.duration)
    result = Trajectory(names, wps, segments, opts.control_rate_hz)
    logger.debug(
        "time_parameterize: %d waypoints -> %d segments (%s), %.4g s trajectory in %.3g ms",
        len(raw),
        len(segments),
        opts.mode,
        result.duration,
        1e3 * (time.perf_counter() - t_start),
    )
    return result


def _blend(
    wps: FloatArray,
    exact: Sequence[ruckig.Trajectory],
    vmax: FloatArray,
    amax: FloatArray,
    jmax: FloatArray,
    opts: TrajectoryOptions,
    plimits: tuple[FloatArray, FloatArray] | None,
    state_valid: StateValid | None,
    names: Sequence[str],
) -> tuple[list[ruckig.Trajectory], list[Mode]]:
    """Blend mode: pass-through velocities, checked, with local fallback to exact stops."""
    n_seg = len(exact)
    vel = _blend_velocities(wps, vmax, amax, jmax, opts.blend_velocity_fraction)
    trajs: list[ruckig.Trajectory | None] = [None] * n_seg
    modes: list[Mode] = ["exact"] * n_seg
    dirty = set(range(n_seg))
    rounds = 0
    while dirty:
        rounds += 1
        failed: list[int] = []
        for k in sorted(dirty):
            v0, v1 = vel[k], vel[k + 1]
            if not (v0.any() or v1.any()):
                trajs[k], modes[k] = exact[k], "exact"
                continue
            try:
                tr = _blend_segment(k, wps[k], wps[k + 1], v0, v1, vmax, amax, jmax, names)
            except TrajectoryError as exc:
                logger.info("blend segment %d: %s; stopping at its corners", k, exc)
                failed.append(k)
                continue
            reason = None
            if tr.duration > exact[k].duration * (1.0 + _DURATION_RTOL):
                reason = f"slower than exact ({tr.duration:.4g} s > {exact[k].duration:.4g} s)"
            else:
                reason = _blend_failure(tr, vmax, opts, plimits, state_valid, names)
            if reason is not None:
                logger.debug("blend segment %d rejected: %s; stopping at its corners", k, reason)
                failed.append(k)
            else:
                trajs[k], modes[k] = tr, "blend"
        dirty = set()
        for k in failed:
            for w in (k, k + 1):
                if vel[w].any():
                    vel[w] = 0.0
                    dirty.update(j for j in (w - 1, w) if 0 <= j < n_seg)
            dirty.add(k)  # now rest-to-rest → exact
    logger.debug(
        "blend converged in %d rounds; %d/%d segments blended", rounds, modes.count("blend"), n_seg
    )
    solved = [t for t in trajs if t is not None]
    if len(solved) != n_seg:  # every segment is either accepted or replaced by its exact twin
        raise TrajectoryError("internal error: blend left a segment unsolved")
    return solved, modes


# --- Verification --------------------------------------------------------------------------------
@dataclass(frozen=True)
class VerificationReport:
    """Result of :func:`verify_trajectory`.

    Ratios are the largest |value| / limit over all samples and joints (≤ 1 + tol is within the
    limit); ``endpoint_error`` is the largest absolute position error at start and end in rad.
    """

    ok: bool
    max_velocity_ratio: float
    max_acceleration_ratio: float
    max_jerk_ratio: float
    endpoint_error: float
    n_colliding_samples: int
    n_position_violations: int
    n_samples: int
    first_failure: str | None


def verify_trajectory(
    traj: Trajectory,
    *,
    velocity_limits: ArrayLike | Mapping[str, float],
    acceleration_limits: ArrayLike | Mapping[str, float] | float,
    jerk_limits: ArrayLike | Mapping[str, float] | float,
    position_limits: tuple[ArrayLike, ArrayLike] | None = None,
    path_start: ArrayLike,
    path_end: ArrayLike,
    state_valid: StateValid | None = None,
    rate_hz: float = 1000.0,
    tol: float = 1e-6,
    stops: Sequence[tuple[float, ArrayLike]] = (),
) -> VerificationReport:
    """Check a trajectory by sampling it at ``rate_hz`` (1 kHz by default).

    Velocity and acceleration come from Ruckig; jerk is the finite difference of the sampled
    acceleration (the mean jerk over each interval, so it never exceeds a piecewise-constant jerk
    bound; intervals shorter than 1 µs are skipped). A ratio is a failure above ``1 + tol``;
    positions and endpoints may be off by ``tol · max(1, |value|)``; endpoint velocities must be
    below ``tol`` times the limit. ``stops`` are (time in s, configuration) pairs at which the
    trajectory must be at rest at that configuration (the intermediate goals of a sequence), with
    the same tolerances; their errors count in ``endpoint_error``.
    """
    names = traj.joint_names
    vlim = _validate_limits("velocity", velocity_limits, names, allow_scalar=True)
    alim = _validate_limits("acceleration", acceleration_limits, names, allow_scalar=True)
    jlim = _validate_limits("jerk", jerk_limits, names, allow_scalar=True)
    plim = _validate_position_limits(position_limits, names)
    start = np.asarray(path_start, dtype=float).ravel()
    end = np.asarray(path_end, dtype=float).ravel()
    if start.size != traj.dof or end.size != traj.dof:
        raise ConfigurationError(f"path_start/path_end must have {traj.dof} values")

    times, pos, vel, acc = traj.sample_uniform(rate_hz)
    failures: list[str] = []

    def ratio(values: FloatArray, lim: FloatArray, label: str) -> float:
        if values.size == 0:
            return 0.0
        r = np.abs(values) / lim
        worst = float(r.max())
        if worst > 1.0 + tol:
            i, j = np.unravel_index(int(np.argmax(r)), r.shape)
            failures.append(
                f"{label} of joint {names[j]!r} is {worst:.6g}x its limit at sample {i}"
            )
        return worst

    v_ratio = ratio(vel, vlim, "velocity")
    a_ratio = ratio(acc, alim, "acceleration")
    dt = np.diff(times)
    keep = dt > _MIN_JERK_DT
    jerk = np.diff(acc, axis=0)[keep] / dt[keep][:, None]
    j_ratio = ratio(jerk, jlim, "jerk")

    scale = max(1.0, float(np.abs(start).max()), float(np.abs(end).max()))
    endpoint_error = max(float(np.abs(pos[0] - start).max()), float(np.abs(pos[-1] - end).max()))
    if endpoint_error > tol * scale:
        failures.append(f"endpoint error {endpoint_error:.3g} rad")
    end_speed = max(float((np.abs(vel[0]) / vlim).max()), float((np.abs(vel[-1]) / vlim).max()))
    if end_speed > tol:
        failures.append(f"endpoint velocity is {end_speed:.3g}x the limit (should be 0)")
    for n, (t_stop, q_stop) in enumerate(stops):
        q_ref = np.asarray(q_stop, dtype=float).ravel()
        if q_ref.size != traj.dof:
            raise ConfigurationError(f"stop {n} must have {traj.dof} values, got {q_ref.size}")
        p_s, v_s, _ = traj.sample(float(t_stop))
        err = float(np.abs(p_s - q_ref).max())
        endpoint_error = max(endpoint_error, err)
        if err > tol * max(1.0, float(np.abs(q_ref).max())):
            failures.append(f"stop {n} at t={float(t_stop):.4g} s is {err:.3g} rad from its goal")
        speed = float((np.abs(v_s) / vlim).max())
        if speed > tol:
            failures.append(f"stop {n} at t={float(t_stop):.4g} s moves at {speed:.3g}x the limit")

    n_pos = 0
    if plim is not None:
        lower, upper = plim
        slack_lo = tol * np.maximum(1.0, np.abs(np.where(np.isfinite(lower), lower, 0.0)))
        slack_hi = tol * np.maximum(1.0, np.abs(np.where(np.isfinite(upper), upper, 0.0)))
        bad = np.any((pos < lower - slack_lo) | (pos > upper + slack_hi), axis=1)
        n_pos = int(bad.sum())
        if n_pos:
            failures.append(
                f"{n_pos} samples outside the position limits (first at "
                f"t={times[int(np.argmax(bad))]:.4g} s)"
            )
    n_coll = 0
    if state_valid is not None:
        invalid = [i for i in range(len(times)) if not state_valid(pos[i])]
        n_coll = len(invalid)
        if n_coll:
            failures.append(f"{n_coll} invalid samples (first at t={times[invalid[0]]:.4g} s)")

    return VerificationReport(
        ok=not failures,
        max_velocity_ratio=v_ratio,
        max_acceleration_ratio=a_ratio,
        max_jerk_ratio=j_ratio,
        endpoint_error=endpoint_error,
        n_colliding_samples=n_coll,
        n_position_violations=n_pos,
        n_samples=len(times),
        first_failure=failures[0] if failures else None,
    )


# --- Plotting ------------------------------------------------------------------------------------
def plot_trajectories(
    trajs: Mapping[str, Trajectory],
    path_png: str | Path,
    rate_hz: float = 100.0,
    units: Sequence[str] | None = None,
) -> Path:
    """Plot positions (left) and velocities (right) per joint over time, planners overlaid.

    One subplot row per joint, like the joint-trajectory figure of the AHMP paper. Uses the Agg
    canvas directly (no pyplot, no global backend change). All trajectories must have the same
    joints. ``units`` gives each joint's position unit (default ``"rad"``; ``"m"`` for a prismatic
    joint); velocities are labelled per second.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    if not trajs:
        raise TrajectoryError("no trajectories to plot")
    first = next(iter(trajs.values()))
    names = first.joint_names
    for label, tr in trajs.items():
        if tr.joint_names != names:
            raise TrajectoryError(
                f"trajectory {label!r} has joints {', '.join(tr.joint_names)}; "
                f"expected {', '.join(names)}"
            )
    unit_list = ["rad"] * len(names) if units is None else [str(u) for u in units]
    if len(unit_list) != len(names):
        raise TrajectoryError(f"got {len(unit_list)} units for {len(names)} joints")
    fig = Figure(figsize=(10.0, 1.0 + 1.8 * len(names)), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(names), 2, squeeze=False, sharex=True)
    for label, tr in trajs.items():
        times, pos, vel, _ = tr.sample_uniform(rate_hz)
        for j in range(len(names)):
            axes[j, 0].plot(times, pos[:, j], label=label)
            axes[j, 1].plot(times, vel[:, j], label=label)
    for j, name in enumerate(names):
        axes[j, 0].set_ylabel(f"{name}\n[{unit_list[j]}]")
        axes[j, 1].set_ylabel(f"{name}\n[{unit_list[j]}/s]")
        for ax in axes[j]:
            ax.grid(True, alpha=0.3)
    axes[0, 0].set_title("Joint positions")
    axes[0, 1].set_title("Joint velocities")
    axes[-1, 0].set_xlabel("time [s]")
    axes[-1, 1].set_xlabel("time [s]")
    axes[0, 0].legend(loc="best", fontsize="small")
    out = Path(path_png)
    fig.savefig(out, dpi=120)
    return out
