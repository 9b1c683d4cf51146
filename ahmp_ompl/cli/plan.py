"""The query of ``ahmp plan``: its start (joint values, an SRDF group state by name, or the
default start), its goal sequence (joint goals or group-state names, a goals file, or end-effector
positions solved by IK) and its legs planned with an OMPL planner or AHMP, joined into one result.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import ConfigurationError, InputError
from .ahmp import plan_legs_ahmp
from .common import PathArg, PathKind, floats, world_to_root
from .facts import DEFAULT_MAP_RESOLUTION

if TYPE_CHECKING:  # imported where a command runs: `ahmp --help` and the parser load none of these
    import numpy as np

    from ..ompl_planners import PlanResult
    from ..space import PlanningContext, Problem
    from ..wholebody_ik import WholeBodyIKOptions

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
                   help=f"octree cell size, m (default {DEFAULT_MAP_RESOLUTION:g})")


def flag_pose(text: str, flag: str) -> np.ndarray:
    """The 4x4 pose of ``--goal-pose`` / ``--map-frame`` text ``x,y,z,qx,qy,qz,qw`` (a unit
    quaternion, see :func:`~ahmp_ompl.octomap.pose_from_xyz_quat`); errors name the flag."""
    from ..octomap import pose_from_xyz_quat

    values = floats(text, flag)
    try:
        return pose_from_xyz_quat(values)
    except InputError as exc:
        raise InputError(f"{flag} {text}: {exc}") from None


def apply_map_args(problem: Problem, args: argparse.Namespace) -> dict[str, object] | None:
    """Add ``--map`` to the problem's scene as an octree obstacle named ``map``; returns what was
    read (file, points, rows, non-finite rows dropped) for the JSON, ``None`` without ``--map``.
    Dropped rows are counted in a warning on stderr; a malformed or empty cloud is an
    :class:`InputError` naming the file."""
    from ..octomap import DEFAULT_RESOLUTION, read_point_cloud

    path = getattr(args, "map", None)
    if path is None:
        if getattr(args, "map_frame", None) is not None or getattr(args, "map_resolution", None) is not None:
            raise InputError("--map-frame and --map-resolution need --map CLOUD")
        return None
    pose = flag_pose(args.map_frame, "--map-frame") if args.map_frame else None
    res = DEFAULT_RESOLUTION if args.map_resolution is None else float(args.map_resolution)
    cloud = read_point_cloud(path)
    if cloud.dropped:
        print(f"ahmp: warning: --map {path}: dropped {cloud.dropped} of {cloud.rows} points with NaN or inf "
              f"coordinates; mapping the other {len(cloud.points)}", file=sys.stderr)
    scene = problem.context.scene
    name = "map" if "map" not in scene else "cli_map"
    scene.add_map(name, cloud.points, pose=pose, resolution=res)
    return cloud.to_dict()


def load_goals_file(path: str, dof: int) -> list[np.ndarray]:
    """Goals from a YAML/JSON file: a list of configurations, or a mapping with a ``goals`` list."""
    import numpy as np
    import yaml

    from ..space import check_text_file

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


def named_or_values(problem: Problem, text: str, flag: str) -> tuple[np.ndarray, str | None]:
    """``--start``/``--goal`` text as a configuration: an SRDF group state's name or comma-separated
    joint values; returns the (unvalidated) configuration and the state's name (``None`` for
    values)."""
    import numpy as np

    name = text.strip()
    if name in problem.named_states:
        return np.asarray(problem.named_states[name], dtype=float), name
    if name and not name[0].isdigit() and name[0] not in "+-.," and "," not in name:
        known = ", ".join(problem.named_states) or "none"
        where = f" of {problem.srdf.name}" if problem.srdf is not None else " (no SRDF found; give one with --srdf)"
        raise InputError(f"{flag} {name!r} is not a group_state{where}; named states: {known}; "
                         "or give joint values Q1,Q2,..")
    return floats(text, f"{flag} {text}"), None


def _first_outside(problem: Problem, q: np.ndarray) -> str | None:
    """The first planning joint whose value in ``q`` lies outside its limits, with the limits."""
    robot = problem.context.robot
    for k, name in enumerate(robot.joint_names):
        if not robot.continuous[k] and not (robot.lower[k] <= q[k] <= robot.upper[k]):
            return f"joint {name!r} limits [{robot.lower[k]:g}, {robot.upper[k]:g}]"
    return None


def start_from_args(problem: Problem, args: argparse.Namespace) -> tuple[np.ndarray, str]:
    """The validated start of ``ahmp plan`` and where it came from (for the user).

    ``--start`` gives joint values or a group state's name; without it the SRDF state chosen by
    :func:`~ahmp_ompl.srdf.choose_home` is used, else the zero configuration, which must lie
    within the limits: a start outside them is an error naming the joint, never clipped.
    """
    import numpy as np

    ctx = problem.context
    if args.start:
        q, name = named_or_values(problem, args.start, "--start")
        what = f"start (group_state {name!r})" if name else "start"
        return ctx.validate(q, what), f"group_state {name!r} of {problem.srdf.name}" if name and problem.srdf else "--start values"
    if problem.home_name is not None and problem.srdf is not None:
        label = f"group_state {problem.home_name!r} of {problem.srdf.name}"
        try:
            return ctx.validate(problem.home, f"start ({label})"), label
        except ConfigurationError as exc:
            valid = [n for n, q in problem.named_states.items() if n != problem.home_name and state_problem(ctx, q) is None]
            hint = (f"--start NAME with a valid named state ({', '.join(valid)})" if valid
                    else "--start (no named state is valid)")
            raise ConfigurationError(f"{exc}; the default start cannot be used: give {hint} or "
                                     "--start Q1,Q2,..") from exc
    zero = np.zeros(ctx.dof)
    outside = _first_outside(problem, zero)
    if outside is not None:
        raise InputError(
            f"no --start and no SRDF group_state: the zero configuration is outside the {outside}; "
            "give --start Q1,Q2,.. or an SRDF with a group_state (--srdf)"
        )
    return ctx.validate(zero, "start (zero configuration)"), "the zero configuration (no SRDF group_state)"


def state_problem(ctx: PlanningContext, q: np.ndarray) -> str | None:
    """Why planning configuration ``q`` cannot be a start or goal (outside the limits, in
    collision, within the safety margins), ``None`` when it can."""
    try:
        ctx.validate(q, "state")
    except ConfigurationError as exc:
        return str(exc).removeprefix("state: ").removeprefix("state configuration is ")
    return None


def group_note(problem: Problem) -> str | None:
    """The line ``ahmp plan`` prints when the planning group was chosen by default (a robot with
    a hand plans its arm), ``None`` otherwise."""
    if not problem.hand_joints or problem.srdf is None:
        return None
    held = problem.context.robot.fixed_values
    hand = ", ".join(f"{j} held at {held.get(j, 0.0):g}" for j in problem.hand_joints)
    return (f"planning group {problem.group!r} of {problem.srdf.name} (the default on a robot with a hand: "
            f"{hand}; --group NAME or --joints J1,J2,.. to move it)")


def roadmap_seed_pool(problem: Problem, args: argparse.Namespace) -> np.ndarray | None:
    """The milestones of the ``--store`` roadmap (valid configurations: IK seeds near a pose
    goal), ``None`` without a store, a roadmap, or one of this robot's planning joints."""
    import numpy as np

    from ..store import ExperienceStore  # noqa: PLC0415 - only for pose goals with a store

    store = getattr(args, "store", None)
    if args.planner != "ahmp" or not store or not Path(store).is_file():
        return None
    try:
        with ExperienceStore.open_existing(store) as st:
            if tuple(st.fingerprint.joint_names) != problem.context.robot.joint_names:
                return None  # the planner names the mismatch when it opens the store
            found = st.load_roadmap()
    except InputError:
        return None  # the planner reports what is wrong with the store when it opens it
    if found is None or "vertices" not in found[0]:
        return None
    return np.asarray(found[0]["vertices"], dtype=float)


