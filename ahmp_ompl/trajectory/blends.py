"""Corner blends: pass through the interior waypoints of a path without stopping.

Geometry. At a corner C between the unit directions ``u_in`` and ``u_out`` a blend starts at
``A = C - r u_in`` on the incoming segment and ends at ``B = C + r u_out`` on the outgoing one.
Passing at path speed ``v`` (rad/s, joint-space Euclidean), the parabolic blend (constant
acceleration ``v² (u_out - u_in) / (2 r)`` for ``T = 2 r / v``) traces the quadratic Bézier
curve of A, C, B: it stays in the triangle ACB, and its largest distance from the corner is
``r |u_out - u_in| / 4 = r sin(θ/2) / 2`` (θ the turning angle). The radius ``r`` is chosen
so that this ideal curve deviates half of ``blend_deviation``; Ruckig then solves the blend with
the jerk limits (``Synchronization.Time``, at least ``T`` long), and the measured deviation of
Ruckig's curve must stay within ``blend_deviation``.

Speed. ``v`` is the largest speed for which each joint's parabolic acceleration is at most half
its limit, its jerk ramps fit into a quarter of ``T``, no joint exceeds ``blend_velocity_fraction``
of its velocity limit, and the straight part on either side is long enough to reach ``v`` from
rest within its first half (so consecutive corners never demand a speed change that a straight
part cannot make). The straight parts between blends are solved as 1-D problems along their line
(proportional limits, ``Synchronization.Phase``): they stay exactly on the planner's path.

Checks and fallback. Each blend is sampled at the spacing of ``check_resolution`` (joint-space
step, from the blend's exact peak speeds) and at least at ``check_rate_hz``, against the position
limits, the deviation bound and ``state_valid`` (the planning checker, with its safety margins).
A curve that leaves the deviation bound or that Ruckig cannot solve is tried slower; one that
collides or leaves the position limits is tried with half the radius (it then hugs the corner
more closely); when neither works the corner stops exactly, as in ``exact`` mode, and its
:class:`CornerReport` says why. Without ``state_valid`` nothing can be checked, so every corner
stops.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import ruckig

from ahmp_ompl.errors import TrajectoryError

from .options import (
    _POSITION_TOLERANCE,
    FloatArray,
    Mode,
    StateValid,
    TrajectoryOptions,
)
from .segments import (
    _exact_segment,
    _peak_speeds,
    _reachable_velocity,
    _segment_check_times,
    _SegmentProblem,
    _solve,
)

logger = logging.getLogger(__name__)

# --- Named constants -----------------------------------------------------------------------------
#: A blend uses at most this fraction of each adjacent segment, so two blends on one segment
#: leave at least a fifth of it straight.
_BLEND_LENGTH_FRACTION = 0.4
#: The radius makes the ideal parabolic blend deviate this fraction of ``blend_deviation``; the
#: jerk-limited curve Ruckig solves may use the rest.
_BEZIER_DEVIATION_SHARE = 0.5
#: Fraction of each joint's acceleration limit used by the parabolic blend; Ruckig needs the rest
#: to ramp the acceleration up and down with finite jerk.
_BLEND_ACCEL_SHARE = 0.5
#: Factor on the speed when a blend leaves the deviation bound or Ruckig cannot solve it.
_SPEED_BACKOFF = 0.7
#: A blend Ruckig solves in more than this multiple of the ideal parabolic blend's duration
#: (``2 r / v``) is refused at that speed: its joints no longer move together and it bulges.
_NOMINAL_SLACK = 1.25
#: Speeds tried per radius before the radius is halved.
_SPEED_TRIES = 6
#: Radii tried (each half the previous) before the corner stops.
_RADIUS_TRIES = 4
#: Samples (besides the collision-check times) at which the deviation of a blend is measured.
_DEVIATION_SAMPLES = 32
#: Relative slack on the deviation bound (rounding in the sampled distances).
_DEVIATION_RTOL = 1e-6
#: Joint direction components below this are not turning (rad/rad).
_TURN_EPS = 1e-12
#: Corner speeds below this (rad/s) count as stopping.
_MIN_SPEED = 1e-6
#: A corner is planned again with the straight parts its neighbours' radii leave when its speed
#: cap rises by more than this factor (and the cap limited it).
_RECAP_GAIN = 1.05
#: Times a corner is slowed because an adjacent straight part cannot change speed in time,
#: before it stops.
_LINE_RETRIES = 3


@dataclass(frozen=True)
class CornerReport:
    """What the trajectory does at one interior waypoint of :attr:`Trajectory.waypoints`.

    Attributes:
        waypoint: index of the corner in ``Trajectory.waypoints``.
        blended: True when the trajectory passes the corner without stopping.
        speed: path speed through the corner (rad/s, joint-space Euclidean); 0 when it stops.
        radius: rad; the blend starts ``radius`` before the corner and ends ``radius`` after it
            (along the path); 0 when it stops.
        deviation: rad, largest measured joint-space distance of the blend from the path.
        turn_deg: angle between the incoming and the outgoing direction, in degrees.
        reason: why the corner stops (``None`` when blended).
    """

    waypoint: int
    blended: bool
    speed: float
    radius: float
    deviation: float
    turn_deg: float
    reason: str | None = None

    def shifted(self, offset: int) -> CornerReport:
        """The same report with the waypoint index moved by ``offset`` (joining legs)."""
        return CornerReport(self.waypoint + offset, self.blended, self.speed, self.radius,
                            self.deviation, self.turn_deg, self.reason)

    def describe(self) -> str:
        """One line for logs and summaries."""
        if self.blended:
            return (f"corner {self.waypoint} ({self.turn_deg:.0f} deg): blended at {self.speed:.3g} rad/s, "
                    f"radius {self.radius:.3g} rad, deviation {self.deviation:.3g} rad")
        return f"corner {self.waypoint} ({self.turn_deg:.0f} deg): stops: {self.reason}"


@dataclass
class _Corner:
    """Working state of one corner."""

    index: int
    point: FloatArray
    u_in: FloatArray
    u_out: FloatArray
    radius_max: float
    speed_cap: float
    radius: float = 0.0
    traj: ruckig.Trajectory | None = None
    speed: float = 0.0
    deviation: float = 0.0
    reason: str | None = None
    line_failures: int = 0

    @property
    def turn_deg(self) -> float:
        return math.degrees(math.acos(max(-1.0, min(1.0, float(self.u_in @ self.u_out)))))

    @property
    def start(self) -> FloatArray:
        return self.point - self.radius * self.u_in

    @property
    def end(self) -> FloatArray:
        return self.point + self.radius * self.u_out

    def report(self) -> CornerReport:
        blended = self.traj is not None
        return CornerReport(self.index, blended, self.speed if blended else 0.0,
                            self.radius if blended else 0.0, self.deviation if blended else 0.0,
                            self.turn_deg, None if blended else self.reason)


def _polyline_distance(points: FloatArray, a: FloatArray, c: FloatArray, b: FloatArray) -> FloatArray:
    """Distance of each point (T, dof) to the polyline a → c → b."""
    best = np.full(len(points), np.inf)
    for p0, p1 in ((a, c), (c, b)):
        d = p1 - p0
        dd = float(d @ d)
        rel = points - p0
        s = np.zeros(len(points)) if dd == 0.0 else np.clip(rel @ d / dd, 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(rel - s[:, None] * d, axis=1))
    return best


def _line_limits(u: FloatArray, lim: FloatArray) -> float:
    """The 1-D limit along unit direction ``u`` of per-joint limits ``lim``."""
    moving = np.abs(u) > _TURN_EPS
    return float(np.min(lim[moving] / np.abs(u[moving])))


def _speed_and_radius(corner: _Corner, vmax: FloatArray, amax: FloatArray, jmax: FloatArray,
                      fraction: float, speed: float = math.inf) -> tuple[float, float]:
    """The blend speed (at most ``speed``) and the smallest radius that allows it.

    The speed is the largest the corner's largest radius allows (each joint's parabolic
    acceleration ``v² Δu_i / (2 r)`` at most half its limit, its jerk ramps within a quarter of
    ``2 r / v``), no joint above ``fraction`` of its velocity limit; the radius is then the
    smallest with which that speed meets the same bounds (a short blend leaves the straight parts
    around it long, where the trajectory may go faster)."""
    peak = np.maximum(np.abs(corner.u_in), np.abs(corner.u_out))
    moving = peak > _TURN_EPS
    v = min(speed, corner.speed_cap, fraction * float(np.min(vmax[moving] / peak[moving])))
    du = np.abs(corner.u_out - corner.u_in)
    turning = du > _TURN_EPS
    if not turning.any():
        return v, corner.radius_max
    a_t, j_t, du_t, r_max = amax[turning], jmax[turning], du[turning], corner.radius_max
    v = min(v, float(np.min(np.sqrt(2.0 * r_max * _BLEND_ACCEL_SHARE * a_t / du_t))),
            float(np.min(np.cbrt(r_max * r_max * j_t / du_t))))
    need = np.maximum(v * v * du_t / (2.0 * _BLEND_ACCEL_SHARE * a_t), np.sqrt(v**3 * du_t / j_t))
    return v, min(r_max, float(need.max()))


def _check_blend(
    traj: ruckig.Trajectory,
    corner: _Corner,
    vmax: FloatArray,
    opts: TrajectoryOptions,
    plimits: tuple[FloatArray, FloatArray] | None,
    state_valid: StateValid,
    names: Sequence[str],
) -> tuple[str | None, str, float]:
    """(reason or None, kind of failure: "shape" | "collision", measured deviation)."""
    duration = float(traj.duration)
    speeds = _peak_speeds(traj, vmax)
    times = _segment_check_times(duration, speeds, opts.check_resolution)
    n_rate = math.ceil(duration * opts.check_rate_hz)
    if n_rate > len(times) + 1:
        times = np.linspace(0.0, duration, n_rate + 1)[1:-1]
    shape_times = np.linspace(0.0, duration, _DEVIATION_SAMPLES + 2)[1:-1]
    all_times = np.concatenate([shape_times, times])
    pos = np.array([traj.at_time(float(t))[0] for t in all_times]).reshape(len(all_times), -1)
    dev = float(_polyline_distance(pos, corner.start, corner.point, corner.end).max()) if len(pos) else 0.0
    if dev > opts.blend_deviation * (1.0 + _DEVIATION_RTOL):
        return f"the blend would leave the path by {dev:.3g} rad > blend_deviation {opts.blend_deviation:g}", "shape", dev
    if plimits is not None:
        lower, upper = plimits
        for i, ext in enumerate(traj.position_extrema):
            if ext.min < lower[i] - _POSITION_TOLERANCE or ext.max > upper[i] + _POSITION_TOLERANCE:
                return f"the blend leaves the position limits of joint {names[i]!r}", "collision", dev
    for t, q in zip(times, pos[len(shape_times):], strict=True):
        if not state_valid(q):
            return f"the blend is in collision at {t:.3g} s of its {duration:.3g} s", "collision", dev
    return None, "", dev


def _plan_corner(
    corner: _Corner,
    vmax: FloatArray,
    amax: FloatArray,
    jmax: FloatArray,
    opts: TrajectoryOptions,
    plimits: tuple[FloatArray, FloatArray] | None,
    state_valid: StateValid,
    names: Sequence[str],
) -> None:
    """Find a checked blend for the corner (sets ``traj``, ``speed``, ``radius``) or its reason."""
    corner.traj = None
    reason = ("an adjacent straight part cannot change speed in time" if corner.line_failures >= _LINE_RETRIES
              else "no speed > 0 is possible")
    for _ in range(_RADIUS_TRIES):
        v, _ = _speed_and_radius(corner, vmax, amax, jmax, opts.blend_velocity_fraction)
        collided = False
        for _ in range(_SPEED_TRIES):
            if v < _MIN_SPEED:
                corner.reason = reason
                return
            _, r_need = _speed_and_radius(corner, vmax, amax, jmax, opts.blend_velocity_fraction, v)
            for radius in dict.fromkeys((r_need, corner.radius_max)):  # the shortest blend first
                corner.radius = radius
                why, kind, traj, dev = _try_blend(corner, v, vmax, amax, jmax, opts, plimits, state_valid, names)
                if why is None:
                    corner.traj, corner.speed, corner.deviation = traj, v, dev
                    return
                reason = why
                if kind == "collision":
                    collided = True
                    break
            if collided:
                break
            v *= _SPEED_BACKOFF
        corner.radius_max = 0.5 * min(corner.radius, corner.radius_max)
    corner.reason = f"{reason} (tried radii down to {2.0 * corner.radius_max:.3g} rad)"


def _try_blend(
    corner: _Corner,
    v: float,
    vmax: FloatArray,
    amax: FloatArray,
    jmax: FloatArray,
    opts: TrajectoryOptions,
    plimits: tuple[FloatArray, FloatArray] | None,
    state_valid: StateValid,
    names: Sequence[str],
) -> tuple[str | None, str, ruckig.Trajectory | None, float]:
    """Solve and check the blend at speed ``v`` with the corner's current radius:
    (reason or None, kind of failure "shape" | "collision", trajectory, deviation)."""
    nominal = 2.0 * corner.radius / v
    problem = _SegmentProblem(
        corner.start, corner.end, v * corner.u_in, v * corner.u_out, vmax, amax, jmax,
        ruckig.Synchronization.Time, minimum_duration=nominal,
    )
    try:
        traj = _solve(problem, corner.index, names)
    except TrajectoryError as exc:
        return str(exc), "shape", None, 0.0
    if traj.duration > _NOMINAL_SLACK * nominal:
        return (f"the jerk-limited blend takes {traj.duration:.3g} s, over {_NOMINAL_SLACK:g}x the "
                f"{nominal:.3g} s of the ideal one"), "shape", None, 0.0
    why, kind, dev = _check_blend(traj, corner, vmax, opts, plimits, state_valid, names)
    return why, kind, traj, dev


def _set_reach_caps(corners: Sequence[_Corner], lengths: FloatArray, units: FloatArray, amax: FloatArray,
                    jmax: FloatArray, radii: Sequence[float], *, reset: bool = False) -> None:
    """Cap each corner's speed by what its adjacent straight parts (segment minus the blend radii
    at both ends) reach from rest: then a straight part can always make the speed change."""
    if reset:
        for cn in corners:
            cn.speed_cap = math.inf
    ends = [0.0, *radii, 0.0]
    for k in range(len(lengths)):
        straight = float(lengths[k]) - ends[k] - ends[k + 1]
        reach = float(_reachable_velocity(np.array(straight), np.array(_line_limits(units[k], amax)),
                                          np.array(_line_limits(units[k], jmax))))
        for c in (k, k + 1):
            if 1 <= c <= len(corners):
                corners[c - 1].speed_cap = min(corners[c - 1].speed_cap, reach)


def blend_corners(
    wps: FloatArray,
    vmax: FloatArray,
    amax: FloatArray,
    jmax: FloatArray,
    opts: TrajectoryOptions,
    plimits: tuple[FloatArray, FloatArray] | None,
    state_valid: StateValid | None,
    names: Sequence[str],
) -> tuple[list[ruckig.Trajectory], list[Mode], list[CornerReport]]:
    """Straight parts and checked corner blends through the waypoints (see the module docstring).

    Returns the Ruckig trajectories in time order, their modes (``"exact"``: a straight part on
    the path, ``"blend"``: a corner blend) and one :class:`CornerReport` per interior waypoint.
    """
    m = len(wps)
    deltas = np.diff(wps, axis=0)
    lengths = np.linalg.norm(deltas, axis=1)
    units = deltas / lengths[:, None]
    corners: list[_Corner] = []
    for c in range(1, m - 1):
        u_in, u_out = units[c - 1], units[c]
        half = 0.5 * float(np.linalg.norm(u_out - u_in))  # sin(θ/2)
        radius = _BLEND_LENGTH_FRACTION * min(float(lengths[c - 1]), float(lengths[c]))
        if half > 0.0:
            radius = min(radius, 2.0 * _BEZIER_DEVIATION_SHARE * opts.blend_deviation / half)
        corners.append(_Corner(c, wps[c], u_in, u_out, radius, math.inf))
    _set_reach_caps(corners, lengths, units, amax, jmax, [cn.radius_max for cn in corners])
    if state_valid is None:
        for cn in corners:
            cn.reason = (f"not checked: no state_valid given (a blend leaves the path by up to "
                         f"{opts.blend_deviation:g} rad)")
        dirty: set[int] = set()
    else:
        dirty = set(range(len(corners)))
    if dirty:  # the radii found are usually smaller than the largest: longer straight parts
        assert state_valid is not None
        for cn in corners:
            _plan_corner(cn, vmax, amax, jmax, opts, plimits, state_valid, names)
        old_caps = [cn.speed_cap for cn in corners]
        _set_reach_caps(corners, lengths, units, amax, jmax,
                        [cn.radius if cn.traj is not None else 0.0 for cn in corners], reset=True)
        dirty = {i for i, cn in enumerate(corners)
                 if cn.traj is not None and cn.speed_cap > _RECAP_GAIN * old_caps[i]
                 and cn.speed >= old_caps[i] * (1.0 - _DEVIATION_RTOL)}
    lines: list[ruckig.Trajectory] = []
    for _ in range(_LINE_RETRIES * len(corners) + 1):  # each round slows a corner or finishes
        for i in sorted(dirty):
            assert state_valid is not None
            _plan_corner(corners[i], vmax, amax, jmax, opts, plimits, state_valid, names)
        dirty = set()
        lines = []
        for k in range(m - 1):
            before = corners[k - 1] if k >= 1 else None
            after = corners[k] if k <= m - 3 else None
            q0 = before.end if before is not None and before.traj is not None else wps[k]
            q1 = after.start if after is not None and after.traj is not None else wps[k + 1]
            s0 = before.speed if before is not None and before.traj is not None else 0.0
            s1 = after.speed if after is not None and after.traj is not None else 0.0
            try:
                lines.append(_exact_segment(k, q0, q1, vmax, amax, jmax, names, (s0, s1)))
            except TrajectoryError as exc:
                ends = [cn for cn in (before, after) if cn is not None and cn.traj is not None]
                if not ends:
                    raise
                slow = max(ends, key=lambda cn: cn.speed)
                slow.line_failures += 1
                slow.speed_cap = _SPEED_BACKOFF * slow.speed if slow.line_failures < _LINE_RETRIES else 0.0
                dirty.add(slow.index - 1)
                logger.debug("corner %d slowed: %s", slow.index, exc)
        if not dirty:
            break
    else:
        raise TrajectoryError("internal error: corner blending did not converge")
    trajs: list[ruckig.Trajectory] = []
    modes: list[Mode] = []
    for k, line in enumerate(lines):
        if k >= 1 and corners[k - 1].traj is not None:
            trajs.append(corners[k - 1].traj)
            modes.append("blend")
        trajs.append(line)
        modes.append("exact")
    reports = [cn.report() for cn in corners]
    for rep in reports:
        logger.log(logging.DEBUG if rep.blended else logging.INFO, "%s", rep.describe())
    return trajs, modes, reports
