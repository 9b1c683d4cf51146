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

import logging
import time
from collections.abc import Mapping, Sequence

import numpy as np
import ruckig
from numpy.typing import ArrayLike

from ahmp_ompl.errors import ConfigurationError, TrajectoryError

from .model import Trajectory, TrajectorySegment
from .options import (
    _DURATION_RTOL,
    _POSITION_TOLERANCE,
    FloatArray,
    Mode,
    StateValid,
    TrajectoryOptions,
    _joint_list,
    _validate_limits,
    _validate_path,
    _validate_position_limits,
)
from .paths import simplify_path
from .segments import _blend_failure, _blend_segment, _blend_velocities, _exact_segment

logger = logging.getLogger(__name__)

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
