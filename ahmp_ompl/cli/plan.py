"""The query of ``ahmp plan``: its goal sequence (joint goals, a goals file, or end-effector
positions solved by IK) and its legs planned with an OMPL planner or AHMP, joined into one result.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import yaml

from ..errors import InputError
from ..ik import solve_position_ik
from ..octomap import DEFAULT_RESOLUTION, load_points, pose_from_xyz_quat
from ..ompl_planners import PlanResult, plan_with_ompl
from ..results import Status
from ..space import PlanningContext, Problem, check_text_file
from .ahmp import plan_legs_ahmp
from .common import PathArg, PathKind, floats, world_to_root

#: The path arguments of :func:`add_map_args`.
MAP_PATHS = (PathArg("map", "--map", PathKind.FILE_INPUT, "point cloud"),)


def add_map_args(p: argparse.ArgumentParser) -> None:
    """``--map CLOUD [--map-frame x,y,z,qx,qy,qz,qw] [--map-resolution M]``."""
    g = p.add_argument_group("point-cloud map")
    g.add_argument("--map", metavar="CLOUD", help="point cloud obstacles (.npy, .ply, .pcd), added to the scene "
                   "as an occupancy octree (with --scene none: the cloud is the whole world)")
    g.add_argument("--map-frame", metavar="X,Y,Z,QX,QY,QZ,QW", help="pose of the cloud's (sensor) frame in the "
                   "world (default: the points are in the world frame)")
    g.add_argument("--map-resolution", type=float, default=None, metavar="M",
                   help=f"octree cell size, m (default {DEFAULT_RESOLUTION:g})")


def apply_map_args(problem: Problem, args: argparse.Namespace) -> None:
    """Add ``--map`` to the problem's scene as an octree obstacle named ``map``."""
    path = getattr(args, "map", None)
    if path is None:
        if getattr(args, "map_frame", None) is not None or getattr(args, "map_resolution", None) is not None:
            raise InputError("--map-frame and --map-resolution need --map CLOUD")
        return
    pose = pose_from_xyz_quat(floats(args.map_frame, "--map-frame").tolist()) if args.map_frame else None
    res = DEFAULT_RESOLUTION if args.map_resolution is None else float(args.map_resolution)
    scene = problem.context.scene
    name = "map" if "map" not in scene else "cli_map"
    scene.add_map(name, load_points(path), pose=pose, resolution=res)


def load_goals_file(path: str, dof: int) -> list[np.ndarray]:
    """Goals from a YAML/JSON file: a list of configurations, or a mapping with a ``goals`` list."""
    p: Path = check_text_file(path, "goals")
    try:
        doc = yaml.safe_load(p.read_text(encoding="utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: not valid YAML/JSON: {exc}") from exc
    goals = doc.get("goals") if isinstance(doc, dict) else doc
    if not isinstance(goals, list) or not goals:
        raise InputError(f"{path}: expected a non-empty list of goals (or a mapping with 'goals')")
    out = []
    for i, g in enumerate(goals):
        if not isinstance(g, list) or len(g) != dof or not all(isinstance(v, int | float) for v in g):
            raise InputError(f"{path}: goal #{i} must be a list of {dof} numbers, got {g!r}")
        out.append(np.asarray(g, dtype=float))
    return out


def goals_from_args(problem: Problem, args: argparse.Namespace, start: np.ndarray) -> list[np.ndarray]:
    """The goal sequence of ``ahmp plan`` (repeated --goal, --goals FILE, or repeated --goal-xyz),
    each validated. Position goals are solved by IK from the previous goal (the start for the
    first one)."""
    ctx = problem.context
    joint_goals = list(args.goal or [])
    xyz_goals = list(args.goal_xyz or [])
    file_goals = load_goals_file(args.goals, ctx.dof) if args.goals else []
    if (joint_goals or file_goals) and xyz_goals:
        raise InputError("give either --goal/--goals or --goal-xyz (each repeatable), not both")
    if not joint_goals and not xyz_goals and not file_goals:
        raise InputError("a goal is required: --goal Q1,Q2,.., --goals FILE or --goal-xyz X,Y,Z")
    many = len(joint_goals) + len(xyz_goals) > 1
    goals: list[np.ndarray] = []
    for n, text in enumerate(joint_goals):
        what = f"goal {n + 1}" if many else "goal"
        goals.append(np.asarray(ctx.validate(floats(text, f"--goal {text}"), what)))
    for n, q in enumerate(file_goals):
        goals.append(np.asarray(ctx.validate(q, f"goal {len(joint_goals) + n + 1} of {args.goals}")))
    reference = start
    for text in xyz_goals:
        xyz = floats(text, "--goal-xyz")
        if xyz.size != 3:
            raise InputError(f"--goal-xyz needs 3 values (x,y,z), got {xyz.size}: {text!r}")
        link = args.ee_link or ctx.robot.default_ee_link()
        sols = solve_position_ik(ctx.checker, link, world_to_root(problem, xyz), reference=reference, rng=args.seed)
        reference = np.asarray(sols[0])
        goals.append(reference)
    return goals


def plan_legs_ompl(
    ctx: PlanningContext, start: np.ndarray, goals: Sequence[np.ndarray], *, planner: str, time_limit: float,
    simplify: bool = True,
) -> list[PlanResult]:
    """Plan start → goals[0] → goals[1] → ... with an OMPL planner, each leg with the full
    ``time_limit`` and starting at the previous goal. Stops after the first leg that is not
    solved, so the list can be shorter than ``goals``."""
    legs = []
    current = start
    for goal in goals:
        res = plan_with_ompl(ctx, current, goal, planner=planner, time_limit=time_limit, simplify=simplify)
        legs.append(res)
        if not res.solved:
            break
        current = goal
    return legs


def plan_legs(
    problem: Problem, start: np.ndarray, goals: Sequence[np.ndarray], args: argparse.Namespace
) -> tuple[list[PlanResult], dict[str, object] | None]:
    """The legs of ``ahmp plan`` with ``--planner``; the extras of an AHMP run (else ``None``)."""
    if args.planner == "ahmp":
        return plan_legs_ahmp(problem, start, list(goals), args)
    legs = plan_legs_ompl(
        problem.context, start, goals, planner=args.planner, time_limit=args.time, simplify=not args.no_simplify
    )
    return legs, None


def sequence_result(legs: Sequence[PlanResult], n_goals: int) -> PlanResult:
    """One PlanResult for a goal sequence: the legs' paths joined (the junction waypoint once),
    exact_solution only if every goal was reached, the planning times summed."""
    if n_goals == 1:
        return legs[0]
    status = Status.EXACT_SOLUTION
    if len(legs) < n_goals or not all(leg.solved for leg in legs):
        status = next((leg.status for leg in legs if not leg.solved), Status.TIMEOUT)
    parts: list[np.ndarray] = []
    for leg in legs:
        if leg.path is None:
            break
        parts.append(leg.path if not parts else leg.path[1:])
    path = np.vstack(parts) if parts else None
    return PlanResult(
        status, legs[0].planner, list(legs[0].joint_names), path, float(sum(leg.planning_time_s for leg in legs))
    )


__all__ = ["MAP_PATHS", "add_map_args", "apply_map_args", "goals_from_args", "load_goals_file", "plan_legs", "plan_legs_ompl", "sequence_result"]
