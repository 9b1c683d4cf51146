"""Ray faults: ``RAY_ADDRESS`` (Ray's own convention) is honoured instead of failing on
``num_cpus``, a malformed address exits 2 with one line, and a sharded build whose actor dies
mid-block validates that block again on a new actor and gives the single-worker roadmap. One
local Ray instance for the module (2 CPUs, no dashboard, loopback only); skipped without ray
unless AHMP_REQUIRE_RAY=1 (CI)."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ahmp_ompl.bench import executors
from ahmp_ompl.bench.problem import load_uvms_problem
from ahmp_ompl.cli import run
from ahmp_ompl.errors import InputError, RoadmapBuildError
from ahmp_ompl.roadmap import RoadmapOptions
from ahmp_ompl.roadmap.batch import build_roadmap_batched
from ahmp_ompl.roadmap.shard import BlockResult

try:  # before ray is imported: its local instance then listens on loopback only
    ray = executors.import_ray(loopback_only=True)
except InputError:
    if os.environ.get("AHMP_REQUIRE_RAY") == "1":  # CI installs the test extra, which has ray
        raise
    pytest.skip("ray is not installed (pip install 'ahmp_ompl[ray]')", allow_module_level=True)

#: Milestones of the compared builds: three blocks over two actors.
N, SEED = 3000, 5
#: Seconds a subprocess that joins the module's cluster may take (start-up, import, connect).
SUBPROCESS_TIMEOUT_S = 120


@pytest.fixture(scope="module")
def cluster() -> Any:
    """A local Ray instance for the module; yields its GCS address (HOST:PORT)."""
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])  # the workers cannot import tests/
    ray.init(num_cpus=2, include_dashboard=False, configure_logging=False, log_to_driver=False)
    try:
        yield ray.get_runtime_context().gcs_address
    finally:
        ray.shutdown()


def test_ray_address_from_the_environment_is_joined(cluster: str, tmp_path: Path) -> None:
    """With RAY_ADDRESS naming a running cluster, the default Ray executor joins it (no
    'num_cpus must not be provided' error) and its tasks run there."""
    script = textwrap.dedent("""
        from ahmp_ompl.bench.executors import RayExecutor, RayOptions
        with RayExecutor(RayOptions()) as ex:
            import ray
            print(ray.get_runtime_context().gcs_address, sorted(ex.map(abs, [-3, -1, -2])))
    """)
    env = {**os.environ, "RAY_ADDRESS": cluster}
    proc = subprocess.run([sys.executable, "-c", script], env=env, cwd=Path(__file__).resolve().parent.parent,
                          capture_output=True, text=True, timeout=SUBPROCESS_TIMEOUT_S)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.split(maxsplit=1) == [cluster, "[1, 2, 3]\n"]


def test_ray_address_targets(monkeypatch: pytest.MonkeyPatch) -> None:
    """--ray-address wins over RAY_ADDRESS; 'local' starts a private instance; no address and no
    RAY_ADDRESS: a private instance."""
    monkeypatch.setenv("RAY_ADDRESS", "127.0.0.1:6390")
    assert executors.RayOptions().target() == executors.RayTarget("127.0.0.1:6390", "RAY_ADDRESS")
    assert executors.RayOptions().target().describe() == "RAY_ADDRESS=127.0.0.1:6390"
    assert executors.RayOptions(address="auto").target() == executors.RayTarget("auto", "--ray-address")
    assert not executors.RayOptions(address="local").target().joins
    monkeypatch.delenv("RAY_ADDRESS")
    assert executors.RayOptions().target() == executors.RayTarget(None, "")


def test_malformed_or_unreachable_ray_address_exits_2(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    """A RAY_ADDRESS that is not an address, or one nobody listens on, exits 2 with one line
    naming it, before any work (no store is created)."""
    store = tmp_path / "s.ahmp"
    base = ["roadmap", "build", "--samples", "100", "--store", str(store), "--executor", "ray", "--workers", "1"]
    monkeypatch.setenv("RAY_ADDRESS", "not an address")
    assert run(base) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("ahmp: error: RAY_ADDRESS='not an address' (environment) is not 'auto', 'local' or "
                              "'HOST:PORT'"), err
    monkeypatch.setenv("RAY_ADDRESS", "127.0.0.1:1")  # nothing listens on port 1
    assert run(base) == 2
    assert "cannot reach the Ray head at 127.0.0.1:1 (RAY_ADDRESS=127.0.0.1:1)" in capsys.readouterr().err
    assert not store.exists()


class _DiesOnBlock1(executors._RayBlockWorker):
    """A block worker whose process dies in the middle of block 1 the first time (``marker``
    absent): an actor lost the way an out-of-memory kill or a crashed node loses it."""

    marker = ""

    def validate(self, index: int, span: tuple[int, int]) -> BlockResult:
        if index == 1 and not os.path.exists(self.marker):
            Path(self.marker).write_text(str(os.getpid()))
            os._exit(1)
        return super().validate(index, span)


def test_a_lost_actor_is_replaced_and_its_block_validated_again(cluster: str, tmp_path: Path,
                                                                caplog: pytest.LogCaptureFixture) -> None:
    """An actor whose process dies mid-block: the build goes on with a new actor, the block is
    validated again, and the roadmap equals the one built in this thread."""
    ctx = load_uvms_problem()
    opts = RoadmapOptions(max_samples=N, seed=SEED)
    serial = build_roadmap_batched(ctx, opts)
    assert serial is not None and serial.roadmap is not None
    marker = tmp_path / "died"
    ex = executors.RayBlockExecutor(workers=2)
    ex.worker_cls = type("DiesOnce", (_DiesOnBlock1,), {"marker": str(marker)})  # by value to the workers
    with caplog.at_level("WARNING", logger="ahmp_ompl.bench.executors"):
        sharded = build_roadmap_batched(ctx, opts, executor=ex)
    assert marker.exists()  # an actor did die
    assert sharded is not None and sharded.roadmap is not None
    a, b = serial.roadmap, sharded.roadmap
    np.testing.assert_array_equal(b.vertices, a.vertices)
    np.testing.assert_array_equal(b.indptr, a.indptr)
    np.testing.assert_array_equal(b.indices, a.indices)
    assert any("block 1 (milestones 10-1009): its Ray actor was lost" in r.getMessage() for r in caplog.records)


def test_an_actor_lost_on_every_try_names_the_block(cluster: str, tmp_path: Path) -> None:
    """With no retries left, the lost block is a RoadmapBuildError naming it."""
    ctx = load_uvms_problem()
    ex = executors.RayBlockExecutor(executors.RayOptions(max_retries=0), workers=1, in_flight=1)
    ex.worker_cls = type("DiesOnce", (_DiesOnBlock1,), {"marker": str(tmp_path / "died")})
    with pytest.raises(RoadmapBuildError, match=r"block 1 \(milestones 10-1009\): its Ray actor was lost 1 time "):
        build_roadmap_batched(ctx, RoadmapOptions(max_samples=2000, seed=SEED), executor=ex)
