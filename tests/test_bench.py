"""The benchmark harness (ahmp_ompl.bench): configs, the OMPL log format, the smoke run end to end."""

from __future__ import annotations

import csv
import math
import sqlite3
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from ompl import base as ob
from ompl import tools as ot

from ahmp_ompl import bench
from ahmp_ompl.bench import records
from ahmp_ompl.cli import run
from ahmp_ompl.errors import InputError, OptionsError
from ahmp_ompl.ompl_planners import PlanResult
from ahmp_ompl.planner import QueryResult
from ahmp_ompl.results import Source, Status


def _read_csv(path: Path) -> tuple[list[str], list[dict[str, str]]]:
    with open(path, newline="", encoding="utf-8") as fh:
        reader = csv.DictReader(fh)
        return list(reader.fieldnames or []), list(reader)


def _table(db: Path, sql: str) -> list[tuple]:
    con = sqlite3.connect(db)
    try:
        return con.execute(sql).fetchall()
    finally:
        con.close()


def _columns(db: Path, table: str) -> set[str]:
    return {row[1] for row in _table(db, f"PRAGMA table_info({table})")}


# --- fast tests ---------------------------------------------------------------------------------
def test_configs_are_frozen_and_validated():
    """paper is the full protocol, smoke a small one; bad values are refused with the range."""
    assert bench.PAPER.samples == (1000, 5000, 10000, 30000)
    assert bench.PAPER.goal_counts == (1, 5, 10, 20, 50) and bench.PAPER.seeds == 5
    assert bench.SMOKE.samples == (1000,) and bench.SMOKE.n_goals == 5
    with pytest.raises(AttributeError):
        bench.PAPER.seeds = 1  # type: ignore[misc]
    for bad in ({"samples": ()}, {"samples": (5000, 1000)}, {"goal_counts": (0, 5)}, {"seeds": 0},
                {"seeds_at": ((777, 1),)}, {"currents": (("a", 0.1), ("a", 0.2))}, {"goal_radius": (0.5, 0.3)},
                {"tree_time_cap_s": math.inf}):
        with pytest.raises(OptionsError):
            replace(bench.PAPER, **bad)
    reduced = replace(bench.PAPER, seeds_at=((30000, 3),))
    assert reduced.seeds_for(30000) == 3 and reduced.seeds_for(1000) == 5
    assert bench.get_config("smoke") is bench.SMOKE
    with pytest.raises(InputError, match="paper"):
        bench.get_config("full")


def test_tasks_cover_the_protocols_longest_first():
    """One Fig. 6 task per (size, seed), one Table I task, one disturbance task per level; keys and
    OMPL seeds are unique and do not depend on the order."""
    tasks = bench.make_tasks(bench.PAPER, 3)
    fig6 = [t for t in tasks if t.kind == "fig6"]
    assert len(fig6) == 4 * 5 and {t.seed for t in fig6} == {3, 4, 5, 6, 7}
    assert [t.kind for t in tasks].count("table1") == 1
    assert {t.level for t in tasks if t.kind == "disturbance"} == {"low", "medium", "high"}
    assert tasks[0].samples == 30000
    assert len({t.key for t in tasks}) == len(tasks) == len({t.ompl_seed for t in tasks})
    assert bench.make_tasks(bench.PAPER, 3) == tasks


def _leg(planner: str, i: int, t: float, solved: bool = True) -> bench.Leg:
    return bench.Leg(planner=planner, index=i, time_s=t,
                     status=Status.EXACT_SOLUTION if solved else Status.TIMEOUT,
                     length=1.0 if solved else math.inf,
                     expansions=2 if planner == bench.AHMP else None,
                     iterations=10 if planner in (bench.OMPL_RRT, bench.OMPL_RRTCONNECT) else None,
                     milestones=1000 + i if planner == bench.OMPL_PRM else None)


