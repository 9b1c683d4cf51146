"""Does learning MuJoCo outcomes make the network a better judge of held-out scenes?

Reads the current pilot's rows (``scripts/mujoco_current_pilot.py``: training and validation
scenes only), teaches a network at the stated priors the outcomes of the TRAINING scenes (every
execution one outcome, in a seeded order) and asks it about the VALIDATION scenes' paths:

* log loss of its P(success) against the observed outcomes (and of the constant base rate);
* calibration: predicted vs observed per bin of the prediction;
* ranking: on the legs where prm_shortest and clearance_penalty took different paths, how often
  the network prefers the path that succeeded more often, and the success gained over
  prm_shortest by picking the path the network prefers.

    PYTHONPATH=$PWD python scripts/mujoco_learning_check.py [--pilot docs/results/bn_mujoco/current_pilot.csv]
"""

from __future__ import annotations

import argparse
import csv
import math
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from ahmp_ompl.belief import BayesianNetwork, Observation, PathFeatures

DEFAULT_PILOT = Path(__file__).resolve().parents[1] / "docs" / "results" / "bn_mujoco" / "current_pilot.csv"
#: Predictions are clipped to [P_CLIP, 1 - P_CLIP] in the log loss.
P_CLIP = 1e-3


def _obs(r: dict[str, Any]) -> Observation:
    return Observation(float(r["current_mps"]), float(r["visibility"]), float(r["skerr_m"]))


def _feats(r: dict[str, Any]) -> PathFeatures:
    return PathFeatures(float(r["length"]), float(r["min_clearance"]))


def _check(net: BayesianNetwork, val: list[dict[str, Any]]) -> dict[str, Any]:
    loss = 0.0
    n = 0
    bins: dict[int, list[float]] = {}
    for r in val:
        p = min(max(net.p_success(_obs(r), _feats(r)), P_CLIP), 1 - P_CLIP)
        e, k = int(r["executions"]), int(r["successes"])
        loss -= k * math.log(p) + (e - k) * math.log(1 - p)
        n += e
        b = bins.setdefault(min(int(p * 5), 4), [0.0, 0.0, 0.0])
        b[0] += p * e
        b[1] += k
        b[2] += e
    by: dict[tuple[str, str, str], dict[str, dict[str, Any]]] = defaultdict(dict)
    for r in val:
        by[(r["scene"], r["current_mps"], r["leg"])][r["planner"]] = r
    legs = [v for v in by.values() if len(v) == 2 and v["prm_shortest"]["digest"] != v["clearance_penalty"]["digest"]]
    gain, agree, decided = 0.0, 0, 0
    for v in legs:
        a, b2 = v["prm_shortest"], v["clearance_penalty"]
        pa, pb = net.p_success(_obs(a), _feats(a)), net.p_success(_obs(b2), _feats(b2))
        pick = b2 if pb > pa else a
        gain += (int(pick["successes"]) - int(a["successes"])) / int(a["executions"])
        d = int(b2["successes"]) - int(a["successes"])
        if d:
            decided += 1
            agree += (d > 0) == (pb > pa)
    return {"log_loss": loss / max(1, n), "bins": {k: (v[0] / v[2], v[1] / v[2], int(v[2])) for k, v in sorted(bins.items())},
            "rank": (agree, decided), "gain_pp": 100 * gain / max(1, len(legs)), "legs": len(legs)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pilot", type=Path, default=DEFAULT_PILOT)
    ap.add_argument("--points", default="0,48,144,288,all", help="outcomes learned at each check")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--smoke", action="store_true", help="two points (seconds)")
    args = ap.parse_args()
    if args.smoke:
        args.points = "0,48"
    with args.pilot.open(encoding="utf-8") as fh:
        rows = [r for r in csv.DictReader(fh) if r["solved"] == "True"]
    train = [r for r in rows if r["split"] == "train"]
    val = [r for r in rows if r["split"] == "validation"]
    samples = []
    for r in train:
        e, k = int(r["executions"]), int(r["successes"])
        samples += [(_obs(r), _feats(r), True)] * k + [(_obs(r), _feats(r), False)] * (e - k)
    order = np.random.default_rng(args.seed).permutation(len(samples))
    base = sum(int(r["successes"]) for r in val) / max(1, sum(int(r["executions"]) for r in val))
    const = -(base * math.log(base) + (1 - base) * math.log(1 - base)) if 0 < base < 1 else 0.0
    print(f"{len(samples)} training outcomes ({len(train)} paths, training scenes); {len(val)} validation paths; "
          f"log loss of the constant base rate {base:.3f}: {const:.3f}")
    print("outcomes | log loss | prefers the better path | gain over prm_shortest (pp) | calibration: bin predicted/observed (executions)")
    for point in args.points.split(","):
        n = len(samples) if point == "all" else min(int(point), len(samples))
        net = BayesianNetwork()
        for i in order[:n]:
            net.update(*samples[i])
        c = _check(net, val)
        cal = "; ".join(f"[{k / 5:.1f},{(k + 1) / 5:.1f}) {p:.2f}/{o:.2f} ({e})" for k, (p, o, e) in c["bins"].items())
        print(f"{n} | {c['log_loss']:.3f} | {c['rank'][0]} of {c['rank'][1]} | {c['gain_pp']:+.1f} "
              f"({c['legs']} legs) | {cal}")


if __name__ == "__main__":
    main()
