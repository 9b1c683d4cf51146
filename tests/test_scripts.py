"""The scripts in ``scripts/`` work: each has a ``--smoke`` run of seconds, which CI executes."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = sorted(p for p in (ROOT / "scripts").glob("*.py") if not p.name.startswith("_"))
#: Limit (s) of one smoke run: a few seconds of work, plus OMPL / numba loading on a loaded machine.
SMOKE_TIMEOUT_S = 900


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.name)
def test_every_script_offers_a_smoke_run(script: Path) -> None:
    """Every script takes ``--smoke`` (its help lists it)."""
    assert "--smoke" in script.read_text(encoding="utf-8"), f"{script.name} has no --smoke run"


@pytest.mark.slow
@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.name)
def test_script_smoke_run_passes(script: Path, tmp_path: Path) -> None:
    """``python scripts/X.py --smoke`` exits 0 with some output and removes its smoke folder."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
           "MPLBACKEND": "Agg", "TMPDIR": str(tmp_path)}
    run = subprocess.run([sys.executable, str(script), "--smoke"], capture_output=True, text=True, cwd=ROOT,
                         env=env, timeout=SMOKE_TIMEOUT_S)
    assert run.returncode == 0, f"{script.name} --smoke exit {run.returncode}:\n{run.stderr[-3000:]}"
    assert run.stdout.strip() or run.stderr.strip(), f"{script.name} --smoke printed nothing"
    left = sorted(p.name for p in tmp_path.glob("ahmp-smoke-*"))
    assert not left, f"{script.name} --smoke left its smoke folders behind: {left}"
