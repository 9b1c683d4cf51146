"""Tests of ahmp_ompl.trajectory: Ruckig time parameterization, verification, export and plots."""

from __future__ import annotations

import csv
import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import ruckig
from hypothesis import given, settings
from hypothesis import strategies as st

from ahmp_ompl.errors import (
    ConfigurationError,
    LimitsError,
    OptionsError,
    TrajectoryError,
)
from ahmp_ompl.trajectory import (
    Trajectory,
    TrajectoryOptions,
    plot_trajectories,
    shortcut_path,
    simplify_path,
    time_parameterize,
    verify_trajectory,
)
from ahmp_ompl.trajectory import segments as trj
from ahmp_ompl.trajectory.options import DEFAULT_ACCEL_TIME_S, DEFAULT_JERK_TIME_S, default_limits
from polylines import interior_rests, polyline_distance

NAMES = ("shoulder", "elbow", "wrist")
VEL = (1.0, 0.8, 1.5)


def corner_ball(path: np.ndarray, k: int, offset: float) -> tuple[np.ndarray, float]:
    """A ball on the inner side of corner ``k`` that does not touch the polyline."""
    u_in = path[k] - path[k - 1]
    u_out = path[k + 1] - path[k]
    inward = u_out / np.linalg.norm(u_out) - u_in / np.linalg.norm(u_in)
    norm = float(np.linalg.norm(inward))
    inward = inward / norm if norm > 1e-9 else np.eye(path.shape[1])[0]
    centre = path[k] + offset * inward
    radius = 0.8 * float(polyline_distance(centre[None, :], path)[0])
    return centre, radius


@st.composite
def problems(draw: st.DrawFn) -> dict[str, object]:
    """Random path (2-8 waypoints x 1-6 joints) with per-joint limits."""
    dof = draw(st.integers(1, 6))
    n = draw(st.integers(2, 8))
    # Paths come from a drawn seed (hypothesis explores seeds far better than 48 raw floats);
    # half of them turn gently, so that blending happens and can be rejected.
    gen = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    if draw(st.booleans()):
        path = gen.uniform(-1.5, 1.5, (n, dof))
        if draw(st.booleans()):  # duplicates and collinear points
            path[gen.integers(n)] = path[0]
            path[-1] = path[0] + 2.0 * (path[1] - path[0])
    else:
        base = gen.uniform(0.1, 0.5, dof) * gen.choice([-1.0, 1.0], dof)
        steps = base + draw(st.floats(0.05, 0.3)) * gen.uniform(-0.5, 0.5, (n - 1, dof))
        path = gen.uniform(-1.0, 1.0, dof) + np.vstack([np.zeros(dof), np.cumsum(steps, axis=0)])
    lim = lambda lo, hi: st.tuples(*[st.floats(lo, hi) for _ in range(dof)])  # noqa: E731
    return {
        "path": path,
        "names": [f"j{i}" for i in range(dof)],
        "vel": np.array(draw(lim(0.5, 3.0))),
        "acc": draw(lim(1.0, 8.0)),
        "jerk": draw(lim(5.0, 50.0)),
        "offset": draw(st.floats(0.02, 0.2)),
    }


@settings(max_examples=50, derandomize=True, deadline=None)
@given(problems())
def test_property_limits_endpoints_path_and_blend(problem: dict[str, object]) -> None:
    """Both modes stay within limits with exact endpoints; exact follows the path; blend is checked."""
    path = np.asarray(problem["path"])
    names = list(problem["names"])  # type: ignore[call-overload]
    vel = np.asarray(problem["vel"])
    acc, jerk = problem["acc"], problem["jerk"]
    scale = max(1.0, float(np.abs(path).max()))
    lower, upper = path.min(axis=0) - 0.05, path.max(axis=0) + 0.05

    centre, radius = np.zeros(len(names)), -1.0
    if len(path) >= 3 and len(names) >= 2:
        k = 1 + int(np.argmax(np.linalg.norm(path[2:] - path[:-2], axis=1)))
        if np.linalg.norm(path[k] - path[k - 1]) > 0 and np.linalg.norm(path[k + 1] - path[k]) > 0:
            centre, radius = corner_ball(path, k, float(problem["offset"]))  # type: ignore[arg-type]

    def outside(q: np.ndarray, pad: float) -> bool:
        diff = q - centre
        return math.sqrt(float(diff @ diff)) > radius + pad

    exact_opts = TrajectoryOptions(mode="exact", max_acceleration=acc, max_jerk=jerk)  # type: ignore[arg-type]
    blend_opts = TrajectoryOptions(mode="blend", max_acceleration=acc, max_jerk=jerk)  # type: ignore[arg-type]
    exact = time_parameterize(path, names, vel, exact_opts, position_limits=(lower, upper))
    res = blend_opts.check_resolution
    blend = time_parameterize(
        path,
        names,
        vel,
        blend_opts,
        position_limits=(lower, upper),
        state_valid=lambda q: outside(q, res),
    )
    for traj, sv in ((exact, None), (blend, lambda q: outside(q, 0.0))):
        report = verify_trajectory(
            traj,
            velocity_limits=vel,
            acceleration_limits=acc,  # type: ignore[arg-type]
            jerk_limits=jerk,  # type: ignore[arg-type]
            position_limits=(lower, upper),
            path_start=path[0],
            path_end=path[-1],
            state_valid=sv if radius > 0 else None,
        )
        assert report.ok, report.first_failure
        assert report.endpoint_error == 0.0
    _, pos, _, _ = exact.sample_uniform(1000.0)
    assert float(polyline_distance(pos, path).max()) < 1e-6 * scale
    assert blend.duration <= exact.duration * (1.0 + 1e-9)


