"""The AHMP commands of ``ahmp``: roadmap build, plan --planner ahmp, inspect."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from ahmp_ompl.cli import run

ROOT = Path(__file__).resolve().parents[1]
GOALS = ROOT / "urdf" / "scenes" / "tank_goals.yaml"


def test_roadmap_build_writes_a_store(cli_store: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """roadmap build saves the roadmap; a second build without --force keeps it."""
    assert cli_store.is_file()
    assert run(["roadmap", "build", "--samples", "600", "--store", str(cli_store)]) == 0
    assert "already holds a roadmap of 600 milestones" in capsys.readouterr().out


def test_plan_ahmp_goal_sequence_then_recall(cli_store: Path, tmp_path: Path, uvms_context) -> None:  # type: ignore[no-untyped-def]
    """plan --planner ahmp solves a goal sequence; the same run again is answered by reuse, and
    every leg's path re-checks collision-free."""
    goals = yaml.safe_load(GOALS.read_text())["goals"][:4]
    gfile = tmp_path / "goals.yaml"
    gfile.write_text(yaml.safe_dump({"goals": goals}))
    outs = []
    for k in range(2):
        out = tmp_path / f"run{k}.json"
        code = run(["plan", "--planner", "ahmp", "--store", str(cli_store), "--goals", str(gfile),
                    "--evidence", "current=0.0,visibility=1.0", "--json", str(out)])
        assert code == 0
        outs.append(json.loads(out.read_text()))
    first, second = outs
    for key in ("status", "planner", "joint_names", "path", "planning_time_s", "path_length", "legs"):
        assert key in first
    assert first["status"] == "exact_solution" and first["planner"] == "AHMP"
    assert len(first["legs"]) == 4
    assert all(leg["source"] in ("direct", "search", "highway", "reuse") for leg in first["legs"])
    assert [leg["source"] for leg in second["legs"]] == ["reuse"] * 4
    assert all(leg["expansions"] == 0 for leg in second["legs"])
    for leg in second["legs"]:
        assert uvms_context.path_is_valid(np.array(leg["path"]))
    np.testing.assert_allclose(np.array(first["path"]), np.array(second["path"]))


def test_inspect_reports_store_content(cli_store: Path, capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    """inspect prints roadmap size, primitives, highway nodes and the network; --json has them."""
    out = tmp_path / "inspect.json"
    assert run(["inspect", "--store", str(cli_store), "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "600 milestones" in text and "primitives" in text and "P(Success" in text
    data = json.loads(out.read_text())
    assert data["roadmap_vertices"] == 600
    assert set(data["belief"]["cpds"]) >= {"Success", "Disturbance", "TrackingError"}


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["plan", "--planner", "rrt", "--store", "x.ahmp", "--goal", "1.2,3.1,0.7,0.4,2.2"], "only apply to --planner ahmp"),
        (["plan", "--planner", "ahmp", "--evidence", "current=fast", "--goal", "1.2,3.1,0.7,0.4,2.2"], "current"),
        (["plan", "--planner", "ahmp", "--goals", "/nonexistent/goals.yaml"], "goals file not found"),
        (["inspect", "--store", "/nonexistent/x.ahmp"], "store file not found"),
    ],
)
def test_bad_ahmp_input_exits_2_with_one_line(argv: list[str], needle: str, capsys: pytest.CaptureFixture[str]) -> None:
    """Bad AHMP options exit 2 with a one-line message naming the problem, no traceback."""
    assert run(argv) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


def test_store_of_another_robot_is_refused(cli_store: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A store made for the UVMS is refused for the arm alone, naming the differing field."""
    code = run(["plan", "--planner", "ahmp", "--store", str(cli_store), "--robot", str(ROOT / "urdf" / "alpha5.urdf"),
                "--goal", "3.1,0.8,0.5,2.1"])
    assert code == 2
    err = capsys.readouterr().err
    assert "robot_hash" in err or "joint_names" in err


def test_bn_weighted_search_from_the_cli(cli_store: Path, tmp_path: Path, uvms_context) -> None:  # type: ignore[no-untyped-def]
    """--w-uncertainty with high-current evidence plans a valid path; the SRDF 'clearance' group
    is the network's clearance feature, and an unknown --clearance-links link is refused."""
    from ahmp_ompl.srdf import read_group_links

    links = read_group_links(ROOT / "urdf" / "uvms.srdf", "clearance", uvms_context.robot)
    assert links is not None and "m1_link" in links and "vehicle_base_link" not in links
    goals = yaml.safe_load(GOALS.read_text())
    out = tmp_path / "bn.json"
    code = run(["plan", "--planner", "ahmp", "--store", str(cli_store), "--goal", ",".join(map(str, goals["goals"][5])),
                "--evidence", "current=0.6,visibility=0.5", "--w-uncertainty", "5", "--json", str(out)])
    assert code == 0
    doc = json.loads(out.read_text())
    assert doc["status"] == "exact_solution"
    assert uvms_context.path_is_valid(np.array(doc["path"]))
    assert run(["plan", "--planner", "ahmp", "--store", str(cli_store), "--goal", ",".join(map(str, goals["goals"][5])),
                "--clearance-links", "no_such_link"]) == 2
