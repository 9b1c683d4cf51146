"""Helpers of the scripts' ``--smoke`` runs (seconds each, run by ``tests/test_scripts.py``): a
small roadmap store built with the public ``ahmp roadmap build`` command, in a temporary folder."""

from __future__ import annotations

import atexit
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

#: Roadmap milestones of a smoke run: enough for every query of the tank, built in seconds.
SMOKE_SAMPLES = 300


def smoke_dir() -> Path:
    """A fresh temporary folder for a smoke run's files, removed when the script exits (a CI run
    of every script's smoke would otherwise leave a folder per script in the temp dir)."""
    path = Path(tempfile.mkdtemp(prefix="ahmp-smoke-"))
    atexit.register(shutil.rmtree, path, ignore_errors=True)
    return path


def smoke_store(samples: int = SMOKE_SAMPLES, seed: int = 0) -> Path:
    """A new experience store holding a roadmap of ``samples`` milestones of the tank problem."""
    path = smoke_dir() / f"smoke_{samples}.ahmp"
    subprocess.run([sys.executable, "-m", "ahmp_ompl.cli", "roadmap", "build", "--store", str(path),
                    "--samples", str(samples), "--seed", str(seed)], check=True, capture_output=True)
    return path
