"""Outputs of the Bayesian-network experiment (:mod:`ahmp_ompl.bench.bn`): ``bn_legs.csv``,
``bn_learning.csv``, ``bn_adaptation.csv``, ``bn_summary.json``, the two figures and
``bn_summary.md`` (the results section of docs/results.md)."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..jsonutil import jsonable
from .bn import AHMP_BN, BN_PLANNERS, CONSERVATIVE, PRM_SHORTEST, BnResult, summarize
from .figures import saved_figure
from .tables import write_csv

__all__ = ["BN_LEG_COLUMNS", "bn_markdown", "plot_bn_learning", "plot_bn_success", "write_bn_outputs"]

#: Columns of ``bn_legs.csv`` (one row per level, planner and leg).
BN_LEG_COLUMNS = ("level", "current_mps", "planner", "leg", "port", "starboard", "direction", "executions",
                  "successes", "collisions", "solved", "length", "min_clearance", "source", "p_success", "digest")
#: Columns of ``bn_learning.csv``.
BN_LEARNING_COLUMNS = ("success_prior", "outcomes", "success_rate", "prm_shortest_success_rate", "diff_pp", "ci_low_pp",
                       "ci_high_pp", "p_value", "length_mean", "clearance_mean")
#: Columns of ``bn_adaptation.csv``.
BN_ADAPTATION_COLUMNS = ("phase", "level", "current_mps", "leg", "executions", "successes", "length",
                         "min_clearance", "source", "p_success", "digest")
#: Plot labels of the planners.
TITLES = {AHMP_BN: "AHMP with BN", "ahmp_no_bn": "AHMP without BN (HMS on length)",
          CONSERVATIVE: "always conservative", PRM_SHORTEST: "PRM shortest"}


def plot_bn_success(summary: Mapping[str, Any], path: Path) -> None:
    """Success rate against current speed, one line per planner."""
    levels = summary["levels"]
    with saved_figure(path, (6.5, 4.2)) as (_, ax):
        for p, marker in zip(BN_PLANNERS, "osD^", strict=True):
            xs = [levels[lv]["current_mps"] for lv in levels]
            ys = [100 * levels[lv]["planners"][p]["success_rate"] for lv in levels]
            ax.plot(xs, ys, marker=marker, label=TITLES[p])
        ax.set_xlabel("current speed (m/s)")
        ax.set_ylabel("execution success (%)")
        ax.set_title("Gap scene: success per planner (legs x executions per level)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)


def plot_bn_learning(summary: Mapping[str, Any], path: Path) -> None:
    """Learning curve: success of AHMP with BN at the rough level against outcomes learned."""
    curve = summary["learning_curve"]
    labels = {"stated": "AHMP with BN, stated priors", "uniform": "AHMP with BN, Success CPD starting uniform"}
    with saved_figure(path, (6.5, 4.2)) as (_, ax):
        for k, prior in enumerate(dict.fromkeys(r["success_prior"] for r in curve)):
            rows = [r for r in curve if r["success_prior"] == prior]
            xs = [r["outcomes"] for r in rows]
            ax.errorbar(xs, [100 * r["success_rate"] for r in rows],
                        yerr=[[r["diff_pp"] - r["ci_low_pp"] for r in rows],
                              [r["ci_high_pp"] - r["diff_pp"] for r in rows]],
                        marker="os"[k % 2], capsize=3, color=f"C{k}", label=labels.get(prior, prior))
        if curve:
            ax.axhline(100 * curve[0]["prm_shortest_success_rate"], color="C3", ls="--", label=TITLES[PRM_SHORTEST])
        ax.set_xlabel("execution outcomes learned by the network")
        ax.set_ylabel("execution success at the rough level (%)")
        ax.set_title("Learning curve (bars: 95 % CI of the paired difference to PRM)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)


def _pct(x: float | None) -> str:
    return "-" if x is None or not math.isfinite(x) else f"{100 * x:.1f} %"


def _pp(d: Mapping[str, Any]) -> str:
    return (f"{d['success_diff_pp']:+.1f} pp [{d['ci_low_pp']:+.1f}, {d['ci_high_pp']:+.1f}], "
            f"p = {d['p_value']:.4f}")


def bn_markdown(summary: Mapping[str, Any], figures: str = "") -> str:
    """The results section: the table per level and planner, the paired differences, the learning
    curve and the adaptation run."""
    out = [f"Command: `{summary['command']}` (seed {summary['seed']}, {summary['wall_time_s'] / 60:.1f} min wall). "
           f"Network trained on {summary['train_outcomes']} outcomes; `ahmp_bn` weighs its uncertainty with "
           f"w_uncertainty = {summary['w_uncertainty']:g}.", "",
           f"![success vs current]({figures}bn_success.png)", "",
           "| level | current | planner | success | mean length | mean min clearance | ahmp_bn minus this planner "
           "(paired over legs, 95 % bootstrap CI, sign-flip p) | length ratio ahmp_bn / this (mean of legs) |",
           "|---|---|---|---|---|---|---|---|"]
    for lv, e in summary["levels"].items():
        for p in BN_PLANNERS:
            s = e["planners"][p]
            pair = e["paired"].get(f"{AHMP_BN}-{p}")
            diff = _pp(pair) if pair else "-"
            ratio = f"{pair['length_ratio_mean']:.3f}" if pair else "-"
            out.append(f"| {lv} ({e['legs_solved_by_all']} legs x {e['executions_per_leg']}) | {e['current_mps']:g} m/s "
                       f"| {p} | {_pct(s['success_rate'])} | {s['length_mean']:.3f} | {s['min_clearance_mean']:.3f} m "
                       f"| {diff} | {ratio} |")
    out += ["", f"![learning curve]({figures}bn_learning.png)", "",
            "| Success prior | outcomes learned | ahmp_bn success (rough level) | prm_shortest | paired difference "
            "| mean length | mean min clearance |", "|---|---|---|---|---|---|---|"]
    for r in summary["learning_curve"]:
        out.append(f"| {r['success_prior']} | {r['outcomes']} | {_pct(r['success_rate'])} | {_pct(r['prm_shortest_success_rate'])} "
                   f"| {r['diff_pp']:+.1f} pp [{r['ci_low_pp']:+.1f}, {r['ci_high_pp']:+.1f}], p = {r['p_value']:.4f} "
                   f"| {r['length_mean']:.3f} | {r['clearance_mean']:.3f} m |")
    ad = summary["adaptation"]
    out += ["", "| adaptation phase | current | legs | success | mean length | mean min clearance | sources "
            "| legs whose path changed from the phase before |", "|---|---|---|---|---|---|---|---|"]
    for ph, e in ad["phases"].items():
        changed = "-" if e["legs_changed_from_previous_phase"] is None else str(e["legs_changed_from_previous_phase"])
        srcs = ", ".join(f"{k} {v}" for k, v in e["sources"].items())
        out.append(f"| {ph} | {e['current_mps']:g} m/s | {e['legs']} | {_pct(e['success_rate'])} | {e['length_mean']:.3f} "
                   f"| {e['min_clearance_mean']:.3f} m | {srcs} | {changed} |")
    out += ["", f"Legs planned in calm-2 exactly as in calm-1: {ad['legs_calm2_same_as_calm1']}; "
            f"in rough-2 exactly as in rough: {ad.get('legs_rough2_same_as_rough', 'n/a')}.", ""]
    return "\n".join(out)


def write_bn_outputs(result: BnResult, out_dir: str | Path) -> dict[str, Path]:
    """Write every output of ``result`` into ``out_dir`` (created); the files by name."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    summary = jsonable(summarize(result))
    files = {name: out / name for name in ("bn_legs.csv", "bn_learning.csv", "bn_adaptation.csv",
                                           "bn_summary.json", "bn_success.png", "bn_learning.png", "bn_summary.md")}
    write_csv(files["bn_legs.csv"], BN_LEG_COLUMNS, result.legs)
    write_csv(files["bn_learning.csv"], BN_LEARNING_COLUMNS, result.learning)
    write_csv(files["bn_adaptation.csv"], BN_ADAPTATION_COLUMNS, result.adaptation)
    files["bn_summary.json"].write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    plot_bn_success(summary, files["bn_success.png"])
    plot_bn_learning(summary, files["bn_learning.png"])
    files["bn_summary.md"].write_text(bn_markdown(summary) + "\n", encoding="utf-8")
    return files
