"""Tests of ``ahmp plan --trajectory`` (single goals and goal sequences) and of the trajectory
helpers it relies on (joining legs, stops in the verification, peak speeds of blended segments).

Every CLI run is in-process (``run([...])``) with ``--seed 0``; assertions are properties of the
result (limits, endpoints, stops, file shapes), which hold for any path the planner returns.
"""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import ruckig

from ahmp_ompl import ompl_planners
from ahmp_ompl import trajectory as ahmp_trajectory
from ahmp_ompl.cli import plan as cli_plan
from ahmp_ompl.cli import run
from ahmp_ompl.cli import trajectory as cli_trajectory
from ahmp_ompl.errors import TrajectoryError
from ahmp_ompl.ompl_planners import PlanResult, plan_with_ompl
from ahmp_ompl.space import load_problem, seed_ompl
from ahmp_ompl.trajectory import (
    TrajectoryOptions,
    concatenate_trajectories,
    time_parameterize,
    verify_trajectory,
)
from ahmp_ompl.trajectory.segments import _peak_speeds
from polylines import REST_FRACTION, interior_rests, polyline_distance
from robot_names import UR5_JOINTS, UVMS_JOINTS

#: Allowed position error (rad) of exported endpoints and of stops (sampled exactly).
EXACT_TOL = 1e-9
#: Joint-space distance (rad) within which an `exact` trajectory stays on the planned polyline.
ON_PATH_TOL = 1e-5
PLAN_KEYS = {"status", "planner", "joint_names", "path", "planning_time_s", "path_length"}
SUMMARY_KEYS = {"file", "mode", "duration_s", "verified", "compute_time_s"}


def _csv_arg(q: np.ndarray) -> str:
    return ",".join(f"{x:.6g}" for x in q)


def _run_json(args: list[str], out: Path) -> tuple[int, dict[str, Any]]:
    code = run(["plan", *args, "--seed", "0", "--json", str(out)])
    return code, json.loads(out.read_text()) if out.exists() else {}


def _run_json_fresh(args: list[str], out: Path) -> tuple[int, dict[str, Any], str]:
    """``ahmp plan ... --seed 0`` in a new process: OMPL takes its RNG seed only once per process,
    so an OMPL planner's path is the seed's only in a fresh one (in the test process it depends on
    which tests ran before). Returns the exit code, the JSON and what the command printed."""
    proc = subprocess.run([sys.executable, "-m", "ahmp_ompl.cli", "plan", *args, "--seed", "0", "--json", str(out)],
                          capture_output=True, text=True, timeout=600)
    return proc.returncode, json.loads(out.read_text()) if out.exists() else {}, proc.stdout + proc.stderr