def test_leg_records_share_one_status_vocabulary():
    """AHMP's QueryResult, an OMPL status + path and the façade's PlanResult all become a Leg with
    Status values: an unsolved AHMP query is a timeout, an approximate OMPL answer
    is not solved and keeps no path, an exact one keeps its path, length and digest."""
    path = np.array([[0.0, 0.0], [3.0, 4.0]])
    hit = records.leg_from_query(
        "ahmp", 2, QueryResult(status=Status.EXACT_SOLUTION, source=Source.REUSE, path=path, cost=5.0, primitive_id=7),
        0.1,
    )
    assert hit.solved and hit.status is Status.EXACT_SOLUTION and hit.source is Source.REUSE
    assert hit.length == 5.0 and hit.primitive_id == 7 and hit.digest == bench.path_digest(path)
    miss = records.leg_from_query("ahmp", 0, QueryResult(status=Status.TIMEOUT, expansions=12), 0.1)
    assert miss.status is Status.TIMEOUT and not miss.solved and math.isinf(miss.length) and miss.digest == ""
    approx = records.leg_from_ompl("ompl_rrt", 0, ob.PlannerStatus(ob.PlannerStatus.APPROXIMATE_SOLUTION),
                                         path, 0.2, iterations=9)
    assert approx.status is Status.APPROXIMATE_SOLUTION and approx.path is None and not approx.solved
    exact = records.leg_from_ompl("ompl_prm", 0, ob.PlannerStatus(ob.PlannerStatus.EXACT_SOLUTION),
                                        path, 0.2, milestones=1002)
    assert exact.solved and exact.length == exact.cost == 5.0 and exact.milestones == 1002
    facade = records.leg_from_plan_result(PlanResult("exact_solution", "RRTConnect", ["a", "b"], path, 0.3),
                                                planner="ompl_rrtconnect")
    assert facade.solved and facade.time_s == 0.3 and facade.digest == exact.digest
    assert records.status_of("timeout") is Status.TIMEOUT
    assert records.status_of("bogus") is Status.UNKNOWN
    d = miss.to_dict()
    assert d["status"] == "timeout" and d["length"] is None and d["solved"] is False and "path" not in d


def test_fig6_rows_are_prefix_sums_of_one_sequence():
    """The time for n goals is the cumulative time of the first n legs; success needs all n."""
    cfg = replace(bench.SMOKE, goal_counts=(1, 2, 3))
    legs = {p: [_leg(p, 0, 0.5), _leg(p, 1, 0.25, solved=p != bench.OMPL_RRT), _leg(p, 2, 1.0)]
            for p in bench.FIG6_PLANNERS}
    run_ = bench.Fig6Run(samples=1000, seed=0, build_time_s=2.0, n_vertices=1000, n_edges=9000, n_components=1,
                         goals_digest="x", train_time_s=0.1, train_legs=20, legs=legs,
                         ompl_milestones_before=1000, ompl_milestones_after=1010)
    rows = bench.fig6_rows([run_], cfg)
    assert len(rows) == len(bench.FIG6_PLANNERS) * 3
    assert set(rows[0]) == set(bench.RESULTS_COLUMNS)
    rrt = {r["goals"]: r for r in rows if r["planner"] == bench.OMPL_RRT}
    assert [rrt[g]["time_s"] for g in (1, 2, 3)] == [0.5, 0.75, 1.75]
    assert [rrt[g]["success"] for g in (1, 2, 3)] == [True, False, False]
    assert rrt[3]["legs_solved"] == 2 and rrt[3]["iterations"] == 30 and rrt[3]["path_length"] == 2.0
    ahmp = {r["goals"]: r for r in rows if r["planner"] == bench.AHMP}
    assert ahmp[3]["expansions"] == 6 and ahmp[3]["train_time_s"] == 0.1
    prm = {r["goals"]: r for r in rows if r["planner"] == bench.OMPL_PRM}
    assert [prm[g]["ompl_milestones"] for g in (1, 2, 3)] == [1000, 1001, 1002]  # after the prefix's last leg
    assert ahmp[3]["ompl_milestones"] == "" and prm[3]["train_time_s"] == ""
    ratio = bench.ratio_prm_ahmp(rows, 1000, 3)
    assert ratio["ratio_of_means"] == pytest.approx(1.0)