def _always_valid(q: np.ndarray) -> bool:
    return True


def test_blend_tightens_or_stops_at_a_corner_ball() -> None:
    """A ball inside a corner that the blended curve cuts makes that corner's blend tighter or stop."""
    path = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.5], [3.0, 0.6], [4.0, 0.6]])
    names = ["a", "b"]
    opts = TrajectoryOptions(mode="blend", max_acceleration=1.0, max_jerk=5.0)
    free = time_parameterize(path, names, [1.0, 1.0], opts, state_valid=_always_valid)
    assert free.n_stops == 0 and [c.blended for c in free.corners] == [True, True, True]
    _, pos, _, _ = free.sample_uniform(1000.0)
    dist = polyline_distance(pos, path)
    centre = pos[int(np.argmax(dist))]
    radius = 0.5 * float(dist.max())
    k = int(np.argmin(np.linalg.norm(path[1:-1] - centre, axis=1)))  # the corner it sits in
    blocked = time_parameterize(
        path,
        names,
        [1.0, 1.0],
        opts,
        state_valid=lambda q: float(np.linalg.norm(q - centre)) > radius + opts.check_resolution,
    )
    exact = time_parameterize(path, names, [1.0, 1.0], replace(opts, mode="exact"))
    hit = blocked.corners[k]
    assert not hit.blended or hit.radius < free.corners[k].radius
    assert exact.duration >= blocked.duration >= free.duration
    report = verify_trajectory(
        blocked,
        velocity_limits=[1.0, 1.0],
        acceleration_limits=1.0,
        jerk_limits=5.0,
        path_start=path[0],
        path_end=path[-1],
        state_valid=lambda q: float(np.linalg.norm(q - centre)) > radius,
    )
    assert report.ok and report.n_colliding_samples == 0, report.first_failure


def test_refused_blends_say_why() -> None:
    """Corners whose every blend collides stop exactly, each with a reason; so do unchecked ones."""
    path = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.8], [3.0, 0.8]])
    names = ["a", "b"]
    opts = TrajectoryOptions(max_acceleration=1.0, max_jerk=5.0)  # the default mode: blend

    def on_path(q: np.ndarray) -> bool:  # a tunnel around the polyline, narrower than any blend
        return float(polyline_distance(q[None, :], path)[0]) < 1e-6

    tunnel = time_parameterize(path, names, [1.0, 1.0], opts, state_valid=on_path)
    exact = time_parameterize(path, names, [1.0, 1.0], replace(opts, mode="exact"))
    assert tunnel.n_stops == 2 and tunnel.duration == pytest.approx(exact.duration)
    for corner in tunnel.corners:
        assert not corner.blended and corner.reason is not None and "in collision" in corner.reason
        assert f"corner {corner.waypoint}" in corner.describe() and "stops" in corner.describe()
    unchecked = time_parameterize(path, names, [1.0, 1.0], opts)
    assert unchecked.n_stops == 2
    assert all("no state_valid" in (c.reason or "") for c in unchecked.corners)
    assert all(c.reason == "exact mode stops at every waypoint" for c in exact.corners)


