"""Forward-kinematics and parsing checks of the project's own URDFs against hand-derived values.

Hand derivation (numbers from ../shared/reference/uvms-facts.md, section 1), Alpha 5 at q = 0,
in the arm base frame (base_link):
  axis_e  origin (0, 0, 0.014)                     -> m2_1_1_link at (0, 0, 0.014)
  axis_d  origin (-0.02, 0, 0.033)                 -> m2_joint_link at (-0.02, 0, 0.047)
  axis_c  origin (-0.04, 0, -0.1453), yaw pi       -> m2_1_2_link at (-0.06, 0, -0.0983)
  axis_b  origin (0.02, 0, 0.033) in a frame yawed by pi, so (-0.02, 0, 0.033) in base axes
                                                   -> m1_link at (-0.08, 0, -0.0653)
  jaws    +0.09975 along z (yaws keep z)           -> jaws_base_link at (-0.08, 0, 0.03445)
  tcp     +0.04 along z                            -> tcp at (-0.08, 0, 0.07445)
UVMS: the arm base sits at (0.19, 0, -0.12) in the vehicle frame with roll pi, i.e.
  p_vehicle = (0.19, 0, -0.12) + diag(1, -1, -1) p_arm, and the vehicle is at (0, 0, heave) in the root.
"""

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy

URDF_DIR = Path(__file__).resolve().parents[1] / "urdf"
ALPHA5 = URDF_DIR / "alpha5.urdf"
UVMS = URDF_DIR / "uvms.urdf"
TOL = 1e-4

ARM_LIMITS = {  # name: (lower, upper, velocity, effort)
    "axis_e": (0.0, 6.1, 0.5236, 9.0),
    "axis_d": (0.0, 3.49, 0.5236, 9.0),
    "axis_c": (0.01, 3.22, 0.5236, 9.0),
    "axis_b": (0.0, 3.22, 0.8727, 9.0),
}
HEAVE_LIMITS = (0.60, 1.90, 0.3, 100.0)


def _fk(path: Path, q: np.ndarray) -> tuple[pin.Model, pin.Data]:
    model = pin.buildModelFromUrdf(str(path))
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.asarray(q, dtype=float))
    return model, data


def _pos(model: pin.Model, data: pin.Data, frame: str) -> np.ndarray:
    return data.oMf[model.getFrameId(frame)].translation


def _arm_to_vehicle(p_arm, heave: float) -> np.ndarray:
    x, y, z = p_arm
    return np.array([0.19 + x, -y, -0.12 - z + heave])


def test_alpha5_joint_order():
    """The Alpha 5 model has the four planned joints e, d, c, b in tree order."""
    model = pin.buildModelFromUrdf(str(ALPHA5))
    assert list(model.names)[1:] == ["axis_e", "axis_d", "axis_c", "axis_b"]
    assert model.nq == 4


def test_uvms_joint_order():
    """The UVMS model's planning joints are heave, e, d, c, b in tree order."""
    model = pin.buildModelFromUrdf(str(UVMS))
    assert list(model.names)[1:] == ["heave", "axis_e", "axis_d", "axis_c", "axis_b"]
    assert model.nq == 5


@pytest.mark.parametrize(
    ("frame", "expected"),
    [
        ("m2_1_1_link", (0.0, 0.0, 0.014)),
        ("m2_joint_link", (-0.02, 0.0, 0.047)),
        ("m2_1_2_link", (-0.06, 0.0, -0.0983)),
        ("m1_link", (-0.08, 0.0, -0.0653)),
        ("jaws_base_link", (-0.08, 0.0, 0.03445)),
        ("tcp", (-0.08, 0.0, 0.07445)),
    ],
)
def test_alpha5_zero_pose(frame, expected):
    """At q = 0 each Alpha 5 joint frame is where the hand-derived chain puts it."""
    model, data = _fk(ALPHA5, np.zeros(4))
    np.testing.assert_allclose(_pos(model, data, frame), expected, atol=TOL)


def test_alpha5_e_quarter_turn():
    """e = pi/2 turns the arm about base z: an offset (x, 0, z) from axis_e becomes (0, x, z)."""
    model, data = _fk(ALPHA5, [np.pi / 2, 0.0, 0.0, 0.0])
    # Rz(pi/2) (x, y) -> (-y, x): axis_d offset (-0.02, 0) -> (0, -0.02); jaw offset (-0.08, 0) -> (0, -0.08).
    np.testing.assert_allclose(_pos(model, data, "m2_joint_link"), (0.0, -0.02, 0.047), atol=TOL)
    np.testing.assert_allclose(_pos(model, data, "jaws_base_link"), (0.0, -0.08, 0.03445), atol=TOL)


