"""Several processes sharing one experience store, writers killed with SIGKILL, damaged stores
through the CLI, and partial roadmaps resumed by a new process."""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import shutil
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time
import zlib
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from ahmp_ompl.cli import run
from ahmp_ompl.store import ExperienceStore

ROOT = Path(__file__).resolve().parents[1]
TESTS_DIR = Path(__file__).resolve().parent
GOALS = yaml.safe_load((ROOT / "urdf" / "scenes" / "tank_goals.yaml").read_text())["goals"]

#: Processes planning with one store at once (the issue's measurement used 2; 3 clash more).
N_PLANNERS = 3

#: Goals per planner process (disjoint slices of the shipped goals).
GOALS_EACH = 3

#: Writer processes killed with SIGKILL at random moments in the kill test.
N_KILLS = 12

#: Seconds a killed writer may run after it opened the store (uniform; fixed seed below).
KILL_DELAY_S = (0.02, 0.6)

#: Seconds any subprocess may take before the test fails instead of hanging.
SUBPROCESS_TIMEOUT_S = 300


def _ahmp(*args: str) -> list[str]:
    """The ``ahmp`` command line run as a module of this interpreter (PYTHONPATH inherited)."""
    return [sys.executable, "-m", "ahmp_ompl.cli", *args]


def _primitives(path: Path) -> list[dict[str, Any]]:
    """The primitives of a store, read through a fresh connection."""
    fp = ExperienceStore.read_fingerprint(path)
    with ExperienceStore(path, fp, create=False) as store:
        store.check()
        state = store.load_hms()
    return [] if state is None else list(state["primitives"])


def _key(prim: dict[str, Any]) -> bytes:
    """A primitive's identity across stores: its waypoints (rounded to 1e-9)."""
    return np.round(np.asarray(prim["waypoints"]), 9).tobytes()


