"""The tables computed from a benchmark's results: the rows of results.csv (Fig. 6), legs.csv,
table1.csv and disturbance.csv, the Fig. 6 means over seeds and the PRM / AHMP ratio."""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .config import PAPER_TABLE1_AHMP, PAPER_TABLE1_RRT, BenchConfig
from .protocols import DIST_PLANNERS, FIG6_PLANNERS, DisturbanceRun, Fig6Run, Table1Test
from .records import AHMP as AHMP_KEY
from .records import ASTAR, OMPL_PRM, OMPL_RRT, OMPL_RRTCONNECT

__all__ = [
    "RESULTS_TIMED_COLUMNS",
    "deterministic_results_rows",
    "DIST_COLUMNS",
    "LEGS_COLUMNS",
    "PLANNER_TITLES",
    "RESULTS_COLUMNS",
    "TABLE1_COLUMNS",
    "disturbance_rows",
    "fig6_rows",
    "fig6_table",
    "leg_rows",
    "mean_std",
    "ratio_prm_ahmp",
    "ratio_to_ahmp",
    "table1_rows",
    "write_csv",
]

#: Display names of the Fig. 6 planners.
#: What each planner is called in tables and figures: the paper's "PRM" (PRM + A*) is AHMP's
#: ablation (the same planner, roadmap, search and motion checks, the HMS off); OMPL's og.PRM is a
#: second baseline, named as what it is.
PLANNER_TITLES = {OMPL_PRM: "OMPL og.PRM (2nd baseline)", AHMP_KEY: "AHMP",
                  ASTAR: "PRM + A* (AHMP's ablation, HMS off)", OMPL_RRT: "OMPL RRT",
                  OMPL_RRTCONNECT: "OMPL RRTConnect"}
#: Columns of results.csv (Fig. 6; one row per planner, max_samples, seed and goal count).
RESULTS_COLUMNS = (
    "protocol", "planner", "max_samples", "seed", "goals", "time_s", "legs_solved", "success",
    "path_length", "expansions", "iterations", "roadmap_build_s", "roadmap_vertices", "roadmap_edges",
    "train_time_s", "ompl_milestones", "invalid_paths",
)
#: results.csv columns that are measured times or depend on thread timing (OMPL PRM's milestones).
RESULTS_TIMED_COLUMNS = ("time_s", "roadmap_build_s", "train_time_s", "ompl_milestones")
#: Columns of legs.csv (every Fig. 6 leg).
LEGS_COLUMNS = ("planner", "max_samples", "seed", "leg", "time_s", "solved", "length", "source",
                "expansions", "iterations", "milestones", "capped", "path_digest")
TABLE1_COLUMNS = ("test", "pair", "legs", "error_mean_rad", "error_std_rad", "heave_error_mean_m",
                  "paper_low_rad", "paper_high_rad")
DIST_COLUMNS = ("level", "current_speed", "planner", "legs", "trials", "success_rate", "path_length_mean",
                "min_clearance_median", "train_outcomes", "sources")


def fig6_rows(runs: Sequence[Fig6Run], cfg: BenchConfig) -> list[dict[str, Any]]:
    """results.csv rows: per run, planner and goal count, the cumulative time of the first
    ``goals`` legs and what those legs achieved."""
    rows: list[dict[str, Any]] = []
    for run in sorted(runs, key=lambda r: (r.samples, r.seed)):
        for planner in FIG6_PLANNERS:
            legs = run.legs[planner]
            for n in cfg.goal_counts:
                pre = legs[:n]
                solved = [leg for leg in pre if leg.solved]
                exp = [leg.expansions for leg in pre if leg.expansions is not None]
                its = [leg.iterations for leg in pre if leg.iterations is not None]
                rows.append({
                    "protocol": "fig6",
                    "planner": planner,
                    "max_samples": run.samples,
                    "seed": run.seed,
                    "goals": n,
                    "time_s": float(sum(leg.time_s for leg in pre)),
                    "legs_solved": len(solved),
                    "success": len(solved) == len(pre),
                    "path_length": float(sum(leg.length for leg in solved)),
                    "expansions": int(sum(exp)) if exp else "",
                    "iterations": int(sum(its)) if its else "",
                    "roadmap_build_s": run.build_time_s,
                    "roadmap_vertices": run.n_vertices,
                    "roadmap_edges": run.n_edges,
                    "train_time_s": run.train_time_s if planner == AHMP_KEY else "",
                    "ompl_milestones": pre[-1].milestones if planner == OMPL_PRM and pre else "",
                    "invalid_paths": sum(not leg.valid for leg in pre),
                })
    return rows


def mean_std(values: Iterable[float]) -> tuple[float, float]:
    """Mean and sample standard deviation (0 for one value, nan for none)."""
    v = np.asarray(list(values), dtype=float)
    if v.size == 0:
        return math.nan, math.nan
    return float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else 0.0


