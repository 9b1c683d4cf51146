"""``ahmp bench --executor ray`` on a local Ray instance this module starts (2 CPUs, no dashboard,
loopback only): same results as ``--jobs 1``, per-task progress and failures, lost workers re-run,
and the map-like plug point. Skipped when ray is not installed (``pip install 'ahmp_ompl[ray]'``)."""

from __future__ import annotations

import csv
import ipaddress
import os
import sys
from dataclasses import replace
from pathlib import Path

import pytest

from ahmp_ompl import bench
from ahmp_ompl.bench import executors
from ahmp_ompl.bench.config import CONFIGS
from ahmp_ompl.bench.tables import deterministic_results_rows
from ahmp_ompl.cli import run
from ahmp_ompl.errors import InputError

try:  # before ray is imported: its local instance then listens on loopback only
    ray = executors.import_ray(loopback_only=True)
except InputError:
    if os.environ.get("AHMP_REQUIRE_RAY") == "1":  # CI installs the test extra, which has ray
        raise
    pytest.skip("ray is not installed (pip install 'ahmp_ompl[ray]'); the Ray executor tests need it",
                allow_module_level=True)

#: A benchmark small enough for a test (3 tasks: one of Fig. 6, Table I and disturbance each).
TINY = replace(bench.SMOKE, name="tiny-ray", samples=(300,), goal_counts=(1, 3), seeds=1, table_samples=300,
               table_tests=1, table_goals=3, table_points=21, disturbance_samples=300,
               currents=(("high", 0.6),), disturbance_train_legs=2, disturbance_train_executions=1,
               disturbance_test_legs=2, disturbance_trials=3)


@pytest.fixture(scope="module")
def ray_session():
    """One local Ray instance for the module (Ray takes seconds to start)."""
    # the workers cannot import this test module: ship its helpers by value
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    ray.init(num_cpus=2, include_dashboard=False, configure_logging=False, log_to_driver=False)
    try:
        yield
    finally:
        ray.shutdown()


# --- helpers run on the workers (module level: Ray imports them by name) ------------------------
def square(x: int) -> int:
    """A trivial task."""
    return x * x


def die_once(item: tuple[str, int]) -> int:
    """Kill this worker process the first time (marker file absent), return the value after."""
    marker, value = item
    if not os.path.exists(marker):
        Path(marker).write_text("died")
        os._exit(1)  # the worker process is lost mid-task
    return value


def count_and_fail(item: tuple[str, int]) -> int:
    """Append an attempt to a file; item 1 raises (a task's own error), the others return."""
    path, value = item
    with open(path, "a") as fh:
        fh.write(f"{value}\n")
    if value == 1:
        raise ValueError(f"bad item {value}")
    return value


def _listening_sockets_of(pids: set[int]) -> list[str]:
    """Addresses of the TCP sockets in LISTEN state owned by ``pids`` (from /proc)."""
    inodes: set[str] = set()
    for pid in pids:
        fd_dir = Path(f"/proc/{pid}/fd")
        try:
            for fd in fd_dir.iterdir():
                try:
                    target = os.readlink(fd)
                except OSError:
                    continue
                if target.startswith("socket:["):
                    inodes.add(target[8:-1])
        except OSError:
            continue
    addrs = []
    for table, width in (("/proc/net/tcp", 8), ("/proc/net/tcp6", 32)):
        for line in Path(table).read_text().splitlines()[1:]:
            f = line.split()
            if f[3] != "0A" or f[9] not in inodes:  # 0A = LISTEN
                continue
            hexip = f[1].split(":")[0]
            raw = bytes.fromhex(hexip)
            # /proc stores each 32-bit word in host (little-endian) order
            raw = b"".join(raw[i:i + 4][::-1] for i in range(0, len(raw), 4))
            assert len(hexip) == width
            addrs.append(str(ipaddress.ip_address(raw)))
    return addrs


def _descendants(root: int) -> set[int]:
    children: dict[int, list[int]] = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            children.setdefault(ppid, []).append(int(d.name))
    out, todo = {root}, [root]
    while todo:
        for c in children.get(todo.pop(), []):
            if c not in out:
                out.add(c)
                todo.append(c)
    return out


def _is_loopback(addr: str) -> bool:
    ip = ipaddress.ip_address(addr)
    if isinstance(ip, ipaddress.IPv6Address) and ip.ipv4_mapped is not None:
        ip = ip.ipv4_mapped
    return ip.is_loopback