@pytest.fixture(scope="module")
def base_store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A UVMS store holding a 1000-milestone roadmap and nothing else."""
    path = tmp_path_factory.mktemp("shared") / "base.ahmp"
    assert run(["roadmap", "build", "--samples", "1000", "--store", str(path)]) == 0
    return path


@pytest.fixture(scope="module")
def goal_files(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    """N_PLANNERS goal files with disjoint goal lists."""
    folder = tmp_path_factory.mktemp("goals")
    files = []
    for i in range(N_PLANNERS):
        f = folder / f"goals{i}.yaml"
        f.write_text(yaml.safe_dump({"goals": GOALS[GOALS_EACH * i: GOALS_EACH * (i + 1)]}))
        files.append(f)
    return files


def _plan_together(store: Path, goal_files: list[Path], extra: list[str], out: Path) -> list[dict[str, Any]]:
    """Start one ``ahmp plan --planner ahmp`` per goal file at once on ``store``; their JSON."""
    procs = []
    for i, g in enumerate(goal_files):
        cmd = _ahmp("plan", "--planner", "ahmp", "--store", str(store), "--goals", str(g),
                    "--json", str(out / f"run{i}.json"), *extra)
        procs.append(subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))
    results = []
    for i, p in enumerate(procs):
        stdout, stderr = p.communicate(timeout=SUBPROCESS_TIMEOUT_S)
        assert p.returncode == 0, (stdout, stderr)
        results.append(json.loads((out / f"run{i}.json").read_text()))
    return results


def test_parallel_planners_store_the_union_of_what_each_adds_alone(
    base_store: Path, goal_files: list[Path], tmp_path: Path
) -> None:
    """N planners run at once on one store leave exactly the primitives each adds alone."""
    extra = ["--no-hms"]  # plain A* legs: a leg's path does not depend on the others' primitives
    alone: list[list[dict[str, Any]]] = []
    for i, g in enumerate(goal_files):
        own = tmp_path / f"alone{i}.ahmp"
        shutil.copy(base_store, own)
        res = subprocess.run(_ahmp("plan", "--planner", "ahmp", "--store", str(own), "--goals", str(g), *extra),
                             capture_output=True, text=True, timeout=SUBPROCESS_TIMEOUT_S, check=False)
        assert res.returncode == 0, res.stderr
        alone.append(_primitives(own))
    shared = tmp_path / "shared.ahmp"
    shutil.copy(base_store, shared)
    _plan_together(shared, goal_files, extra, tmp_path)
    together = _primitives(shared)
    union = {_key(p) for prims in alone for p in prims}
    assert [len(p) for p in alone] == [GOALS_EACH] * N_PLANNERS
    assert len(together) == sum(len(p) for p in alone) == len(union)
    assert {_key(p) for p in together} == union
    assert len({p["pid"] for p in together}) == len(together)
    assert sum(p["uses"] for p in together) == sum(p["uses"] for prims in alone for p in prims)


def test_parallel_planners_with_the_hms_lose_no_use_and_no_prior(
    base_store: Path, goal_files: list[Path], tmp_path: Path
) -> None:
    """N planners with the HMS on the same goals at once: every leg's primitive is stored with
    its path, the uses add up to the legs planned and the priors to their reinforcements."""
    shared = tmp_path / "shared.ahmp"
    shutil.copy(base_store, shared)
    runs = _plan_together(shared, [goal_files[0]] * N_PLANNERS, [], tmp_path)
    fp = ExperienceStore.read_fingerprint(shared)
    with ExperienceStore(shared, fp, create=False) as store:
        store.check()
        state = store.load_hms()
    assert state is not None
    prims = {p["pid"]: p for p in state["primitives"]}
    legs = [leg for r in runs for leg in r["legs"]]
    assert len(legs) == N_PLANNERS * GOALS_EACH and all(leg["status"] == "exact_solution" for leg in legs)
    for leg in legs:
        wp, path = prims[leg["primitive_id"]]["waypoints"], np.asarray(leg["path"])
        inner = wp[1:-1] if len(wp) > 2 else wp[:0]
        same = wp.shape == path.shape and (np.allclose(inner, path[1:-1], atol=1e-9)
                                           or np.allclose(inner[::-1], path[1:-1], atol=1e-9))
        assert same, leg["primitive_id"]
    assert sum(p["uses"] for p in prims.values()) == len(legs)
    alpha = state["alpha"]
    reinforced = sum(p["uses"] * len({int(v) for v in p["vertex_ids"] if v >= 0}) * math.exp(-alpha * p["length"])
                     for p in prims.values())
    assert sum(state["weights"].values()) == pytest.approx(reinforced, rel=1e-9)


# --------------------------------------------------------------------------------------------
# SIGKILL at random moments
# --------------------------------------------------------------------------------------------

_WRITER = textwrap.dedent(
    """
    import sys
    import numpy as np
    sys.path.insert(0, {tests!r})
    from test_store import make_fingerprint, _learned_network
    from ahmp_ompl.store import ExperienceStore

    store = ExperienceStore({path!r}, make_fingerprint())
    state = store.load_hms()
    store.load_belief()
    rng = np.random.default_rng({seed})
    n = 3000
    vertices = np.random.default_rng(0).standard_normal((n, 3))  # one roadmap, rewritten
    print("ready", flush=True)
    for it in range(10_000):
        with store.transaction():
            wp = rng.standard_normal((40, 3))
            vid = np.concatenate([[-1], rng.integers(0, n, 38), [-1]]).astype(np.int64)
            rec = dict(waypoints=wp, vertex_ids=vid, world_version=0, created=1.0, length=1.0,
                       energy=0.0, duration=1.0, min_clearance=0.5, uses=1, successes=0, failures=0)
            store.add_primitive(rec, 3, 0.05)
            store.save_belief(_learned_network(it + 1, seed={seed}).to_dict())
            store.append_outcomes([{{"it": it}}])
        deg = 6
        store.save_roadmap({{
            "vertices": vertices,
            "indptr": np.arange(0, deg * n + 1, deg, dtype=np.int64),
            "indices": rng.integers(0, n, deg * n).astype(np.int64),
            "weights": rng.random(deg * n),
        }}, {{"n_vertices": n, "complete": True}})
    """
)


def test_sigkill_during_writes_always_leaves_a_sound_store(tmp_path: Path) -> None:
    """Writers killed with SIGKILL at random moments: the store always opens, passes the full
    check, and keeps every primitive committed before the kill."""
    sys.path.insert(0, str(TESTS_DIR))
    from test_store import make_fingerprint

    path = tmp_path / "killed.ahmp"
    ExperienceStore(path, make_fingerprint()).close()
    rng = np.random.default_rng(2026)
    counts = [0]
    for k in range(N_KILLS):
        code = _WRITER.format(tests=str(TESTS_DIR), path=str(path), seed=k)
        proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
        assert proc.stdout is not None
        assert proc.stdout.readline().strip() == "ready"
        time.sleep(float(rng.uniform(*KILL_DELAY_S)))
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=SUBPROCESS_TIMEOUT_S)
        assert proc.returncode == -signal.SIGKILL
        with ExperienceStore(path, make_fingerprint(), create=False) as store:
            report = store.check()
            summary = store.summary()
        counts.append(summary["n_primitives"])
        assert report["primitives"] == summary["n_primitives"]
        assert counts[-1] >= counts[-2]
    assert counts[-1] > 0  # the writers got to commit


# --------------------------------------------------------------------------------------------
# Damaged stores through the planner's CLI, partial roadmaps
# --------------------------------------------------------------------------------------------


def test_plan_on_a_damaged_store_exits_2_naming_it_and_the_rebuild(
    base_store: Path, goal_files: list[Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """ahmp plan --planner ahmp on a store with a NaN vertex exits 2 with one line that names
    the store, the damage and the rebuild command."""
    bad = tmp_path / "bad.ahmp"
    shutil.copy(base_store, bad)
    with contextlib.closing(sqlite3.connect(bad)) as conn, conn:
        (data,) = conn.execute("SELECT data FROM roadmap_array WHERE name = 'vertices'").fetchone()
        v = np.load(io.BytesIO(data))
        v[7, 2] = np.nan
        buf = io.BytesIO()
        np.save(buf, v)
        blob = buf.getvalue()
        conn.execute("UPDATE roadmap_array SET data = ?, crc = ? WHERE name = 'vertices'", (blob, zlib.crc32(blob)))
    capsys.readouterr()
    code = run(["plan", "--planner", "ahmp", "--store", str(bad), "--goals", str(goal_files[0])])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1
    assert str(bad) in err and "damaged" in err and "vertex 7 is not finite" in err
    assert "ahmp roadmap build" in err


_RESUME = textwrap.dedent(
    """
    import sys
    sys.path.insert(0, {tests!r})
    from test_roadmap import make_si
    from ahmp_ompl.planner import AHMP, AHMPOptions

    planner = AHMP(make_si(2), AHMPOptions(max_samples={n}, seed=5, store={path!r}))
    assert planner.roadmap is not None and not planner.roadmap.complete
    before = planner.roadmap.n_vertices
    rm = planner.ensure_roadmap()
    planner.close()
    print(before, rm.n_vertices, rm.complete)
    """
)


def test_partial_roadmap_is_stored_and_resumed_by_a_new_process(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Growth stopped at 120 of 300 milestones is stored ("partial 120 of 300"); a new process
    resumes it, and the result equals one uninterrupted build with the same seed."""
    from ahmp_ompl.planner import AHMP, AHMPOptions
    from ahmp_ompl.roadmap import RoadmapOptions, build_roadmap
    from test_roadmap import make_si

    n, stop_at = 300, 120
    path = tmp_path / "partial.ahmp"
    planner = AHMP(make_si(2), AHMPOptions(max_samples=n, seed=5, store=path))  # type: ignore[operator]
    grown = [0]  # milestones so far, as reported by the progress callback (every 3 here)

    def progress(done: int, total: int) -> None:
        grown[0] = done

    part = planner.ensure_roadmap(ptc=lambda: grown[0] >= stop_at, progress=progress)
    planner.close()
    assert (part.n_vertices, part.complete) == (stop_at, False)
    capsys.readouterr()
    assert run(["inspect", "--store", str(path)]) == 0
    assert f"partial {stop_at} of {n}" in capsys.readouterr().out
    code = _RESUME.format(tests=str(TESTS_DIR), n=n, path=str(path))
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=SUBPROCESS_TIMEOUT_S, check=False)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == [str(stop_at), str(n), "True"]
    full, _ = build_roadmap(make_si(2), RoadmapOptions(max_samples=n, seed=5))  # type: ignore[operator]
    fp = ExperienceStore.read_fingerprint(path)
    with ExperienceStore(path, fp, create=False) as store:
        loaded = store.load_roadmap()
    assert loaded is not None
    arrays, meta = loaded
    assert meta["complete"] is True and meta["n_vertices"] == n
    want = full.to_arrays()
    for name in ("vertices", "indptr", "indices", "weights", "component", "complete"):
        assert np.array_equal(arrays[name], want[name]), name


