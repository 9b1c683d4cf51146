"""Cost of one MuJoCo execution (ahmp_ompl.sim.mujoco_uvms) of a 10 s trajectory on the gap scene:
wall time per execution and per simulated second, next to the disturbance model's cost of the
same trajectory, and the cost of a second trajectory from the same start with the same seed
(another planner's path of a leg under common random numbers), whose warm-up is restored from the
saved MuJoCo state instead of simulated again (interleaved, so the ratios survive machine load).

    PYTHONPATH=$PWD python scripts/bench_mujoco_cost.py [--runs N]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from ahmp_ompl.belief import Observation
from ahmp_ompl.resources import data_dir
from ahmp_ompl.sim import GOAL_TOLERANCE_M, DisturbanceSimulator, robot_under_test
from ahmp_ompl.sim.mujoco_uvms import Current, MujocoOptions, MujocoUVMS
from ahmp_ompl.space import load_problem


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--smoke", action="store_true", help="one execution of each engine (seconds)")
    args = ap.parse_args()
    if args.smoke:
        args.runs = 1
    scene = data_dir() / "scenes" / "gap.yaml"
    # every execution simulates its whole 18 s (a contact does not end it), so the cost is per
    # simulated second whatever the outcome
    sim = MujocoUVMS(data_dir() / "uvms.urdf", scene, options=MujocoOptions(stop_at_contact=False))
    ctx = load_problem(str(data_dir() / "uvms.urdf"), scene=str(scene)).context
    rut = robot_under_test(ctx)
    model = DisturbanceSimulator(rng=0)
    home = np.array([1.2, 3.1, 0.7, 0.4, 2.1])
    goal = np.array([1.0, 1.9, 1.2, 1.0, 1.0])
    t = np.arange(0.0, 10.0 + 1e-9, 0.02)
    s = np.clip(t / 9.0, 0.0, 1.0)
    q = home + (goal - home) * (s * s * (3 - 2 * s))[:, None]
    other = np.array([1.1, 2.5, 1.0, 0.8, 1.5])  # a second path from the same start
    q2 = home + (other - home) * (s * s * (3 - 2 * s))[:, None]
    names = list(ctx.robot.joint_names)
    mj, dm, warm = [], [], []
    for k in range(args.runs):
        t0 = time.perf_counter()
        sim.execute(t, q, names, current=Current(0.6, 45.0), visibility=0.6, seed=k)
        mj.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        sim.execute(t, q2, names, current=Current(0.6, 45.0), visibility=0.6, seed=k)
        warm.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        model.execute(t, q, Observation(current_speed=0.6, visibility=0.6), rut, GOAL_TOLERANCE_M)
        dm.append(time.perf_counter() - t0)
    simulated = sim.options.warmup_s + 10.0 + sim.options.settle_s
    print(f"load {os.getloadavg()[0]:.1f}; mujoco: median {np.median(mj):.3f} s per execution of a 10 s trajectory "
          f"({simulated:.0f} s simulated incl. warm-up and settling, {np.median(mj) / simulated * 1e3:.1f} ms per "
          f"simulated s); disturbance model: {np.median(dm):.3f} s; ratio {np.median(mj) / np.median(dm):.1f}x; "
          f"same start and seed, warm-up restored: {np.median(warm):.3f} s ({np.median(warm) / np.median(mj):.2f}x, "
          f"{sim.warmup_hits} of {args.runs} restored)")


if __name__ == "__main__":
    main()
