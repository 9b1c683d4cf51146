"""Robot conveniences: ``ahmp robot info``, the SRDF found in the conventional ``../srdf/``
folder, SRDF group states other than ``home`` (chosen, said, and usable by name with --start and
--goal), and out-of-limit starts refused with the joint and its limits (never clipped)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ahmp_ompl.cli import run
from ahmp_ompl.space import load_problem
from ahmp_ompl.srdf import choose_home, find_srdf

TWO_LINK = """<?xml version="1.0"?>
<robot name="twolink">
  <link name="base"/>
  <link name="upper"><collision><origin xyz="0.2 0 0"/><geometry><box size="0.4 0.05 0.05"/></geometry></collision></link>
  <link name="fore"><collision><origin xyz="0.15 0 0"/><geometry><box size="0.3 0.04 0.04"/></geometry></collision></link>
  <joint name="shoulder" type="revolute">
    <parent link="base"/><child link="upper"/><axis xyz="0 0 1"/>
    <limit lower="{lower}" upper="1.5" velocity="1.0" effort="1"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="upper"/><child link="fore"/><origin xyz="0.4 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" velocity="1.0" effort="1"/>
  </joint>
</robot>
"""
SRDF = """<?xml version="1.0"?>
<robot name="twolink">
  <group name="arm"><joint name="shoulder"/><joint name="elbow"/></group>
  <group_state name="stowed" group="arm"><joint name="shoulder" value="0.3"/><joint name="elbow" value="1.0"/></group_state>
  <group_state name="ready" group="arm"><joint name="shoulder" value="0.6"/><joint name="elbow" value="-0.5"/></group_state>
  <group_state name="wild" group="arm"><joint name="shoulder" value="3.0"/><joint name="elbow" value="0.0"/></group_state>
  <disable_collisions link1="upper" link2="fore" reason="Adjacent"/>
</robot>
"""


def _description(tmp_path: Path, lower: float = 0.2, srdf: bool = True) -> Path:
    """``twolink_description/urdf/twolink.urdf`` (+ ``srdf/twolink.srdf``): the ROS package layout."""
    pkg = tmp_path / "twolink_description"
    (pkg / "urdf").mkdir(parents=True)
    urdf = pkg / "urdf" / "twolink.urdf"
    urdf.write_text(TWO_LINK.format(lower=lower))
    if srdf:
        (pkg / "srdf").mkdir()
        (pkg / "srdf" / "twolink.srdf").write_text(SRDF)
    return urdf


def test_srdf_in_the_srdf_folder_is_found_and_ready_is_the_default_start(tmp_path):
    """../srdf/<stem>.srdf is found; 'ready' beats a state listed before it; all states by name."""
    urdf = _description(tmp_path)
    assert find_srdf(urdf) == (tmp_path / "twolink_description" / "srdf" / "twolink.srdf").resolve()
    problem = load_problem(urdf)
    assert problem.srdf is not None and problem.home_name == "ready"
    np.testing.assert_allclose(problem.home, [0.6, -0.5])
    assert list(problem.named_states) == ["stowed", "ready", "wild"]
    next_to = urdf.with_suffix(".srdf")
    next_to.write_text(SRDF.replace('"ready"', '"home"'))  # next to the URDF wins over ../srdf/
    assert find_srdf(urdf) == next_to and load_problem(urdf).home_name == "home"


def test_choose_home_prefers_names_then_the_most_joints():
    """home > ready > default > the state setting most planning joints; None if none sets one."""
    q = np.zeros(2)
    assert choose_home({"default": (q, 2), "ready": (q, 1)}) == "ready"
    assert choose_home({"open": (q, 1), "pose": (q, 2)}) == "pose"
    assert choose_home({"gripper_open": (q, 0)}) is None


def test_plan_says_which_state_starts_and_takes_names(tmp_path, capsys):
    """`ahmp plan` names the chosen state; --start NAME and --goal NAME use the SRDF's states."""
    urdf = _description(tmp_path)
    out = tmp_path / "out.json"
    assert run(["plan", "--robot", str(urdf), "--goal", "stowed", "--json", str(out), "--time", "1"]) == 0
    text = capsys.readouterr().out
    assert "start: group_state 'ready' of twolink.srdf" in text
    doc = json.loads(out.read_text())
    np.testing.assert_allclose(doc["start"], [0.6, -0.5])
    np.testing.assert_allclose(doc["goal"], [0.3, 1.0])
    assert run(["plan", "--robot", str(urdf), "--start", "stowed", "--goal", "0.8,0.2", "--json", str(out)]) == 0
    np.testing.assert_allclose(json.loads(out.read_text())["start"], [0.3, 1.0])
    assert run(["plan", "--robot", str(urdf), "--start", "parked", "--goal", "0.8,0.2"]) == 2
    err = capsys.readouterr().err
    assert "'parked' is not a group_state of twolink.srdf" in err and "stowed, ready, wild" in err


