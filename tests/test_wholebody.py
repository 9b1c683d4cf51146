"""The whole-body UVMS (vehicle x, y, heave, yaw + the Alpha 5): its model and SRDF groups,
planning joint subsets, per-DOF costs, whole-body IK (also on example-robot-data's UR5), vehicle
trajectory limits, and AHMP in 8-D with its paths re-checked by the other backend."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from ahmp_ompl.ahmp.result import QueryResult
from ahmp_ompl.cli.main import run
from ahmp_ompl.collision import CollisionChecker, CollisionOptions
from ahmp_ompl.dofcost import dof_costs
from ahmp_ompl.errors import InputError, UnknownNameError, UnreachableGoalError
from ahmp_ompl.joint_limits import robot_limits
from ahmp_ompl.planner import AHMP, AHMPOptions
from ahmp_ompl.resources import data_dir, wholebody_robot
from ahmp_ompl.robot import RobotModel
from ahmp_ompl.space import Problem, load_problem
from ahmp_ompl.wholebody_ik import WholeBodyIKOptions, pose_from_xyz_quat, solve_wholebody_ik

VEHICLE = ("vehicle_x", "vehicle_y", "heave", "yaw")
ARM = ("axis_e", "axis_d", "axis_c", "axis_b")
#: A tool target 1.1 m from home's tool position: out of the arm's ~0.4 m reach.
FAR = np.array([-0.8, 0.7, 0.6])


@pytest.fixture(scope="module")
def wb() -> Problem:
    """The whole-body UVMS in the tank (the default scene of the shipped whole-body URDF)."""
    return load_problem(wholebody_robot())


def _rotation_angle(a: np.ndarray, b: np.ndarray) -> float:
    c = (np.trace(a[:3, :3].T @ b[:3, :3]) - 1.0) / 2.0
    return float(math.acos(max(-1.0, min(1.0, c))))


# ---------------------------------------------------------------------------- model
def test_model_joints_groups_and_home(wb: Problem) -> None:
    """8 planning joints in tree order, the SRDF's groups and vehicle joints, a collision-free home
    hovering at the tank centre, and the tank as the default scene."""
    ctx = wb.context
    assert ctx.robot.joint_names == VEHICLE + ARM
    assert ctx.vehicle_joints == VEHICLE
    assert wb.home.tolist() == [0.0, 0.0, 1.2, 0.0, 3.1, 0.7, 0.4, 2.1]
    assert ctx.scene.name == "tank" and not ctx.checker.in_collision(wb.home)
    # the yaw joint is a bounded range (the space does not wrap), documented in the URDF
    assert not ctx.robot.continuous.any()
    assert ctx.robot.lower[3] == pytest.approx(-math.pi) and ctx.robot.upper[3] == pytest.approx(math.pi)


def test_vehicle_joints_move_the_whole_robot(wb: Problem) -> None:
    """x, y, heave translate the tool by their own amount; yaw turns it about the vehicle's z axis;
    the arm matches the 5-D UVMS at the same heave."""
    robot = wb.context.robot
    q = wb.home.copy()
    p0 = robot.link_position(q, "tcp")
    for i, axis in ((0, 0), (1, 1), (2, 2)):
        dq = q.copy()
        dq[i] += 0.1
        assert robot.link_position(dq, "tcp") - p0 == pytest.approx(0.1 * np.eye(3)[axis], abs=1e-9)
    turned = q.copy()
    turned[3] = math.pi / 2
    p = robot.link_position(turned, "tcp")
    assert p[:2] == pytest.approx([-p0[1], p0[0]], abs=1e-9) and p[2] == pytest.approx(p0[2])
    uvms = RobotModel.from_urdf(data_dir() / "uvms.urdf")
    assert uvms.link_position(q[2:3].tolist() + q[4:].tolist(), "tcp") == pytest.approx(p0, abs=1e-12)


def test_vehicle_limits_are_plausible_and_documented(wb: Problem) -> None:
    """Vehicle speeds 0.3-0.5 m/s (rad/s for yaw), accelerations from the joint limits file well
    under the thrust-limited ~4 m/s^2; the arm keeps the defaults."""
    robot = wb.context.robot
    assert robot.velocity_limits[:4].tolist() == [0.5, 0.5, 0.3, 0.5]
    limits = robot_limits(robot, 1.0, 5.0)
    assert limits is not None
    acc, jerk = limits
    assert acc == (0.3, 0.3, 0.3, 0.5, 1.0, 1.0, 1.0, 1.0) and jerk[:4] == (1.0, 1.0, 1.0, 2.0)
    assert robot_limits(RobotModel.from_urdf(data_dir() / "uvms.urdf"), 1.0, 5.0) is None


# ---------------------------------------------------------------------------- joint subsets
@pytest.mark.parametrize(("group", "joints"), [("arm", ARM), ("vehicle", VEHICLE), ("uvms", VEHICLE + ARM)])
def test_group_plans_its_joints_and_holds_the_rest_at_home(group: str, joints: tuple[str, ...]) -> None:
    """--group reads the SRDF group (subgroups expanded); the other joints are held at home."""
    p = load_problem(wholebody_robot(), group=group)
    robot = p.context.robot
    assert robot.joint_names == joints
    held = {n: v for n, v in zip(VEHICLE + ARM, [0, 0, 1.2, 0, 3.1, 0.7, 0.4, 2.1], strict=True) if n not in joints}
    assert robot.fixed_values == pytest.approx(held)
    assert p.context.vehicle_joints == tuple(j for j in VEHICLE if j in joints)
    assert not p.context.checker.in_collision(p.home)


def test_group_errors() -> None:
    with pytest.raises(UnknownNameError, match="available: vehicle, arm, uvms"):
        load_problem(wholebody_robot(), group="legs")
    with pytest.raises(InputError, match="not both"):
        load_problem(wholebody_robot(), group="arm", joints=["axis_e"])
    held = load_problem(wholebody_robot(), group="arm", hold={"heave": 1.5}).context.robot.fixed_values
    assert held["heave"] == 1.5 and held["vehicle_x"] == 0.0


# ---------------------------------------------------------------------------- costs
def test_vehicle_motion_costs_more_than_arm_motion(wb: Problem) -> None:
    """Per unit travel, a vehicle DOF takes longer (1/v) and costs tens of times the energy of an
    arm joint; without vehicle joints the weights follow the velocity limits only."""
    costs = dof_costs(wb.context.robot, VEHICLE)
    e, t = costs.energy_weights(), costs.time
    assert e[:4].min() > 30 * e[4:].max()
    assert t[:4].min() > t[4:].max()
    plain = dof_costs(wb.context.robot).energy_weights()
    assert plain == pytest.approx(costs.time / costs.time.min())


# ---------------------------------------------------------------------------- whole-body IK
def test_ik_moves_only_the_arm_where_it_reaches(wb: Problem) -> None:
    """A target within the arm's reach: the vehicle stays exactly at its hover point."""
    ctx = wb.context
    target = ctx.robot.link_position(wb.home, "tcp") + np.array([0.05, 0.05, 0.0])
    q = solve_wholebody_ik(ctx.checker, "tcp", target, reference=wb.home, vehicle_joints=VEHICLE)[0]
    assert q[:4] == pytest.approx(wb.home[:4], abs=1e-9)
    assert np.linalg.norm(ctx.robot.link_position(q, "tcp") - target) < 1e-3
    assert not ctx.checker.in_collision(q)


