"""Sharded roadmap builds: the blocks validated in worker processes and in Ray actors give the
roadmap of a single-worker build (vertices, CSR arrays, OMPL's PlannerData), and a worker's
failure is a typed error naming the block. The Ray test starts a local instance (2 CPUs,
loopback only); it is skipped without ray unless AHMP_REQUIRE_RAY=1 (CI)."""

from __future__ import annotations

import json
import os
import pickle
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from ompl import base as ob

from ahmp_ompl.bench.problem import load_uvms_problem
from ahmp_ompl.cli import run
from ahmp_ompl.errors import InputError, OptionsError, RoadmapBuildError
from ahmp_ompl.roadmap import RoadmapBuilder, RoadmapOptions
from ahmp_ompl.roadmap.batch import BatchStats, build_roadmap_batched
from ahmp_ompl.roadmap.shard import (
    BlockExecutor,
    ProcessBlockExecutor,
    ValidationSpec,
    context_digest,
)

#: Milestones of the compared builds: two blocks, so both workers validate one.
N, SEED = 2000, 7
#: Size of a spec (URDF + SRDF bytes, scene, options), pickled: "a few kB", never the roadmap.
SPEC_MAX_BYTES = 64_000


def _planner_data(builder: RoadmapBuilder, ctx) -> tuple[np.ndarray, list[tuple[int, ...]]]:  # type: ignore[no-untyped-def]
    """The PRM's PlannerData: vertex coordinates and sorted neighbour lists."""
    pd = ob.PlannerData(ctx.si)
    builder.prm.getPlannerData(pd)
    n = pd.numVertices()
    coords = np.array([[pd.getVertex(i).getState()[j] for j in range(ctx.dof)] for i in range(n)])
    edges = [tuple(sorted(pd.getEdges(i))) for i in range(n)]
    return coords, edges


def _build(executor: object = None) -> tuple[RoadmapBuilder, object, BatchStats]:
    ctx = load_uvms_problem()
    stats = BatchStats()
    builder = build_roadmap_batched(ctx, RoadmapOptions(max_samples=N, seed=SEED), executor=executor,  # type: ignore[arg-type]
                                    stats=stats)
    assert builder is not None and builder.roadmap is not None
    return builder, ctx, stats


@pytest.fixture(scope="module")
def single() -> tuple[RoadmapBuilder, object, BatchStats]:
    """The single-worker build (in this thread)."""
    return _build()


def _assert_same(a: tuple[RoadmapBuilder, object, BatchStats], b: tuple[RoadmapBuilder, object, BatchStats]) -> None:
    ra, rb = a[0].roadmap, b[0].roadmap
    assert ra is not None and rb is not None
    np.testing.assert_array_equal(rb.vertices, ra.vertices)
    np.testing.assert_array_equal(rb.indptr, ra.indptr)
    np.testing.assert_array_equal(rb.indices, ra.indices)
    np.testing.assert_array_equal(rb.weights, ra.weights)
    ca, ea = _planner_data(a[0], a[1])
    cb, eb = _planner_data(b[0], b[1])
    np.testing.assert_array_equal(cb, ca)
    assert eb == ea
    assert (b[2].motions, b[2].valid_motions, b[2].states) == (a[2].motions, a[2].valid_motions, a[2].states)


def test_spec_is_small_and_rebuilds_the_same_context(tmp_path: Path) -> None:
    """The spec pickles to a few kB and, rebuilt (as a worker does), has the caller's digest."""
    ctx = load_uvms_problem()
    spec = ValidationSpec.from_context(ctx, 10)
    blob = pickle.dumps(spec)
    assert len(blob) < SPEC_MAX_BYTES
    back = pickle.loads(blob)
    rebuilt = back.context(tmp_path)
    assert not any(tmp_path.iterdir())  # the files were found at their paths: nothing written
    assert context_digest(rebuilt) == spec.digest == context_digest(ctx)
    with pytest.raises(OptionsError, match="k_neighbors"):
        replace(spec, k_neighbors=0)


def test_spec_carries_the_files_to_a_node_without_them(tmp_path: Path) -> None:
    """A worker whose machine lacks the robot files at the caller's paths writes the shipped bytes."""
    ctx = load_uvms_problem()
    spec = ValidationSpec.from_context(ctx, 10)
    assert spec.srdf is not None
    moved = replace(spec, urdf=replace(spec.urdf, path=str(tmp_path / "gone" / Path(spec.urdf.path).name)),
                    srdf=replace(spec.srdf, path=str(tmp_path / "gone" / Path(spec.srdf.path).name)))
    folder = tmp_path / "worker"
    folder.mkdir()
    assert context_digest(moved.context(folder)) == spec.digest
    assert sorted(p.name for p in folder.iterdir()) == sorted({Path(spec.urdf.path).name, Path(spec.srdf.path).name})


@pytest.mark.slow
def test_two_processes_give_the_single_worker_roadmap(single: tuple[RoadmapBuilder, object, BatchStats]) -> None:
    """Same seed: blocks validated by 2 spawn processes give the same vertices, CSR and PlannerData."""
    ex = ProcessBlockExecutor(2)
    assert isinstance(ex, BlockExecutor)
    _assert_same(single, _build(ex))


