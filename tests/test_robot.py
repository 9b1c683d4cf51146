"""RobotModel from any URDF: joint tables, subsets, held joints, mimic and continuous joints,
Jacobians against finite differences, and the errors a user sees for bad files and values."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from ahmp_ompl.errors import ConfigurationError, RobotModelError, UnknownNameError
from ahmp_ompl.resources import default_robot
from ahmp_ompl.robot import RobotModel
from robot_names import UR5_JOINTS, UVMS_JOINTS

#: Central-difference step (rad or m) and the agreement demanded of an analytic Jacobian.
FD_STEP = 1e-6
FD_TOL = 1e-6


#: A two-link arm: a continuous base joint and a revolute elbow, primitive shapes only.
CONTINUOUS_URDF = """<?xml version="1.0"?>
<robot name="spinner">
  <link name="base"><collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision></link>
  <link name="arm"><collision><origin xyz="0.25 0 0"/><geometry><box size="0.5 0.05 0.05"/></geometry></collision></link>
  <link name="forearm"/>
  <link name="tip"/>
  <joint name="spin" type="continuous">
    <parent link="base"/><child link="arm"/><origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>
    <limit effort="1" velocity="2.0"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="arm"/><child link="forearm"/><origin xyz="0.5 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="1" velocity="1.0"/>
  </joint>
  <joint name="tip_fixed" type="fixed">
    <parent link="forearm"/><child link="tip"/><origin xyz="0.3 0 0"/>
  </joint>
</robot>
"""


def _xml_joint_limits(urdf: Path) -> dict[str, tuple[str, float, float, float]]:
    """Independent reading of the URDF's top-level joints: name -> (type, lower, upper, velocity)."""
    out = {}
    for el in ET.parse(urdf).getroot().findall("joint"):
        lim = el.find("limit")
        if lim is None:
            continue
        out[el.get("name")] = (
            el.get("type"),
            float(lim.get("lower", "nan")),
            float(lim.get("upper", "nan")),
            float(lim.get("velocity", "nan")),
        )
    return out


def _fd_jacobian(robot: RobotModel, q: np.ndarray, link: str) -> np.ndarray:
    jac = np.zeros((3, robot.dof))
    for k in range(robot.dof):
        dq = np.zeros(robot.dof)
        dq[k] = FD_STEP
        jac[:, k] = (robot.link_position(q + dq, link) - robot.link_position(q - dq, link)) / (
            2 * FD_STEP
        )
    return jac


def _interior_samples(robot: RobotModel, n: int, seed: int) -> np.ndarray:
    """Random configurations kept FD_STEP-safe inside the limits."""
    rng = np.random.default_rng(seed)
    margin = 10 * FD_STEP
    return rng.uniform(robot.lower + margin, robot.upper - margin, size=(n, robot.dof))


# ---------------------------------------------------------------------------- any URDF
def test_ur5_joint_table_matches_the_urdf(ur5_robot: RobotModel, ur5_urdf: Path) -> None:
    """The UR5's planning joints, limits and velocity limits are those written in its URDF."""
    assert ur5_robot.joint_names == UR5_JOINTS
    xml = _xml_joint_limits(ur5_urdf)
    for k, name in enumerate(ur5_robot.joint_names):
        _typ, lo, hi, vel = xml[name]
        assert ur5_robot.lower[k] == pytest.approx(lo)
        assert ur5_robot.upper[k] == pytest.approx(hi)
        assert ur5_robot.velocity_limits[k] == pytest.approx(vel)
    assert ur5_robot.upper[2] == pytest.approx(math.pi)  # the elbow is the one +-pi joint
    assert "tool0" in ur5_robot.link_names
    assert ur5_robot.default_ee_link() == "tool0"
    assert len(ur5_robot.collision_model.geometryObjects) >= 7  # one STL per link, resolved


