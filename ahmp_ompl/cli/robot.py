"""``ahmp robot``: robot-description tools.

``ahmp robot info URDF [--srdf FILE] [--json OUT|-]`` shows what the planner sees of a robot: its
joints (type, limits, velocity limit, planning / mimic / fixed), its links, the SRDF found and its
named states (which one is the default start), and the self-collision pairs: how many are checked
and each disabled pair with its reason.

``ahmp robot srdf URDF --samples N [--seed S] --out FILE.srdf [--srdf IN|none] [--disable-default
[--default-state NAME]]`` computes the self-collision matrix the way MoveIt's Setup Assistant does
(:mod:`ahmp_ompl.collision.selfcollision`: adjacent links and pairs colliding in every one of N random
configurations; with ``--disable-default`` also pairs in collision in the default pose) and merges
it into the robot's SRDF (:func:`ahmp_ompl.srdf.merge_disabled_collisions`: groups, group states,
end effectors and user entries kept; the computed ``disable_collisions`` replaced), then says which
named states cannot be a start.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import InputError, UnknownNameError
from .common import (
    EXIT_SOLVED,
    JSON_OUT,
    STDOUT,
    PathArg,
    PathKind,
    add_json_arg,
    add_package_dir_arg,
    atomic_write,
    emit_json,
    quiet_third_party_logs,
)
from .plan import group_note, state_problem

if TYPE_CHECKING:  # imported where a command runs: `ahmp --help` and the parser load none of these
    import numpy as np

    from ..robot import RobotModel
    from ..space import Problem

#: Path arguments of ``ahmp robot info``, checked before any work.
ROBOT_INFO_PATHS = (
    PathArg("urdf", "URDF", PathKind.TEXT_INPUT, what="URDF"),
    PathArg("srdf", "--srdf", PathKind.TEXT_INPUT, what="SRDF"),
    PathArg("package_dir", "--package-dir", PathKind.INPUT_DIR),
    JSON_OUT,
)

#: Path arguments of ``ahmp robot srdf``, checked before any work.
ROBOT_SRDF_PATHS = (
    PathArg("urdf", "URDF", PathKind.TEXT_INPUT, what="URDF"),
    PathArg("package_dir", "--package-dir", PathKind.INPUT_DIR),
    PathArg("out", "--out", PathKind.OUTPUT_FILE, suffixes=(".srdf",)),
)

#: ``--srdf`` value of ``ahmp robot srdf`` that starts from an empty SRDF.
NO_SRDF = "none"


def add_robot_subcommand(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Register ``ahmp robot info`` and ``ahmp robot srdf``."""
    robot = sub.add_parser("robot", help="robot-description tools (what the planner sees; self-collision matrix as SRDF)")
    rsub = robot.add_subparsers(dest="robot_command", metavar="ROBOT_COMMAND")
    rsub.required = True
    info = rsub.add_parser(
        "info",
        help="joints, limits, links, named states and self-collision pairs of a URDF (+ SRDF)",
        description="Show what the planner sees of a robot: joints (type, limits, velocity limit; planning, "
        "mimic or fixed), links, the SRDF (found next to the URDF, in ../srdf/ or ../config/) with its "
        "group states and which one is the default start, and the self-collision pairs checked and "
        "disabled, each with its reason. Exit 0, 2 bad input.",
    )
    info.add_argument("urdf", metavar="URDF", help="robot description")
    info.add_argument("--srdf", metavar="SRDF", help="SRDF (default: found next to the URDF, see ahmp plan --help)")
    info.add_argument("--joints", metavar="J1,J2,..", help="planning joints (default: the SRDF's arm group on a "
                      "robot with a hand, else every movable joint)")
    info.add_argument("--group", metavar="NAME", help="plan the joints of this SRDF group (as ahmp plan --group)")
    add_package_dir_arg(info)
    add_json_arg(info, "the information")
    info.set_defaults(func=cmd_robot_info, paths=ROBOT_INFO_PATHS)
    p = rsub.add_parser(
        "srdf",
        help="write the self-collision matrix of a URDF as an SRDF",
        description="Disable adjacent link pairs and pairs in collision in every one of N seeded random "
        "configurations within the joint limits (MoveIt Setup Assistant's method; pairs that are never "
        "in collision stay enabled) and merge them as <disable_collisions> entries into the robot's SRDF: "
        "its groups, group states, end effectors and user entries are kept, the entries MoveIt computes "
        "(Adjacent, Always, Default, Never) and an earlier run's block are replaced. Then says which "
        "named states cannot be a start. Exit 0 written, 2 bad input.",
    )
    p.add_argument("urdf", metavar="URDF", help="robot description")
    p.add_argument("--samples", type=int, required=True, metavar="N", help="random configurations (>= 1)")
    p.add_argument("--seed", type=int, default=0, help="seed of the configurations (default 0)")
    p.add_argument("--out", required=True, metavar="FILE.srdf", help="output SRDF (written atomically; may be --srdf)")
    p.add_argument("--srdf", metavar="IN.srdf", help="SRDF to merge into (default: the one found next to the URDF, "
                   f"as ahmp plan finds it; '{NO_SRDF}': a new one)")
    p.add_argument("--disable-default", action="store_true",
                   help="also disable pairs in collision in the default pose (MoveIt's 'Default'). UNSAFE for real "
                   "contacts: such a pair is never checked in any pose; use it for modelling artefacts only")
    p.add_argument("--default-state", metavar="NAME", help="the default pose of --disable-default: this SRDF "
                   "group_state (default: MoveIt's, every joint at 0 or at the middle of its limits)")
    add_package_dir_arg(p)
    p.set_defaults(func=cmd_robot_srdf, paths=ROBOT_SRDF_PATHS)