def _check_joint_trajectory(doc: dict[str, Any], names: Sequence[str], lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Fields of ROS 2 trajectory_msgs/msg/JointTrajectory; positions within limits. Returns times (s)."""
    assert set(doc) == {"header", "joint_names", "points"}
    assert set(doc["header"]) == {"stamp", "frame_id"} and set(doc["header"]["stamp"]) == {"sec", "nanosec"}
    assert doc["joint_names"] == list(names)
    pts = doc["points"]
    assert len(pts) >= 2
    for p in pts:
        assert set(p) == {"time_from_start", "positions", "velocities", "accelerations", "effort"}
        assert len(p["positions"]) == len(p["velocities"]) == len(p["accelerations"]) == len(names)
        assert p["effort"] == [] and set(p["time_from_start"]) == {"sec", "nanosec"}
        assert 0 <= p["time_from_start"]["nanosec"] < 1_000_000_000
    times = np.array([p["time_from_start"]["sec"] + p["time_from_start"]["nanosec"] * 1e-9 for p in pts])
    assert times[0] == 0.0 and np.all(np.diff(times) > 0.0)
    pos = np.array([p["positions"] for p in pts])
    assert np.all(pos >= lower - 1e-9) and np.all(pos <= upper + 1e-9)
    for p in (pts[0], pts[-1]):
        assert np.abs(p["velocities"]).max() == 0.0 and np.abs(p["accelerations"]).max() == 0.0
    return times


# --------------------------------------------------------------------------- UVMS in the tank
def test_uvms_single_goal_blend_writes_verified_trajectory(tmp_path, tank_goals, uvms_robot, capsys):
    """One goal around the pipe: JSON, CSV and PNG written, verified with fcl, endpoints = path's."""
    goal = tank_goals["goals"][2]  # home -> goals[2]: the straight segment hits the pipe
    traj_file, csv_file, png = tmp_path / "t.json", tmp_path / "t.csv", tmp_path / "t.png"
    code, out = _run_json(
        ["--goal", _csv_arg(goal), "--trajectory", str(traj_file), "--mode", "blend", "--csv", str(csv_file),
         "--plot", str(png), "--verify", "--rate", "50"],
        tmp_path / "out.json",
    )
    assert code == 0, capsys.readouterr()
    assert set(out) >= PLAN_KEYS and out["status"] == "exact_solution" and "legs" not in out
    summary = out["trajectory"]
    assert set(summary) >= SUMMARY_KEYS
    assert summary["file"] == str(traj_file) and summary["mode"] == "blend" and summary["verified"] is True
    assert summary["verification"]["backend"] == "fcl" and summary["verification"]["n_colliding_samples"] == 0
    assert summary["compute_time_s"] > 0.0  # reported; how long it takes is scripts/bench_trajectory.py's
    path = np.array(out["path"])
    doc = json.loads(traj_file.read_text())
    times = _check_joint_trajectory(doc, UVMS_JOINTS, uvms_robot.lower, uvms_robot.upper)
    assert times[-1] == pytest.approx(summary["duration_s"], abs=1e-9)
    assert np.all(np.diff(times[:-1]) == pytest.approx(1.0 / 50.0))
    pos = np.array([p["positions"] for p in doc["points"]])
    assert np.abs(pos[0] - path[0]).max() <= EXACT_TOL and np.abs(pos[-1] - path[-1]).max() <= EXACT_TOL
    assert np.abs(path[-1] - goal).max() <= 1e-9
    with csv_file.open() as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["time"] + [f"{k}_{j}" for k in ("pos", "vel", "acc") for j in UVMS_JOINTS]
    assert len(rows) - 1 == len(doc["points"])
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "verify (1000 Hz, fcl): ok" in capsys.readouterr().out


def test_uvms_goal_sequence_stops_at_each_goal(tmp_path, tank_goals, uvms_robot, capsys):
    """Three goals: legs joined without duplicates, times summed, the trajectory rests at each goal."""
    home, g = tank_goals["home"], tank_goals["goals"]
    goals = [g[2], g[8], g[0]]  # every leg's straight segment is blocked by the pipe or the block
    traj_file = tmp_path / "seq.json"
    args = ["--goal", _csv_arg(goals[0]), "--goal", _csv_arg(goals[1]), "--goal", _csv_arg(goals[2]),
            "--trajectory", str(traj_file), "--csv", str(tmp_path / "seq.csv"), "--plot", str(tmp_path / "seq.png"),
            "--verify", "--mode", "exact"]
    code, out = _run_json(args, tmp_path / "out.json")
    assert code == 0, capsys.readouterr()
    assert set(out) >= PLAN_KEYS and out["status"] == "exact_solution"
    legs = out["legs"]
    assert [leg["status"] for leg in legs] == ["exact_solution"] * 3
    assert out["planning_time_s"] == pytest.approx(sum(leg["planning_time_s"] for leg in legs))
    path = np.array(out["path"])
    assert len(path) == sum(len(leg["path"]) for leg in legs) - 2
    assert np.abs(path[0] - home).max() <= 1e-9 and np.abs(path[-1] - goals[-1]).max() <= 1e-9
    assert np.all(np.linalg.norm(np.diff(path, axis=0), axis=1) > 0.0)  # no duplicated waypoint
    assert out["path_length"] == pytest.approx(sum(leg["path_length"] for leg in legs))
    assert out["goals"] == [list(map(float, q)) for q in goals]

    summary = out["trajectory"]
    assert summary["mode"] == "exact" and summary["verified"] is True
    stops = summary["stop_times_s"]
    assert len(stops) == 3 and stops[-1] == pytest.approx(summary["duration_s"])
    doc = json.loads(traj_file.read_text())
    times = _check_joint_trajectory(doc, UVMS_JOINTS, uvms_robot.lower, uvms_robot.upper)
    pos = np.array([p["positions"] for p in doc["points"]])
    vel = np.array([p["velocities"] for p in doc["points"]])
    assert np.abs(pos[0] - path[0]).max() <= EXACT_TOL and np.abs(pos[-1] - path[-1]).max() <= EXACT_TOL
    for t_stop, goal in zip(stops[:-1], goals[:-1], strict=True):
        k = int(np.argmin(np.abs(times - t_stop)))  # within half a sample (5 ms) of the stop
        assert np.abs(pos[k] - goal).max() < 1e-4
        assert np.abs(vel[k] / uvms_robot.velocity_limits).max() < 1e-2
    assert polyline_distance(pos, path).max() < ON_PATH_TOL  # exact mode stays on the planned path


def test_uvms_default_trajectory_stops_only_at_the_goals(tmp_path, tank_goals, uvms_robot):
    """Without --mode the trajectory passes every interior waypoint of the seed's path: at rest
    only at the goals, verified."""
    g = tank_goals["goals"]
    goals = [g[2], g[8], g[0]]
    traj_file = tmp_path / "seq.json"
    args = [*(x for q in goals for x in ("--goal", _csv_arg(q))), "--trajectory", str(traj_file), "--verify"]
    code, out, printed = _run_json_fresh(args, tmp_path / "out.json")
    assert code == 0, printed
    summary = out["trajectory"]
    assert summary["mode"] == "blend" and summary["verified"] is True
    assert summary["corners"] > 0 and summary["blended_corners"] == summary["corners"] and summary["stops"] == []
    assert "corners blended, no stop between goals" in printed and "acceleration and jerk from URDF" in printed
    doc = json.loads(traj_file.read_text())
    times = np.array([p["time_from_start"]["sec"] + p["time_from_start"]["nanosec"] * 1e-9 for p in doc["points"]])
    vel = np.array([p["velocities"] for p in doc["points"]])
    goal_times = np.array(summary["stop_times_s"])
    at_rest = np.all(np.abs(vel) <= REST_FRACTION * uvms_robot.velocity_limits, axis=1)
    at_goal = np.min(np.abs(times[:, None] - goal_times[None, :]), axis=1) < 1e-6
    assert at_rest[at_goal].all() and not at_rest[1:][~at_goal[1:]].any()  # t=0 is the start


def test_uvms_position_goal_sequence(tmp_path, tank_goals, uvms_robot, capsys):
    """Repeated --goal-xyz: each goal solved by IK, a verified trajectory through both."""
    g = tank_goals["goals"]
    link = uvms_robot.default_ee_link()
    ctx_pose = load_problem().context.scene.robot_pose.matrix()
    xyz = [ctx_pose[:3, :3] @ uvms_robot.link_position(q, link) + ctx_pose[:3, 3] for q in (g[3], g[6])]
    code, out = _run_json(
        ["--goal-xyz", _csv_arg(xyz[0]), "--goal-xyz", _csv_arg(xyz[1]), "--trajectory",
         str(tmp_path / "x.json"), "--verify"],
        tmp_path / "out.json",
    )
    assert code == 0, capsys.readouterr()
    assert len(out["legs"]) == 2 and out["trajectory"]["verified"] is True
    for q, target in zip(out["goals"], xyz, strict=True):
        reached = ctx_pose[:3, :3] @ uvms_robot.link_position(np.array(q), link) + ctx_pose[:3, 3]
        assert np.linalg.norm(reached - target) < 5e-3


def test_failed_verification_exits_1(tmp_path, tank_goals, monkeypatch, capsys):
    """--verify reports a failure and exits 1 when the other backend finds collisions."""

    class AlwaysColliding:
        backend = "fcl"

        def in_collision(self, q: np.ndarray) -> bool:
            return True

    monkeypatch.setattr(cli_trajectory, "other_backend_checker", lambda ctx: AlwaysColliding())
    code, out = _run_json(
        ["--goal", _csv_arg(tank_goals["goals"][0]), "--trajectory", str(tmp_path / "t.json"), "--verify"],
        tmp_path / "out.json",
    )
    assert code == 1
    assert out["status"] == "exact_solution" and out["trajectory"]["verified"] is False
    assert out["trajectory"]["verification"]["n_colliding_samples"] > 0
    assert "FAILED" in capsys.readouterr().out


def test_blends_the_other_backend_rejects_fall_back_to_exact(tmp_path, tank_goals, monkeypatch, capsys):
    """A 1 kHz verification that finds the blends in collision makes the trajectory stop at every
    waypoint instead (on the planned path), verified again; the output and the summary say why."""
    planned: list[np.ndarray] = []

    class OnlyThePlannedPath:
        backend = "fcl"

        def in_collision(self, q: np.ndarray) -> bool:
            return float(polyline_distance(q[None, :], planned[0])[0]) > ON_PATH_TOL

    real = cli_trajectory._parameterize

    def keep_path(ctx, legs, opts):  # type: ignore[no-untyped-def]
        planned[:] = [np.vstack(legs)]
        return real(ctx, legs, opts)

    monkeypatch.setattr(cli_trajectory, "_parameterize", keep_path)
    monkeypatch.setattr(cli_trajectory, "other_backend_checker", lambda ctx: OnlyThePlannedPath())
    code, out = _run_json(
        ["--goal", _csv_arg(tank_goals["goals"][2]), "--trajectory", str(tmp_path / "t.json"), "--verify"],
        tmp_path / "out.json",
    )
    printed = capsys.readouterr().out
    assert code == 0, printed
    summary = out["trajectory"]
    assert summary["verified"] is True and summary["mode"] == "exact" and summary["corners"] > 0
    assert "blends failed the 1000 Hz check with fcl" in summary["fallback"]
    assert "stopping at every waypoint instead" in printed and "verify (1000 Hz, fcl): ok" in printed


# --------------------------------------------------------------------------- other robots, bad input
def test_ur5_trajectory_to_stdout_json(tmp_path, ur5_urdf, capsys):
    """A URDF the project does not ship (UR5): trajectory written, JSON on stdout stays parseable."""
    traj_file = tmp_path / "ur5.json"
    goal = np.array([1.0, -1.0, 1.0, -0.5, 0.5, 0.3])
    code = run(["plan", "--robot", str(ur5_urdf), "--goal", _csv_arg(goal), "--trajectory", str(traj_file),
                "--mode", "blend", "--verify", "--seed", "0", "--json", "-"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    out = json.loads(captured.out)
    assert out["joint_names"] == list(UR5_JOINTS) and out["trajectory"]["verified"] is True
    doc = json.loads(traj_file.read_text())
    lower = np.full(6, -2 * math.pi)
    lower[2] = -math.pi
    _check_joint_trajectory(doc, UR5_JOINTS, lower - 1e-9, -lower + 1e-9)
    pos = np.array([p["positions"] for p in doc["points"]])
    path = np.array(out["path"])
    assert np.abs(pos[0] - path[0]).max() <= EXACT_TOL and np.abs(pos[-1] - goal).max() <= 1e-9
    assert "verify (1000 Hz, fcl): ok" in captured.err  # the report goes to stderr with --json -


TINY_URDF = """<?xml version="1.0"?>
<robot name="tiny">
  <link name="base"/>
  <link name="arm">
    <collision><origin xyz="0.2 0 0"/><geometry><box size="0.4 0.05 0.05"/></geometry></collision>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="base"/><child link="arm"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" velocity="{velocity}" effort="1"/>
  </joint>
</robot>
"""


def test_zero_velocity_limit_is_one_line_error(tmp_path, capsys):
    """A joint with velocity 0 in its URDF: exit 2, one stderr line naming the joint, no file."""
    urdf = tmp_path / "tiny.urdf"
    urdf.write_text(TINY_URDF.format(velocity="0"))
    traj_file = tmp_path / "t.json"
    code = run(["plan", "--robot", str(urdf), "--goal", "0.5", "--trajectory", str(traj_file), "--seed", "0"])
    err = capsys.readouterr().err
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "'shoulder'" in lines[0] and "velocity limit" in lines[0]
    assert "Traceback" not in err and not traj_file.exists()
    urdf.write_text(TINY_URDF.format(velocity="1.5"))  # the same robot with a limit works
    assert run(["plan", "--robot", str(urdf), "--goal", "0.5", "--trajectory", str(traj_file), "--seed", "0"]) == 0
    assert json.loads(traj_file.read_text())["joint_names"] == ["shoulder"]


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--mode", "blend"], "--mode"),  # a trajectory flag without a trajectory output
        (["--trajectory", "T", "--accel", "1,2"], "--accel needs 1 value or 5"),
        (["--trajectory", "T", "--jerk", "-3"], "jerk"),
        (["--trajectory", "T", "--accel", "nan"], "--accel"),
        (["--trajectory", "T", "--rate", "0"], "--rate must be a positive"),
        (["--trajectory", "T", "--mode", "fast"], "invalid choice"),
    ],
)
def test_bad_trajectory_flags_exit_2(tmp_path, tank_goals, capsys, extra, needle):
    """Bad trajectory flags are rejected before planning with one line on stderr."""
    extra = [str(tmp_path / "t.json") if x == "T" else x for x in extra]
    code = run(["plan", "--goal", _csv_arg(tank_goals["goals"][0]), *extra])
    err = capsys.readouterr().err
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "t.json").exists()


