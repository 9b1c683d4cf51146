"""Benchmark harness: the paper's experiments against OMPL's planners, in OMPL's log format.

Reproduces the experiments of Buchholz, Carlucho, Grimaldi, Koskinopoulou, Petillot,
"Context-Aware Behavior Learning with Heuristic Motion Memory for Underwater Manipulation"
(IROS 2025, arXiv:2507.14099), Sec. IV, on the shipped UVMS (BlueROV2 Heavy + Alpha 5) in the test
tank. ``ahmp bench --config paper|smoke`` and ``scripts/reproduce_paper.py`` run it;
``scripts/bench_queries.py`` runs the workloads. One module per concern:

* :mod:`.config` — :class:`BenchConfig` (``PAPER``, ``SMOKE``) and the paper's numbers;
* :mod:`.records` — :class:`Leg`, the one record of a planned leg, and its conversions;
* :mod:`.problem` — the UVMS tank, the :class:`SharedRoadmap`, the AHMP bench options;
* :mod:`.planners` — answering legs with AHMP, OMPL PRM, RRT / RRTConnect;
* :mod:`.workloads` — goal sampling, W1 / W2 / W3, running and summarizing them;
* :mod:`.protocols` — Fig. 6, Table I and the disturbance experiment;
* :mod:`.runner` — tasks, the process pool, :class:`BenchResult`;
* :mod:`.tables`, :mod:`.ompl_log`, :mod:`.report` — CSV rows, OMPL logs + Planner Arena
  database, figures and markdown.

**Determinism.** Every task runs in a fresh process that seeds OMPL's RNG from the task key
before any OMPL object exists and builds its own problem; roadmaps and goals come from numpy
generators seeded from ``--seed``. So the results do not depend on ``--jobs``. The one exception
is OMPL's PRM query: its background roadmap growth races the solution check, so its milestone
count (and, in principle, its path) depends on thread timing; it is excluded from
:func:`deterministic_view`. Timings depend on the machine and its load.
"""

from __future__ import annotations

from .config import (
    CONFIGS,
    PAPER,
    PAPER_AHMP_30K_S,
    PAPER_PRM_5K_S,
    PAPER_PRM_30K_S,
    PAPER_RATIO_30K,
    PAPER_TABLE1_AHMP,
    PAPER_TABLE1_RRT,
    SMOKE,
    BenchConfig,
    get_config,
)
from .ompl_log import (
    OMPL_LOG_NAMES,
    OmplLogPlanner,
    fig6_logs,
    format_ompl_log,
    load_logs_into_sqlite,
)
from .planners import (
    OMPL_QUERY_TIME_LIMIT_S,
    TreePlanner,
    interleaved_legs,
    run_ahmp_sequence,
    run_ompl_prm_sequence,
    warm_up,
)
from .problem import (
    AHMP_BENCH_OPTIONS,
    Problem,
    SharedRoadmap,
    ablation_options,
    bn_clearance_links,
    build_problem,
    load_tank_goals,
    load_uvms_problem,
    make_ablation,
    make_ahmp,
)
from .protocols import (
    DIST_BN,
    DIST_NOBN,
    DIST_PLANNERS,
    DIST_PRM,
    DIST_TITLES,
    FIG6_PLANNERS,
    DisturbanceProtocolOptions,
    DisturbanceRun,
    Fig6Run,
    Table1Test,
    bench_ahmp_options,
    disturbance_run,
    fig6_run,
    table1_run,
)
from .records import AHMP, ASTAR, OMPL_PRM, OMPL_RRT, OMPL_RRTCONNECT, Leg, path_digest
from .report import (
    RESULT_FILE,
    load_result,
    results_markdown,
    summary_markdown,
    write_outputs,
    write_results_doc,
)
from .runner import (
    BenchResult,
    EventCallback,
    Task,
    deterministic_view,
    make_tasks,
    run_bench,
    run_task,
)
from .tables import (
    DIST_COLUMNS,
    LEGS_COLUMNS,
    PLANNER_TITLES,
    RESULTS_COLUMNS,
    TABLE1_COLUMNS,
    disturbance_rows,
    fig6_rows,
    leg_rows,
    ratio_prm_ahmp,
    ratio_to_ahmp,
    table1_rows,
)
from .workloads import (
    Workload,
    WorkloadResult,
    relative_costs,
    run_workload,
    sample_goals,
    summarize_legs,
    time_ratios,
    workload_w1,
    workload_w2,
    workload_w3,
)

__all__ = [
    "interleaved_legs",
    "time_ratios",
    "AHMP",
    "AHMP_BENCH_OPTIONS",
    "ASTAR",
    "CONFIGS",
    "DIST_BN",
    "DIST_COLUMNS",
    "DIST_NOBN",
    "DIST_PLANNERS",
    "DIST_PRM",
    "DIST_TITLES",
    "FIG6_PLANNERS",
    "LEGS_COLUMNS",
    "OMPL_LOG_NAMES",
    "OMPL_PRM",
    "OMPL_QUERY_TIME_LIMIT_S",
    "OMPL_RRT",
    "OMPL_RRTCONNECT",
    "PAPER",
    "PAPER_AHMP_30K_S",
    "PAPER_PRM_30K_S",
    "PAPER_PRM_5K_S",
    "PAPER_RATIO_30K",
    "PAPER_TABLE1_AHMP",
    "PAPER_TABLE1_RRT",
    "PLANNER_TITLES",
    "RESULTS_COLUMNS",
    "RESULT_FILE",
    "SMOKE",
    "TABLE1_COLUMNS",
    "BenchConfig",
    "BenchResult",
    "DisturbanceProtocolOptions",
    "DisturbanceRun",
    "EventCallback",
    "Fig6Run",
    "Leg",
    "OmplLogPlanner",
    "Problem",
    "SharedRoadmap",
    "Table1Test",
    "Task",
    "TreePlanner",
    "Workload",
    "WorkloadResult",
    "ablation_options",
    "bench_ahmp_options",
    "bn_clearance_links",
    "build_problem",
    "deterministic_view",
    "disturbance_rows",
    "disturbance_run",
    "fig6_logs",
    "fig6_rows",
    "fig6_run",
    "format_ompl_log",
    "get_config",
    "leg_rows",
    "load_logs_into_sqlite",
    "load_result",
    "load_tank_goals",
    "load_uvms_problem",
    "make_ablation",
    "make_ahmp",
    "make_tasks",
    "path_digest",
    "ratio_prm_ahmp",
    "ratio_to_ahmp",
    "relative_costs",
    "results_markdown",
    "run_ahmp_sequence",
    "run_bench",
    "run_ompl_prm_sequence",
    "run_task",
    "run_workload",
    "sample_goals",
    "summarize_legs",
    "summary_markdown",
    "table1_rows",
    "table1_run",
    "warm_up",
    "workload_w1",
    "workload_w2",
    "workload_w3",
    "write_outputs",
    "write_results_doc",
]
