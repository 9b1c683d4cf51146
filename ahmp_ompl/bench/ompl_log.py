"""OMPL's benchmark log format (the grammar of ``ompl::tools::Benchmark``, which Planner Arena
reads) for the Fig. 6 runs, and loading the logs into Planner Arena's SQLite database."""

from __future__ import annotations

import contextlib
import io
import math
import socket
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np
from ompl import tools as ot

from ..errors import InputError
from .protocols import FIG6_PLANNERS, bench_ahmp_options
from .records import AHMP as AHMP_KEY
from .records import ASTAR, OMPL_PRM, OMPL_RRT, OMPL_RRTCONNECT
from .runner import BenchResult
from .tables import fig6_rows

__all__ = [
    "FIG6_LOG_PROPERTIES",
    "OMPL_LOG_NAMES",
    "OmplLogPlanner",
    "fig6_logs",
    "format_ompl_log",
    "load_logs_into_sqlite",
]

#: Planner names in the OMPL logs (``ompl::tools::Benchmark`` writes ``geometric_<name>``).
OMPL_LOG_NAMES = {OMPL_PRM: "geometric_PRM", AHMP_KEY: "AHMP", ASTAR: "AHMP_HMS_off", OMPL_RRT: "geometric_RRT",
                  OMPL_RRTCONNECT: "geometric_RRTConnect"}
#: OMPL's status enum line as ``ompl::tools::Benchmark`` writes it (value 6 = exact solution).
OMPL_STATUS_ENUM = ("status|Unknown status|Invalid start|Invalid goal|Unrecognized goal type|Timeout|"
                    "Approximate solution|Exact solution|Crash|Unknown status|Unknown status")
OMPL_STATUS_EXACT, OMPL_STATUS_TIMEOUT = 6, 4
#: Memory limit written into the logs (MB per run): informational, nothing enforces it.
OMPL_LOG_MEMORY_MB = 4096


@dataclass(frozen=True)
class OmplLogPlanner:
    """One planner block of an OMPL benchmark log: its settings and one value list per run, in the
    order of the log's run properties (``None`` / ``nan`` / ``inf`` are written as OMPL does)."""

    name: str
    settings: tuple[tuple[str, str], ...]
    runs: tuple[tuple[Any, ...], ...]


def _log_value(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool | np.bool_):
        return "1" if v else "0"
    if isinstance(v, float | np.floating):
        return "inf" if math.isinf(v) else "nan" if math.isnan(v) else repr(float(v))
    return str(v)


def format_ompl_log(
    experiment: str,
    properties: Sequence[tuple[str, str]],
    planners: Sequence[OmplLogPlanner],
    *,
    experiment_properties: Sequence[tuple[str, str, Any]] = (),
    setup: str = "",
    seed: int = 0,
    time_limit_s: float = 0.0,
    total_time_s: float = 0.0,
    run_count: int | None = None,
    hostname: str | None = None,
    date: str | None = None,
    version: str | None = None,
    cpuinfo: str | None = None,
) -> str:
    """An OMPL benchmark log (the grammar of ``ompl::tools::Benchmark::saveResultsToStream``, OMPL's
    ``doc/markdown/benchmark.md``), which ``ompl.tools.readBenchmarkLog`` loads into SQLite.

    Args:
        experiment: experiment name.
        properties: run properties ``(name, TYPE)``, TYPE one of BOOLEAN, INTEGER, REAL, ENUM.
        planners: the planner blocks.
        experiment_properties: ``(name, TYPE, value)`` added as columns of the experiments table
            (readBenchmarkLog drops spaces from these names: use underscores).
        setup: the multi-line setup description.
    """
    for name, typ in properties:
        if typ not in ("BOOLEAN", "INTEGER", "REAL", "ENUM") or not name:
            raise InputError(f"bad OMPL log property {name!r} {typ!r}; types: BOOLEAN, INTEGER, REAL, ENUM")
    if version is None:
        import importlib.metadata as md

        try:
            version = md.version("ompl")
        except md.PackageNotFoundError:
            version = "0.0.0"
    lines = [f"OMPL version {version}", f"Experiment {experiment}"]
    if experiment_properties:
        lines.append(f"{len(experiment_properties)} experiment properties")
        lines += [f"{n} {t} = {_log_value(v)}" for n, t, v in experiment_properties]
    lines.append(f"Running on {hostname or socket.gethostname()}")
    lines.append(f"Starting at {date or datetime.now().strftime('%Y-%m-%d %H:%M:%S')}")
    lines += ["<<<|", setup.rstrip("\n"), "|>>>"]
    if cpuinfo:
        lines += ["<<<|", cpuinfo.rstrip("\n"), "|>>>"]
    n_runs = run_count if run_count is not None else max((len(p.runs) for p in planners), default=0)
    lines += [f"{seed} is the random seed", f"{time_limit_s!r} seconds per run",
              f"{OMPL_LOG_MEMORY_MB} MB per run", f"{n_runs} runs per planner",
              f"{total_time_s!r} seconds spent to collect the data"]
    if any(t == "ENUM" for _, t in properties):
        lines += ["1 enum type", OMPL_STATUS_ENUM]
    lines.append(f"{len(planners)} planners")
    for p in planners:
        lines.append(p.name)
        lines.append(f"{len(p.settings)} common properties")
        lines += [f"{k} = {v}" for k, v in p.settings]
        lines.append(f"{len(properties)} properties for each run")
        lines += [f"{n} {t}" for n, t in properties]
        lines.append(f"{len(p.runs)} runs")
        for run in p.runs:
            if len(run) != len(properties):
                raise InputError(f"{p.name}: a run has {len(run)} values for {len(properties)} properties")
            lines.append("".join(f"{_log_value(v)}; " for v in run))
        lines.append(".")
    return "\n".join(lines) + "\n"


