"""Certified motion checks on the UVMS in the tank: do accepted motions collide between checked
states, and what do the certified steps cost?

Random motions between valid configurations (roadmap-like neighbours, medium and long ones) are
checked by OMPL's ``si.checkMotion`` on two planning contexts loaded as ``ahmp plan`` loads them:

* certified: today's code (5 mm obstacle and 5 mm self margins, certified step);
* previous: the configuration before the certificate (5 mm obstacle padding only, no self margin,
  the fixed 0.02 rad step).

Every motion the certified context accepts (and every motion only the previous one accepts) is
re-checked by the other backend (python-fcl) on the exact geometry with every non-adjacent self
pair enabled, at <= 1 mm of maximum point displacement (joint step 1 mm / L). Prints a table.

    python scripts/bench_certified.py --motions 10000 --seed 0
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import replace

import numpy as np

from ahmp_ompl.collision import CollisionChecker, CollisionOptions
from ahmp_ompl.space import PlanningContext, load_problem

#: Largest point displacement (m) between the states of the exact re-check.
RECHECK_DISPLACEMENT = 0.001

#: Motion mix: (share, kind, joint-space scale): roadmap neighbours (PRM's k nearest on a 5-DOF
#: roadmap are ~0.1-0.4 apart), medium motions, and uniformly random pairs.
MIX = ((0.5, "neighbour", 0.15), (0.3, "medium", 0.5), (0.2, "long", None))


def _context(padding: float, self_padding: float) -> PlanningContext:
    ctx: PlanningContext = load_problem(padding=padding).context
    if self_padding != ctx.checker.options.self_padding:
        opts = replace(ctx.checker.options, self_padding=self_padding)
        ctx = PlanningContext(ctx.robot, ctx.scene, collision=opts, options=ctx.options, reference=ctx.checker.reference)
    return ctx


def _motion(ctx: PlanningContext, rng: np.random.Generator, kind: str, scale: float | None) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = ctx.robot.lower, ctx.robot.upper
    while True:
        a = rng.uniform(lo, hi)
        b = rng.uniform(lo, hi) if scale is None else np.clip(a + rng.normal(size=ctx.dof) * scale, lo, hi)
        if ctx.checker.is_valid(a) and ctx.checker.is_valid(b):
            return a, b


def _checks(ctx: PlanningContext, a: np.ndarray, b: np.ndarray) -> tuple[bool, int]:
    before = ctx.checker.checks
    ok = bool(ctx.si.checkMotion(ctx.state(a), ctx.state(b)))
    return ok, ctx.checker.checks - before


def main() -> None:
    """Run the benchmark and print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--motions", type=int, default=10_000, help="accepted motions to re-check (default 10000)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--progress", type=int, default=1000, help="print a partial table every N accepted motions")
    ap.add_argument("--smoke", action="store_true", help="a run of seconds with tiny sizes (CI: the script works; no figures)")
    args = ap.parse_args()
    if args.smoke:
        args.motions, args.progress = 30, 10**9
    cert = _context(0.005, 0.005)
    prev = _context(0.005, 0.0)
    verifier = CollisionChecker(cert.robot, cert.scene, CollisionOptions(srdf=None).verifier("fcl"))
    big_l = max(cert.checker.obstacle_speed_bound, cert.checker.self_speed_bound)
    step = RECHECK_DISPLACEMENT / big_l
    rng = np.random.default_rng(args.seed)
    shares = np.array([m[0] for m in MIX])
    stats = {k: {"tried": 0, "cert_ok": 0, "prev_ok": 0, "cert_checks": 0, "prev_checks": 0,
                 "cert_bad": 0, "prev_bad": 0, "rechecked": 0} for _, k, _ in MIX}
    t0 = time.perf_counter()
    accepted = 0
    while accepted < args.motions:
        _share, kind, scale = MIX[int(rng.choice(len(MIX), p=shares))]
        a, b = _motion(cert, rng, kind, scale)
        s = stats[kind]
        s["tried"] += 1
        ok_c, n_c = _checks(cert, a, b)
        ok_p, n_p = _checks(prev, a, b)
        s["cert_checks"] += n_c
        s["prev_checks"] += n_p
        s["cert_ok"] += ok_c
        s["prev_ok"] += ok_p
        if ok_c or ok_p:
            n = max(1, math.ceil(float(np.linalg.norm(b - a)) / step))
            free = verifier.segment_free(a, b, n)
            s["rechecked"] += 1
            s["cert_bad"] += ok_c and not free
            s["prev_bad"] += ok_p and not free
        accepted += ok_c
        if ok_c and accepted % args.progress == 0 and accepted < args.motions:
            _table(stats, cert, prev, step, big_l, accepted, args.seed, time.perf_counter() - t0, partial=True)
    _table(stats, cert, prev, step, big_l, accepted, args.seed, time.perf_counter() - t0, partial=False)


def _table(
    stats: dict[str, dict[str, int]], cert: PlanningContext, prev: PlanningContext, step: float, big_l: float,
    accepted: int, seed: int, elapsed: float, *, partial: bool,
) -> None:
    """Print the results table (``partial``: a progress snapshot)."""
    print(("[partial] " if partial else "") + f"UVMS in the tank, seed {seed}: {accepted} motions accepted by the "
          f"certified checker, re-checked by python-fcl (exact geometry, all non-adjacent pairs) every "
          f"{step:.5f} (<= {RECHECK_DISPLACEMENT * 1000:g} mm, L = {big_l:.3f}); {elapsed:.0f} s")
    print(f"certified step {cert.motion_step:.5f} (L_obs {cert.checker.obstacle_speed_bound:.3f}, "
          f"L_self {cert.checker.self_speed_bound:.3f}); previous step {prev.motion_step:.5f}")
    head = ("motions", "tried", "accepted cert/prev", "collide cert/prev", "checks/motion cert/prev", "ratio")
    print(" | ".join(head))
    tot = {k: sum(s[k] for s in stats.values()) for k in next(iter(stats.values()))}
    for name, s in [*stats.items(), ("all", tot)]:
        cc, pc = s["cert_checks"] / max(1, s["tried"]), s["prev_checks"] / max(1, s["tried"])
        print(f"{name} | {s['tried']} | {s['cert_ok']}/{s['prev_ok']} | {s['cert_bad']}/{s['prev_bad']} | "
              f"{cc:.1f}/{pc:.1f} | {cc / max(pc, 1e-9):.2f}", flush=True)

if __name__ == "__main__":
    main()
