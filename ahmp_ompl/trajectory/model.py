"""The time-parameterized joint trajectory: Ruckig segments, exact sampling, JSON/CSV export, joining legs."""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import ruckig
from numpy.typing import ArrayLike

from ahmp_ompl.errors import OptionsError, TrajectoryError

from .blends import CornerReport
from .options import _JOIN_TOLERANCE, FloatArray, Mode

#: Nanoseconds per second (``builtin_interfaces`` times are {sec, nanosec}).
NANOSECONDS = 1_000_000_000
#: Waypoint times closer than this (s) are merged: Ruckig profiles have zero-length phases, and a
#: controller needs strictly increasing times (1 µs moves a joint by at most 1e-6 x its speed).
WAYPOINT_MERGE_S = 1e-6


def ros_duration(t: float) -> dict[str, int]:
    """A time in s as ``builtin_interfaces/msg/Duration`` {sec, nanosec} (rounded to 1 ns)."""
    ns = round(t * NANOSECONDS)
    return {"sec": int(ns // NANOSECONDS), "nanosec": int(ns % NANOSECONDS)}


def duration_seconds(d: Mapping[str, int]) -> float:
    """A ``builtin_interfaces`` Duration or Time {sec, nanosec} in s."""
    return float(d["sec"]) + float(d["nanosec"]) / NANOSECONDS


def _phase_boundaries(seg: TrajectorySegment, rate_hz: float) -> list[float]:
    """Times within a segment (from its start) where a joint's Ruckig phase changes."""
    profiles = seg.ruckig_trajectory.profiles
    duration = seg.duration
    if len(profiles) != 1 or any(p.brake.duration > 0.0 or p.accel.duration > 0.0 for p in profiles[0]):
        n = max(1, math.ceil(duration * rate_hz))
        return [duration * k / n for k in range(1, n)]
    out: list[float] = []
    for prof in profiles[0]:
        out.extend(float(t) for t in np.cumsum(prof.t)[:-1])
    return [t for t in out if 0.0 < t < duration]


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
        *,
        corners: Sequence[CornerReport] = (),
    ) -> None:
        self._joint_names = tuple(joint_names)
        self._waypoints = np.array(waypoints, dtype=float)
        self._waypoints.setflags(write=False)
        self._segments = tuple(segments)
        self._starts = np.array([s.start_time for s in self._segments], dtype=float)
        self._duration = self._segments[-1].end_time if self._segments else 0.0
        self._rate = float(control_rate_hz)
        self._corners = tuple(corners)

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
        """Mode of each segment: ``"blend"`` (a corner blend, off the path by at most
        ``blend_deviation``) or ``"exact"`` (straight, on the path)."""
        return tuple(s.mode for s in self._segments)

    @property
    def corners(self) -> tuple[CornerReport, ...]:
        """One report per interior waypoint: blended (speed, radius, deviation) or why it stops.

        The junctions of :func:`concatenate_trajectories` (the goals of a sequence) are not
        corners: the trajectory stops there on purpose."""
        return self._corners

    @property
    def n_stops(self) -> int:
        """Interior waypoints at which the trajectory stops (not counting joined goals)."""
        return sum(not c.blended for c in self._corners)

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

    def waypoint_times(self) -> FloatArray:
        """Times (s) of the exported waypoints: 0, every segment end, and inside each segment the
        boundaries of its Ruckig profile's phases (where a joint's jerk changes).

        Within a phase the jerk is constant, so each joint's position is a cubic in time; a quintic
        spline through the waypoints' positions, velocities and accelerations (what a controller
        such as ros2_control's ``joint_trajectory_controller`` does with such points) therefore
        reproduces this trajectory exactly, blended segments included. Boundaries closer than
        :data:`WAYPOINT_MERGE_S` are merged. A segment whose profile has a braking or
        pre-acceleration part (never produced for states within the limits) is sampled at the
        control rate instead.
        """
        times: list[float] = [0.0]
        for seg in self._segments:
            times.extend(seg.start_time + t for t in _phase_boundaries(seg, self._rate))
            times.append(seg.end_time)
        arr = np.unique(np.clip(np.asarray(times, dtype=float), 0.0, self._duration))
        keep = np.concatenate(([True], np.diff(arr) > WAYPOINT_MERGE_S))
        out = arr[keep]
        out[-1] = self._duration  # a merged last boundary still ends at the exact final time
        return out

    def point_times(self, rate_hz: float | None = None) -> FloatArray:
        """Times of the exported points: :meth:`waypoint_times` (``None``) or uniform at ``rate_hz``."""
        return self.waypoint_times() if rate_hz is None else self.uniform_times(rate_hz)

    def to_joint_trajectory_dict(
        self, rate_hz: float | None = None, *, frame_id: str = "", stamp_ns: int = 0
    ) -> dict[str, Any]:
        """ROS 2 ``trajectory_msgs/msg/JointTrajectory`` as a dict, field for field.

        ``header`` (``stamp`` as ``builtin_interfaces/Time`` {sec, nanosec}: 0 asks a controller
        to start at once; ``frame_id``), ``joint_names``, and ``points`` with ``positions``,
        ``velocities``, ``accelerations`` (rad or m, per s, per s²), ``effort`` (empty) and
        ``time_from_start`` as ``builtin_interfaces/Duration`` {sec, nanosec}. The points are the
        waypoints (:meth:`waypoint_times`) by default, or uniform samples at ``rate_hz`` (Hz).
        """
        times = self.point_times(rate_hz)
        pos, vel, acc = self.sample_times(times)
        points = [
            {
                "positions": p.tolist(),
                "velocities": v.tolist(),
                "accelerations": a.tolist(),
                "effort": [],
                "time_from_start": ros_duration(float(t)),
            }
            for t, p, v, a in zip(times, pos, vel, acc, strict=True)
        ]
        stamp = {"sec": int(stamp_ns // NANOSECONDS), "nanosec": int(stamp_ns % NANOSECONDS)}
        return {
            "header": {"stamp": stamp, "frame_id": str(frame_id)},
            "joint_names": list(self._joint_names),
            "points": points,
        }

    def save_json(
        self, path: str | Path, rate_hz: float | None = None, *, frame_id: str = ""
    ) -> Path:
        """Write :meth:`to_joint_trajectory_dict` as JSON; returns the path."""
        out = Path(path)
        doc = self.to_joint_trajectory_dict(rate_hz, frame_id=frame_id)
        out.write_text(json.dumps(doc, indent=1))
        return out

    def save_csv(self, path: str | Path, rate_hz: float | None = None) -> Path:
        """Write a CSV with header ``time,pos_<j>...,vel_<j>...,acc_<j>...`` sampled at
        ``rate_hz`` (default: the control rate); returns the path."""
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
            f"segments={len(self._segments)}, corners blended "
            f"{len(self._corners) - self.n_stops}/{len(self._corners)})"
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
    corners: list[CornerReport] = []
    offset = 0.0
    n_wps = 0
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
        corners.extend(c.shifted(n_wps) for c in tr.corners)
        n_wps += len(tr.waypoints) - 1
        for seg in tr.segments:
            segments.append(
                TrajectorySegment(
                    len(segments), offset + seg.start_time, seg.ruckig_trajectory, seg.mode
                )
            )
        offset += tr.duration
    return Trajectory(names, np.vstack(waypoints), segments, items[0].control_rate_hz, corners=corners)
