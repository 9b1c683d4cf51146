"""Tests of ahmp_ompl.sim: the floating-base disturbance model and the simulator (synthetic robots:
a point tool on a base that the current pushes around)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ahmp_ompl.belief import Observation
from ahmp_ompl.errors import InputError, OptionsError
from ahmp_ompl.sim import (
    GOAL_TOLERANCE_M,
    DisturbanceOptions,
    DisturbanceSimulator,
    ExecutionOptions,
    RobotUnderTest,
    base_transform,
)

WALL_Y = 0.5  # synthetic obstacle: the tool collides when it is at y >= WALL_Y


def _tool(q: np.ndarray) -> np.ndarray:
    """A point tool at (q[1], q[2], q[0]): joint 0 is the vehicle's heave (prismatic), 1 and 2 arm."""
    return np.array([q[1], q[2], q[0]])


def _robot(wall_y: float = WALL_Y) -> RobotUnderTest:
    def collides(q: np.ndarray, base: np.ndarray) -> bool:
        p = base[:3, :3] @ _tool(q) + base[:3, 3]
        return bool(p[1] >= wall_y)

    return RobotUnderTest(collides=collides, tool_position=_tool, arm_mask=np.array([False, True, True]))


def _path(gap: float, duration: float = 6.0, rate: float = 50.0) -> tuple[np.ndarray, np.ndarray]:
    """A motion along x at ``gap`` m from the wall (y = WALL_Y - gap), heave fixed at 1 m."""
    times = np.arange(0.0, duration + 1e-9, 1.0 / rate)
    q = np.zeros((times.size, 3))
    q[:, 0] = 1.0
    q[:, 1] = np.linspace(0.0, 0.4, times.size)
    q[:, 2] = WALL_Y - gap
    return times, q


def _rate(gap: float, obs: Observation, runs: int = 200, seed: int = 0) -> float:
    times, q = _path(gap)
    sim = DisturbanceSimulator()
    robot = _robot()
    wins = sum(sim.execute(times, q, obs, robot, GOAL_TOLERANCE_M, rng=np.random.default_rng([seed, k])).success
               for k in range(runs))
    return wins / runs


def test_station_keeping_error_matches_a_bluerov2_heavy():
    """Horizontal RMS error: a few cm in still water, 0.1-0.3 m in 0.5-1 m/s currents."""
    opts = DisturbanceOptions()
    assert 0.01 < opts.horizontal_rms(Observation(0.0)) < 0.04
    assert 0.08 < opts.horizontal_rms(Observation(0.5)) < 0.12
    assert 0.25 < opts.horizontal_rms(Observation(1.0)) < 0.35


def test_error_amplitude_grows_with_current_turbidity_and_reading():
    """Every base axis's std grows with the current; x, y and yaw with turbidity; all but yaw with
    the station-keeping reading; depth is not affected by visibility (pressure sensor)."""
    opts = DisturbanceOptions()
    calm = opts.base_sigma(Observation(0.1))
    assert np.all(opts.base_sigma(Observation(0.6)) > calm)
    murky = opts.base_sigma(Observation(0.1, visibility=0.2))
    assert np.all(murky[[0, 1, 3]] > calm[[0, 1, 3]]) and murky[2] == pytest.approx(calm[2])
    reading = opts.base_sigma(Observation(0.1, station_keeping_error=0.2))
    assert np.all(reading[:3] > calm[:3]) and reading[3] == pytest.approx(calm[3])
    assert opts.arm_sigma(Observation(0.6)) > opts.arm_sigma(Observation(0.1))


def test_base_error_has_the_stationary_spread():
    """Over many long runs the base error's per-axis std matches the stated stationary std (the
    exact OU transition and a stationary start)."""
    obs = Observation(0.6)
    sim = DisturbanceSimulator(rng=11)
    times = np.arange(0.0, 40.0, 0.1)
    samples = np.concatenate([sim.errors(times, 2, obs)[0][::50] for _ in range(300)])
    np.testing.assert_allclose(samples.std(axis=0), DisturbanceOptions().base_sigma(obs), rtol=0.08)


def test_tight_path_fails_in_a_current_and_wide_one_does_not():
    """5 cm from the wall a motion mostly succeeds in calm water (a few cm of station-keeping
    error) and mostly fails at 0.6 m/s; 30 cm away it succeeds at 0.6 m/s too."""
    assert _rate(0.05, Observation(0.05)) > 0.9
    assert _rate(0.05, Observation(0.6)) < 0.3
    assert _rate(0.30, Observation(0.6)) > 0.85


