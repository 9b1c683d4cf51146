"""``ahmp warmup`` and the first-run notice: numba compiles the planner's kernels once per machine.

The compiled kernels (forward kinematics, the free-space certificate of motions, the fcl broad
phase, A*, the map-repair sweep) are stored by numba's on-disk cache (``cache=True``, in the
package's ``__pycache__`` folders, or under ``NUMBA_CACHE_DIR``). A first run compiles them: about
a minute on a quiet 2-core machine (minutes under load), silent inside numba. :func:`cold_kernels` reads numba's cache index
(no compilation) to tell whether that is still to come; :func:`compile_kernels` runs a tiny job
on the shipped UVMS through every kernel the commands use, one named stage at a time, so that a
user sees what is being compiled, and later runs only load the kernels.
"""

from __future__ import annotations

import argparse
import importlib
import subprocess
import sys
import time
from collections.abc import Callable
from typing import Any, TextIO

from .common import EXIT_SOLVED

#: The kernels the commands use (module, function): what a warm cache holds. Helpers that are
#: inlined into these, or used only on rare paths, are not listed (their index may stay empty).
ENTRY_KERNELS: tuple[tuple[str, str], ...] = (
    ("ahmp_ompl.collision._fk_kernels", "forward"),
    ("ahmp_ompl.collision._motion_kernels", "motions_uncertified"),
    ("ahmp_ompl.collision._motion_kernels", "block_knn"),
    ("ahmp_ompl.collision._fcl_kernels", "fk_broadphase_many"),
    ("ahmp_ompl.roadmap._search_kernels", "kernel"),
)
#: Milestones of the warm-up roadmap: enough for every kernel to run, small enough to take seconds.
WARMUP_SAMPLES = 60
#: Planning time of the warm-up's queries (s): generous, the answer is not the point.
WARMUP_TIME_S = 5.0


def _cached_overloads(module: str, name: str) -> int:
    """Signatures of ``module.name`` in numba's on-disk cache (0: it will compile on first use)."""
    dispatcher = getattr(importlib.import_module(module), name)
    cache = getattr(dispatcher, "_cache", None)
    cache_file = getattr(cache, "_cache_file", None)
    if cache_file is None:  # numba without an on-disk cache for this function: compiles every run
        return 0
    return len(cache_file._load_index())  # checks the source's stamp: a stale entry reads 0


def cold_kernels() -> list[str]:
    """The entry kernels that numba's cache does not hold yet (importing numba, compiling nothing)."""
    return [f"{m.rsplit('.', 1)[-1]}.{n}" for m, n in ENTRY_KERNELS if _cached_overloads(m, n) == 0]


def _stages() -> list[tuple[str, Callable[[dict[str, Any]], None]]]:
    """The warm-up, in order: each stage uses the kernels its name says, on the shipped UVMS."""

    def problem(state: dict[str, Any]) -> None:
        from ..space import load_problem

        state["problem"] = load_problem()

    def roadmap(state: dict[str, Any]) -> None:
        from ..planner import AHMP, AHMPOptions

        ctx = state["problem"].context
        planner = AHMP(ctx.si, AHMPOptions(max_samples=WARMUP_SAMPLES, seed=0), context=ctx)
        planner.ensure_roadmap()
        state["planner"] = planner

    def search(state: dict[str, Any]) -> None:
        import numpy as np

        from ..roadmap import search as compiled_search

        compiled_search.warm()
        problem, planner = state["problem"], state["planner"]
        goal = np.asarray(problem.home, dtype=float).copy()
        goal[-1] = float(np.clip(goal[-1] + 0.5, problem.context.robot.lower[-1], problem.context.robot.upper[-1]))
        end = time.perf_counter() + WARMUP_TIME_S
        state["path"] = planner.query(problem.home, goal, ptc=lambda: time.perf_counter() >= end).path

    def verify(state: dict[str, Any]) -> None:
        import numpy as np

        from .trajectory import other_backend_checker

        ctx = state["problem"].context
        checker = other_backend_checker(ctx)  # fcl, as `--verify` uses it after coal planned
        path = state.get("path")
        home = state["problem"].home
        checker.is_valid(home)
        checker.first_invalid_segment(np.stack([home, home]) if path is None else path, 0.01)

    return [
        ("loading the shipped UVMS", problem),
        ("roadmap kernels (forward kinematics, motion certificate, k-nearest)", roadmap),
        ("A* search kernel", search),
        ("fcl broad phase (trajectory verification)", verify),
    ]


