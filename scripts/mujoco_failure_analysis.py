"""Why do MuJoCo executions fail? The training and validation rows of a ``bn-mujoco`` run only
(test rows are never read): failures split into contacts and tool errors (the tool ending beyond
the goal tolerance without a contact), the robot links that touched, the rank correlation of a
path's success rate with its features (clearance, length, duration, vehicle offset) and with the
leg's conditions (visibility, station-keeping reading), success per current heading, and, on the
legs where several paths were executed under the same water (validation: one path per weight),
whether the path with more clearance succeeds more often: the question whether failure is
path-level at all.

    python scripts/mujoco_failure_analysis.py [--csv DIR/bn_legs.csv] [--level strong]
    python scripts/mujoco_failure_analysis.py --smoke   # the committed run's CSV
"""

from __future__ import annotations

import argparse
import csv
import math
from collections import defaultdict
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_CSV = ROOT / "docs" / "results" / "bn_mujoco_full" / "bn_legs.csv"
#: The splits this analysis may read (the test scenes stay held out).
SPLITS = ("train", "validation")
#: Width of a heading bin, degrees.
HEADING_BIN_DEG = 45


def _spearman(a: list[float], b: list[float]) -> float:
    """Spearman's rank correlation (average ranks for ties)."""
    def ranks(v: list[float]) -> np.ndarray:
        x = np.asarray(v, dtype=float)
        order = np.argsort(x, kind="stable")
        r = np.empty(len(x))
        r[order] = np.arange(len(x))
        for val in np.unique(x):
            m = x == val
            r[m] = r[m].mean()
        return r
    if len(a) < 3:
        return math.nan
    ra, rb = ranks(a), ranks(b)
    if ra.std() == 0 or rb.std() == 0:
        return math.nan
    return float(np.corrcoef(ra, rb)[0, 1])


def analyse(path: Path, level: str) -> None:
    with path.open(encoding="utf-8") as f:
        rows = [r for r in csv.DictReader(f) if r["split"] in SPLITS and r["solved"] == "True"]
    rows = [r for r in rows if r["level"] == level]
    if not rows:
        raise SystemExit(f"no solved {'/'.join(SPLITS)} rows at level {level!r} in {path}")
    ex = sum(int(r["executions"]) for r in rows)
    ok = sum(int(r["successes"]) for r in rows)
    contact = sum(int(r["contacts"]) for r in rows)
    tool = ex - ok - contact
    print(f"{path} ({', '.join(SPLITS)} only), level {level}: {len(rows)} paths, {ex} executions, "
          f"success {ok / ex:.3f}; failures {ex - ok}: contact {contact} ({contact / max(1, ex - ok):.0%}), "
          f"tool beyond the goal tolerance without contact {tool} ({tool / max(1, ex - ok):.0%})")
    if "contact_links" in rows[0]:
        links: dict[str, int] = defaultdict(int)
        for r in rows:
            for item in filter(None, r["contact_links"].split(";")):
                name, n = item.rsplit(":", 1)
                links[name] += int(n)
        print("  contacts by robot link: " + (", ".join(f"{k} {v}" for k, v in sorted(links.items(), key=lambda kv: -kv[1]))
                                             or "none"))
    rate = [int(r["successes"]) / int(r["executions"]) for r in rows]
    feats = ["min_clearance", "length", "visibility", "skerr_m", "tcp_error_m"]
    feats += [c for c in ("duration_s", "max_offset_m") if c in rows[0]]
    print("  Spearman of a path's success rate with: " + ", ".join(
        f"{c} {_spearman([float(r[c]) for r in rows], rate):+.2f}" for c in feats))
    by_heading: dict[int, list[int]] = defaultdict(lambda: [0, 0])
    for r in rows:
        b = int(float(r["heading_deg"]) // HEADING_BIN_DEG * HEADING_BIN_DEG)
        by_heading[b][0] += int(r["executions"])
        by_heading[b][1] += int(r["successes"])
    print("  success by current heading (deg): " + ", ".join(
        f"[{b}, {b + HEADING_BIN_DEG}) {s / n:.2f} ({n})" for b, (n, s) in sorted(by_heading.items())))
    # several paths under the same water: the legs whose rows carry different paths
    legs: dict[tuple[str, str, str], dict[str, tuple[float, float]]] = defaultdict(dict)
    for r in rows:
        legs[(r["scene"], r["split"], r["leg"])][r["digest"]] = (float(r["min_clearance"]),
                                                                  int(r["successes"]) / int(r["executions"]))
    d_clear, d_rate = [], []
    for paths in legs.values():
        if len(paths) < 2:
            continue
        ps = sorted(paths.values())
        d_clear.append(ps[-1][0] - ps[0][0])
        d_rate.append(ps[-1][1] - ps[0][1])
    if d_clear:
        print(f"  legs with >= 2 paths: {len(d_clear)}; the widest-clearance path minus the tightest: clearance "
              f"{np.mean(d_clear):+.3f} m, success {100 * np.mean(d_rate):+.1f} pp (mean), "
              f"{sum(d > 0 for d in d_rate)} better / {sum(d < 0 for d in d_rate)} worse / "
              f"{sum(d == 0 for d in d_rate)} equal")
    else:
        print("  no leg has two different paths")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--csv", type=Path, default=DEFAULT_CSV, help="a bn-mujoco run's bn_legs.csv")
    ap.add_argument("--level", default="strong", help="the level to analyse (default strong)")
    ap.add_argument("--smoke", action="store_true", help="the committed run's CSV at both levels")
    args = ap.parse_args()
    if not args.csv.is_file():
        raise SystemExit(f"no such file: {args.csv}")
    for level in (("calm", "strong") if args.smoke else (args.level,)):
        analyse(args.csv, level)


if __name__ == "__main__":
    main()
