"""Choose the MuJoCo experiment's strongest current on the TRAINING and VALIDATION scenes only.

For each candidate current, on every training and validation scene of ``bn-mujoco``
(:data:`ahmp_ompl.bench.bn_mujoco.SCENES`; the test scenes are never loaded), the legs of the
protocol are planned by ``prm_shortest`` and by ``clearance_penalty`` (weight
:data:`PILOT_PENALTY_WEIGHT`) and each path is executed ``--executions`` times in MuJoCo with the
protocol's conditions (heading, visibility, station-keeping reading, common random numbers).
Printed per current: the success rate of both, the paired difference, and the share of
executions that failed before the trajectory started (a contact during the warm-up: a failure
whatever the path). The rule (:func:`choose`): the strongest current at which the better of the
two still succeeds at least :data:`PILOT_MIN_SUCCESS` of the time, i.e. the strongest current
where the outcome can still depend on the path.

    PYTHONPATH=$PWD python scripts/mujoco_current_pilot.py --out DIR [--currents 0.2,0.3,...] [--jobs 2]
"""

from __future__ import annotations

import argparse
import csv
import json
import multiprocessing as mp
import os
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path
from typing import Any

#: clearance_penalty's weight in the pilot (the middle of the protocol's validation sweep).
PILOT_PENALTY_WEIGHT = 3.0
#: The strongest current is the strongest candidate at which the better planner still succeeds
#: this often on the training and validation scenes (below it nearly everything fails whatever
#: the path, which is what the last run's 0.8 m/s did: 255 of 288 failures).
PILOT_MIN_SUCCESS = 0.5


def _scene_rows(name: str, split: str, currents: list[float], legs: int, executions: int, samples: int,
                seed: int) -> list[dict[str, Any]]:
    import logging

    from ahmp_ompl.bench.bn_mujoco import (
        BN_MUJOCO,
        _conditions,
        _Executor,
        _load_scene,
        _penalty_planner,
        _row,
    )
    from ahmp_ompl.bench.problem import make_ablation

    logging.getLogger("ahmp_ompl").setLevel(logging.WARNING)
    levels = tuple((f"c{c:.2f}", c) for c in currents)
    cfg = replace(BN_MUJOCO, name="pilot", samples=samples, levels=levels)
    sc = _load_scene(name, cfg, seed, legs)
    ex = _Executor(sc)
    prm = make_ablation(sc.problem.ctx, sc.problem.shared, sc.base)
    pen = _penalty_planner(sc, PILOT_PENALTY_WEIGHT)
    rows = []
    for lv, (lname, c) in enumerate(levels):
        for i in range(len(sc.legs)):
            obs, current, key = _conditions(sc, cfg, seed, lv, i)
            for planner, pname in ((prm, "prm_shortest"), (pen, "clearance_penalty")):
                r = _row(sc, ex, planner, pname, split, (lname, c), i, obs, current, key, executions)
                r.pop("_oks", None)
                rows.append(r)
    return rows


def choose(rows: list[dict[str, Any]]) -> tuple[float, dict[float, dict[str, float]]]:
    """The strongest current of the rule and the per-current table."""
    table: dict[float, dict[str, float]] = {}
    for c in sorted({float(r["current_mps"]) for r in rows}):
        entry: dict[str, float] = {}
        for p in ("prm_shortest", "clearance_penalty"):
            sel = [r for r in rows if float(r["current_mps"]) == c and r["planner"] == p and r["solved"]]
            entry[p] = sum(r["successes"] for r in sel) / max(1, sum(r["executions"] for r in sel))
        entry["legs"] = float(len([r for r in rows if float(r["current_mps"]) == c and r["planner"] == "prm_shortest"]))
        table[c] = entry
    ok = [c for c, e in table.items() if max(e["prm_shortest"], e["clearance_penalty"]) >= PILOT_MIN_SUCCESS]
    return (max(ok) if ok else min(table)), table


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, help="output directory (required, except with --smoke)")
    ap.add_argument("--currents", default="0.2,0.3,0.4,0.5,0.6")
    ap.add_argument("--legs", type=int, default=6, help="legs per scene")
    ap.add_argument("--executions", type=int, default=6)
    ap.add_argument("--samples", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--smoke", action="store_true", help="one training scene, one current, tiny (seconds)")
    args = ap.parse_args()
    from ahmp_ompl.bench.bn_mujoco import SCENES

    currents = [float(c) for c in args.currents.split(",")]
    scenes = [(s, "train") for s in SCENES["train"]] + [(s, "validation") for s in SCENES["validation"]]
    if args.smoke:
        currents, scenes, args.legs, args.executions, args.samples = [0.0, 0.3], scenes[:1], 2, 1, 250
        if args.out is None:
            args.out = Path(tempfile.mkdtemp(prefix="mj_pilot_"))
    if args.out is None:
        ap.error("--out DIR is required")
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.jobs, mp_context=mp.get_context("spawn")) as pool:
        futs = [pool.submit(_scene_rows, s, split, currents, args.legs, args.executions, args.samples, args.seed)
                for s, split in scenes]
        rows = [r for f in futs for r in f.result()]
    strongest, table = choose(rows)
    args.out.mkdir(parents=True, exist_ok=True)
    cols = list(rows[0])
    with (args.out / "current_pilot.csv").open("w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=cols, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    (args.out / "current_pilot.json").write_text(json.dumps(
        {"scenes": [s for s, _ in scenes], "currents": currents, "legs_per_scene": args.legs,
         "executions": args.executions, "rule_min_success": PILOT_MIN_SUCCESS, "strongest_current_mps": strongest,
         "table": {str(c): e for c, e in table.items()}}, indent=2), encoding="utf-8")
    print(f"scenes {', '.join(s for s, _ in scenes)} (training and validation only); load {os.getloadavg()[0]:.1f}; "
          f"{time.perf_counter() - t0:.0f} s")
    print("current (m/s) | legs | prm_shortest | clearance_penalty")
    for c, e in table.items():
        print(f"{c:.2f} | {e['legs']:.0f} | {e['prm_shortest']:.3f} | {e['clearance_penalty']:.3f}")
    print(f"strongest current: {strongest:.2f} m/s (the strongest with a planner at >= {PILOT_MIN_SUCCESS:.0%})")


if __name__ == "__main__":
    main()
