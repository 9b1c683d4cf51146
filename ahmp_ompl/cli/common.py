"""What every ``ahmp`` subcommand shares: exit codes, the one-line usage errors, parsing of list
arguments, the check of every path argument before any work, atomic writes, JSON output, quiet
third-party logs while files are parsed, progress of long work (a bar on a terminal, timed lines
with percent, rate and ETA elsewhere), and the robot/scene arguments turned into a
:class:`~ahmp_ompl.space.Problem`.

Every module of :mod:`ahmp_ompl.cli` may import this one; it imports none of them.
"""

from __future__ import annotations

import argparse
import contextlib
import enum
import json
import logging
import math
import os
import re
import sys
import tempfile
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn, TextIO

from ..errors import InputError
from .facts import DEFAULT_MOTION_RESOLUTION, DEFAULT_PADDING

if TYPE_CHECKING:  # the parser imports this module: numpy, OMPL and the robot load when a command runs
    import numpy as np

    from ..space import Problem

#: Exit code: every goal was reached (and a requested trajectory verified).
EXIT_SOLVED = 0
#: Exit code: not solved, a trajectory failed ``--verify``, or an internal error.
EXIT_NOT_SOLVED = 1
#: Exit code: bad input (one line on stderr naming what is wrong); argparse's own convention.
EXIT_BAD_INPUT = 2
#: Exit code after Ctrl-C (128 + SIGINT), the shell's convention.
EXIT_INTERRUPTED = 130

#: The value of an output argument that means standard output.
STDOUT = "-"
#: Extensions accepted for JSON outputs.
JSON_SUFFIXES = (".json",)
#: Extensions accepted for CSV outputs.
CSV_SUFFIXES = (".csv",)
#: Extensions accepted for plots: the raster and vector formats of matplotlib's Agg canvas that
#: an image viewer opens (it also writes raw/rgba/pgf, which are no use to a user here).
PLOT_SUFFIXES = (".png", ".pdf", ".svg", ".jpg", ".jpeg", ".tif", ".tiff", ".webp", ".eps")
#: Extensions accepted for a Markdown page.
MARKDOWN_SUFFIXES = (".md",)
#: Files SQLite keeps next to a database while it is open (removed with a store we created).
SQLITE_SIDE_FILES = ("-wal", "-shm", "-journal")
#: Third-party loggers whose records about a bad file duplicate the one line the CLI prints.
THIRD_PARTY_LOGGERS = ("yourdfpy", "trimesh")
#: A logging level above CRITICAL: nothing is emitted.
SILENT = logging.CRITICAL + 1


#: A value that starts with a minus sign and is a number or a comma-separated list of numbers
#: (``-0.5,0.2,1``, ``-1e-3``): an option's argument, as users type it, not an option (argparse
#: itself takes only a lone ``-1`` or ``-.5`` for a number).
NEGATIVE_NUMBERS = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?(,\s*[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?)*,?$")


class Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line and exit 2, and which reads a value
    starting with a negative number (``--goal-pose -0.5,0.2,...``) as the option's argument."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = NEGATIVE_NUMBERS

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_BAD_INPUT, f"ahmp: error: {message} (see '{self.prog} --help')\n")


#: A numpy scalar's repr (``np.float64(0.35)``, ``np.int64(3)``) inside a message.
_NUMPY_REPR = re.compile(r"\bnp\.(?:float|int|uint|bool_?)\d*\(([^()]*)\)")


def one_line(exc: BaseException) -> str:
    """An error message on one line (messages of wrapped parsers may contain newlines), numbers
    printed plainly (``0.35``, never ``np.float64(0.35)``, should a message format a numpy value)."""
    return _NUMPY_REPR.sub(r"\1", " ".join(str(exc).split()))


# ---------------------------------------------------------------------------- list arguments
def floats(text: str, what: str) -> np.ndarray:
    """Comma-separated finite numbers, else :class:`InputError` naming ``what``."""
    try:
        vals = [float(v) for v in text.replace(" ", "").split(",") if v != ""]
    except ValueError:
        raise InputError(f"{what} must be comma-separated numbers, got {text!r}") from None
    if not vals:
        raise InputError(f"{what} is empty")
    bad = [v for v in vals if not math.isfinite(v)]
    if bad:
        raise InputError(f"{what} contains a non-finite value ({bad[0]}): {text!r}")
    import numpy as np

    return np.array(vals)


