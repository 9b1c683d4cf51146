"""Every input and output path of ``ahmp`` is checked before any work: a bad one exits 2 with one
line on stderr and leaves no file behind; files are written atomically; third-party log lines
(yourdfpy, OMPL) never reach the terminal on a bad input."""

from __future__ import annotations

import argparse
import logging
import os
import subprocess
import sys
from pathlib import Path

import pytest

from ahmp_ompl.bench import RESULT_FILE
from ahmp_ompl.cli import run
from ahmp_ompl.cli.common import PathArg, PathKind, atomic_write
from ahmp_ompl.cli.main import dispatch
from ahmp_ompl.errors import InputError

#: A collision-free UVMS goal (tank_goals.yaml goals[0]); reached in one straight motion.
GOAL = "1.332,3.063,0.917,0.78,2.533"

#: Hang guard (s) of a subprocess ``ahmp`` run (a first run may compile kernels; the machine may be loaded).
SUBPROCESS_TIMEOUT = 600  # a hang guard, not a budget: a loaded machine may take minutes

#: A URDF cut short: yourdfpy logs two ERROR lines, recovers, and finds no joints.
TRUNCATED_URDF = '<robot name="x"><link name="a"/>'

#: Bytes that are not UTF-8 (a PNG header and binary noise).
BINARY = b"\x89PNG\r\n\x1a\n\x00\xff\xfe\xf5" * 64

#: bad-input case -> (argv, phrase the one error line must contain). Paths are relative to the
#: test's working folder, which holds ``in/`` (see :func:`_inputs`).
CASES: dict[str, tuple[list[str], str]] = {
    "binary scene": (["plan", "--scene", "in/binary.yaml", "--goal", GOAL], "scene file in/binary.yaml is not a text file"),
    "binary goals file": (["plan", "--goals", "in/binary.yaml"], "goals file in/binary.yaml is not a text file"),
    "binary URDF": (["plan", "--robot", "in/binary.urdf", "--goal", "0"], "URDF file in/binary.urdf is not a text file"),
    "binary SRDF": (["plan", "--srdf", "in/binary.srdf", "--goal", GOAL], "SRDF file in/binary.srdf is not a text file"),
    "malformed URDF": (["plan", "--robot", "in/bad.urdf", "--goal", "0"], "bad.urdf"),
    "package dir is a file": (["plan", "--package-dir", "in/plain.txt", "--goal", GOAL], "not a folder"),
    "package dir missing": (["plan", "--package-dir", "in", "--package-dir", "nowhere", "--goal", GOAL],
                            "--package-dir nowhere: folder not found"),
    "scene is a folder": (["plan", "--scene", "in", "--goal", GOAL], "scene file in is a folder"),
    "missing goals file": (["plan", "--goals", "nope.yaml"], "goals file not found: nope.yaml"),
    "plot extension": (["plan", "--goal", GOAL, "--trajectory", "t.json", "--plot", "out.png1"],
                       "extension '.png1' is not supported"),
    "csv extension": (["plan", "--goal", GOAL, "--csv", "out.txt"], "extension '.txt' is not supported (use .csv)"),
    "trajectory without extension": (["plan", "--goal", GOAL, "--trajectory", "traj"], "no extension"),
    "json in a missing folder": (["plan", "--goal", GOAL, "--json", "missing/out.json"], "does not exist"),
    "trajectory in a missing folder": (["plan", "--goal", GOAL, "--trajectory", "missing/t.json", "--json", "o.json"],
                                       "folder missing does not exist"),
    "json under a regular file": (["plan", "--goal", GOAL, "--json", "in/plain.txt/out.json"], "is not a folder"),
    "json names a folder": (["plan", "--goal", GOAL, "--json", "in/folder.json"], "is a folder, not a file"),
    "two outputs, one file": (["plan", "--goal", GOAL, "--json", "same.json", "--trajectory", "same.json"],
                              "name the same file"),
    "export-ompl in a missing folder": (["roadmap", "build", "--samples", "20", "--store", "new.ahmp",
                                         "--export-ompl", "missing/roadmap.graph"], "does not exist"),
    "export-ompl under a regular file": (["roadmap", "build", "--samples", "20", "--store", "new.ahmp",
                                          "--export-ompl", "in/plain.txt/roadmap.graph"], "is not a folder"),
    "store in a missing folder": (["roadmap", "build", "--samples", "20", "--store", "missing/new.ahmp"],
                                  "does not exist"),
    "store names a folder": (["roadmap", "build", "--samples", "20", "--store", "in"], "is a folder, not a file"),
    "ahmp plan, bad json next to a new store": (["plan", "--planner", "ahmp", "--store", "new.ahmp", "--samples", "20",
                                                 "--goal", GOAL, "--json", "missing/out.json"], "does not exist"),
    "inspect a folder": (["inspect", "--store", "in"], "--store in is not a file"),
    "bench --rewrite, corrupt result": (["bench", "--rewrite", "--out", "in/bench"], "is not a readable bench result"),
    "bench --doc under a regular file": (["bench", "--rewrite", "--out", "in/bench", "--doc", "in/plain.txt/results.md"],
                                         "is not a folder"),
    "bench --doc extension": (["bench", "--doc", "results.txt"], "extension '.txt' is not supported (use .md)"),
    "bench --out is a regular file": (["bench", "--out", "in/plain.txt"], "--out in/plain.txt is a file, not a folder"),
    "demo plot extension": (["demo", "--plot", "demo.gif1"], "extension '.gif1' is not supported"),
}


