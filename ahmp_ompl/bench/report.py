"""The benchmark's outputs: the CSV files, results.json, the OMPL logs and their database, the
figures (Fig. 6, disturbance), summary.md, the results page (docs/results.md) and the whole
result as data (``bench_result.json``, read back by ``ahmp bench --rewrite``: :mod:`.result_file`)."""

from __future__ import annotations

import json
import math
import os
import shutil
from collections.abc import Mapping, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from ..collision.rule import DEFAULT_MOTION_RESOLUTION
from ..jsonutil import jsonable
from .config import (
    PAPER,
    PAPER_AHMP_30K_S,
    PAPER_PRM_5K_S,
    PAPER_PRM_30K_S,
    PAPER_RATIO_30K,
    PAPER_TABLE1_AHMP,
    PAPER_TABLE1_RRT,
    BenchConfig,
)
from .figures import saved_figure
from .ompl_log import fig6_logs, load_logs_into_sqlite
from .protocols import (
    DIST_BN,
    DIST_NOBN,
    DIST_PLANNERS,
    DIST_PRM,
    DIST_TITLES,
    FIG6_PLANNERS,
    DisturbanceRun,
)
from .records import AHMP as AHMP_KEY
from .records import ASTAR, OMPL_PRM, OMPL_RRT, OMPL_RRTCONNECT
from .result_file import RESULT_FILE, load_result, save_result
from .runner import BenchResult
from .tables import (
    DIST_COLUMNS,
    LEGS_COLUMNS,
    PLANNER_TITLES,
    RESULTS_COLUMNS,
    TABLE1_COLUMNS,
    disturbance_rows,
    fig6_rows,
    fig6_table,
    leg_rows,
    mean_std,
    ratio_prm_ahmp,
    ratio_to_ahmp,
    table1_rows,
    write_csv,
)

__all__ = [
    "RESULT_FILE",
    "load_result",
    "plot_disturbance",
    "leg_sources",
    "plot_fig6",
    "results_markdown",
    "summary_markdown",
    "write_outputs",
    "write_results_doc",
]



#: Fig. 6's curves in legend order: the paper's PRM + A* (AHMP's ablation) and AHMP, then the
#: second baseline OMPL og.PRM and the tree planners.
FIG6_CURVES = (ASTAR, AHMP_KEY, OMPL_PRM, OMPL_RRT, OMPL_RRTCONNECT)


def plot_fig6(rows: Sequence[Mapping[str, Any]], cfg: BenchConfig, path: Path) -> None:
    """The paper's Fig. 6: total time vs number of goals, one colour per max_samples, one marker
    per planner (mean over seeds, error bars one standard deviation)."""
    with saved_figure(path, (8, 5.5)) as (_, ax):
        _draw_fig6(ax, fig6_table(rows), cfg)


def _draw_fig6(ax: Any, table: Mapping[tuple[str, int, int], Mapping[str, float]], cfg: BenchConfig) -> None:
    """Fig. 6's lines (log-log), ticks and the two legends (sizes, planners) on ``ax``."""
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    colours = plt.get_cmap("viridis")(np.linspace(0.0, 0.85, len(cfg.samples)))
    # the paper's two curves first, as in its figure: "PRM" (PRM + A*: AHMP's ablation) solid, AHMP
    # dashed; OMPL's og.PRM is a curve of its own (a second baseline), then the tree planners
    markers = {ASTAR: "o", AHMP_KEY: "s", OMPL_PRM: "D", OMPL_RRT: "^", OMPL_RRTCONNECT: "v"}
    styles: dict[str, Any] = {ASTAR: "-", AHMP_KEY: "--", OMPL_PRM: (0, (1, 1)), OMPL_RRT: ":", OMPL_RRTCONNECT: "-."}
    for ci, s in enumerate(cfg.samples):
        for p in FIG6_CURVES:
            xs = list(cfg.goal_counts)
            m = np.array([table[(p, s, g)]["mean"] for g in xs])
            sd = np.array([table[(p, s, g)]["std"] for g in xs])
            ax.errorbar(xs, m, yerr=sd, color=colours[ci], marker=markers[p], linestyle=styles[p],
                        markersize=6, capsize=2, linewidth=1.2)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xticks(list(cfg.goal_counts))
    ax.set_xticklabels([str(g) for g in cfg.goal_counts])
    ax.set_xlabel("number of goals in the sequence")
    ax.set_ylabel("total planning time (s)")
    ax.set_title(f"Fig. 6 protocol, UVMS tank (mean of seeded runs, config '{cfg.name}')")
    ax.grid(True, which="both", alpha=0.3)
    size_handles = [Line2D([], [], color=colours[i], linewidth=3, label=f"{s:,} samples")
                    for i, s in enumerate(cfg.samples)]
    planner_handles = [Line2D([], [], color="k", marker=markers[p], linestyle=styles[p], label=PLANNER_TITLES[p])
                       for p in FIG6_CURVES]
    leg1 = ax.legend(handles=size_handles, loc="upper left", fontsize=8, title="max_samples")
    ax.add_artist(leg1)
    ax.legend(handles=planner_handles, loc="lower right", fontsize=8, title="planner")


