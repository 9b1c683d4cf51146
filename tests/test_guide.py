"""docs/guide.md stays true: every ``ahmp`` command in it parses, its scene example loads and is
the shipped ``urdf/scenes/example.yaml``, its evidence table matches the network's keys and
thresholds, and the README, ``ahmp plan --help`` and the demo point to it."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest
import yaml

from ahmp_ompl.belief import BeliefOptions, Observation
from ahmp_ompl.cli.main import GUIDE, build_parser
from ahmp_ompl.scene import Scene
from conftest import find_erd_dir

ROOT = Path(__file__).resolve().parents[1]
#: How the guide names example-robot-data's robots folder in its commands.
ERD_VAR = "$R"
TEXT = (ROOT / "docs" / "guide.md").read_text(encoding="utf-8")


def _commands() -> list[str]:
    """The ``ahmp ...`` lines of the guide's bash blocks (continuation lines joined)."""
    out = []
    for block in re.findall(r"```bash\n(.*?)```", TEXT, re.S):
        for line in block.replace("\\\n", " ").splitlines():
            if line.strip().startswith("ahmp "):
                out.append(line.strip())
    return out


def test_guide_is_where_the_cli_says() -> None:
    """The path the CLI prints is the guide's, and the README links it."""
    assert (ROOT / GUIDE).is_file()
    assert "(docs/guide.md)" in (ROOT / "README.md").read_text(encoding="utf-8")


@pytest.mark.parametrize("command", _commands())
def test_every_guide_command_parses(command: str) -> None:
    """Each command of the guide is accepted by the parser, and its input files exist."""
    if ERD_VAR in command:  # example-robot-data's robots: resolve $R where the package is installed
        erd = find_erd_dir()
        if erd is None:
            pytest.skip("example-robot-data is not installed (pip install 'ahmp_ompl[test]')")
        command = command.replace(ERD_VAR, str(erd))
    args = build_parser().parse_args(shlex.split(command)[1:])
    for attr in ("robot", "scene", "urdf"):
        value = getattr(args, attr, None)
        if value and value != "none":
            assert (ROOT / value).is_file(), f"{command}: {value} is not in the repository"


def test_guide_lists_enough_commands() -> None:
    """The walk-through covers info, srdf, roadmap build, inspect, plan and the trajectory outputs."""
    joined = "\n".join(_commands())
    for needle in ("robot info", "robot srdf", "roadmap build", "inspect", "--planner ahmp", "--rosbag", "ahmp demo"):
        assert needle in joined, needle


def test_scene_example_loads_and_is_shipped(tmp_path: Path) -> None:
    """The YAML example is a valid scene and the same as urdf/scenes/example.yaml."""
    block = next(b for b in re.findall(r"```yaml\n(.*?)```", TEXT, re.S) if "obstacles:" in b)
    scene = Scene.from_dict(yaml.safe_load(block))
    assert scene.obstacle_names == ("floor", "pipe", "buoy")
    shipped = yaml.safe_load((ROOT / "urdf" / "scenes" / "example.yaml").read_text(encoding="utf-8"))
    assert shipped == yaml.safe_load(block)


def test_scene_table_names_every_key() -> None:
    """Every key the scene parser accepts appears in the guide's table."""
    from ahmp_ompl import scene as scene_module

    keys = {"name", "version", "robot_pose", "obstacles", "xyz", "rpy"}
    keys.update(*scene_module._FIELDS.values())
    for key in keys:
        assert f"| `{key}` |" in TEXT, key


def test_config_example_is_the_shipped_one() -> None:
    """The guide's configuration example holds the shipped file's values."""
    block = next(b for b in re.findall(r"```yaml\n(.*?)```", TEXT, re.S) if "ahmp:" in b)
    shipped = yaml.safe_load((ROOT / "urdf" / "config" / "uvms_planning.yaml").read_text(encoding="utf-8"))
    for key, value in yaml.safe_load(block).items():
        assert shipped[key] == value, key


def test_evidence_table_matches_the_network() -> None:
    """Keys and thresholds of the evidence table are the ones the code uses."""
    for key in Observation.PARSE_KEYS:
        assert f"`{key}`" in TEXT, key
    opts = BeliefOptions()
    for lo, hi in (opts.current_thresholds, opts.visibility_thresholds, opts.skerr_thresholds):
        assert re.search(rf"< {lo:g} ≤ \w+ < {hi:g} ≤", TEXT), (lo, hi)


def test_plan_help_points_to_the_guide(capsys) -> None:
    """`ahmp plan --help` names the guide."""
    with pytest.raises(SystemExit):
        build_parser().parse_args(["plan", "--help"])
    assert GUIDE in " ".join(capsys.readouterr().out.split())


@pytest.mark.slow
def test_guide_walkthrough_runs_as_written(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Every command of the guide runs as written, in the guide's order (its /tmp outputs and the
    store it names moved into a temporary folder), and exits 0; ``ahmp demo`` is run by
    tests/test_space_cli.py and the example-robot-data flow (``$R``) by tests/test_guide_robots.py."""
    from ahmp_ompl.cli import run

    monkeypatch.chdir(ROOT)
    commands = [c for c in _commands() if c != "ahmp demo" and ERD_VAR not in c]
    assert len(commands) >= 8
    for command in commands:
        argv = [a.replace("/tmp/", f"{tmp_path}/") for a in shlex.split(command)[1:]]
        argv = [str(tmp_path / a) if a == "uvms.ahmp" else a for a in argv]
        assert run(argv) == 0, command
    assert (tmp_path / "a5_bag").is_dir() and (tmp_path / "a5.png").is_file()


def test_guide_says_what_read_rosbag_returns_and_names_the_ros_extra() -> None:
    """The guide's read_rosbag sentence matches the function (a list of message dicts) and says
    which extra it needs."""
    assert 'read_rosbag("/tmp/a5_bag")[0]' in TEXT and "the list of the bag's messages" in TEXT
    assert "the `ros` extra" in TEXT and "pip install 'ahmp_ompl[ros]'" in TEXT
