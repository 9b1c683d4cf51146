"""OMPL planning through PlanningContext, IK goals, and the ``ahmp`` command (in-process and as a
subprocess): solved paths re-checked with the other backend, bad input as exit 2 with one line."""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ahmp_ompl.cli import build_parser, run
from ahmp_ompl.collision import CollisionChecker, CollisionOptions
from ahmp_ompl.errors import (
    ConfigurationError,
    InputError,
    SceneError,
    UnknownNameError,
    UnreachableGoalError,
)
from ahmp_ompl.ik import solve_position_ik
from ahmp_ompl.ompl_planners import PlanResult, make_ompl_planner, plan_with_ompl
from ahmp_ompl.robot import RobotModel
from ahmp_ompl.scene import Scene
from ahmp_ompl.space import PlanningContext, load_problem

#: Time limit (s) per planning query; the tank pairs solve in tens of ms (PRM* uses it all).
PLAN_TIME = 2.0

#: Step of the independent re-check of returned paths (the library's own dense re-check step).
RECHECK_STEP = 0.005

#: The tank pair every planner is asked to solve: home -> goals[4], straight line through the block
#: (RRT solves it reliably within PLAN_TIME; pair 0, around the pipe, took RRT > 1 s in 1 run of 5).
PLANNER_PAIR = 1

#: IK tolerance demanded of an end-effector position goal (m).
IK_TOL = 1e-3

#: Keys of the ``ahmp plan --json`` contract.
CONTRACT_KEYS = {"status", "planner", "joint_names", "path", "planning_time_s", "path_length"}

#: A collision-free UR5 goal, reachable in a straight line from its zero pose (empty scene).
UR5_GOAL = (0.5, -1.0, 1.0, -0.5, 0.5, 0.0)

#: Hang guard (s) of a subprocess ``ahmp`` run (a first run may compile kernels; the machine may be loaded).
SUBPROCESS_TIMEOUT = 600  # a hang guard, not a budget: a loaded machine may take minutes


def _csv(q: Any) -> str:
    return ",".join(f"{v:.6f}" for v in q)


def _first_colliding_point(
    checker: CollisionChecker, q0: np.ndarray, q1: np.ndarray, step: float = 0.01
) -> np.ndarray:
    n = int(np.ceil(np.linalg.norm(q1 - q0) / step))
    for i in range(n + 1):
        q = q0 + (q1 - q0) * (i / n)
        if checker.in_collision(q):
            return q
    raise AssertionError("segment is free")


@pytest.fixture(scope="module")
def fcl_checker(
    uvms_robot: RobotModel, _shared_tank_scene: Scene, uvms_home: np.ndarray, uvms_srdf: Path
) -> CollisionChecker:
    """An independent python-fcl checker of the UVMS in the tank (same pair filter as planning,
    exact geometry)."""
    return CollisionChecker(
        uvms_robot,
        _shared_tank_scene,
        CollisionOptions(backend="fcl", srdf=uvms_srdf).exact(),
        reference=uvms_home,
    )


@pytest.fixture(scope="module")
def colliding_start(uvms_context: PlanningContext, tank_goals: dict[str, Any]) -> np.ndarray:
    """A within-limits configuration touching the pipe: the first hit on tank pair 0's segment."""
    q0, q1 = tank_goals["pairs"][0]
    return _first_colliding_point(uvms_context.exact_checker, q0, q1)


def _assert_path_ok(
    res: PlanResult,
    start: np.ndarray,
    goal: np.ndarray,
    robot: RobotModel,
    checker: CollisionChecker,
) -> None:
    assert res.solved, res.status
    path = res.path
    assert path is not None and path.ndim == 2 and path.shape[1] == robot.dof and len(path) >= 2
    np.testing.assert_allclose(path[0], start, atol=1e-9)
    np.testing.assert_allclose(path[-1], goal, atol=1e-9)
    assert all(robot.within_limits(q) for q in path)
    bad = checker.first_invalid_segment(path, RECHECK_STEP)
    assert bad is None, f"segment {bad} of the {res.planner} path collides at step {RECHECK_STEP}"
    assert res.path_length == pytest.approx(
        float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
    )
    assert res.path_length >= np.linalg.norm(goal - start) - 1e-9