def test_goal_and_goal_xyz_cannot_mix(tank_goals, capsys):
    """--goal and --goal-xyz in one sequence: exit 2."""
    code = run(["plan", "--goal", _csv_arg(tank_goals["goals"][0]), "--goal-xyz", "0.3,0,-0.5"])
    assert code == 2 and "not both" in capsys.readouterr().err


# --------------------------------------------------------------------------- legs (no planner)
class _ScriptedPlanner:
    """Stands in for plan_with_ompl: returns scripted PlanResults, one per call."""

    def __init__(self, statuses: list[str]) -> None:
        self.statuses = list(statuses)
        self.calls: list[tuple[np.ndarray, np.ndarray]] = []

    def __call__(self, ctx: object, start: np.ndarray, goal: np.ndarray, *, planner: str, time_limit: float,
                 simplify: bool) -> PlanResult:
        self.calls.append((np.asarray(start), np.asarray(goal)))
        status = self.statuses[len(self.calls) - 1]
        path = np.array([start, (start + goal) / 2, goal]) if status != "timeout" else None
        return PlanResult(status, "RRTConnect", ["a", "b"], path, 0.25)


def _legs(monkeypatch: pytest.MonkeyPatch, statuses: list[str], start: np.ndarray,
          goals: list[np.ndarray]) -> tuple[list[PlanResult], _ScriptedPlanner]:
    scripted = _ScriptedPlanner(statuses)
    monkeypatch.setattr(ompl_planners, "plan_with_ompl", scripted)  # the CLI imports it when it plans
    legs = cli_plan.plan_legs_ompl(object(), start, goals, planner="rrtconnect", time_limit=1.0)  # type: ignore[arg-type]
    return legs, scripted