def test_blend_passes_every_gentle_corner_within_the_deviation_bound() -> None:
    """A zig-zag of gentle corners: no interior stop, within blend_deviation, limits held at 1 kHz."""
    gen = np.random.default_rng(3)
    steps = np.array([0.6, 0.4, -0.3]) + 0.25 * gen.uniform(-1.0, 1.0, (8, 3))
    path = np.vstack([np.zeros(3), np.cumsum(steps, axis=0)])
    opts = TrajectoryOptions(blend_deviation=0.05)
    traj = time_parameterize(path, NAMES, VEL, opts, state_valid=_always_valid)
    exact = time_parameterize(path, NAMES, VEL, replace(opts, mode="exact"))
    acc, jerk = default_limits(VEL, opts, NAMES)
    report = verify_trajectory(traj, velocity_limits=VEL, acceleration_limits=acc, jerk_limits=jerk,
                               path_start=path[0], path_end=path[-1])
    assert report.ok, report.first_failure
    assert traj.n_stops == 0 and len(traj.corners) == len(path) - 2
    times, pos, vel, _ = traj.sample_uniform(1000.0)
    assert interior_rests(vel, np.asarray(VEL)) == 0
    assert float(polyline_distance(pos, path).max()) <= opts.blend_deviation * (1 + 1e-6)
    assert traj.duration < 0.9 * exact.duration


def test_default_limits_come_from_the_velocity_limits() -> None:
    """Without acceleration/jerk limits a Panda-like arm reaches its velocity limit on a long motion."""
    names = [f"panda_joint{i}" for i in range(1, 8)]
    vel = np.array([2.175] * 4 + [2.61] * 3)
    path = np.zeros((2, 7))
    path[1, 0] = 2.0
    traj = time_parameterize(path, names, vel)
    acc, jerk = default_limits(vel, TrajectoryOptions(), names)
    assert np.allclose(acc, vel / DEFAULT_ACCEL_TIME_S) and np.allclose(jerk, acc / DEFAULT_JERK_TIME_S)
    report = verify_trajectory(traj, velocity_limits=vel, acceleration_limits=acc, jerk_limits=jerk,
                               path_start=path[0], path_end=path[-1])
    assert report.ok, report.first_failure
    assert report.max_velocity_ratio > 0.99


def test_exact_segment_stays_straight_where_plain_phase_sync_bends() -> None:
    """Limits binding on different joints make Ruckig's Phase sync bend; ours stays straight."""
    q0, q1 = np.zeros(2), np.array([1.0, 0.5])
    vmax, amax, jmax = np.array([1.0, 100.0]), np.array([100.0, 0.6]), np.array([1000.0, 5.0])
    inp = ruckig.InputParameter(2)
    inp.current_position, inp.target_position = q0.tolist(), q1.tolist()
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = (
        vmax.tolist(),
        amax.tolist(),
        jmax.tolist(),
    )
    inp.synchronization = ruckig.Synchronization.Phase
    plain = ruckig.Trajectory(2)
    ruckig.Ruckig(2).calculate(inp, plain)
    assert trj._line_deviation(plain, q0, q1) > 1e-3
    ours = trj._exact_segment(0, q0, q1, vmax, amax, jmax, ["a", "b"])
    assert trj._line_deviation(ours, q0, q1) < 1e-12


@pytest.mark.parametrize(
    ("limits", "joint"),
    [
        ((1.0, 0.0, 1.0), "elbow"),
        ((1.0, 1.0, -2.0), "wrist"),
        ((math.nan, 1.0, 1.0), "shoulder"),
        ((1.0, math.inf, 1.0), "elbow"),
        ((1.0, None, 1.0), "elbow"),
        ((1.0, 1.0), "wrist"),
        ({"shoulder": 1.0, "wrist": 1.0}, "elbow"),
        (None, "shoulder"),
    ],
)
def test_bad_velocity_limits_raise_limits_error_naming_the_joint(
    limits: object, joint: str
) -> None:
    """Zero, negative, NaN, inf, missing or short velocity limits raise LimitsError with the joint."""
    path = np.zeros((2, 3))
    path[1] = 0.5
    with pytest.raises(LimitsError, match=joint):
        time_parameterize(path, NAMES, limits)  # type: ignore[arg-type]


def test_bad_option_limits_raise() -> None:
    """Bad acceleration/jerk options and per-joint tuples of the wrong length are rejected."""
    with pytest.raises(LimitsError):
        TrajectoryOptions(max_acceleration=0.0)
    with pytest.raises(LimitsError):
        TrajectoryOptions(max_jerk=(1.0, math.nan))
    with pytest.raises(OptionsError, match="velocity_scale"):
        TrajectoryOptions(velocity_scale=1.5)
    with pytest.raises(OptionsError, match="mode"):
        TrajectoryOptions(mode="fast")  # type: ignore[arg-type]
    with pytest.raises(LimitsError, match="wrist"):
        time_parameterize(
            np.ones((2, 3)), NAMES, VEL, TrajectoryOptions(max_acceleration=(1.0, 2.0))
        )
    with pytest.raises(LimitsError, match="elbow"):
        time_parameterize(np.ones((2, 3)), NAMES, VEL, position_limits=([0, 2, 0], [1, 1, 1]))