def test_panda_mimic_finger_follows_its_master(erd_dir: Path) -> None:
    """Panda's finger_joint2 mimics finger_joint1: not planned, and set from it in full_configuration."""
    urdf = erd_dir / "panda_description" / "urdf" / "panda.urdf"
    robot = RobotModel.from_urdf(urdf)
    assert robot.joint_names == tuple(f"panda_joint{i}" for i in range(1, 8)) + (
        "panda_finger_joint1",
    )
    assert "panda_finger_joint2" not in robot.joint_names
    assert robot.joints["panda_finger_joint2"].mimic == ("panda_finger_joint1", 1.0, 0.0)
    xml = _xml_joint_limits(urdf)
    for k, name in enumerate(robot.joint_names):
        assert (robot.lower[k], robot.upper[k], robot.velocity_limits[k]) == pytest.approx(
            xml[name][1:]
        )
    model = robot.model
    idx2 = model.idx_qs[model.getJointId("panda_finger_joint2")]
    idx1 = model.idx_qs[model.getJointId("panda_finger_joint1")]
    for opening in (0.0, 0.013, 0.04):
        q = np.clip(np.zeros(robot.dof), robot.lower, robot.upper)
        q[-1] = opening
        full = robot.full_configuration(q)
        assert full[idx1] == pytest.approx(opening)
        assert full[idx2] == pytest.approx(opening)
        # the fingers open symmetrically: their separation grows by twice the opening
        left = robot.link_position(q, "panda_leftfinger")
        right = robot.link_position(q, "panda_rightfinger")
        closed = robot.link_position(
            np.where(np.arange(robot.dof) == robot.dof - 1, 0.0, q), "panda_leftfinger"
        )
        assert np.linalg.norm(left - right) == pytest.approx(2 * opening, abs=1e-9)
        assert np.linalg.norm(left - closed) == pytest.approx(opening, abs=1e-9)


def test_panda_jacobian_folds_the_mimic_column(erd_dir: Path) -> None:
    """The right finger (moved only by the mimic joint) gets a Jacobian column on finger_joint1."""
    robot = RobotModel.from_urdf(erd_dir / "panda_description" / "urdf" / "panda.urdf")
    for q in _interior_samples(robot, 3, seed=4):
        jac = robot.position_jacobian(q, "panda_rightfinger")
        assert np.linalg.norm(jac[:, -1]) == pytest.approx(1.0, abs=1e-6)  # prismatic: unit speed
        np.testing.assert_allclose(jac, _fd_jacobian(robot, q, "panda_rightfinger"), atol=FD_TOL)


# ---------------------------------------------------------------------------- subsets
def test_uvms_default_joints_and_limits(uvms_robot: RobotModel) -> None:
    """The shipped UVMS plans heave and the four arm axes, with positive velocity limits."""
    assert uvms_robot.joint_names == UVMS_JOINTS
    assert uvms_robot.dof == 5
    assert np.all(uvms_robot.lower < uvms_robot.upper)
    assert np.all(uvms_robot.velocity_limits > 0)
    assert not uvms_robot.continuous.any()


def test_joint_subset_in_the_given_order_and_held_values() -> None:
    """A named subset is planned in the order given; the others are held at fixed_values or at 0
    clipped into their limits."""
    robot = RobotModel.from_urdf(
        default_robot(), joints=["axis_b", "axis_e"], fixed_values={"heave": 1.5}
    )
    assert robot.joint_names == ("axis_b", "axis_e")
    assert robot.dof == 2
    assert robot.fixed_values == {"heave": 1.5, "axis_d": 0.0, "axis_c": 0.01}
    full_model = RobotModel.from_urdf(default_robot())
    q_sub = np.array([1.1, 2.2])
    q_full = np.array([1.5, 2.2, 0.0, 0.01, 1.1])  # heave, e, d, c (held at its lower limit), b
    np.testing.assert_allclose(
        robot.full_configuration(q_sub), full_model.full_configuration(q_full)
    )
    np.testing.assert_allclose(
        robot.link_position(q_sub, "tcp"), full_model.link_position(q_full, "tcp")
    )
    assert robot.link_position(q_sub, "vehicle_base_link")[2] == pytest.approx(1.5)
    np.testing.assert_allclose(robot.lower, [full_model.lower[4], full_model.lower[1]])


def test_joint_subset_misuse_is_an_error() -> None:
    """A joint listed twice, or both planned and held, is a RobotModelError."""
    with pytest.raises(RobotModelError, match="listed twice"):
        RobotModel.from_urdf(default_robot(), joints=["axis_e", "axis_e"])
    with pytest.raises(RobotModelError, match="both planned and held"):
        RobotModel.from_urdf(default_robot(), joints=["axis_e"], fixed_values={"axis_e": 1.0})


