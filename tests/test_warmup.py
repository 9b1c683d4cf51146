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


def test_cold_cache_is_announced_before_the_compilation(monkeypatch: pytest.MonkeyPatch) -> None:
    """A cold cache prints "compiling kernels (first run only" first, then the compilation's
    output, then how long it took."""
    monkeypatch.setattr(warmup, "cold_kernels", lambda: ["_search_kernels.kernel"])
    monkeypatch.setattr(warmup, "_compile_in_child", lambda out: out.write("[stages]\n") and 3.0)
    out = io.StringIO()
    warmup.announce_and_compile(out)
    lines = out.getvalue().splitlines()
    assert lines[0].startswith("ahmp: compiling kernels (first run only") and "`ahmp warmup`" in lines[0]
    assert lines[1] == "[stages]" and lines[2].startswith("ahmp: kernels compiled in 3 s")


def test_compilation_names_each_stage(monkeypatch: pytest.MonkeyPatch) -> None:
    """compile_kernels prints one "[i/n] stage ... s" line per stage, in order."""
    ran: list[str] = []
    monkeypatch.setattr(warmup, "_stages", lambda: [("stage a", lambda s: ran.append("a")),
                                                     ("stage b", lambda s: ran.append("b"))])
    out = io.StringIO()
    warmup.compile_kernels(out, prefix="")
    lines = out.getvalue().splitlines()
    assert lines[0].startswith("[1/2] stage a ... ") and lines[1].startswith("[2/2] stage b ... ")
    assert ran == ["a", "b"]


def test_warm_cache_says_nothing(monkeypatch: pytest.MonkeyPatch) -> None:
    """A warm cache adds no line and runs no stage."""
    monkeypatch.setattr(warmup, "cold_kernels", lambda: [])
    monkeypatch.setattr(warmup, "_compile_in_child", lambda out: pytest.fail("compiled on a warm cache"))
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