def plot_disturbance(runs: Sequence[DisturbanceRun], path: Path) -> None:
    """Success rate per current level and planner (bars) with mean path length annotated."""
    width = 0.8 / len(DIST_PLANNERS)
    x = np.arange(len(runs))
    with saved_figure(path, (7, 4.5)) as (_, ax):
        for k, p in enumerate(DIST_PLANNERS):
            rates = [100 * d.success_rate(p) for d in runs]
            bars = ax.bar(x + (k - 1) * width, rates, width, label=DIST_TITLES[p])
            for b, d in zip(bars, runs, strict=True):
                mean_len = float(np.mean(d.lengths[p])) if d.lengths[p] else math.nan
                ax.annotate(f"{mean_len:.2f}", (b.get_x() + b.get_width() / 2, b.get_height()), ha="center",
                            va="bottom", fontsize=7)
        ax.set_xticks(x)
        ax.set_xticklabels([f"{d.level}\n{d.current_speed:g} m/s" for d in runs])
        ax.set_ylabel("execution success (%)")
        ax.set_ylim(0, 110)
        ax.set_title("Disturbance simulator: success (bars), mean path length (labels)")
        ax.legend(fontsize=8, loc="lower left")


def _fmt(x: float, digits: int = 3) -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.{digits}f}"


