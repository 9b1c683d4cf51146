"""``ahmp robot``: robot-description tools.

``ahmp robot srdf URDF --samples N [--seed S] --out FILE.srdf`` computes the self-collision matrix
the way MoveIt's Setup Assistant does (:mod:`ahmp_ompl.selfcollision`: adjacent links and pairs
colliding in every one of N random configurations) and writes it as SRDF ``disable_collisions``
entries, ready to ship next to the URDF. Exit codes: 0 written, 2 bad input (one line on stderr).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

from .errors import AHMPError, InputError

EXIT_OK, EXIT_BAD_INPUT = 0, 2


def add_robot_subcommand(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Register ``ahmp robot srdf`` on an argparse subparsers object."""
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
    p.set_defaults(func=cmd_robot_srdf)


def _check_output(path: Path) -> Path:
    """The resolved output path, after checking that it can be written."""
    if path.suffix.lower() != ".srdf":
        raise InputError(f"--out must name a .srdf file, got {str(path)!r}")
    if path.is_dir():
        raise InputError(f"--out {path} is a directory")
    folder = path.resolve().parent
    if not folder.is_dir():
        raise InputError(f"--out folder {folder} does not exist")
    if not os.access(folder, os.W_OK):
        raise InputError(f"--out folder {folder} is not writable")
    return path.resolve()


def _write_atomically(path: Path, text: str) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def cmd_robot_srdf(args: argparse.Namespace) -> int:
    """``ahmp robot srdf``: compute the matrix and write it; returns the exit code."""
    from .robot import RobotModel
    from .selfcollision import compute_collision_matrix

    try:
        if args.samples < 1:
            raise InputError(f"--samples must be >= 1, got {args.samples}")
        out = _check_output(Path(args.out))
        robot = RobotModel.from_urdf(args.urdf, package_dirs=args.package_dir or None)
        matrix = compute_collision_matrix(robot, samples=args.samples, seed=args.seed)
        _write_atomically(out, matrix.to_srdf(str(robot.model.name) or robot.urdf_path.stem))
    except (AHMPError, OSError) as exc:
        print(f"ahmp: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return EXIT_BAD_INPUT
    reasons = {r: len(matrix.by_reason(r)) for r in ("adjacent", "always")}
    print(
        f"{out}: {len(matrix.disabled)} pairs disabled ({reasons['adjacent']} adjacent, "
        f"{reasons['always']} always in collision in {args.samples} samples, seed {args.seed})"
    )
    return EXIT_OK
