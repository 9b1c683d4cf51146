"""The ``ahmp`` command: the parser, ``ahmp plan``, ``ahmp demo`` and the entry points.

``ahmp plan`` plans a query or a goal sequence on a robot from any URDF in a scene with an OMPL
planner or AHMP (optionally time-parameterized with Ruckig); ``ahmp demo`` runs the UVMS demo on
the shipped robot and tank; ``ahmp roadmap build`` / ``ahmp inspect`` manage AHMP's experience
store (:mod:`.ahmp`); ``ahmp bench`` runs the paper's experiments (:mod:`.bench`). Every path
argument is checked before any work. Exit codes: 0 solved, 1 not solved (or a trajectory failed
``--verify``), 2 bad input (one line on stderr naming what is wrong, never a traceback).
"""

from __future__ import annotations

import argparse
import logging
import math
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import AHMPError, InputError, StoreError
from .ahmp import AHMP_PLAN_PATHS, add_ahmp_plan_args, add_store_subcommands, evidence_from_args
from .bench import add_bench_subcommand
from .common import (
    EXIT_BAD_INPUT,
    EXIT_INTERRUPTED,
    EXIT_NOT_SOLVED,
    EXIT_SOLVED,
    JSON_OUT,
    ROADMAP_PHASES,
    ROBOT_PATHS,
    Parser,
    PathArg,
    PathKind,
    add_json_arg,
    add_robot_args,
    check_paths,
    emit_json,
    one_line,
    problem_from_args,
    progress_reporter,
    quiet_third_party_logs,
    remove_new_outputs,
)
from .config import TEAM_FILE_SUFFIXES, add_config_arg, apply_config, config_parser, read_team_file
from .plan import (
    MAP_PATHS,
    add_map_args,
    apply_map_args,
    goals_from_args,
    group_note,
    plan_legs,
    plan_legs_ompl,
    sequence_result,
    start_from_args,
)
from .robot import add_robot_subcommand
from .simulate import add_simulate_subcommand
from .trajectory import (
    TRAJECTORY_PATHS,
    TrajectoryRequest,
    add_trajectory_args,
    request_from_args,
    trajectory_limits,
    write_trajectory,
)
from .view import add_view_subcommand
from .warmup import add_warmup_subcommand, announce_and_compile, uses_kernels

if TYPE_CHECKING:  # imported where a command runs: `ahmp --help` and the parser load none of these
    import numpy as np

    from ..ompl_planners import PlanResult
    from ..planner import AHMP
    from ..space import Problem

logger = logging.getLogger("ahmp_ompl.cli")

#: The path arguments of ``plan``.
PLAN_PATHS = (
    *ROBOT_PATHS,
    PathArg("goals", "--goals", PathKind.TEXT_INPUT, "goals"),
    *AHMP_PLAN_PATHS,
    *MAP_PATHS,
    JSON_OUT,
    *TRAJECTORY_PATHS,
)
#: The path arguments of ``demo``.
DEMO_PATHS = (JSON_OUT, *TRAJECTORY_PATHS[:1], TRAJECTORY_PATHS[2])
#: Options of ``plan`` that only apply to ``--planner ahmp`` (flag, attribute).
AHMP_ONLY = (("--store", "store"), ("--evidence", "evidence"), ("--evidence-file", "evidence_file"),
             ("--evidence-window", "evidence_window"), ("--tau", "tau"), ("--no-hms", "no_hms"),
             ("--w-uncertainty", "w_uncertainty"), ("--clearance-links", "clearance_links"))
#: Sampling rate (Hz) of the demo's trajectory.
DEMO_RATE_HZ = 100.0
#: Where ``ahmp demo`` writes its picture unless ``--plot`` says otherwise: under the current
#: folder (the user's own; a fixed folder in the shared temporary directory is another user's
#: too), printed as an absolute path.
DEMO_PLOT = Path("ahmp-demo") / "trajectory.png"
#: An AHMP answer slower than this (s) in a new process gets the note on one-off work: a warm
#: answer from memory takes milliseconds, the first one in a process also loads what it needs.
FIRST_USE_NOTE_S = 0.5
#: The note printed then.
FIRST_USE_NOTE = ("note: the first answer in a process includes one-off work (numba and the compiled kernels "
                  "load, the store's models open); later answers in the same process take milliseconds: plan "
                  "several goals in one command (repeat --goal) or keep one Python process (the API)")
#: The user's guide (scene format, stores, evidence keys, the demo's terms).
GUIDE = "docs/guide.md"