def _fig6_section(result: BenchResult, figures: str) -> list[str]:
    """summary.md's Fig. 6 part: the table, the ratio, roadmap construction, re-checks."""
    cfg = result.config
    rows = fig6_rows(result.fig6, cfg)
    table = fig6_table(rows)
    out: list[str] = []
    red = ", ".join(f"{n} seeds at {s:,}" for s, n in cfg.seeds_at)
    out += ["## Fig. 6: total planning time of a goal sequence", "",
            f"Roadmap sizes {', '.join(f'{s:,}' for s in cfg.samples)}; {cfg.seeds} seeded runs per size"
            + (f" (reduced: {red})" if red else "") + f"; goal counts {', '.join(map(str, cfg.goal_counts))} "
            f"(prefixes of one {cfg.n_goals}-goal sequence per size, seed and planner; start = previous goal). "
            f"AHMP is trained first on the 10 tank goals x {cfg.train_cycles} (its own row); the test goals lie "
            f"{cfg.goal_radius[0]}-{cfg.goal_radius[1]} rad from them. RRT / RRTConnect: at most max_samples "
            "iterations per leg (an unsolved leg fails; its time counts). AHMP, its ablation (HMS off) and "
            "OMPL PRM take turns leg by leg (the order runs through the six permutations); OMPL's planners are given "
            "`ob.timedPlannerTerminationCondition` (`solve(seconds)` adds about 0.9 ms per call). Mean ± std "
            "over seeds, seconds; roadmap construction is not included (table below).", "",
            f"![Fig. 6]({figures}fig6.png)", ""]
    head = ("| max_samples | goals | " + " | ".join(PLANNER_TITLES[p] for p in FIG6_CURVES)
            + " | ablation (PRM + A*) / AHMP (means, medians) | OMPL og.PRM / AHMP (means, medians) |")
    out += [head, "|" + "---|" * (4 + len(FIG6_CURVES))]
    for s in cfg.samples:
        for g in cfg.goal_counts:
            cells = []
            for p in FIG6_CURVES:
                v = table[(p, s, g)]
                fail = "" if v["success"] == 1.0 else f" ({100 * v['success']:.0f}% solved)"
                cells.append(f"{_fmt(v['mean'], 4)} ± {_fmt(v['std'], 4)}{fail}")
            r = ratio_to_ahmp(rows, s, g, OMPL_PRM)
            a = ratio_to_ahmp(rows, s, g, ASTAR)
            out.append(f"| {s:,} | {g} | " + " | ".join(cells)
                       + f" | {_fmt(a['ratio_of_means'], 2)}x, {_fmt(a['ratio_of_medians'], 2)}x"
                       + f" | {_fmt(r['ratio_of_means'], 2)}x, {_fmt(r['ratio_of_medians'], 2)}x |")
        runs = [x for x in result.fig6 if x.samples == s]
        tm, ts = mean_std(x.train_time_s for x in runs)
        legs = runs[0].train_legs if runs else 0
        cells = [f"{tm:.4f} ± {ts:.4f}" if p == AHMP_KEY else "-" for p in FIG6_CURVES]
        out.append(f"| {s:,} | AHMP training ({legs} legs, not in the totals above) | " + " | ".join(cells) + " | | |")
    out.append("")
    s_top, g_top = cfg.samples[-1], cfg.n_goals
    r = ratio_to_ahmp(rows, s_top, g_top, OMPL_PRM)
    a = ratio_to_ahmp(rows, s_top, g_top, ASTAR)
    rt = ratio_to_ahmp(rows, s_top, g_top, OMPL_PRM, with_training=True)
    out += [f"**AHMP vs its ablation (PRM+A*, HMS off) at {s_top:,} samples, {g_top} goals: "
            f"{_fmt(a['ratio_of_means'], 2)}x** (ablation / AHMP, ratio of the means over seeds; of the medians "
            f"{_fmt(a['ratio_of_medians'], 2)}x; {leg_sources(result, s_top, g_top)}): the paper's comparison, "
            f"whose PRM + A* / AHMP at 30,000 samples "
            f"is {PAPER_RATIO_30K}x (PRM {PAPER_PRM_30K_S} s, AHMP {PAPER_AHMP_30K_S} s; PRM {PAPER_PRM_5K_S} s "
            f"at 5,000). Second baseline, OMPL's og.PRM / AHMP: {_fmt(r['ratio_of_means'], 2)}x (means; of the "
            f"medians {_fmt(r['ratio_of_medians'], 2)}x; per seed median {_fmt(r['median_per_seed'], 2)}x, range "
            f"{_fmt(r['min_per_seed'], 2)}-{_fmt(r['max_per_seed'], 2)}x; PRM {_fmt(r['other_mean_s'], 4)} s, AHMP "
            f"{_fmt(r['ahmp_mean_s'], 4)} s; with AHMP's training legs counted {_fmt(rt['ratio_of_means'], 2)}x "
            "means): OMPL's PRM pays Python validity callbacks and grows its roadmap during queries.", ""]
    out += ["Roadmap construction (PRM's seeded roadmap built in batches, seconds, mean ± std over seeds) and AHMP's "
            "training phase:", "", "| max_samples | build s | vertices | edges | AHMP training s | OMPL PRM milestones after the sequence |",
            "|---|---|---|---|---|---|"]
    for s in cfg.samples:
        runs = [x for x in result.fig6 if x.samples == s]
        bm, bs = mean_std(x.build_time_s for x in runs)
        tm, ts = mean_std(x.train_time_s for x in runs)
        out.append(f"| {s:,} | {bm:.2f} ± {bs:.2f} | {np.mean([x.n_vertices for x in runs]):.0f} | "
                   f"{np.mean([x.n_edges for x in runs]):.0f} | {tm:.3f} ± {ts:.3f} | "
                   f"{np.mean([x.ompl_milestones_after for x in runs]):.0f} |")
    n_legs = sum(len(ls) for run in result.fig6 for ls in run.legs.values())
    invalid = {p: sum(not leg.valid for run in result.fig6 for leg in run.legs[p]) for p in FIG6_PLANNERS}
    capped = sum(leg.capped for run in result.fig6 for ls in run.legs.values() for leg in ls)
    per = ", ".join(f"{PLANNER_TITLES[p]} {n}" for p, n in invalid.items())
    out += ["", f"Returned paths failing the dense re-check (a quarter of the {DEFAULT_MOTION_RESOLUTION:g} rad motion "
            "resolution) "
            f"among the {n_legs} legs: {sum(invalid.values())} ({per}). Tree-planner legs stopped by the "
            f"wall-time cap ({cfg.tree_time_cap_s:g} s): {capped}.", ""]
    return out