def names(text: str | None) -> tuple[str, ...] | None:
    """Comma-separated names (``None`` for no argument)."""
    if not text:
        return None
    return tuple(n.strip() for n in text.split(",") if n.strip())


def parse_hold(text: str | None) -> dict[str, float]:
    """``J=V,..`` into ``{joint: value}``."""
    out: dict[str, float] = {}
    if not text:
        return out
    for item in text.split(","):
        if "=" not in item:
            raise InputError(f"--hold entries must be JOINT=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        out[k.strip()] = float(floats(v, f"--hold value of {k.strip()}")[0])
    return out


# ---------------------------------------------------------------------------- path arguments
class PathKind(enum.Enum):
    """What a path argument must name."""

    #: an existing, readable UTF-8 text file (URDF, SRDF, YAML, JSON)
    TEXT_INPUT = "text input"
    #: an existing, readable file of any content (an experience store to read)
    FILE_INPUT = "file input"
    #: an existing, readable folder (where package:// URIs are resolved)
    INPUT_DIR = "input folder"
    #: a file to write, in an existing folder (replaced if it exists)
    OUTPUT_FILE = "output file"
    #: a folder to write into (created if absent, in an existing folder)
    OUTPUT_DIR = "output folder"
    #: an experience store read and written (created if absent, in an existing folder)
    STORE = "store"


@dataclass(frozen=True)
class PathArg:
    """A path argument of a subcommand and what it must name.

    Attributes:
        dest: the attribute on the parsed arguments.
        flag: the option as the user typed it (for messages).
        kind: what the path must name.
        what: the file's role in messages (``"URDF"``, ``"scene"``...).
        suffixes: accepted extensions, lower case with the dot; empty: any.
        stdout_ok: ``-`` means standard output.
        keywords: values that are not paths (``--scene none``).
    """

    dest: str
    flag: str
    kind: PathKind
    what: str = "output"
    suffixes: tuple[str, ...] = ()
    stdout_ok: bool = False
    keywords: tuple[str, ...] = ()


#: ``--json`` of a command: a JSON file, or ``-`` for standard output (see :func:`add_json_arg`).
JSON_OUT = PathArg("json", "--json", PathKind.OUTPUT_FILE, suffixes=JSON_SUFFIXES, stdout_ok=True)


def add_json_arg(p: argparse._ActionsContainer, what: str) -> None:
    """``--json OUT.json``: write ``what`` (``"the result"``, ``"a summary"``) as JSON, ``-`` for
    standard output; list :data:`JSON_OUT` in the command's path arguments."""
    p.add_argument("--json", metavar="OUT.json", help=f"write {what} as JSON ('-' for stdout)")


def add_package_dir_arg(p: argparse._ActionsContainer) -> None:
    """``--package-dir DIR`` (repeatable): where ``package://`` mesh URIs are resolved."""
    p.add_argument(
        "--package-dir",
        action="append",
        default=[],
        metavar="DIR",
        help="folder in which package:// mesh URIs are resolved (repeatable)",
    )


def _writable_folder(folder: Path, flag: str, path: Path) -> None:
    if not folder.exists():
        raise InputError(f"{flag} {path}: folder {folder} does not exist")
    if not folder.is_dir():
        raise InputError(f"{flag} {path}: {folder} is not a folder")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise InputError(f"{flag} {path}: folder {folder} is not writable")


def _check_suffix(path: Path, spec: PathArg) -> None:
    if spec.suffixes and path.suffix.lower() not in spec.suffixes:
        got = f"extension {path.suffix!r} is not supported" if path.suffix else "no extension"
        raise InputError(f"{spec.flag} {path}: {got} (use {', '.join(spec.suffixes)})")


def _readable_file(path: Path, spec: PathArg) -> None:
    if not path.exists():
        raise InputError(f"{spec.what} file not found: {path}")
    if not path.is_file():
        raise InputError(f"{spec.flag} {path} is not a file")
    if not os.access(path, os.R_OK):
        raise InputError(f"{spec.flag} {path} is not readable")


def check_path(path: Path, spec: PathArg) -> None:
    """Raise :class:`InputError` (one line naming the flag and the path) unless ``path`` can be
    used as ``spec`` says."""
    kind = spec.kind
    if kind is PathKind.TEXT_INPUT:
        from ..space import check_text_file

        check_text_file(path, spec.what)
    elif kind is PathKind.FILE_INPUT:
        _readable_file(path, spec)
    elif kind is PathKind.INPUT_DIR:
        if not path.is_dir():
            raise InputError(f"{spec.flag} {path}: " + ("not a folder" if path.exists() else "folder not found"))
        if not os.access(path, os.R_OK | os.X_OK):
            raise InputError(f"{spec.flag} {path}: folder is not readable")
    elif kind is PathKind.OUTPUT_DIR:
        if path.exists():
            if not path.is_dir():
                raise InputError(f"{spec.flag} {path} is a file, not a folder")
            if not os.access(path, os.W_OK | os.X_OK):
                raise InputError(f"{spec.flag} {path}: folder is not writable")
        else:
            _writable_folder(path.parent, spec.flag, path)
    else:  # OUTPUT_FILE or STORE
        if path.is_dir():
            raise InputError(f"{spec.flag} {path} is a folder, not a file")
        _check_suffix(path, spec)
        if kind is PathKind.STORE and path.exists():
            _readable_file(path, spec)
            if not os.access(path, os.W_OK):
                raise InputError(f"{spec.flag} {path} is not writable")
        _writable_folder(path.parent, spec.flag, path)


def _path_values(args: argparse.Namespace, specs: Iterable[PathArg]) -> Iterator[tuple[PathArg, str]]:
    """(spec, value) for every given path argument (repeated ones value by value)."""
    for spec in specs:
        value = getattr(args, spec.dest, None)
        for item in value if isinstance(value, list) else [value]:
            if item is not None:
                yield spec, str(item)


def check_paths(args: argparse.Namespace, specs: Iterable[PathArg]) -> list[Path]:
    """Check every path argument in ``specs`` before any work; return the outputs that do not
    exist yet (to remove if the command fails). Two outputs naming one file are refused."""
    fresh: list[Path] = []
    outputs: dict[Path, str] = {}
    inputs = (PathKind.TEXT_INPUT, PathKind.FILE_INPUT, PathKind.INPUT_DIR)
    for spec, value in _path_values(args, specs):
        if value in spec.keywords or (spec.stdout_ok and value == STDOUT):
            continue
        path = Path(value).expanduser()
        check_path(path, spec)
        if spec.kind in inputs:
            continue
        key = path.resolve()
        if key in outputs:
            raise InputError(f"{outputs[key]} and {spec.flag} name the same file: {value}")
        outputs[key] = spec.flag
        if not path.exists():
            fresh.append(path)
    return fresh


def remove_new_outputs(paths: Iterable[Path]) -> None:
    """Remove outputs a failed command created (files, SQLite side files, empty folders)."""
    for path in paths:
        with contextlib.suppress(OSError):
            if path.is_dir():
                path.rmdir()  # only when empty: a folder with results is kept
                continue
            for name in (path.name, *(path.name + s for s in SQLITE_SIDE_FILES)):
                (path.parent / name).unlink(missing_ok=True)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write(target: str | os.PathLike[str], write: Callable[[Path], object]) -> Path:
    """Let ``write`` write a temporary file next to ``target`` (same extension, so writers that
    pick a format from it still do), then rename it to ``target``: a failure leaves nothing."""
    path = Path(target).expanduser()
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix, dir=path.absolute().parent)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        write(tmp)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise InputError(f"cannot write {target}: {exc.strerror or exc}") from exc
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def emit_json(target: str | None, payload: dict[str, Any]) -> None:
    """Write ``payload`` as JSON to ``target`` (``-``: standard output; ``None``: nowhere)."""
    if not target:
        return
    text = json.dumps(payload, indent=2) + "\n"
    if target == STDOUT:
        sys.stdout.write(text)
    else:
        atomic_write(target, lambda p: p.write_text(text, encoding="utf-8"))