def test_ik_moves_the_vehicle_for_a_far_target(wb: Problem) -> None:
    """A target 1.1 m away: the vehicle moves in x and y, the tool reaches it, collision-free."""
    ctx = wb.context
    q = solve_wholebody_ik(ctx.checker, "tcp", FAR, reference=wb.home, vehicle_joints=VEHICLE)[0]
    assert math.hypot(q[0], q[1]) > 0.5
    assert np.linalg.norm(ctx.robot.link_position(q, "tcp") - FAR) < 1e-3
    assert ctx.robot.within_limits(q) and not ctx.checker.in_collision(q)


def test_ik_pose_goal_on_the_uvms(wb: Problem) -> None:
    """A pose (position + orientation) reached within the tolerances."""
    ctx = wb.context
    reach = np.array([0.567, -0.700, 1.261, -0.119, 3.913, 1.190, 2.758, 2.100])  # a tank goal
    assert not ctx.checker.in_collision(reach)
    target = ctx.robot.link_pose(reach, "tcp")
    q = solve_wholebody_ik(ctx.checker, "tcp", target, reference=wb.home, vehicle_joints=VEHICLE,
                           options=WholeBodyIKOptions(max_solutions=1))[0]
    got = ctx.robot.link_pose(q, "tcp")
    assert np.linalg.norm(got[:3, 3] - target[:3, 3]) < 1e-3
    assert _rotation_angle(got, target) < 1e-2