def _table1_section(result: BenchResult, figures: str) -> list[str]:
    """summary.md's Table I part."""
    cfg = result.config
    out: list[str] = []
    out += ["## Table I: PRM's trajectories vs AHMP's and RRT's", "",
            f"{len(result.table1)} tests of {cfg.table_goals} consecutive goals on a {cfg.table_samples:,}-milestone "
            f"roadmap; Ruckig trajectories resampled at {cfg.table_points} points of normalized time; mean ± std "
            "of |q_PRM - q_X| over the 4 arm joints (rad), heave (m) separately.", "",
            "| test | PRM vs AHMP (rad) | PRM vs RRT (rad) | PRM vs RRT shortcut (rad) | heave AHMP / RRT (m) |",
            "|---|---|---|---|---|"]
    for t in result.table1:
        a, b, c = t.pairs["prm_vs_ahmp"], t.pairs["prm_vs_rrt"], t.pairs["prm_vs_rrt_shortcut"]
        out.append(f"| {t.test + 1} | {_fmt(a['mean'])} ± {_fmt(a['std'])} | {_fmt(b['mean'])} ± {_fmt(b['std'])} | "
                   f"{_fmt(c['mean'])} ± {_fmt(c['std'])} | {_fmt(a['heave_mean'])} / {_fmt(b['heave_mean'])} |")
    if result.table1:
        means = {k: [t.pairs[k]["mean"] for t in result.table1]
                 for k in ("prm_vs_ahmp", "prm_vs_rrt", "prm_vs_rrt_shortcut")}
        out.append("| range over tests | " + " | ".join(
            f"{_fmt(float(np.nanmin(v)), 2)}-{_fmt(float(np.nanmax(v)), 2)}" for v in means.values()) + " | |")
    out.append(f"| paper | {PAPER_TABLE1_AHMP[0]}-{PAPER_TABLE1_AHMP[1]} | {PAPER_TABLE1_RRT[0]}-{PAPER_TABLE1_RRT[1]} | | |")
    return out

def _disturbance_section(result: BenchResult, figures: str) -> list[str]:
    """summary.md's disturbance part."""
    cfg = result.config
    out: list[str] = []
    out += ["", "## Disturbance experiment", "",
            f"{cfg.disturbance_samples:,}-milestone roadmap; {cfg.disturbance_train_legs} training legs x "
            f"{cfg.disturbance_train_executions} executions (half calm, half at the level's current); "
            f"{cfg.disturbance_test_legs} test legs, each path executed {cfg.disturbance_trials} times "
            "(same random stream for the three planners). AHMP with BN: `w_uncertainty = 5`, `use_belief`; "
            "AHMP without BN: `use_belief = False`, `w_uncertainty = 0` (the HMS on path length); PRM: A* on the "
            "same roadmap with the HMS off (the shortest roadmap path, as PRM + A* answers on a fixed roadmap). "
            "Success rate over all executions; length = mean joint-space path length.", "", f"![disturbance]({figures}disturbance.png)", "",
            "| level | current m/s | " + " | ".join(f"{DIST_TITLES[p]} success / length" for p in DIST_PLANNERS) + " |",
            "|---|---|" + "---|" * len(DIST_PLANNERS)]
    for d in result.disturbance:
        cells = [f"{100 * d.success_rate(p):.1f}% / {np.mean(d.lengths[p]) if d.lengths[p] else math.nan:.3f}"
                 for p in DIST_PLANNERS]
        out.append(f"| {d.level} | {d.current_speed:g} | " + " | ".join(cells) + " |")
    return out

