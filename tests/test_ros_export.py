"""ROS 2 output: the JointTrajectory dict mirrors the message, its waypoints reproduce the
trajectory under a controller's quintic interpolation, and ``ahmp plan --rosbag`` writes a bag
that the ``rosbags`` reader reads back with the trajectory's positions, velocities and times."""

from __future__ import annotations

import builtins
import json

import numpy as np
import pytest

from ahmp_ompl.cli import run
from ahmp_ompl.errors import InputError
from ahmp_ompl.trajectory import (
    TrajectoryOptions,
    message_arrays,
    quintic_interpolation,
    read_rosbag,
    time_parameterize,
    write_rosbag,
)
from ahmp_ompl.trajectory import ros as ros_module

NAMES = ("a", "b", "c")
VEL = (1.0, 0.8, 1.5)
#: A smooth path whose interior corners blend (pass-through velocities).
SMOOTH = np.array([[0, 0, 0], [0.5, 0.3, 0.1], [1.0, 0.5, 0.3], [1.4, 0.9, 0.4], [1.9, 1.0, 0.8]], dtype=float)
#: Position error allowed between the exported points and the trajectory: times are rounded to
#: 1 ns, so a joint moving at 1.5 rad/s is off by < 1e-9 rad.
NS_TOL = 2e-9


def _dense(traj):
    ts = np.linspace(0.0, traj.duration, 4001)
    return ts, traj.sample_times(ts)[0]


@pytest.mark.parametrize("mode", ["exact", "blend"])
def test_waypoints_reproduce_the_trajectory_under_quintic_interpolation(mode):
    """Waypoints (segment ends + Ruckig phase boundaries): a quintic spline through them is the
    trajectory; segment ends alone would leave it on blended segments."""
    traj = time_parameterize(SMOOTH, NAMES, VEL, TrajectoryOptions(mode=mode), state_valid=lambda q: True)
    if mode == "blend":
        assert "blend" in traj.mode_used
    doc = traj.to_joint_trajectory_dict()
    times, pos, vel, acc = message_arrays(doc)
    assert times[0] == 0.0 and np.all(np.diff(times) > 0) and times[-1] == pytest.approx(traj.duration, abs=1e-9)
    ends = [0.0, *(s.end_time for s in traj.segments)]
    assert all(np.min(np.abs(times - t)) < 1e-9 for t in ends)  # every segment end is a point
    assert len(times) < len(traj.uniform_times(100.0)) / 2  # far fewer than 100 Hz samples
    ts, truth = _dense(traj)
    assert np.abs(quintic_interpolation(doc, ts) - truth).max() < 1e-8
    if mode == "blend":
        keep = [i for i, t in enumerate(times) if np.min(np.abs(np.asarray(ends) - t)) < 1e-9]
        only_ends = {"points": [doc["points"][i] for i in keep]}
        assert np.abs(quintic_interpolation(only_ends, ts) - truth).max() > 1e-3


def test_rate_gives_uniform_points():
    """With a rate the points are uniform samples, the last one at the exact final time."""
    traj = time_parameterize(SMOOTH, NAMES, VEL)
    times, pos, _, _ = message_arrays(traj.to_joint_trajectory_dict(20.0))
    np.testing.assert_allclose(np.diff(times[:-1]), 0.05, atol=1e-9)
    np.testing.assert_allclose(pos[-1], SMOOTH[-1], atol=1e-12)


def test_bag_round_trip_through_the_rosbags_reader(tmp_path):
    """write_rosbag -> rosbags Reader: one JointTrajectory on /joint_trajectory, equal to the dict."""
    pytest.importorskip("rosbags")
    from rosbags.rosbag2 import Reader

    traj = time_parameterize(SMOOTH, NAMES, VEL, TrajectoryOptions(mode="blend"), state_valid=lambda q: True)
    doc = traj.to_joint_trajectory_dict(frame_id="base_link")
    bag = write_rosbag(tmp_path / "bag", doc, timestamp_ns=123)
    with Reader(bag) as reader:
        assert reader.message_count == 1
        assert [(c.topic, c.msgtype) for c in reader.connections] == [
            ("/joint_trajectory", "trajectory_msgs/msg/JointTrajectory")
        ]
        assert [t for _, t, _ in reader.messages()] == [123]
    (back,) = read_rosbag(bag)
    assert back == json.loads(json.dumps(doc))
    with pytest.raises(InputError, match="exists"):
        write_rosbag(bag, doc)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bag"]  # no temporary left behind