def goals_from_args(problem: Problem, args: argparse.Namespace, start: np.ndarray) -> list[np.ndarray]:
    """The goal sequence of ``ahmp plan`` (repeated --goal, --goals FILE, or repeated --goal-xyz),
    each validated. Position goals are solved by IK from the previous goal (the start for the
    first one); with a ``--store`` roadmap its milestones nearest to the target seed the IK."""
    import numpy as np

    from ..ik import solve_position_ik
    from ..wholebody_ik import solve_wholebody_ik

    ctx = problem.context
    joint_goals = list(args.goal or [])
    xyz_goals = list(args.goal_xyz or [])
    pose_goals = list(getattr(args, "goal_pose", None) or [])
    file_goals = load_goals_file(args.goals, ctx.dof) if args.goals else []
    if sum(bool(g) for g in (joint_goals or file_goals, xyz_goals, pose_goals)) > 1:
        raise InputError("give one kind of goal: --goal/--goals, --goal-xyz or --goal-pose (each repeatable), not both")
    if not joint_goals and not xyz_goals and not file_goals and not pose_goals:
        raise InputError("a goal is required: --goal Q1,Q2,.., --goals FILE, --goal-xyz X,Y,Z or "
                         "--goal-pose X,Y,Z,QX,QY,QZ,QW")
    ik_options = _ik_options(args)
    many = len(joint_goals) + len(xyz_goals) + len(pose_goals) > 1
    goals: list[np.ndarray] = []
    for n, text in enumerate(joint_goals):
        q, state = named_or_values(problem, text, "--goal")
        what = (f"goal {n + 1}" if many else "goal") + (f" (group_state {state!r})" if state else "")
        goals.append(np.asarray(ctx.validate(q, what)))
    for n, q in enumerate(file_goals):
        goals.append(np.asarray(ctx.validate(q, f"goal {len(joint_goals) + n + 1} of {args.goals}")))
    link = args.ee_link or ctx.robot.default_ee_link()
    targets = position_targets(problem, link, xyz_goals, pose_goals)  # every target checked before any IK
    pool = roadmap_seed_pool(problem, args) if (xyz_goals and ctx.vehicle_joints) or pose_goals else None
    reference = start
    for target in targets:
        if target.shape == (3,) and not ctx.vehicle_joints:
            sols = solve_position_ik(ctx.checker, link, target, reference=reference, rng=args.seed)
        else:  # a pose, or a vehicle: whole-body IK, arm first, vehicle near its hover point
            sols = solve_wholebody_ik(ctx.checker, link, target, reference=reference,
                                      vehicle_joints=ctx.vehicle_joints, options=ik_options, rng=args.seed,
                                      seed_pool=pool)
        reference = np.asarray(sols[0])
        goals.append(reference)
    return goals


