"""Helpers of the scripts' ``--smoke`` runs (seconds each, run by ``tests/test_scripts.py``): a
small roadmap store built with the public ``ahmp roadmap build`` command, in a temporary folder."""

from __future__ import annotations

import atexit
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

#: Roadmap milestones of a smoke run: enough for every query of the tank, built in seconds.
SMOKE_SAMPLES = 300


#: The smoke folders of this process, removed at exit (by ``atexit``, or by :func:`hard_exit`).
_SMOKE_DIRS: list[Path] = []


def _remove_smoke_dirs() -> None:
    while _SMOKE_DIRS:
        shutil.rmtree(_SMOKE_DIRS.pop(), ignore_errors=True)


atexit.register(_remove_smoke_dirs)


def smoke_dir() -> Path:
    """A fresh temporary folder for a smoke run's files, removed when the script exits (a CI run
    of every script's smoke would otherwise leave a folder per script in the temp dir)."""
    path = Path(tempfile.mkdtemp(prefix="ahmp-smoke-"))
    _SMOKE_DIRS.append(path)
    return path


def hard_exit(code: int = 0) -> None:
    """``os._exit(code)`` (skipping the interpreter teardown, whose nanobind leak report for OMPL
    objects is noise) after removing this process's smoke folders, which ``atexit`` would not."""
    _remove_smoke_dirs()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def smoke_store(samples: int = SMOKE_SAMPLES, seed: int = 0) -> Path:
    """A new experience store holding a roadmap of ``samples`` milestones of the tank problem."""
    path = smoke_dir() / f"smoke_{samples}.ahmp"
    subprocess.run([sys.executable, "-m", "ahmp_ompl.cli", "roadmap", "build", "--store", str(path),
                    "--samples", str(samples), "--seed", str(seed)], check=True, capture_output=True)
    return path