def test_plan_rosbag_matches_the_trajectory(tmp_path, tank_goals, capsys):
    """`ahmp plan --rosbag`: the bag's message is the JSON file's, its points lie on the verified
    trajectory (positions, velocities, times), and it starts and ends at the plan's ends."""
    pytest.importorskip("rosbags")
    bag, js = tmp_path / "plan_bag", tmp_path / "t.json"
    goal = ",".join(f"{x:.6g}" for x in tank_goals["goals"][2])
    code = run(["plan", "--goal", goal, "--mode", "blend", "--trajectory", str(js), "--rosbag", str(bag),
                "--seed", "0", "--json", str(tmp_path / "out.json")])
    assert code == 0, capsys.readouterr()
    out = json.loads((tmp_path / "out.json").read_text())
    (msg,) = read_rosbag(bag)
    assert msg == json.loads(js.read_text())
    assert msg["header"]["frame_id"] and msg["joint_names"] == out["joint_names"]
    times, pos, vel, _ = message_arrays(msg)
    assert out["trajectory"]["points"] == len(times) and out["trajectory"]["rosbag"] == str(bag)
    assert times[-1] == pytest.approx(out["trajectory"]["duration_s"], abs=1e-9)
    path = np.array(out["path"])
    np.testing.assert_allclose(pos[0], path[0], atol=1e-9)
    np.testing.assert_allclose(pos[-1], path[-1], atol=1e-9)
    # Re-parameterize the planned path the same way: the bag holds that trajectory's states.
    from ahmp_ompl.space import load_problem

    # as the CLI does: a blend is kept only where its states are collision-free (state_valid), so
    # without the checker a path whose blend grazes an obstacle would be parameterized differently
    ctx = load_problem().context
    robot = ctx.robot
    traj = time_parameterize(path, robot.joint_names, robot.velocity_limits, TrajectoryOptions(mode="blend"),
                             position_limits=(robot.lower, robot.upper),
                             state_valid=lambda q: not ctx.checker.in_collision(q))
    p_ref, v_ref, _ = traj.sample_times(times)
    assert np.abs(pos - p_ref).max() < 1e-6 and np.abs(vel - v_ref).max() < 1e-6
    assert "bag " + str(bag) in capsys.readouterr().out


def test_rosbag_without_rosbags_says_how_to_install(tmp_path, tank_goals, monkeypatch, capsys):
    """Without the rosbags package --rosbag is refused before planning: exit 2, install hint."""
    monkeypatch.setattr(ros_module.importlib.util, "find_spec", lambda name: None)
    real_import = builtins.__import__

    def no_rosbags(name, *args, **kwargs):
        if name.startswith("rosbags"):
            raise ImportError(name)
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_rosbags)
    goal = ",".join(f"{x:.6g}" for x in tank_goals["goals"][0])
    code = run(["plan", "--goal", goal, "--rosbag", str(tmp_path / "b"), "--seed", "0"])
    err = capsys.readouterr().err
    assert code == 2 and "pip install 'ahmp_ompl[ros]'" in err and not (tmp_path / "b").exists()


def test_rosbag_refuses_an_existing_folder(tmp_path, tank_goals, capsys):
    """An existing --rosbag folder is refused before planning (exit 2), and left as it was."""
    (tmp_path / "b").mkdir()
    goal = ",".join(f"{x:.6g}" for x in tank_goals["goals"][0])
    code = run(["plan", "--goal", goal, "--rosbag", str(tmp_path / "b"), "--seed", "0"])
    assert code == 2 and "exists" in capsys.readouterr().err and (tmp_path / "b").is_dir()
