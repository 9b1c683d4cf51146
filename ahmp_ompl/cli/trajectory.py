"""The trajectory outputs of ``ahmp plan`` and ``ahmp demo``: Ruckig time parameterization of the
planned legs, the JointTrajectory JSON / ROS 2 bag / CSV / plot files, and the 1 kHz ``--verify``
check with the other collision backend.

The JSON and the bag hold one ``trajectory_msgs/msg/JointTrajectory`` with the same fields and
values: by default its points are the waypoints (segment ends and Ruckig phase boundaries, which a
quintic-interpolating controller follows exactly), with ``--rate HZ`` uniform samples.

A :class:`TrajectoryRequest` says what to produce; it is built from the command line
(:func:`request_from_args`, every flag checked before planning) or directly (``ahmp demo``).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, TextIO

from ..errors import InputError, LimitsError
from .common import (
    CSV_SUFFIXES,
    JSON_SUFFIXES,
    PLOT_SUFFIXES,
    STDOUT,
    PathArg,
    PathKind,
    atomic_write,
    floats,
)
from .facts import DEFAULT_ACCEL_TIME_S, DEFAULT_JERK_TIME_S, TRAJECTORY_MODES

if TYPE_CHECKING:  # imported where a command runs: `ahmp --help` and the parser load none of these
    import numpy as np

    from ..collision import CollisionChecker
    from ..robot import RobotModel
    from ..space import PlanningContext
    from ..trajectory import (
        PlotMarkers,
        Trajectory,
        TrajectoryOptions,
        VerificationReport,
    )

#: The trajectory mode without ``--mode``: pass through the waypoints where checked blends exist.
DEFAULT_MODE = "blend"
#: Refused corners whose reasons are printed (the summary JSON lists them all).
PRINTED_REASONS = 3
#: Rate (Hz) at which ``--verify`` samples the trajectory.
VERIFY_RATE_HZ = 1000.0
#: Rate (Hz) of the CSV file and of the plotted curves when ``--rate`` is not given.
SAMPLE_RATE_HZ = 100.0

#: The path arguments of the trajectory flags.
TRAJECTORY_PATHS = (
    PathArg("trajectory", "--trajectory", PathKind.OUTPUT_FILE, suffixes=JSON_SUFFIXES),
    PathArg("csv", "--csv", PathKind.OUTPUT_FILE, suffixes=CSV_SUFFIXES),
    PathArg("plot", "--plot", PathKind.OUTPUT_FILE, suffixes=PLOT_SUFFIXES),
    PathArg("rosbag", "--rosbag", PathKind.OUTPUT_DIR),
)


@dataclass(frozen=True)
class TrajectoryRequest:
    """What to make of a solved path.

    Attributes:
        options: the time parameterization (mode, limits).
        trajectory: JointTrajectory JSON file to write, or ``None``.
        rosbag: ROS 2 bag directory to write (must not exist), or ``None``.
        rate_hz: points of the JSON and the bag uniform at this rate (Hz); ``None``: waypoints.
        frame_id: ``header.frame_id`` of the message (empty: the robot's root link).
        csv: sampled CSV file to write, or ``None``.
        plot: plot file to write (format from the extension), or ``None``.
        verify: verify at :data:`VERIFY_RATE_HZ` with the other collision backend.
        label: the legend of the plot.
        report_to_stderr: print the summary lines on stderr (stdout carries JSON).
        limits_source: where the acceleration and jerk limits came from (printed).
    """

    options: TrajectoryOptions
    trajectory: str | None = None
    rosbag: str | None = None
    rate_hz: float | None = None
    frame_id: str = ""
    csv: str | None = None
    plot: str | None = None
    verify: bool = False
    label: str = "path"
    report_to_stderr: bool = False
    limits_source: str = ""

    @property
    def stream(self) -> TextIO:
        """Where the summary lines go."""
        return sys.stderr if self.report_to_stderr else sys.stdout


def add_trajectory_args(p: argparse.ArgumentParser) -> None:
    """The trajectory flags of ``ahmp plan`` (``--trajectory``, ``--mode``, ``--verify``...)."""
    t = p.add_argument_group(
        "trajectory",
        "Ruckig time parameterization of the path (velocity limits from the URDF); through a goal "
        "sequence the trajectory stops at each goal",
    )
    t.add_argument(
        "--trajectory",
        metavar="OUT.json",
        help="write the trajectory as JSON mirroring ROS 2 trajectory_msgs/msg/JointTrajectory field for "
        "field (header, joint_names, points with time_from_start {sec, nanosec}); see docs/guide.md",
    )
    t.add_argument(
        "--rosbag",
        metavar="OUT",
        help="write the JointTrajectory to a new ROS 2 bag directory OUT, topic /joint_trajectory "
        "(needs the rosbags package: pip install 'ahmp_ompl[ros]')",
    )
    t.add_argument(
        "--mode",
        choices=TRAJECTORY_MODES,
        help="blend (default): pass through the waypoints without stopping, each corner cut by a "
        "jerk-limited blend at most 0.1 rad off the path and collision-checked (with the safety margins) at "
        "1 kHz, stopping exactly where no blend passes the check (why: in the summary, and at -v); "
        "exact: stop at every waypoint, stay on the path",
    )
    t.add_argument(
        "--rate", type=float, metavar="HZ",
        help="points of the JSON/bag sampled uniformly at HZ (default: the waypoints, i.e. segment ends and "
        "Ruckig phase boundaries, which a quintic-interpolating controller follows exactly); also the CSV's "
        "rate (default 100)",
    )
    t.add_argument("--plot", metavar="OUT.png", help="plot positions, velocities and accelerations per joint "
                   "over time, with the joint limits and the goals marked")
    t.add_argument("--csv", metavar="OUT.csv", help="write the trajectory sampled at --rate (default 100 Hz) as CSV")
    t.add_argument(
        "--verify",
        action="store_true",
        help="verify at 1 kHz (limits, endpoints, stops, collisions with the other backend); exit 1 on failure",
    )
    t.add_argument("--accel", metavar="A|A1,A2,..", help="acceleration limit(s), rad/s^2 or m/s^2 (default: "
                   "<urdf stem>_joint_limits.yaml where it lists the joint, else the URDF velocity limit / "
                   f"{DEFAULT_ACCEL_TIME_S:g} s)")
    t.add_argument("--jerk", metavar="J|J1,J2,..", help="jerk limit(s), rad/s^3 or m/s^3 (default: the joint limits "
                   f"file, else the acceleration limit / {DEFAULT_JERK_TIME_S:g} s)")


def trajectory_limits(robot: RobotModel) -> tuple[tuple[float, ...], tuple[float, ...], str]:
    """Per-planning-joint ``(max_acceleration, max_jerk, source)`` for the trajectory step.

    A joint listed in ``<urdf stem>_joint_limits.yaml`` gets the file's limits; every other joint
    reaches its URDF velocity limit from rest in :data:`DEFAULT_ACCEL_TIME_S` and its acceleration
    limit in :data:`DEFAULT_JERK_TIME_S`. ``source`` says where the limits came from, for output.
    """
    from ..joint_limits import joint_limits_file, read_joint_limits
    from ..trajectory.options import DEFAULT_ACCEL_TIME_S, DEFAULT_JERK_TIME_S

    vmax = [float(v) for v in robot.velocity_limits]
    acc = [v / DEFAULT_ACCEL_TIME_S for v in vmax]
    jerk = [a / DEFAULT_JERK_TIME_S for a in acc]
    derived = (f"URDF velocity limits (velocity / {DEFAULT_ACCEL_TIME_S:g} s, acceleration / "
               f"{DEFAULT_JERK_TIME_S:g} s)")
    path = joint_limits_file(robot.urdf_path)
    if path is None:
        return tuple(acc), tuple(jerk), derived
    table = read_joint_limits(path)
    listed = 0
    for i, name in enumerate(robot.joint_names):
        entry = table.get(name, {})
        listed += bool(entry)
        if "max_acceleration" in entry:
            acc[i] = entry["max_acceleration"]
            if "max_jerk" not in entry:
                jerk[i] = acc[i] / DEFAULT_JERK_TIME_S
        if "max_jerk" in entry:
            jerk[i] = entry["max_jerk"]
    source = path.name if listed == len(vmax) else f"{path.name} ({listed} joints), else {derived}"
    return tuple(acc), tuple(jerk), source


def check_velocity_limits(robot: RobotModel) -> None:
    """Raise :class:`LimitsError` naming the first planning joint without a positive velocity limit."""
    import numpy as np

    vlim = np.asarray(robot.velocity_limits, dtype=float)
    bad = [(n, float(v)) for n, v in zip(robot.joint_names, vlim, strict=True) if not (math.isfinite(v) and v > 0)]
    if not bad:
        return
    name, value = bad[0]
    what = "no velocity limit (<limit velocity> missing or 0)" if math.isnan(value) else f"velocity limit {value}"
    others = f"; also: {', '.join(n for n, _ in bad[1:])}" if len(bad) > 1 else ""
    raise LimitsError(
        f"joint {name!r} has {what} in {robot.urdf_path.name}; a trajectory needs a velocity "
        f"limit > 0 for every planning joint{others}"
    )


def _limit_values(robot: RobotModel, text: str | None, flag: str) -> float | tuple[float, ...] | None:
    if text is None:
        return None
    vals = floats(text, flag)
    if vals.size == 1:
        return float(vals[0])
    if vals.size != robot.dof:
        raise InputError(
            f"{flag} needs 1 value or {robot.dof} (one per planning joint: "
            f"{', '.join(robot.joint_names)}), got {vals.size}"
        )
    return tuple(float(v) for v in vals)


def request_from_args(robot: RobotModel, args: argparse.Namespace) -> TrajectoryRequest | None:
    """The request of the trajectory flags, ``None`` when no trajectory output is asked for.

    Checks the flags and the URDF velocity limits (exit 2, naming the joint) before planning.
    """
    from ..trajectory import TrajectoryOptions, rosbags_available
    from ..trajectory.ros import INSTALL_HINT

    wanted = bool(args.trajectory or args.rosbag or args.plot or args.csv or args.verify)
    tuning = {"--mode": args.mode, "--rate": args.rate, "--accel": args.accel, "--jerk": args.jerk}
    if not wanted:  # a team file's trajectory settings wait for a run that asks for a trajectory
        file_keys: frozenset[str] = getattr(args, "config_keys", frozenset())
        given = [flag for flag, value in tuning.items() if value is not None and flag[2:] not in file_keys]
        if given:
            raise InputError(f"{', '.join(given)} need(s) --trajectory, --rosbag, --csv, --plot or --verify")
        return None
    if args.rosbag and not rosbags_available():
        raise InputError(f"--rosbag needs the rosbags package, which is not installed: {INSTALL_HINT}")
    if args.rosbag and Path(args.rosbag).expanduser().exists():
        raise InputError(f"--rosbag {args.rosbag} exists; a ROS 2 bag is written to a new directory "
                         "(remove it or choose another name)")
    check_velocity_limits(robot)
    kwargs: dict[str, Any] = {"mode": args.mode or DEFAULT_MODE}
    if args.rate is not None:
        if not (math.isfinite(args.rate) and args.rate > 0):
            raise InputError(f"--rate must be a positive number of Hz, got {args.rate}")
        kwargs["control_rate_hz"] = args.rate
    acc, jerk, source = trajectory_limits(robot)
    for key, flag, text, default in (("max_acceleration", "--accel", args.accel, acc),
                                     ("max_jerk", "--jerk", args.jerk, jerk)):
        limit = _limit_values(robot, text, flag)
        kwargs[key] = default if limit is None else limit
    if args.accel is not None or args.jerk is not None:
        source = "--accel/--jerk" if args.accel is not None and args.jerk is not None else f"flags, else {source}"
    return TrajectoryRequest(
        options=TrajectoryOptions(**kwargs),
        trajectory=args.trajectory,
        rosbag=args.rosbag,
        rate_hz=args.rate,
        csv=args.csv,
        plot=args.plot,
        verify=bool(args.verify),
        label=f"{args.planner} ({kwargs['mode']})",
        report_to_stderr=args.json == STDOUT,
        limits_source=source,
    )


def other_backend_checker(ctx: PlanningContext) -> CollisionChecker:
    """A checker of the same robot and scene with the other collision backend, the exact geometry
    (no safety margins) and every non-adjacent self pair enabled, for ``--verify``."""
    from ..collision import CollisionChecker

    other: Literal["coal", "fcl"] = "fcl" if ctx.checker.backend == "coal" else "coal"
    return CollisionChecker(ctx.robot, ctx.scene, ctx.checker.options.verifier(other), reference=ctx.checker.reference)


def _parameterize(ctx: PlanningContext, legs: Sequence[np.ndarray], opts: TrajectoryOptions) -> list[Trajectory]:
    """One rest-to-rest trajectory per leg (valid states checked with the planning checker).

    Blends are checked at most the context's certified motion step apart (as planned motions are),
    so the margins that certify a planned motion certify the blend between two checked samples."""
    from ..trajectory import time_parameterize

    robot, checker = ctx.robot, ctx.checker
    names, limits = list(robot.joint_names), (robot.lower, robot.upper)
    if ctx.motion_step < opts.check_resolution:
        opts = replace(opts, check_resolution=ctx.motion_step)

    def valid(q: np.ndarray) -> bool:
        return not checker.in_collision(q)

    return [
        time_parameterize(leg, names, robot.velocity_limits, opts, position_limits=limits, state_valid=valid)
        for leg in legs
    ]


def _markers(ctx: PlanningContext, legs: Sequence[np.ndarray], stop_times: Sequence[float],
             opts: TrajectoryOptions) -> PlotMarkers:
    """The limits and goals drawn on the plot."""
    import numpy as np

    from ..trajectory import PlotMarkers
    from ..trajectory.options import default_limits

    robot = ctx.robot
    units = ["m" if robot.joints[n].type == "prismatic" else "rad" for n in robot.joint_names]
    acc, _ = default_limits(robot.velocity_limits, opts, robot.joint_names)
    return PlotMarkers(
        position_limits=(robot.lower, robot.upper),
        velocity_limits=np.asarray(robot.velocity_limits, dtype=float) * opts.velocity_scale,
        acceleration_limits=np.asarray(acc, dtype=float),
        goals=[(t, leg[-1]) for t, leg in zip(stop_times, legs, strict=True)],
        units=units,
    )


def _write_files(ctx: PlanningContext, traj: Trajectory, request: TrajectoryRequest, markers: PlotMarkers) -> None:
    from ..trajectory import plot_trajectories, write_rosbag

    rate = request.rate_hz
    frame = request.frame_id or (ctx.robot.link_names[0] if ctx.robot.link_names else "")
    csv_rate = rate if rate is not None else SAMPLE_RATE_HZ
    for target, write in (
        (request.trajectory, lambda f: traj.save_json(f, rate, frame_id=frame)),
        (request.csv, lambda f: traj.save_csv(f, csv_rate)),
        (request.plot, lambda f: plot_trajectories({request.label: traj}, f, markers=markers)),
    ):
        if target:
            atomic_write(target, write)
    if request.rosbag:
        try:
            write_rosbag(request.rosbag, traj.to_joint_trajectory_dict(rate, frame_id=frame))
        except OSError as exc:
            raise InputError(f"cannot write ROS 2 bag {request.rosbag}: {exc.strerror or exc}") from exc


def _corner_text(traj: Trajectory) -> str:
    """"9/9 corners blended, no stop between goals" or "7/9 corners blended, 2 stops"."""
    n, stops = len(traj.corners), traj.n_stops
    if n == 0:
        return "no corners"
    return f"{n - stops}/{n} corners blended, " + ("no stop between goals" if stops == 0 else
                                                    f"{stops} stop{'s' if stops > 1 else ''} between goals")


def _verify(
    ctx: PlanningContext, traj: Trajectory, legs: Sequence[np.ndarray], stop_times: Sequence[float],
    opts: TrajectoryOptions,
) -> tuple[VerificationReport, str]:
    """The 1 kHz verification with the other backend; returns the report and its backend."""
    from ..trajectory import verify_trajectory
    from ..trajectory.options import default_limits

    other = other_backend_checker(ctx)
    robot = ctx.robot
    acc, jerk = default_limits(robot.velocity_limits, opts, robot.joint_names)
    report = verify_trajectory(
        traj,
        velocity_limits=robot.velocity_limits,
        acceleration_limits=acc,
        jerk_limits=jerk,
        position_limits=(robot.lower, robot.upper),
        path_start=legs[0][0],
        path_end=legs[-1][-1],
        state_valid=lambda q: not other.in_collision(q),
        rate_hz=VERIFY_RATE_HZ,
        stops=[(t, leg[-1]) for t, leg in zip(stop_times[:-1], legs[:-1], strict=True)],
    )
    return report, other.backend


def _verification_summary(report: VerificationReport, backend: str) -> dict[str, Any]:
    return {
        "backend": backend,
        "rate_hz": VERIFY_RATE_HZ,
        "n_samples": report.n_samples,
        "max_velocity_ratio": report.max_velocity_ratio,
        "max_acceleration_ratio": report.max_acceleration_ratio,
        "max_jerk_ratio": report.max_jerk_ratio,
        "endpoint_error": report.endpoint_error,
        "n_colliding_samples": report.n_colliding_samples,
        "n_position_violations": report.n_position_violations,
        "first_failure": report.first_failure,
    }


def write_trajectory(
    ctx: PlanningContext, path: np.ndarray | Sequence[np.ndarray], request: TrajectoryRequest
) -> dict[str, Any]:
    """Time-parameterize a solved path, write the requested files; returns the JSON summary.

    ``path`` is one (N, dof) path or the paths of the legs of a goal sequence: each leg is
    parameterized on its own (starting and ending at rest) and the legs are joined, so the
    trajectory stops at every goal. With ``verify`` the result is checked at 1 kHz against the
    limits, the endpoints, the stops and the other collision backend; the summary's ``verified``
    is then True or False (None without it). When that check finds collisions in a blended
    trajectory, the legs are parameterized again in ``exact`` mode (on the planned path) and
    checked again; the summary's ``fallback`` says why (None otherwise).
    """
    import numpy as np

    from ..trajectory import concatenate_trajectories

    opts = request.options
    one = isinstance(path, np.ndarray) and path.ndim == 2
    legs = [np.asarray(path, dtype=float)] if one else [np.asarray(p, dtype=float) for p in path]
    t0 = time.perf_counter()
    parts = _parameterize(ctx, legs, opts)
    traj = concatenate_trajectories(parts)
    compute = time.perf_counter() - t0
    stop_times = [float(t) for t in np.cumsum([part.duration for part in parts])]
    fallback = None
    verified: tuple[VerificationReport, str] | None = None
    if request.verify:
        verified = _verify(ctx, traj, legs, stop_times, opts)
        report, backend = verified
        if not report.ok and report.n_colliding_samples and "blend" in traj.mode_used:
            # the blends were checked with the planning checker; the other backend disagrees:
            # stop at every waypoint (the planned path, which both backends cleared) instead
            fallback = (f"the blends failed the {VERIFY_RATE_HZ:.0f} Hz check with {backend} "
                        f"({report.first_failure}); stopping at every waypoint instead")
            opts = replace(opts, mode="exact")
            t0 = time.perf_counter()
            parts = _parameterize(ctx, legs, opts)
            traj = concatenate_trajectories(parts)
            compute += time.perf_counter() - t0
            stop_times = [float(t) for t in np.cumsum([part.duration for part in parts])]
            verified = _verify(ctx, traj, legs, stop_times, opts)
    n_points = len(traj.point_times(request.rate_hz))
    summary: dict[str, Any] = {
        "file": request.trajectory, "rosbag": request.rosbag, "csv": request.csv, "plot": request.plot,
        "mode": opts.mode, "rate_hz": request.rate_hz, "points": n_points, "duration_s": traj.duration,
        "compute_time_s": compute,
        "segments": len(traj.segments), "blended_segments": traj.mode_used.count("blend"),
        "corners": len(traj.corners), "blended_corners": len(traj.corners) - traj.n_stops,
        "stops": [{"waypoint": c.waypoint, "turn_deg": c.turn_deg, "reason": c.reason}
                  for c in traj.corners if not c.blended],
        "limits_source": request.limits_source,
        "stop_times_s": stop_times, "max_acceleration": opts.max_acceleration, "max_jerk": opts.max_jerk,
        "verified": None, "fallback": fallback,
    }
    _write_files(ctx, traj, request, _markers(ctx, legs, stop_times, opts))
    points = f"{n_points} points at {request.rate_hz:g} Hz" if request.rate_hz else f"{n_points} waypoints"
    files = (("->", request.trajectory), ("bag", request.rosbag), ("csv", request.csv), ("plot", request.plot))
    print(
        f"trajectory ({opts.mode}): {traj.duration:.3f} s through {len(legs)} goal(s), "
        f"{_corner_text(traj)}, {points}, computed in {compute * 1e3:.1f} ms"
        + "".join(f"; {label} {f}" for label, f in files if f),
        file=request.stream,
    )
    if fallback is not None:
        print(f"  {fallback}", file=request.stream)
    if request.limits_source:
        print(f"  limits: velocity from the URDF, acceleration and jerk from {request.limits_source}",
              file=request.stream)
    refused = [c for c in traj.corners if not c.blended and opts.mode == "blend"]
    for c in refused[:PRINTED_REASONS]:
        print(f"  stops at waypoint {c.waypoint} ({c.turn_deg:.0f} deg turn): {c.reason}", file=request.stream)
    if len(refused) > PRINTED_REASONS:
        print(f"  ... and {len(refused) - PRINTED_REASONS} more stops (all in the JSON summary's 'stops', "
              "and at -v)", file=request.stream)
    if verified is not None:
        report, backend = verified
        summary["verified"] = report.ok
        summary["verification"] = _verification_summary(report, backend)
        verdict = "ok" if report.ok else f"FAILED ({report.first_failure})"
        print(
            f"verify ({VERIFY_RATE_HZ:.0f} Hz, {backend}): {verdict}: {report.n_samples} samples, peak "
            f"velocity/acceleration/jerk {report.max_velocity_ratio:.3f}/{report.max_acceleration_ratio:.3f}/"
            f"{report.max_jerk_ratio:.3f} of the limits, endpoint error {report.endpoint_error:.1e}, "
            f"{report.n_colliding_samples} colliding, {report.n_position_violations} outside the limits",
            file=request.stream,
        )
    return summary


__all__ = [
    "DEFAULT_MODE",
    "TRAJECTORY_PATHS",
    "SAMPLE_RATE_HZ",
    "VERIFY_RATE_HZ",
    "TrajectoryRequest",
    "add_trajectory_args",
    "check_velocity_limits",
    "other_backend_checker",
    "request_from_args",
    "trajectory_limits",
    "write_trajectory",
]