def summary_markdown(result: BenchResult, *, figures: str = "", title: str | None = None) -> str:
    """summary.md: the definitions, the Fig. 6 table and ratios, Table I and the disturbance table,
    each next to the paper's numbers. ``figures`` prefixes the image paths (e.g. ``results/``)."""
    cfg = result.config
    m = result.machine
    out = [title or f"# ahmp bench --config {cfg.name}", ""]
    out += [f"Command: `{result.command or f'ahmp bench --config {cfg.name} --seed {result.seed} --jobs {result.jobs}'}`",
            "",
            f"Machine: {m.get('cpus')} cores ({m.get('cpu', 'unknown CPU')}), host {m.get('hostname')}; "
            f"Python {m.get('python')}, OMPL {m.get('ompl')}, pinocchio {m.get('pin')}, coal {m.get('coal')}, "
            f"ruckig {m.get('ruckig')}; source digest {m.get('source_sha1')} (ahmp_ompl/**/*.py + urdf/). Load average (1/5/15 min) at start {m.get('load_start')}, at end "
            f"{m.get('load_end')}. {result.jobs} worker process(es); wall time {result.wall_time_s:.0f} s. "
            "All numbers are from this one run.", ""]
    out += _fig6_section(result, figures)
    out += _table1_section(result, figures)
    out += _disturbance_section(result, figures)
    out += ["", "Files: results.csv (Fig. 6 rows), legs.csv, table1.csv, disturbance.csv, results.json, "
            "ompl_logs/*.log (OMPL benchmark logs), benchmark.db (the logs loaded by "
            "ompl.tools.readBenchmarkLog; `plannerarena benchmark.db`), fig6.png, disturbance.png.", ""]
    return "\n".join(out)


def _median_iterations(result: BenchResult, planner: str) -> float:
    its = [leg.iterations for run in result.fig6 for leg in run.legs[planner] if leg.iterations is not None]
    return float(np.median(its)) if its else math.nan


def _unsolved(result: BenchResult, planner: str, samples: int) -> int:
    return sum(not leg.solved for run in result.fig6 if run.samples == samples for leg in run.legs[planner])


def leg_sources(result: BenchResult, samples: int, goals: int) -> str:
    """How AHMP answered the first ``goals`` legs of every run at ``samples``: ``"N of M legs
    direct motions (reuse a, highway b, search c)"`` (a direct motion needs neither memory nor
    search, so it adds to both planners alike and dilutes the ratio)."""
    src: dict[str, int] = {}
    for run in result.fig6:
        if run.samples == samples:
            for leg in run.legs[AHMP_KEY][:goals]:
                k = leg.source or "unsolved"
                src[k] = src.get(k, 0) + 1
    total = sum(src.values())
    rest = ", ".join(f"{k} {v}" for k, v in sorted(src.items()) if k != "direct")
    return f"{src.get('direct', 0)} of {total} AHMP legs direct motions" + (f" ({rest})" if rest else "")


def _first_sources(result: BenchResult, samples: int) -> str:
    src: dict[str, int] = {}
    for run in result.fig6:
        if run.samples == samples and run.legs[AHMP_KEY]:
            k = run.legs[AHMP_KEY][0].source or "unsolved"
            src[k] = src.get(k, 0) + 1
    return ", ".join(f"{k} {v}" for k, v in sorted(src.items()))


def _closeness(values: Sequence[float], paper: tuple[float, float]) -> str:
    lo, hi = float(np.nanmin(values)), float(np.nanmax(values))
    if hi < paper[0]:
        return "more closely than in the paper"
    if lo > paper[1]:
        return "less closely than in the paper"
    return "about as closely as in the paper"


def _fastest(table: Mapping[tuple[str, int, int], Mapping[str, float]], samples: int, goals: int) -> str:
    return min(FIG6_PLANNERS, key=lambda p: table[(p, samples, goals)]["mean"])


