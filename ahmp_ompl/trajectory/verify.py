"""Verification of a trajectory sampled at 1 kHz: limits, endpoints, stops, collisions."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ahmp_ompl.errors import ConfigurationError

from .model import Trajectory
from .options import (
    _MIN_JERK_DT,
    FloatArray,
    StateValid,
    _validate_limits,
    _validate_position_limits,
)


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