# ---------------------------------------------------------------------------- plan_with_ompl
@pytest.mark.parametrize("planner", ["rrt", "rrtconnect", "prm", "prmstar"])
def test_plan_solves_a_colliding_pair(
    uvms_context: PlanningContext,
    tank_goals: dict[str, Any],
    fcl_checker: CollisionChecker,
    planner: str,
) -> None:
    """Each OMPL planner solves home -> goals[4] around the block; the path passes an fcl re-check."""
    start, goal = tank_goals["pairs"][PLANNER_PAIR]
    assert not uvms_context.checker.check_motion(start, goal, 0.01)  # the straight line is blocked
    res = plan_with_ompl(uvms_context, start, goal, planner=planner, time_limit=PLAN_TIME)
    assert res.status == "exact_solution"
    assert res.planner.lower() == planner
    assert res.joint_names == list(uvms_context.robot.joint_names)
    assert res.planning_time_s > 0  # reported (the budget itself is OMPL's; a test does not time it)
    _assert_path_ok(res, start, goal, uvms_context.robot, fcl_checker)
    assert res.path is not None and len(res.path) >= 3  # it had to go around
    out = res.to_dict()
    assert set(out) >= CONTRACT_KEYS
    json.dumps(out)  # JSON-ready


def test_plan_rejects_start_in_collision(
    uvms_context: PlanningContext, colliding_start: np.ndarray, tank_goals: dict[str, Any]
) -> None:
    """A start touching the pipe is a ConfigurationError naming the colliding obstacle."""
    with pytest.raises(ConfigurationError, match=r"start configuration is in collision.*pipe"):
        plan_with_ompl(uvms_context, colliding_start, tank_goals["goals"][0], time_limit=PLAN_TIME)
    with pytest.raises(ConfigurationError, match=r"goal configuration is in collision"):
        plan_with_ompl(uvms_context, tank_goals["home"], colliding_start, time_limit=PLAN_TIME)


def test_plan_rejects_start_outside_limits(
    uvms_context: PlanningContext, tank_goals: dict[str, Any]
) -> None:
    """A start beyond a joint limit, or of the wrong size, is a ConfigurationError naming the problem."""
    start = tank_goals["home"].copy()
    start[0] = uvms_context.robot.upper[0] + 0.1
    with pytest.raises(ConfigurationError, match=r"start.*'heave'.*outside its limits"):
        plan_with_ompl(uvms_context, start, tank_goals["goals"][0], time_limit=PLAN_TIME)
    with pytest.raises(ConfigurationError, match="4 values"):
        plan_with_ompl(uvms_context, start[:4], tank_goals["goals"][0], time_limit=PLAN_TIME)


def test_unknown_planner_lists_the_planners(uvms_context: PlanningContext) -> None:
    """An unknown planner name lists the available ones."""
    with pytest.raises(UnknownNameError, match="rrtconnect"):
        make_ompl_planner(uvms_context.si, "bitstar")


# ---------------------------------------------------------------------------- load_problem
def test_load_problem_defaults_are_the_shipped_uvms_in_the_tank(
    uvms_context: PlanningContext, uvms_home: np.ndarray, uvms_srdf: Path
) -> None:
    """load_problem() sets up the UVMS, its SRDF (home, clearance group) and the tank as the fixtures do."""
    problem = load_problem()
    ctx = problem.context
    assert ctx.robot.joint_names == uvms_context.robot.joint_names
    assert ctx.scene.name == uvms_context.scene.name and len(ctx.scene) == len(uvms_context.scene)
    assert problem.srdf == uvms_srdf and ctx.checker.options.srdf == uvms_srdf
    np.testing.assert_array_equal(problem.home, uvms_home)
    np.testing.assert_array_equal(ctx.checker.reference, uvms_home)
    assert problem.clearance_links is not None and "m1_link" in problem.clearance_links
    assert ctx.options.motion_resolution == uvms_context.options.motion_resolution
    assert ctx.checker.options.padding == uvms_context.checker.options.padding


def test_load_problem_of_another_robot_has_no_scene_and_no_srdf(ur5_urdf: Path) -> None:
    """Another URDF without a scene argument plans in an empty scene; with no SRDF, home is the rest pose."""
    problem = load_problem(ur5_urdf, backend="fcl", resolution=0.05)
    ctx = problem.context
    assert len(ctx.scene) == 0 and problem.srdf is None and problem.clearance_links is None
    assert ctx.checker.backend == "fcl" and ctx.options.motion_resolution == 0.05
    np.testing.assert_array_equal(problem.home, ctx.robot.home())


