"""The first-run notice and `ahmp warmup`: a cold numba cache is detected without compiling,
announced with named stages, and only commands that run the kernels announce it."""

from __future__ import annotations

import io
import os
import subprocess
import sys
from pathlib import Path

import pytest

from ahmp_ompl.cli import build_parser, run, warmup

REPO = Path(__file__).resolve().parents[1]
#: Hang guard (s) of the subprocess (it imports numba; not a budget).
HANG_GUARD_S = 600


def test_empty_cache_reads_every_entry_kernel_cold(tmp_path: Path) -> None:
    """With an empty NUMBA_CACHE_DIR every entry kernel reads cold, and reading compiles nothing."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba"), PYTHONPATH=str(REPO))
    code = "from ahmp_ompl.cli.warmup import cold_kernels; print(len(cold_kernels()))"
    proc = subprocess.run([sys.executable, "-c", code], cwd=REPO, env=env, capture_output=True, text=True,
                          timeout=HANG_GUARD_S, check=False)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert int(proc.stdout.strip()) == len(warmup.ENTRY_KERNELS)
    assert not list((tmp_path / "numba").rglob("*.nbc"))  # nothing was compiled into the cache


def test_cold_cache_is_announced_with_named_stages(monkeypatch: pytest.MonkeyPatch) -> None:
    """A cold cache prints "compiling kernels (first run only" and one [i/n] line per stage."""
    ran: list[str] = []
    monkeypatch.setattr(warmup, "cold_kernels", lambda: ["_search_kernels.kernel"])
    monkeypatch.setattr(warmup, "_stages", lambda: [("stage a", lambda s: ran.append("a")),
                                                     ("stage b", lambda s: ran.append("b"))])
    out = io.StringIO()
    warmup.announce_and_compile(out)
    text = out.getvalue()
    assert "compiling kernels (first run only" in text and "`ahmp warmup`" in text
    assert "[1/2] stage a ..." in text and "[2/2] stage b ..." in text and ran == ["a", "b"]
    assert "kernels compiled in" in text


def test_warm_cache_says_nothing(monkeypatch: pytest.MonkeyPatch) -> None:
    """A warm cache adds no line and runs no stage."""
    monkeypatch.setattr(warmup, "cold_kernels", lambda: [])
    monkeypatch.setattr(warmup, "_stages", lambda: pytest.fail("a stage ran on a warm cache"))
    out = io.StringIO()
    warmup.announce_and_compile(out)
    assert out.getvalue() == ""


@pytest.mark.parametrize(("argv", "expected"), [
    (["plan", "--goal", "1"], False),
    (["plan", "--goal", "1", "--planner", "ahmp"], True),
    (["plan", "--goal", "1", "--trajectory", "t.json", "--verify"], True),
    (["demo"], True),
    (["roadmap", "build", "--store", "s.db"], True),
    (["inspect", "--store", "s.db"], False),
    (["warmup"], False),
])
def test_only_commands_that_run_kernels_announce(argv: list[str], expected: bool) -> None:
    """plan with an OMPL planner (no --verify) and inspect never import numba for the notice."""
    assert warmup.uses_kernels(build_parser().parse_args(argv)) is expected


def test_warmup_command_is_registered(capsys: pytest.CaptureFixture[str]) -> None:
    """`ahmp warmup --help` exits 0 and says what it compiles."""
    assert run(["warmup", "--help"]) == 0
    assert "numba" in capsys.readouterr().out
