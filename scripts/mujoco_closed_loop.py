"""The operator's closed loop through the command line, executed in MuJoCo: for each round,
``ahmp plan`` (AHMP with an experience store, the evidence of the round) -> ``ahmp simulate
--engine mujoco`` (the planned trajectory, the round's current) -> ``ahmp record`` (the outcome
into the store's network) -> the next round plans again from the same store.

Rounds alternate a strong current and calm water on one gap-crossing leg, so the output shows
what the recorded outcomes change: the path's length and clearance per round, where the answer
came from (search or reuse) and the MuJoCo outcome.

    PYTHONPATH=$PWD python scripts/mujoco_closed_loop.py --out DIR [--rounds 6] [--samples 1500]
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

from ahmp_ompl.cli.main import run
from ahmp_ompl.resources import data_dir

START = "0.824,1.580,2.444,2.627,0.826"  # gap_goals.yaml port[0]
GOAL = "1.420,4.791,2.144,2.219,1.804"  # gap_goals.yaml starboard[0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", type=Path, help="output folder (required unless --smoke: then a temporary one)")
    ap.add_argument("--rounds", type=int, default=6)
    ap.add_argument("--samples", type=int, default=1500)
    ap.add_argument("--strong", type=float, default=0.6, help="current of the rough rounds, m/s")
    ap.add_argument("--smoke", action="store_true", help="two rounds on a 300-milestone roadmap")
    args = ap.parse_args()
    if args.smoke:
        args.rounds, args.samples = 2, 300
        args.out = args.out or Path(tempfile.mkdtemp(prefix="ahmp-closed-loop-"))
    if args.out is None:
        ap.error("--out is required (or --smoke)")
    args.out.mkdir(parents=True, exist_ok=True)
    scene = str(data_dir() / "scenes" / "gap.yaml")
    store = str(args.out / "store.sqlite")
    rows = []
    for k in range(args.rounds):
        current = args.strong if k % 2 == 0 else 0.0
        plan_json, traj, sim_json = (args.out / f"plan{k}.json", args.out / f"traj{k}.json", args.out / f"sim{k}.json")
        code = run(["plan", "--scene", scene, "--planner", "ahmp", "--store", store, "--samples", str(args.samples),
                    "--start", START, "--goal", GOAL, "--evidence", f"current={current}", "--w-uncertainty", "3",
                    "--seed", "0", "--json", str(plan_json), "--trajectory", str(traj)])
        if code != 0:
            raise SystemExit(f"round {k}: ahmp plan exited {code}")
        plan = json.loads(plan_json.read_text())
        run(["simulate", "--engine", "mujoco", "--trajectory", str(traj), "--scene", scene, "--current",
             f"{current},90", "--seed", str(k), "--json", str(sim_json)])
        sim = json.loads(sim_json.read_text())
        pid = plan.get("primitive_id")
        if pid is not None:
            outcomes = args.out / f"outcome{k}.json"
            outcomes.write_text(json.dumps([{"primitive": pid, "success": bool(sim["success"]), "current": current,
                                             "visibility": 1.0, "skerr": sim["station_keeping_error_m"]}]))
            if run(["record", "--scene", scene, "--store", store, "--outcomes", str(outcomes)]) != 0:
                raise SystemExit(f"round {k}: ahmp record failed")
        rows.append({"round": k, "current": current, "source": plan.get("source"), "primitive": pid,
                     "length": plan.get("path_length"), "success": sim["success"], "contact_pairs": sim["contact_pairs"],
                     "tcp_error_m": round(sim["tcp_error_m"], 3)})
        print(json.dumps(rows[-1]))
    (args.out / "closed_loop.json").write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
