"""The ``ahmp`` command.

``ahmp plan`` plans a query or a goal sequence on a robot from any URDF in a scene with an OMPL
planner or AHMP (optionally time-parameterized with Ruckig); ``ahmp demo`` runs the UVMS demo on
the shipped robot and tank; ``ahmp roadmap build`` / ``ahmp inspect`` manage AHMP's experience
store; ``ahmp bench`` runs the paper's experiments. Exit codes: 0 solved, 1 not solved (or a
trajectory failed ``--verify``), 2 bad input (one line on stderr naming what is wrong, never a
traceback).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from .cli_ahmp import add_ahmp_plan_args, add_store_subcommands, load_goals_file, plan_legs_ahmp
from .errors import AHMPError, ConfigurationError, InputError, StoreError

logger = logging.getLogger("ahmp_ompl.cli")

EXIT_SOLVED, EXIT_NOT_SOLVED, EXIT_BAD_INPUT = 0, 1, 2


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, exit 2 (argparse's own convention)
        self.exit(EXIT_BAD_INPUT, f"ahmp: error: {message} (see '{self.prog} --help')\n")


def _floats(text: str, what: str) -> np.ndarray:
    try:
        vals = [float(v) for v in text.replace(" ", "").split(",") if v != ""]
    except ValueError:
        raise InputError(f"{what} must be comma-separated numbers, got {text!r}") from None
    if not vals:
        raise InputError(f"{what} is empty")
    bad = [v for v in vals if not math.isfinite(v)]
    if bad:
        raise InputError(f"{what} contains a non-finite value ({bad[0]}): {text!r}")
    return np.array(vals)


def _add_robot_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("robot and scene")
    g.add_argument("--robot", metavar="URDF", help="robot description (default: the shipped BlueROV2 Heavy + Alpha 5 UVMS)")
    g.add_argument(
        "--scene",
        metavar="YAML",
        help="obstacles (default: the shipped test tank with the default robot, no obstacles with --robot; "
        "'none' for an empty scene)",
    )
    g.add_argument("--joints", metavar="J1,J2,..", help="planning joints (default: every movable joint)")
    g.add_argument("--hold", metavar="J=V,..", help="values at which non-planning joints are held")
    g.add_argument(
        "--package-dir",
        action="append",
        default=[],
        metavar="DIR",
        help="folder in which package:// mesh URIs are resolved (repeatable)",
    )
    g.add_argument("--srdf", metavar="SRDF", help="SRDF with disable_collisions and a 'home' group_state "
                   "(default: <urdf stem>.srdf next to the URDF, if present)")
    g.add_argument("--backend", choices=("coal", "fcl"), default="coal", help="collision backend (default coal)")
    g.add_argument(
        "--padding",
        type=float,
        default=0.005,
        metavar="M",
        help="safety margin on the obstacles while planning, m (default 0.005; paths are re-checked on the exact geometry)",
    )
    g.add_argument(
        "--resolution",
        type=float,
        default=0.02,
        metavar="RAD",
        help="joint-space step between validity checks along motions (default 0.02)",
    )


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``ahmp`` (exposed for documentation and tests)."""
    parser = _Parser(
        prog="ahmp",
        description="AHMP motion planning for underwater vehicle-manipulator systems on OMPL.",
    )
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output (-vv: debug)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    p = sub.add_parser(
        "plan",
        help="plan a motion for a robot in a scene",
        description="Plan from a start configuration to one goal, or through a sequence of goals "
        "(repeat --goal or --goal-xyz; each leg starts at the previous goal and gets the full --time), "
        "given as joint values or end-effector positions solved by IK; optionally time-parameterize "
        "the path with Ruckig (--trajectory). Exit 0 solved, 1 not solved or verification failed, "
        "2 bad input.",
    )
    _add_robot_args(p)
    q = p.add_argument_group("query")
    q.add_argument("--start", metavar="Q1,Q2,..", help="start joint values (default: the robot's home)")
    q.add_argument(
        "--goal",
        action="append",
        metavar="Q1,Q2,..",
        help="goal joint values, in planning-joint order (repeat for a goal sequence)",
    )
    q.add_argument(
        "--goal-xyz",
        action="append",
        metavar="X,Y,Z",
        help="goal end-effector position in the world frame, m (repeat for a goal sequence)",
    )
    q.add_argument("--ee-link", metavar="LINK", help="end-effector link for --goal-xyz (default: tcp or the last link)")
    q.add_argument("--goals", metavar="FILE", help="YAML/JSON file with a goal sequence (a list of joint configurations, "
                   "or a mapping with a 'goals' list); combines with --goal")
    s = p.add_argument_group("planner")
    s.add_argument(
        "--planner",
        default="rrtconnect",
        choices=("rrt", "rrtconnect", "prm", "prmstar", "ahmp"),
        help="OMPL planner, or ahmp (the AHMP planner with its experience store; default rrtconnect)",
    )
    s.add_argument("--time", type=float, default=5.0, metavar="SECONDS", help="planning time limit (default 5)")
    s.add_argument("--seed", type=int, default=0, help="seed of OMPL's RNG and of IK (default 0)")
    s.add_argument("--no-simplify", action="store_true", help="return the planner's raw path")
    o = p.add_argument_group("output")
    o.add_argument("--json", metavar="OUT.json", help="write the result as JSON ('-' for stdout)")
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
    t.add_argument("--accel", metavar="A|A1,A2,..", help="acceleration limit(s), rad/s^2 or m/s^2 (default 1)")
    t.add_argument("--jerk", metavar="J|J1,J2,..", help="jerk limit(s), rad/s^3 or m/s^3 (default 5)")
    add_ahmp_plan_args(p)
    p.set_defaults(func=cmd_plan)

    d = sub.add_parser(
        "demo",
        help="run the UVMS demo: plan through the shipped goals in the test tank",
        description="Plans the UVMS (BlueROV2 Heavy + Alpha 5) from home through the shipped goals in the "
        "test tank with OMPL's RRTConnect and with AHMP (twice: by search, then from its motion memory), "
        "time-parameterizes AHMP's plan with Ruckig, verifies it at 1 kHz and prints a summary.",
    )
    d.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    d.add_argument("--time", type=float, default=2.0, metavar="SECONDS", help="time limit per goal (default 2)")
    d.add_argument("--samples", type=int, default=3000, metavar="N", help="AHMP roadmap milestones (default 3000)")
    d.add_argument("--trajectory", metavar="OUT.json", help="write AHMP's trajectory (JointTrajectory JSON)")
    d.add_argument("--plot", metavar="OUT.png", help="plot AHMP's joint trajectory")
    d.add_argument("--json", metavar="OUT.json", help="write the results as JSON")
    d.set_defaults(func=cmd_demo)
    add_store_subcommands(sub, _add_robot_args)
    from .cli_bench import add_bench_subcommand

    add_bench_subcommand(sub)
    from .cli_robot import add_robot_subcommand

    add_robot_subcommand(sub)
    return parser