@contextlib.contextmanager
def quiet_third_party_logs(quiet: bool = True) -> Iterator[None]:
    """Silence yourdfpy's and OMPL's own log lines inside the block: on a bad file they repeat,
    in their words, what the CLI's one error line says. ``quiet=False`` leaves them on (-v)."""
    if not quiet:
        yield
        return
    from ompl import util as ou

    loggers = [logging.getLogger(name) for name in THIRD_PARTY_LOGGERS]
    levels = [lg.level for lg in loggers]
    ompl_level = ou.getLogLevel()
    for lg in loggers:
        lg.setLevel(SILENT)
    ou.setLogLevel(ou.LogLevel.LOG_NONE)
    try:
        yield
    finally:
        ou.setLogLevel(ompl_level)
        for lg, level in zip(loggers, levels, strict=True):
            lg.setLevel(level)


# ---------------------------------------------------------------------------- progress
#: Seconds between two progress lines when the output is not a terminal (pipe, CI, notebook).
PROGRESS_INTERVAL_S = 10.0


def _eta_text(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "?"
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.1f} h"


class ProgressLines:
    """Progress of long work as plain lines, for streams that are not a terminal.

    A line (``ahmp: LABEL: DONE/TOTAL UNIT (P%), R UNIT/s, ETA T``) is written when at least
    ``interval`` seconds passed since the last one, and once at completion; ``note`` forces one
    (a benchmark task finished). The rate is the mean since the first update, the ETA the
    remaining count at that rate.
    """

    def __init__(self, label: str, total: int, stream: TextIO, *, unit: str = "", interval: float | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.label, self.total, self.unit, self.stream = label, int(total), unit, stream
        self.interval = PROGRESS_INTERVAL_S if interval is None else float(interval)
        self.clock = clock
        self.start = clock()
        self.last: float | None = None
        self.finished = False

    def line(self, done: int, total: int) -> str:
        """The progress line for ``done`` of ``total``."""
        elapsed = max(self.clock() - self.start, 1e-9)
        rate = done / elapsed
        pct = 100.0 * done / total if total > 0 else 100.0
        eta = (total - done) / rate if rate > 0 else float("inf")
        unit = f" {self.unit}" if self.unit else ""
        rate_text = f"{rate:.3g}{unit}/s" if rate >= 0.1 else f"{rate * 60:.3g}{unit}/min"
        return (f"ahmp: {self.label}: {done:,}/{total:,}{unit} ({pct:.0f}%), {rate_text}, "
                f"elapsed {_eta_text(elapsed)}, ETA {_eta_text(eta)}")

    def update(self, done: int, total: int | None = None, note: str = "") -> None:
        """Report ``done`` of ``total`` (default: the total given at construction)."""
        tot = self.total if total is None else int(total)
        now = self.clock()
        complete = done >= tot
        due = self.last is None and now - self.start >= self.interval or (
            self.last is not None and now - self.last >= self.interval)
        if not (due or note or (complete and not self.finished)):
            return
        self.last = now
        self.finished = self.finished or complete
        print(self.line(done, tot) + (f"; {note}" if note else ""), file=self.stream, flush=True)


#: The phases after the first of a roadmap build's progress. A batched build has one; OMPL's PRM
#: growth (where the batched build does not apply) first loads a resumed roadmap into its PRM,
#: whose count starts again.
ROADMAP_PHASES = ("loading it into OMPL's PRM",)


def phase_label(label: str, phases: Sequence[str], index: int) -> str:
    """The label of phase ``index`` (0: ``label`` itself; later: ``label, phase N (what)``)."""
    if index == 0 or not phases:
        return label
    what = phases[min(index, len(phases)) - 1]
    return f"{label}, phase {index + 1} ({what})"


def progress_reporter(label: str, total: int, *, unit: str = "", stream: TextIO | None = None,
                      interval: float | None = None, phases: Sequence[str] = ()
                      ) -> tuple[Callable[[int, int], None], Callable[[], None]]:
    """``(update(done, total), stop())`` for long work: a transient rich bar on a terminal,
    :class:`ProgressLines` every ``interval`` s (default :data:`PROGRESS_INTERVAL_S`) on any other
    stream (default: stderr).

    Work that counts again from zero (the library's ``progress(done, total)`` callbacks report each
    phase of a build from its start) is a new phase: its lines carry ``phases[i - 1]`` as a label,
    so that a count never runs backwards under one label."""
    out = sys.stderr if stream is None else stream
    state = {"phase": 0, "last": -1}

    def new_phase(done: int) -> bool:
        restarted = done < state["last"]
        state["last"] = done
        if restarted:
            state["phase"] += 1
        return restarted

    if not out.isatty():
        every = PROGRESS_INTERVAL_S if interval is None else interval
        lines = [ProgressLines(label, total, out, unit=unit, interval=every)]

        def update_lines(done: int, tot: int) -> None:
            if new_phase(done):
                lines[0] = ProgressLines(phase_label(label, phases, state["phase"]), tot, out, unit=unit,
                                         interval=every)
            lines[0].update(done, tot)

        return update_lines, (lambda: None)
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    progress = Progress(
        TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), TimeRemainingColumn(),
        console=Console(file=out), transient=True,
    )
    task = progress.add_task(label, total=total)
    progress.start()

    def update(done: int, tot: int) -> None:
        if new_phase(done):
            progress.reset(task, total=tot, description=phase_label(label, phases, state["phase"]))
        progress.update(task, completed=done, total=tot)

    return update, progress.stop