def test_plan_legs_chain_and_stop_at_first_unsolved_leg(monkeypatch):
    """Each leg starts at the previous goal; planning stops after the first unsolved leg."""
    start = np.zeros(2)
    goals = [np.array([1.0, 0.0]), np.array([1.0, 1.0]), np.array([0.0, 1.0])]
    legs, scripted = _legs(monkeypatch, ["exact_solution", "timeout", "exact_solution"], start, goals)
    assert len(legs) == 2 and len(scripted.calls) == 2
    assert np.array_equal(scripted.calls[1][0], goals[0]) and np.array_equal(scripted.calls[1][1], goals[1])
    res = cli_plan.sequence_result(legs, len(goals))
    assert res.status == "timeout" and not (res.solved and len(legs) == len(goals))
    assert res.path is not None and len(res.path) == 3  # the solved prefix
    assert res.planning_time_s == pytest.approx(0.5)

    legs, _ = _legs(monkeypatch, ["exact_solution"] * 3, start, goals)
    res = cli_plan.sequence_result(legs, len(goals))
    assert res.status == "exact_solution" and len(res.path) == 7  # 3 + 2 + 2, junctions once
    assert res.planning_time_s == pytest.approx(0.75)
    legs, scripted = _legs(monkeypatch, ["exact_solution", "approximate_solution", "exact_solution"], start, goals)
    res = cli_plan.sequence_result(legs, len(goals))
    assert res.status == "approximate_solution" and len(scripted.calls) == 2