def compile_kernels(stream: TextIO | None = None, prefix: str = "ahmp:   ") -> float:
    """Run every stage, printing ``[i/n] stage ... s`` lines to ``stream``; returns the seconds."""
    out = sys.stderr if stream is None else stream
    stages = _stages()
    state: dict[str, Any] = {}
    t_all = time.perf_counter()
    for i, (label, stage) in enumerate(stages, 1):
        print(f"{prefix}[{i}/{len(stages)}] {label} ...", file=out, end="", flush=True)
        t0 = time.perf_counter()
        stage(state)
        print(f" {time.perf_counter() - t0:.1f} s", file=out, flush=True)
    return time.perf_counter() - t_all


def _compile_in_child(stream: TextIO) -> float:
    """:func:`compile_kernels` in a fresh Python process (the kernels land in numba's on-disk
    cache, which this process then loads): the warm-up's planning draws nothing from this
    process's OMPL random stream and leaves no state behind. Returns the seconds."""
    code = "import sys; from ahmp_ompl.cli.warmup import compile_kernels; compile_kernels(sys.stderr)"
    t0 = time.perf_counter()
    try:
        stream.flush()
        target: Any = stream.fileno()  # the stage lines appear as they happen
    except (AttributeError, OSError, ValueError):  # io.UnsupportedOperation: a captured stream
        target = None
    if target is not None:
        returncode = subprocess.run([sys.executable, "-c", code], stdout=target, stderr=target,
                                    check=False).returncode
    else:
        proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
        stream.write(proc.stdout + proc.stderr)
        returncode = proc.returncode
    if returncode != 0:  # the command compiles what it needs itself, as before
        print(f"ahmp: warning: the kernel warm-up failed (exit {returncode}); the command compiles "
              "them as it goes", file=stream, flush=True)
    return time.perf_counter() - t0


def announce_and_compile(stream: TextIO | None = None) -> None:
    """Before a command that uses the kernels: when numba's cache lacks them, say so and compile
    them with progress (once per machine), instead of a silent minute inside the command."""
    out = sys.stderr if stream is None else stream
    cold = cold_kernels()
    if not cold:
        return
    print(f"ahmp: compiling kernels (first run only, a minute or more; {len(cold)} of {len(ENTRY_KERNELS)} "
          "not in numba's cache; `ahmp warmup` does this ahead):", file=out, flush=True)
    seconds = _compile_in_child(out)
    print(f"ahmp: kernels compiled in {seconds:.0f} s and cached; later runs load them", file=out, flush=True)


def uses_kernels(args: argparse.Namespace) -> bool:
    """Whether the parsed command runs the compiled kernels (AHMP's roadmap and search, or the
    fcl verification of a trajectory): those announce a cold cache before their work."""
    command = getattr(args, "command", None)
    if command in ("demo", "bench"):
        return True
    if command == "roadmap":
        return getattr(args, "roadmap_command", None) == "build"
    if command == "plan":
        return getattr(args, "planner", None) == "ahmp" or bool(getattr(args, "verify", False))
    return False


def add_warmup_subcommand(sub: Any) -> None:
    """Register ``ahmp warmup``."""
    w = sub.add_parser(
        "warmup",
        help="compile the planner's kernels now (once per machine), not during the first plan",
        description="Compiles the numba kernels every command uses (forward kinematics, the motion "
        "certificate, the fcl broad phase, A*) by running a tiny job on the shipped UVMS, and stores "
        "them in numba's on-disk cache; later runs load them. Run once after installing (or after "
        "upgrading ahmp_ompl or numba). Takes a minute or more the first time (2 cores), seconds after.",
    )
    w.set_defaults(func=cmd_warmup, paths=())


def cmd_warmup(args: argparse.Namespace) -> int:
    """``ahmp warmup``: report the cache, compile what is missing, report again."""
    cold = cold_kernels()
    if cold:
        print(f"compiling kernels (first run only): {len(cold)} of {len(ENTRY_KERNELS)} not in numba's cache "
              f"({', '.join(cold)})", flush=True)
    else:
        print(f"kernels: all {len(ENTRY_KERNELS)} in numba's cache; loading them once to check", flush=True)
    seconds = compile_kernels(sys.stdout, prefix="  ")
    still = cold_kernels()
    if still:  # numba could not write its cache (read-only install and no NUMBA_CACHE_DIR)
        print(f"warning: numba did not cache {', '.join(still)}: every run compiles them; set "
              "NUMBA_CACHE_DIR to a writable folder", file=sys.stderr)
    print(f"kernels ready in {seconds:.1f} s; later runs load them from numba's cache")
    return EXIT_SOLVED


__all__ = ["ENTRY_KERNELS", "add_warmup_subcommand", "announce_and_compile", "cold_kernels", "compile_kernels",
           "uses_kernels"]