# ---------------------------------------------------------------------------- robot and scene
#: The path arguments of :func:`add_robot_args`.
ROBOT_PATHS = (
    PathArg("robot", "--robot", PathKind.TEXT_INPUT, "URDF"),
    PathArg("scene", "--scene", PathKind.TEXT_INPUT, "scene", keywords=("none",)),
    PathArg("srdf", "--srdf", PathKind.TEXT_INPUT, "SRDF"),
    PathArg("package_dir", "--package-dir", PathKind.INPUT_DIR, "package"),
)


def add_robot_args(p: argparse.ArgumentParser) -> None:
    """The robot and scene arguments (``--robot``, ``--scene``, ``--joints``...)."""
    g = p.add_argument_group("robot and scene")
    g.add_argument("--robot", metavar="URDF", help="robot description (default: the shipped BlueROV2 Heavy + Alpha 5 UVMS)")
    g.add_argument(
        "--scene",
        metavar="YAML",
        help="obstacles (default: the shipped test tank with the default robot and urdf/uvms_wholebody.urdf, no "
        "obstacles with another --robot; "
        "'none' for an empty scene)",
    )
    g.add_argument("--joints", metavar="J1,J2,..", help="planning joints (default: every movable joint)")
    g.add_argument("--group", metavar="NAME", help="plan the joints of this SRDF group instead of --joints "
                   "(e.g. arm, vehicle or uvms on urdf/uvms_wholebody.urdf); the other joints are held at the "
                   "SRDF home state unless --hold names them")
    g.add_argument("--hold", metavar="J=V,..", help="values at which non-planning joints are held")
    add_package_dir_arg(g)
    g.add_argument("--srdf", metavar="SRDF", help="SRDF with disable_collisions and group_states (default: "
                   "<urdf stem>.srdf next to the URDF or in ../srdf/ or ../config/, or the only SRDF in ../srdf/)")
    g.add_argument("--backend", choices=("coal", "fcl"), default="coal", help="collision backend (default coal)")
    g.add_argument(
        "--padding",
        type=float,
        default=None,
        metavar="M",
        help=f"safety margin on the obstacles while planning, m (default {DEFAULT_PADDING:g}; paths are re-checked "
        "on the exact geometry)",
    )
    g.add_argument(
        "--resolution",
        type=float,
        default=DEFAULT_MOTION_RESOLUTION,
        metavar="RAD",
        help=f"joint-space step between validity checks along motions (default {DEFAULT_MOTION_RESOLUTION:g})",
    )


