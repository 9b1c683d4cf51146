#!/usr/bin/env python
"""Benchmark Ruckig time parameterization (``exact`` and ``blend``) against TOPP-RA on the same paths.

Paths: ``--paths`` RRTConnect paths of the UVMS in the shipped test tank, between the configurations
of ``urdf/scenes/tank_goals.yaml`` (home and the 10 goals). Pairs whose straight joint-space segment
collides come first (the planner must go around an obstacle, so the path has corners), in an order
shuffled by ``--seed``; OMPL's RNG is seeded with the same seed.

For each path, on the waypoints the trajectory actually uses (``Trajectory.waypoints``: the path
with collinear waypoints dropped):

* ``exact``: rest-to-rest straight segments (stays on the polyline);
* ``blend`` (the default mode): checked corner blends, falling back to exact stops;
* TOPP-RA (``pip install toppra``, the ``bench`` extra), with the same velocity (URDF) and
  acceleration limits and no jerk limit, twice:

  - on the SAME piecewise-linear path, rest to rest on each straight segment (a polyline has a
    kink at each interior waypoint, where any finite-acceleration motion along it must stop): each
    segment is a degree-1 ``toppra.PolynomialPath`` (exactly the line), solved with ``TOPPRA`` on
    ``--grid`` gridpoints with ``sd_start = sd_end = 0``; the closed-form trapezoidal profile is
    computed too, as a cross-check of the discretization (the largest relative difference);
  - on the SAME curve as the ``blend`` trajectory (its positions sampled at 1 kHz, by arc length,
    as a ``toppra.SplineInterpolator``): the time-optimal motion along exactly the geometry we
    follow, without jerk limits, so ``blend / TOPP-RA(curve)`` is what the jerk limits and our
    corner speeds cost (≥ 1 up to the spline fit).

Compute time is the median over ``--repeats`` runs of ``time_parameterize`` per path (blend
including its collision checks). ``--verify`` additionally verifies every trajectory at 1 kHz
with the fcl backend on the exact geometry (no planning padding).

Limits: URDF velocity; acceleration and jerk as ``ahmp plan`` derives them (the joint limits file,
else velocity / 0.5 s and acceleration / 0.2 s). ``--smoke``: 3 paths, 1 timing run, 50 gridpoints
(checks that the script runs).

Usage: python scripts/bench_trajectory.py [--paths 20] [--seed 0] [--grid 200] [--verify] [--smoke]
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

from ahmp_ompl.cli.trajectory import trajectory_limits
from ahmp_ompl.collision import CollisionChecker
from ahmp_ompl.ompl_planners import plan_with_ompl
from ahmp_ompl.resources import data_dir
from ahmp_ompl.space import PlanningContext, load_problem, seed_ompl
from ahmp_ompl.trajectory import Trajectory, TrajectoryOptions, time_parameterize, verify_trajectory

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


#: Joint-space spacing (rad) of the curve samples given to TOPP-RA's spline.
CURVE_SPACING = 0.01
#: TOPP-RA gridpoints per rad of the curve's arc length (at least ``--grid`` in all).
CURVE_GRID_PER_RAD = 100


def toppra_curve(traj: Trajectory, vmax: np.ndarray, amax: np.ndarray, grid: int) -> float:
    """TOPP-RA along the geometric curve of ``traj`` (sampled at 1 kHz, resampled by arc length)."""
    import toppra as ta
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    _, pos, _, _ = traj.sample_uniform(1000.0)
    steps = np.linalg.norm(np.diff(pos, axis=0), axis=1)
    keep = np.concatenate(([True], steps > 1e-9))
    pos = pos[keep]
    arc = np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(pos, axis=0), axis=1))))
    n = max(4, int(arc[-1] / CURVE_SPACING))
    s = np.linspace(0.0, arc[-1], n)
    pts = np.stack([np.interp(s, arc, pos[:, i]) for i in range(pos.shape[1])], axis=1)
    path = ta.SplineInterpolator(s, pts)
    vel = constraint.JointVelocityConstraint(np.stack([-vmax, vmax], axis=1))
    acc = constraint.JointAccelerationConstraint(
        np.stack([-amax, amax], axis=1), discretization_scheme=constraint.DiscretizationType.Interpolation,
    )
    gridpoints = np.linspace(0.0, arc[-1], max(grid, int(CURVE_GRID_PER_RAD * arc[-1])) + 1)
    inst = algo.TOPPRA([vel, acc], path, gridpoints=gridpoints, parametrizer="ParametrizeConstAccel")
    out = inst.compute_trajectory(0.0, 0.0)
    if out is None:
        raise RuntimeError("TOPP-RA failed on the blended curve")
    return float(out.duration)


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
    ap.add_argument("--smoke", action="store_true", help="3 paths, 1 timing run, 50 gridpoints")
    args = ap.parse_args()
    if args.smoke:
        args.paths, args.repeats, args.grid = 3, 1, 50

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
    acc, jerk, source = trajectory_limits(robot)
    base = TrajectoryOptions(max_acceleration=acc, max_jerk=jerk)
    amax, jmax = np.array(acc), np.array(jerk)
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
        curve = toppra_curve(bl, vmax, amax, args.grid)  # type: ignore[arg-type]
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
            "curve_s": curve,
            "exact_ms": 1e3 * t_ex,
            "blend_ms": 1e3 * t_bl,
            "toppra_ms": 1e3 * t_tp,
            "blended": float(len(bl.corners) - bl.n_stops),  # type: ignore[attr-defined]
            "corners": float(len(bl.corners)),  # type: ignore[attr-defined]
        }
        rows.append(row)
        if args.verbose:
            print(
                f"  {i:2d} -> {j:2d}: {len(wps)} wps, exact {row['exact_s']:.3f} s, blend "
                f"{row['blend_s']:.3f} s ({int(row['blended'])}/{int(row['corners'])} corners blended), "
                f"TOPP-RA polyline {bound:.3f} s, curve {curve:.3f} s; "
                f"{row['exact_ms']:.2f} / {row['blend_ms']:.2f} ms"
            )

    def col(key: str) -> list[float]:
        return [r[key] for r in rows]

    ratio_ex = [r["exact_s"] / r["bound_s"] for r in rows]
    ratio_bl = [r["blend_s"] / r["bound_s"] for r in rows]
    ratio_be = [r["blend_s"] / r["exact_s"] for r in rows]
    ratio_bc = [r["blend_s"] / r["curve_s"] for r in rows]
    a_txt = ", ".join(f"{x:g}" for x in np.unique(amax))
    j_txt = ", ".join(f"{x:g}" for x in np.unique(jmax))
    print(
        f"UVMS in the tank: {len(rows)} RRTConnect paths (seed {args.seed}, {unsolved} unsolved "
        f"skipped), {statistics.median(col('waypoints')):.0f} waypoints median "
        f"(max {max(col('waypoints')):.0f}); limits: URDF velocity, acceleration {a_txt} rad/s^2, "
        f"jerk {j_txt} rad/s^3 (from {source}; TOPP-RA: no jerk limit)"
    )
    print("| metric | median | p95 |")
    print("|---|---|---|")
    for label, xs, fmt in (
        ("duration exact / TOPP-RA on the polyline", ratio_ex, "{:.3f}"),
        ("duration blend / TOPP-RA on the polyline", ratio_bl, "{:.3f}"),
        ("duration blend / TOPP-RA on the blend's curve", ratio_bc, "{:.3f}"),
        ("duration blend / exact", ratio_be, "{:.3f}"),
        ("compute exact [ms]", col("exact_ms"), "{:.2f}"),
        ("compute blend [ms]", col("blend_ms"), "{:.2f}"),
        ("compute TOPP-RA bound [ms]", col("toppra_ms"), "{:.1f}"),
    ):
        print(f"| {label} | {fmt.format(statistics.median(xs))} | {fmt.format(_p95(xs))} |")
    print(
        f"corners blended: {int(sum(col('blended')))} of {int(sum(col('corners')))}; TOPP-RA on the "
        f"polyline vs its closed form: largest relative "
        f"difference {cross_check:.2e}"
        + (f"; verification failures (1 kHz, fcl): {n_bad_verify}" if other is not None else "")
    )


if __name__ == "__main__":
    main()
