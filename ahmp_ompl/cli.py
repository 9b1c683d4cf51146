"""The ``ahmp`` command.

``ahmp plan`` plans a query on a robot from any URDF in a scene with an OMPL planner (or AHMP);
``ahmp demo`` runs the UVMS demo on the shipped robot and tank. Exit codes: 0 solved, 1 not
solved, 2 bad input (one line on stderr naming what is wrong, never a traceback).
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

from .errors import AHMPError, ConfigurationError, InputError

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
        description="Plan from a start configuration to one goal (joint values or an end-effector "
        "position solved by IK). Exit 0 solved, 1 not solved, 2 bad input.",
    )
    _add_robot_args(p)
    q = p.add_argument_group("query")
    q.add_argument("--start", metavar="Q1,Q2,..", help="start joint values (default: the robot's home)")
    q.add_argument("--goal", metavar="Q1,Q2,..", help="goal joint values, in planning-joint order")
    q.add_argument("--goal-xyz", metavar="X,Y,Z", help="goal end-effector position in the world frame (m)")
    q.add_argument("--ee-link", metavar="LINK", help="end-effector link for --goal-xyz (default: tcp or the last link)")
    s = p.add_argument_group("planner")
    s.add_argument(
        "--planner",
        default="rrtconnect",
        choices=("rrt", "rrtconnect", "prm", "prmstar"),
        help="OMPL planner (default rrtconnect)",
    )
    s.add_argument("--time", type=float, default=5.0, metavar="SECONDS", help="planning time limit (default 5)")
    s.add_argument("--seed", type=int, default=0, help="seed of OMPL's RNG and of IK (default 0)")
    s.add_argument("--no-simplify", action="store_true", help="return the planner's raw path")
    o = p.add_argument_group("output")
    o.add_argument("--json", metavar="OUT.json", help="write the result as JSON ('-' for stdout)")
    p.set_defaults(func=cmd_plan)

    d = sub.add_parser(
        "demo",
        help="run the UVMS demo: plan through the shipped goals in the test tank",
        description="Plans the UVMS (BlueROV2 Heavy + Alpha 5) from home through typical goals in the "
        "shipped test tank with RRTConnect, re-checks every path and prints a summary.",
    )
    d.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    d.add_argument("--time", type=float, default=2.0, metavar="SECONDS", help="time limit per goal (default 2)")
    d.add_argument("--json", metavar="OUT.json", help="write the results as JSON")
    d.set_defaults(func=cmd_demo)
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
    if srdf.is_file():
        from .srdf import read_group_state

        home = read_group_state(srdf, "home", robot)
    reference = home if home is not None else robot.home()
    ctx = PlanningContext(
        robot,
        scene,
        collision=CollisionOptions(backend=args.backend, srdf=srdf if srdf.is_file() else None),
        options=SpaceOptions(motion_resolution=args.resolution),
        reference=reference,
    )
    ctx.home = reference  # type: ignore[attr-defined]
    return ctx


def _world_to_root(ctx: Any, xyz: np.ndarray) -> np.ndarray:
    m = np.linalg.inv(ctx.scene.robot_pose.matrix())
    return np.asarray(m[:3, :3] @ xyz + m[:3, 3])


def _goal_from_args(ctx: Any, args: argparse.Namespace, start: np.ndarray) -> np.ndarray:
    from .ik import solve_position_ik

    if args.goal and args.goal_xyz:
        raise InputError("give either --goal or --goal-xyz, not both")
    if args.goal:
        return np.asarray(ctx.validate(_floats(args.goal, "--goal"), "goal"))
    if args.goal_xyz:
        xyz = _floats(args.goal_xyz, "--goal-xyz")
        if xyz.size != 3:
            raise InputError(f"--goal-xyz needs 3 values (x,y,z), got {xyz.size}")
        link = args.ee_link or ctx.robot.default_ee_link()
        sols = solve_position_ik(ctx.checker, link, _world_to_root(ctx, xyz), reference=start, rng=args.seed)
        return np.asarray(sols[0])
    raise InputError("a goal is required: --goal Q1,Q2,.. or --goal-xyz X,Y,Z")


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


# ---------------------------------------------------------------------------- commands
def cmd_plan(args: argparse.Namespace) -> int:
    """``ahmp plan``."""
    from .space import seed_ompl

    if not (math.isfinite(args.time) and args.time > 0):
        raise InputError(f"--time must be a positive number of seconds, got {args.time}")
    seed_ompl(args.seed)
    ctx = load_context(args)
    start = ctx.validate(_floats(args.start, "--start"), "start") if args.start else ctx.validate(ctx.home, "start (home)")
    goal = _goal_from_args(ctx, args, start)
    res = ctx.plan(start, goal, planner=args.planner, time_limit=args.time, simplify=not args.no_simplify)
    out = res.to_dict()
    out["start"] = start.tolist()
    out["goal"] = goal.tolist()
    _emit_json(args.json, out)
    if args.json != "-":
        if res.path is not None:
            print(
                f"{res.status}: {res.planner} found a path of {len(res.path)} waypoints, length "
                f"{res.path_length:.3f}, in {res.planning_time_s:.3f} s"
            )
        else:
            print(f"{res.status}: {res.planner} found no path in {res.planning_time_s:.3f} s")
    return EXIT_SOLVED if res.solved else EXIT_NOT_SOLVED


def cmd_demo(args: argparse.Namespace) -> int:
    """``ahmp demo``: the UVMS in the tank, home through the shipped goals."""
    from .resources import data_dir
    from .space import seed_ompl

    seed_ompl(args.seed)
    ns = argparse.Namespace(
        robot=None, scene=None, joints=None, hold=None, package_dir=[], srdf=None, backend="coal", resolution=0.02
    )
    ctx = load_context(ns)
    goals = _demo_goals(data_dir())
    current = ctx.validate(ctx.home, "home")
    legs = []
    ok = True
    t0 = time.perf_counter()
    print(f"UVMS demo: {ctx.robot.urdf_path.name} in scene {ctx.scene.name!r} ({len(ctx.scene)} obstacles), "
          f"joints {', '.join(ctx.robot.joint_names)}")
    for i, g in enumerate(goals):
        res = ctx.plan(current, g, planner="rrtconnect", time_limit=args.time)
        ee = ctx.robot.link_position(g, ctx.robot.default_ee_link())
        line = f"  goal {i + 1}/{len(goals)} tcp at ({ee[0]:+.2f}, {ee[1]:+.2f}, {ee[2]:+.2f}): {res.status}"
        if res.path is not None:
            line += f", {len(res.path)} waypoints, length {res.path_length:.2f}, {res.planning_time_s * 1e3:.0f} ms"
        print(line)
        legs.append(res.to_dict())
        if not res.solved:
            ok = False
            continue
        current = g
    print(f"{sum(1 for leg in legs if leg['status'] == 'exact_solution')}/{len(goals)} goals reached, "
          f"every path re-checked collision-free; total {time.perf_counter() - t0:.2f} s")
    _emit_json(args.json, {"legs": legs})
    return EXIT_SOLVED if ok else EXIT_NOT_SOLVED


def _demo_goals(folder: Path) -> list[np.ndarray]:
    import yaml

    doc = yaml.safe_load((folder / "scenes" / "tank_goals.yaml").read_text())
    return [np.asarray(g, dtype=float) for g in doc["goals"]]


# ---------------------------------------------------------------------------- entry points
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
    except (InputError, ConfigurationError) as exc:
        print(f"ahmp: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except AHMPError as exc:
        print(f"ahmp: {type(exc).__name__}: {exc}", file=sys.stderr)
        return EXIT_NOT_SOLVED
    except KeyboardInterrupt:
        print("ahmp: interrupted", file=sys.stderr)
        return 130


def main(argv: Sequence[str] | None = None) -> None:
    """Console entry point. Exits without interpreter finalization so that nanobind's
    'leaked instance' diagnostics (harmless, from OMPL's bindings) never reach users."""
    code = run(argv)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":  # pragma: no cover
    main()