def _input_srdf(args: argparse.Namespace, robot: RobotModel) -> Path | None:
    """The SRDF ``ahmp robot srdf`` merges into (``None``: a new document)."""
    from ..space import check_text_file
    from ..srdf import find_srdf

    if args.srdf == NO_SRDF:
        return None
    if args.srdf is not None:
        return check_text_file(args.srdf, "SRDF")
    return find_srdf(robot.urdf_path)


def _default_pose(args: argparse.Namespace, robot: RobotModel, srdf: Path | None) -> np.ndarray | None:
    """The pose of ``--disable-default`` (``None`` without the flag)."""
    from ..collision.selfcollision import default_pose
    from ..srdf import read_group_states

    if args.default_state is not None and not args.disable_default:
        raise InputError("--default-state needs --disable-default")
    if not args.disable_default:
        return None
    if args.default_state is None:
        return default_pose(robot)
    states = read_group_states(srdf, robot) if srdf is not None else {}
    if args.default_state not in states:
        raise UnknownNameError(f"group_state of {srdf.name if srdf else 'the SRDF (none given)'}",
                               args.default_state, tuple(states))
    return states[args.default_state][0]


def _count_text(counts: dict[str, int], what: dict[str, str]) -> str:
    """``"3 groups, 1 group state"``: ``what`` names each key (singular)."""
    return ", ".join(f"{n} {what.get(k, k)}{'s' if n != 1 and k in what else ''}"
                     for k, n in counts.items() if n) or "none"


def cmd_robot_srdf(args: argparse.Namespace) -> int:
    """``ahmp robot srdf``: compute the matrix, merge it into the SRDF, write it, check the named
    states against it."""
    from ..collision.selfcollision import compute_collision_matrix
    from ..robot import RobotModel
    from ..srdf import merge_disabled_collisions

    if args.samples < 1:
        raise InputError(f"--samples must be >= 1, got {args.samples}")
    with quiet_third_party_logs(args.verbose == 0):
        robot = RobotModel.from_urdf(args.urdf, package_dirs=args.package_dir or None)
    source = _input_srdf(args, robot)
    pose = _default_pose(args, robot, source)
    matrix = compute_collision_matrix(robot, samples=args.samples, seed=args.seed, default_pose=pose)
    existing = source.read_text(encoding="utf-8") if source is not None else None
    merged = merge_disabled_collisions(existing, matrix.srdf_entries(), str(robot.model.name) or robot.urdf_path.stem,
                                       matrix.summary())
    out = atomic_write(args.out, lambda tmp: Path(tmp).write_text(merged.text, encoding="utf-8"))
    reasons = {r: len(matrix.by_reason(r)) for r in ("adjacent", "always", "default")}
    default_text = f", {reasons['default']} in collision in the default pose (Default)" if pose is not None else ""
    print(
        f"{out}: {merged.written} pairs disabled ({reasons['adjacent']} adjacent, "
        f"{reasons['always']} always in collision in the {matrix.drawn} configurations drawn of --samples "
        f"{args.samples}, seed {args.seed}{default_text}"
        + (")" if matrix.drawn == args.samples else ": drawing stops once every candidate pair was seen free)")
    )
    if source is not None:
        kept = {k: v for k, v in merged.kept.items() if k != "disable_collisions"}
        users = merged.kept.get("disable_collisions", 0)
        print(f"  merged into {source}: kept {_count_text(kept, KEPT_NAMES)}"
              + (f", {users} user <disable_collisions>" if users else "")
              + (f"; replaced {sum(merged.replaced.values())} computed entries ({_count_text(dict(merged.replaced), {})})"
                 if merged.replaced else ""))
    _print_state_check(out, args)
    return EXIT_SOLVED