def test_unknown_joint_lists_the_available_ones() -> None:
    """An unknown planning joint raises UnknownNameError naming it and every movable joint."""
    with pytest.raises(UnknownNameError) as info:
        RobotModel.from_urdf(default_robot(), joints=["heave", "axis_z"])
    err = info.value
    assert err.name == "axis_z"
    assert tuple(err.available) == UVMS_JOINTS
    for name in ("axis_z", *UVMS_JOINTS):
        assert name in str(err)
    with pytest.raises(UnknownNameError, match="axis_z"):
        RobotModel.from_urdf(default_robot(), fixed_values={"axis_z": 0.0})


def test_unknown_link_lists_the_links(uvms_robot: RobotModel) -> None:
    """Asking for a link that does not exist names the links that do."""
    with pytest.raises(UnknownNameError) as info:
        uvms_robot.link_position(np.zeros(5), "gripper")
    assert "tcp" in str(info.value) and "gripper" in str(info.value)


# ---------------------------------------------------------------------------- bad files
def test_missing_urdf_file(tmp_path: Path) -> None:
    """A URDF path that does not exist is a RobotModelError naming it."""
    with pytest.raises(RobotModelError, match="not found"):
        RobotModel.from_urdf(tmp_path / "nope.urdf")


@pytest.mark.parametrize(
    "text",
    [
        "<robot name='x'><link name='a'>",  # truncated XML
        "this is not xml at all",
        "<robot name='x'></robot>",  # no links
    ],
)
def test_malformed_urdf(tmp_path: Path, text: str) -> None:
    """Malformed or empty URDF text is a RobotModelError, not a parser exception."""
    path = tmp_path / "bad.urdf"
    path.write_text(text)
    with pytest.raises(RobotModelError):
        RobotModel.from_urdf(path)


def test_missing_mesh_is_named(tmp_path: Path) -> None:
    """A collision mesh that cannot be found is a RobotModelError naming the file."""
    path = tmp_path / "meshy.urdf"
    path.write_text(
        """<robot name="meshy">
  <link name="a"><collision><geometry><mesh filename="meshes/ghost.stl"/></geometry></collision></link>
  <link name="b"/>
  <joint name="j" type="revolute"><parent link="a"/><child link="b"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
</robot>"""
    )
    with pytest.raises(RobotModelError, match="ghost.stl"):
        RobotModel.from_urdf(path)


def test_revolute_without_limits_is_rejected(tmp_path: Path) -> None:
    """A revolute joint with no position limits is a RobotModelError naming the joint."""
    path = tmp_path / "nolimit.urdf"
    path.write_text(
        """<robot name="x"><link name="a"/><link name="b"/>
  <joint name="free_spin" type="revolute"><parent link="a"/><child link="b"/></joint></robot>"""
    )
    with pytest.raises(RobotModelError, match="free_spin"):
        RobotModel.from_urdf(path)


# ---------------------------------------------------------------------------- continuous joints
@pytest.fixture
def spinner(tmp_path: Path) -> RobotModel:
    """The two-link arm with a continuous base joint."""
    path = tmp_path / "spinner.urdf"
    path.write_text(CONTINUOUS_URDF)
    return RobotModel.from_urdf(path)


def test_continuous_joint_wraps(spinner: RobotModel) -> None:
    """A continuous joint has [-pi, pi] bounds, wraps into [-pi, pi) and its FK is 2pi-periodic."""
    assert spinner.joint_names == ("spin", "elbow")
    assert spinner.continuous.tolist() == [True, False]
    assert (spinner.lower[0], spinner.upper[0]) == (-math.pi, math.pi)
    assert spinner.velocity_limits[0] == pytest.approx(2.0)
    wrapped = spinner.wrap(np.array([1.5 * math.pi, 0.7]))
    np.testing.assert_allclose(wrapped, [-0.5 * math.pi, 0.7])
    assert spinner.wrap(np.array([math.pi, 0.0]))[0] == pytest.approx(-math.pi)
    out = spinner.validate_configuration([7.0, 0.2])  # 7 rad is legal for a continuous joint
    assert out[0] == pytest.approx(7.0 - 2 * math.pi)
    for angle in (0.3, 2.9, -2.0):
        a = spinner.link_position(np.array([angle, 0.4]), "tip")
        b = spinner.link_position(np.array([angle + 2 * math.pi, 0.4]), "tip")
        np.testing.assert_allclose(a, b, atol=1e-12)
        # the tip turns about z at the 0.1 m high shoulder: its azimuth is the joint angle
        assert math.atan2(a[1], a[0]) == pytest.approx(angle)
    with pytest.raises(ConfigurationError, match="elbow"):
        spinner.validate_configuration([0.0, 2.0])  # the revolute joint still has limits