def test_ik_pose_goal_on_the_ur5(ur5_robot: RobotModel) -> None:
    """Whole-body IK is generic: a UR5 pose (from FK of a configuration) is reached."""
    checker = CollisionChecker(ur5_robot, None, CollisionOptions())
    q_goal = np.array([0.4, -1.2, 1.3, -0.6, 1.1, 0.3])
    assert not checker.in_collision(q_goal)
    target = ur5_robot.link_pose(q_goal, "tool0")
    q = solve_wholebody_ik(checker, "tool0", target, reference=np.zeros(6) + [0, -1.5, 1.5, 0, 0, 0])[0]
    got = ur5_robot.link_pose(q, "tool0")
    assert np.linalg.norm(got[:3, 3] - target[:3, 3]) < 1e-3 and _rotation_angle(got, target) < 1e-2


def test_ik_unreachable_and_bad_pose(wb: Problem) -> None:
    ctx = wb.context
    with pytest.raises(UnreachableGoalError, match="unreachable"):
        solve_wholebody_ik(ctx.checker, "tcp", np.array([0.0, 0.0, 3.5]), reference=wb.home,
                           vehicle_joints=VEHICLE)
    with pytest.raises(InputError, match="quaternion"):
        pose_from_xyz_quat([0, 0, 0, 0, 0, 0, 0])
    with pytest.raises(InputError, match="has norm 2, not 1"):  # refused, never silently rescaled
        pose_from_xyz_quat([1, 2, 3, 0, 0, 0, 2])
    assert pose_from_xyz_quat([1, 2, 3, 0, 0, 0, 1.005])[:3, :3] == pytest.approx(np.eye(3))


# ---------------------------------------------------------------------------- AHMP in 8-D
#: Roadmap size of the 8-D tests (grown once per module, ~20 s under load).
SAMPLES_8D = 400


@pytest.fixture(scope="module")
def wb_fast() -> Problem:
    """The whole-body UVMS with 2 cm obstacle padding: a 4x coarser certified step, so the test
    roadmap grows 4x faster (paths are still re-checked on the exact geometry)."""
    return load_problem(wholebody_robot(), padding=0.02)


@pytest.fixture(scope="module")
def wb_goals() -> dict[str, list[np.ndarray]]:
    doc = yaml.safe_load((data_dir() / "scenes" / "tank_wholebody_goals.yaml").read_text())
    return {"goals": [np.asarray(g, dtype=float) for g in doc["goals"]],
            "pairs": [(np.asarray(a, dtype=float), np.asarray(b, dtype=float)) for a, b in doc["pairs"]]}


@pytest.fixture(scope="module")
def wb_store(wb_fast: Problem, wb_goals: dict[str, list[np.ndarray]], tmp_path_factory: pytest.TempPathFactory,
             ) -> tuple[Path, list[QueryResult]]:
    """An experience store of the 8-D UVMS: its roadmap grown and a first pass home -> 3 goals
    (out of the arm's reach) by search, cached."""
    store = tmp_path_factory.mktemp("wb") / "wholebody.sqlite"
    ctx = wb_fast.context
    planner = AHMP(ctx.si, AHMPOptions(max_samples=SAMPLES_8D, seed=0, store=store), context=ctx)
    first = planner.plan_sequence(wb_fast.home, wb_goals["goals"][1:4], time_limit=60.0)
    planner.close()
    return store, first