def test_ompl_log_format_loads_into_sqlite(tmp_path):
    """A log written by format_ompl_log is read by OMPL's own readBenchmarkLog into the tables
    Planner Arena uses: experiment properties as columns, run properties as columns of runs,
    inf/nan as NULL, the status enum."""
    props = [("time", "REAL"), ("solved", "BOOLEAN"), ("status", "ENUM"), ("graph states", "INTEGER")]
    planners = [
        bench.OmplLogPlanner("geometric_PRM", (("max_nearest_neighbors", "10"),),
                             ((0.5, True, 6, 1000), (0.75, False, 4, 1001))),
        bench.OmplLogPlanner("AHMP", (("tau", "0.5"), ("connect_k", "5")), ((0.25, True, 6, None),)),
    ]
    text = bench.format_ompl_log("unit", props, planners, experiment_properties=[("max_samples", "INTEGER", 1000)],
                                 setup="line one\nline two", seed=7, time_limit_s=10.0, total_time_s=1.5,
                                 cpuinfo="cpu: test")
    log = tmp_path / "unit.log"
    log.write_text(text)
    db = tmp_path / "unit.db"
    ot.readBenchmarkLog(str(db), [str(log)], False)
    (name, runcount, seed, setup, samples), = _table(db, "SELECT name, runcount, seed, setup, max_samples FROM experiments")
    assert (name, runcount, seed, samples) == ("unit", 2, "7", 1000) and "line two" in setup
    assert {"time", "solved", "status", "graph_states"} <= _columns(db, "runs")
    runs = _table(db, "SELECT p.name, r.time, r.solved, r.status, r.graph_states FROM runs r "
                      "JOIN plannerConfigs p ON r.plannerid = p.id ORDER BY r.id")
    assert runs == [("geometric_PRM", 0.5, 1, 6, 1000), ("geometric_PRM", 0.75, 0, 4, 1001), ("AHMP", 0.25, 1, 6, None)]
    assert ("status", 6, "Exact solution") in _table(db, "SELECT * FROM enums")
    with pytest.raises(InputError, match="BOOLEAN"):
        bench.format_ompl_log("bad", [("time", "FLOAT")], [])
    with pytest.raises(InputError, match="2 values"):
        bench.format_ompl_log("bad", props, [bench.OmplLogPlanner("x", (), ((1.0, True),))])


def test_bench_command_is_registered():
    """`ahmp bench --help` exits 0 and an unknown config is a usage error (exit 2)."""
    assert run(["bench", "--help"]) == 0
    assert run(["bench", "--config", "nope"]) == 2


# --- the smoke run (one run shared by the tests below) ----------------------------------------------
@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    """`ahmp bench --config smoke --jobs 2`, run in-process through the CLI."""
    out = tmp_path_factory.mktemp("bench") / "smoke"
    code = run(["bench", "--config", "smoke", "--out", str(out), "--jobs", "2", "--seed", "0"])
    assert code == 0
    return out, bench.load_result(out)


