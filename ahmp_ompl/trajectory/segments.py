"""Ruckig wrapping: one straight segment (rest-to-rest or with speeds along it), peak speeds and
the check times of a curved segment."""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import ruckig

from ahmp_ompl.errors import TrajectoryError

from .options import (
    _LINE_CHECK_SAMPLES,
    _LINE_TOLERANCE,
    _PEAK_SPEED_MARGIN,
    _STATIC_JOINT_FRACTION,
    FloatArray,
)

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
    minimum_duration: float | None = None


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
    if problem.minimum_duration is not None:
        inp.minimum_duration = problem.minimum_duration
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
    speeds: tuple[float, float] = (0.0, 0.0),
) -> ruckig.Trajectory:
    """Straight segment with limits proportional to the direction (see module doc).

    ``speeds`` are the path speeds (rad/s, joint-space Euclidean, along the segment's direction)
    at its start and end: (0, 0) is rest-to-rest. With a moving end the velocities stay parallel to
    the segment, so the problem is still 1-D and the segment straight; a profile that would run
    past an end (it cannot change speed within the segment) raises :class:`TrajectoryError`.
    """
    delta = q1 - q0
    d = np.abs(delta)
    moving = d > _STATIC_JOINT_FRACTION * float(d.max())
    scaled = []
    for lim in (vmax, amax, jmax):
        s_lim = float(np.min(lim[moving] / d[moving]))
        scaled.append(np.where(moving, np.minimum(s_lim * d, lim), lim))
    length = float(np.linalg.norm(delta))
    v0 = delta * (speeds[0] / length) if speeds[0] > 0.0 else np.zeros_like(q0)
    v1 = delta * (speeds[1] / length) if speeds[1] > 0.0 else np.zeros_like(q0)
    v_s, a_s, j_s = scaled
    problem = _SegmentProblem(q0, q1, v0, v1, v_s, a_s, j_s, ruckig.Synchronization.Phase)
    traj = _solve(problem, index, joint_names)
    scale = max(1.0, length)
    if speeds != (0.0, 0.0):
        lo, hi = np.minimum(q0, q1), np.maximum(q0, q1)
        for i, ext in enumerate(traj.position_extrema):
            if ext.min < lo[i] - _LINE_TOLERANCE * scale or ext.max > hi[i] + _LINE_TOLERANCE * scale:
                raise TrajectoryError(
                    f"segment {index} runs past its end in joint {joint_names[i]!r} (the speeds "
                    f"{speeds[0]:.3g} -> {speeds[1]:.3g} rad/s cannot be reached within it)"
                )
    dev = _line_deviation(traj, q0, q1)
    if dev > _LINE_TOLERANCE * scale:
        raise TrajectoryError(
            f"segment {index} deviates {dev:.3g} rad from its straight line despite proportional "
            "limits (phase synchronization failed)"
        )
    return traj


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