@pytest.mark.slow
def test_ahmp_store_and_hms_in_8d_rechecked_by_fcl(
    wb_fast: Problem, wb_goals: dict[str, list[np.ndarray]], wb_store: tuple[Path, list[QueryResult]]
) -> None:
    """AHMP, its store and HMS work unchanged in 8-D: the first pass is solved by search and moves
    the vehicle; a new planner on the reopened store answers the same sequence from memory; every
    path is re-checked densely on the exact geometry by python-fcl."""
    store, first = wb_store
    ctx = wb_fast.context
    planner = AHMP(ctx.si, AHMPOptions(max_samples=SAMPLES_8D, seed=0, store=store), context=ctx)
    second = planner.plan_sequence(wb_fast.home, wb_goals["goals"][1:4], time_limit=60.0)
    planner.close()
    fcl = load_problem(wholebody_robot(), backend="fcl").context
    for leg in (*first, *second):
        assert leg.solved and leg.path is not None
        assert fcl.path_is_valid(leg.path)
    assert all(np.abs(np.diff(leg.path[:, :2], axis=0)).sum() > 0.2 for leg in first if leg.path is not None)
    assert [str(leg.source) for leg in second] == ["reuse"] * 3
    assert [leg.path.tolist() for leg in second if leg.path is not None] == [
        leg.path.tolist() for leg in first if leg.path is not None]


@pytest.mark.slow
def test_composite_cost_prefers_arm_motion(
    wb_fast: Problem, wb_goals: dict[str, list[np.ndarray]], wb_store: tuple[Path, list[QueryResult]]
) -> None:
    """The composite cost (distance + energy + time, default per-DOF weights from the vehicle
    group) charges a vehicle DOF tens of times an arm joint, and between the tank goals its roadmap
    paths move the vehicle less and spend less energy than the shortest paths do (measured at
    this seed: -10 % vehicle travel, -12 % energy over 40 legs), at a lower composite cost."""
    ctx = wb_fast.context
    roadmap = AHMP(ctx.si, AHMPOptions(max_samples=SAMPLES_8D, seed=0, store=wb_store[0]), context=ctx)
    rm = roadmap.ensure_roadmap()
    roadmap.close()
    base = {"max_samples": SAMPLES_8D, "seed": 0, "roadmap": rm, "use_hms": False, "cache_paths": False,
            "shorten": False}  # the searches' roadmap paths, as A* found them
    shortest = AHMP(ctx.si, AHMPOptions(**base, w_energy=0.0), context=ctx)
    composite = AHMP(ctx.si, AHMPOptions(**base, w_energy=1.0, w_time=1.0), context=ctx)
    w = composite._cost_weights(ctx)
    assert w.energy[:4].min() > 30 * w.energy[4:].max()  # vehicle DOFs vs arm joints

    def cost(path: np.ndarray) -> float:
        d = np.abs(np.diff(path, axis=0))
        return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum() + (d @ w.energy).sum()
                     + (d / w.velocity).max(axis=1).sum())

    travel = {"shortest": 0.0, "composite": 0.0}
    energy = {"shortest": 0.0, "composite": 0.0}
    costs = {"shortest": 0.0, "composite": 0.0}
    goals = wb_goals["goals"]
    pairs = [*wb_goals["pairs"], *((goals[i], goals[j]) for i in range(1, 10) for j in range(i + 1, 10))]
    for s, g in pairs:
        if ctx.checker.in_collision(s) or ctx.checker.in_collision(g):
            continue  # within the 2 cm padding of this fast set-up
        for name, planner in (("shortest", shortest), ("composite", composite)):
            leg = planner.plan_sequence(s, [g], time_limit=30.0)[0]
            assert leg.solved and leg.path is not None
            d = np.abs(np.diff(leg.path, axis=0))
            travel[name] += float(d[:, :4].sum())
            energy[name] += float((d @ w.energy).sum())
            costs[name] += cost(leg.path)
    assert travel["composite"] < 0.95 * travel["shortest"]
    assert energy["composite"] < 0.95 * energy["shortest"]
    assert costs["composite"] < costs["shortest"]