def test_alpha5_d_quarter_turn():
    """d = pi/2 swings the distal chain about y through axis_d: Ry(pi/2) maps (x, z) to (z, -x)."""
    model, data = _fk(ALPHA5, [0.0, np.pi / 2, 0.0, 0.0])
    # axis_c offset from axis_d (-0.04, -0.1453) -> (-0.1453, 0.04): (-0.02-0.1453, 0.047+0.04).
    np.testing.assert_allclose(_pos(model, data, "m2_1_2_link"), (-0.1653, 0.0, 0.087), atol=TOL)
    # jaw offset from axis_d (-0.06, -0.01255) -> (-0.01255, 0.06): (-0.03255, 0.107).
    np.testing.assert_allclose(
        _pos(model, data, "jaws_base_link"), (-0.03255, 0.0, 0.107), atol=TOL
    )


def test_alpha5_wrist_rotation_keeps_jaw_base():
    """b rotates about the forearm axis, so it moves no point on that axis (jaw base, tcp)."""
    q = np.array([1.0, 1.2, 0.9, 0.0])
    model, data = _fk(ALPHA5, q)
    ref = _pos(model, data, "tcp").copy()
    q[3] = 2.5
    pin.framesForwardKinematics(model, data, q)
    np.testing.assert_allclose(_pos(model, data, "tcp"), ref, atol=TOL)


