"""Where bench tasks run (ahmp_ompl.bench.executors) without Ray: the local pool's per-task events
and failures, how run_bench reports failed tasks, the worker source check, and the CLI's
``--executor`` / ``--ray-address`` checks (``--executor ray`` without ray installed exits 2)."""

from __future__ import annotations

import pickle
import sys
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import pytest

from ahmp_ompl import bench
from ahmp_ompl.bench import executors
from ahmp_ompl.bench.runner import run_checked_task
from ahmp_ompl.cli import run
from ahmp_ompl.errors import BenchTaskError, InputError, OptionsError


def fail_on_two(x: int) -> int:
    """A trivial task that fails for one item."""
    if x == 2:
        raise ValueError("two is not allowed")
    return 10 * x


@dataclass
class AllFail:
    """An executor whose tasks all fail (nothing runs)."""

    name: str = "fake"
    workers: int = 3

    def run(self, fn: Callable[[Any], Any], items: Sequence[Any], key: Callable[[Any], str],
            on_event: executors.EventSink | None = None) -> Iterator[executors.Outcome]:
        for it in items:
            if on_event is not None:
                on_event(executors.TaskEvent("failed", key(it), "node7:42", "RuntimeError: lost"))
            yield executors.Outcome(it, key(it), error=RuntimeError("lost"))


def test_local_pool_reports_each_task_and_keeps_going():
    """The local pool runs each item in a fresh process, reports start/done/failed per task with
    the worker's host:pid, and a failing task does not stop the others."""
    events: list[executors.TaskEvent] = []
    outs = {o.key: o for o in executors.LocalExecutor(2).run(fail_on_two, [1, 2], key=str, on_event=events.append)}
    assert outs["1"].value == 10 and not outs["2"].ok
    assert isinstance(outs["2"].error, ValueError)
    starts = {e.key: e.where for e in events if e.kind == "start"}
    assert set(starts) == {"1", "2"} and len(set(starts.values())) == 2  # one fresh process per task
    assert outs["1"].where == starts["1"]
    assert {(e.kind, e.key) for e in events if e.kind != "start"} == {("done", "1"), ("failed", "2")}
    assert next(e.error for e in events if e.kind == "failed") == "ValueError: two is not allowed"


def test_run_bench_names_every_failed_task():
    """run_bench reports each failed task to on_event and then raises BenchTaskError naming them."""
    seen: list[tuple[str, str, int]] = []
    with pytest.raises(BenchTaskError, match=r"6 of 6 bench tasks failed \(fake executor\).*fig6/samples=1000/seed=0"):
        bench.run_bench(bench.SMOKE, executor=AllFail(),
                        on_event=lambda kind, key, done, total, running: seen.append((kind, key, done)))
    assert [k for k, _, _ in seen] == ["failed"] * 6 and seen[-1][2] == 6


def test_worker_with_other_sources_refuses_the_task():
    """A worker whose ahmp_ompl sources differ from the caller's refuses to run a task."""
    task = bench.make_tasks(bench.SMOKE, 0)[0]
    with pytest.raises(InputError, match="same ahmp_ompl on every node"):
        run_checked_task(task, bench.SMOKE, "0" * 12)


def test_task_spec_shipped_to_a_worker_is_small():
    """What goes to a worker per bench task (the task and the config, pickled) is under 4 kB."""
    task = bench.make_tasks(bench.PAPER, 0)[0]
    assert len(pickle.dumps((task, bench.PAPER))) < 4096


def test_ray_options_are_validated():
    """RayOptions accepts None / auto / HOST:PORT and refuses anything else with the forms."""
    assert executors.RayOptions(address="10.0.0.5:6379").address == "10.0.0.5:6379"
    assert executors.RayOptions(address="ray://head:10001", jobs=8).jobs == 8
    for bad in ({"address": "head"}, {"address": "head:99999"}, {"address": ""}, {"jobs": 0},
                {"max_retries": -1}, {"cpus_per_task": 0}):
        with pytest.raises(OptionsError):
            executors.RayOptions(**bad)


def test_cli_executor_ray_without_ray_exits_2_saying_how_to_install(monkeypatch, capsys, tmp_path):
    """`ahmp bench --executor ray` with ray not importable exits 2 and names the extra to install."""
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    assert run(["bench", "--config", "smoke", "--executor", "ray", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "pip install 'ahmp_ompl[ray]'" in err
    assert not (tmp_path / "o").exists()  # nothing was written


def test_unreachable_ray_head_is_an_input_error_at_once(capsys, tmp_path):
    """--ray-address HOST:PORT where nothing listens exits 2 within seconds, naming the address
    (Ray itself would retry for minutes); ray is not even imported (test_bench_ray must import it
    first, to keep its instance on loopback)."""
    import socket

    imported = "ray" in sys.modules
    with socket.socket() as s:  # a free port, closed again: nothing listens there
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    assert run(["bench", "--config", "smoke", "--executor", "ray", "--ray-address", f"127.0.0.1:{port}",
                "--out", str(tmp_path / "o")]) == 2
    assert f"127.0.0.1:{port}" in capsys.readouterr().err
    assert ("ray" in sys.modules) == imported


def test_cli_refuses_ray_flags_that_do_not_apply(capsys, tmp_path):
    """--ray-address needs --executor ray; a malformed address, negative retries and the bn configs
    with --executor ray are usage errors (exit 2)."""
    out = str(tmp_path / "o")
    assert run(["bench", "--config", "smoke", "--ray-address", "auto", "--out", out]) == 2
    assert "--executor ray" in capsys.readouterr().err
    assert run(["bench", "--config", "smoke", "--executor", "ray", "--ray-address", "nohost", "--out", out]) == 2
    assert "--ray-address" in capsys.readouterr().err
    assert run(["bench", "--config", "smoke", "--executor", "ray", "--ray-retries", "-1", "--out", out]) == 2
    assert run(["bench", "--config", "bn-smoke", "--executor", "ray", "--out", out]) == 2
    assert run(["bench", "--executor", "dask"]) == 2