# ---------------------------------------------------------------------------- parser
def _add_plan_parser(sub: Any) -> None:
    p = sub.add_parser(
        "plan",
        help="plan a motion for a robot in a scene",
        description="Plan from a start configuration to one goal, or through a sequence of goals "
        "(repeat --goal or --goal-xyz; each leg starts at the previous goal and gets the full --time), "
        "given as joint values or end-effector positions solved by IK; optionally time-parameterize "
        "the path with Ruckig (--trajectory, --rosbag). Exit 0 solved, 1 not solved or verification failed, "
        f"2 bad input. The scene format, named states, trajectory files and --evidence keys are explained in {GUIDE}.",
    )
    add_config_arg(p)
    add_robot_args(p)
    add_map_args(p)
    q = p.add_argument_group("query")
    q.add_argument("--start", metavar="Q1,Q2,..|NAME", help="start joint values or an SRDF group_state name "
                   "(default: the SRDF's home, ready or default state, else zero; said in the output)")
    q.add_argument(
        "--goal",
        action="append",
        metavar="Q1,Q2,..|NAME",
        help="goal joint values, in planning-joint order, or an SRDF group_state name (repeat for a goal sequence)",
    )
    q.add_argument(
        "--goal-xyz",
        action="append",
        metavar="X,Y,Z",
        help="goal end-effector position in the world frame, m (repeat for a goal sequence)",
    )
    q.add_argument(
        "--goal-pose",
        action="append",
        metavar="X,Y,Z,QX,QY,QZ,QW",
        help="goal end-effector pose (position, m, and orientation quaternion) in the world frame, solved by "
        "whole-body IK (arm first, vehicle near its hover point; repeat for a goal sequence)",
    )
    q.add_argument("--goal-tolerance", metavar="M,RAD", help="position and orientation tolerance of the IK for "
                   "--goal-pose (and --goal-xyz on a robot with vehicle joints) (default 0.001,0.01)")
    q.add_argument("--ee-link", metavar="LINK", help="end-effector link for --goal-xyz/--goal-pose (default: tcp or "
                   "the last link)")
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
    s.add_argument("--no-simplify", action="store_true", help="return the planner's raw path (AHMP: roadmap paths as A* found them)")
    o = p.add_argument_group("output")
    add_json_arg(o, "the result")
    add_trajectory_args(p)
    add_ahmp_plan_args(p)
    p.set_defaults(func=cmd_plan, paths=PLAN_PATHS)


