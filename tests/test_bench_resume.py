"""A bench campaign survives a failed task: ``ahmp bench`` writes what finished plus
``failed_tasks.json`` (exit 1, one line per failed task and how to resume), and
``ahmp bench --resume`` runs only the failed tasks and writes the whole result."""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import pytest

from ahmp_ompl import bench
from ahmp_ompl.bench import executors
from ahmp_ompl.cli import bench as cli_bench
from ahmp_ompl.cli import run

#: Three small tasks (one of Fig. 6, Table I and disturbance each).
TINY = replace(bench.SMOKE, name="smoke", samples=(300,), goal_counts=(1, 3), seeds=1, table_samples=300,
               table_tests=1, table_goals=3, table_points=21, disturbance_samples=300,
               currents=(("high", 0.6),), disturbance_train_legs=2, disturbance_train_executions=1,
               disturbance_test_legs=2, disturbance_trials=3)


@dataclass
class InProcess:
    """Runs the tasks in this process; the tasks whose key starts with ``fail`` raise."""

    fail: str = ""
    ran: list[str] = field(default_factory=list)
    name: str = "inprocess"
    workers: int = 1

    def run(self, fn: Callable[[Any], Any], items: Sequence[Any], key: Callable[[Any], str],
            on_event: executors.EventSink | None = None) -> Iterator[executors.Outcome]:
        for it in items:
            self.ran.append(key(it))
            if self.fail and key(it).startswith(self.fail):
                out = executors.Outcome(it, key(it), error=RuntimeError("worker lost"))
            else:
                out = executors.Outcome(it, key(it), value=fn(it), where="here:1")
            executors._report(on_event, out)
            yield out


@pytest.mark.slow
def test_a_failed_task_is_kept_apart_and_resume_runs_only_it(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                             capsys: pytest.CaptureFixture[str]) -> None:
    """One failed task: exit 1, the finished tasks written with a record of the failed one;
    --resume runs that task alone and completes the outputs."""
    out = tmp_path / "b"
    import ahmp_ompl.bench as bench_pkg  # the command imports get_config from here when it runs

    monkeypatch.setattr(bench_pkg, "get_config", lambda name: TINY)
    first = InProcess(fail="table1")
    monkeypatch.setattr(cli_bench, "_executor", lambda args: first)
    assert run(["bench", "--config", "smoke", "--out", str(out), "--seed", "0"]) == 1
    err = capsys.readouterr().err
    assert "ahmp: bench task table1/samples=300/seed=0 failed: RuntimeError: worker lost" in err
    assert "1 of 3 bench tasks failed; the 2 that finished are saved in" in err
    assert "--resume" in err
    record = json.loads((out / cli_bench.FAILED_TASKS).read_text())
    assert record["failed"] == {"table1/samples=300/seed=0": "RuntimeError: worker lost"}
    assert len(record["finished"]) == 2 and record["resume"].endswith("--resume")
    saved = cli_bench._load_saved(out)
    assert saved.failed and len(saved.fig6) == 1 and not saved.table1

    again = InProcess()
    monkeypatch.setattr(cli_bench, "_executor", lambda args: again)
    assert run(["bench", "--config", "smoke", "--out", str(out), "--seed", "0", "--resume"]) == 0
    assert again.ran == ["table1/samples=300/seed=0"]  # the finished tasks were not run again
    assert not (out / cli_bench.FAILED_TASKS).exists()
    whole = cli_bench._load_saved(out)
    assert not whole.failed and len(whole.table1) == 1 and len(whole.fig6) == 1 and len(whole.disturbance) == 1
    assert sorted(whole.task_times) == sorted(t.key for t in bench.make_tasks(TINY, 0))
    assert bench.deterministic_view(whole)["fig6"] == bench.deterministic_view(saved)["fig6"]


def test_resume_needs_a_saved_result_of_the_same_run(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """--resume without a saved result in --out exits 2 naming the folder, before any work."""
    out = tmp_path / "none"
    assert run(["bench", "--config", "smoke", "--out", str(out), "--resume"]) == 2
    assert str(out) in capsys.readouterr().err
