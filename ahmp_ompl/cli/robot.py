"""``ahmp robot``: robot-description tools.

``ahmp robot info URDF [--srdf FILE] [--json OUT|-]`` shows what the planner sees of a robot: its
joints (type, limits, velocity limit, planning / mimic / fixed), its links, the SRDF found and its
named states (which one is the default start), and the self-collision pairs: how many are checked
and each disabled pair with its reason.

``ahmp robot srdf URDF --samples N [--seed S] --out FILE.srdf`` computes the self-collision matrix
the way MoveIt's Setup Assistant does (:mod:`ahmp_ompl.collision.selfcollision`: adjacent links and pairs
colliding in every one of N random configurations) and writes it as SRDF ``disable_collisions``
entries, ready to ship next to the URDF.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import InputError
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

if TYPE_CHECKING:  # imported where a command runs: `ahmp --help` and the parser load none of these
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
    info.add_argument("--joints", metavar="J1,J2,..", help="planning joints (default: every movable joint)")
    add_package_dir_arg(info)
    add_json_arg(info, "the information")
    info.set_defaults(func=cmd_robot_info, paths=ROBOT_INFO_PATHS)
    p = rsub.add_parser(
        "srdf",
        help="write the self-collision matrix of a URDF as an SRDF",
        description="Disable adjacent link pairs and pairs in collision in every one of N seeded random "
        "configurations within the joint limits (MoveIt Setup Assistant's method; pairs that are never "
        "in collision stay enabled) and write them as SRDF <disable_collisions> entries. "
        "Exit 0 written, 2 bad input.",
    )
    p.add_argument("urdf", metavar="URDF", help="robot description")
    p.add_argument("--samples", type=int, required=True, metavar="N", help="random configurations (>= 1)")
    p.add_argument("--seed", type=int, default=0, help="seed of the configurations (default 0)")
    p.add_argument("--out", required=True, metavar="FILE.srdf", help="output SRDF (written atomically)")
    add_package_dir_arg(p)
    p.set_defaults(func=cmd_robot_srdf, paths=ROBOT_SRDF_PATHS)


def cmd_robot_srdf(args: argparse.Namespace) -> int:
    """``ahmp robot srdf``: compute the matrix and write it."""
    from ..collision.selfcollision import compute_collision_matrix
    from ..robot import RobotModel

    if args.samples < 1:
        raise InputError(f"--samples must be >= 1, got {args.samples}")
    with quiet_third_party_logs(args.verbose == 0):
        robot = RobotModel.from_urdf(args.urdf, package_dirs=args.package_dir or None)
    matrix = compute_collision_matrix(robot, samples=args.samples, seed=args.seed)
    text = matrix.to_srdf(str(robot.model.name) or robot.urdf_path.stem)
    out = atomic_write(args.out, lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))
    reasons = {r: len(matrix.by_reason(r)) for r in ("adjacent", "always")}
    print(
        f"{out}: {len(matrix.disabled)} pairs disabled ({reasons['adjacent']} adjacent, "
        f"{reasons['always']} always in collision in the {matrix.drawn} configurations drawn of --samples "
        f"{args.samples}, seed {args.seed}"
        + (")" if matrix.drawn == args.samples else ": drawing stops once every candidate pair was seen free)")
    )
    return EXIT_SOLVED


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
        "default_start": problem.home_name,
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
    states = doc["named_states"]
    if states:
        print(f"named states (SRDF group_state; --start NAME / --goal NAME): default start {doc['default_start']!r}")
        for name, q in states.items():
            mark = "*" if name == doc["default_start"] else " "
            print(f" {mark}{name}: {', '.join(f'{x:.4g}' for x in q)}")
    else:
        print("named states: none (the default start is the zero configuration, which must be within the limits)")
    pairs = doc["collision_pairs"]
    by_reason: dict[str, list[dict[str, str]]] = {}
    for d in pairs["disabled"]:
        by_reason.setdefault(d["reason"], []).append(d)
    print(f"self-collision: {pairs['checked']} of {pairs['link_pairs']} link pairs checked, "
          f"{len(pairs['disabled'])} disabled:")
    why = {"adjacent": "joined by a joint or one rigid body", "always": f"in collision in all {pairs['matrix_samples']} "
           "random configurations", "srdf": "SRDF <disable_collisions> entry", "user": "given by the user"}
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
                               package_dirs=args.package_dir or None)
    doc = robot_info(problem)
    if args.json != STDOUT:
        _print_info(doc)
    emit_json(args.json, doc)
    return EXIT_SOLVED