def test_common_random_numbers_pair_two_paths():
    """Equally seeded streams give the same disturbance over the common duration, so a path
    nearer the wall succeeds only in trials where the farther one does."""
    times_a, far = _path(0.08)
    _, near = _path(0.03)
    obs = Observation(0.4)
    sim, robot = DisturbanceSimulator(), _robot()

    def outcomes(q: np.ndarray) -> list[bool]:
        return [sim.execute(times_a, q, obs, robot, 10.0, rng=np.random.default_rng([3, k])).success
                for k in range(60)]

    a, b, c = outcomes(far), outcomes(far), outcomes(near)
    assert a == b
    assert all(x or not y for x, y in zip(a, c, strict=True))
    assert sum(c) < sum(a)
    short = sim.errors(times_a[:100], 2, obs, np.random.default_rng(1))[0]
    full = sim.errors(times_a, 2, obs, np.random.default_rng(1))[0]
    np.testing.assert_array_equal(short, full[:100])


def test_the_base_moves_even_when_only_heave_and_arm_are_planned():
    """The wall is beside the tool in y, a direction no planned joint moves: only the base's
    sideways error can make the tool touch it."""
    times, q = _path(0.02)
    out = DisturbanceSimulator().execute(times, q, Observation(1.0), _robot(), 10.0, rng=np.random.default_rng(5))
    assert out.collided and out.first_collision_time is not None and out.max_base_offset > 0.02


def test_goal_tolerance_counts_the_base_error():
    """Without obstacles, a tight tool tolerance fails in a strong current and holds in calm water."""
    times, q = _path(0.0)
    free = _robot(wall_y=math.inf)
    sim = DisturbanceSimulator()

    def rate(current: float) -> float:
        return float(np.mean([sim.execute(times, q, Observation(current), free, 0.05,
                                          rng=np.random.default_rng([7, k])).success for k in range(100)]))

    assert rate(0.05) > 0.95 and rate(1.0) < 0.2


def test_yaw_rotates_about_the_vertical_axis():
    """base_transform translates and yaws about z."""
    m = base_transform(np.array([0.1, -0.2, 0.3, math.pi / 2]))
    np.testing.assert_allclose(m[:3, :3] @ [1.0, 0.0, 0.0] + m[:3, 3], [0.1, 0.8, 0.3], atol=1e-12)


def test_options_and_inputs_are_validated():
    """Options and executions refuse bad values with the field named."""
    with pytest.raises(OptionsError, match="base_time_constant"):
        DisturbanceOptions(base_time_constant=(2.0, 2.0, 0.0, 2.0))
    with pytest.raises(OptionsError, match="one value per base axis"):
        DisturbanceOptions(base_current_gain=(0.2, 0.2))  # type: ignore[arg-type]
    with pytest.raises(OptionsError, match="arm_settle_factor"):
        DisturbanceOptions(arm_settle_factor=1.5)
    with pytest.raises(OptionsError, match="collision_stride"):
        DisturbanceOptions(collision_stride=0)
    with pytest.raises(OptionsError, match="goal_tolerance"):
        ExecutionOptions(goal_tolerance=0.0)
    times, q = _path(0.1)
    sim = DisturbanceSimulator(rng=0)
    with pytest.raises(InputError, match="strictly increasing"):
        sim.execute(times[::-1], q, Observation(), _robot(), 0.1)
    with pytest.raises(InputError, match="goal_tolerance"):
        sim.execute(times, q, Observation(), _robot(), 0.0)
    with pytest.raises(InputError, match="arm_mask"):
        sim.execute(times, q[:, :2], Observation(), _robot(), 0.1)


def test_simulator_lives_in_sim_and_the_package_root():
    """The simulator lives in ahmp_ompl.sim (above the network: it takes an Observation); the
    package root re-exports it, the network module does not (no import cycle)."""
    import ahmp_ompl
    import ahmp_ompl.belief as belief
    from ahmp_ompl.sim import disturbance

    assert DisturbanceSimulator.__module__ == "ahmp_ompl.sim.disturbance"
    assert ahmp_ompl.DisturbanceSimulator is disturbance.DisturbanceSimulator
    assert not hasattr(belief, "DisturbanceSimulator")