def _inputs(root: Path) -> None:
    """The input files the cases name, under ``root/in``."""
    folder = root / "in"
    folder.mkdir()
    for name in ("binary.yaml", "binary.urdf", "binary.srdf"):
        (folder / name).write_bytes(BINARY)
    (folder / "bad.urdf").write_text("hello")
    (folder / "plain.txt").write_text("a regular file\n")
    (folder / "folder.json").mkdir()
    (folder / "bench").mkdir()
    (folder / "bench" / RESULT_FILE).write_bytes(b"not a result")


def _tree(root: Path) -> set[Path]:
    return {p.relative_to(root) for p in root.rglob("*")}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_input_exits_2_with_one_line_and_no_file(
    case: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capfd: pytest.CaptureFixture[str]
) -> None:
    """A bad path argument exits 2 with one stderr line naming it; no file is created or changed."""
    _inputs(tmp_path)
    monkeypatch.chdir(tmp_path)
    before = _tree(tmp_path)
    argv, phrase = CASES[case]
    code = run(argv)
    out, err = capfd.readouterr()
    lines = err.strip().splitlines()
    assert code == 2, err
    assert len(lines) == 1, err
    assert lines[0].startswith("ahmp: error: ") and phrase in lines[0], lines[0]
    assert "Traceback" not in out + err
    assert _tree(tmp_path) == before


def _ahmp(args: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    script = Path(sys.executable).with_name("ahmp")
    cmd = [str(script)] if script.is_file() else [sys.executable, "-m", "ahmp_ompl.cli"]
    env = dict(os.environ, PYTHONWARNINGS="ignore")
    return subprocess.run([*cmd, *args], capture_output=True, text=True, timeout=SUBPROCESS_TIMEOUT, cwd=cwd,
                          env=env, check=False)


@pytest.mark.parametrize(
    ("argv", "phrase"),
    [
        (["plan", "--robot", "in/truncated.urdf", "--goal", "0"], "truncated.urdf"),
        (["plan", "--scene", "in/binary.yaml", "--goal", GOAL], "not a text file"),
        (["roadmap", "build", "--samples", "20", "--store", "new.ahmp", "--export-ompl", "in/plain.txt/rm.graph"],
         "is not a folder"),
    ],
    ids=["truncated URDF", "binary scene", "export-ompl unwritable"],
)
def test_bad_input_as_a_program_prints_only_our_line(tmp_path: Path, argv: list[str], phrase: str) -> None:
    """As a program, a bad input gives our one line only: no yourdfpy, OMPL or nanobind lines."""
    _inputs(tmp_path)
    (tmp_path / "in" / "truncated.urdf").write_text(TRUNCATED_URDF)
    before = _tree(tmp_path)
    proc = _ahmp(argv, tmp_path)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2, proc.stderr
    assert len(lines) == 1 and lines[0].startswith("ahmp: error: ") and phrase in lines[0], proc.stderr
    assert proc.stdout == ""
    assert _tree(tmp_path) == before


def test_yourdfpy_records_are_silenced_while_the_urdf_is_parsed(
    tmp_path: Path, caplog: pytest.LogCaptureFixture, capfd: pytest.CaptureFixture[str]
) -> None:
    """In-process too, a truncated URDF logs nothing from yourdfpy; the one error line remains."""
    urdf = tmp_path / "truncated.urdf"
    urdf.write_text(TRUNCATED_URDF)
    caplog.set_level(logging.DEBUG)
    assert run(["plan", "--robot", str(urdf), "--goal", "0"]) == 2
    assert [r for r in caplog.records if r.name.startswith("yourdfpy")] == []
    assert "truncated.urdf" in capfd.readouterr().err
    assert logging.getLogger("yourdfpy").level == logging.NOTSET  # restored after parsing


def test_atomic_write_leaves_nothing_when_the_writer_fails(tmp_path: Path) -> None:
    """A writer that fails half-way leaves neither the target nor a temporary file; an existing
    target keeps its content."""
    target = tmp_path / "out.json"

    def half(path: Path) -> None:
        path.write_text("{")
        raise RuntimeError("disk on fire")

    with pytest.raises(RuntimeError):
        atomic_write(target, half)
    assert list(tmp_path.iterdir()) == []
    target.write_text("old\n")
    with pytest.raises(RuntimeError):
        atomic_write(target, half)
    assert [p.name for p in tmp_path.iterdir()] == ["out.json"] and target.read_text() == "old\n"
    atomic_write(target, lambda p: p.write_text("new\n"))
    assert [p.name for p in tmp_path.iterdir()] == ["out.json"] and target.read_text() == "new\n"


def test_failed_command_removes_the_store_it_created(tmp_path: Path) -> None:
    """A command that fails after creating a new store (and its SQLite side files) leaves none."""
    store = tmp_path / "new.ahmp"

    def fails(args: argparse.Namespace) -> int:
        store.write_bytes(b"SQLite format 3\x00")
        Path(f"{store}-wal").write_bytes(b"")
        raise InputError("the roadmap does not fit")

    args = argparse.Namespace(store=str(store), func=fails, paths=(PathArg("store", "--store", PathKind.STORE),))
    with pytest.raises(InputError):
        dispatch(args)
    assert list(tmp_path.iterdir()) == []


def test_existing_store_survives_a_failed_command(tmp_path: Path) -> None:
    """An existing store is never removed when a command fails."""
    store = tmp_path / "old.ahmp"
    store.write_bytes(b"SQLite format 3\x00")

    def fails(args: argparse.Namespace) -> int:
        raise InputError("bad goal")

    args = argparse.Namespace(store=str(store), func=fails, paths=(PathArg("store", "--store", PathKind.STORE),))
    with pytest.raises(InputError):
        dispatch(args)
    assert store.read_bytes() == b"SQLite format 3\x00"
