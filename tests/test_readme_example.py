"""The README's Python example runs as written, from a folder that is not the repository."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"

#: Hang guard (s) of the example run (it grows a 500-milestone roadmap on the UVMS).
EXAMPLE_TIMEOUT_S = 900  # a hang guard, not a budget: a loaded machine may take minutes


def _python_blocks(text: str) -> list[str]:
    return re.findall(r"^```python\n(.*?)^```", text, flags=re.S | re.M)


def test_readme_python_example_runs_as_written(tmp_path: Path) -> None:
    """The README's python block runs in a fresh interpreter in an empty folder: both queries are
    solved and the experience store is written where the example says."""
    blocks = _python_blocks(README.read_text(encoding="utf-8"))
    assert len(blocks) == 1, "expected one python example in the README"
    env = dict(os.environ, PYTHONWARNINGS="ignore")
    proc = subprocess.run(
        [sys.executable, "-c", blocks[0]], cwd=tmp_path, capture_output=True, text=True,
        timeout=EXAMPLE_TIMEOUT_S, env=env, check=False,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("Exact solution")]
    assert len(lines) == 2, proc.stdout
    assert lines[1].split()[2] in ("reuse", "direct", "highway", "search")
    assert (tmp_path / "uvms.ahmp").is_file()