def test_out_of_limit_starts_are_errors_naming_the_joint(tmp_path, capsys):
    """A start outside the limits exits 2 naming the joint and its limits: given values, a named
    state, or the zero default of a robot without SRDF (never clipped into the limits)."""
    urdf = _description(tmp_path)
    assert run(["plan", "--robot", str(urdf), "--start", "1.9,0", "--goal", "0.8,0.2"]) == 2
    assert "joint 'shoulder' = 1.9 is outside its limits [0.2, 1.5]" in capsys.readouterr().err
    assert run(["plan", "--robot", str(urdf), "--start", "wild", "--goal", "0.8,0.2"]) == 2
    err = capsys.readouterr().err
    assert "group_state 'wild'" in err and "'shoulder' = 3 is outside its limits [0.2, 1.5]" in err
    bare = _description(tmp_path / "bare", srdf=False)
    assert run(["plan", "--robot", str(bare), "--goal", "0.8,0.2"]) == 2
    err = capsys.readouterr().err
    assert "zero configuration is outside the joint 'shoulder' limits [0.2, 1.5]" in err and "--start" in err
    ok = _description(tmp_path / "ok", lower=-1.5, srdf=False)  # zero within the limits: used, and said
    assert run(["plan", "--robot", str(ok), "--goal", "0.8,0.2"]) == 0
    assert "start: the zero configuration" in capsys.readouterr().out


def test_robot_info_lists_joints_states_and_pairs(tmp_path, capsys):
    """`ahmp robot info`: joints with limits, links, named states with the default start, and
    every disabled self pair with its reason; the text says the same."""
    urdf = _description(tmp_path)
    out = tmp_path / "info.json"
    assert run(["robot", "info", str(urdf), "--json", str(out)]) == 0
    text = capsys.readouterr().out
    doc = json.loads(out.read_text())
    assert doc["planning_joints"] == ["shoulder", "elbow"] and doc["default_start"] == "ready"
    shoulder = next(j for j in doc["joints"] if j["name"] == "shoulder")
    assert shoulder["lower"] == 0.2 and shoulder["upper"] == 1.5 and shoulder["velocity"] == 1.0
    assert doc["links"] == ["base", "upper", "fore"] and set(doc["named_states"]) == {"stowed", "ready", "wild"}
    assert doc["srdf"].endswith("srdf/twolink.srdf")
    pairs = doc["collision_pairs"]
    assert pairs["link_pairs"] == 1 and pairs["checked"] == 0
    assert pairs["disabled"] == [{"link1": "fore", "link2": "upper", "reason": "adjacent"}]
    assert "shoulder" in text and "[0.2, 1.5] rad" in text and "*ready" in text and "fore - upper" in text


def test_robot_info_on_the_panda_finds_its_srdf(erd_dir, capsys):
    """The Panda of example-robot-data: SRDF from ../srdf/, its 'default' state as start, and the
    SRDF's 'Never' pairs reported as such."""
    urdf = erd_dir / "panda_description" / "urdf" / "panda.urdf"
    if not urdf.is_file():
        pytest.skip("no panda in example-robot-data")
    assert run(["robot", "info", str(urdf), "--package-dir", str(erd_dir), "--json", "-"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["srdf"].endswith("srdf/panda.srdf") and doc["default_start"] == "default"
    reasons = {d.get("srdf_reason") for d in doc["collision_pairs"]["disabled"] if d["reason"] == "srdf"}
    assert "Never" in reasons
