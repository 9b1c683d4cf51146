"""Start-up: `ahmp --help`, `ahmp plan --help` and a plain `ahmp plan` import no heavy module they
do not use (read from `python -X importtime` in a fresh process), and the values the parser shows
without importing the library equal the library's own."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from ahmp_ompl.cli import facts

REPO = Path(__file__).resolve().parents[1]

#: Modules a command must not import before it uses them (issue 24 item 1): signal processing and
#: statistics (the disturbance simulation), the compiler, the cluster, the viewer, plotting, MuJoCo.
HEAVY = ("scipy.signal", "scipy.stats", "numba", "ray", "viser", "matplotlib", "mujoco")
#: What printing help needs none of either: the robot, collision and planning stack.
STACK = ("numpy", "ompl", "pinocchio", "coal", "scipy", "yourdfpy", "trimesh", "ruckig")
#: Hang guard (s) of one subprocess (not a budget: the load of the machine decides the time).
HANG_GUARD_S = 600


def _imported(*args: str, cwd: Path = REPO) -> set[str]:
    """The modules that ``python -X importtime -m ahmp_ompl.cli ARGS`` imports (its exit must be 0)."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.run([sys.executable, "-X", "importtime", "-m", "ahmp_ompl.cli", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=HANG_GUARD_S, check=False)
    assert proc.returncode == 0, proc.stderr[-2000:]
    names = {line.rsplit("|", 1)[1].strip() for line in proc.stderr.splitlines()
             if line.startswith("import time:") and line.count("|") == 2}
    assert "ahmp_ompl.cli.main" in names  # the importtime report was read
    return names


def _offending(names: set[str], prefixes: tuple[str, ...]) -> list[str]:
    return sorted(n for n in names if any(n == p or n.startswith(p + ".") for p in prefixes))


@pytest.mark.parametrize("args", [("--help",), ("plan", "--help"), ("roadmap", "build", "--help"),
                                  ("bench", "--help"), ("view", "--help"), ("robot", "--help")])
def test_help_imports_no_heavy_module(args: tuple[str, ...]) -> None:
    """Printing help loads the parser only: no scipy.signal/stats, numba, ray, viser, matplotlib,
    mujoco, and not even numpy, OMPL or pinocchio."""
    names = _imported(*args)
    assert _offending(names, HEAVY + STACK) == []


def test_plain_plan_imports_no_heavy_module(tmp_path: Path, tank_goals: dict[str, object]) -> None:
    """`ahmp plan --goal ...` with an OMPL planner plans without scipy.signal/stats, numba, ray,
    viser, matplotlib or mujoco."""
    goal = ",".join(f"{v:.6f}" for v in tank_goals["goals"][2])  # type: ignore[index]
    names = _imported("plan", "--goal", goal, "--time", "5", cwd=tmp_path)
    assert "ompl" in names and _offending(names, HEAVY) == []


def test_parser_values_equal_the_librarys() -> None:
    """Every value ahmp_ompl.cli.facts copies for the parser equals the constant it names."""
    from ahmp_ompl.ahmp.options import ROADMAP_MODES
    from ahmp_ompl.bench import CONFIGS
    from ahmp_ompl.bench.bn import BN_CONFIGS
    from ahmp_ompl.bench.bn_mujoco import BN_MUJOCO_CONFIGS
    from ahmp_ompl.bench.executors import EXECUTORS, RAY_INSTALL_HINT
    from ahmp_ompl.bench.result_file import RESULT_FILE
    from ahmp_ompl.collision import DEFAULT_PADDING
    from ahmp_ompl.collision.rule import DEFAULT_MOTION_RESOLUTION
    from ahmp_ompl.octomap import DEFAULT_RESOLUTION
    from ahmp_ompl.planner import AHMPOptions
    from ahmp_ompl.trajectory.options import DEFAULT_ACCEL_TIME_S, DEFAULT_JERK_TIME_S, MODES
    from ahmp_ompl.viewer.layers import DEFAULT_EDGE_CAP
    from ahmp_ompl.viewer.server import DEFAULT_HOST, DEFAULT_PORT

    assert facts.DEFAULT_PADDING == DEFAULT_PADDING
    assert facts.DEFAULT_MOTION_RESOLUTION == DEFAULT_MOTION_RESOLUTION
    assert facts.ROADMAP_MODES == ROADMAP_MODES
    assert facts.DEFAULT_MAP_RESOLUTION == DEFAULT_RESOLUTION
    assert AHMPOptions.max_samples == facts.DEFAULT_SAMPLES
    assert (AHMPOptions.k_neighbors, AHMPOptions.seed) == (facts.DEFAULT_K_NEIGHBORS, facts.DEFAULT_SEED)
    assert (*sorted(CONFIGS), *sorted(BN_CONFIGS), *sorted(BN_MUJOCO_CONFIGS)) == facts.BENCH_CONFIG_NAMES
    assert facts.BENCH_EXECUTORS == EXECUTORS and facts.RAY_INSTALL_HINT == RAY_INSTALL_HINT
    assert facts.BENCH_RESULT_FILE == RESULT_FILE
    assert (facts.TRAJECTORY_MODES, facts.DEFAULT_ACCEL_TIME_S, facts.DEFAULT_JERK_TIME_S) == (
        MODES, DEFAULT_ACCEL_TIME_S, DEFAULT_JERK_TIME_S)
    assert (facts.VIEW_EDGE_CAP, facts.VIEW_HOST, facts.VIEW_PORT) == (DEFAULT_EDGE_CAP, DEFAULT_HOST, DEFAULT_PORT)