# --- tests ----------------------------------------------------------------------------------------
def test_local_instance_listens_on_loopback_only(ray_session):
    """Every TCP socket the Ray instance's processes listen on is bound to a loopback address."""
    with executors.RayExecutor(executors.RayOptions(jobs=2)) as ex:
        assert list(ex.map(square, [3])) == [9]  # a worker is up
    addrs = _listening_sockets_of(_descendants(os.getpid()))
    assert len(addrs) >= 3, addrs  # GCS, raylet, driver at least: the check sees Ray's servers
    assert all(_is_loopback(a) for a in addrs), f"Ray listens beyond loopback: {sorted(set(addrs))}"


def test_map_plug_point_keeps_input_order(ray_session):
    """ray_map(fn, iterable) is a map-like executor: fn over the items on Ray, in input order."""
    assert list(executors.ray_map(square, range(6))) == [0, 1, 4, 9, 16, 25]


def test_lost_worker_is_rerun(ray_session, tmp_path):
    """A task whose worker process dies is re-run (Ray's max_retries) and its result returned;
    with no retries it is reported as failed, per task, and the other tasks still finish."""
    events: list[executors.TaskEvent] = []
    ex = executors.RayExecutor(executors.RayOptions(jobs=2, max_retries=2))
    (tmp_path / "b.died").write_text("no")  # b does not die
    with ex:
        items = [(str(tmp_path / "a.died"), 7), (str(tmp_path / "b.died"), 8)]
        outs = list(ex.run(die_once, items, key=lambda it: Path(it[0]).stem, on_event=events.append))
    assert sorted((o.key, o.ok, o.value) for o in outs) == [("a", True, 7), ("b", True, 8)]
    assert (tmp_path / "a.died").read_text() == "died"  # the first attempt did die
    assert not [e for e in events if e.kind == "failed"]
    assert all(o.where.split(":")[1].isdigit() for o in outs)
    ex0 = executors.RayExecutor(executors.RayOptions(jobs=2, max_retries=0))
    with ex0:
        items = [(str(tmp_path / "c.died"), 1), (str(tmp_path / "a.died"), 2)]
        outs = {o.key: o for o in ex0.run(die_once, items, key=lambda it: Path(it[0]).stem, on_event=events.append)}
    assert not outs["c"].ok and outs["a"].ok and outs["a"].value == 2
    failed = [e for e in events if e.kind == "failed"]
    assert [e.key for e in failed] == ["c"] and failed[0].error


def test_task_errors_are_reported_per_task_and_not_retried(ray_session, tmp_path):
    """A task's own exception is reported for that task (not retried: the tasks are deterministic);
    the other tasks' results come back."""
    log = tmp_path / "attempts.txt"
    events: list[executors.TaskEvent] = []
    with executors.RayExecutor(executors.RayOptions(jobs=2, max_retries=3)) as ex:
        outs = {o.key: o for o in ex.run(count_and_fail, [(str(log), v) for v in range(2)],
                                         key=lambda it: f"item{it[1]}", on_event=events.append)}
    assert outs["item0"].value == 0
    assert isinstance(outs["item1"].error, ValueError) and "bad item 1" in str(outs["item1"].error)
    assert sorted(log.read_text().split()) == ["0", "1"]  # one attempt each
    assert {(e.kind, e.key) for e in events} >= {("start", "item1"), ("failed", "item1"), ("done", "item0")}
    assert "ValueError: bad item 1" in next(e.error for e in events if e.kind == "failed")


def _results_rows(out: Path) -> list:
    with open(out / "results.csv", newline="", encoding="utf-8") as fh:
        return deterministic_results_rows(csv.DictReader(fh))


@pytest.mark.slow
def test_ray_bench_gives_the_results_of_jobs_1(ray_session, tmp_path, monkeypatch):
    """`ahmp bench --executor ray` gives the results.csv (timings aside) and the same paths,
    lengths, successes and sources as `--jobs 1` on the local pool, for the same seed."""
    monkeypatch.setitem(CONFIGS, TINY.name, TINY)
    assert run(["bench", "--config", TINY.name, "--out", str(tmp_path / "ray"), "--executor", "ray",
                "--jobs", "2", "--seed", "3"]) == 0
    assert run(["bench", "--config", TINY.name, "--out", str(tmp_path / "local"), "--jobs", "1", "--seed", "3"]) == 0
    on_ray, local = bench.load_result(tmp_path / "ray"), bench.load_result(tmp_path / "local")
    assert on_ray.executor == "ray" and local.executor == "local" and on_ray.jobs == 2 and local.jobs == 1
    rows = _results_rows(tmp_path / "ray")
    assert rows and rows == _results_rows(tmp_path / "local")
    assert bench.deterministic_view(on_ray) == bench.deterministic_view(local)
    assert all(leg.digest for r in on_ray.fig6 for leg in r.legs[bench.AHMP])
    assert len(set(on_ray.task_workers.values())) == len(on_ray.task_times)  # a fresh process per task
    assert ray.is_initialized()  # the CLI used this session and left it running