def test_bad_paths_raise_configuration_error() -> None:
    """A path of the wrong width, with NaN, or outside the position limits is rejected."""
    with pytest.raises(ConfigurationError, match="shape"):
        time_parameterize(np.zeros((3, 2)), NAMES, VEL)
    with pytest.raises(ConfigurationError, match="not finite"):
        time_parameterize(np.array([[0, 0, 0], [0, math.nan, 0]]), NAMES, VEL)
    with pytest.raises(ConfigurationError, match="wrist"):
        time_parameterize([[0, 0, 0], [0, 0, 2]], NAMES, VEL, position_limits=([-1] * 3, [1] * 3))


def test_ruckig_failure_becomes_trajectory_error_naming_segment_and_joint() -> None:
    """A Ruckig error is turned into a TrajectoryError with the segment index and joint name."""
    zero = np.zeros(3)
    problem = trj._SegmentProblem(
        zero,
        np.ones(3),
        zero,
        zero,
        np.array([1.0, 0.0, 1.0]),
        np.ones(3),
        np.ones(3),
        ruckig.Synchronization.Time,
    )
    with pytest.raises(TrajectoryError, match=r"segment 4 \(joint 'elbow'\)"):
        trj._solve(problem, 4, NAMES)


def test_simplify_drops_duplicates_and_collinear_but_keeps_reversals() -> None:
    """Duplicate and collinear interior points go; endpoints and direction reversals stay."""
    path = np.array([[0, 0], [0, 0], [0.5, 0], [1, 0], [1, 0], [0.5, 0], [0.5, 1], [0.5, 1]], float)
    out = simplify_path(path, 1e-9)
    np.testing.assert_array_equal(out, [[0, 0], [1, 0], [0.5, 0], [0.5, 1]])
    np.testing.assert_array_equal(simplify_path(path[:2], 1e-9), path[:2])


def test_shortcut_path_is_seeded_and_keeps_endpoints() -> None:
    """Shortcutting with an always-valid motion leaves the endpoints; same seed, same result."""
    path = np.cumsum(np.random.default_rng(3).normal(size=(12, 2)), axis=0)
    assert len(shortcut_path(path, lambda a, b: True, rng=1, iterations=50)) == 2
    picky = lambda a, b: float(np.linalg.norm(a - b)) < 2.5  # noqa: E731
    one, two = (shortcut_path(path, picky, rng=7, iterations=30) for _ in range(2))
    np.testing.assert_array_equal(one, two)
    np.testing.assert_array_equal(one[[0, -1]], path[[0, -1]])


def test_sampling_is_exact_at_ends_and_degenerate_paths_are_static() -> None:
    """sample(0)/sample(T) return the waypoints at rest; a one-point path has zero duration."""
    path = np.array([[0.1, 0.2, 0.3], [0.5, -0.4, 0.9], [1.0, 0.0, 0.2]])
    traj = time_parameterize(path, NAMES, VEL)
    for t, q in ((0.0, path[0]), (traj.duration, path[-1]), (traj.duration + 1.0, path[-1])):
        pos, vel, acc = traj.sample(t)
        np.testing.assert_array_equal(pos, q)
        assert not vel.any() and not acc.any()
    times, *_ = traj.sample_uniform(100.0)
    assert times[0] == 0.0 and times[-1] == traj.duration and np.all(np.diff(times) > 0)
    static = time_parameterize([path[0], path[0]], NAMES, VEL)
    assert static.duration == 0.0 and static.segments == ()
    np.testing.assert_array_equal(static.sample(0.5)[0], path[0])


