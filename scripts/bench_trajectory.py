#!/usr/bin/env python
"""Benchmark Ruckig time parameterization (``exact`` and ``blend``) against a time-optimal bound.

Paths: ``--paths`` RRTConnect paths of the UVMS in the shipped test tank, between the configurations
of ``urdf/scenes/tank_goals.yaml`` (home and the 10 goals). Pairs whose straight joint-space segment
collides come first (the planner must go around an obstacle, so the path has corners), in an order
shuffled by ``--seed``; OMPL's RNG is seeded with the same seed.

For each path, on the waypoints the trajectory actually uses (``Trajectory.waypoints``: the path
with collinear waypoints dropped):

* ``exact``: rest-to-rest straight segments (stays on the polyline);
* ``blend``: pass-through velocities, checked with the coal backend, falling back to exact;
* bound: TOPP-RA (``pip install toppra``, the ``bench`` extra) on the SAME piecewise-linear path
  with the same velocity (URDF) and acceleration limits, without jerk limits. A polyline has a
  kink at each interior waypoint, where any finite-acceleration motion along it must stop, so the
  time-optimal motion along the polyline is the sum over its straight segments of the
  time-optimal rest-to-rest motion along each one. Each segment is a degree-1
  ``toppra.PolynomialPath`` (exactly the straight line, no spline), solved with ``TOPPRA`` on
  ``--grid`` gridpoints with ``sd_start = sd_end = 0``. The closed-form trapezoidal profile of
  each segment is computed too, as a cross-check of the discretization (reported as the largest
  relative difference). ``blend`` leaves the polyline near its corners, so its ratio to this
  bound can be below 1.

Compute time is the median over ``--repeats`` runs of ``time_parameterize`` per path (blend
including its collision checks). ``--verify`` additionally verifies every trajectory at 1 kHz
with the fcl backend on the exact geometry (no planning padding).

Usage: python scripts/bench_trajectory.py [--paths 20] [--seed 0] [--grid 200] [--verify]
"""

from __future__ import annotations

import argparse
import itertools
import logging
import statistics
import time
from dataclasses import replace
from typing import Literal

import numpy as np
import yaml
from ompl import util as ou

from ahmp_ompl.collision import CollisionChecker
from ahmp_ompl.ompl_planners import plan_with_ompl
from ahmp_ompl.resources import data_dir
from ahmp_ompl.space import PlanningContext, load_problem, seed_ompl
from ahmp_ompl.trajectory import TrajectoryOptions, time_parameterize, verify_trajectory

#: Planning time limit per path (s): RRTConnect solves these queries in milliseconds.
PLAN_TIME_S = 2.0
#: Joint-space step (rad) at which a straight segment is checked to decide whether it is blocked.
STRAIGHT_CHECK_RESOLUTION = 0.01


def _context() -> PlanningContext:
    """The shipped UVMS in the tank, set up as ``ahmp plan`` does."""
    return load_problem().context


def _pairs(ctx: PlanningContext, confs: list[np.ndarray], rng: np.random.Generator) -> list[tuple[int, int]]:
    """All pairs, blocked straight segments first, each group shuffled; random direction."""
    blocked: list[tuple[int, int]] = []
    free: list[tuple[int, int]] = []
    for i, j in itertools.combinations(range(len(confs)), 2):
        ok = ctx.checker.check_motion(confs[i], confs[j], STRAIGHT_CHECK_RESOLUTION)
        (free if ok else blocked).append((i, j) if rng.random() < 0.5 else (j, i))
    order_b = rng.permutation(len(blocked))
    order_f = rng.permutation(len(free))
    return [blocked[k] for k in order_b] + [free[k] for k in order_f]


def trapezoid_bound(wps: np.ndarray, vmax: np.ndarray, amax: np.ndarray) -> float:
    """Closed form: sum over straight segments of the rest-to-rest bang-coast-bang time."""
    total = 0.0
    for q0, q1 in itertools.pairwise(wps):
        d = np.abs(q1 - q0)
        moving = d > 0.0
        if not moving.any():
            continue
        # along s in [0, 1]: q = q0 + s (q1 - q0); limits on s are the tightest joint's
        v = float(np.min(vmax[moving] / d[moving]))
        a = float(np.min(amax[moving] / d[moving]))
        total += 2.0 * np.sqrt(1.0 / a) if v * v / a >= 1.0 else 1.0 / v + v / a
    return total


