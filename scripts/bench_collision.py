#!/usr/bin/env python
"""Benchmark collision checking through OMPL and OMPL PRM roadmap construction on the UVMS tank.

Everything is measured in one process, on the shipped UVMS (``urdf/uvms.urdf`` with its SRDF) in
the shipped test tank (``urdf/scenes/tank.yaml``), with the CLI's default motion resolution.

1. Validity checks per second through OMPL, for three checkers on identical
   ``ob.SpaceInformation`` objects (same ``RealVectorStateSpace``, bounds and resolution):
   (a) the coal backend (``PlanningContext``'s callback, the default),
   (b) the python-fcl backend, (c) a do-nothing Python callback (``lambda s: True``).

   * ``isValid``: ``si.isValid(state)`` over ``--states`` states pre-sampled uniformly with the
     space's sampler (best of ``REPEATS`` passes; fcl gets one pass on a quarter of them).
   * ``PRM``: ``og.PRM(si).growRoadmapPtc(ptc)`` for ``--prm-time`` seconds; rate = validity
     checks made (state samples and motion-check interpolation points) per second of growth.
     The do-nothing callback counts its calls here (``n[0] += 1; return True``); it accepts every
     motion, so its roadmap differs, but the rate is the callback's cost through OMPL's C++ loop.

   Targets (issue 2): coal >= 10 % of the do-nothing rate (and about 60k checks/s) and >= 2x fcl.

2. A per-check cost breakdown of the coal callback (state conversion, ``full_configuration``,
   ``pin.computeCollisions`` with the broad-phase manager and with the plain pair list).

3. OMPL PRM roadmap construction with the coal backend: one ``og.PRM(si)`` grown with
   ``growRoadmapPtc`` under ``ob.PlannerTerminationCondition(lambda: prm.milestoneCount() >= N)``
   for N = 1k, 5k, 10k, 30k milestones (``--quick``: 1k and 5k). Growth is uniform sampling plus
   connection to the k nearest milestones, so growing one roadmap through the targets gives the
   from-scratch time of each N; the table gives that cumulative time, the edges and the validity
   checks. Target: 30k milestones in < 30 s.

Usage: python scripts/bench_collision.py [--quick] [--seed 0] [--states 20000] [--prm-time 2]
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from collections.abc import Callable, Sequence

import numpy as np
import pinocchio as pin
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from ahmp_ompl.collision import CollisionOptions
from ahmp_ompl.resources import data_dir
from ahmp_ompl.robot import RobotModel
from ahmp_ompl.scene import Scene
from ahmp_ompl.space import PlanningContext, seed_ompl
from ahmp_ompl.srdf import read_group_state

#: Passes over the pre-sampled states for the ``isValid`` rate (best pass kept: least noise).
REPEATS = 3
#: Fraction of the states the slow fcl backend checks in the ``isValid`` measurement.
FCL_STATE_FRACTION = 0.25
#: Milestone targets of the roadmap-construction table (full run and ``--quick``).
MILESTONES_FULL = (1_000, 5_000, 10_000, 30_000)
MILESTONES_QUICK = (1_000, 5_000)
#: Targets from issue 2.
TARGET_RATIO_NOOP = 0.10
TARGET_ABS_RATE = 60_000.0
TARGET_RATIO_FCL = 2.0
TARGET_30K_S = 30.0


def _contexts() -> tuple[PlanningContext, PlanningContext, RobotModel, np.ndarray]:
    folder = data_dir()
    robot = RobotModel.from_urdf(folder / "uvms.urdf")
    home = read_group_state(folder / "uvms.srdf", "home", robot)
    assert home is not None
    ctxs = []
    for backend in ("coal", "fcl"):
        scene = Scene.from_yaml(folder / "scenes" / "tank.yaml")
        opts = CollisionOptions(backend=backend, srdf=folder / "uvms.srdf")
        ctxs.append(PlanningContext(robot, scene, collision=opts, reference=home))
    return ctxs[0], ctxs[1], robot, home


def _twin_si(ctx: PlanningContext, fn: Callable[[ob.State], bool]) -> ob.SpaceInformation:
    """A SpaceInformation on ``ctx``'s state space with the same resolution and another checker."""
    si = ob.SpaceInformation(ctx.space)
    si.setStateValidityChecker(fn)
    si.setStateValidityCheckingResolution(ctx.si.getStateValidityCheckingResolution())
    si.setup()
    return si


def _is_valid_rate(si: ob.SpaceInformation, states: Sequence[ob.State], repeats: int) -> float:
    best = float("inf")
    is_valid = si.isValid
    for _ in range(repeats):
        t0 = time.perf_counter()
        for s in states:
            is_valid(s)
        best = min(best, time.perf_counter() - t0)
    return len(states) / best