def test_a_planner_takes_in_what_another_planner_stored(tmp_path: Path) -> None:
    """Two planners on one store: after its next query B holds A's primitive, answers A's query
    by reuse with A's id, and the store counts both uses."""
    from ahmp_ompl.planner import AHMP, AHMPOptions
    from test_roadmap import make_si

    path = tmp_path / "two.ahmp"
    options = AHMPOptions(max_samples=300, seed=5, store=path)
    a = AHMP(make_si(2), options)  # type: ignore[operator]
    a.ensure_roadmap()
    b = AHMP(make_si(2), options)  # type: ignore[operator]
    assert b.roadmap is not None and b.roadmap.complete
    first = a.query([0.1, 0.2], [0.9, 0.2])       # across the wall: a searched path
    assert first.solved and first.primitive_id is not None and first.source == "search"
    other = b.query([0.1, 0.8], [0.9, 0.8])
    assert other.solved and other.primitive_id != first.primitive_id
    assert first.primitive_id in b.hms.primitives
    again = b.query([0.1, 0.2], [0.9, 0.2])
    assert (again.source, again.primitive_id) == ("reuse", first.primitive_id)
    a.close()
    b.close()
    prims = {p["pid"]: p for p in _primitives(path)}
    assert sorted(prims) == sorted({first.primitive_id, other.primitive_id})
    assert prims[first.primitive_id]["uses"] == 2