#: How ``ahmp robot srdf`` names the SRDF elements it kept.
KEPT_NAMES = {"group": "group", "group_state": "group state", "end_effector": "end effector",
              "virtual_joint": "virtual joint", "passive_joint": "passive joint"}


def _print_state_check(srdf: Path, args: argparse.Namespace) -> None:
    """Each named state of the written SRDF checked as ``ahmp plan`` will check a start."""
    from ..scene import Scene
    from ..space import load_problem

    with quiet_third_party_logs(args.verbose == 0):
        problem = load_problem(args.urdf, Scene(name="empty"), srdf, package_dirs=args.package_dir or None)
    if not problem.named_states:
        print("  named states: none (add <group_state> entries; a 'home', 'ready' or 'default' one is the default start)")
        return
    note = group_note(problem)
    if note is not None:
        print(f"  {note}")
    bad = False
    for name, q in problem.named_states.items():
        why = state_problem(problem.context, q)
        mark = "*" if name == problem.home_name else " "
        print(f"  {mark}{name}: " + ("ok" if why is None else why))
        bad = bad or why is not None
    if bad:
        print("  a state marked above cannot be a start or goal: plan from a valid one (--start NAME or values); "
              "--disable-default disables pairs in collision in the default pose (MoveIt's 'Default': those pairs "
              "are then never checked; see docs/guide.md)")


def _limits_text(lo: float, hi: float, unit: str) -> str:
    return f"[{lo:.4g}, {hi:.4g}] {unit}"


def robot_info(problem: Problem) -> dict[str, Any]:
    """The ``ahmp robot info`` document of a loaded problem (see the module docstring)."""
    from ..collision.selfcollision import geometry_links
    from ..srdf import read_disabled_collisions

    ctx = problem.context
    robot = ctx.robot
    joints = []
    for j in robot.joints.values():
        role = "planning" if j.name in robot.joint_names else "mimic" if j.mimic else (
            "fixed" if j.type == "fixed" else "held")
        entry: dict[str, Any] = {"name": j.name, "type": j.type, "role": role, "parent": j.parent, "child": j.child}
        if j.type != "fixed":
            entry.update(lower=j.lower, upper=j.upper,
                         velocity=None if math.isnan(j.velocity) else j.velocity,
                         unit="m" if j.type == "prismatic" else "rad")
        if j.mimic:
            entry["mimic"] = {"joint": j.mimic[0], "multiplier": j.mimic[1], "offset": j.mimic[2]}
        if role == "held":
            entry["held_at"] = robot.fixed_values.get(j.name)
        joints.append(entry)
    matrix = ctx.checker.matrix
    links = geometry_links(robot)
    srdf_reasons: dict[frozenset[str], str] = {}
    if problem.srdf is not None:
        srdf_reasons = {frozenset((a, b)): why or "(none)" for a, b, why in read_disabled_collisions(problem.srdf)}
    disabled = []
    if matrix is not None:
        for p in matrix.disabled:
            item = {"link1": p.link_a, "link2": p.link_b, "reason": p.reason}
            if p.reason == "srdf":
                item["srdf_reason"] = srdf_reasons.get(frozenset((p.link_a, p.link_b)), "")
            disabled.append(item)
    off = {frozenset((d["link1"], d["link2"])) for d in disabled}
    all_pairs = [frozenset((a, b)) for i, a in enumerate(links) for b in links[i + 1 :]]
    return {
        "robot": str(robot.model.name),
        "urdf": str(robot.urdf_path),
        "root_link": robot.link_names[0] if robot.link_names else None,
        "srdf": str(problem.srdf) if problem.srdf else None,
        "planning_joints": list(robot.joint_names),
        "joints": joints,
        "links": list(robot.link_names),
        "collision_links": list(links),
        "named_states": {k: [float(x) for x in q] for k, q in problem.named_states.items()},
        "named_state_problems": {k: why for k, q in problem.named_states.items()
                                 if (why := state_problem(ctx, q)) is not None},
        "default_start": problem.home_name,
        "group": problem.group,
        "group_note": group_note(problem),
        "collision_pairs": {
            "link_pairs": len(all_pairs),
            "checked": sum(1 for p in all_pairs if p not in off),
            "disabled": disabled,
            "matrix_samples": matrix.samples if matrix is not None else None,
        },
    }