def _add_demo_parser(sub: Any) -> None:
    d = sub.add_parser(
        "demo",
        help="run the UVMS demo: plan through the shipped goals in the test tank",
        description="Plans the UVMS (BlueROV2 Heavy + Alpha 5) from home through the shipped goals in the "
        "test tank with OMPL's RRTConnect and with AHMP (twice: by search, then from its motion memory), "
        "time-parameterizes AHMP's plan with Ruckig, verifies it at 1 kHz, plots it and prints a summary. "
        f"The terms of the summary (sources direct/reuse/highway/search, expansions) are explained in {GUIDE}.",
    )
    d.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    d.add_argument("--time", type=float, default=2.0, metavar="SECONDS", help="time limit per goal (default 2)")
    d.add_argument("--samples", type=int, default=3000, metavar="N", help="AHMP roadmap milestones (default 3000)")
    d.add_argument("--trajectory", metavar="OUT.json", help="write AHMP's trajectory (JointTrajectory JSON)")
    d.add_argument("--plot", metavar="OUT.png", help=f"plot AHMP's joint trajectory (default ./{DEMO_PLOT}, under the current folder)")
    d.add_argument("--json", metavar="OUT.json", help="write the results as JSON")  # the demo also prints
    d.add_argument("--wholebody", action="store_true", help="the whole-body UVMS (vehicle x, y, heave, yaw + arm) "
                   "through goals across the tank that need vehicle motion")
    d.set_defaults(func=cmd_demo, paths=DEMO_PATHS)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``ahmp`` (exposed for documentation and tests)."""
    parser = Parser(
        prog="ahmp",
        description="AHMP motion planning for underwater vehicle-manipulator systems on OMPL.",
    )
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output (-vv: debug)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    sub.required = True
    # ---- subcommand modules register here: each adds its parser(s) with set_defaults(func=...,
    # paths=...) (the path arguments checked before the command runs).
    _add_plan_parser(sub)
    _add_demo_parser(sub)
    add_store_subcommands(sub)
    add_bench_subcommand(sub)
    add_robot_subcommand(sub)
    add_view_subcommand(sub)
    add_warmup_subcommand(sub)
    add_simulate_subcommand(sub)
    return parser


# ---------------------------------------------------------------------------- ahmp plan
def _check_plan_flags(args: argparse.Namespace) -> None:
    """Flags that need no robot: checked first."""
    if not (math.isfinite(args.time) and args.time > 0):
        raise InputError(f"--time must be a positive number of seconds, got {args.time}")
    if args.planner != "ahmp":  # a team file's AHMP settings wait for a run with --planner ahmp
        from_file: frozenset[str] = getattr(args, "config_keys", frozenset())
        used = [flag for flag, dest in AHMP_ONLY if getattr(args, dest) not in (None, False) and dest not in from_file]
        if used:
            raise InputError(f"{', '.join(used)} only apply to --planner ahmp")
    else:
        evidence_from_args(args)  # bad readings or a bad log: exit 2 before any work


def _plan_json(
    res: PlanResult, legs: Sequence[PlanResult], start: np.ndarray, goals: Sequence[np.ndarray],
    extras: dict[str, Any] | None,
) -> dict[str, Any]:
    """The ``ahmp plan --json`` document."""
    out = res.to_dict()
    out["start"] = start.tolist()
    out["goal"] = goals[-1].tolist()
    if len(goals) > 1 or extras is not None:
        out["goals"] = [g.tolist() for g in goals]
        out["legs"] = [leg.to_dict() for leg in legs]
    if extras is not None:
        out["ahmp"] = extras
        if len(legs) == 1:
            out.update(dict(legs[0].extra))
    return out


def _print_plan(res: PlanResult, n_goals: int, n_legs: int, extras: dict[str, Any] | None = None) -> None:
    through = f" through {n_goals} goals ({n_legs} legs planned)" if n_goals > 1 else ""
    build = (extras or {}).get("roadmap_build_s")
    if build is not None:
        through += f" (after building the roadmap in {build:.1f} s)"
    if res.path is not None:
        print(
            f"{res.status}: {res.planner} found a path{through} of {len(res.path)} waypoints, length "
            f"{res.path_length:.3f}, in {res.planning_time_s:.3f} s"
        )
    else:
        print(f"{res.status}: {res.planner} found no path{through} in {res.planning_time_s:.3f} s")


def first_use_note(planner: str, leg_times_s: Sequence[float]) -> str | None:
    """The note on one-off work for an AHMP plan whose first answer took long (else ``None``)."""
    if planner == "ahmp" and leg_times_s and leg_times_s[0] > FIRST_USE_NOTE_S:
        return FIRST_USE_NOTE
    return None


def cmd_plan(args: argparse.Namespace) -> int:
    """``ahmp plan``: every input checked, then plan, then the outputs."""
    from ..space import seed_ompl

    _check_plan_flags(args)
    seed_ompl(args.seed)
    problem = problem_from_args(args)
    map_info = apply_map_args(problem, args)
    ctx = problem.context
    start, start_label = start_from_args(problem, args)
    if args.json != "-":
        note = group_note(problem)
        if note is not None:
            print(note)
        print(f"start: {start_label}", flush=True)
    with quiet_third_party_logs(args.verbose == 0):
        goals = goals_from_args(problem, args, start)
    request = request_from_args(ctx.robot, args)  # bad trajectory flags or URDF velocity limits: exit 2 now
    legs, extras = plan_legs(problem, start, goals, args)
    res = sequence_result(legs, len(goals))
    solved = res.solved and len(legs) == len(goals)
    out = _plan_json(res, legs, start, goals, extras)
    if map_info is not None:
        out["map"] = map_info
    if args.json != "-":
        _print_plan(res, len(goals), len(legs), extras)
        note = first_use_note(args.planner, [leg.planning_time_s for leg in legs])
        if note:
            print(note)
    verified = None
    if request is not None and solved:
        summary = write_trajectory(ctx, [leg.path for leg in legs if leg.path is not None], request)
        out["trajectory"] = summary
        verified = summary["verified"]
    elif request is not None:
        out["trajectory"] = None
        print("ahmp: no trajectory: the plan is not solved", file=sys.stderr)
    emit_json(args.json, out)
    return EXIT_SOLVED if solved and verified is not False else EXIT_NOT_SOLVED


# ---------------------------------------------------------------------------- ahmp demo
def _demo_goals(folder: Path, wholebody: bool = False) -> list[np.ndarray]:
    import numpy as np
    import yaml

    name = "tank_wholebody_goals.yaml" if wholebody else "tank_goals.yaml"
    doc = yaml.safe_load((folder / "scenes" / name).read_text())
    return [np.asarray(g, dtype=float) for g in doc["goals"]]


def _demo_rrtconnect(problem: Problem, goals: Sequence[np.ndarray], time_limit: float) -> list[PlanResult]:
    """OMPL RRTConnect leg by leg (a failed leg is skipped, the next starts where the last ended)."""
    legs: list[PlanResult] = []
    current = problem.home
    for g in goals:
        res = plan_legs_ompl(problem.context, current, [g], planner="rrtconnect", time_limit=time_limit)[0]
        legs.append(res)
        if res.solved:
            current = g
    return legs


def _demo_ahmp_pass(planner: AHMP, problem: Problem, goals: Sequence[np.ndarray], time_limit: float,
                    name: str) -> tuple[dict[str, Any], list[np.ndarray]]:
    """One AHMP pass through the goals: its JSON part and its legs' paths."""
    ctx = problem.context
    legs = planner.plan_sequence(problem.home, list(goals), time_limit=time_limit)
    ok = all(leg.solved for leg in legs) and len(legs) == len(goals)
    if ok and not all(leg.path is not None and ctx.path_is_valid(leg.path) for leg in legs):
        raise AHMPError("an AHMP path failed the independent re-check")  # never expected
    sources: dict[str, int] = {}
    for leg in legs:
        sources[str(leg.source)] = sources.get(str(leg.source), 0) + 1
    total = sum(leg.time_s for leg in legs)
    print(f"  AHMP {name}: {sum(leg.solved for leg in legs)}/{len(goals)} goals, total planning "
          f"{total * 1e3:.1f} ms, {sum(leg.expansions for leg in legs)} A* expansions, sources "
          + ", ".join(f"{k} {v}" for k, v in sorted(sources.items())))
    part = {"legs": [leg.to_dict() for leg in legs], "ok": ok, "time_s": total}
    return part, [leg.path for leg in legs if leg.path is not None]