def test_a_failing_block_is_named() -> None:
    """A block that fails on a worker raises RoadmapBuildError naming it (and the worker)."""
    ctx = load_uvms_problem()
    spec = ValidationSpec.from_context(ctx, 10)
    verts = np.random.default_rng(0).uniform(ctx.robot.lower, ctx.robot.upper, (40, ctx.dof))
    results = ProcessBlockExecutor(1).validate_blocks(spec, verts, [(0, 20), (30, 10)])  # block 1 is empty-reversed
    first = next(results)
    assert len(first[0]) == len(first[2]) > 0
    with pytest.raises(RoadmapBuildError, match=r"block 1 \(milestones 30-9\) failed on worker .*:\d+"):
        next(results)


def test_a_worker_with_another_set_up_refuses() -> None:
    """A worker whose rebuilt set-up has another digest (other code or files) fails every block,
    and the first block's error says so."""
    ctx = load_uvms_problem()
    spec = replace(ValidationSpec.from_context(ctx, 10), digest="0" * 64)
    verts = np.random.default_rng(0).uniform(ctx.robot.lower, ctx.robot.upper, (20, ctx.dof))
    with pytest.raises(RoadmapBuildError, match=r"block 0 \(milestones 0-19\).*could not set up.*digest"):
        list(ProcessBlockExecutor(1).validate_blocks(spec, verts, [(0, 20)]))


def test_process_executor_options_are_validated() -> None:
    """Bad worker counts and start methods are refused with the allowed values."""
    with pytest.raises(OptionsError, match="workers"):
        ProcessBlockExecutor(0)
    with pytest.raises(OptionsError, match="spawn, forkserver"):
        ProcessBlockExecutor(2, start_method="fork")


def test_cli_workers_bad_input(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                               capsys: pytest.CaptureFixture[str]) -> None:
    """--workers 0, --ray-address without --executor ray, and --executor ray without ray installed
    exit 2 before any work, saying what is wrong (and how to install ray)."""
    store = str(tmp_path / "s.ahmp")
    base = ["roadmap", "build", "--samples", "100", "--store", store]
    assert run([*base, "--workers", "0"]) == 2
    assert "--workers must be >= 1" in capsys.readouterr().err
    assert run([*base, "--ray-address", "auto"]) == 2
    assert "--ray-address applies to --executor ray" in capsys.readouterr().err
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    assert run([*base, "--executor", "ray", "--workers", "2"]) == 2
    assert "pip install 'ahmp_ompl[ray]'" in capsys.readouterr().err
    assert not Path(store).exists()


@pytest.mark.slow
def test_cli_build_on_processes_matches_one_worker(tmp_path: Path) -> None:
    """ahmp roadmap build --workers 2 --executor processes stores and exports the roadmap a
    one-worker build does (same OMPL PlannerDataStorage bytes)."""
    outs = []
    for extra in ([], ["--workers", "2", "--executor", "processes"]):
        d = tmp_path / ("w2" if extra else "w1")
        d.mkdir()
        code = run(["roadmap", "build", "--samples", "1500", "--seed", "3", "--store", str(d / "s.ahmp"),
                    "--export-ompl", str(d / "rm.graph"), "--json", str(d / "out.json"), *extra])
        assert code == 0
        outs.append((json.loads((d / "out.json").read_text()), (d / "rm.graph").read_bytes()))
    (one, g1), (two, g2) = outs
    assert (one["executor"], one["workers"]) == ("serial", 1)
    assert (two["executor"], two["workers"]) == ("processes", 2)
    assert (one["milestones"], one["edges"]) == (two["milestones"], two["edges"])
    assert g1 == g2


def _ray_or_skip():  # type: ignore[no-untyped-def]
    from ahmp_ompl.bench import executors  # noqa: PLC0415

    try:
        return executors.import_ray(loopback_only=True)
    except InputError:
        if os.environ.get("AHMP_REQUIRE_RAY") == "1":  # CI installs the test extra, which has ray
            raise
        pytest.skip("ray is not installed (pip install 'ahmp_ompl[ray]')")


@pytest.mark.slow
def test_two_ray_actors_give_the_single_worker_roadmap(single: tuple[RoadmapBuilder, object, BatchStats]) -> None:
    """Same seed: blocks validated by 2 Ray actors on a local instance give the same roadmap; a
    failing block on an actor is a RoadmapBuildError naming it; more actors than CPUs is refused."""
    ray = _ray_or_skip()
    from ahmp_ompl.bench.executors import RayBlockExecutor  # noqa: PLC0415

    ray.init(num_cpus=2, include_dashboard=False, configure_logging=False, log_to_driver=False)
    try:
        ex = RayBlockExecutor(workers=2)
        assert isinstance(ex, BlockExecutor)
        _assert_same(single, _build(ex))
        ctx = single[1]
        spec = ValidationSpec.from_context(ctx, 10)  # type: ignore[arg-type]
        verts = np.asarray(single[0].roadmap.vertices[:40])  # type: ignore[union-attr]
        with pytest.raises(RoadmapBuildError, match=r"block 1 \(milestones 30-9\) failed"):
            list(RayBlockExecutor(workers=1).validate_blocks(spec, verts, [(0, 20), (30, 10)]))
        with pytest.raises(InputError, match="3 Ray actors .* do not fit the cluster's 2 CPUs"):
            list(RayBlockExecutor(workers=3).validate_blocks(spec, verts, [(0, 20)]))
    finally:
        ray.shutdown()