def position_targets(problem: Problem, link: str, xyz_goals: Sequence[str], pose_goals: Sequence[str]) -> list[np.ndarray]:
    """The IK targets of ``--goal-xyz`` ((3,) positions) and ``--goal-pose`` ((4, 4) poses), in
    the robot's root frame, each parsed and checked against the link's reach
    (:func:`~ahmp_ompl.reach.check_reach`) before any IK runs."""
    import numpy as np

    from ..reach import check_reach

    robot = problem.context.robot
    robot.frame_id(link)  # an unknown --ee-link: the error lists the links
    targets: list[np.ndarray] = []
    for text in xyz_goals:
        xyz = floats(text, "--goal-xyz")
        if xyz.size != 3:
            raise InputError(f"--goal-xyz needs 3 values (x,y,z), got {xyz.size}: {text!r}")
        root = np.asarray(world_to_root(problem, xyz), dtype=float)
        check_reach(robot, link, root, f"--goal-xyz {text}")
        targets.append(root)
    for text in pose_goals:
        pose = np.linalg.inv(problem.context.scene.robot_pose.matrix()) @ flag_pose(text, "--goal-pose")
        check_reach(robot, link, pose[:3, 3], f"--goal-pose {text}")
        targets.append(pose)
    return targets


def _ik_options(args: argparse.Namespace) -> WholeBodyIKOptions:
    """Whole-body IK options of ``--goal-tolerance POS,ANG`` (default 1 mm, 0.01 rad)."""
    from ..wholebody_ik import WholeBodyIKOptions

    text = getattr(args, "goal_tolerance", None)
    if text is None:
        return WholeBodyIKOptions()
    vals = floats(text, "--goal-tolerance")
    if vals.size != 2 or not all(v > 0 for v in vals):
        raise InputError(f"--goal-tolerance needs 2 positive values (metres, radians), got {text!r}")
    return WholeBodyIKOptions(position_tolerance=float(vals[0]), orientation_tolerance=float(vals[1]))


