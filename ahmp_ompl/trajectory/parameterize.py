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
``blend`` (the default)
    Interior waypoints are passed without stopping: each corner gets a jerk-limited blend that
    starts and ends on the adjacent segments and stays within ``blend_deviation`` (rad) of the
    path, and the straight parts between the blends are 1-D along their line, as in ``exact``.
    Every blend is checked against ``state_valid`` (the planning checker, with its safety
    margins) at ``check_resolution`` steps and at ``check_rate_hz`` at least, and against the
    position limits; a corner whose blend fails even slower and tighter stops exactly, and
    :attr:`Trajectory.corners` says why (also logged at INFO, ``-v``). Without ``state_valid``
    every corner stops. The details are in :mod:`ahmp_ompl.trajectory.blends`. The result is
    never slower than ``exact`` (if it were, the exact trajectory is returned).

Goal sequences
--------------
A trajectory through several goals that must stop at each one is made by parameterizing each leg
on its own and joining the results with :func:`concatenate_trajectories` (every leg starts and ends
at rest); :func:`verify_trajectory` checks the intermediate stops with ``stops``.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike

from ahmp_ompl.errors import ConfigurationError

from .blends import CornerReport, blend_corners
from .model import Trajectory, TrajectorySegment
from .options import (
    _DURATION_RTOL,
    _POSITION_TOLERANCE,
    Mode,
    StateValid,
    TrajectoryOptions,
    _joint_list,
    _validate_limits,
    _validate_path,
    _validate_position_limits,
    default_limits,
)
from .paths import simplify_path
from .segments import _exact_segment

logger = logging.getLogger(__name__)

# --- Public entry point --------------------------------------------------------------------------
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
    amax, jmax = default_limits(vmax, opts, names)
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
    corners: list[CornerReport] = []
    if opts.mode == "blend" and len(exact) > 1:
        trajs, modes, corners = blend_corners(wps, vmax, amax, jmax, opts, plimits, state_valid, names)
        blended = float(sum(t.duration for t in trajs))
        stopped = float(sum(t.duration for t in exact))
        if blended > stopped * (1.0 + _DURATION_RTOL):
            why = f"the blended trajectory ({blended:.4g} s) is slower than stopping at every corner ({stopped:.4g} s)"
            logger.info("%s; using exact", why)
            trajs, modes = list(exact), ["exact"] * len(exact)
            corners = [CornerReport(c.waypoint, False, 0.0, 0.0, 0.0, c.turn_deg, why) for c in corners]
    elif len(exact) > 1:
        corners = [_stop_report(wps, k, "exact mode stops at every waypoint") for k in range(1, len(wps) - 1)]

    segments = []
    t0 = 0.0
    for k, (tr, mode) in enumerate(zip(trajs, modes, strict=True)):
        segments.append(TrajectorySegment(k, t0, tr, mode))
        t0 += float(tr.duration)
    result = Trajectory(names, wps, segments, opts.control_rate_hz, corners=corners)
    logger.debug(
        "time_parameterize: %d waypoints -> %d segments (%s, %d/%d corners blended), %.4g s trajectory in %.3g ms",
        len(raw),
        len(segments),
        opts.mode,
        sum(c.blended for c in corners),
        len(corners),
        result.duration,
        1e3 * (time.perf_counter() - t_start),
    )
    return result


def _stop_report(wps: np.ndarray, k: int, reason: str) -> CornerReport:
    """The report of corner ``k`` that stops."""
    u_in, u_out = wps[k] - wps[k - 1], wps[k + 1] - wps[k]
    cos = float(u_in @ u_out) / float(np.linalg.norm(u_in) * np.linalg.norm(u_out))
    return CornerReport(k, False, 0.0, 0.0, 0.0, math.degrees(math.acos(max(-1.0, min(1.0, cos)))), reason)
