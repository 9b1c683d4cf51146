"""The guide's "your own robot" flow on example-robot-data's Panda, UR5 and Z1: ``robot info`` →
``robot srdf`` (merged into the robot's SRDF) → ``plan`` between two valid states."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from ahmp_ompl.cli import run
from ahmp_ompl.ik import solve_position_ik
from ahmp_ompl.scene import Scene
from ahmp_ompl.space import load_problem
from ahmp_ompl.srdf import merge_disabled_collisions, read_disabled_collisions

#: Random configurations of the collision matrix in these tests (the guide uses 10,000).
SAMPLES = "200"
#: Planning time per leg (s): RRTConnect solves these in well under a second.
PLAN_TIME = "5"
#: The Panda's finger value in its SRDF ``default`` state (m).
PANDA_FINGER = 0.001
PANDA_ARM = tuple(f"panda_joint{i}" for i in range(1, 8))


def _robot(erd_dir: Path, rel: str) -> Path:
    path = erd_dir / rel
    if not path.is_file():
        pytest.skip(f"{path} is missing from example-robot-data")
    return path


@pytest.fixture(scope="module")
def panda(erd_dir: Path) -> Path:
    """The Panda URDF (its SRDF is found in ../srdf/)."""
    return _robot(erd_dir, "panda_description/urdf/panda.urdf")


@pytest.fixture(scope="module")
def z1(erd_dir: Path) -> Path:
    """The Z1 URDF (its SRDF's ``home`` is in self-collision)."""
    return _robot(erd_dir, "z1_description/urdf/z1.urdf")


@pytest.fixture(scope="module")
def ur5(erd_dir: Path) -> Path:
    """The UR5 URDF (no SRDF is found for it)."""
    return _robot(erd_dir, "ur_description/urdf/ur5_robot.urdf")


def _srdf(urdf: Path, out: Path, capsys: pytest.CaptureFixture[str], *extra: str) -> str:
    assert run(["robot", "srdf", str(urdf), "--samples", SAMPLES, "--out", str(out), *extra]) == 0
    return capsys.readouterr().out


def _plan(urdf: Path, srdf: Path, *args: str) -> int:
    return run(["plan", "--robot", str(urdf), "--srdf", str(srdf), "--planner", "rrtconnect",
                "--time", PLAN_TIME, *args])


def test_panda_flow(panda: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Panda: info, srdf, then a plan from its own default state (the arm group, fingers held)."""
    assert run(["robot", "info", str(panda)]) == 0
    info = capsys.readouterr().out
    assert "planning group 'arm' of panda.srdf" in info and "panda_finger_joint1 held at 0.001" in info
    out = tmp_path / "panda.srdf"
    text = _srdf(panda, out, capsys)
    assert "kept 3 groups, 1 group state, 1 end effector" in text and "*default: ok" in text
    assert _plan(panda, out, "--goal", "0.5,-0.5,0,-2,0,1.5,0.7") == 0
    assert "start: group_state 'default' of panda.srdf" in capsys.readouterr().out


def test_ur5_flow(ur5: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """UR5 (no SRDF): srdf writes a new one, then a plan from the zero configuration."""
    assert run(["robot", "info", str(ur5)]) == 0
    out = tmp_path / "ur5.srdf"
    text = _srdf(ur5, out, capsys)
    assert "8 pairs disabled (8 adjacent" in text and "named states: none" in text
    assert _plan(ur5, out, "--goal", "0.5,-1,1,0,0.5,0") == 0


def test_z1_flow_says_home_is_in_collision_and_plans_from_a_valid_state(
    z1: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Z1: home is named as in collision (link02–link06) at every step; arm_up plans."""
    assert run(["robot", "info", str(z1)]) == 0
    assert "home: 0, 0, 0, 0, 0, 0  -- NOT usable: in collision (link02–link06)" in capsys.readouterr().out
    out = tmp_path / "z1.srdf"
    text = _srdf(z1, out, capsys)
    assert "*home: in collision (link02–link06)" in text and "arm_up: ok" in text
    assert _plan(z1, out, "--goal", "0.5,1,-1,0,0,0") == 2
    err = capsys.readouterr().err
    assert "link02–link06" in err and "valid named state (arm_up)" in err
    assert _plan(z1, out, "--start", "arm_up", "--goal", "0.5,1,-1,0,0,0") == 0


def test_z1_disable_default_marks_home_pairs_default(z1: Path, tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    """--disable-default writes the pairs in collision in MoveIt's default pose as Default."""
    out = tmp_path / "z1.srdf"
    text = _srdf(z1, out, capsys, "--disable-default")
    entries = {frozenset((a, b)): why for a, b, why in read_disabled_collisions(out)}
    assert entries[frozenset(("link02", "link06"))] == "Default"
    assert "*home: ok" in text


def test_merged_srdf_keeps_groups_states_and_user_pairs(panda: Path, tmp_path: Path,
                                                        capsys: pytest.CaptureFixture[str]) -> None:
    """The merged Panda SRDF keeps its groups, group state and end effector; a second run
    replaces only its own block (same file), and a user entry survives."""
    src = (panda.parent.parent / "srdf" / "panda.srdf").read_text(encoding="utf-8")
    user = '    <disable_collisions link1="panda_link0" link2="panda_link7" reason="User"/>\n</robot>'
    mine = tmp_path / "in.srdf"
    mine.write_text(src.replace("</robot>", user), encoding="utf-8")
    out = tmp_path / "panda.srdf"
    _srdf(panda, out, capsys, "--srdf", str(mine))
    first = out.read_text(encoding="utf-8")
    root = ET.fromstring(first)
    assert [g.get("name") for g in root.findall("group")] == ["arm", "hand", "arm_and_hand"]
    state = root.find("group_state")
    assert state is not None and state.get("name") == "default" and len(state.findall("joint")) == 8
    assert root.find("end_effector") is not None
    reasons = [why for _, _, why in read_disabled_collisions(out)]
    assert "Never" not in reasons and reasons.count("User") == 1
    _srdf(panda, out, capsys, "--srdf", str(out))
    assert out.read_text(encoding="utf-8") == first


def test_merge_keeps_comments_and_writes_before_robot_end() -> None:
    """A document without computed entries gets the block before </robot>; comments stay."""
    doc = '<robot name="r">\n  <!-- keep me -->\n  <group name="g"><joint name="j"/></group>\n</robot>\n'
    merged = merge_disabled_collisions(doc, [("a", "b", "Adjacent")], "r", "test")
    assert "<!-- keep me -->" in merged.text and merged.text.index('link1="a"') > merged.text.index("<group")
    assert merged.written == 1 and merged.kept["group"] == 1 and not merged.replaced


def test_panda_fingers_do_not_move_in_plans_or_ik(panda: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The Panda plans its arm by default: the finger is held at its default value through a
    plan and through position IK."""
    problem = load_problem(panda, Scene(name="empty"))
    robot = problem.context.robot
    assert robot.joint_names == PANDA_ARM and problem.hand_joints == ("panda_finger_joint1",)
    assert robot.fixed_values["panda_finger_joint1"] == pytest.approx(PANDA_FINGER)
    target = robot.link_position(np.array([0.3, -0.4, 0.1, -2.0, 0.1, 1.8, 0.6]), "panda_hand_tcp")
    sols = solve_position_ik(problem.context.checker, "panda_hand_tcp", target, reference=problem.home, rng=0)
    assert len(sols[0]) == len(PANDA_ARM)
    full = robot.full_configuration(sols[0])
    finger = robot.model.idx_qs[robot.model.getJointId("panda_finger_joint1")]
    assert full[finger] == pytest.approx(PANDA_FINGER)
    assert run(["plan", "--robot", str(panda), "--planner", "rrtconnect", "--time", PLAN_TIME,
                "--goal", "0.5,-0.5,0,-2,0,1.5,0.7", "--json", "-"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert tuple(doc["joint_names"]) == PANDA_ARM
