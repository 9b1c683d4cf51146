#!/usr/bin/env python
"""Where the validate phase of the batched roadmap build spends its time, on the UVMS in the
tank: the work of ``BlockValidator`` for every block, split into the neighbour search, the
segment counts, the certificate kernel (``FreeSpaceCertificate.motions``, endpoint margins
included) and the exact checks of the states it cannot clear, with the counts of BatchStats.

    python scripts/profile_roadmap_validate.py --milestones 30000
    python scripts/profile_roadmap_validate.py --smoke   # seconds: the script runs
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from ahmp_ompl.bench.problem import load_uvms_problem
from ahmp_ompl.collision.certificate import FreeSpaceCertificate, VertexMargins
from ahmp_ompl.collision.rule import bisection_order, interpolate
from ahmp_ompl.roadmap import RoadmapOptions
from ahmp_ompl.roadmap.batch import BLOCK_MILESTONES, BatchStats, build_roadmap_batched
from ahmp_ompl.roadmap.blocks import BlockValidator, candidate_motions

#: Milestones of the warm-up pass (compiles or loads the kernels).
WARMUP_MILESTONES = 200
#: Milestones of ``--smoke`` (a run of seconds: the script works).
SMOKE_MILESTONES = 300


def main(argv: list[str] | None = None) -> int:
    """Run one validate pass and print the split."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--milestones", type=int, default=30000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--smoke", action="store_true", help=f"{SMOKE_MILESTONES} milestones (seconds; CI)")
    args = ap.parse_args(argv)
    n = SMOKE_MILESTONES if args.smoke else args.milestones
    ctx = load_uvms_problem()
    cert = FreeSpaceCertificate.build(ctx.checker)
    assert cert is not None
    k = RoadmapOptions().k_neighbors
    warm = build_roadmap_batched(ctx, RoadmapOptions(max_samples=WARMUP_MILESTONES, seed=args.seed))
    assert warm is not None
    BlockValidator(ctx, cert, warm.roadmap.vertices, k)((0, warm.roadmap.n_vertices))  # loads the kernels
    st = BatchStats()
    built = build_roadmap_batched(ctx, RoadmapOptions(max_samples=n, seed=args.seed), stats=st)
    assert built is not None
    verts = np.ascontiguousarray(built.roadmap.vertices)
    check = BlockValidator(ctx, cert, verts, k)
    step = min(check.rule.longest, check.cert_step) if check.cert_step > 0.0 else check.rule.longest
    ends = VertexMargins(cert, verts, step)
    secs = {"neighbours": 0.0, "segment counts": 0.0, "certificate": 0.0, "exact checks": 0.0}
    n_states = n_eval = n_exact = n_motions = n_unc = n_unc_motions = 0
    checker = ctx.checker
    for lo in range(0, len(verts), BLOCK_MILESTONES):
        hi = min(lo + BLOCK_MILESTONES, len(verts))
        t = time.perf_counter()
        ea, eb = candidate_motions(verts, lo, hi, k)
        secs["neighbours"] += time.perf_counter() - t
        t = time.perf_counter()
        counts = check.rule.counts(verts[ea], verts[eb])
        secs["segment counts"] += time.perf_counter() - t
        t = time.perf_counter()
        starts, ks, unc, evaluated = cert.motions(verts, ea, eb, counts, ends)
        secs["certificate"] += time.perf_counter() - t
        t = time.perf_counter()
        for e in np.flatnonzero(unc):
            states = ks[starts[e]:starts[e] + unc[e]]
            order = np.asarray(bisection_order(len(states)), dtype=np.int64) - 1
            for q in interpolate(verts[ea[e]], verts[eb[e]], int(counts[e]), states[order]):
                n_exact += 1
                if checker.in_collision(q):
                    break
        secs["exact checks"] += time.perf_counter() - t
        n_states += int(counts.sum())
        n_eval += evaluated
        n_motions += len(ea)
        n_unc += int(unc.sum())
        n_unc_motions += int((unc > 0).sum())
    total = sum(secs.values())
    print(f"validate {total:.2f} s: " + ", ".join(f"{k} {v:.2f} s ({100 * v / total:.0f} %)" for k, v in secs.items()))
    print(f"motions {n_motions}, states {n_states}, evaluated {n_eval}, uncertified {n_unc} "
          f"(on {n_unc_motions} motions), exact checks {n_exact} (+{st.exact_checks} for the draws)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
