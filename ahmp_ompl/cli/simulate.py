"""``ahmp simulate``: execute a planned trajectory in a simulator and report what happened.

``ahmp simulate --engine mujoco --trajectory T.json [--robot URDF] [--scene S.yaml]
[--current SPEED[,HEADING_DEG]] [--visibility V] [--seed N] [--json OUT.json]`` runs the
JointTrajectory JSON that ``ahmp plan --trajectory`` writes once in the MuJoCo UVMS
(:mod:`ahmp_ompl.sim.mujoco_uvms`: a free-floating BlueROV2 Heavy holding station in the current
while the arm tracks the trajectory) and writes ``success``, ``contact``, ``contact_pairs``,
``tcp_error_m`` and ``max_vehicle_offset_m``. ``--engine model`` runs the project's disturbance
model (:mod:`ahmp_ompl.sim.disturbance`) instead. Exit 0 success, 1 failure, 2 bad input
(including MuJoCo not installed).

The MuJoCo engine imports ``mujoco`` only when it runs: ``import ahmp_ompl`` and ``ahmp --help``
never load it.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import InputError
from ..resources import default_robot, default_scene
from .common import (
    EXIT_NOT_SOLVED,
    EXIT_SOLVED,
    JSON_OUT,
    JSON_SUFFIXES,
    PathArg,
    PathKind,
    add_json_arg,
    emit_json,
)

if TYPE_CHECKING:  # the parser imports this module: numpy loads when a command runs
    import numpy as np

#: Engines of ``ahmp simulate``.
ENGINES = ("mujoco", "model")
#: Path arguments, checked before any work.
SIMULATE_PATHS = (
    PathArg("trajectory", "--trajectory", PathKind.TEXT_INPUT, what="trajectory", suffixes=JSON_SUFFIXES),
    PathArg("robot", "--robot", PathKind.TEXT_INPUT, what="URDF"),
    PathArg("scene", "--scene", PathKind.TEXT_INPUT, what="scene", keywords=("none",)),
    JSON_OUT,
)
#: Rate at which the trajectory's points are interpolated for the engines, Hz (the control rate).
SAMPLE_RATE_HZ = 50.0


def add_simulate_subcommand(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Register ``ahmp simulate``."""
    p = sub.add_parser(
        "simulate",
        help="execute a planned trajectory in MuJoCo (a BlueROV2 Heavy in a current) and report contacts "
        "and the tool's error",
        description="Execute the JointTrajectory JSON written by `ahmp plan --trajectory` once. --engine mujoco "
        "(default): a free-floating BlueROV2 Heavy with buoyancy, MuJoCo's fluid model, 8 thrusters and a "
        "station-keeping PID on a noisy pose estimate, the arm's joints as position servos, the current as "
        "the medium velocity; fails on a contact between the robot and the scene or with the tool more than "
        "0.25 m from its goal (needs `pip install 'ahmp_ompl[sim]'`). --engine model: the project's "
        "disturbance model. Exit 0 success, 1 failure, 2 bad input.",
    )
    p.add_argument("--engine", choices=ENGINES, default="mujoco", help="simulator (default mujoco)")
    p.add_argument("--trajectory", required=True, metavar="T.json", help="JointTrajectory JSON (ahmp plan --trajectory)")
    p.add_argument("--robot", metavar="URDF", help="robot description (default: the shipped uvms.urdf)")
    p.add_argument("--scene", metavar="S.yaml", help="scene YAML, or 'none' for open water (default: the tank)")
    p.add_argument("--current", default="0", metavar="SPEED[,HEADING_DEG]",
                   help="current speed (m/s) and heading (degrees from the world x axis towards y; default 0)")
    p.add_argument("--visibility", type=float, default=1.0, metavar="V",
                   help="visibility in [0, 1] (1 clear water; lower makes the pose estimate noisier)")
    p.add_argument("--seed", type=int, default=0, metavar="N", help="seed of the turbulence and sensor noise")
    add_json_arg(p, "the outcome")
    p.set_defaults(func=cmd_simulate, paths=SIMULATE_PATHS)


