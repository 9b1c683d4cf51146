"""Outputs of the MuJoCo experiment (:mod:`ahmp_ompl.bench.bn_mujoco`): ``bn_legs.csv``,
``bn_curves.csv``, ``bn_learning.csv``, ``bn_mujoco_summary.json``, the figures (trade-off,
calibration, learning curve) and ``bn_mujoco_summary.md`` (the table for docs/results_mujoco.md)."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..jsonutil import jsonable
from .bn_mujoco import AHMP_BN, AHMP_PRIOR, MJ_PLANNERS, BnMujocoResult, summarize
from .figures import saved_figure
from .tables import write_csv

__all__ = ["MJ_LEG_COLUMNS", "mujoco_markdown", "write_bn_mujoco_outputs"]

#: Columns of ``bn_legs.csv`` (the brief's first nine, then the leg's conditions and path, then
#: how its executions failed: ``tool_failures`` ended with the tool beyond the goal tolerance
#: without a contact, ``contact_links`` the robot links that touched (``link:executions;...``),
#: ``max_offset_m`` the mean largest vehicle offset, ``duration_s`` the trajectory's duration).
MJ_LEG_COLUMNS = ("scene", "split", "level", "current_mps", "planner", "leg", "executions", "successes", "length",
                  "weight", "pair", "heading_deg", "visibility", "skerr_m", "solved", "contacts", "min_clearance",
                  "p_pred", "tcp_error_m", "digest", "tool_failures", "contact_links", "max_offset_m", "duration_s")
MJ_LEARNING_COLUMNS = (*MJ_LEG_COLUMNS, "outcomes_learned")


def _fmt(v: float, pct: bool = True) -> str:
    return "–" if v is None or (isinstance(v, float) and math.isnan(v)) else (f"{100 * v:.1f}" if pct else f"{v:.3f}")


def mujoco_markdown(s: Mapping[str, Any]) -> str:
    """The results tables as Markdown."""
    lines = [f"Command: `{s['command']}` ({s['wall_time_s'] / 60:.1f} min wall); {s['train_outcomes']} training "
             f"outcomes; clearance_penalty weight {s['clearance_penalty_weight']:g} (chosen on validation); "
             f"{s['executions_total']} MuJoCo executions in bn_legs.csv"
             + (f" (test scenes: {s['test_executions_simulated']} simulated for every table, curve and learning "
                "point; identical paths of a leg share theirs)" if s.get("test_executions_simulated") else "")
             + ".", "",
             "| level | current (m/s) | legs (pose pairs) | " + " | ".join(MJ_PLANNERS) + " |",
             "|---|---|---|" + "---|" * len(MJ_PLANNERS)]
    for lv, e in s["levels"].items():
        cells = [f"{_fmt(e['planners'][p]['success_rate'])} % / {_fmt(e['planners'][p]['length_mean'], False)}"
                 for p in MJ_PLANNERS]
        lines.append(f"| {lv} | {e['current_mps']:g} | {e['legs']} ({e.get('pose_pairs', '–')}) | " + " | ".join(cells) + " |")
    per_level = ", ".join(f"{e['executions_per_leg']} at {lv}" for lv, e in s["levels"].items())
    lines += ["", f"Cells: success rate / mean path length (joint space); MuJoCo executions per path: {per_level}. "
              "Differences: `ahmp_bn` minus the other planner, 95 % bootstrap CI over "
              "pose pairs (both directions of a pair averaged), sign-flip p-value.", "",
              "| level | pair | difference (pp) | 95 % CI | p | length ratio | legs with another path |",
              "|---|---|---|---|---|---|---|"]
    for lv, e in s["levels"].items():
        for pair, d in e["paired"].items():
            lines.append(f"| {lv} | {pair} | {d['success_diff_pp']:+.1f} | [{d['ci_low_pp']:+.1f}, {d['ci_high_pp']:+.1f}] "
                         f"| {d['p_value']:.3g} | {d['length_ratio_of_totals']:.3f} | {d['legs_with_other_path']} |")
    lines += ["", "Calibration (test, all levels): predicted vs observed success per bin of the prediction.", "",
              "| network | bin | legs | executions | predicted | observed |", "|---|---|---|---|---|---|"]
    for p, bins in s["calibration"].items():
        for b in bins:
            lines.append(f"| {p} | [{b['p_low']:.2f}, {b['p_high']:.2f}) | {b['legs']} | {b.get('executions', '–')} | {b['predicted']:.3f} | "
                         f"{b['observed']:.3f} |")
    lines += ["", "Learning curve (test scenes, strongest current): ahmp_bn after n training outcomes.", "",
              "| outcomes | legs | success | vs prm_shortest (pp) | 95 % CI | mean length |", "|---|---|---|---|---|---|"]
    for r in s["learning_curve"]:
        lines.append(f"| {r['outcomes']} | {r['legs']} | {_fmt(r['success_rate'])} % | {r['diff_vs_prm_pp']:+.1f} | "
                     f"[{r['ci_low_pp']:+.1f}, {r['ci_high_pp']:+.1f}] | {_fmt(r['length_mean'], False)} |")
    return "\n".join(lines) + "\n"


def _plot_tradeoff(s: Mapping[str, Any], path: Path) -> None:
    with saved_figure(path, (6.5, 4.2)) as (_, ax):
        pts = s["tradeoff"]
        for p in MJ_PLANNERS:
            curve = sorted((r for r in pts if r["planner"] == p and r["weight"] != "table" and r["legs"]),
                           key=lambda r: r["length_mean"])
            if curve:
                ax.plot([r["length_mean"] for r in curve], [100 * r["success_rate"] for r in curve], "-o", label=f"{p} (weights)")
                for r in curve:
                    ax.annotate(f"w={r['weight']:g}", (r["length_mean"], 100 * r["success_rate"]), fontsize=7)
            tab = [r for r in pts if r["planner"] == p and r["weight"] == "table" and r["legs"]]
            if tab:
                ax.plot([tab[0]["length_mean"]], [100 * tab[0]["success_rate"]], "s", label=f"{p} (table)")
        ax.set_xlabel("mean path length (joint space)")
        ax.set_ylabel("success rate, strongest current (%)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)


def _plot_calibration(s: Mapping[str, Any], path: Path) -> None:
    with saved_figure(path, (4.8, 4.4)) as (_, ax):
        ax.plot([0, 1], [0, 1], "k:", label="calibrated")
        for p in (AHMP_BN, AHMP_PRIOR):
            bins = s["calibration"].get(p, [])
            if bins:
                ax.plot([b["predicted"] for b in bins], [b["observed"] for b in bins], "-o", label=p)
        ax.set_xlabel("predicted P(success)")
        ax.set_ylabel("observed success rate")
        ax.set_xlim(0, 1.02)
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)


def _plot_learning(s: Mapping[str, Any], path: Path) -> None:
    with saved_figure(path, (5.5, 4.0)) as (_, ax):
        pts = s["learning_curve"]
        ax.errorbar([r["outcomes"] for r in pts], [r["diff_vs_prm_pp"] for r in pts],
                    yerr=[[r["diff_vs_prm_pp"] - r["ci_low_pp"] for r in pts], [r["ci_high_pp"] - r["diff_vs_prm_pp"] for r in pts]],
                    fmt="-o", capsize=3)
        ax.axhline(0, color="k", lw=0.8)
        ax.set_xlabel("training outcomes learned (MuJoCo, training scenes)")
        ax.set_ylabel("ahmp_bn - prm_shortest (pp), strongest current")
        ax.grid(alpha=0.3)


def write_bn_mujoco_outputs(result: BnMujocoResult, out: Path) -> list[str]:
    """Write every output into ``out`` (created); the file names."""
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "bn_legs.csv", MJ_LEG_COLUMNS, result.legs)
    write_csv(out / "bn_curves.csv", MJ_LEG_COLUMNS, result.curves)
    write_csv(out / "bn_learning.csv", MJ_LEARNING_COLUMNS, result.learning)
    s = summarize(result)
    (out / "bn_mujoco_summary.json").write_text(json.dumps(jsonable(s), indent=2) + "\n", encoding="utf-8")
    (out / "bn_mujoco_summary.md").write_text(mujoco_markdown(s), encoding="utf-8")
    _plot_tradeoff(s, out / "tradeoff.png")
    _plot_calibration(s, out / "calibration.png")
    _plot_learning(s, out / "learning_curve.png")
    return ["bn_legs.csv", "bn_curves.csv", "bn_learning.csv", "bn_mujoco_summary.json", "bn_mujoco_summary.md",
            "tradeoff.png", "calibration.png", "learning_curve.png"]
