"""Cost of one MuJoCo execution (ahmp_ompl.sim.mujoco_uvms) of a 10 s trajectory on the gap scene:
wall time per execution and per simulated second, next to the disturbance model's cost of the
same trajectory, and the cost of a second trajectory from the same start with the same seed
(another planner's path of a leg under common random numbers), whose warm-up is restored from the
saved MuJoCo state instead of simulated again (interleaved, so the ratios survive machine load).

``--protocol LEGS`` measures the cost of the ``bn-mujoco`` protocol instead, to size it: one
training scene's task, then the test task (every planner, level, curve and learning point) run on
LEGS legs of a VALIDATION scene (never a test scene), timed in CPU seconds; it prints the CPU
per leg, the executions simulated per leg, and the wall time the named config would take with
``--jobs 2`` at that cost (CPU seconds over two cores: machine load stretches it).

    PYTHONPATH=$PWD python scripts/bench_mujoco_cost.py [--runs N]
    PYTHONPATH=$PWD python scripts/bench_mujoco_cost.py --protocol 4 [--config bn-mujoco]

``--agreement TIMESTEP`` checks a cheaper physics step before it may be used: on the legs of the
training and validation scenes (never a test scene), the PRM path of every leg executed at the
strongest current with the config's seeds at the current time step, at TIMESTEP, and at the
next finer step (one physics step more per control step: the noise floor, how often an outcome
flips for a change of the numerics that should not matter); it prints the agreement rates, the success rates and the CPU ratio.

    PYTHONPATH=$PWD python scripts/bench_mujoco_cost.py --agreement 0.01 [--legs 6 --seeds 6]
"""

from __future__ import annotations

import argparse
import logging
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
    ap.add_argument("--protocol", type=int, default=0, metavar="LEGS",
                    help="cost of the bn-mujoco protocol per test leg, measured on LEGS legs of a validation scene")
    ap.add_argument("--config", default="bn-mujoco", help="the config --protocol sizes (default bn-mujoco)")
    ap.add_argument("--agreement", type=float, default=0.0, metavar="TIMESTEP",
                    help="outcome agreement of a cheaper physics step on the training and validation scenes")
    ap.add_argument("--legs", type=int, default=6, help="--agreement: legs per scene")
    ap.add_argument("--seeds", type=int, default=6, help="--agreement: executions per leg")
    args = ap.parse_args()
    if args.smoke:
        args.runs = 1
    if args.agreement > 0 or args.protocol > 0:
        from ahmp_ompl.bench.executors import prepare_worker

        prepare_worker(logging.WARNING)  # no nanobind leak screen about OMPL objects at exit
    if args.agreement > 0:
        agreement(args.config, args.agreement, args.legs, args.seeds)
        return
    if args.protocol > 0:
        protocol_cost(args.config, args.protocol)
        return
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