def toppra_bound(wps: np.ndarray, vmax: np.ndarray, amax: np.ndarray, grid: int) -> float:
    """TOPP-RA on each straight segment (degree-1 polynomial path), rest to rest, summed."""
    import toppra as ta
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    vel = constraint.JointVelocityConstraint(np.stack([-vmax, vmax], axis=1))
    acc = constraint.JointAccelerationConstraint(
        np.stack([-amax, amax], axis=1),
        discretization_scheme=constraint.DiscretizationType.Interpolation,
    )
    total = 0.0
    for q0, q1 in itertools.pairwise(wps):
        if not np.any(q1 != q0):
            continue
        path = ta.PolynomialPath(np.stack([q0, q1 - q0], axis=1))
        inst = algo.TOPPRA(
            [vel, acc], path, gridpoints=np.linspace(0.0, 1.0, grid + 1),
            parametrizer="ParametrizeConstAccel",
        )
        traj = inst.compute_trajectory(0.0, 0.0)
        if traj is None:
            raise RuntimeError("TOPP-RA failed on a straight segment")
        total += float(traj.duration)
    return total


def _timed(fn, repeats: int) -> tuple[object, float]:  # type: ignore[no-untyped-def]
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return out, statistics.median(times)


def _p95(xs: list[float]) -> float:
    return float(np.percentile(xs, 95))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--paths", type=int, default=20, help="number of planned paths (default 20)")
    ap.add_argument("--seed", type=int, default=0, help="seed of OMPL and of the pair order")
    ap.add_argument("--grid", type=int, default=200, help="TOPP-RA gridpoints per segment")
    ap.add_argument("--repeats", type=int, default=5, help="timing runs per path (median)")
    ap.add_argument("--verify", action="store_true", help="verify every trajectory (1 kHz, fcl)")
    ap.add_argument("-v", "--verbose", action="store_true", help="one line per path")
    args = ap.parse_args()

    logging.basicConfig(level=logging.WARNING)
    logging.getLogger("toppra").setLevel(logging.ERROR)
    ou.setLogLevel(ou.LOG_NONE)
    seed_ompl(args.seed)
    ctx = _context()
    robot = ctx.robot
    checker = ctx.checker
    doc = yaml.safe_load((data_dir() / "scenes" / "tank_goals.yaml").read_text())
    confs = [np.asarray(doc["home"], dtype=float)] + [np.asarray(g, dtype=float) for g in doc["goals"]]
    rng = np.random.default_rng(args.seed)
    pairs = itertools.cycle(_pairs(ctx, confs, rng))

    names, vmax = robot.joint_names, robot.velocity_limits
    plimits = (robot.lower, robot.upper)
    base = TrajectoryOptions()
    amax = np.broadcast_to(np.asarray(base.max_acceleration, dtype=float), vmax.shape).copy()
    jmax = np.broadcast_to(np.asarray(base.max_jerk, dtype=float), vmax.shape).copy()
    exact_opts = replace(base, mode="exact")
    blend_opts = replace(base, mode="blend")

    def valid(q: np.ndarray) -> bool:
        return not checker.in_collision(q)

    other = None
    if args.verify:
        other_backend: Literal["coal", "fcl"] = "fcl" if checker.backend == "coal" else "coal"
        other = CollisionChecker(
            robot, ctx.scene, checker.options.verifier(other_backend), reference=checker.reference,
        )

    rows: list[dict[str, float]] = []
    unsolved = 0
    cross_check = 0.0
    n_bad_verify = 0
    while len(rows) < args.paths:
        i, j = next(pairs)
        res = plan_with_ompl(ctx, confs[i], confs[j], planner="rrtconnect", time_limit=PLAN_TIME_S)
        path = res.path
        if not res.solved or path is None:
            unsolved += 1
            continue
        ex, t_ex = _timed(
            lambda p=path: time_parameterize(p, names, vmax, exact_opts, position_limits=plimits),
            args.repeats,
        )
        bl, t_bl = _timed(
            lambda p=path: time_parameterize(
                p, names, vmax, blend_opts, position_limits=plimits, state_valid=valid
            ),
            args.repeats,
        )
        wps = ex.waypoints  # type: ignore[attr-defined]
        t0 = time.perf_counter()
        bound = toppra_bound(wps, vmax, amax, args.grid)
        t_tp = time.perf_counter() - t0
        closed = trapezoid_bound(wps, vmax, amax)
        cross_check = max(cross_check, abs(bound - closed) / closed)
        if other is not None:
            for tr in (ex, bl):
                rep = verify_trajectory(
                    tr, velocity_limits=vmax, acceleration_limits=amax, jerk_limits=jmax,  # type: ignore[arg-type]
                    position_limits=plimits, path_start=path[0], path_end=path[-1],
                    state_valid=lambda q: not other.in_collision(q),
                )
                n_bad_verify += not rep.ok
        row = {
            "waypoints": float(len(wps)),
            "exact_s": ex.duration,  # type: ignore[attr-defined]
            "blend_s": bl.duration,  # type: ignore[attr-defined]
            "bound_s": bound,
            "exact_ms": 1e3 * t_ex,
            "blend_ms": 1e3 * t_bl,
            "toppra_ms": 1e3 * t_tp,
            "blended": float(bl.mode_used.count("blend")),  # type: ignore[attr-defined]
        }
        rows.append(row)
        if args.verbose:
            print(
                f"  {i:2d} -> {j:2d}: {len(wps)} wps, exact {row['exact_s']:.3f} s, blend "
                f"{row['blend_s']:.3f} s ({int(row['blended'])} blended), bound {bound:.3f} s; "
                f"{row['exact_ms']:.2f} / {row['blend_ms']:.2f} ms"
            )

    def col(key: str) -> list[float]:
        return [r[key] for r in rows]

    ratio_ex = [r["exact_s"] / r["bound_s"] for r in rows]
    ratio_bl = [r["blend_s"] / r["bound_s"] for r in rows]
    ratio_be = [r["blend_s"] / r["exact_s"] for r in rows]
    a_txt = ", ".join(f"{x:g}" for x in np.unique(amax))
    j_txt = ", ".join(f"{x:g}" for x in np.unique(jmax))
    print(
        f"UVMS in the tank: {len(rows)} RRTConnect paths (seed {args.seed}, {unsolved} unsolved "
        f"skipped), {statistics.median(col('waypoints')):.0f} waypoints median "
        f"(max {max(col('waypoints')):.0f}); limits: URDF velocity, acceleration {a_txt} rad/s^2, "
        f"jerk {j_txt} rad/s^3 (bound: no jerk limit)"
    )
    print("| metric | median | p95 |")
    print("|---|---|---|")
    for label, xs, fmt in (
        ("duration exact / bound", ratio_ex, "{:.3f}"),
        ("duration blend / bound", ratio_bl, "{:.3f}"),
        ("duration blend / exact", ratio_be, "{:.3f}"),
        ("compute exact [ms]", col("exact_ms"), "{:.2f}"),
        ("compute blend [ms]", col("blend_ms"), "{:.2f}"),
        ("compute TOPP-RA bound [ms]", col("toppra_ms"), "{:.1f}"),
    ):
        print(f"| {label} | {fmt.format(statistics.median(xs))} | {fmt.format(_p95(xs))} |")
    print(
        f"blended segments: {int(sum(col('blended')))} of "
        f"{int(sum(col('waypoints')) - len(rows))}; TOPP-RA vs closed-form bound: largest relative "
        f"difference {cross_check:.2e}"
        + (f"; verification failures (1 kHz, fcl): {n_bad_verify}" if other is not None else "")
    )


if __name__ == "__main__":
    main()
