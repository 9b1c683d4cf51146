"""Self-collision matrix as MoveIt's Setup Assistant builds it: adjacent and always-colliding
pairs only, SRDF and user entries, the automatic matrix of a robot without an SRDF, the shipped
SRDFs, and ``ahmp robot srdf`` run as a subprocess."""

from __future__ import annotations

import logging
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ahmp_ompl.collision import CollisionChecker, CollisionOptions
from ahmp_ompl.collision.selfcollision import adjacent_link_pairs, compute_collision_matrix
from ahmp_ompl.resources import data_dir, default_robot
from ahmp_ompl.robot import RobotModel
from ahmp_ompl.space import PlanningContext
from ahmp_ompl.srdf import read_disabled_collisions, read_group_state

#: The UVMS's adjacent pairs: hull, base housing and rotating base are joined by axis_e; the
#: forearm, jaw base and fingers are one body.
UVMS_ADJACENT = {
    frozenset(p)
    for p in [
        ("jaws_base_link", "m1_link"), ("jaws_base_link", "m2_1_2_link"), ("jaws_base_link", "rs1_130_link"),
        ("jaws_base_link", "rs1_139_link"), ("m1_link", "m2_1_2_link"), ("m1_link", "rs1_130_link"),
        ("m1_link", "rs1_139_link"), ("m2_1_1_link", "m2_joint_link"), ("m2_1_1_link", "m3_inline_link"),
        ("m2_1_1_link", "vehicle_base_link"), ("m2_1_2_link", "m2_joint_link"), ("m2_1_2_link", "rs1_130_link"),
        ("m2_1_2_link", "rs1_139_link"), ("m3_inline_link", "vehicle_base_link"), ("rs1_130_link", "rs1_139_link"),
    ]
}

#: Pairs the old one-pose filter switched off (touching at the clipped zero pose) that are real.
UVMS_REAL_PAIRS = [("vehicle_base_link", "m2_joint_link"), ("vehicle_base_link", "m1_link"),
                   ("m3_inline_link", "m2_joint_link")]
KINOVA_REAL_PAIRS = [("j2s6s200_link_3", "j2s6s200_link_5"), ("j2s6s200_link_3", "j2s6s200_link_6"),
                     ("j2s6s200_link_4", "j2s6s200_link_6")]

#: A 3-link robot whose last link is a ball around the base: base and ball always overlap.
ALWAYS_URDF = """<robot name="ball_arm">
  <link name="base"><collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.1"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" velocity="1" effort="1"/></joint>
  <link name="l1"><collision><origin xyz="0.5 0 0"/><geometry><sphere radius="0.02"/></geometry></collision></link>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="ball"/><origin xyz="0 0 0.05"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" velocity="1" effort="1"/></joint>
  <link name="ball"><collision><geometry><sphere radius="0.4"/></geometry></collision></link>
  <joint name="j3" type="revolute"><parent link="ball"/><child link="tip"/><origin xyz="0 0 0.3"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" velocity="1" effort="1"/></joint>
  <link name="tip"><collision><origin xyz="0 0 0.6"/><geometry><sphere radius="0.02"/></geometry></collision></link>
</robot>
"""


def _kinova_urdf(erd_dir: Path) -> Path:
    path = erd_dir / "kinova_description" / "robots" / "kinova.urdf"
    if not path.is_file():
        pytest.skip(f"{path} is missing from example-robot-data")
    return path


def _run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "ahmp_ompl.cli", *args], capture_output=True, text=True, timeout=120, check=False
    )


def test_uvms_matrix_disables_only_adjacent_pairs(uvms_robot: RobotModel) -> None:
    """The UVMS's matrix is its 15 adjacent pairs; the arm-vs-hull pairs stay enabled."""
    m = compute_collision_matrix(uvms_robot, samples=2000, seed=0)
    assert {p.reason for p in m.disabled} == {"adjacent"}
    assert m.pairs() == UVMS_ADJACENT and (m.samples, m.seed) == (2000, 0)
    for pair in UVMS_REAL_PAIRS:
        assert frozenset(pair) not in m.pairs()


def test_kinova_matrix_keeps_the_pairs_touching_at_home(erd_dir: Path) -> None:
    """The Kinova's 20 disabled pairs are adjacent; the pairs touching at its home are enabled."""
    robot = RobotModel.from_urdf(_kinova_urdf(erd_dir))
    m = compute_collision_matrix(robot, samples=2000, seed=0)
    assert len(m.disabled) == 20 and {p.reason for p in m.disabled} == {"adjacent"}
    assert m.pairs() == {frozenset(p) for p in adjacent_link_pairs(robot)}
    checker = CollisionChecker(robot, None)
    for pair in KINOVA_REAL_PAIRS:
        assert frozenset(pair) not in m.pairs()
    assert checker.in_collision(robot.home())  # its clipped zero pose really self-collides


def test_always_colliding_pair_is_found(tmp_path: Path) -> None:
    """A pair colliding in every sample is disabled as 'always'; a pair that is not stays on."""
    urdf = tmp_path / "ball_arm.urdf"
    urdf.write_text(ALWAYS_URDF)
    robot = RobotModel.from_urdf(urdf)
    m = compute_collision_matrix(robot, samples=500, seed=3)
    assert m.by_reason("always") == (("ball", "base"),)
    assert frozenset(("base", "tip")) not in m.pairs()
    assert 'link1="ball" link2="base" reason="Always"' in m.to_srdf("ball_arm")
    every = CollisionChecker(robot, None, CollisionOptions(self_pairs="all_non_adjacent").exact())
    auto = CollisionChecker(robot, None, CollisionOptions().exact())
    q = np.zeros(robot.dof)
    assert every.in_collision(q) and not auto.in_collision(q)


