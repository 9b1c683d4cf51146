"""The trajectory outputs of ``ahmp plan`` and ``ahmp demo``: Ruckig time parameterization of the
planned legs, the JSON / CSV / plot files, and the 1 kHz ``--verify`` check with the other
collision backend.

A :class:`TrajectoryRequest` says what to produce; it is built from the command line
(:func:`request_from_args`, every flag checked before planning) or directly (``ahmp demo``).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal, TextIO

import numpy as np

from ..collision import CollisionChecker
from ..errors import InputError, LimitsError
from ..joint_limits import robot_limits
from ..robot import RobotModel
from ..space import PlanningContext
from ..trajectory import (
    Trajectory,
    TrajectoryOptions,
    VerificationReport,
    concatenate_trajectories,
    plot_trajectories,
    time_parameterize,
    verify_trajectory,
)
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

#: Rate (Hz) at which ``--verify`` samples the trajectory.
VERIFY_RATE_HZ = 1000.0

#: The path arguments of the trajectory flags.
TRAJECTORY_PATHS = (
    PathArg("trajectory", "--trajectory", PathKind.OUTPUT_FILE, suffixes=JSON_SUFFIXES),
    PathArg("csv", "--csv", PathKind.OUTPUT_FILE, suffixes=CSV_SUFFIXES),
    PathArg("plot", "--plot", PathKind.OUTPUT_FILE, suffixes=PLOT_SUFFIXES),
)


@dataclass(frozen=True)
class TrajectoryRequest:
    """What to make of a solved path.

    Attributes:
        options: the time parameterization (mode, rate, limits).
        trajectory: JointTrajectory JSON file to write, or ``None``.
        csv: sampled CSV file to write, or ``None``.
        plot: plot file to write (format from the extension), or ``None``.
        verify: verify at :data:`VERIFY_RATE_HZ` with the other collision backend.
        label: the legend of the plot.
        report_to_stderr: print the summary lines on stderr (stdout carries JSON).
    """

    options: TrajectoryOptions
    trajectory: str | None = None
    csv: str | None = None
    plot: str | None = None
    verify: bool = False
    label: str = "path"
    report_to_stderr: bool = False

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
        help="write the trajectory as JSON shaped like ROS trajectory_msgs/JointTrajectory",
    )
    t.add_argument(
        "--mode",
        choices=("exact", "blend"),
        help="exact: stop at every waypoint, stay on the path (default); blend: pass through "
        "waypoints where the collision-checked result allows it",
    )
    t.add_argument("--rate", type=float, metavar="HZ", help="sampling rate of the exported points (default 100)")
    t.add_argument("--plot", metavar="OUT.png", help="plot positions and velocities per joint over time")
    t.add_argument("--csv", metavar="OUT.csv", help="write the sampled trajectory as CSV")
    t.add_argument(
        "--verify",
        action="store_true",
        help="verify at 1 kHz (limits, endpoints, stops, collisions with the other backend); exit 1 on failure",
    )
    t.add_argument("--accel", metavar="A|A1,A2,..", help="acceleration limit(s), rad/s^2 or m/s^2 (default: <urdf stem>_joint_limits.yaml where it lists the joint, else 1)")
    t.add_argument("--jerk", metavar="J|J1,J2,..", help="jerk limit(s), rad/s^3 or m/s^3 (default: the joint limits file, else 5)")


def check_velocity_limits(robot: RobotModel) -> None:
    """Raise :class:`LimitsError` naming the first planning joint without a positive velocity limit."""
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
    wanted = bool(args.trajectory or args.plot or args.csv or args.verify)
    tuning = {"--mode": args.mode, "--rate": args.rate, "--accel": args.accel, "--jerk": args.jerk}
    if not wanted:
        given = [flag for flag, value in tuning.items() if value is not None]
        if given:
            raise InputError(f"{', '.join(given)} need(s) --trajectory, --csv, --plot or --verify")
        return None
    check_velocity_limits(robot)
    kwargs: dict[str, Any] = {"mode": args.mode or "exact"}
    if args.rate is not None:
        kwargs["control_rate_hz"] = args.rate
    from_file = robot_limits(robot, TrajectoryOptions.max_acceleration, TrajectoryOptions.max_jerk)  # type: ignore[arg-type]
    for n, (key, flag, text) in enumerate((("max_acceleration", "--accel", args.accel), ("max_jerk", "--jerk", args.jerk))):
        limit = _limit_values(robot, text, flag)
        if limit is not None:
            kwargs[key] = limit
        elif from_file is not None:  # <urdf stem>_joint_limits.yaml (the whole-body UVMS's vehicle limits)
            kwargs[key] = from_file[n]
    return TrajectoryRequest(
        options=TrajectoryOptions(**kwargs),
        trajectory=args.trajectory,
        csv=args.csv,
        plot=args.plot,
        verify=bool(args.verify),
        label=f"{args.planner} ({kwargs['mode']})",
        report_to_stderr=args.json == STDOUT,
    )


def other_backend_checker(ctx: PlanningContext) -> CollisionChecker:
    """A checker of the same robot and scene with the other collision backend, the exact geometry
    (no safety margins) and every non-adjacent self pair enabled, for ``--verify``."""
    other: Literal["coal", "fcl"] = "fcl" if ctx.checker.backend == "coal" else "coal"
    return CollisionChecker(ctx.robot, ctx.scene, ctx.checker.options.verifier(other), reference=ctx.checker.reference)


def _parameterize(ctx: PlanningContext, legs: Sequence[np.ndarray], opts: TrajectoryOptions) -> list[Trajectory]:
    """One rest-to-rest trajectory per leg (valid states checked with the planning checker)."""
    robot, checker = ctx.robot, ctx.checker
    names, limits = list(robot.joint_names), (robot.lower, robot.upper)

    def valid(q: np.ndarray) -> bool:
        return not checker.in_collision(q)

    return [
        time_parameterize(leg, names, robot.velocity_limits, opts, position_limits=limits, state_valid=valid)
        for leg in legs
    ]


def _write_files(ctx: PlanningContext, traj: Trajectory, request: TrajectoryRequest) -> None:
    robot = ctx.robot
    units = ["m" if robot.joints[n].type == "prismatic" else "rad" for n in robot.joint_names]
    for target, write in (
        (request.trajectory, traj.save_json),
        (request.csv, traj.save_csv),
        (request.plot, lambda f: plot_trajectories({request.label: traj}, f, units=units)),
    ):
        if target:
            atomic_write(target, write)


def _verify(
    ctx: PlanningContext, traj: Trajectory, legs: Sequence[np.ndarray], stop_times: Sequence[float],
    opts: TrajectoryOptions,
) -> tuple[VerificationReport, str]:
    """The 1 kHz verification with the other backend; returns the report and its backend."""
    other = other_backend_checker(ctx)
    robot = ctx.robot
    report = verify_trajectory(
        traj,
        velocity_limits=robot.velocity_limits,
        acceleration_limits=opts.max_acceleration,
        jerk_limits=opts.max_jerk,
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
    is then True or False (None without it).
    """
    opts = request.options
    one = isinstance(path, np.ndarray) and path.ndim == 2
    legs = [np.asarray(path, dtype=float)] if one else [np.asarray(p, dtype=float) for p in path]
    t0 = time.perf_counter()
    parts = _parameterize(ctx, legs, opts)
    traj = concatenate_trajectories(parts)
    compute = time.perf_counter() - t0
    stop_times = [float(t) for t in np.cumsum([part.duration for part in parts])]
    summary: dict[str, Any] = {
        "file": request.trajectory, "csv": request.csv, "plot": request.plot, "mode": opts.mode,
        "rate_hz": opts.control_rate_hz, "duration_s": traj.duration, "compute_time_s": compute,
        "segments": len(traj.segments), "blended_segments": traj.mode_used.count("blend"),
        "stop_times_s": stop_times, "max_acceleration": opts.max_acceleration, "max_jerk": opts.max_jerk,
        "verified": None,
    }
    _write_files(ctx, traj, request)
    files = (("->", request.trajectory), ("csv", request.csv), ("plot", request.plot))
    print(
        f"trajectory ({opts.mode}): {traj.duration:.3f} s through {len(legs)} goal(s), {len(traj.segments)} "
        f"segments ({summary['blended_segments']} blended), computed in {compute * 1e3:.1f} ms"
        + "".join(f"; {label} {f}" for label, f in files if f),
        file=request.stream,
    )
    if request.verify:
        report, backend = _verify(ctx, traj, legs, stop_times, opts)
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
    "TRAJECTORY_PATHS",
    "VERIFY_RATE_HZ",
    "TrajectoryRequest",
    "add_trajectory_args",
    "check_velocity_limits",
    "other_backend_checker",
    "request_from_args",
    "write_trajectory",
]