def _length_ratio_line(result: BenchResult, samples: int) -> str:
    """A bullet comparing AHMP's path lengths with OMPL PRM's on the same Fig. 6 legs."""
    ratios = []
    for run in result.fig6:
        if run.samples != samples:
            continue
        a, p = run.legs.get("ahmp", []), run.legs.get("ompl_prm", [])
        for la, lp in zip(a, p, strict=False):
            if la.solved and lp.solved and lp.length > 0:
                ratios.append(la.length / lp.length)
    if not ratios:
        return "- (no legs to compare path lengths)"
    arr = np.asarray(ratios)
    why = ("AHMP's paths are shorter where its highway paths take straight shortcuts past the ramp "
           "corners, which a roadmap path cannot" if np.median(arr) < 1.0 else
           "AHMP's highways trade some length for the search they skip")
    return (f"- Path length AHMP / OMPL PRM on the same legs at {samples:,} samples: median "
            f"{np.median(arr):.3f}, mean {arr.mean():.3f}, max {arr.max():.3f} over {arr.size} legs ({why}).")


def results_markdown(result: BenchResult, *, figures: str = "results/") -> str:
    """docs/results.md: how the run compares with the paper (numbers computed from ``result``),
    then the full summary (:func:`summary_markdown`) with image paths under ``figures``."""
    cfg = result.config
    rows = fig6_rows(result.fig6, cfg)
    table = fig6_table(rows)
    s_lo, s_hi, g_hi = cfg.samples[0], cfg.samples[-1], cfg.n_goals
    r_top = ratio_to_ahmp(rows, s_hi, g_hi, OMPL_PRM)
    r_train = ratio_to_ahmp(rows, s_hi, g_hi, OMPL_PRM, with_training=True)
    r_abl = ratio_to_ahmp(rows, s_hi, g_hi, ASTAR)
    r_small = ratio_prm_ahmp(rows, s_lo, cfg.goal_counts[0])
    prm_lo, prm_hi = table[(OMPL_PRM, s_lo, g_hi)]["mean"], table[(OMPL_PRM, s_hi, g_hi)]["mean"]
    a_lo, a_hi = table[(AHMP_KEY, s_lo, g_hi)]["mean"], table[(AHMP_KEY, s_hi, g_hi)]["mean"]
    t1 = {k: [t.pairs[k]["mean"] for t in result.table1] for k in ("prm_vs_ahmp", "prm_vs_rrt", "prm_vs_rrt_shortcut")}

    def rng(v: list[float]) -> str:
        return f"{_fmt(float(np.nanmin(v)), 2)}-{_fmt(float(np.nanmax(v)), 2)} rad" if v else "-"

    reductions = ("none: the full protocol ran" if not cfg.seeds_at and cfg == PAPER
                  else f"config '{cfg.name}' differs from the paper protocol: {cfg}")
    out = ["# Results: the paper's experiments against OMPL's planners", "",
           f"Generated by `ahmp bench --rewrite --doc` from ONE run of `{result.command}` "
           f"({result.machine.get('cpus')} cores, {result.machine.get('cpu', 'unknown CPU')}, "
           f"{result.jobs} worker processes, {result.wall_time_s / 60:.1f} min wall). "
           f"Reductions: {reductions}. Timings are from this single run on a shared machine "
           f"(load average at start {result.machine.get('load_start')}, at end {result.machine.get('load_end')}); "
           "the paths, successes and errors do not depend on the load or on --jobs. Source digest "
           f"{result.machine.get('source_sha1')} (SHA-1 of ahmp_ompl/**/*.py and the shipped urdf/ at the run).", "",
           "Reproduce: `ahmp bench --config paper --out bench-paper --jobs 2` (or "
           "`python scripts/reproduce_paper.py --out bench-paper --jobs 2`), then "
           "`ahmp bench --config paper --out bench-paper --rewrite --doc docs/results.md`.", "",
           "## Against the paper", "",
           f"- **AHMP vs its ablation (PRM+A*, HMS off) at {s_hi:,} samples, {g_hi} goals: "
           f"{_fmt(r_abl['ratio_of_means'], 2)}x** (ablation / AHMP, ratio of the means over seeds; of the medians "
           f"{_fmt(r_abl['ratio_of_medians'], 2)}x; {leg_sources(result, s_hi, g_hi)}) vs the paper's PRM + A* / "
           f"AHMP **{PAPER_RATIO_30K}x** "
           f"({PAPER_PRM_30K_S} s / {PAPER_AHMP_30K_S} s). Second baseline, OMPL's og.PRM / AHMP: "
           f"{_fmt(r_top['ratio_of_means'], 2)}x (means; of the medians {_fmt(r_top['ratio_of_medians'], 2)}x; per "
           f"seed {_fmt(r_top['min_per_seed'], 2)}-{_fmt(r_top['max_per_seed'], 2)}x; with AHMP's training legs "
           f"counted {_fmt(r_train['ratio_of_means'], 2)}x).",
           _length_ratio_line(result, s_hi),
           f"- Absolute times are {PAPER_PRM_30K_S / prm_hi:.0f}x below the paper's: OMPL PRM + A* takes {_fmt(prm_hi, 3)} s for "
           f"{g_hi} goals at {s_hi:,} samples (paper {PAPER_PRM_30K_S} s) and {_fmt(prm_lo, 3)} s at {s_lo:,}; "
           f"its time does not follow the roadmap's size ({_fmt(prm_hi / prm_lo, 2)}x from {s_lo:,} to {s_hi:,}, "
           f"paper {PAPER_PRM_30K_S / PAPER_PRM_5K_S:.0f}x from 5,000 to 30,000): OMPL's A* is C++, and a "
           "query's time goes mostly to validity checks (docs/benchmarks.md), fewer where the roadmap is "
           f"denser. AHMP takes {_fmt(a_lo, 3)} s at {s_lo:,} and {_fmt(a_hi, 3)} s at {s_hi:,} samples "
           f"for {g_hi} goals.",
           f"- At {s_lo:,} samples and {cfg.goal_counts[0]} goal the paper has plain PRM + A* slightly faster; "
           f"here AHMP is {_fmt(r_small['ratio_of_means'], 1)}x faster (AHMP's first legs, by source: "
           f"{_first_sources(result, s_lo)}).",
           f"- Fastest planner for {g_hi} goals: " + ", ".join(
               f"{PLANNER_TITLES[_fastest(table, s, g_hi)]} at {s:,}" for s in cfg.samples)
           + f". Median iterations per leg: RRTConnect {_median_iterations(result, OMPL_RRTCONNECT):.0f}, RRT "
           f"{_median_iterations(result, OMPL_RRT):.0f}; legs RRT left unsolved within its budget: "
           + ", ".join(f"{_unsolved(result, OMPL_RRT, s)} at {s:,}" for s in cfg.samples) + " (of "
           + f"{cfg.n_goals * cfg.seeds_for(s_lo)} per size).",
           f"- Table I: PRM vs AHMP {rng(t1['prm_vs_ahmp'])} over the {len(result.table1)} tests (paper "
           f"{PAPER_TABLE1_AHMP[0]}-{PAPER_TABLE1_AHMP[1]} rad): AHMP replicates PRM's paths "
           f"{_closeness(t1['prm_vs_ahmp'], PAPER_TABLE1_AHMP)}. PRM vs RRT {rng(t1['prm_vs_rrt'])} (paper {PAPER_TABLE1_RRT[0]}-"
           f"{PAPER_TABLE1_RRT[1]} rad); with RRT's path shortcut first, {rng(t1['prm_vs_rrt_shortcut'])}.",
           ]
    if result.disturbance:
        d = result.disturbance[-1]
        ls = {p: float(np.mean(d.lengths[p])) for p in DIST_PLANNERS if d.lengths[p]}
        gain = d.success_rate(DIST_BN) - d.success_rate(DIST_PRM)
        verdict = ("the BN's safer-looking detours buy more successful executions" if gain > 0 else
                   "the BN's detours buy no more successful executions than PRM's shortest paths" if gain == 0 else
                   "the BN's detours succeed LESS often than PRM's shortest paths")
        out.append(f"- Disturbance, {d.level} current ({d.current_speed:g} m/s): success AHMP with BN "
                   f"{100 * d.success_rate(DIST_BN):.1f}%, without BN {100 * d.success_rate(DIST_NOBN):.1f}%, PRM "
                   f"{100 * d.success_rate(DIST_PRM):.1f}%; the BN's paths are "
                   f"{100 * (ls.get(DIST_BN, math.nan) / ls.get(DIST_PRM, math.nan) - 1):+.0f}% longer: {verdict} "
                   "(all levels in the table below). The paper reports no numbers for this experiment.")
    out.append("")
    body = summary_markdown(result, figures=figures, title="## The run in full")
    out.append(body.replace("\n## ", "\n### "))
    return "\n".join(out)