def test_json_and_csv_export_round_trip(tmp_path: Path) -> None:
    """JSON has the JointTrajectory shape and CSV the documented header, both at the given rate."""
    path = np.array([[0.0, 0.0, 0.0], [0.4, 0.2, -0.3], [0.1, 0.5, 0.2]])
    traj = time_parameterize(path, NAMES, VEL, TrajectoryOptions(mode="blend"))
    times, pos, vel, acc = traj.sample_uniform(50.0)
    data = json.loads(traj.save_json(tmp_path / "t.json", 50.0, frame_id="base").read_text())
    assert data["header"] == {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": "base"}
    assert data["joint_names"] == list(NAMES)
    assert len(data["points"]) == len(times)
    last = data["points"][-1]["time_from_start"]
    assert set(last) == {"sec", "nanosec"} and all(isinstance(v, int) for v in last.values())
    assert last["sec"] + last["nanosec"] * 1e-9 == pytest.approx(traj.duration, abs=1e-9)
    np.testing.assert_allclose([p["positions"] for p in data["points"]], pos)
    np.testing.assert_allclose([p["velocities"] for p in data["points"]], vel)
    np.testing.assert_allclose([p["accelerations"] for p in data["points"]], acc)
    with traj.save_csv(tmp_path / "t.csv", 50.0).open() as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["time"] + [f"{k}_{j}" for k in ("pos", "vel", "acc") for j in NAMES]
    table = np.array(rows[1:], dtype=float)
    assert table.shape == (len(times), 1 + 3 * len(NAMES))
    np.testing.assert_array_equal(table[:, 1:4], pos)


def test_plot_writes_png(tmp_path: Path) -> None:
    """plot_trajectories overlays several trajectories and writes a PNG file."""
    path = np.array([[0.0, 0.0, 0.0], [0.4, 0.2, -0.3], [0.8, 0.5, 0.2]])
    trajs: dict[str, Trajectory] = {
        "exact": time_parameterize(path, NAMES, VEL),
        "blend": time_parameterize(path, NAMES, VEL, TrajectoryOptions(mode="blend")),
    }
    out = plot_trajectories(trajs, tmp_path / "joints.png", rate_hz=50.0)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_figure_has_acceleration_panels_limits_and_goal_markers() -> None:
    """Three panels per joint (position, velocity, acceleration); limits as dashed lines at the
    given values; each goal a marker at its time and value, with a line at its time."""
    from ahmp_ompl.trajectory import PlotMarkers, trajectory_figure

    legs = [np.array([[0.0, 0.0, 0.0], [0.4, 0.2, -0.3]]), np.array([[0.4, 0.2, -0.3], [0.8, 0.5, 0.2]])]
    parts = [time_parameterize(leg, NAMES, VEL) for leg in legs]
    from ahmp_ompl.trajectory import concatenate_trajectories

    traj = concatenate_trajectories(parts)
    stops = [parts[0].duration, traj.duration]
    lower, upper = np.array([-1.0, -2.0, -3.0]), np.array([1.0, 2.0, np.inf])
    markers = PlotMarkers(position_limits=(lower, upper), velocity_limits=VEL, acceleration_limits=1.0,
                          goals=[(stops[0], legs[0][-1]), (stops[1], legs[1][-1])], units=["rad", "m", "rad"])
    fig = trajectory_figure({"t": traj}, markers=markers)
    axes = np.array(fig.axes).reshape(len(NAMES), 3)
    assert [ax.get_title() for ax in axes[0]] == ["Joint positions", "Joint velocities", "Joint accelerations"]
    assert axes[1, 0].get_ylabel() == "elbow\n[m]" and axes[1, 2].get_ylabel() == "[m/s²]"

    def hlines(ax):  # y values of the horizontal dashed lines
        return sorted(ln.get_ydata()[0] for ln in ax.get_lines() if ln.get_linestyle() == "--")

    for j in range(len(NAMES)):
        finite = [y for y in (lower[j], upper[j]) if np.isfinite(y)]
        assert hlines(axes[j, 0]) == pytest.approx(sorted(finite))
        assert hlines(axes[j, 1]) == pytest.approx([-VEL[j], VEL[j]])
        assert hlines(axes[j, 2]) == pytest.approx([-1.0, 1.0])
        dots = [ln for ln in axes[j, 0].get_lines() if ln.get_marker() == "o"]
        got = [(float(d.get_xdata()[0]), float(d.get_ydata()[0])) for d in dots]
        want = [(stops[0], legs[0][-1][j]), (stops[1], legs[1][-1][j])]
        np.testing.assert_allclose(got, want)
        vlines = [ln for ln in axes[j, 2].get_lines() if ln.get_linestyle() == ":"]
        assert sorted(float(ln.get_xdata()[0]) for ln in vlines) == pytest.approx(stops)
    # The acceleration panel holds the trajectory's acceleration curve.
    curve = axes[0, 2].get_lines()[0]
    _, _, _, acc = traj.sample_uniform(100.0)
    np.testing.assert_allclose(curve.get_ydata(), acc[:, 0])