# ---------------------------------------------------------------------------- helpers
def _parse_hold(text: str | None) -> dict[str, float]:
    out: dict[str, float] = {}
    if not text:
        return out
    for item in text.split(","):
        if "=" not in item:
            raise InputError(f"--hold entries must be JOINT=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        out[k.strip()] = float(_floats(v, f"--hold value of {k.strip()}")[0])
    return out


def load_context(args: argparse.Namespace) -> Any:
    """Robot + scene + checker + OMPL space from the common robot arguments."""
    from .collision import CollisionOptions
    from .resources import default_robot, default_scene
    from .robot import RobotModel
    from .scene import Scene
    from .space import PlanningContext, SpaceOptions

    robot_path = Path(args.robot) if args.robot else default_robot()
    joints = [j.strip() for j in args.joints.split(",") if j.strip()] if args.joints else None
    robot = RobotModel.from_urdf(
        robot_path, joints=joints, fixed_values=_parse_hold(args.hold), package_dirs=args.package_dir or None
    )
    if args.scene == "none":
        scene = Scene(name="empty")
    elif args.scene:
        scene = Scene.from_yaml(args.scene)
    elif args.robot:
        scene = Scene(name="empty")
    else:
        scene = Scene.from_yaml(default_scene())
    srdf = Path(args.srdf) if args.srdf else robot_path.with_suffix(".srdf")
    if args.srdf and not srdf.is_file():
        raise InputError(f"SRDF file not found: {args.srdf}")
    home = None
    clearance_links = None
    if srdf.is_file():
        from .srdf import read_group_links, read_group_state

        home = read_group_state(srdf, "home", robot)
        clearance_links = read_group_links(srdf, "clearance", robot)
    reference = home if home is not None else robot.home()
    ctx = PlanningContext(
        robot,
        scene,
        collision=CollisionOptions(
            backend=args.backend, srdf=srdf if srdf.is_file() else None, padding=getattr(args, "padding", 0.005)
        ),
        options=SpaceOptions(motion_resolution=args.resolution),
        reference=reference,
    )
    ctx.home = reference  # type: ignore[attr-defined]
    ctx.clearance_links = clearance_links  # type: ignore[attr-defined]
    return ctx


def _world_to_root(ctx: Any, xyz: np.ndarray) -> np.ndarray:
    m = np.linalg.inv(ctx.scene.robot_pose.matrix())
    return np.asarray(m[:3, :3] @ xyz + m[:3, 3])


def _emit_json(target: str | None, payload: dict[str, Any]) -> None:
    if not target:
        return
    text = json.dumps(payload, indent=2)
    if target == "-":
        sys.stdout.write(text + "\n")
    else:
        try:
            Path(target).write_text(text + "\n")
        except OSError as exc:
            raise InputError(f"cannot write {target}: {exc}") from exc


# ---------------------------------------------------------------------------- goal sequences, trajectories
#: Rate (Hz) at which ``--verify`` samples the trajectory.
VERIFY_RATE_HZ = 1000.0


def _goals_from_args(ctx: Any, args: argparse.Namespace, start: np.ndarray) -> list[np.ndarray]:
    """The goal sequence of ``ahmp plan`` (repeated --goal or --goal-xyz), each validated.

    Position goals are solved by IK from the previous goal (the start for the first one).
    """
    from .ik import solve_position_ik

    joint_goals = list(args.goal or [])
    xyz_goals = list(args.goal_xyz or [])
    file_goals = load_goals_file(args.goals, ctx.dof) if getattr(args, "goals", None) else []
    if (joint_goals or file_goals) and xyz_goals:
        raise InputError("give either --goal/--goals or --goal-xyz (each repeatable), not both")
    if not joint_goals and not xyz_goals and not file_goals:
        raise InputError("a goal is required: --goal Q1,Q2,.., --goals FILE or --goal-xyz X,Y,Z")
    many = len(joint_goals) + len(xyz_goals) > 1
    goals: list[np.ndarray] = []
    for n, text in enumerate(joint_goals):
        what = f"goal {n + 1}" if many else "goal"
        goals.append(np.asarray(ctx.validate(_floats(text, f"--goal {text}"), what)))
    for n, q in enumerate(file_goals):
        goals.append(np.asarray(ctx.validate(q, f"goal {len(joint_goals) + n + 1} of {args.goals}")))
    reference = start
    for text in xyz_goals:
        xyz = _floats(text, "--goal-xyz")
        if xyz.size != 3:
            raise InputError(f"--goal-xyz needs 3 values (x,y,z), got {xyz.size}: {text!r}")
        link = args.ee_link or ctx.robot.default_ee_link()
        sols = solve_position_ik(ctx.checker, link, _world_to_root(ctx, xyz), reference=reference, rng=args.seed)
        reference = np.asarray(sols[0])
        goals.append(reference)
    return goals


def _plan_legs(ctx: Any, start: np.ndarray, goals: Sequence[np.ndarray], args: argparse.Namespace) -> list[Any]:
    """Plan start → goals[0] → goals[1] → ... with an OMPL planner: one ``ctx.plan`` per leg, each
    with the full ``--time`` budget, starting at the previous goal. Stops after the first leg that
    is not solved, so the list can be shorter than ``goals``."""
    if args.planner == "ahmp":
        legs_ahmp, extras = plan_legs_ahmp(ctx, start, list(goals), args)
        args._ahmp_extras = extras
        return legs_ahmp
    legs = []
    current = start
    for goal in goals:
        res = ctx.plan(current, goal, planner=args.planner, time_limit=args.time, simplify=not args.no_simplify)
        legs.append(res)
        if not res.solved:
            break
        current = goal
    return legs


def _sequence_result(legs: Sequence[Any], n_goals: int) -> Any:
    """One PlanResult for a goal sequence: the legs' paths joined (the junction waypoint once),
    exact_solution only if every goal was reached, the planning times summed."""
    from .space import PlanResult

    if n_goals == 1:
        return legs[0]
    status = "exact_solution"
    if len(legs) < n_goals or not all(leg.solved for leg in legs):
        status = next((leg.status for leg in legs if not leg.solved), "timeout")
    parts: list[np.ndarray] = []
    for leg in legs:
        if leg.path is None:
            break
        parts.append(leg.path if not parts else leg.path[1:])
    path = np.vstack(parts) if parts else None
    return PlanResult(
        status, legs[0].planner, list(legs[0].joint_names), path, float(sum(leg.planning_time_s for leg in legs))
    )


def _limit_values(ctx: Any, text: str | None, flag: str) -> float | tuple[float, ...] | None:
    if text is None:
        return None
    vals = _floats(text, flag)
    if vals.size == 1:
        return float(vals[0])
    if vals.size != ctx.robot.dof:
        raise InputError(
            f"{flag} needs 1 value or {ctx.robot.dof} (one per planning joint: "
            f"{', '.join(ctx.robot.joint_names)}), got {vals.size}"
        )
    return tuple(float(v) for v in vals)


def _trajectory_options(ctx: Any, args: argparse.Namespace) -> Any:
    """TrajectoryOptions from the trajectory flags, or None when no trajectory output is asked for.

    Validates the URDF velocity limits first (LimitsError, exit 2, naming the joint), so bad
    input is reported before planning.
    """
    from .errors import LimitsError
    from .trajectory import TrajectoryOptions

    wanted = bool(args.trajectory or args.plot or args.csv or args.verify)
    tuning = {"--mode": args.mode, "--rate": args.rate, "--accel": args.accel, "--jerk": args.jerk}
    if not wanted:
        given = [flag for flag, value in tuning.items() if value is not None]
        if given:
            raise InputError(f"{', '.join(given)} need(s) --trajectory, --csv, --plot or --verify")
        return None
    vlim = np.asarray(ctx.robot.velocity_limits, dtype=float)
    bad = [(n, float(v)) for n, v in zip(ctx.robot.joint_names, vlim, strict=True) if not (math.isfinite(v) and v > 0)]
    if bad:
        name, value = bad[0]
        what = "no velocity limit (<limit velocity> missing or 0)" if math.isnan(value) else f"velocity limit {value}"
        others = f"; also: {', '.join(n for n, _ in bad[1:])}" if len(bad) > 1 else ""
        raise LimitsError(
            f"joint {name!r} has {what} in {ctx.robot.urdf_path.name}; a trajectory needs a velocity "
            f"limit > 0 for every planning joint{others}"
        )
    kwargs: dict[str, Any] = {"mode": args.mode or "exact"}
    if args.rate is not None:
        kwargs["control_rate_hz"] = args.rate
    for key, flag, text in (("max_acceleration", "--accel", args.accel), ("max_jerk", "--jerk", args.jerk)):
        limit = _limit_values(ctx, text, flag)
        if limit is not None:
            kwargs[key] = limit
    return TrajectoryOptions(**kwargs)


def _other_backend_checker(ctx: Any) -> Any:
    """A checker of the same robot and scene with the other collision backend, the exact
    geometry (no safety margins) and every non-adjacent self pair enabled, for --verify."""
    from .collision import CollisionChecker

    other = "fcl" if ctx.checker.backend == "coal" else "coal"
    return CollisionChecker(ctx.robot, ctx.scene, ctx.checker.options.verifier(other), reference=ctx.checker.reference)


def _trajectory_outputs(ctx: Any, path: np.ndarray | Sequence[np.ndarray], args: argparse.Namespace) -> dict[str, Any]:
    """Time-parameterize a solved path and write the requested outputs; returns the JSON summary.

    ``path`` is one (N, dof) path or the paths of the legs of a goal sequence: each leg is
    parameterized on its own (starting and ending at rest) and the legs are joined, so the
    trajectory stops at every goal. With ``--verify`` the result is checked at 1 kHz against the
    limits, the endpoints, the stops and the other collision backend; the summary's ``verified``
    is then True or False (None without --verify).
    """
    from .trajectory import (
        concatenate_trajectories,
        plot_trajectories,
        time_parameterize,
        verify_trajectory,
    )

    opts = _trajectory_options(ctx, args)
    legs = [np.asarray(path, dtype=float)] if isinstance(path, np.ndarray) and path.ndim == 2 else [
        np.asarray(p, dtype=float) for p in path
    ]
    robot, checker = ctx.robot, ctx.checker
    names, vlim, limits = list(robot.joint_names), robot.velocity_limits, (robot.lower, robot.upper)
    units = ["m" if robot.joints[n].type == "prismatic" else "rad" for n in names]

    def valid(q: np.ndarray) -> bool:
        return not checker.in_collision(q)

    t0 = time.perf_counter()
    parts = [
        time_parameterize(leg, names, vlim, opts, position_limits=limits, state_valid=valid) for leg in legs
    ]
    traj = concatenate_trajectories(parts)
    compute = time.perf_counter() - t0
    stop_times, t_end = [], 0.0
    for part in parts:
        t_end += part.duration
        stop_times.append(t_end)

    summary: dict[str, Any] = {
        "file": args.trajectory,
        "csv": args.csv,
        "plot": args.plot,
        "mode": opts.mode,
        "rate_hz": opts.control_rate_hz,
        "duration_s": traj.duration,
        "compute_time_s": compute,
        "segments": len(traj.segments),
        "blended_segments": traj.mode_used.count("blend"),
        "stop_times_s": stop_times,
        "max_acceleration": opts.max_acceleration,
        "max_jerk": opts.max_jerk,
        "verified": None,
    }
    for target, write in (
        (args.trajectory, traj.save_json),
        (args.csv, traj.save_csv),
        (args.plot, lambda f: plot_trajectories({f"{args.planner} ({opts.mode})": traj}, f, units=units)),
    ):
        if target:
            try:
                write(target)
            except OSError as exc:
                raise InputError(f"cannot write {target}: {exc}") from exc
    stream = sys.stderr if args.json == "-" else sys.stdout
    print(
        f"trajectory ({opts.mode}): {traj.duration:.3f} s through {len(legs)} goal(s), {len(traj.segments)} "
        f"segments ({summary['blended_segments']} blended), computed in {compute * 1e3:.1f} ms"
        + "".join(f"; {label} {f}" for label, f in (("->", args.trajectory), ("csv", args.csv), ("plot", args.plot)) if f),
        file=stream,
    )
    if args.verify:
        other = _other_backend_checker(ctx)
        report = verify_trajectory(
            traj,
            velocity_limits=vlim,
            acceleration_limits=opts.max_acceleration,
            jerk_limits=opts.max_jerk,
            position_limits=limits,
            path_start=legs[0][0],
            path_end=legs[-1][-1],
            state_valid=lambda q: not other.in_collision(q),
            rate_hz=VERIFY_RATE_HZ,
            stops=[(t, leg[-1]) for t, leg in zip(stop_times[:-1], legs[:-1], strict=True)],
        )
        summary["verified"] = report.ok
        summary["verification"] = {
            "backend": other.backend,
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
        verdict = "ok" if report.ok else f"FAILED ({report.first_failure})"
        print(
            f"verify ({VERIFY_RATE_HZ:.0f} Hz, {other.backend}): {verdict}: {report.n_samples} samples, peak "
            f"velocity/acceleration/jerk {report.max_velocity_ratio:.3f}/{report.max_acceleration_ratio:.3f}/"
            f"{report.max_jerk_ratio:.3f} of the limits, endpoint error {report.endpoint_error:.1e}, "
            f"{report.n_colliding_samples} colliding, {report.n_position_violations} outside the limits",
            file=stream,
        )
    return summary


# ---------------------------------------------------------------------------- commands
def cmd_plan(args: argparse.Namespace) -> int:
    """``ahmp plan``."""
    from .space import seed_ompl

    if not (math.isfinite(args.time) and args.time > 0):
        raise InputError(f"--time must be a positive number of seconds, got {args.time}")
    if args.planner != "ahmp":
        used = [flag for flag, v in (("--store", args.store), ("--evidence", args.evidence), ("--tau", args.tau),
                                     ("--no-hms", args.no_hms), ("--w-uncertainty", args.w_uncertainty),
                                     ("--clearance-links", args.clearance_links)) if v is not None and v is not False]
        if used:
            raise InputError(f"{', '.join(used)} only apply to --planner ahmp")
    elif args.evidence:
        from .belief import Observation

        Observation.parse(args.evidence)  # bad readings: exit 2 before any work
    seed_ompl(args.seed)
    ctx = load_context(args)
    start = ctx.validate(_floats(args.start, "--start"), "start") if args.start else ctx.validate(ctx.home, "start (home)")
    goals = _goals_from_args(ctx, args, start)
    _trajectory_options(ctx, args)  # bad trajectory flags or URDF velocity limits: exit 2 before planning
    legs = _plan_legs(ctx, start, goals, args)
    res = _sequence_result(legs, len(goals))
    solved = res.solved and len(legs) == len(goals)
    out = res.to_dict()
    out["start"] = start.tolist()
    out["goal"] = goals[-1].tolist()
    if len(goals) > 1 or args.planner == "ahmp":
        out["goals"] = [g.tolist() for g in goals]
        out["legs"] = [leg.to_dict() for leg in legs]
    if args.planner == "ahmp":
        out["ahmp"] = getattr(args, "_ahmp_extras", {})
        if len(legs) == 1:
            out.update({k: v for k, v in legs[0].extra.items()})
    if args.json != "-":
        through = f" through {len(goals)} goals ({len(legs)} legs planned)" if len(goals) > 1 else ""
        if res.path is not None:
            print(
                f"{res.status}: {res.planner} found a path{through} of {len(res.path)} waypoints, length "
                f"{res.path_length:.3f}, in {res.planning_time_s:.3f} s"
            )
        else:
            print(f"{res.status}: {res.planner} found no path{through} in {res.planning_time_s:.3f} s")
    verified = None
    if solved and (args.trajectory or args.plot or args.csv or args.verify):
        summary = _trajectory_outputs(ctx, [leg.path for leg in legs], args)
        out["trajectory"] = summary
        verified = summary["verified"]
    elif args.trajectory or args.plot or args.csv or args.verify:
        out["trajectory"] = None
        print("ahmp: no trajectory: the plan is not solved", file=sys.stderr)
    _emit_json(args.json, out)
    if not solved or verified is False:
        return EXIT_NOT_SOLVED
    return EXIT_SOLVED


def cmd_demo(args: argparse.Namespace) -> int:
    """``ahmp demo``: the UVMS in the tank. Plans home through the shipped goals with OMPL's
    RRTConnect, then with AHMP (roadmap grown by OMPL's PRM, first pass by search, second pass
    from the Heuristic Motion Space), and time-parameterizes AHMP's sequence with Ruckig,
    verified at 1 kHz with the other collision backend."""
    from .planner import AHMP, AHMPOptions
    from .resources import data_dir
    from .space import seed_ompl

    seed_ompl(args.seed)
    ns = argparse.Namespace(
        robot=None, scene=None, joints=None, hold=None, package_dir=[], srdf=None, backend="coal", resolution=0.02,
        padding=0.005,
    )
    ctx = load_context(ns)
    goals = _demo_goals(data_dir())
    home = ctx.validate(ctx.home, "home")
    t_all = time.perf_counter()
    print(f"UVMS demo: {ctx.robot.urdf_path.name} in scene {ctx.scene.name!r} ({len(ctx.scene)} obstacles), "
          f"joints {', '.join(ctx.robot.joint_names)}; {len(goals)} goals from home")
    report: dict[str, Any] = {"joint_names": list(ctx.robot.joint_names)}

    # 1. OMPL RRTConnect, leg by leg
    rrt_legs = []
    current = home
    for g in goals:
        res = ctx.plan(current, g, planner="rrtconnect", time_limit=args.time)
        rrt_legs.append(res)
        if res.solved:
            current = g
    rrt_ok = sum(r.solved for r in rrt_legs)
    rrt_time = sum(r.planning_time_s for r in rrt_legs)
    rrt_len = sum(r.path_length or 0.0 for r in rrt_legs)
    print(f"  OMPL RRTConnect: {rrt_ok}/{len(goals)} goals, total planning {rrt_time * 1e3:.0f} ms, "
          f"path length {rrt_len:.2f}")
    report["rrtconnect"] = [r.to_dict() for r in rrt_legs]

    # 2. AHMP: roadmap, first pass (search), second pass (recall)
    planner = AHMP(ctx.si, AHMPOptions(max_samples=args.samples, seed=args.seed), context=ctx)
    t0 = time.perf_counter()
    rm = planner.ensure_roadmap()
    print(f"  AHMP roadmap: {rm.n_vertices} milestones, {rm.n_edges} edges grown by OMPL's PRM in "
          f"{time.perf_counter() - t0:.1f} s")
    passes: list[dict[str, Any]] = []
    last_paths: list[np.ndarray] = []
    for name in ("first pass", "second pass"):
        legs = planner.plan_sequence(home, goals, time_limit=args.time)
        ok = all(leg.solved for leg in legs) and len(legs) == len(goals)
        if ok and not all(ctx.path_is_valid(leg.path) for leg in legs):
            raise AHMPError("an AHMP path failed the independent re-check")  # never expected
        sources: dict[str, int] = {}
        for leg in legs:
            sources[str(leg.source)] = sources.get(str(leg.source), 0) + 1
        total = sum(leg.time_s for leg in legs)
        print(f"  AHMP {name}: {sum(leg.solved for leg in legs)}/{len(goals)} goals, total planning "
              f"{total * 1e3:.1f} ms, {sum(leg.expansions for leg in legs)} A* expansions, sources "
              + ", ".join(f"{k} {v}" for k, v in sorted(sources.items())))
        passes.append({"legs": [leg.to_dict() for leg in legs], "ok": ok, "time_s": total})
        last_paths = [leg.path for leg in legs if leg.path is not None]
    report["ahmp"] = passes
    ok = passes[-1]["ok"]

    # 3. Ruckig trajectory of AHMP's sequence, verified with the other backend
    if ok:
        ns_traj = argparse.Namespace(
            trajectory=args.trajectory, mode="blend", rate=100.0, plot=args.plot, csv=None, verify=True,
            accel=None, jerk=None, planner="ahmp", json=None,
        )
        summary = _trajectory_outputs(ctx, last_paths, ns_traj)
        report["trajectory"] = summary
        ok = bool(summary["verified"])
    print(f"done in {time.perf_counter() - t_all:.1f} s; every path re-checked collision-free")
    _emit_json(args.json, report)
    return EXIT_SOLVED if ok and rrt_ok == len(goals) else EXIT_NOT_SOLVED


def _demo_goals(folder: Path) -> list[np.ndarray]:
    import yaml

    doc = yaml.safe_load((folder / "scenes" / "tank_goals.yaml").read_text())
    return [np.asarray(g, dtype=float) for g in doc["goals"]]


# ---------------------------------------------------------------------------- entry points
def _one_line(exc: BaseException) -> str:
    """An error message on one line (messages of wrapped parsers may contain newlines)."""
    return " ".join(str(exc).split())


def run(argv: Sequence[str] | None = None) -> int:
    """Run the command line in-process and return the exit code (used by tests)."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help or a usage error
        return int(exc.code or 0)
    level = logging.WARNING if args.verbose == 0 else logging.INFO if args.verbose == 1 else logging.DEBUG
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    from ompl import util as ou

    ou.setLogLevel(ou.LOG_ERROR if args.verbose == 0 else ou.LOG_INFO if args.verbose == 1 else ou.LOG_DEBUG)
    try:
        return int(args.func(args))
    except (InputError, ConfigurationError, StoreError) as exc:
        print(f"ahmp: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except AHMPError as exc:
        print(f"ahmp: {type(exc).__name__}: {_one_line(exc)}", file=sys.stderr)
        return EXIT_NOT_SOLVED
    except KeyboardInterrupt:
        print("ahmp: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # a bug: one line for users, the traceback with -vv
        logger.debug("internal error", exc_info=True)
        print(f"ahmp: internal error: {type(exc).__name__}: {exc} (run with -vv for the traceback)", file=sys.stderr)
        return EXIT_NOT_SOLVED


def main(argv: Sequence[str] | None = None) -> None:
    """Console entry point. Exits without interpreter finalization so that nanobind's
    'leaked instance' diagnostics (harmless, from OMPL's bindings) never reach users."""
    code = run(argv)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":  # pragma: no cover
    main()