def _prm_rate(
    si: ob.SpaceInformation, seconds: float, count: Callable[[], int]
) -> tuple[float, int, int, int]:
    """Grow a PRM for ``seconds``; return (checks/s, checks, milestones, edges)."""
    prm = og.PRM(si)
    prm.setProblemDefinition(ob.ProblemDefinition(si))
    prm.setup()
    c0 = count()
    t0 = time.perf_counter()
    end = t0 + seconds
    prm.growRoadmapPtc(ob.PlannerTerminationCondition(lambda: time.perf_counter() >= end))
    dt = time.perf_counter() - t0
    checks = count() - c0
    return checks / dt, checks, prm.milestoneCount(), prm.edgeCount()


def _per_call_us(fn: Callable[[], object], n: int) -> float:
    best = float("inf")
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best / n * 1e6


def _breakdown(
    ctx: PlanningContext, states: Sequence[ob.State], noop_si: ob.SpaceInformation
) -> list[tuple[str, float]]:
    """Cost (us) of each stage of one coal validity check, measured in isolation."""
    robot, checker, dof = ctx.robot, ctx.checker, ctx.dof
    qs = [ctx.array(s) for s in states]
    fulls = [robot.full_configuration(q) for q in qs]
    buf = np.zeros(dof)
    model, data = robot.model, robot.data
    bp, gm, gd = checker._bp, checker._gm, checker._gd
    n = len(states)

    def conv() -> None:
        for s in states:
            for i in range(dof):
                buf[i] = s[i]

    rows = [
        (
            "OMPL -> Python callback (do-nothing isValid)",
            _per_call_us(lambda: [noop_si.isValid(s) for s in states], n),
        ),
        ("state -> numpy (state[i] reads)", _per_call_us(conv, n)),
        (
            "RobotModel.full_configuration",
            _per_call_us(lambda: [robot.full_configuration(q) for q in qs], n),
        ),
        (
            "pin.computeCollisions, broad phase (in use)",
            _per_call_us(
                lambda: [pin.computeCollisions(model, data, bp, f, True) for f in fulls], n
            ),
        ),
        (
            "pin.computeCollisions, pair list (before)",
            _per_call_us(
                lambda: [pin.computeCollisions(model, data, gm, gd, f, True) for f in fulls], n
            ),
        ),
        (
            "CollisionChecker.in_collision (total)",
            _per_call_us(lambda: [checker.in_collision(q) for q in qs], n),
        ),
        (
            "si.isValid with the coal callback (total)",
            _per_call_us(lambda: [ctx.si.isValid(s) for s in states], n),
        ),
    ]
    return rows


def _roadmap_table(
    ctx: PlanningContext, targets: Sequence[int]
) -> list[tuple[int, float, int, int]]:
    si = ctx.si
    prm = og.PRM(si)
    prm.setProblemDefinition(ob.ProblemDefinition(si))
    prm.setup()
    rows = []
    c0 = ctx.checker.checks
    t0 = time.perf_counter()
    for target in targets:
        prm.growRoadmapPtc(
            ob.PlannerTerminationCondition(lambda n=target: prm.milestoneCount() >= n)
        )
        rows.append(
            (
                prm.milestoneCount(),
                time.perf_counter() - t0,
                prm.edgeCount(),
                ctx.checker.checks - c0,
            )
        )
        print(
            f"  ... {rows[-1][0]} milestones after {rows[-1][1]:.1f} s", file=sys.stderr, flush=True
        )
    return rows


def _machine() -> str:
    cpu = platform.processor() or "unknown CPU"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return f"{os.cpu_count()} cores, {cpu}, Python {platform.python_version()}, OMPL {_ompl_version()}, pinocchio {pin.__version__}"


def _ompl_version() -> str:
    try:
        from importlib.metadata import version

        return version("ompl")
    except Exception:  # pragma: no cover - metadata missing in odd installs
        return "?"


def _mark(ok: bool) -> str:
    return "met" if ok else "MISSED"