def problem_from_args(args: argparse.Namespace) -> Problem:
    """The :class:`Problem` of the robot and scene arguments (third-party parser logs silenced
    unless ``-v``)."""
    from ..scene import Scene
    from ..space import load_problem

    scene: str | Scene | None = Scene(name="empty") if args.scene == "none" else args.scene
    with quiet_third_party_logs(getattr(args, "verbose", 0) == 0):
        return load_problem(
            args.robot,
            scene,
            args.srdf,
            joints=names(args.joints),
            group=getattr(args, "group", None),
            hold=parse_hold(args.hold),
            package_dirs=args.package_dir or None,
            backend=args.backend,
            resolution=args.resolution,
            padding=getattr(args, "padding", None),
        )


def world_to_root(problem: Problem, xyz: np.ndarray) -> np.ndarray:
    """A world-frame point in the robot's root frame (the scene's ``robot_pose`` inverted)."""
    import numpy as np

    m = np.linalg.inv(problem.context.scene.robot_pose.matrix())
    return np.asarray(m[:3, :3] @ xyz + m[:3, 3])


__all__ = [
    "PROGRESS_INTERVAL_S",
    "ROADMAP_PHASES",
    "phase_label",
    "ProgressLines",
    "progress_reporter",
    "EXIT_BAD_INPUT",
    "EXIT_INTERRUPTED",
    "EXIT_NOT_SOLVED",
    "EXIT_SOLVED",
    "JSON_OUT",
    "PathArg",
    "PathKind",
    "Parser",
    "ROBOT_PATHS",
    "add_json_arg",
    "add_package_dir_arg",
    "add_robot_args",
    "atomic_write",
    "check_paths",
    "emit_json",
    "floats",
    "names",
    "one_line",
    "parse_hold",
    "problem_from_args",
    "quiet_third_party_logs",
    "remove_new_outputs",
    "world_to_root",
]