def test_srdf_and_user_reasons_and_round_trip(tmp_path: Path, uvms_robot: RobotModel) -> None:
    """SRDF entries and user pairs are listed with their reason; to_srdf reads back the same pairs."""
    srdf = tmp_path / "in.srdf"
    srdf.write_text('<robot name="uvms"><disable_collisions link1="m1_link" link2="vehicle_base_link" reason="X"/>'
                    '<disable_collisions link1="m1_link" link2="jaws_base_link" reason="Adjacent"/></robot>')
    m = compute_collision_matrix(
        uvms_robot, samples=0, srdf=srdf, disabled_pairs=(("m2_joint_link", "vehicle_base_link"),)
    )
    assert m.by_reason("srdf") == (("m1_link", "vehicle_base_link"),)
    assert m.by_reason("user") == (("m2_joint_link", "vehicle_base_link"),)
    assert ("jaws_base_link", "m1_link") in m.by_reason("adjacent")
    out = tmp_path / "out.srdf"
    out.write_text(m.to_srdf("uvms"))
    assert {frozenset((a, b)) for a, b, _ in read_disabled_collisions(out)} == m.pairs()


def test_context_without_srdf_rejects_what_the_old_filter_accepted(
    uvms_robot: RobotModel, caplog: pytest.LogCaptureFixture
) -> None:
    """A context built without an SRDF (README example) accepts no configuration that collides
    with every non-adjacent pair enabled, and says once that it computed the matrix."""
    with caplog.at_level(logging.INFO, logger="ahmp_ompl.collision.selfcollision"):
        opts = CollisionOptions(matrix_samples=1234)  # a fresh cache key: the line is logged
        ctx = PlanningContext(uvms_robot, None, collision=opts)
        PlanningContext(uvms_robot, None, collision=opts)
    lines = [r.getMessage() for r in caplog.records if "ahmp robot srdf" in r.getMessage()]
    assert len(lines) == 1 and "15 pairs disabled" in lines[0]
    verifier = CollisionChecker(uvms_robot, None, opts.verifier())
    qs = np.random.default_rng(8).uniform(uvms_robot.lower, uvms_robot.upper, size=(500, uvms_robot.dof))
    colliding = [q for q in qs if verifier.in_collision(q)]
    assert len(colliding) > 50
    assert not [q for q in colliding if not ctx.checker.in_collision(q)]


@pytest.mark.parametrize("stem", ["uvms", "alpha5"])
def test_shipped_srdfs_disable_only_matrix_pairs(stem: str) -> None:
    """Every disable_collisions entry of a shipped SRDF is adjacent or always colliding, and the
    home pose is valid with the default margins."""
    robot = RobotModel.from_urdf(data_dir() / f"{stem}.urdf")
    srdf = data_dir() / f"{stem}.srdf"
    computed = compute_collision_matrix(robot, samples=2000, seed=0).pairs()
    entries = {frozenset((a, b)) for a, b, _ in read_disabled_collisions(srdf)}
    assert entries <= computed
    home = read_group_state(srdf, "home", robot)
    assert home is not None
    assert not CollisionChecker(robot, None, CollisionOptions(srdf=srdf), reference=home).in_collision(home)


def test_cli_writes_the_uvms_srdf(tmp_path: Path, uvms_robot: RobotModel) -> None:
    """`ahmp robot srdf` on the UVMS writes the computed matrix atomically and exits 0."""
    out = tmp_path / "uvms.srdf"
    res = _run_cli("robot", "srdf", str(default_robot()), "--samples", "300", "--seed", "2", "--out", str(out))
    assert res.returncode == 0, res.stderr
    entries = {frozenset((a, b)) for a, b, _ in read_disabled_collisions(out)}
    assert entries == compute_collision_matrix(uvms_robot, samples=300, seed=2).pairs()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["uvms.srdf"]  # no temporary left behind


def test_cli_writes_the_kinova_srdf(tmp_path: Path, erd_dir: Path) -> None:
    """`ahmp robot srdf` works on example-robot-data's Kinova (meshes behind package:// URIs)."""
    out = tmp_path / "kinova.srdf"
    res = _run_cli("robot", "srdf", str(_kinova_urdf(erd_dir)), "--samples", "300", "--out", str(out))
    assert res.returncode == 0, res.stderr
    assert len(read_disabled_collisions(out)) == 20 and 'reason="Adjacent"' in out.read_text()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--samples", "0", "--out", "{tmp}/a.srdf"], "--samples"),
        (["--samples", "10", "--out", "{tmp}/missing/a.srdf"], "does not exist"),
        (["--samples", "10", "--out", "{tmp}/a.txt"], ".srdf"),
    ],
)
def test_cli_bad_input_exits_2(tmp_path: Path, args: list[str], message: str) -> None:
    """Bad --samples or --out exit 2 with one line on stderr, before anything is written."""
    res = _run_cli("robot", "srdf", str(default_robot()), *[a.format(tmp=tmp_path) for a in args])
    assert res.returncode == 2 and message in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert not list(tmp_path.iterdir())