# --------------------------------------------------------------------------- library helpers
NAMES = ("j0", "j1")
VEL = (1.0, 0.5)


def test_concatenate_trajectories_rests_at_junctions():
    """Joined legs: durations add, waypoints once, rest exactly at the junction."""
    opts = TrajectoryOptions(max_acceleration=1.0, max_jerk=5.0)
    a = time_parameterize([[0, 0], [1, 0.2], [1.5, 1.0]], NAMES, VEL, opts, state_valid=lambda q: True)
    b = time_parameterize([[1.5, 1.0], [0.5, 0.5], [0.0, 0.6]], NAMES, VEL, opts, state_valid=lambda q: True)
    joined = concatenate_trajectories([a, b])
    assert [c.waypoint for c in joined.corners] == [1, 3] and joined.n_stops == 0  # the junction is a goal
    assert joined.duration == pytest.approx(a.duration + b.duration)
    assert len(joined.segments) == len(a.segments) + len(b.segments)
    assert [s.index for s in joined.segments] == list(range(len(joined.segments)))
    assert joined.mode_used == a.mode_used + b.mode_used
    assert len(joined.waypoints) == len(a.waypoints) + len(b.waypoints) - 1
    p, v, acc = joined.sample(a.duration)
    assert np.abs(p - [1.5, 1.0]).max() <= EXACT_TOL and not v.any() and not acc.any()
    for t in (0.3 * a.duration, a.duration + 0.5 * b.duration):
        ref = (a.sample(t) if t < a.duration else b.sample(t - a.duration))[0]
        assert np.allclose(joined.sample(t)[0], ref, atol=1e-12)
    rep = verify_trajectory(
        joined, velocity_limits=VEL, acceleration_limits=1.0, jerk_limits=5.0, path_start=[0, 0],
        path_end=[0.0, 0.6], stops=[(a.duration, [1.5, 1.0])],
    )
    assert rep.ok, rep.first_failure
    bad = verify_trajectory(
        joined, velocity_limits=VEL, acceleration_limits=1.0, jerk_limits=5.0, path_start=[0, 0],
        path_end=[0.0, 0.6], stops=[(0.5 * a.duration, [1.5, 1.0])],
    )
    assert not bad.ok and "stop 0" in (bad.first_failure or "")