def _load_trajectory(path: str) -> tuple[list[str], np.ndarray, np.ndarray]:
    """Joint names, times (T,) and positions (T, d) of a JointTrajectory JSON, interpolated at
    :data:`SAMPLE_RATE_HZ` as a quintic-interpolating controller follows it."""
    import numpy as np

    from ..trajectory.ros import message_arrays, quintic_interpolation

    try:
        doc = json.loads(Path(path).read_text(encoding="utf-8"))
        names = [str(n) for n in doc["joint_names"]]
        times, pos, _, _ = message_arrays(doc)
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise InputError(f"--trajectory {path}: not a JointTrajectory JSON (joint_names, points with positions, "
                         f"velocities, accelerations, time_from_start): {exc}") from None
    if times.size < 1 or pos.shape != (times.size, len(names)) or np.any(np.diff(times) <= 0):
        raise InputError(f"--trajectory {path}: needs points with {len(names)} positions each at increasing times")
    if times.size == 1:
        return names, times, pos
    grid = np.arange(times[0], times[-1] + 1e-9, 1.0 / SAMPLE_RATE_HZ)
    if grid[-1] < times[-1] - 1e-9:
        grid = np.append(grid, times[-1])
    return names, grid, quintic_interpolation(doc, grid)


def _check(args: argparse.Namespace) -> None:
    if not (math.isfinite(args.visibility) and 0.0 <= args.visibility <= 1.0):
        raise InputError(f"--visibility must be in [0, 1], got {args.visibility}")


def _run_mujoco(args: argparse.Namespace, names: list[str], times: np.ndarray, pos: np.ndarray,
                urdf: Path, scene: str | None) -> dict[str, Any]:
    from ..sim.mujoco_uvms import INSTALL_HINT, MujocoUVMS, mujoco_available, parse_current

    current = parse_current(args.current)
    if not mujoco_available():
        raise InputError(f"the mujoco engine needs the mujoco package: {INSTALL_HINT}")
    sim = MujocoUVMS(urdf, scene)
    out = sim.execute(times, pos, names, current=current, visibility=args.visibility, seed=args.seed)
    return out.to_dict()


def _run_model(args: argparse.Namespace, names: list[str], times: np.ndarray, pos: np.ndarray,
               urdf: Path, scene: str | None) -> dict[str, Any]:
    import numpy as np

    from ..belief import Observation
    from ..sim import GOAL_TOLERANCE_M, DisturbanceSimulator, robot_under_test
    from ..sim.mujoco_uvms import parse_current
    from ..space import load_problem

    current = parse_current(args.current)
    problem = load_problem(str(urdf), scene=scene)
    ctx = problem.context
    if list(ctx.robot.joint_names) != names:
        raise InputError(f"the trajectory's joints {names} are not the robot's planning joints "
                         f"{list(ctx.robot.joint_names)}")
    obs = Observation(current_speed=current.speed, visibility=args.visibility)
    sim = DisturbanceSimulator(rng=np.random.default_rng(args.seed))
    o = sim.execute(times, pos, obs, robot_under_test(ctx), GOAL_TOLERANCE_M)
    return {"success": o.success, "contact": o.collided, "contact_pairs": [],
            "first_contact_time_s": o.first_collision_time, "tcp_error_m": o.final_error,
            "max_vehicle_offset_m": o.max_base_offset}


def cmd_simulate(args: argparse.Namespace) -> int:
    """``ahmp simulate``."""
    _check(args)
    urdf = Path(args.robot) if args.robot else default_robot()
    scene: str | None
    if args.scene is None:
        scene = str(default_scene())
    else:
        scene = None if args.scene == "none" else args.scene
    names, times, pos = _load_trajectory(args.trajectory)
    run = _run_mujoco if args.engine == "mujoco" else _run_model
    out = run(args, names, times, pos, urdf, scene)
    out = {"engine": args.engine, "trajectory": args.trajectory, "current": args.current,
           "visibility": args.visibility, "seed": args.seed, **out}
    emit_json(args.json, out)
    verdict = "success" if out["success"] else "failure"
    pairs = ", ".join(out["contact_pairs"]) if out["contact_pairs"] else "none"
    print(f"{verdict}: contact {'yes' if out['contact'] else 'no'} (pairs: {pairs}), tool error "
          f"{out['tcp_error_m']:.3f} m, max vehicle offset {out['max_vehicle_offset_m']:.3f} m",
          file=sys.stderr if args.json == "-" else sys.stdout)
    return EXIT_SOLVED if out["success"] else EXIT_NOT_SOLVED