def test_continuous_joint_jacobian(spinner: RobotModel) -> None:
    """The Jacobian through a continuous joint's (cos, sin) coordinates matches finite differences."""
    for q in ([0.3, 0.4], [3.0, -1.2], [-2.5, 1.0]):
        q = np.asarray(q)
        np.testing.assert_allclose(
            spinner.position_jacobian(q, "tip"), _fd_jacobian(spinner, q, "tip"), atol=FD_TOL
        )


# ---------------------------------------------------------------------------- kinematics
def test_uvms_jacobian_matches_finite_differences(uvms_robot: RobotModel) -> None:
    """The UVMS tcp position Jacobian equals central differences of link_position."""
    for q in _interior_samples(uvms_robot, 8, seed=1):
        np.testing.assert_allclose(
            uvms_robot.position_jacobian(q, "tcp"), _fd_jacobian(uvms_robot, q, "tcp"), atol=FD_TOL
        )
    # heave moves every link straight up at unit speed
    jac = uvms_robot.position_jacobian(uvms_robot.home(), "tcp")
    np.testing.assert_allclose(jac[:, 0], [0.0, 0.0, 1.0], atol=1e-12)


def test_ur5_jacobian_matches_finite_differences(ur5_robot: RobotModel) -> None:
    """The UR5 tool0 position Jacobian equals central differences of link_position."""
    for q in _interior_samples(ur5_robot, 8, seed=2):
        np.testing.assert_allclose(
            ur5_robot.position_jacobian(q, "tool0"),
            _fd_jacobian(ur5_robot, q, "tool0"),
            atol=FD_TOL,
        )


# ---------------------------------------------------------------------------- validation
def test_validate_configuration_accepts_and_converts(
    uvms_robot: RobotModel, uvms_home: np.ndarray
) -> None:
    """A valid configuration (list or array) comes back as a float array equal to the input."""
    out = uvms_robot.validate_configuration(list(uvms_home))
    assert out.dtype == float and out.shape == (5,)
    np.testing.assert_array_equal(out, uvms_home)


def test_validate_configuration_wrong_size(uvms_robot: RobotModel) -> None:
    """A configuration of the wrong length names the count and the planning joints."""
    with pytest.raises(ConfigurationError) as info:
        uvms_robot.validate_configuration([1.0, 2.0, 3.0], "goal")
    msg = str(info.value)
    assert "goal" in msg and "3 values" in msg and "5 joints" in msg
    assert all(n in msg for n in UVMS_JOINTS)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_validate_configuration_non_finite(
    uvms_robot: RobotModel, uvms_home: np.ndarray, bad: float
) -> None:
    """NaN or infinite values are rejected naming the joint."""
    q = uvms_home.copy()
    q[3] = bad
    with pytest.raises(ConfigurationError, match="axis_c.*not finite"):
        uvms_robot.validate_configuration(q)


@pytest.mark.parametrize("k", range(5))
def test_validate_configuration_outside_limits(
    uvms_robot: RobotModel, uvms_home: np.ndarray, k: int
) -> None:
    """A value just outside a joint's limits is rejected naming that joint and its limits."""
    for value in (uvms_robot.lower[k] - 1e-3, uvms_robot.upper[k] + 1e-3):
        q = uvms_home.copy()
        q[k] = value
        with pytest.raises(ConfigurationError) as info:
            uvms_robot.validate_configuration(q, "start")
        msg = str(info.value)
        assert (
            f"'{UVMS_JOINTS[k]}'" in msg and "outside its limits" in msg and msg.startswith("start")
        )
        assert f"{uvms_robot.lower[k]:g}" in msg and f"{uvms_robot.upper[k]:g}" in msg