def test_concatenate_rejects_gaps_and_other_joints():
    """A gap at a junction or different joint names raise TrajectoryError naming the problem."""
    a = time_parameterize([[0, 0], [1, 0]], NAMES, VEL)
    b = time_parameterize([[1, 0.1], [0, 0]], NAMES, VEL)
    with pytest.raises(TrajectoryError, match="joint 'j1'"):
        concatenate_trajectories([a, b])
    c = time_parameterize([[1, 0], [0, 0]], ("x", "y"), VEL)
    with pytest.raises(TrajectoryError, match="expected j0, j1"):
        concatenate_trajectories([a, c])
    with pytest.raises(TrajectoryError):
        concatenate_trajectories([])


def test_peak_speeds_bound_the_sampled_speeds():
    """Closed-form peak speeds of Ruckig profiles bound dense samples, tightly, and ≤ the limits."""
    rng = np.random.default_rng(3)
    for _ in range(50):
        n = 3
        vmax = rng.uniform(0.3, 1.0, n)
        inp = ruckig.InputParameter(n)
        inp.current_position = rng.uniform(-1, 1, n).tolist()
        inp.target_position = rng.uniform(-1, 1, n).tolist()
        inp.current_velocity = (0.5 * vmax * rng.uniform(-1, 1, n)).tolist()
        inp.target_velocity = (0.5 * vmax * rng.uniform(-1, 1, n)).tolist()
        inp.max_velocity, inp.max_acceleration, inp.max_jerk = vmax.tolist(), [1.0] * n, [5.0] * n
        inp.synchronization = ruckig.Synchronization.Time
        traj = ruckig.Trajectory(n)
        assert ruckig.Ruckig(n).calculate(inp, traj) == ruckig.Result.Working
        peaks = _peak_speeds(traj, vmax)
        ts = np.linspace(0.0, traj.duration, 2001)
        sampled = np.abs(np.array([traj.at_time(float(t))[1] for t in ts])).max(axis=0)
        assert np.all(sampled <= peaks + 1e-12) and np.all(peaks <= vmax)
        assert np.all(peaks - sampled < 1e-3)