def test_load_problem_names_a_missing_or_binary_file(tmp_path: Path) -> None:
    """A missing SRDF or a binary scene file is an InputError naming the file."""
    with pytest.raises(InputError, match="SRDF file not found: .*nope.srdf"):
        load_problem(srdf=tmp_path / "nope.srdf")
    binary = tmp_path / "scene.yaml"
    binary.write_bytes(b"\xff\xfe\x00obstacles")
    with pytest.raises(SceneError, match="scene.yaml is not a text file"):
        load_problem(scene=binary)


# ---------------------------------------------------------------------------- IK
def test_ik_reaches_a_known_tcp_position(
    uvms_context: PlanningContext, tank_goals: dict[str, Any]
) -> None:
    """IK for the tcp position of a shipped goal returns valid configurations within 1 mm."""
    robot = uvms_context.robot
    for goal in tank_goals["goals"][:3]:
        target = robot.link_position(goal, "tcp")
        sols = solve_position_ik(
            uvms_context.checker, "tcp", target, reference=tank_goals["home"], rng=0
        )
        assert sols
        for q in sols:
            assert np.linalg.norm(robot.link_position(q, "tcp") - target) < IK_TOL
            assert robot.within_limits(q) and not uvms_context.checker.in_collision(q)
        dists = [np.linalg.norm(q - tank_goals["home"]) for q in sols]
        assert dists == sorted(dists)  # nearest to the reference first


def test_ik_unreachable_position(uvms_context: PlanningContext, tank_goals: dict[str, Any]) -> None:
    """A position 5 m from the robot is reported unreachable with the error reached."""
    target = uvms_context.robot.link_position(tank_goals["home"], "tcp") + np.array([5.0, 0.0, 0.0])
    with pytest.raises(UnreachableGoalError, match="unreachable"):
        solve_position_ik(uvms_context.checker, "tcp", target, reference=tank_goals["home"], rng=0)


# ---------------------------------------------------------------------------- CLI in-process
def _run(capfd: pytest.CaptureFixture[str], argv: list[str]) -> tuple[int, str, str]:
    code = run(argv)
    out, err = capfd.readouterr()
    return code, out, err


def test_cli_plan_writes_the_json_contract(
    capfd: pytest.CaptureFixture[str],
    tmp_path: Path,
    tank_goals: dict[str, Any],
    fcl_checker: CollisionChecker,
) -> None:
    """`ahmp plan --goal .. --json OUT` exits 0 and writes the contract keys with a valid path."""
    start, goal = tank_goals["pairs"][1]
    out_json = tmp_path / "out.json"
    code, out, err = _run(
        capfd,
        [
            "plan",
            "--start",
            _csv(start),
            "--goal",
            _csv(goal),
            "--time",
            str(PLAN_TIME),
            "--json",
            str(out_json),
        ],
    )
    assert code == 0, err
    assert "exact_solution" in out
    doc = json.loads(out_json.read_text())
    assert set(doc) >= CONTRACT_KEYS
    assert doc["status"] == "exact_solution"
    assert doc["planner"] == "RRTConnect"
    assert doc["joint_names"] == ["heave", "axis_e", "axis_d", "axis_c", "axis_b"]
    assert doc["planning_time_s"] > 0
    path = np.asarray(doc["path"])
    np.testing.assert_allclose(path[0], np.round(start, 6), atol=1e-9)
    np.testing.assert_allclose(path[-1], np.round(goal, 6), atol=1e-9)
    assert doc["path_length"] == pytest.approx(
        float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
    )
    assert fcl_checker.first_invalid_segment(path, RECHECK_STEP) is None


def test_cli_json_to_stdout(capfd: pytest.CaptureFixture[str], tank_goals: dict[str, Any]) -> None:
    """`--json -` prints only the JSON document on stdout."""
    code, out, err = _run(capfd, ["plan", "--goal", _csv(tank_goals["goals"][0]), "--json", "-"])
    assert code == 0, err
    assert set(json.loads(out)) >= CONTRACT_KEYS