def protocol_cost(config: str, legs: int) -> None:
    """CPU cost of the protocol's tasks, measured on a training and a validation scene, and the
    wall time of ``config`` with two processes at that cost."""
    from dataclasses import replace

    from ahmp_ompl.bench.bn_mujoco import _load_scene, get_bn_mujoco_config, test_task, train_task

    cfg = get_bn_mujoco_config(config)
    c0 = time.process_time()
    data, _ = train_task(cfg, 0, cfg.split_scenes("train")[0])
    c_train = time.process_time() - c0
    scene = cfg.split_scenes("validation")[0]  # a validation scene in the test task's place
    c0 = time.process_time()
    _load_scene(scene, cfg, 0, cfg.test_legs)
    c_load = time.process_time() - c0
    pilot = replace(cfg, test_legs=legs, test_chunks=1)
    c0 = time.process_time()
    out = test_task(pilot, 0, scene, data, cfg.penalty_weights[0])
    c_test = time.process_time() - c0
    per_leg = (c_test - c_load) / legs
    n_val = cfg.validation_legs * len(cfg.penalty_weights) * cfg.validation_executions
    c_val = c_load + n_val * (per_leg / max(1, out["simulated"] / legs))  # validation: one path per weight, at most
    n_test_tasks = len(cfg.split_scenes("test")) * cfg.test_chunks
    total = (len(cfg.split_scenes("train")) * c_train + len(cfg.split_scenes("validation")) * c_val
             + n_test_tasks * c_load + len(cfg.split_scenes("test")) * cfg.test_legs * per_leg)
    print(f"load {os.getloadavg()[0]:.1f}; {config}: training task {c_train:.0f} CPU s ({len(data)} outcomes); "
          f"roadmap + legs of a scene {c_load:.0f} CPU s; test task on {legs} legs of {scene} (validation): "
          f"{per_leg:.1f} CPU s per leg, {out['simulated'] / legs:.1f} executions simulated per leg "
          f"({per_leg / max(1, out['simulated'] / legs):.2f} CPU s each); the config's "
          f"{len(cfg.split_scenes('test')) * cfg.test_legs} test legs x {cfg.executions} executions: "
          f"~{total:.0f} CPU s, ~{total / 2 / 60:.0f} min wall with --jobs 2 on an idle machine")


def agreement(config: str, timestep: float, legs: int, seeds: int) -> None:
    """Outcomes at the current time step, at ``timestep`` and at the next finer step, per
    execution of the PRM paths of training and validation legs at the strongest current."""
    from dataclasses import replace

    from ahmp_ompl.bench.bn_mujoco import _conditions, _load_scene, get_bn_mujoco_config
    from ahmp_ompl.bench.problem import make_ablation
    from ahmp_ompl.sim import sample_path

    cfg = get_bn_mujoco_config(config)
    level = len(cfg.levels) - 1
    outcomes: dict[str, list[bool]] = {"base": [], "mid": [], "new": []}
    cpu = {"base": 0.0, "mid": 0.0, "new": 0.0}
    for name in (*cfg.split_scenes("train"), *cfg.split_scenes("validation")):
        sc = _load_scene(name, cfg, 0, legs)
        base_opts = sc.sim.options
        mid = 1.0 / (base_opts.control_rate_hz * (base_opts.substeps + 1))  # one substep more than now
        sims = {"base": sc.sim}
        for tag, dt in (("mid", mid), ("new", timestep)):
            sims[tag] = MujocoUVMS(sc.problem.ctx.robot.urdf_path, data_dir() / "scenes" / f"{name}.yaml",
                                   options=replace(base_opts, timestep=dt))
        prm = make_ablation(sc.problem.ctx, sc.problem.shared, sc.base)
        for i in range(len(sc.legs)):
            obs, current, key = _conditions(sc, cfg, 0, level, i)
            res = prm.query(sc.legs[i][0], sc.legs[i][1])
            if not res.solved or res.path is None:
                continue
            times, pos = sample_path(sc.problem.ctx, res.path, sc.execution)
            for k in range(seeds):
                for tag, sim in sims.items():
                    c0 = time.process_time()
                    o = sim.execute(times, pos, list(sc.problem.ctx.robot.joint_names), current=current,
                                    visibility=obs.visibility, seed=[*key, k])
                    cpu[tag] += time.process_time() - c0
                    outcomes[tag].append(bool(o.success))
        print(f"{name}: {len(outcomes['base'])} executions so far", flush=True)
    b = np.array(outcomes["base"])
    n = b.size
    for tag in ("mid", "new"):
        o = np.array(outcomes[tag])
        print(f"{tag} (timestep {mid if tag == 'mid' else timestep} s vs {base_opts.timestep} s): agreement "
              f"{np.mean(o == b):.3f} over {n} executions; success {o.mean():.3f} vs {b.mean():.3f}; "
              f"CPU {cpu[tag] / cpu['base']:.2f}x")
    print(f"load {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