def _print_info(doc: dict[str, Any]) -> None:
    print(f"robot {doc['robot']!r} ({doc['urdf']}), root link {doc['root_link']}")
    print(f"SRDF: {doc['srdf'] or 'none found (next to the URDF, ../srdf/, ../config/); the collision matrix is computed'}")
    planning = [j for j in doc["joints"] if j["role"] == "planning"]
    print(f"joints: {len(doc['joints'])} ({len(planning)} planning, in this order: {', '.join(doc['planning_joints'])})")
    width = max(len(j["name"]) for j in doc["joints"]) if doc["joints"] else 0
    for j in doc["joints"]:
        line = f"  {j['name']:<{width}}  {j['type']:<10} {j['role']:<8}"
        if "lower" in j:
            vel = "no velocity limit" if j["velocity"] is None else f"velocity {j['velocity']:.4g} {j['unit']}/s"
            line += f" {_limits_text(j['lower'], j['upper'], j['unit'])}, {vel}"
        if "mimic" in j:
            m = j["mimic"]
            line += f" (mimics {m['joint']} x {m['multiplier']:g} + {m['offset']:g})"
        print(line)
    print(f"links: {len(doc['links'])} ({len(doc['collision_links'])} with collision geometry): {', '.join(doc['links'])}")
    if doc["group_note"]:
        print(doc["group_note"])
    states = doc["named_states"]
    if states:
        print(f"named states (SRDF group_state; --start NAME / --goal NAME): default start {doc['default_start']!r}")
        for name, q in states.items():
            mark = "*" if name == doc["default_start"] else " "
            why = doc["named_state_problems"].get(name)
            print(f" {mark}{name}: {', '.join(f'{x:.4g}' for x in q)}" + (f"  -- NOT usable: {why}" if why else ""))
    else:
        print("named states: none (the default start is the zero configuration, which must be within the limits)")
    pairs = doc["collision_pairs"]
    by_reason: dict[str, list[dict[str, str]]] = {}
    for d in pairs["disabled"]:
        by_reason.setdefault(d["reason"], []).append(d)
    print(f"self-collision: {pairs['checked']} of {pairs['link_pairs']} link pairs checked, "
          f"{len(pairs['disabled'])} disabled:")
    why = {"adjacent": "joined by a joint or one rigid body",
           "rigid": "cannot move relative to each other: only held joints between them",
           "always": f"in collision in all {pairs['matrix_samples']} random configurations",
           "default": "in collision in the default pose", "srdf": "SRDF <disable_collisions> entry",
           "user": "given by the user"}
    for reason, items in by_reason.items():
        print(f"  {reason} ({why[reason]}): {len(items)}")
        for d in items:
            extra = f" [SRDF reason {d['srdf_reason']}]" if d.get("srdf_reason") else ""
            print(f"    {d['link1']} - {d['link2']}{extra}")
    never = [d for d in by_reason.get("srdf", []) if d.get("srdf_reason", "").lower() == "never"]
    if never:
        print(f"  note: {len(never)} SRDF pairs are disabled as 'Never' (not seen colliding in MoveIt's samples): "
              "they are not checked; 'ahmp robot srdf' writes a matrix without that shortcut")


def cmd_robot_info(args: argparse.Namespace) -> int:
    """``ahmp robot info``: load the robot as ``ahmp plan`` would (empty scene) and describe it."""
    from ..scene import Scene
    from ..space import load_problem
    from .common import names

    with quiet_third_party_logs(args.verbose == 0):
        problem = load_problem(args.urdf, Scene(name="empty"), args.srdf, joints=names(args.joints),
                               group=args.group, package_dirs=args.package_dir or None)
    doc = robot_info(problem)
    if args.json != STDOUT:
        _print_info(doc)
    emit_json(args.json, doc)
    return EXIT_SOLVED