def run_demo(
    *, seed: int = 0, time_limit: float = 2.0, samples: int = 3000, trajectory: str | None = None,
    plot: str | None = None, json_out: str | None = None, wholebody: bool = False,
) -> int:
    """The UVMS in the tank: home through the shipped goals with OMPL's RRTConnect, then with
    AHMP (PRM's seeded roadmap built in batches, first pass by search, second pass from the Heuristic
    Motion Space), and AHMP's sequence time-parameterized with Ruckig, verified at 1 kHz with the
    other collision backend. ``wholebody``: the whole-body UVMS (vehicle x, y, heave, yaw + arm)
    through goals across the tank that the arm cannot reach from home, the trajectory with the
    vehicle's acceleration and jerk limits. Returns the exit code."""
    import numpy as np

    from ..planner import AHMP, AHMPOptions
    from ..resources import data_dir, wholebody_robot
    from ..space import load_problem, seed_ompl
    from ..trajectory import TrajectoryOptions

    seed_ompl(seed)
    with quiet_third_party_logs():
        problem = load_problem(wholebody_robot() if wholebody else None)
    ctx = problem.context
    goals = _demo_goals(data_dir(), wholebody)
    ctx.validate(problem.home, "home")
    t_all = time.perf_counter()
    print(f"UVMS demo: {ctx.robot.urdf_path.name} in scene {ctx.scene.name!r} ({len(ctx.scene)} obstacles), "
          f"joints {', '.join(ctx.robot.joint_names)}; {len(goals)} goals from home")
    report: dict[str, Any] = {"joint_names": list(ctx.robot.joint_names)}
    rrt_legs = _demo_rrtconnect(problem, goals, time_limit)
    rrt_ok = sum(r.solved for r in rrt_legs)
    print(f"  OMPL RRTConnect: {rrt_ok}/{len(goals)} goals, total planning "
          f"{sum(r.planning_time_s for r in rrt_legs) * 1e3:.0f} ms, path length "
          f"{sum(r.path_length or 0.0 for r in rrt_legs):.2f}")
    report["rrtconnect"] = [r.to_dict() for r in rrt_legs]

    planner = AHMP(ctx.si, AHMPOptions(max_samples=samples, seed=seed), context=ctx)
    t0 = time.perf_counter()
    update, stop = progress_reporter("growing roadmap", samples, unit="milestones", phases=ROADMAP_PHASES)
    try:
        rm = planner.ensure_roadmap(progress=update)
    finally:
        stop()
    print(f"  AHMP roadmap: {rm.n_vertices} milestones, {rm.n_edges} edges (PRM's roadmap for the seed, built in batches) in "
          f"{time.perf_counter() - t0:.1f} s")
    passes = []
    for name in ("first pass", "second pass"):
        part, last_paths = _demo_ahmp_pass(planner, problem, goals, time_limit, name)
        passes.append(part)
    report["ahmp"] = passes
    ok = bool(passes[-1]["ok"])
    if wholebody and ok:
        moved = max(float(np.abs(np.diff(p[:, :2], axis=0)).sum()) for p in last_paths)
        print(f"  vehicle: largest horizontal travel of a leg {moved:.2f} m")
    if ok:
        default_plot = Path.cwd() / DEMO_PLOT
        if plot is None:
            default_plot.parent.mkdir(parents=True, exist_ok=True)
        picture = str(default_plot) if plot is None else plot
        acc, jerk, source = trajectory_limits(ctx.robot)  # the vehicle's own limits on the whole-body UVMS
        request = TrajectoryRequest(TrajectoryOptions(mode="blend", control_rate_hz=DEMO_RATE_HZ, max_acceleration=acc,
                                                      max_jerk=jerk),
                                    trajectory=trajectory, plot=picture, verify=True, label="ahmp (blend)",
                                    limits_source=source)
        report["trajectory"] = write_trajectory(ctx, last_paths, request)
        ok = bool(report["trajectory"]["verified"])
        print(f"  picture: {picture} (positions, velocities, accelerations per joint, limits dashed, goals "
              f"dotted{'' if plot else '; --plot FILE to choose'})")
    print(f"done in {time.perf_counter() - t_all:.1f} s; every path re-checked collision-free")
    print(f"  sources: direct = one straight motion, reuse = a cached path (no search), highway = joined onto a "
          f"cached path, search = A* on the roadmap; see {GUIDE}")
    emit_json(json_out, report)
    return EXIT_SOLVED if ok and rrt_ok == len(goals) else EXIT_NOT_SOLVED


