"""``ahmp robot``: robot-description tools.

``ahmp robot srdf URDF --samples N [--seed S] --out FILE.srdf`` computes the self-collision matrix
the way MoveIt's Setup Assistant does (:mod:`ahmp_ompl.selfcollision`: adjacent links and pairs
colliding in every one of N random configurations) and writes it as SRDF ``disable_collisions``
entries, ready to ship next to the URDF.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import InputError
from ..robot import RobotModel
from ..selfcollision import compute_collision_matrix
from .common import EXIT_SOLVED, PathArg, PathKind, atomic_write, quiet_third_party_logs

#: Path arguments of ``ahmp robot srdf``, checked before any work.
ROBOT_SRDF_PATHS = (
    PathArg("urdf", "URDF", PathKind.TEXT_INPUT, what="URDF"),
    PathArg("package_dir", "--package-dir", PathKind.INPUT_DIR),
    PathArg("out", "--out", PathKind.OUTPUT_FILE, suffixes=(".srdf",)),
)


def add_robot_subcommand(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Register ``ahmp robot srdf``."""
    robot = sub.add_parser("robot", help="robot-description tools (self-collision matrix as SRDF)")
    rsub = robot.add_subparsers(dest="robot_command", metavar="ROBOT_COMMAND")
    rsub.required = True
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
    p.add_argument(
        "--package-dir", action="append", default=[], metavar="DIR",
        help="folder in which package:// mesh URIs are resolved (repeatable)",
    )
    p.set_defaults(func=cmd_robot_srdf, paths=ROBOT_SRDF_PATHS)


def cmd_robot_srdf(args: argparse.Namespace) -> int:
    """``ahmp robot srdf``: compute the matrix and write it."""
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
        f"{reasons['always']} always in collision in {args.samples} samples, seed {args.seed})"
    )
    return EXIT_SOLVED
