"""Shared fixtures: the shipped UVMS robot, the tank scene and goals, an OMPL planning context, and
the example-robot-data folder (robots the project does not ship).

Session-scoped objects are read-only. A test that mutates a scene must use ``fresh_tank_scene``;
``tank_scene`` fails the test that changed the shared one.
"""

from __future__ import annotations

import atexit
import contextlib
import os
import sys
import sysconfig
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from ahmp_ompl.collision import CollisionOptions
from ahmp_ompl.resources import data_dir, default_robot, default_scene
from ahmp_ompl.robot import RobotModel
from ahmp_ompl.scene import Scene
from ahmp_ompl.space import PlanningContext, seed_ompl
from ahmp_ompl.srdf import read_group_state

#: OMPL's global seed for the test process: the CLI default, so in-process `ahmp plan` runs
#: agree with it (OMPL takes a seed only before its first draw, and maps 0 to 1).
OMPL_TEST_SEED = 0

#: example-robot-data's robots folder inside a cmeel-packaged install.
_ERD_RELATIVE = Path("cmeel.prefix") / "share" / "example-robot-data" / "robots"


def pytest_configure(config: pytest.Config) -> None:
    """Compile the numba kernels once if their cache is cold (a fresh clone in CI: as ``ahmp
    warmup`` does, in a child process), so no test's output carries the first-run notice; then
    seed OMPL once, before any test draws from its RNG, so planner runs repeat."""
    from ahmp_ompl.cli.warmup import announce_and_compile

    announce_and_compile()
    seed_ompl(OMPL_TEST_SEED)


def _quiet_interpreter_teardown() -> None:
    """Point fd 2 at /dev/null once everything else has been said.

    nanobind checks for live OMPL objects after the interpreter has torn down and prints a
    screen of "nanobind: leaked N instances/types/functions" lines (objects held by C++ callbacks
    into Python, e.g. a validity function closing over its SimpleSetup, are never collected).
    The report is about OMPL's bindings, not about a test, and it comes after pytest's summary:
    this handler runs last among Python's exit handlers, just before that check. The `ahmp`
    command does the same with ``os._exit`` (ahmp_ompl.cli.main)."""
    with contextlib.suppress(OSError, ValueError):
        sys.stdout.flush()
        sys.stderr.flush()
        fd = os.open(os.devnull, os.O_WRONLY)
        os.dup2(fd, 2)


def pytest_unconfigure(config: pytest.Config) -> None:
    """Silence nanobind's leak screen at exit (registered now: after the summary is printed)."""
    atexit.register(_quiet_interpreter_teardown)


def find_erd_dir() -> Path | None:
    """example-robot-data's ``robots`` folder, or ``None`` when the package is not installed."""
    roots = [sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"], *sys.path]
    for root in roots:
        if not root:
            continue
        cand = Path(root) / _ERD_RELATIVE
        if cand.is_dir():
            return cand
    return None


@pytest.fixture(scope="session")
def erd_dir() -> Path:
    """example-robot-data's robots folder (skips the test when it is absent)."""
    found = find_erd_dir()
    if found is None:
        pytest.skip("example-robot-data is not installed (pip install 'ahmp_ompl[test]')")
    return found


@pytest.fixture(scope="session")
def ur5_urdf(erd_dir: Path) -> Path:
    """The UR5 URDF of example-robot-data (STL collision meshes behind package:// URIs)."""
    path = erd_dir / "ur_description" / "urdf" / "ur5_robot.urdf"
    if not path.is_file():
        pytest.skip(f"{path} is missing from example-robot-data")
    return path


@pytest.fixture(scope="session")
def ur5_robot(ur5_urdf: Path) -> RobotModel:
    """The UR5 loaded through RobotModel.from_urdf."""
    return RobotModel.from_urdf(ur5_urdf)


@pytest.fixture(scope="session")
def uvms_srdf() -> Path:
    """The shipped UVMS SRDF (home pose)."""
    return data_dir() / "uvms.srdf"


@pytest.fixture(scope="session")
def uvms_robot() -> RobotModel:
    """The shipped BlueROV2 Heavy + Alpha 5 UVMS (heave, axis_e, axis_d, axis_c, axis_b)."""
    return RobotModel.from_urdf(default_robot())


@pytest.fixture(scope="session")
def uvms_home(uvms_robot: RobotModel, uvms_srdf: Path) -> np.ndarray:
    """The SRDF ``home`` group state of the UVMS."""
    home = read_group_state(uvms_srdf, "home", uvms_robot)
    assert home is not None, "uvms.srdf has no 'home' group_state"
    return home


@pytest.fixture(scope="session")
def _shared_tank_scene() -> Scene:
    """One tank scene for the whole session (never mutated)."""
    return Scene.from_yaml(default_scene())


@pytest.fixture
def tank_scene(_shared_tank_scene: Scene) -> Iterator[Scene]:
    """The shared, read-only tank scene; fails the test if it changed it."""
    version = _shared_tank_scene.version
    yield _shared_tank_scene
    assert _shared_tank_scene.version == version, (
        "a test mutated the shared tank scene; use fresh_tank_scene"
    )


@pytest.fixture
def fresh_tank_scene() -> Scene:
    """A newly loaded tank scene that the test may change."""
    return Scene.from_yaml(default_scene())


@pytest.fixture(scope="session")
def uvms_context(
    uvms_robot: RobotModel, _shared_tank_scene: Scene, uvms_home: np.ndarray, uvms_srdf: Path
) -> PlanningContext:
    """PlanningContext of the UVMS in the shared tank (coal backend, SRDF, reference = home)."""
    return PlanningContext(
        uvms_robot,
        _shared_tank_scene,
        collision=CollisionOptions(srdf=uvms_srdf),
        reference=uvms_home,
    )


@pytest.fixture(scope="session")
def tank_goals() -> dict[str, Any]:
    """``tank_goals.yaml`` with ``home`` (5,), ``goals`` (10, 5) and ``pairs`` (7, 2, 5) as arrays."""
    doc = yaml.safe_load((data_dir() / "scenes" / "tank_goals.yaml").read_text())
    return {
        "home": np.asarray(doc["home"], dtype=float),
        "goals": np.asarray(doc["goals"], dtype=float),
        "pairs": np.asarray(doc["pairs"], dtype=float),
    }


#: Roadmap milestones of :func:`cli_store`: enough for the tank's goals, quick to build.
CLI_STORE_SAMPLES = 600


@pytest.fixture(scope="module")
def cli_store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An experience store built by ``ahmp roadmap build`` (UVMS in the tank, 600 milestones,
    seed 0), one per test module: the module's tests may add primitives and outcomes to it."""
    from ahmp_ompl.cli import run

    path = tmp_path_factory.mktemp("store") / "uvms.ahmp"
    assert run(["roadmap", "build", "--samples", str(CLI_STORE_SAMPLES), "--store", str(path), "--seed", "0"]) == 0
    return path