def cmd_demo(args: argparse.Namespace) -> int:
    """``ahmp demo``."""
    if not (math.isfinite(args.time) and args.time > 0):
        raise InputError(f"--time must be a positive number of seconds, got {args.time}")
    if args.samples < 1:
        raise InputError(f"--samples must be >= 1, got {args.samples}")
    return run_demo(seed=args.seed, time_limit=args.time, samples=args.samples, trajectory=args.trajectory,
                    plot=args.plot, json_out=args.json, wholebody=args.wholebody)


# ---------------------------------------------------------------------------- entry points
def _configure_logging(verbose: int) -> None:
    from ompl import util as ou

    level = logging.WARNING if verbose == 0 else logging.INFO if verbose == 1 else logging.DEBUG
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    ou.setLogLevel(ou.LOG_ERROR if verbose == 0 else ou.LOG_INFO if verbose == 1 else ou.LOG_DEBUG)


def dispatch(args: argparse.Namespace) -> int:
    """Check every path argument, run the command; a failed command's new outputs are removed."""
    fresh = check_paths(args, getattr(args, "paths", ()))
    try:
        if uses_kernels(args):
            announce_and_compile()  # a first run says it compiles, with progress, not a silent minute
        return int(args.func(args))
    except BaseException:
        remove_new_outputs(fresh)
        raise


def run(argv: Sequence[str] | None = None) -> int:
    """Run the command line in-process and return the exit code (used by tests)."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help or a usage error
        return int(exc.code or 0)
    _configure_logging(args.verbose)
    try:
        if getattr(args, "config_parser", None) is not None:
            try:
                args = apply_config(argv, parser, args)
            except SystemExit as exc:  # a usage error once the file's values are in
                return int(exc.code or 0)
        elif getattr(args, "command", None) == "bench" and str(args.config).endswith(TEAM_FILE_SUFFIXES):
            read_team_file(args, sys.argv[1:] if argv is None else argv, config_parser(" bench"))
        return dispatch(args)
    except (InputError, StoreError) as exc:
        print(f"ahmp: error: {one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except AHMPError as exc:
        print(f"ahmp: {type(exc).__name__}: {one_line(exc)}", file=sys.stderr)
        return EXIT_NOT_SOLVED
    except KeyboardInterrupt:
        print("ahmp: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:  # a bug: one line for users, the traceback with -vv
        logger.debug("internal error", exc_info=True)
        print(f"ahmp: internal error: {type(exc).__name__}: {one_line(exc)} (run with -vv for the traceback)",
              file=sys.stderr)
        return EXIT_NOT_SOLVED


def main(argv: Sequence[str] | None = None) -> None:
    """Console entry point. Exits without interpreter finalization so that nanobind's
    'leaked instance' diagnostics (harmless, from OMPL's bindings) never reach users."""
    code = run(argv)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


__all__ = ["EXIT_BAD_INPUT", "EXIT_NOT_SOLVED", "EXIT_SOLVED", "build_parser", "main", "run", "run_demo"]
