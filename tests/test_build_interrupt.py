"""An interrupted ``ahmp roadmap build`` is kept: the validated blocks are checkpointed to the
store as the build goes, so after SIGKILL, SIGINT or SIGTERM ``ahmp inspect`` shows the partial
roadmap and the next build resumes it to exactly the roadmap of an uninterrupted build. The
interruptions come from the build's test hook (a signal right after block K: deterministic)
and, once, from a real signal sent while the build runs."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from ahmp_ompl.cli import run
from ahmp_ompl.roadmap.batch import SIGNAL_AFTER_BLOCK_ENV
from ahmp_ompl.store import ExperienceStore

#: The build compared: a few blocks on the shipped UVMS and tank.
SAMPLES, SEED = 1500, 4
#: Seconds a build subprocess may take (start-up and numba's cache load included).
SUBPROCESS_TIMEOUT_S = 300
ROOT = Path(__file__).resolve().parent.parent


def _build_args(store: Path, samples: int = SAMPLES) -> list[str]:
    return ["roadmap", "build", "--store", str(store), "--samples", str(samples), "--seed", str(SEED)]


def _arrays(store: Path) -> tuple[dict[str, np.ndarray], dict[str, object]]:
    with ExperienceStore.open_existing(store) as st:
        loaded = st.load_roadmap()
    assert loaded is not None
    return loaded


def _default_sigint() -> None:
    """In the child before exec: Ctrl-C's default action, as in a terminal. A suite started in
    the background of a non-interactive shell (``cmd &``) inherits SIGINT ignored, and Python
    then installs no KeyboardInterrupt handler: the build would never see the signal."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _subprocess_build(store: Path, env_extra: dict[str, str], samples: int = SAMPLES) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, **env_extra}
    return subprocess.run([sys.executable, "-m", "ahmp_ompl.cli", *_build_args(store, samples)], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=SUBPROCESS_TIMEOUT_S, preexec_fn=_default_sigint)


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory: pytest.TempPathFactory) -> dict[str, np.ndarray]:
    """The roadmap arrays of one uninterrupted build."""
    store = tmp_path_factory.mktemp("ref") / "ref.ahmp"
    assert run(_build_args(store)) == 0
    arrays, meta = _arrays(store)
    assert meta["complete"] and len(arrays["vertices"]) == SAMPLES
    return arrays


def _assert_same_roadmap(store: Path, ref: dict[str, np.ndarray]) -> None:
    arrays, meta = _arrays(store)
    assert meta["complete"]
    for name in ("vertices", "indptr", "indices", "weights"):
        np.testing.assert_array_equal(arrays[name], ref[name], err_msg=name)


@pytest.mark.slow
@pytest.mark.parametrize("sig", ["SIGKILL", "SIGINT", "SIGTERM"])
def test_an_interrupted_build_is_kept_and_resumes_to_the_same_roadmap(
        sig: str, uninterrupted: dict[str, np.ndarray], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A build stopped by a signal after block 3: inspect shows 'partial N of M', a clean stop
    (SIGINT, SIGTERM) says what it kept, and the next build gives the uninterrupted roadmap."""
    store = tmp_path / "s.ahmp"
    proc = _subprocess_build(store, {SIGNAL_AFTER_BLOCK_ENV: f"3:{sig}"})
    signum = int(getattr(signal, sig))
    if sig == "SIGKILL":
        assert proc.returncode == -signum, proc.stderr[-2000:]
    else:
        assert proc.returncode == 128 + signum, proc.stderr[-2000:]
        assert f"ahmp: interrupted by {sig}: kept " in proc.stderr
        assert f" of {SAMPLES} milestones (" in proc.stderr and "run the same command to continue" in proc.stderr
    arrays, meta = _arrays(store)
    kept = len(arrays["vertices"])
    assert 0 < kept < SAMPLES and not meta["complete"]
    assert run(["inspect", "--store", str(store)]) == 0
    assert f"(partial {kept} of {SAMPLES})" in capsys.readouterr().out
    assert run(_build_args(store)) == 0
    assert f"holds a partial roadmap of {kept} milestones; continuing it" in capsys.readouterr().out
    _assert_same_roadmap(store, uninterrupted)


@pytest.mark.slow
def test_a_real_sigint_during_a_build_exits_cleanly_keeping_the_blocks(tmp_path: Path) -> None:
    """Ctrl-C (SIGINT sent to the running build once it has checkpointed) exits 130 with the line
    saying what was kept; the store holds that partial roadmap."""
    store = tmp_path / "s.ahmp"
    big = 50_000  # far more than the test waits for
    proc = subprocess.Popen([sys.executable, "-m", "ahmp_ompl.cli", *_build_args(store, big)], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=_default_sigint)
    try:
        deadline = time.monotonic() + SUBPROCESS_TIMEOUT_S
        while time.monotonic() < deadline and proc.poll() is None:  # until the first checkpoint is in the store
            if store.exists() and _has_roadmap(store):
                break
            time.sleep(0.5)
        assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""
        proc.send_signal(signal.SIGINT)
        _out, err = proc.communicate(timeout=SUBPROCESS_TIMEOUT_S)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, err[-2000:]
    assert "ahmp: interrupted by SIGINT: kept " in err
    arrays, meta = _arrays(store)
    assert not meta["complete"] and 0 < len(arrays["vertices"]) < big
    assert f"kept {len(arrays['vertices'])} of {big} milestones" in err


def _has_roadmap(store: Path) -> bool:
    try:
        with ExperienceStore.open_existing(store) as st:
            return st.has_roadmap()
    except Exception:  # created but not initialized yet
        return False