#: Run properties of the Fig. 6 logs (``time`` and ``solved`` are what Planner Arena plots first).
FIG6_LOG_PROPERTIES = (
    ("time", "REAL"), ("solved", "BOOLEAN"), ("status", "ENUM"), ("legs solved", "INTEGER"),
    ("solution length", "REAL"), ("graph states", "INTEGER"), ("roadmap construction time", "REAL"),
    ("training time", "REAL"), ("expansions", "INTEGER"), ("iterations", "INTEGER"), ("seed", "INTEGER"),
)


def fig6_logs(result: BenchResult) -> dict[str, str]:
    """One OMPL log per (max_samples, goals): an experiment whose runs are the seeds and whose
    ``time`` is the total time of the goal sequence."""
    cfg = result.config
    rows = fig6_rows(result.fig6, cfg)
    cpu = result.machine.get("cpu")
    out: dict[str, str] = {}
    for samples in cfg.samples:
        for goals in cfg.goal_counts:
            sel = [r for r in rows if r["max_samples"] == samples and r["goals"] == goals]
            blocks = []
            for p in FIG6_PLANNERS:
                runs = []
                for r in sorted((r for r in sel if r["planner"] == p), key=lambda r: r["seed"]):
                    runs.append((
                        r["time_s"], r["success"], OMPL_STATUS_EXACT if r["success"] else OMPL_STATUS_TIMEOUT,
                        r["legs_solved"], r["path_length"],
                        r["roadmap_vertices"] if p in (OMPL_PRM, AHMP_KEY, ASTAR) else None,
                        r["roadmap_build_s"] if p in (OMPL_PRM, AHMP_KEY, ASTAR) else None,
                        r["train_time_s"] if p == AHMP_KEY else None,
                        r["expansions"] if r["expansions"] != "" else None,
                        r["iterations"] if r["iterations"] != "" else None,
                        r["seed"],
                    ))
                settings: list[tuple[str, str]] = [("max_samples", str(samples))]
                if p == OMPL_PRM:
                    settings += [("max_nearest_neighbors", str(cfg.k_neighbors)),
                                 ("query_time_limit", repr(cfg.ompl_query_time_limit_s))]
                elif p == AHMP_KEY:
                    o = bench_ahmp_options(cfg)
                    settings += [("tau", repr(o.tau)), ("connect_k", str(o.connect_k)), ("lam", repr(o.lam)),
                                 ("alpha", repr(o.alpha)), ("train_cycles", str(cfg.train_cycles))]
                elif p == ASTAR:
                    settings += [("use_hms", "0"), ("connect_k", str(bench_ahmp_options(cfg).connect_k))]
                else:
                    settings += [("iteration_budget", str(samples)), ("time_cap", repr(cfg.tree_time_cap_s))]
                blocks.append(OmplLogPlanner(OMPL_LOG_NAMES[p], tuple(settings), tuple(runs)))
            setup = (f"ahmp bench --config {cfg.name}: Fig. 6 protocol of Buchholz et al. (IROS 2025) on the UVMS "
                     f"tank; {goals} consecutive goals (prefix of a {cfg.n_goals}-goal sequence, start = previous "
                     f"goal); PRM's seeded roadmap of {samples} milestones; one run per seed; 'time' is the "
                     "total planning time of the sequence (roadmap construction excluded).")
            out[f"fig6_s{samples}_g{goals}.log"] = format_ompl_log(
                f"ahmp_fig6_samples{samples}_goals{goals}", FIG6_LOG_PROPERTIES, blocks,
                experiment_properties=[("max_samples", "INTEGER", samples), ("goals", "INTEGER", goals)],
                setup=setup, seed=result.seed, time_limit_s=cfg.ompl_query_time_limit_s * goals,
                total_time_s=sum(r["time_s"] for r in sel), run_count=max((len(b.runs) for b in blocks), default=0),
                cpuinfo=cpu,
            )
    return out


def load_logs_into_sqlite(db: Path, logs: Sequence[Path]) -> None:
    """Load OMPL logs into an SQLite database with ``ompl.tools.readBenchmarkLog`` (Planner Arena's
    format); its console chatter is swallowed."""
    with contextlib.redirect_stdout(io.StringIO()):
        ot.readBenchmarkLog(str(db), [str(p) for p in logs], False)