def test_demo_goal_legs_never_rest_between_goals_and_recheck_clean(tank_goals):
    """RRTConnect legs to the demo's goals: no rest at an interior waypoint; limits, endpoints and the
    other backend's collision check hold at 1 kHz."""
    seed_ompl(0)
    ctx = load_problem().context
    robot = ctx.robot
    other = cli_trajectory.other_backend_checker(ctx)
    acc, jerk, _ = cli_trajectory.trajectory_limits(robot)
    opts = TrajectoryOptions(max_acceleration=acc, max_jerk=jerk)
    start, corners = tank_goals["home"], 0
    for goal in (tank_goals["goals"][2], tank_goals["goals"][8]):  # the pipe and the block are in the way
        res = plan_with_ompl(ctx, start, goal, planner="rrtconnect", time_limit=5.0)
        assert res.solved and res.path is not None
        traj = time_parameterize(res.path, robot.joint_names, robot.velocity_limits, opts,
                                 position_limits=(robot.lower, robot.upper),
                                 state_valid=lambda q: not ctx.checker.in_collision(q))
        corners += len(traj.corners)
        assert traj.n_stops == 0, [c.describe() for c in traj.corners if not c.blended]
        _, _, vel, _ = traj.sample_uniform(1000.0)
        assert interior_rests(vel, robot.velocity_limits) == 0
        report = verify_trajectory(
            traj, velocity_limits=robot.velocity_limits, acceleration_limits=acc, jerk_limits=jerk,
            position_limits=(robot.lower, robot.upper), path_start=res.path[0], path_end=res.path[-1],
            state_valid=lambda q: not other.in_collision(q), rate_hz=1000.0,
        )
        assert report.ok and report.n_colliding_samples == 0, report.first_failure
        start = goal
    assert corners >= 2  # the legs turn: there was something to blend


def test_blends_are_checked_at_the_certified_motion_step(monkeypatch):
    """The CLI checks blends no coarser than the planner's certified motion step (the margins that
    certify planned motions then certify the blend between checked samples)."""
    problem = load_problem()
    ctx = problem.context
    seen: list[float] = []

    def record(leg, names, vmax, opts, **kwargs):
        seen.append(opts.check_resolution)
        return None

    monkeypatch.setattr(ahmp_trajectory, "time_parameterize", record)  # the CLI imports it when it runs
    cli_trajectory._parameterize(ctx, [np.stack([problem.home, problem.home])], TrajectoryOptions())
    assert seen and seen[0] <= ctx.motion_step + 1e-15
    assert ctx.motion_step < TrajectoryOptions().check_resolution  # the case that needs the clamp