def write_results_doc(result: BenchResult, out_dir: str | os.PathLike[str], doc: str | os.PathLike[str]) -> Path:
    """Write ``doc`` (docs/results.md) from ``result`` and copy the figures of ``out_dir`` into a
    ``results/`` folder next to it."""
    path = Path(doc)
    fig_dir = path.parent / "results"
    fig_dir.mkdir(parents=True, exist_ok=True)
    for name in ("fig6.png", "disturbance.png"):
        src = Path(out_dir) / name
        if src.is_file():
            shutil.copyfile(src, fig_dir / name)
    path.write_text(results_markdown(result, figures="results/"), encoding="utf-8")
    return path


def write_outputs(result: BenchResult, out_dir: str | os.PathLike[str]) -> dict[str, Path]:
    """Write every output file into ``out_dir`` (created) and return them by name."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    cfg = result.config
    rows = fig6_rows(result.fig6, cfg)
    files: dict[str, Path] = {}
    files["results.csv"] = out / "results.csv"
    write_csv(files["results.csv"], RESULTS_COLUMNS, rows)
    files["legs.csv"] = out / "legs.csv"
    write_csv(files["legs.csv"], LEGS_COLUMNS, leg_rows(result.fig6))
    files["table1.csv"] = out / "table1.csv"
    write_csv(files["table1.csv"], TABLE1_COLUMNS, table1_rows(result.table1))
    files["disturbance.csv"] = out / "disturbance.csv"
    write_csv(files["disturbance.csv"], DIST_COLUMNS, disturbance_rows(result.disturbance))
    log_dir = out / "ompl_logs"
    log_dir.mkdir(exist_ok=True)
    logs = []
    for name, text in fig6_logs(result).items():
        p = log_dir / name
        p.write_text(text, encoding="utf-8")
        logs.append(p)
    db = out / "benchmark.db"
    if db.exists():
        db.unlink()
    load_logs_into_sqlite(db, logs)
    files["benchmark.db"] = db
    files["fig6.png"] = out / "fig6.png"
    plot_fig6(rows, cfg, files["fig6.png"])
    if result.disturbance:
        files["disturbance.png"] = out / "disturbance.png"
        plot_disturbance(result.disturbance, files["disturbance.png"])
    files["summary.md"] = out / "summary.md"
    files["summary.md"].write_text(summary_markdown(result), encoding="utf-8")
    files["results.json"] = out / "results.json"
    payload = {
        "config": asdict(cfg), "seed": result.seed, "jobs": result.jobs, "command": result.command,
        "wall_time_s": result.wall_time_s, "machine": result.machine, "task_times_s": result.task_times,
        "executor": result.executor, "task_workers": result.task_workers,
        "fig6": [{**{k: v for k, v in asdict(r).items() if k != "legs"},
                  "legs": {p: [leg.to_dict() for leg in ls] for p, ls in r.legs.items()}} for r in result.fig6],
        "table1": [asdict(t) for t in result.table1],
        "disturbance": [asdict(d) for d in result.disturbance],
        "ratios": {f"{s}/{g}": ratio_prm_ahmp(rows, s, g) for s in cfg.samples for g in cfg.goal_counts},
    }
    files["results.json"].write_text(json.dumps(jsonable(payload), indent=1), encoding="utf-8")
    files[RESULT_FILE] = save_result(result, out)
    return files