def plan_legs_ompl(
    ctx: PlanningContext, start: np.ndarray, goals: Sequence[np.ndarray], *, planner: str, time_limit: float,
    simplify: bool = True,
) -> list[PlanResult]:
    """Plan start → goals[0] → goals[1] → ... with an OMPL planner, each leg with the full
    ``time_limit`` and starting at the previous goal. Stops after the first leg that is not
    solved, so the list can be shorter than ``goals``."""
    from ..ompl_planners import plan_with_ompl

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
    """The legs of ``ahmp plan`` with ``--planner``; the extras of an AHMP run (else ``None``).
    An OMPL planner's solved legs are shortened (:func:`shorten_legs`) unless ``--no-simplify``.
    AHMP shortens its paths itself, before it caches them (``AHMPOptions.shorten``; off with
    ``--no-simplify``), and returns them as its motion memory holds them: each names the cached
    primitive it is, and the outcome ``ahmp record`` stores against that primitive must be the
    outcome of the path that was executed."""
    if args.planner == "ahmp":
        return plan_legs_ahmp(problem, start, list(goals), args)
    legs = plan_legs_ompl(
        problem.context, start, goals, planner=args.planner, time_limit=args.time, simplify=not args.no_simplify
    )
    if not getattr(args, "no_simplify", False):
        legs = shorten_legs(problem.context, legs, seed=int(args.seed))
    return legs, None


def shorten_legs(ctx: PlanningContext, legs: Sequence[PlanResult], *, seed: int = 0) -> list[PlanResult]:
    """Each solved leg with its path shortened (:func:`ahmp_ompl.shortening.shorten_path`:
    collision-checked at the certified motion step, the vehicle's travel weighed more than the
    arm's); the planning time includes the shortening."""
    from ..shortening import ShortenOptions, shorten_path

    out = []
    for leg in legs:
        if not leg.solved or leg.path is None or len(leg.path) <= 2:
            out.append(leg)
            continue
        t0 = time.perf_counter()
        path = shorten_path(ctx, leg.path, options=ShortenOptions(seed=seed))
        out.append(dataclasses.replace(leg, path=path,
                                       planning_time_s=leg.planning_time_s + time.perf_counter() - t0))
    return out


def sequence_result(legs: Sequence[PlanResult], n_goals: int) -> PlanResult:
    """One PlanResult for a goal sequence: the legs' paths joined (the junction waypoint once),
    exact_solution only if every goal was reached, the planning times summed."""
    import numpy as np

    from ..ompl_planners import PlanResult
    from ..results import Status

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


__all__ = [
    "MAP_PATHS",
    "add_map_args",
    "apply_map_args",
    "flag_pose",
    "goals_from_args",
    "group_note",
    "state_problem",
    "load_goals_file",
    "named_or_values",
    "plan_legs",
    "plan_legs_ompl",
    "position_targets",
    "sequence_result",
    "shorten_legs",
    "start_from_args",
]