def main(argv: Sequence[str] | None = None) -> int:
    """Run the benchmark and print the tables (markdown)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="roadmaps of 1k and 5k milestones only")
    ap.add_argument(
        "--validator",
        choices=("batched", "ompl"),
        default="batched",
        help="motion validator for the roadmap table: the batched one AHMP grows its roadmaps with "
        "(default) or OMPL's DiscreteMotionValidator calling the Python checker per state",
    )
    ap.add_argument("--seed", type=int, default=0, help="seed of OMPL's RNG (default 0)")
    ap.add_argument(
        "--states", type=int, default=20_000, help="pre-sampled states for isValid (default 20000)"
    )
    ap.add_argument(
        "--prm-time", type=float, default=2.0, help="seconds of PRM growth per checker (default 2)"
    )
    args = ap.parse_args(argv)
    ou.setLogLevel(ou.LOG_WARN)
    seed_ompl(args.seed)

    coal_ctx, fcl_ctx, robot, _home = _contexts()
    noop_si = _twin_si(coal_ctx, lambda s: True)
    calls = [0]

    def counting(_s: ob.State) -> bool:
        calls[0] += 1
        return True

    count_si = _twin_si(coal_ctx, counting)

    sampler = coal_ctx.si.allocStateSampler()
    states = []
    for _ in range(args.states):
        s = coal_ctx.si.allocState()
        sampler.sampleUniform(s)
        states.append(s)
    n_fcl = max(1, int(len(states) * FCL_STATE_FRACTION))
    valid_frac = sum(coal_ctx.si.isValid(s) for s in states) / len(states)

    rate = {
        "coal": _is_valid_rate(coal_ctx.si, states, REPEATS),
        "fcl": _is_valid_rate(fcl_ctx.si, states[:n_fcl], 1),
        "noop": _is_valid_rate(noop_si, states, REPEATS),
    }
    prm = {
        "coal": _prm_rate(coal_ctx.si, args.prm_time, lambda: coal_ctx.checker.checks),
        "fcl": _prm_rate(fcl_ctx.si, args.prm_time, lambda: fcl_ctx.checker.checks),
        "noop": _prm_rate(count_si, args.prm_time, lambda: calls[0]),
    }
    breakdown = _breakdown(coal_ctx, states[:5000], noop_si)
    targets = MILESTONES_QUICK if args.quick else MILESTONES_FULL
    if args.validator == "batched":
        with coal_ctx.batched_motion_validation():
            roadmap = _roadmap_table(coal_ctx, targets)
    else:
        roadmap = _roadmap_table(coal_ctx, targets)

    cmd = (
        "python scripts/bench_collision.py"
        + (" --quick" if args.quick else "")
        + f" --seed {args.seed}"
    )
    print(f"Command: `{cmd}`  ")
    print(f"Machine: {_machine()}  ")
    print(
        f"Robot: {robot.urdf_path.name} ({robot.dof} joints), scene tank ({len(coal_ctx.scene)} obstacles), "
        f"{len(coal_ctx.checker.scene_pairs)} robot-obstacle + {len(coal_ctx.checker.self_pairs)} self pairs, "
        f"motion resolution {coal_ctx.options.motion_resolution} rad; "
        f"{len(states)} uniform states, {valid_frac:.0%} valid\n"
    )
    print(
        "| checker | isValid checks/s | PRM-growth checks/s | PRM checks | PRM milestones / edges |"
    )
    print("|---|---:|---:|---:|---:|")
    label = {
        "coal": "(a) coal (default)",
        "fcl": "(b) python-fcl",
        "noop": "(c) do-nothing callback",
    }
    for key in ("coal", "fcl", "noop"):
        r, checks, m, e = prm[key]
        print(f"| {label[key]} | {rate[key]:,.0f} | {r:,.0f} | {checks:,} | {m:,} / {e:,} |")
    print()
    rn_iv, rn_prm = rate["coal"] / rate["noop"], prm["coal"][0] / prm["noop"][0]
    rf_iv, rf_prm = rate["coal"] / rate["fcl"], prm["coal"][0] / prm["fcl"][0]
    print("| ratio | isValid | PRM growth | target |")
    print("|---|---:|---:|---|")
    print(
        f"| coal / do-nothing | {rn_iv:.1%} | {rn_prm:.1%} | >= {TARGET_RATIO_NOOP:.0%}: "
        f"{_mark(min(rn_iv, rn_prm) >= TARGET_RATIO_NOOP)} |"
    )
    print(
        f"| coal / fcl | {rf_iv:.1f}x | {rf_prm:.1f}x | >= {TARGET_RATIO_FCL:.0f}x: "
        f"{_mark(min(rf_iv, rf_prm) >= TARGET_RATIO_FCL)} |"
    )
    print(
        f"| coal absolute | {rate['coal']:,.0f}/s | {prm['coal'][0]:,.0f}/s | >= {TARGET_ABS_RATE:,.0f}/s: "
        f"{_mark(min(rate['coal'], prm['coal'][0]) >= TARGET_ABS_RATE)} |"
    )
    print()
    print("| stage of one coal check | us |")
    print("|---|---:|")
    for name, us in breakdown:
        print(f"| {name} | {us:.2f} |")
    print()
    print(f"PRM roadmap construction, coal backend, {args.validator} motion validator:")
    print("| milestones | time (s) | edges | validity checks | checks/s |")
    print("|---:|---:|---:|---:|---:|")
    for m, t, e, c in roadmap:
        print(f"| {m:,} | {t:.2f} | {e:,} | {c:,} | {c / t:,.0f} |")
    last = roadmap[-1]
    if last[0] >= MILESTONES_FULL[-1]:
        print(
            f"\n30k milestones in {last[1]:.1f} s (target < {TARGET_30K_S:.0f} s): {_mark(last[1] < TARGET_30K_S)}"
        )
    sys.stdout.flush()
    return 0


if __name__ == "__main__":
    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)  # skip interpreter teardown: nanobind's leak report for OMPL objects is noise