def test_cli_goal_xyz_reaches_the_position(
    capfd: pytest.CaptureFixture[str],
    tmp_path: Path,
    uvms_robot: RobotModel,
    tank_goals: dict[str, Any],
) -> None:
    """`--goal-xyz` of a shipped goal's tcp position ends the path within 1 mm of it."""
    xyz = uvms_robot.link_position(
        tank_goals["goals"][0], "tcp"
    )  # the tank's robot_pose is the identity
    out_json = tmp_path / "xyz.json"
    code, _out, err = _run(capfd, ["plan", "--goal-xyz", _csv(xyz), "--json", str(out_json)])
    assert code == 0, err
    doc = json.loads(out_json.read_text())
    end = np.asarray(doc["path"][-1])
    assert np.linalg.norm(uvms_robot.link_position(end, "tcp") - xyz) < IK_TOL


def _bad_input_cases(
    tmp_path: Path, tank_goals: dict[str, Any], colliding_start: np.ndarray
) -> dict[str, tuple[list[str], str]]:
    broken = tmp_path / "broken.yaml"
    broken.write_text("obstacles:\n  - name: a\n    type: box\n   size: [1, 2\n")
    goal = _csv(tank_goals["goals"][0])
    return {
        "missing URDF": (
            ["plan", "--robot", str(tmp_path / "nope.urdf"), "--goal", "0"],
            "nope.urdf",
        ),
        "malformed YAML": (["plan", "--scene", str(broken), "--goal", goal], "not valid YAML"),
        "unknown joint": (
            ["plan", "--joints", "heave,axis_z", "--goal", "1,2"],
            "axis_z'; available: heave, axis_e, axis_d, axis_c, axis_b",
        ),
        "wrong count": (["plan", "--goal", "1.2,3.1,0.7"], "3 values"),
        "NaN goal": (["plan", "--goal", "nan,3.1,0.7,0.4,2.1"], "non-finite"),
        "start in collision": (
            ["plan", "--start", _csv(colliding_start), "--goal", goal],
            "collision",
        ),
        "unreachable xyz": (["plan", "--goal-xyz", "5,5,5"], "unreachable"),
        "unknown ee link": (
            ["plan", "--goal-xyz", "0.35,0.0,1.0", "--ee-link", "gripper"],
            "available: world, vehicle_base_link",
        ),
    }


CASE_NAMES = [
    "missing URDF",
    "malformed YAML",
    "unknown joint",
    "wrong count",
    "NaN goal",
    "start in collision",
    "unreachable xyz",
    "unknown ee link",
]


@pytest.mark.parametrize("case", CASE_NAMES)
def test_cli_bad_input_exits_2_with_one_line(
    capfd: pytest.CaptureFixture[str],
    tmp_path: Path,
    tank_goals: dict[str, Any],
    colliding_start: np.ndarray,
    case: str,
) -> None:
    """Bad input exits 2 with one stderr line naming the problem and no traceback."""
    argv, phrase = _bad_input_cases(tmp_path, tank_goals, colliding_start)[case]
    code, out, err = _run(capfd, argv)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("ahmp: error: ")
    assert phrase in lines[0]
    assert "Traceback" not in err + out


def test_cli_usage_errors_exit_2(capfd: pytest.CaptureFixture[str]) -> None:
    """argparse usage errors (unknown planner, no command) also exit 2 without a traceback."""
    for argv in (["plan", "--planner", "bitstar", "--goal", "1"], [], ["plan", "--time", "abc"]):
        code, _out, err = _run(capfd, argv)
        assert code == 2, argv
        assert "Traceback" not in err and err.strip()


# ---------------------------------------------------------------------------- CLI as a program
def _ahmp() -> list[str]:
    script = Path(sys.executable).with_name("ahmp")
    return [str(script)] if script.is_file() else [sys.executable, "-m", "ahmp_ompl.cli"]


def _subprocess(args: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, PYTHONWARNINGS="ignore")
    return subprocess.run(
        [*_ahmp(), *args],
        capture_output=True,
        text=True,
        timeout=SUBPROCESS_TIMEOUT,
        cwd=cwd,
        env=env,
        check=False,
    )


def test_ahmp_plan_subprocess_has_no_leak_noise(tmp_path: Path, tank_goals: dict[str, Any]) -> None:
    """`ahmp plan --goal ..` solves as a program and nanobind's 'leaked' lines never reach stderr."""
    proc = _subprocess(
        ["plan", "--goal", _csv(tank_goals["goals"][2]), "--json", "out.json"], tmp_path
    )
    assert proc.returncode == 0, proc.stderr
    assert "leaked" not in proc.stderr and "Traceback" not in proc.stderr
    assert json.loads((tmp_path / "out.json").read_text())["status"] == "exact_solution"
    bad = _subprocess(["plan", "--goal", "1,2"], tmp_path)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1
    assert "leaked" not in bad.stderr