# ---------------------------------------------------------------------------- the command
def test_plan_goal_xyz_moves_the_vehicle(tmp_path: Path) -> None:
    """`ahmp plan --robot urdf/uvms_wholebody.urdf --goal-xyz` out of the arm's reach: solved, the
    path moves x and y, and the trajectory verifies with the vehicle's limits."""
    out = tmp_path / "plan.json"
    code = run(["plan", "--robot", str(wholebody_robot()), f"--goal-xyz={FAR[0]},{FAR[1]},{FAR[2]}",
                "--verify", "--json", str(out)])
    assert code == 0
    doc = json.loads(out.read_text())
    path = np.asarray(doc["path"])
    assert np.ptp(path[:, 0]) > 0.3 and np.ptp(path[:, 1]) > 0.3
    assert doc["trajectory"]["verified"] and doc["trajectory"]["max_acceleration"][:4] == [0.3, 0.3, 0.3, 0.5]


def test_plan_goal_pose_on_the_ur5(ur5_urdf: Path, ur5_robot: RobotModel, tmp_path: Path) -> None:
    """--goal-pose on a robot from example-robot-data."""
    target = ur5_robot.link_pose(np.array([0.4, -1.2, 1.3, -0.6, 1.1, 0.3]), "tool0")
    quat = __import__("pinocchio").Quaternion(target[:3, :3]).coeffs()  # x, y, z, w
    pose = ",".join(f"{v:.9f}" for v in [*target[:3, 3], *quat])
    out = tmp_path / "ur5.json"
    assert run(["plan", "--robot", str(ur5_urdf), "--goal-pose", pose, "--json", str(out)]) == 0
    q = np.asarray(json.loads(out.read_text())["goal"])
    got = ur5_robot.link_pose(q, "tool0")
    assert np.linalg.norm(got[:3, 3] - target[:3, 3]) < 1e-3 and _rotation_angle(got, target) < 1e-2


def test_plan_group_arm_and_bad_goal_combination(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "arm.json"
    assert run(["plan", "--robot", str(wholebody_robot()), "--group", "arm", "--goal", "2.5,1.0,1.0,2.0",
                "--json", str(out)]) == 0
    assert json.loads(out.read_text())["joint_names"] == list(ARM)
    assert run(["plan", "--robot", str(wholebody_robot()), "--goal-xyz", "0.3,0,0.9",
                "--goal-pose", "0.3,0,0.9,0,0,0,1"]) == 2
    assert "one kind of goal" in capsys.readouterr().err


@pytest.mark.slow
def test_wholebody_bench_runs_with_no_invalid_path(tmp_path: Path) -> None:
    """`ahmp bench --config wholebody-smoke` (the paper's protocol in 8-D, small) runs from the
    checkout: every planner's rows are written, AHMP is among them, no returned path fails the
    dense re-check, and the vehicle moves on the sequence."""
    import csv

    out = tmp_path / "wb"
    assert run(["bench", "--config", "wholebody-smoke", "--out", str(out), "--jobs", "1"]) == 0
    rows = list(csv.DictReader((out / "results.csv").open(encoding="utf-8")))
    fig6 = [r for r in rows if r["protocol"] == "fig6"]
    assert {r["planner"] for r in fig6} >= {"ompl_prm", "ahmp", "ompl_rrt", "ompl_rrtconnect"}
    assert all(int(r["invalid_paths"]) == 0 for r in rows if r["invalid_paths"] != "")
    assert all(r["success"] == "True" for r in fig6 if r["planner"] in ("ompl_prm", "ahmp"))
    for name in ("summary.md", "fig6.png", "table1.csv", "disturbance.csv", "benchmark.db"):
        assert (out / name).is_file(), name