@pytest.mark.parametrize("heave", [0.6, 1.2, 1.9])
def test_uvms_zero_arm_pose(heave):
    """With the arm at q = 0 the arm frames sit below the vehicle front, shifted by heave."""
    model, data = _fk(UVMS, [heave, 0.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(_pos(model, data, "vehicle_base_link"), (0.0, 0.0, heave), atol=TOL)
    # axis_e (0.19, 0, -0.134), axis_d (0.17, 0, -0.167) as in facts section 2.
    np.testing.assert_allclose(
        _pos(model, data, "m2_1_1_link"), (0.19, 0.0, heave - 0.134), atol=TOL
    )
    np.testing.assert_allclose(
        _pos(model, data, "m2_joint_link"), (0.17, 0.0, heave - 0.167), atol=TOL
    )
    # axis_c: arm (-0.06, 0, -0.0983) -> (0.13, 0, -0.0217); jaw base: arm z 0.03445 -> -0.15445.
    np.testing.assert_allclose(
        _pos(model, data, "m2_1_2_link"), (0.13, 0.0, heave - 0.0217), atol=TOL
    )
    np.testing.assert_allclose(
        _pos(model, data, "jaws_base_link"), (0.11, 0.0, heave - 0.15445), atol=TOL
    )
    np.testing.assert_allclose(_pos(model, data, "tcp"), (0.11, 0.0, heave - 0.19445), atol=TOL)


def test_uvms_e_half_turn():
    """e = pi flips the arm's x and y, bringing the jaw base forward to x = 0.19 + 0.08."""
    heave = 1.5
    model, data = _fk(UVMS, [heave, np.pi, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(
        _pos(model, data, "jaws_base_link"), (0.27, 0.0, heave - 0.15445), atol=TOL
    )
    np.testing.assert_allclose(
        _pos(model, data, "m2_joint_link"), _arm_to_vehicle((0.02, 0.0, 0.047), heave), atol=TOL
    )


def test_uvms_arm_matches_alpha5():
    """The UVMS arm equals alpha5.urdf composed with the mount transform at any arm pose."""
    qa = np.array([2.3, 1.1, 1.7, 0.6])
    heave = 0.9
    ma, da = _fk(ALPHA5, qa)
    mu, du = _fk(UVMS, np.r_[heave, qa])
    for frame in (
        "m2_joint_link",
        "m2_1_2_link",
        "m1_link",
        "jaws_base_link",
        "tcp",
        "rs1_130_link",
    ):
        np.testing.assert_allclose(
            _pos(mu, du, frame), _arm_to_vehicle(_pos(ma, da, frame), heave), atol=TOL
        )


@pytest.mark.parametrize("path", [ALPHA5, UVMS])
def test_urdf_parses_with_yourdfpy(path):
    """Both URDFs load with yourdfpy and reference no mesh files."""
    urdf = yourdfpy.URDF.load(str(path), build_scene_graph=False, load_meshes=False)
    for link in urdf.robot.links:
        for shape in [*link.visuals, *link.collisions]:
            assert shape.geometry.mesh is None
    assert "tcp" in urdf.link_map


@pytest.mark.parametrize("path", [ALPHA5, UVMS])
def test_arm_joint_limits(path):
    """Arm joint position, velocity and effort limits are the documented values."""
    urdf = yourdfpy.URDF.load(str(path), build_scene_graph=False, load_meshes=False)
    actuated = [j.name for j in urdf.robot.joints if j.type != "fixed"]
    expected_names = list(ARM_LIMITS) if path == ALPHA5 else ["heave", *ARM_LIMITS]
    assert actuated == expected_names
    for name, (lo, hi, vel, eff) in ARM_LIMITS.items():
        joint = urdf.joint_map[name]
        assert joint.type == "revolute"
        assert (joint.limit.lower, joint.limit.upper) == pytest.approx((lo, hi))
        assert (joint.limit.velocity, joint.limit.effort) == pytest.approx((vel, eff))


def test_heave_joint():
    """The heave joint is prismatic along root z with the documented limits."""
    urdf = yourdfpy.URDF.load(str(UVMS), build_scene_graph=False, load_meshes=False)
    heave = urdf.joint_map["heave"]
    assert heave.type == "prismatic"
    assert (heave.parent, heave.child) == ("world", "vehicle_base_link")
    np.testing.assert_allclose(heave.axis, (0.0, 0.0, 1.0))
    lo, hi, vel, eff = HEAVE_LIMITS
    assert (heave.limit.lower, heave.limit.upper) == pytest.approx((lo, hi))
    assert (heave.limit.velocity, heave.limit.effort) == pytest.approx((vel, eff))


def test_pinocchio_limits_match():
    """Pinocchio reads the same position and velocity limits from uvms.urdf."""
    model = pin.buildModelFromUrdf(str(UVMS))
    lims = [HEAVE_LIMITS, *ARM_LIMITS.values()]
    np.testing.assert_allclose(model.lowerPositionLimit, [v[0] for v in lims])
    np.testing.assert_allclose(model.upperPositionLimit, [v[1] for v in lims])
    np.testing.assert_allclose(model.velocityLimit, [v[2] for v in lims])


def test_uvms_home_is_self_collision_free():
    """The home configuration has no collision between non-adjacent links."""
    model = pin.buildModelFromUrdf(str(UVMS))
    geom = pin.buildGeomFromUrdf(model, str(UVMS), pin.GeometryType.COLLISION)
    geom.addAllCollisionPairs()
    parents = model.parents
    joint_of = [g.parentJoint for g in geom.geometryObjects]
    index_pairs = [(cp.first, cp.second) for cp in geom.collisionPairs]  # copy: pairs are proxies
    geom.removeAllCollisionPairs()
    for i, k in index_pairs:
        a, b = joint_of[i], joint_of[k]
        if not (a == b or parents[a] == b or parents[b] == a):
            geom.addCollisionPair(pin.CollisionPair(i, k))
    assert len(geom.collisionPairs) == 41
    data, gdata = model.createData(), pin.GeometryData(geom)
    home = np.array([1.2, 3.1, 0.7, 0.4, 2.1])
    assert not pin.computeCollisions(model, data, geom, gdata, home, False)


def _yourdfpy_table(path: Path) -> list[tuple[object, ...]]:
    urdf = yourdfpy.URDF.load(str(path), build_scene_graph=False, load_meshes=False)
    out = []
    for j in urdf.robot.joints:
        lim = j.limit
        mim = j.mimic
        out.append((j.name, j.type, j.parent, j.child,
                    None if lim is None else (lim.lower, lim.upper, lim.velocity),
                    None if mim is None else (mim.joint, mim.multiplier, mim.offset)))
    return out


#: A small URDF with a continuous joint, a mimic joint and a prismatic joint without limits.
MIMIC_URDF = """<?xml version="1.0"?>
<robot name="m">
  <link name="base"/><link name="a"/><link name="b"/><link name="c"/>
  <joint name="spin" type="continuous"><parent link="base"/><child link="a"/><limit effort="1" velocity="2"/></joint>
  <joint name="follow" type="revolute"><parent link="a"/><child link="b"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/><mimic joint="spin" multiplier="-2" offset="0.5"/></joint>
  <joint name="slide" type="prismatic"><parent link="b"/><child link="c"/></joint>
</robot>
"""


@pytest.mark.parametrize("which", ["alpha5", "uvms", "mimic"])
def test_stdlib_reader_agrees_with_yourdfpy(which, tmp_path):
    """The standard-library URDF reader gives the joints yourdfpy gives (names, types, links,
    limits, mimic relations), on the shipped URDFs and on one with continuous, mimic and
    unlimited prismatic joints."""
    from ahmp_ompl.robot import _parse_urdf_xml

    path = {"alpha5": ALPHA5, "uvms": UVMS}.get(which)
    if path is None:
        path = tmp_path / "mimic.urdf"
        path.write_text(MIMIC_URDF)
    _, _, joints = _parse_urdf_xml(path)
    ours = [(j.name, j.type, j.parent, j.child,
             None if j.limit is None else (j.limit.lower, j.limit.upper, j.limit.velocity),
             None if j.mimic is None else (j.mimic.joint, j.mimic.multiplier, j.mimic.offset)) for j in joints]
    assert ours == _yourdfpy_table(path)