def _options(parser: argparse.ArgumentParser) -> list[str]:
    return [s for a in parser._actions for s in a.option_strings if s.startswith("--")]


def _subparser(name: str) -> argparse.ArgumentParser:
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices[name]


def test_help_mentions_every_option(tmp_path: Path) -> None:
    """`ahmp --help`, `ahmp plan --help` and `ahmp demo --help` list every option they accept."""
    top = _subprocess(["--help"], tmp_path)
    assert top.returncode == 0
    for word in (*_options(build_parser()), "plan", "demo"):
        assert word in top.stdout, word
    contract = [
        "--robot",
        "--scene",
        "--joints",
        "--start",
        "--goal",
        "--goal-xyz",
        "--ee-link",
        "--planner",
        "--time",
        "--seed",
        "--json",
    ]
    plan_opts = _options(_subparser("plan"))
    assert set(contract) <= set(plan_opts)
    plan = _subprocess(["plan", "--help"], tmp_path)
    assert plan.returncode == 0
    for opt in plan_opts:
        assert opt in plan.stdout, opt
    for planner in ("rrt", "rrtconnect", "prm", "prmstar"):
        assert planner in plan.stdout
    demo = _subprocess(["demo", "--help"], tmp_path)
    assert demo.returncode == 0
    for opt in _options(_subparser("demo")):
        assert opt in demo.stdout, opt


def test_ahmp_plan_on_a_robot_the_project_does_not_ship(
    tmp_path: Path, ur5_urdf: Path, ur5_robot: RobotModel
) -> None:
    """`ahmp plan --robot <example-robot-data UR5> --goal ..` solves like a new user's run."""
    goal = np.asarray(UR5_GOAL)
    assert not CollisionChecker(ur5_robot, None).in_collision(goal)
    proc = _subprocess(
        ["plan", "--robot", str(ur5_urdf), "--goal", _csv(goal), "--json", "ur5.json"], tmp_path
    )
    assert proc.returncode == 0, proc.stderr
    assert "leaked" not in proc.stderr
    doc = json.loads((tmp_path / "ur5.json").read_text())
    assert doc["status"] == "exact_solution"
    assert doc["joint_names"] == list(ur5_robot.joint_names)
    np.testing.assert_allclose(doc["path"][-1], goal, atol=1e-6)
    assert math.isfinite(doc["path_length"])


def test_ahmp_demo_runs(tmp_path: Path) -> None:
    """`ahmp demo` plans all shipped goals with RRTConnect and AHMP (second pass from recall),
    verifies AHMP's trajectory, says where it wrote its picture, and exits 0."""
    proc = _subprocess(["demo", "--time", str(PLAN_TIME), "--samples", "1500", "--json", "demo.json"], tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "OMPL RRTConnect: 10/10 goals" in proc.stdout
    assert "AHMP second pass: 10/10 goals" in proc.stdout and "sources reuse 10" in proc.stdout
    assert "verify (1000 Hz, fcl): ok" in proc.stdout
    from ahmp_ompl.cli.main import DEMO_PLOT

    picture = (tmp_path / DEMO_PLOT).resolve()  # under the folder it ran in, never a shared temp folder
    assert f"picture: {picture}" in proc.stdout and picture.read_bytes()[:4] == b"\x89PNG"
    assert "docs/guide.md" in proc.stdout  # the terms of the summary are explained there
    doc = json.loads((tmp_path / "demo.json").read_text())
    assert doc["trajectory"]["verified"] is True
    assert [leg["source"] for leg in doc["ahmp"][1]["legs"]] == ["reuse"] * 10
    assert "leaked" not in proc.stderr and "Traceback" not in proc.stderr


def test_ik_reachable_but_colliding_position_says_so(uvms_context: PlanningContext, tank_goals: dict[str, Any]) -> None:
    """A position inside the pipe is reported as reachable but colliding."""
    pipe = uvms_context.scene["pipe"]
    with pytest.raises(UnreachableGoalError, match="every solution found .* is in collision"):
        solve_position_ik(uvms_context.checker, "tcp", np.asarray(pipe.pose.xyz), reference=tank_goals["home"], rng=0)