def fig6_table(rows: Sequence[Mapping[str, Any]]) -> dict[tuple[str, int, int], dict[str, float]]:
    """Per (planner, max_samples, goals): mean / std of the total time over seeds, success."""
    groups: dict[tuple[str, int, int], list[Mapping[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["planner"], r["max_samples"], r["goals"]), []).append(r)
    out = {}
    for key, rs in groups.items():
        m, s = mean_std(r["time_s"] for r in rs)
        out[key] = {"mean": m, "std": s, "runs": float(len(rs)),
                    "success": sum(r["legs_solved"] for r in rs) / sum(r["goals"] for r in rs)}
    return out


def ratio_to_ahmp(rows: Sequence[Mapping[str, Any]], samples: int, goals: int, other: str = OMPL_PRM,
                  *, with_training: bool = False) -> dict[str, float]:
    """``other`` / AHMP total-time ratio at one (samples, goals) over the seeds (> 1: AHMP faster):
    the ratio of the means, the ratio of the medians, and the median / range of the per-seed
    ratios. ``with_training`` adds AHMP's training time to its totals."""
    by = {(r["planner"], r["seed"]): r for r in rows if r["max_samples"] == samples and r["goals"] == goals}
    seeds = sorted({s for (_, s) in by})

    def ahmp_time(s: int) -> float:
        r = by[(AHMP_KEY, s)]
        extra = r["train_time_s"] if with_training and r["train_time_s"] != "" else 0.0
        return float(r["time_s"]) + float(extra)

    both = [s for s in seeds if (other, s) in by and (AHMP_KEY, s) in by]
    num = [float(by[(other, s)]["time_s"]) for s in both]
    den = [ahmp_time(s) for s in both]
    per = [n / d for n, d in zip(num, den, strict=True) if d > 0]

    def ratio(a: list[float], b: list[float], f: Any) -> float:
        return float(f(a) / f(b)) if a and b and f(b) > 0 else math.nan

    return {"ratio_of_means": ratio(num, den, np.mean), "ratio_of_medians": ratio(num, den, np.median),
            "median_per_seed": float(np.median(per)) if per else math.nan,
            "min_per_seed": float(np.min(per)) if per else math.nan,
            "max_per_seed": float(np.max(per)) if per else math.nan,
            "other_mean_s": float(np.mean(num)) if num else math.nan,
            "ahmp_mean_s": float(np.mean(den)) if den else math.nan}


def ratio_prm_ahmp(rows: Sequence[Mapping[str, Any]], samples: int, goals: int) -> dict[str, float]:
    """OMPL PRM / AHMP total-time ratio at one (samples, goals) (:func:`ratio_to_ahmp`), with
    ``prm_mean_s``."""
    r = ratio_to_ahmp(rows, samples, goals, OMPL_PRM)
    r["prm_mean_s"] = r["other_mean_s"]
    return r


def table1_rows(tests: Sequence[Table1Test]) -> list[dict[str, Any]]:
    """table1.csv rows (one per test and pair), with the paper's range next to them."""
    rows = []
    for t in tests:
        for pair, v in t.pairs.items():
            lo, hi = PAPER_TABLE1_AHMP if pair == "prm_vs_ahmp" else PAPER_TABLE1_RRT
            rows.append({"test": t.test + 1, "pair": pair, "legs": int(v["legs"]), "error_mean_rad": v["mean"],
                         "error_std_rad": v["std"], "heave_error_mean_m": v["heave_mean"],
                         "paper_low_rad": lo, "paper_high_rad": hi})
    return rows


def disturbance_rows(runs: Sequence[DisturbanceRun]) -> list[dict[str, Any]]:
    """disturbance.csv rows (one per level and planner)."""
    rows = []
    for d in runs:
        for p in DIST_PLANNERS:
            src: dict[str, int] = {}
            for s in d.sources[p]:
                src[s or "none"] = src.get(s or "none", 0) + 1
            rows.append({"level": d.level, "current_speed": d.current_speed, "planner": p,
                         "legs": len(d.successes[p]), "trials": d.trials, "success_rate": d.success_rate(p),
                         "path_length_mean": float(np.mean(d.lengths[p])) if d.lengths[p] else math.nan,
                         "min_clearance_median": float(np.median(d.clearances[p])) if d.clearances[p] else math.nan,
                         "train_outcomes": d.train_outcomes,
                         "sources": " ".join(f"{k}={v}" for k, v in sorted(src.items()))})
    return rows


def leg_rows(runs: Sequence[Fig6Run]) -> list[dict[str, Any]]:
    """legs.csv rows."""
    rows = []
    for run in sorted(runs, key=lambda r: (r.samples, r.seed)):
        for p in FIG6_PLANNERS:
            for leg in run.legs[p]:
                rows.append({"planner": p, "max_samples": run.samples, "seed": run.seed, "leg": leg.index,
                             "time_s": leg.time_s, "solved": leg.solved,
                             "length": leg.length if math.isfinite(leg.length) else "",
                             "source": leg.source or "", "expansions": "" if leg.expansions is None else leg.expansions,
                             "iterations": "" if leg.iterations is None else leg.iterations,
                             "milestones": "" if leg.milestones is None else leg.milestones,
                             "capped": leg.capped, "path_digest": leg.digest})
    return rows


def write_csv(path: Path, columns: Sequence[str], rows: Sequence[Mapping[str, Any]]) -> None:
    """Write ``rows`` under the header ``columns`` (missing values empty)."""
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=list(columns))
        w.writeheader()
        for r in rows:
            w.writerow({c: r.get(c, "") for c in columns})


def deterministic_results_rows(rows: Iterable[Mapping[str, Any]]) -> list[tuple[tuple[str, str], ...]]:
    """The part of results.csv rows (as read by :class:`csv.DictReader`) that must not depend on
    ``--jobs`` or the executor: no :data:`RESULTS_TIMED_COLUMNS`, and of OMPL PRM (whose
    background growth races its solution check, see :func:`~ahmp_ompl.bench.runner.deterministic_view`)
    only what it solved. Sorted, so row order does not matter."""
    keep_prm = {"protocol", "planner", "max_samples", "seed", "goals", "legs_solved", "success"}
    out = []
    for r in rows:
        items = [(k, str(v)) for k, v in r.items() if k not in RESULTS_TIMED_COLUMNS]
        if r.get("planner") == OMPL_PRM:
            items = [(k, v) for k, v in items if k in keep_prm]
        out.append(tuple(sorted(items)))
    return sorted(out)