@pytest.mark.slow
def test_smoke_writes_every_output(smoke):
    """The smoke config writes the CSVs, logs, db, figures and summary (its time budget is measured by
    scripts/bench_smoke_budget.py, not here: a test must not time the machine)."""
    out, result = smoke
    for name in ("results.csv", "legs.csv", "table1.csv", "disturbance.csv", "results.json", "benchmark.db",
                 "fig6.png", "disturbance.png", "summary.md", bench.RESULT_FILE):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    assert (out / "fig6.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    summary = (out / "summary.md").read_text()
    assert "2.56x" in summary and "0.28-0.39" in summary and "cores" in summary
    assert len(result.fig6) == bench.SMOKE.seeds and len(result.table1) == bench.SMOKE.table_tests
    assert [d.level for d in result.disturbance] == ["low", "medium", "high"]


@pytest.mark.slow
def test_smoke_results_csv_columns_and_rows(smoke):
    """results.csv has the documented columns and one row per planner, size, seed and goal count;
    PRM and AHMP solve every leg and every returned path passes the dense re-check."""
    out, _ = smoke
    cols, rows = _read_csv(out / "results.csv")
    assert cols == list(bench.RESULTS_COLUMNS)
    cfg = bench.SMOKE
    assert len(rows) == len(bench.FIG6_PLANNERS) * len(cfg.samples) * cfg.seeds * len(cfg.goal_counts)
    assert {r["planner"] for r in rows} == set(bench.FIG6_PLANNERS)
    for r in rows:
        assert float(r["time_s"]) >= 0 and float(r["roadmap_build_s"]) > 0 and r["invalid_paths"] == "0"
        assert int(r["legs_solved"]) <= int(r["goals"])
        if r["planner"] in (bench.OMPL_PRM, bench.AHMP):
            assert r["success"] == "True"
    by = {(r["planner"], r["seed"], r["goals"]): float(r["time_s"]) for r in rows}
    for (p, s, g), t in by.items():  # cumulative: more goals never take less time
        if g == "5":
            assert t >= by[(p, s, "1")]
    t_cols, t_rows = _read_csv(out / "table1.csv")
    assert t_cols == list(bench.TABLE1_COLUMNS) and len(t_rows) == 3 * cfg.table_tests
    d_cols, d_rows = _read_csv(out / "disturbance.csv")
    assert d_cols == list(bench.DIST_COLUMNS) and len(d_rows) == 3 * len(cfg.currents)
    assert all(0.0 <= float(r["success_rate"]) <= 1.0 for r in d_rows)


@pytest.mark.slow
def test_smoke_ompl_logs_load_with_read_benchmark_log(smoke, tmp_path):
    """The harness's OMPL logs load with ompl.tools.readBenchmarkLog: one experiment per size and
    goal count, one run per seed and planner, times equal to results.csv's."""
    out, _ = smoke
    logs = sorted((out / "ompl_logs").glob("*.log"))
    cfg = bench.SMOKE
    assert len(logs) == len(cfg.samples) * len(cfg.goal_counts)
    db = tmp_path / "fresh.db"
    ot.readBenchmarkLog(str(db), [str(p) for p in logs], False)
    assert _table(db, "SELECT COUNT(*) FROM experiments")[0][0] == len(logs)
    names = {r[0] for r in _table(db, "SELECT name FROM plannerConfigs")}
    assert names == set(bench.OMPL_LOG_NAMES.values())
    n_runs = _table(db, "SELECT COUNT(*) FROM runs")[0][0]
    assert n_runs == len(logs) * len(bench.FIG6_PLANNERS) * cfg.seeds
    assert {"time", "solved", "status", "roadmap_construction_time", "legs_solved"} <= _columns(db, "runs")
    assert {"max_samples", "goals"} <= _columns(db, "experiments")
    _, rows = _read_csv(out / "results.csv")
    want = sorted(round(float(r["time_s"]), 9) for r in rows)
    got = sorted(round(t, 9) for (t,) in _table(db, "SELECT time FROM runs"))
    assert got == want
    # the harness's own database holds the same
    assert _table(out / "benchmark.db", "SELECT COUNT(*) FROM runs")[0][0] == n_runs


@pytest.mark.slow
def test_smoke_results_do_not_depend_on_jobs(smoke):
    """Same seeds, 1 job instead of 2: identical paths, path lengths, successes and sources
    (timings and OMPL PRM's thread-timed roadmap growth excluded, see deterministic_view)."""
    _, result2 = smoke
    result1 = bench.run_bench(bench.SMOKE, seed=0, jobs=1)
    v1, v2 = bench.deterministic_view(result1), bench.deterministic_view(result2)
    assert v1["fig6"] == v2["fig6"]
    assert v1["table1"] == v2["table1"]
    assert v1["disturbance"] == v2["disturbance"]
    assert all(leg.digest for run in result1.fig6 for leg in run.legs[bench.AHMP])


@pytest.mark.slow
def test_rewrite_regenerates_outputs_and_the_results_page(smoke):
    """`ahmp bench --rewrite --doc` re-writes the outputs from the saved result and writes the
    results page with its figures next to it."""
    out, _ = smoke
    (out / "summary.md").unlink()
    doc = out.parent / "docs" / "results.md"
    doc.parent.mkdir()  # an output file's folder must exist (the CLI refuses to invent it)
    assert run(["bench", "--config", "smoke", "--out", str(out), "--rewrite", "--doc", str(doc)]) == 0
    assert (out / "summary.md").is_file()
    text = doc.read_text()
    assert "2.56x" in text and "ONE run" in text and "](results/fig6.png)" in text
    assert (doc.parent / "results" / "fig6.png").is_file() and (doc.parent / "results" / "disturbance.png").is_file()


def test_fig6_names_the_ablation_as_the_papers_prm_and_counts_direct_legs() -> None:
    """Fig. 6 draws the ablation as the paper's PRM + A* curve (first in the legend) and OMPL's
    og.PRM as its own second baseline; the headline counts AHMP's direct-motion legs."""
    from types import SimpleNamespace

    from ahmp_ompl.bench.records import AHMP as AHMP_KEY
    from ahmp_ompl.bench.records import ASTAR, OMPL_PRM
    from ahmp_ompl.bench.report import FIG6_CURVES, leg_sources
    from ahmp_ompl.bench.tables import PLANNER_TITLES

    assert FIG6_CURVES[:2] == (ASTAR, AHMP_KEY)
    assert PLANNER_TITLES[ASTAR].startswith("PRM + A*") and "ablation" in PLANNER_TITLES[ASTAR]
    assert "og.PRM" in PLANNER_TITLES[OMPL_PRM] and "baseline" in PLANNER_TITLES[OMPL_PRM]
    legs = [SimpleNamespace(source=s) for s in ("direct", "direct", "search", "highway", "direct", None)]
    runs = [SimpleNamespace(samples=30, legs={AHMP_KEY: legs}), SimpleNamespace(samples=10, legs={AHMP_KEY: legs})]
    text = leg_sources(SimpleNamespace(fig6=runs), 30, 5)  # type: ignore[arg-type]
    assert text == "3 of 5 AHMP legs direct motions (highway 1, search 1)"
